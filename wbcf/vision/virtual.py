"""The virtual visual space of 6D visual servoing (chapter 5, 5.12-5.50).

A point triangulated in the left camera frame, :math:`X_{C_l}`, is re-oriented into the frame
:math:`O_v` (same origin, (5.12-5.13)) and projected into two virtual orthogonal pinhole
cameras. Their three independent image coordinates form the "3D pixel position" (5.20, with
the typo of (5.19) corrected: :math:`z_v - o_{22}`)

.. math::

    X_s = f\\beta \\begin{bmatrix} \\frac{x_v - o_{11}}{\\lambda - y_v} \\\\
          \\frac{y_v - o_{21}}{x_v + \\lambda} \\\\ \\frac{z_v - o_{22}}{x_v + \\lambda}
          \\end{bmatrix} + \\begin{bmatrix} c_x \\\\ c_x \\\\ c_y \\end{bmatrix},

virtual camera 1 sits at :math:`(x_v, y_v) = (o_{11}, \\lambda)` looking along :math:`-y_v`,
virtual camera 2 at :math:`(-\\lambda, o_{21})` looking along :math:`+x_v`. With the visual
orientation :math:`\\theta_s` (ZYX Euler angles of :math:`R_s^{ef} = R_v^{C_l} R_{C_l}^{ef}`,
(5.31-5.32)) the feature vector is :math:`W_s = [X_s; \\theta_s]` and

.. math::

    \\dot W_s = J_{img} \\dot W_b = J_{img} J_a(q) \\dot q = J_s \\dot q, \\qquad
    J_{img} = \\mathrm{blockdiag}(J_v, J_\\omega)

with :math:`J_v = f\\beta J_o R_v^{C_l} R_{C_l}^b` (5.22-5.24),
:math:`J_\\omega = T(\\theta_s)^{-1} (R_v^{C_l} R_{C_l}^b) T(\\theta_b)` (5.44) and
:math:`J_a = \\mathrm{blockdiag}(I, T(\\theta_b)^{-1}) J(q)` (5.49), :math:`W_b = [X_b;
\\theta_b]` the marker's position and ZYX Euler angles in the robot base (= world) frame.

Names: ``R_base_to_left`` is :math:`R_{C_l}^b` (maps base coordinates to left-camera
coordinates: :math:`X_{C_l} = R_{C_l}^b X_b + t_{C_l}^b`, (5.23)); the controller only has an
estimate of it (:class:`~wbcf.vision.calibration.RigRotationEstimator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError
from wbcf.vision.camera import as_points
from wbcf.vision.geometry import (
    analytic_jacobian,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_zyx,
)

Array = npt.NDArray[np.float64]

#: :math:`R_v^{C_l}` (5.13): maps left-camera coordinates to :math:`O_v` coordinates
#: (:math:`x_v = x_{C_l}`, :math:`y_v = -z_{C_l}`, :math:`z_v = y_{C_l}`).
ROTATION_LEFT_TO_VIRTUAL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
ROTATION_LEFT_TO_VIRTUAL.setflags(write=False)


def _rotation(R: npt.ArrayLike, what: str) -> Array:
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ShapeError(f"{what}: expected a 3×3 rotation matrix, got shape {R.shape}")
    return R


def vector3(x: npt.ArrayLike, what: str) -> Array:
    """x as a float 3-vector; ShapeError naming ``what`` otherwise."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (3,):
        raise ShapeError(f"{what}: expected shape (3,), got {x.shape}")
    return x


def composite_J_o(
    X_v: npt.ArrayLike, lam1: float, lam2: float, o: tuple[float, float, float]
) -> Array:
    """:math:`J_o`, the derivative by :math:`X_v` of the bracket
    :math:`[(x - o_{11}) / (λ_1 - y),\\ (y - o_{21}) / (x + λ_2),\\ (z - o_{22}) / (x + λ_2)]`
    of the composite orthogonal model, o = (o11, o21, o22): (4.18) with the two cameras'
    λ1, λ2; (5.22) is the same with λ1 = λ2 = λ."""
    x, y, z = vector3(X_v, "X_v")
    o11, o21, o22 = o
    d1, d2 = lam1 - y, x + lam2
    return np.array(
        [
            [1.0 / d1, (x - o11) / d1**2, 0.0],
            [-(y - o21) / d2**2, 1.0 / d2, 0.0],
            [-(z - o22) / d2**2, 0.0, 1.0 / d2],
        ]
    )


