"""Rotations for visual servoing: ZYX Euler angles, their rate matrix T(θ), rigid fits.

Euler angles :math:`\\theta = [\\alpha, \\beta, \\gamma]` (5.41-5.42) stand for

.. math::

    R = R_z(\\gamma) R_y(\\beta) R_x(\\alpha),

(roll α, pitch β, yaw γ: pinocchio's ``rpy``), and the angular velocity of the rotating frame,
in the fixed frame's axes, is :math:`\\omega = T(\\theta) \\dot\\theta` with

.. math::

    T(\\theta) = \\begin{bmatrix} \\cos\\gamma \\cos\\beta & -\\sin\\gamma & 0 \\\\
                 \\sin\\gamma \\cos\\beta & \\cos\\gamma & 0 \\\\
                 -\\sin\\beta & 0 & 1 \\end{bmatrix},

singular (a representational singularity) where :math:`\\cos\\beta = 0`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from wbcf.errors import ShapeError, WbcfError

Array = npt.NDArray[np.float64]

#: |cos β| below which T(θ) counts as singular.
EULER_SINGULARITY_TOLERANCE = 1e-9


class RepresentationSingularity(WbcfError, ValueError):
    """ZYX Euler angles at :math:`\\cos\\beta = 0`: T(θ) is not invertible."""


def skew(w: npt.ArrayLike) -> Array:
    """The skew-symmetric matrix :math:`[w]_\\times` with :math:`[w]_\\times v = w \\times v`."""
    x, y, z = np.asarray(w, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_zyx(theta: npt.ArrayLike) -> Array:
    """:math:`R_z(\\gamma) R_y(\\beta) R_x(\\alpha)` of ZYX Euler angles.

    Args:
        theta: :math:`[\\alpha, \\beta, \\gamma]` [rad].
    """
    a, b, g = np.asarray(theta, dtype=np.float64)
    ca, sa, cb, sb, cg, sg = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(g),
        math.sin(g),
    )
    return np.array(
        [
            [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca],
        ]
    )


def euler_zyx(R: npt.ArrayLike) -> Array:
    """ZYX Euler angles :math:`[\\alpha, \\beta, \\gamma]` [rad] of a rotation matrix.

    α, γ in (−π, π], β in [−π/2, π/2]. At the representational singularity (cos β = 0) the
    split between α and γ is arbitrary: γ = 0 is returned.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ShapeError(f"rotation matrix: expected shape (3, 3), got {R.shape}")
    cb = math.hypot(R[0, 0], R[1, 0])
    beta = math.atan2(-R[2, 0], cb)
    if cb > EULER_SINGULARITY_TOLERANCE:
        alpha = math.atan2(R[2, 1], R[2, 2])
        gamma = math.atan2(R[1, 0], R[0, 0])
    else:
        gamma = 0.0
        alpha = math.atan2(-R[1, 2], R[1, 1])  # R = R_y(±π/2) R_x(α) there, for either sign
    return np.array([alpha, beta, gamma])


def wrap_angle(angle: npt.ArrayLike) -> Array:
    """Angles wrapped to (−π, π] [rad] (for differences of Euler angles)."""
    a = np.asarray(angle, dtype=np.float64)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def euler_rate_matrix(theta: npt.ArrayLike) -> Array:
    """T(θ) of (5.42): :math:`\\omega = T(\\theta)\\dot\\theta` for ZYX Euler angles."""
    _, b, g = np.asarray(theta, dtype=np.float64)
    cb, sb, cg, sg = math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    return np.array([[cg * cb, -sg, 0.0], [sg * cb, cg, 0.0], [-sb, 0.0, 1.0]])


def euler_rate_matrix_inverse(theta: npt.ArrayLike) -> Array:
    """:math:`T(\\theta)^{-1}` (closed form): :math:`\\dot\\theta = T(\\theta)^{-1}\\omega`.

    Raises:
        RepresentationSingularity: :math:`|\\cos\\beta|` below
            :data:`EULER_SINGULARITY_TOLERANCE`.
    """
    _, b, g = np.asarray(theta, dtype=np.float64)
    cb, sb, cg, sg = math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    if abs(cb) < EULER_SINGULARITY_TOLERANCE:
        raise RepresentationSingularity(
            f"ZYX Euler angles at the representational singularity (β = {b:.6g} rad, "
            "cos β = 0): T(θ) is not invertible"
        )
    return np.array([[cg / cb, sg / cb, 0.0], [-sg, cg, 0.0], [cg * sb / cb, sg * sb / cb, 1.0]])


