"""Features of the classical schemes of chapter 6 and their Jacobians: IBVS, PBVS, 2½D.

Two velocity conventions appear:

* the textbook interaction matrix of a point (2.12, eye-in-hand) maps the **camera's twist**
  :math:`v_c = [v; \\omega]` (in the camera frame) of a camera moving in a static scene; for
  a normalized point :math:`(x, y)` at depth Z

  .. math::

      L = \\begin{bmatrix} -1/Z & 0 & x/Z & xy & -(1+x^2) & y \\\\
                          0 & -1/Z & y/Z & 1+y^2 & -xy & -x \\end{bmatrix};

  the eye-to-hand form (2.15-2.16, 6.8) is its negative: the relative motion is the same
  when the marker moves with the opposite twist taken at the camera origin.
* for control, every feature Jacobian here (``*_jacobian``) maps the **marker's twist**
  :math:`\\xi = [v_P; \\omega]` in the left-camera axes, :math:`v_P` the velocity of the
  marker's reference point P (its centre). With a world-aligned robot Jacobian ``J_world``
  of the marker frame (:meth:`wbcf.vision.Marker.jacobian`) and :math:`R_{C_l}^b`,
  :math:`\\xi = \\mathrm{blockdiag}(R_{C_l}^b, R_{C_l}^b)\\, J_{world} \\dot q`
  (:func:`jacobian_in_left`).

In that convention PBVS is block diagonal as (6.11) states, and the 2½D Jacobian is block
diagonal too; expressed with the twist at the camera origin instead (eye-to-hand, 2.15) it
becomes the upper block-triangular (6.16) with the blocks (6.19-6.20).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ShapeError
from wbcf.vision.camera import PinholeCamera, as_points
from wbcf.vision.geometry import euler_rate_matrix_inverse, euler_zyx, skew
from wbcf.vision.sensor import MarkerView
from wbcf.vision.stereo import StereoRig

Array = npt.NDArray[np.float64]


def point_interaction_matrix(x: float, y: float, Z: float) -> Array:
    """The 2×6 interaction matrix of a normalized image point (2.12): camera twist to (ẋ, ẏ).

    Args:
        x: normalized image coordinate X/Z.
        y: normalized image coordinate Y/Z.
        Z: depth of the point in the camera frame [m].
    """
    return np.array(
        [
            [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
        ]
    )


def pixel_interaction_matrix(camera: PinholeCamera, points_camera: npt.ArrayLike) -> Array:
    """Interaction matrix of the (undistorted) pixels of points: camera twist to (u̇, v̇).

    :math:`L_s = \\mathrm{diag}(f_x, f_y) L_x` per point (2.17 with :math:`f_x = f_y = f`
    and its eye-to-hand sign), stacked (2.14): shape (2N, 6), rows u₁, v₁, u₂, v₂, ...

    Args:
        camera: intrinsics (distortion ignored: the pixels are the ideal pinhole ones).
        points_camera: the points in this camera's frame [m], shape (N, 3).
    """
    X, _ = as_points(points_camera, 3, "points in the camera frame")
    rows = []
    for Xi, Yi, Zi in X:
        L = point_interaction_matrix(Xi / Zi, Yi / Zi, Zi)
        rows.append(np.vstack((camera.fx * L[0], camera.fy * L[1])))
    return np.vstack(rows)


def stereo_interaction_matrix(rig: StereoRig, points_left: npt.ArrayLike) -> Array:
    """Stereo IBVS interaction matrix for the left camera's twist: shape (4N, 6).

    Rows: ``[u_l1, v_l1, ..., u_lN, v_lN, u_r1, v_r1, ..., u_rN, v_rN]`` (undistorted pixels);
    the right block is the right camera's interaction matrix times the twist transform
    :math:`\\mathrm{Ad}(T_r^l)` (the right camera moves rigidly with the left one). For 4
    marker corners this is the 16×6 matrix of §6.2.

    Args:
        rig: the stereo rig.
        points_left: the points in the left camera frame [m], shape (N, 3).
    """
    X, _ = as_points(points_left, 3, "points in the left camera frame")
    L_left = pixel_interaction_matrix(rig.left, X)
    L_right = pixel_interaction_matrix(rig.right, rig.left_to_right(X))
    return np.vstack((L_left, L_right @ rig.transform_left_to_right.action))


def marker_twist_to_camera_twist(reference_left: npt.ArrayLike) -> Array:
    """G with :math:`v_c = G \\xi`: the camera twist that moves the scene as the marker's does.

    A marker moving with :math:`\\xi = [v_P; \\omega]` (left-camera axes, P its reference
    point) moves its points by :math:`\\dot X = v_P + \\omega \\times (X - P)`; a camera
    twisting by :math:`[v_c; \\omega_c]` in a static scene sees :math:`\\dot X = -v_c -
    \\omega_c \\times X`. They agree for :math:`\\omega_c = -\\omega`,
    :math:`v_c = -v_P - [P]_\\times \\omega`.
    """
    P = np.asarray(reference_left, dtype=np.float64)
    if P.shape != (3,):
        raise ShapeError(f"reference point: expected shape (3,), got {P.shape}")
    G = np.zeros((6, 6))
    G[:3, :3] = -np.eye(3)
    G[:3, 3:] = -skew(P)
    G[3:, 3:] = -np.eye(3)
    return G


def jacobian_in_left(J_world: npt.ArrayLike, R_base_to_left: npt.ArrayLike) -> Array:
    """The marker's twist in left-camera axes per joint velocity: blockdiag(R, R) J_world."""
    J = np.asarray(J_world, dtype=np.float64)
    R = np.asarray(R_base_to_left, dtype=np.float64)
    if J.ndim != 2 or J.shape[0] != 6 or R.shape != (3, 3):
        raise ShapeError(f"expected J_world (6, nv) and a 3×3 rotation, got {J.shape}, {R.shape}")
    return np.vstack((R @ J[:3], R @ J[3:]))