class VirtualCameraMargins(NamedTuple):
    """How far a workspace stays from where :math:`J_v` is singular or unbounded [m].

    Attributes:
        camera1: smallest :math:`\\lambda - y_v` (distance in front of virtual camera 1).
        camera2: smallest :math:`x_v + \\lambda` (distance in front of virtual camera 2).
        singular_plane: smallest signed distance to the plane where :math:`\\det J_o = 0` (it
            holds both virtual optical centres and is parallel to :math:`z_v`).
        baseline: distance between the two virtual optical centres in the
            :math:`(x_v, y_v)` plane; as it shrinks, :math:`\\det J_o` shrinks everywhere.
        vertices_virtual: the workspace box's vertices in :math:`O_v`, shape (8, 3).
    """

    camera1: float
    camera2: float
    singular_plane: float
    baseline: float
    vertices_virtual: Array


@dataclass(frozen=True)
class VirtualCamera:
    """The two virtual orthogonal cameras of the virtual composite camera model (5.14-5.20).

    The rotation about the optical axes is φ = 0 (5.19 → 5.20). All parameters are chosen by
    the user; :meth:`check_workspace` verifies that a choice keeps :math:`J_v` non-singular
    over a workspace.

    Args:
        f_beta: :math:`f\\beta`, focal length times magnification of the virtual cameras [px].
        lam: :math:`\\lambda`, distance of each virtual camera from :math:`O_v` along its
            optical axis [m].
        o11: optical-centre offset of virtual camera 1 along :math:`x_v` [m].
        o21: optical-centre offset of virtual camera 2 along :math:`y_v` [m].
        o22: optical-centre offset of virtual camera 2 along :math:`z_v` [m].
        cx: principal point, first coordinate [px].
        cy: principal point, second coordinate [px].
    """

    f_beta: float
    lam: float
    o11: float = 0.0
    o21: float = 0.0
    o22: float = 0.0
    cx: float = 0.0
    cy: float = 0.0

    def __post_init__(self) -> None:
        for name in ("f_beta", "lam"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("o11", "o21", "o22", "cx", "cy"):
            if not math.isfinite(float(getattr(self, name))):
                raise ConfigurationError(f"{name} must be finite, got {getattr(self, name)!r}")

    # ------------------------------------------------------------------ position
    @staticmethod
    def to_virtual(points_left: npt.ArrayLike) -> Array:
        """:math:`X_v = R_v^{C_l} X_{C_l}` (5.12) of points in the left camera frame [m]."""
        X, single = as_points(points_left, 3, "points in the left camera frame")
        out = X @ ROTATION_LEFT_TO_VIRTUAL.T
        return out[0] if single else out

    def project(self, X_v: npt.ArrayLike) -> Array:
        """The 3D pixel position :math:`X_s` [px] (5.20) of points given in :math:`O_v` [m]."""
        X, single = as_points(X_v, 3, "points in O_v")
        x, y, z = X[:, 0], X[:, 1], X[:, 2]
        fb, lam = self.f_beta, self.lam
        out = np.column_stack(
            (
                fb * (x - self.o11) / (lam - y) + self.cx,
                fb * (y - self.o21) / (x + lam) + self.cx,
                fb * (z - self.o22) / (x + lam) + self.cy,
            )
        )
        return out[0] if single else out

    def J_o(self, X_v: npt.ArrayLike) -> Array:
        """:math:`J_o` (5.22): derivative of the bracket of (5.20) with respect to :math:`X_v`."""
        return composite_J_o(X_v, self.lam, self.lam, (self.o11, self.o21, self.o22))

    def J_alpha(self, X_v: npt.ArrayLike) -> Array:
        """:math:`J_\\alpha = R_\\alpha J_o = f\\beta J_o` (5.21).

        :math:`\\dot X_s = J_\\alpha \\dot X_v`.
        """
        return self.f_beta * self.J_o(X_v)

    def position_jacobian(self, X_v: npt.ArrayLike, R_base_to_left: npt.ArrayLike) -> Array:
        """:math:`J_v = f\\beta J_o R_v^{C_l} R_{C_l}^b` (5.24).

        :math:`\\dot X_s = J_v \\dot X_b`.
        """
        R = _rotation(R_base_to_left, "R_base_to_left")
        return self.J_alpha(X_v) @ ROTATION_LEFT_TO_VIRTUAL @ R

    # ------------------------------------------------------------------ orientation
    @staticmethod
    def visual_orientation(R_marker_to_left: npt.ArrayLike) -> Array:
        """:math:`\\theta_s`: ZYX Euler angles of :math:`R_s^{ef} = R_v^{C_l} R_{C_l}^{ef}` [rad].

        (5.30-5.32): the virtual visual space's axes are those of :math:`O_v`
        (:math:`R_s^v = I`), so with the marker's measured rotation in the left camera frame
        :math:`R_{C_l}^{ef}` this equals :math:`(R_v^{C_l} R_{C_l}^b) R_b^{ef}`.
        """
        R = _rotation(R_marker_to_left, "R_marker_to_left")
        return euler_zyx(ROTATION_LEFT_TO_VIRTUAL @ R)

    @staticmethod
    def orientation_jacobian(
        theta_s: npt.ArrayLike, theta_b: npt.ArrayLike, R_base_to_left: npt.ArrayLike
    ) -> Array:
        """:math:`J_\\omega = T(\\theta_s)^{-1} (R_v^{C_l} R_{C_l}^b) T(\\theta_b)` (5.44).

        Args:
            theta_s: visual orientation (:meth:`visual_orientation`) [rad].
            theta_b: ZYX Euler angles of the marker's rotation in the base frame [rad].
            R_base_to_left: :math:`R_{C_l}^b` (or its estimate).
        """
        R = ROTATION_LEFT_TO_VIRTUAL @ _rotation(R_base_to_left, "R_base_to_left")
        return euler_rate_matrix_inverse(theta_s) @ R @ euler_rate_matrix(theta_b)

    # ------------------------------------------------------------------ features
    def features(self, point_left: npt.ArrayLike, R_marker_to_left: npt.ArrayLike) -> Array:
        """:math:`W_s = [X_s; \\theta_s]` from what the stereo rig measures.

        Args:
            point_left: the marker's reference point (its centre) in the left camera frame,
                triangulated [m].
            R_marker_to_left: the marker's rotation in the left camera frame (from its
                triangulated corners).

        Returns:
            ``[x_s, y_s, z_s, α_s, β_s, γ_s]`` [px, px, px, rad, rad, rad].
        """
        X_v = self.to_virtual(vector3(point_left, "point_left"))
        return np.concatenate((self.project(X_v), self.visual_orientation(R_marker_to_left)))

    def features_from_base(
        self,
        point_base: npt.ArrayLike,
        R_marker_to_base: npt.ArrayLike,
        transform_base_to_left: pin.SE3,
    ) -> Array:
        """:math:`W_s` of a marker pose given in the base frame (e.g. a desired pose, §5.6.2).

        Args:
            point_base: :math:`X_b`, the marker centre in the base frame [m].
            R_marker_to_base: :math:`R_b^{ef}`.
            transform_base_to_left: maps base coordinates to left-camera coordinates
                (:math:`R_{C_l}^b, t_{C_l}^b`, (5.23)).
        """
        T = transform_base_to_left
        X_left = T.rotation @ vector3(point_base, "point_base") + T.translation
        return self.features(X_left, T.rotation @ _rotation(R_marker_to_base, "R_marker_to_base"))

    # ------------------------------------------------------------------ Jacobians
    def image_jacobian(
        self,
        X_v: npt.ArrayLike,
        theta_s: npt.ArrayLike,
        theta_b: npt.ArrayLike,
        R_base_to_left: npt.ArrayLike,
    ) -> Array:
        """:math:`J_{img} = \\mathrm{blockdiag}(J_v, J_\\omega)` (5.46).

        :math:`\\dot W_s = J_{img} \\dot W_b`.

        Args:
            X_v: the marker centre in :math:`O_v` [m] (:meth:`to_virtual` of the triangulated
                point).
            theta_s: visual orientation [rad].
            theta_b: ZYX Euler angles of the marker in the base frame [rad].
            R_base_to_left: :math:`R_{C_l}^b` (or its estimate).
        """
        J = np.zeros((6, 6))
        J[:3, :3] = self.position_jacobian(X_v, R_base_to_left)
        J[3:, 3:] = self.orientation_jacobian(theta_s, theta_b, R_base_to_left)
        return J

    def visual_jacobian(
        self,
        X_v: npt.ArrayLike,
        theta_s: npt.ArrayLike,
        theta_b: npt.ArrayLike,
        R_base_to_left: npt.ArrayLike,
        J_world: npt.ArrayLike,
    ) -> Array:
        """:math:`J_s = J_{img} J_a(q)` (5.48-5.49): :math:`\\dot W_s = J_s \\dot q`.

        Args:
            X_v, theta_s, theta_b, R_base_to_left: as in :meth:`image_jacobian`.
            J_world: world-aligned Jacobian (6 × nv) of the marker frame (its origin and its
                angular velocity), e.g. :meth:`wbcf.vision.Marker.jacobian`.
        """
        J_img = self.image_jacobian(X_v, theta_s, theta_b, R_base_to_left)
        return J_img @ analytic_jacobian(J_world, theta_b)

    # ------------------------------------------------------------------ singularity check
    def margins(
        self, lower: npt.ArrayLike, upper: npt.ArrayLike, transform_base_to_left: pin.SE3
    ) -> VirtualCameraMargins:
        """Distances of a workspace box from the singular and unbounded sets of :math:`J_v`.

        :math:`\\det J_o = N / ((\\lambda - y_v)^2 (x_v + \\lambda)^3)` with
        :math:`N = (\\lambda - o_{21}) x_v - (\\lambda + o_{11}) y_v + \\lambda^2 + o_{11} o_{21}`:
        :math:`J_v` is unbounded where a point reaches the plane of a virtual camera
        (:math:`\\lambda - y_v = 0` or :math:`x_v + \\lambda = 0`) and singular where
        :math:`N = 0`, the plane through both virtual optical centres (a point on the line
        joining them is seen by both along one ray). All three are affine in the base-frame
        position, so their extremes over the box are at its vertices: the check is exact.
        ``singular_plane`` is signed, positive where N > 0: the side of the origin of
        :math:`O_v` when :math:`\\lambda^2 + o_{11} o_{21} > 0` (always when
        :math:`o_{11} = o_{21}`); it is negative if any vertex is on or beyond the plane.
        :math:`N = b\\, d` with b the virtual baseline and d the distance to that plane.
        """
        lo, hi = vector3(lower, "lower"), vector3(upper, "upper")
        if np.any(hi < lo):
            raise ConfigurationError(f"workspace box: upper {hi} below lower {lo}")
        corners = np.array([[(lo, hi)[(i >> k) & 1][k] for k in range(3)] for i in range(8)])
        T = transform_base_to_left
        X_v = self.to_virtual(corners @ T.rotation.T + T.translation)
        x, y = X_v[:, 0], X_v[:, 1]
        baseline = math.hypot(self.lam - self.o21, self.lam + self.o11)
        # o11 = −λ and o21 = λ put both cameras at one point: J_o is singular everywhere
        signed = self._N(X_v) / baseline if baseline > 0.0 else np.zeros(8)
        return VirtualCameraMargins(
            camera1=float(np.min(self.lam - y)),
            camera2=float(np.min(x + self.lam)),
            singular_plane=float(np.min(signed)),
            baseline=baseline,
            vertices_virtual=X_v,
        )

    def _N(self, X_v: Array) -> Array:
        """The numerator N of det J_o at points of O_v, shape (n,)."""
        lam, o11, o21 = self.lam, self.o11, self.o21
        return (lam - o21) * X_v[:, 0] - (lam + o11) * X_v[:, 1] + lam * lam + o11 * o21

    def check_workspace(
        self,
        lower: npt.ArrayLike,
        upper: npt.ArrayLike,
        transform_base_to_left: pin.SE3,
        margin: float = 0.05,
    ) -> VirtualCameraMargins:
        """Raise unless :math:`J_v` stays non-singular and bounded over a workspace box.

        The remark after (5.50) asks for :math:`o_{11} = o_{21}` and
        :math:`\\lambda > \\max(x_v, y_v)`. That is not the condition: with
        :math:`o_{11} = o_{21} = 0` and the workspace in front of the real left camera
        (:math:`y_v = -z_{C_l} < 0`), :math:`\\lambda - y_v > 0` and :math:`N > 0` hold as soon
        as :math:`x_v > -\\lambda`, so the binding bound is :math:`\\lambda > -\\min x_v`
        (virtual camera 2's plane), which :math:`\\lambda > \\max x_v` misses for a workspace
        off to the left. The exact condition of :meth:`margins` is checked instead: every
        vertex at least ``margin`` in front of both virtual cameras and at least ``margin``
        from the singular plane, on its side N > 0, and the virtual optical centres at least
        ``margin`` apart.

        Args:
            lower: the box's lower corner in the base frame [m].
            upper: its upper corner [m].
            transform_base_to_left: maps base coordinates to left-camera coordinates (the
                rig's placement, or a coarse estimate of it).
            margin: required clearance [m], ≥ 0.

        Returns:
            The margins, when the check passes.

        Raises:
            ConfigurationError: the box comes closer than ``margin`` to a virtual camera's
                plane or to the singular plane, or the virtual baseline is shorter than
                ``margin``; the message names the offending vertex and the smallest λ that
                passes with the same offsets.
        """
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ConfigurationError(f"margin must be finite and >= 0 m, got {margin!r}")
        m = self.margins(lower, upper, transform_base_to_left)
        problems = []
        X_v = m.vertices_virtual

        def placed(value: float, what: str) -> str:
            if value < 0.0:
                return f"{-value:.4g} m behind {what}"
            return f"only {value:.4g} m in front of {what}"

        if m.camera1 < margin:
            i = int(np.argmin(self.lam - X_v[:, 1]))
            problems.append(
                f"vertex X_v={np.round(X_v[i], 4).tolist()} is "
                f"{placed(m.camera1, 'virtual camera 1 (λ − y_v)')}"
            )
        if m.camera2 < margin:
            i = int(np.argmin(X_v[:, 0] + self.lam))
            problems.append(
                f"vertex X_v={np.round(X_v[i], 4).tolist()} is "
                f"{placed(m.camera2, 'virtual camera 2 (x_v + λ)')}"
            )
        centres = (
            f"(x_v, y_v) = (o11, λ) = ({self.o11:g}, {self.lam:g}) and (−λ, o21) = "
            f"({-self.lam:g}, {self.o21:g})"
        )
        if m.baseline < margin:
            problems.append(
                f"the virtual optical centres {centres} are {m.baseline:.4g} m apart: det J_v "
                "is (near) zero everywhere"
            )
        elif m.singular_plane < margin:
            i = int(np.argmin(self._N(X_v)))
            problems.append(
                f"vertex X_v={np.round(X_v[i], 4).tolist()} is "
                f"{placed(m.singular_plane, 'the plane where det J_v = 0')} (the plane through "
                f"the virtual optical centres {centres})"
            )
        if problems:
            problems[-1] += f" (margin {margin:g} m)"
            hint = self._smallest_lambda(lower, upper, transform_base_to_left, margin)
            advice = (
                f"; λ >= {math.ceil(hint * 1e3) / 1e3:g} m passes with these offsets"
                if hint is not None
                else "; no λ up to 1e4 m passes with these offsets"
            )
            raise ConfigurationError(
                f"virtual camera (fβ={self.f_beta:g} px, λ={self.lam:g} m, o11={self.o11:g}, "
                f"o21={self.o21:g}) does not keep J_v non-singular over the workspace box "
                f"{np.asarray(lower).tolist()}..{np.asarray(upper).tolist()} (base frame): "
                + "; ".join(problems)
                + advice
            )
        return m

    def _passes(
        self, lam: float, lower: npt.ArrayLike, upper: npt.ArrayLike, T: pin.SE3, margin: float
    ) -> bool:
        other = VirtualCamera(self.f_beta, lam, self.o11, self.o21, self.o22, self.cx, self.cy)
        m = other.margins(lower, upper, T)
        return (
            m.camera1 >= margin
            and m.camera2 >= margin
            and m.singular_plane >= margin
            and m.baseline >= margin
        )

    def _smallest_lambda(
        self, lower: npt.ArrayLike, upper: npt.ArrayLike, T: pin.SE3, margin: float
    ) -> float | None:
        hi = max(self.lam, 1e-3)
        while not self._passes(hi, lower, upper, T, margin):
            hi *= 2.0
            if hi > 1e4:
                return None
        lo = min(self.lam, hi / 2.0)
        if self._passes(lo, lower, upper, T, margin):
            return lo
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self._passes(mid, lower, upper, T, margin):
                hi = mid
            else:
                lo = mid
        return hi


__all__ = ["ROTATION_LEFT_TO_VIRTUAL", "VirtualCamera", "VirtualCameraMargins"]