def analytic_jacobian(J_world: npt.ArrayLike, theta: npt.ArrayLike) -> Array:
    """:math:`J_a = \\mathrm{blockdiag}(I, T(\\theta)^{-1}) J` (5.49).

    Args:
        J_world: world-aligned geometric Jacobian (6 × nv, linear rows first) of a frame, as
            :meth:`wbcf.Robot.jacobian` gives it.
        theta: ZYX Euler angles of the frame's rotation (frame to world) [rad].

    Returns:
        The 6 × nv analytical Jacobian: :math:`[\\dot X_b; \\dot\\theta_b] = J_a \\dot q`.
    """
    J = np.asarray(J_world, dtype=np.float64)
    if J.ndim != 2 or J.shape[0] != 6:
        raise ShapeError(f"frame Jacobian: expected shape (6, nv), got {J.shape}")
    return np.vstack((J[:3], euler_rate_matrix_inverse(theta) @ J[3:]))


class RigidFit(NamedTuple):
    """A least-squares rigid transform :math:`b \\approx R a + t` between point sets.

    Attributes:
        R: rotation (3×3) mapping the coordinates of set A to those of set B.
        t: translation (3,) [m].
        rms: root-mean-square residual :math:`\\|b_i - (R a_i + t)\\|` [m].
        n: number of point pairs.
    """

    R: Array
    t: Array
    rms: float
    n: int


def rotation_from_covariance(H: npt.ArrayLike) -> Array:
    """The rotation R maximizing :math:`\\mathrm{tr}(R H)`.

    H is the cross-covariance :math:`\\sum (a_i - c_A)(b_i - c_B)^T` of (4.41).

    With :math:`H = U S V^T` (SVD), :math:`R = V \\,\\mathrm{diag}(1, 1, \\det(V U^T))\\, U^T`:
    the least-squares rotation of :math:`b \\approx R a + t` (Kabsch / orthogonal Procrustes,
    with the reflection removed). (4.42) prints :math:`U\\,\\mathrm{diag}(\\cdot)\\,V^T`, which is
    the transpose, i.e. the rotation from B to A.
    """
    U, _, Vt = np.linalg.svd(np.asarray(H, dtype=np.float64))
    d = 1.0 if np.linalg.det(Vt.T @ U.T) >= 0.0 else -1.0
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def fit_rigid(points_a: npt.ArrayLike, points_b: npt.ArrayLike) -> RigidFit:
    """Rigid transform with :math:`b_i \\approx R a_i + t` by SVD (4.39-4.43).

    Centroids (4.40), cross-covariance (4.41), rotation (4.42, see
    :func:`rotation_from_covariance`), translation :math:`t = c_B - R c_A` (4.43).

    Args:
        points_a: set A, shape (n, 3), n ≥ 3 and not all on one line.
        points_b: the corresponding points of set B, shape (n, 3).

    Raises:
        ShapeError: sets of different shapes, or fewer than 3 points.
    """
    A = np.asarray(points_a, dtype=np.float64)
    B = np.asarray(points_b, dtype=np.float64)
    if A.ndim != 2 or A.shape[1] != 3 or A.shape != B.shape or A.shape[0] < 3:
        raise ShapeError(
            f"rigid fit: expected two (n, 3) point sets with n >= 3, got {A.shape} and {B.shape}"
        )
    cA, cB = A.mean(axis=0), B.mean(axis=0)
    R = rotation_from_covariance((A - cA).T @ (B - cB))
    t = cB - R @ cA
    residual = B - (A @ R.T + t)
    rms = float(np.sqrt(np.mean(np.sum(residual * residual, axis=1))))
    return RigidFit(R=R, t=t, rms=rms, n=int(A.shape[0]))


__all__ = [
    "EULER_SINGULARITY_TOLERANCE",
    "RepresentationSingularity",
    "RigidFit",
    "analytic_jacobian",
    "euler_rate_matrix",
    "euler_rate_matrix_inverse",
    "euler_zyx",
    "fit_rigid",
    "rotation_from_covariance",
    "rotation_zyx",
    "skew",
    "wrap_angle",
]