# ---------------------------------------------------------------------------------- IBVS
def ibvs_features(view: MarkerView) -> Array:
    """s: undistorted corner pixels, left then right, shape (16,) [px]; NaN where unseen."""
    rig = view.rig
    left = rig.left.undistort_pixels(np.nan_to_num(view.pixels_left, nan=0.0))
    right = rig.right.undistort_pixels(np.nan_to_num(view.pixels_right, nan=0.0))
    left[~view.seen_left] = np.nan
    right[~view.seen_right] = np.nan
    return np.concatenate((left.ravel(), right.ravel()))


def ibvs_jacobian(
    rig: StereoRig, corners_left: npt.ArrayLike, reference_left: npt.ArrayLike
) -> Array:
    """ṡ per marker twist :math:`\\xi = [v_P; \\omega]` (left axes, at P): shape (4N, 6).

    The stereo interaction matrix (with the depths of the corners, from triangulation)
    composed with :func:`marker_twist_to_camera_twist`.
    """
    return stereo_interaction_matrix(rig, corners_left) @ marker_twist_to_camera_twist(
        reference_left
    )


# ---------------------------------------------------------------------------------- PBVS
def pbvs_features(transform_marker_to_frame: pin.SE3) -> Array:
    """:math:`W = [X, Y, Z, \\alpha, \\beta, \\gamma]` (6.9) of a marker pose [m, rad].

    Args:
        transform_marker_to_frame: the marker's pose in the frame the features are taken in
            (the left camera frame for what the rig measures).
    """
    T = transform_marker_to_frame
    return np.concatenate((T.translation, euler_zyx(T.rotation)))


def pbvs_jacobian(theta: npt.ArrayLike) -> Array:
    """:math:`J_p = \\mathrm{blockdiag}(I, T(\\theta)^{-1})` (6.11, 6.13): Ẇ = J_p ξ."""
    J = np.eye(6)
    J[3:, 3:] = euler_rate_matrix_inverse(theta)
    return J


# ---------------------------------------------------------------------------------- 2½D
def hybrid_features(transform_marker_to_left: pin.SE3) -> Array:
    """:math:`h = [x, y, \\log Z, \\alpha, \\beta, \\gamma]` (6.14) of a marker pose.

    (x, y) are the normalized coordinates and Z the depth of the marker centre in the left
    camera; θ the ZYX Euler angles of the marker's rotation in the left camera frame.
    """
    T = transform_marker_to_left
    X, Y, Z = T.translation
    if not Z > 0.0:
        raise ShapeError(f"2½D features need the marker in front of the camera (Z = {Z:.4g} m)")
    return np.array([X / Z, Y / Z, np.log(Z), *euler_zyx(T.rotation)])


def hybrid_jacobian(reference_left: npt.ArrayLike, theta: npt.ArrayLike) -> Array:
    """ḣ per marker twist :math:`\\xi = [v_P; \\omega]` (left axes, at P): shape (6, 6).

    :math:`\\mathrm{blockdiag}(J_v, T(\\theta)^{-1})` with
    :math:`J_v = \\frac{1}{Z}[[1, 0, -x], [0, 1, -y], [0, 0, 1]]` (6.19).
    """
    X, Y, Z = np.asarray(reference_left, dtype=np.float64)
    x, y = X / Z, Y / Z
    J = np.zeros((6, 6))
    J[:3, :3] = np.array([[1.0, 0.0, -x], [0.0, 1.0, -y], [0.0, 0.0, 1.0]]) / Z
    J[3:, 3:] = euler_rate_matrix_inverse(theta)
    return J


__all__ = [
    "hybrid_features",
    "hybrid_jacobian",
    "ibvs_features",
    "ibvs_jacobian",
    "jacobian_in_left",
    "marker_twist_to_camera_twist",
    "pbvs_features",
    "pbvs_jacobian",
    "pixel_interaction_matrix",
    "point_interaction_matrix",
    "stereo_interaction_matrix",
]
