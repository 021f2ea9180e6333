"""Orthogonal cameras (§4.2): the composite model of two orthogonal cameras (4.7-4.23) and a
rig of four that picks, at every update, two orthogonal cameras still seeing the target.

Two cameras around a reference frame :math:`O_v` (Fig. 4.2): camera 1 at
:math:`(o_{11}, \\lambda_1, o_{12})` looking along :math:`-y_v`, its image axes along
:math:`x_v, z_v` rotated by :math:`\\theta_1` about its optical axis; camera 2 at
:math:`(-\\lambda_2, o_{21}, o_{22})` looking along :math:`+x_v`, its image axes along
:math:`y_v, z_v` rotated by :math:`\\theta_2` (4.7, 4.9):

.. math::

    \\begin{bmatrix}u_1\\\\v_1\\end{bmatrix} = \\frac{\\alpha_1 R(\\theta_1)}{\\lambda_1 - y_v}
        \\begin{bmatrix}x_v - o_{11}\\\\z_v - o_{12}\\end{bmatrix} + c_1, \\qquad
    \\begin{bmatrix}u_2\\\\v_2\\end{bmatrix} = \\frac{\\alpha_2 R(\\theta_2)}{x_v + \\lambda_2}
        \\begin{bmatrix}y_v - o_{21}\\\\z_v - o_{22}\\end{bmatrix} + c_2.

The 3D pixel position is :math:`X_s = [u_1, u_2, v_2]` (4.15), with
:math:`u_1 = \\gamma_1 \\bar x_v - \\gamma_2 v_1 + \\gamma_3` (4.10-4.14). Inversion (4.20-4.23):
:math:`\\bar X_v = R_\\alpha^{-1}(X_s - \\rho)`, then the linear system (4.22) gives
:math:`X_v`. For :math:`\\theta_1 = \\theta_2 = 0`, :math:`\\dot X_s = R_\\alpha J_o \\dot X_v`
(4.16-4.18).

(4.15) prints :math:`\\bar x_v = (x_v - o_{11})/(y_v + \\lambda_1)` and (4.18) a term
:math:`y_v o_{21}`: typos of :math:`(x_v - o_{11})/(\\lambda_1 - y_v)` (4.7) and
:math:`y_v - o_{21}`; the forms here are those of (4.7), (4.9) and (4.16).

Calibrated cameras in a world frame give :math:`O_v` (4.24-4.30): its axes are
:math:`x_v = x_{c_1}`, :math:`y_v = x_{c_2}`, :math:`z_v = y_{c_2}` (4.27-4.28), so
:math:`X_w = R_w^v X_v` (+ the origin of :math:`O_v` in the world).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError
from wbcf.vision.camera import PinholeCamera
from wbcf.vision.sensor import Obstacle

Array = npt.NDArray[np.float64]


def _rot2(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _vector3(x: npt.ArrayLike, what: str) -> Array:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,):
        raise ShapeError(f"{what}: expected shape (3,), got {a.shape}")
    return a


@dataclass(frozen=True)
class OrthogonalPair:
    """The composite camera model of two orthogonal cameras (4.7-4.23).

    Args:
        camera1, camera2: intrinsics (:math:`\\alpha_i = \\mathrm{diag}(f_{x_i}, f_{y_i})`,
            principal points; distortion ignored: pixels are ideal pinhole pixels).
        lam1, lam2: :math:`\\lambda_1, \\lambda_2`, distances of the cameras from
            :math:`O_v` along their optical axes [m].
        o11, o12: camera 1's optical-centre offsets along :math:`x_v, z_v` [m].
        o21, o22: camera 2's along :math:`y_v, z_v` [m].
        theta1, theta2: rotations of the cameras about their optical axes [rad].
    """

    camera1: PinholeCamera
    camera2: PinholeCamera
    lam1: float
    lam2: float
    o11: float = 0.0
    o12: float = 0.0
    o21: float = 0.0
    o22: float = 0.0
    theta1: float = 0.0
    theta2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lam1", "lam2"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ConfigurationError(f"{name} must be finite and > 0 [m]")
        if abs(math.cos(self.theta1)) < 1e-6:
            raise ConfigurationError("theta1 = ±π/2: u1 no longer measures x_v (γ1 infinite)")

    # ------------------------------------------------------------------ constants
    @property
    def gammas(self) -> tuple[float, float, float]:
        """:math:`\\gamma_1, \\gamma_2, \\gamma_3` (4.12-4.14)."""
        c1 = self.camera1
        g1 = c1.fx / math.cos(self.theta1)
        g2 = c1.fx / c1.fy * math.tan(self.theta1)
        return g1, g2, c1.cx + c1.cy * g2

    @property
    def R_alpha(self) -> Array:
        """:math:`R_\\alpha = \\mathrm{blockdiag}(\\gamma_1, \\alpha_2 R(\\theta_2))` (4.15)."""
        R = np.zeros((3, 3))
        R[0, 0] = self.gammas[0]
        R[1:, 1:] = np.diag([self.camera2.fx, self.camera2.fy]) @ _rot2(self.theta2)
        return R

    def rho(self, v1: float) -> Array:
        """:math:`\\rho = [\\gamma_3 - \\gamma_2 v_1, c_{x_2}, c_{y_2}]` (4.15)."""
        _, g2, g3 = self.gammas
        return np.array([g3 - g2 * v1, self.camera2.cx, self.camera2.cy])

    # ------------------------------------------------------------------ cameras
    def transform_virtual_to_camera(self, which: int) -> pin.SE3:
        """Maps :math:`O_v` coordinates to camera ``which``'s (1 or 2) OpenCV frame."""
        if which == 1:
            c, s = math.cos(self.theta1), math.sin(self.theta1)
            A = np.array([[c, 0.0, -s], [s, 0.0, c], [0.0, -1.0, 0.0]])
            centre = np.array([self.o11, self.lam1, self.o12])
        elif which == 2:
            c, s = math.cos(self.theta2), math.sin(self.theta2)
            A = np.array([[0.0, c, -s], [0.0, s, c], [1.0, 0.0, 0.0]])
            centre = np.array([-self.lam2, self.o21, self.o22])
        else:
            raise ConfigurationError(f"camera must be 1 or 2, got {which!r}")
        return pin.SE3(A, -A @ centre)

    def project(self, X_v: npt.ArrayLike) -> tuple[Array, Array]:
        """Pixels (4.7, 4.9) of a point of :math:`O_v` in camera 1 and camera 2 [px]."""
        x, y, z = _vector3(X_v, "X_v")
        a1 = np.diag([self.camera1.fx, self.camera1.fy]) @ _rot2(self.theta1)
        a2 = np.diag([self.camera2.fx, self.camera2.fy]) @ _rot2(self.theta2)
        uv1 = a1 @ np.array([x - self.o11, z - self.o12]) / (self.lam1 - y)
        uv2 = a2 @ np.array([y - self.o21, z - self.o22]) / (x + self.lam2)
        return (
            uv1 + np.array([self.camera1.cx, self.camera1.cy]),
            uv2 + np.array([self.camera2.cx, self.camera2.cy]),
        )

    @staticmethod
    def pixel_position(uv1: npt.ArrayLike, uv2: npt.ArrayLike) -> Array:
        """:math:`X_s = [u_1, u_2, v_2]` (4.15) [px]."""
        a, b = np.asarray(uv1, dtype=np.float64), np.asarray(uv2, dtype=np.float64)
        return np.array([a[0], b[0], b[1]])

    def features(self, X_v: npt.ArrayLike) -> Array:
        """:math:`X_s` of a point of :math:`O_v` [px]."""
        return self.pixel_position(*self.project(X_v))

    # ------------------------------------------------------------------ Jacobian
    def J_o(self, X_v: npt.ArrayLike) -> Array:
        """:math:`J_o` (4.18): the derivative of :math:`\\bar X_v` (4.19) by :math:`X_v`."""
        x, y, z = _vector3(X_v, "X_v")
        d1, d2 = self.lam1 - y, x + self.lam2
        return np.array(
            [
                [1.0 / d1, (x - self.o11) / d1**2, 0.0],
                [-(y - self.o21) / d2**2, 1.0 / d2, 0.0],
                [-(z - self.o22) / d2**2, 0.0, 1.0 / d2],
            ]
        )

    def jacobian(self, X_v: npt.ArrayLike) -> Array:
        """:math:`\\partial X_s / \\partial X_v`; :math:`R_\\alpha J_o` (4.17) for θ1 = 0.

        For θ1 ≠ 0, :math:`u_1` also varies through :math:`v_1` (the :math:`-\\gamma_2 v_1` of
        4.11), and that term is included.
        """
        x, y, z = _vector3(X_v, "X_v")
        J = self.R_alpha @ self.J_o(X_v)
        if self.theta1 != 0.0:
            d1 = self.lam1 - y
            dx1 = np.array([1.0 / d1, (x - self.o11) / d1**2, 0.0])
            dz1 = np.array([0.0, (z - self.o12) / d1**2, 1.0 / d1])
            s, c = math.sin(self.theta1), math.cos(self.theta1)
            dv1 = self.camera1.fy * (s * dx1 + c * dz1)
            J[0] = J[0] - self.gammas[1] * dv1
        return J

    # ------------------------------------------------------------------ inversion
    def offset_position(self, X_s: npt.ArrayLike, v1: float) -> Array:
        """:math:`\\bar X_v = R_\\alpha^{-1}(X_s - \\rho)` (4.20)."""
        rhs = _vector3(X_s, "X_s") - self.rho(v1)
        return np.asarray(np.linalg.solve(self.R_alpha, rhs), dtype=np.float64)

    def position(self, uv1: npt.ArrayLike, uv2: npt.ArrayLike) -> Array:
        """:math:`X_v` of the point seen at ``uv1`` by camera 1 and ``uv2`` by camera 2 (4.23)."""
        uv1 = np.asarray(uv1, dtype=np.float64)
        X_s = self.pixel_position(uv1, uv2)
        xb, yb, zb = self.offset_position(X_s, float(uv1[1]))
        A = np.array([[1.0, xb, 0.0], [-yb, 1.0, 0.0], [-zb, 0.0, 1.0]])
        b = np.array(
            [xb * self.lam1 + self.o11, yb * self.lam2 + self.o21, zb * self.lam2 + self.o22]
        )
        return np.linalg.solve(A, b)

    # ------------------------------------------------------------------ calibrated cameras
    @classmethod
    def from_cameras(
        cls,
        camera1: PinholeCamera,
        transform_camera1_to_world: pin.SE3,
        camera2: PinholeCamera,
        transform_camera2_to_world: pin.SE3,
        origin: npt.ArrayLike = (0.0, 0.0, 0.0),
        tolerance: float = math.radians(1.0),
    ) -> tuple[OrthogonalPair, pin.SE3]:
        """The model of two calibrated cameras, and :math:`O_v`'s pose in the world (4.24-4.30).

        :math:`O_v` has its origin at ``origin`` (world) and the axes
        :math:`x_v = x_{c_1}`, :math:`y_v = x_{c_2}`, :math:`z_v = y_{c_2}` (4.27-4.28), so
        :math:`X_w = R_w^v X_v + \\text{origin}` (4.30). θ1 = θ2 = 0 (4.16).

        Raises:
            ConfigurationError: the cameras are not in the orthogonal configuration (camera
                1 looking along :math:`-y_v`, both image v axes along :math:`z_v`) within
                ``tolerance`` [rad].
        """
        R1 = np.asarray(transform_camera1_to_world.rotation)
        R2 = np.asarray(transform_camera2_to_world.rotation)
        rows = np.vstack((R1[:, 0], R2[:, 0], R2[:, 1]))  # R_v^w (4.28)
        U, _, Vt = np.linalg.svd(rows)
        R_vw = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
        # the cameras' axes in O_v that the model assumes (θ = 0): the transposes of the maps
        # from O_v to each camera (see transform_virtual_to_camera)
        expected1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        expected2 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        error = max(
            float(np.linalg.norm(pin.log3(R_vw @ R1 @ expected1.T))),
            float(np.linalg.norm(pin.log3(R_vw @ R2 @ expected2.T))),
        )
        if error > tolerance:
            raise ConfigurationError(
                f"the cameras are not orthogonal as the composite model needs (off by "
                f"{math.degrees(error):.2f}°): camera 1 must look along −y_v = −x_c2 and both "
                "images' v axes must be parallel; swap the cameras if camera 1 is on the wrong "
                "side of camera 2"
            )
        o = _vector3(origin, "origin")
        c1 = R_vw @ (np.asarray(transform_camera1_to_world.translation) - o)
        c2 = R_vw @ (np.asarray(transform_camera2_to_world.translation) - o)
        pair = cls(
            camera1,
            camera2,
            lam1=float(c1[1]),
            lam2=float(-c2[0]),
            o11=float(c1[0]),
            o12=float(c1[2]),
            o21=float(c2[1]),
            o22=float(c2[2]),
        )
        return pair, pin.SE3(R_vw.T, o)


@dataclass(frozen=True)
class OrthogonalMeasurement:
    """One update of the four-camera rig.

    Attributes:
        pair: (camera one, camera two) indices of the selected cameras, or None if no
            orthogonal pair sees the target.
        position: the target in the world [m] (NaN if not seen).
        position_virtual: in the selected pair's :math:`O_v` [m].
        pixel_position: :math:`X_s` [px].
        seen: per camera, whether it sees the target.
    """

    pair: tuple[int, int] | None
    position: Array
    position_virtual: Array
    pixel_position: Array
    seen: tuple[bool, ...]


class OrthogonalRig:
    """Four calibrated cameras around the workspace, two orthogonal ones used at a time (§4.2.3).

    Each ordered pair (i, j) in the orthogonal configuration (camera i looking along
    :math:`-x_{c_j}`, images' v axes parallel: "camera one on the positive side of camera
    two") gets its composite model at construction. :meth:`measure` keeps the pair in use
    while both its cameras see the target and otherwise switches to the first pair that does.

    Args:
        cameras: intrinsics of each camera.
        transforms_camera_to_world: each camera's calibrated pose in the world.
        origin: origin of every :math:`O_v` in the world [m].
        noise_px: Gaussian pixel noise [px]; seed: its seed.

    Raises:
        ConfigurationError: fewer than two cameras, or no orthogonal pair among them.
    """

    def __init__(
        self,
        cameras: Sequence[PinholeCamera],
        transforms_camera_to_world: Sequence[pin.SE3],
        origin: npt.ArrayLike = (0.0, 0.0, 0.0),
        noise_px: float = 0.0,
        seed: int | None = None,
    ) -> None:
        if len(cameras) != len(transforms_camera_to_world) or len(cameras) < 2:
            raise ConfigurationError("give at least two cameras, each with its pose")
        self.cameras = list(cameras)
        self.poses = list(transforms_camera_to_world)
        self.origin = _vector3(origin, "origin")
        self.pairs: dict[tuple[int, int], tuple[OrthogonalPair, pin.SE3]] = {}
        for i in range(len(cameras)):
            for j in range(len(cameras)):
                if i == j:
                    continue
                try:
                    self.pairs[(i, j)] = OrthogonalPair.from_cameras(
                        cameras[i], self.poses[i], cameras[j], self.poses[j], self.origin
                    )
                except ConfigurationError:
                    continue
        if not self.pairs:
            raise ConfigurationError("no two cameras are in the orthogonal configuration")
        self.noise_px = float(noise_px)
        self._rng = np.random.default_rng(seed)
        self.current: tuple[int, int] | None = None

    @classmethod
    def ring(
        cls,
        camera: PinholeCamera,
        centre: npt.ArrayLike,
        radius: float,
        noise_px: float = 0.0,
        seed: int | None = None,
    ) -> OrthogonalRig:
        """Four cameras at azimuths 0°, 90°, 180°, 270° around ``centre``, at its height,
        ``radius`` from it, looking at it horizontally with upright images (Fig. 4.6);
        :math:`O_v` at the centre."""
        c = _vector3(centre, "centre")
        poses = []
        for k in range(4):
            phi = k * math.pi / 2
            z = -np.array([math.cos(phi), math.sin(phi), 0.0])
            y = np.array([0.0, 0.0, -1.0])
            poses.append(pin.SE3(np.column_stack((np.cross(y, z), y, z)), c - radius * z))
        return cls([camera] * 4, poses, origin=c, noise_px=noise_px, seed=seed)

    def _observe(self, k: int, point: Array, obstacles: Sequence[Obstacle]) -> Array | None:
        camera, T = self.cameras[k], self.poses[k]
        X = T.inverse().act(point)
        if X[2] <= 0.01:
            return None
        uv = np.array([camera.fx * X[0] / X[2] + camera.cx, camera.fy * X[1] / X[2] + camera.cy])
        if not camera.in_image(uv)[0]:
            return None
        centre = np.asarray(T.translation)
        if any(o.hit(centre, point) < 1.0 - 1e-6 for o in obstacles):
            return None
        if self.noise_px > 0.0:
            uv = uv + self._rng.normal(scale=self.noise_px, size=2)
        return uv

    def measure(
        self, point_world: npt.ArrayLike, obstacles: Sequence[Obstacle] = ()
    ) -> OrthogonalMeasurement:
        """Observe a target point with the four cameras and locate it with two orthogonal ones."""
        point = _vector3(point_world, "point_world")
        pixels = [self._observe(k, point, obstacles) for k in range(len(self.cameras))]
        seen = tuple(p is not None for p in pixels)
        usable = [pair for pair in self.pairs if seen[pair[0]] and seen[pair[1]]]
        if self.current not in usable:
            self.current = usable[0] if usable else None
        nan = np.full(3, np.nan)
        if self.current is None:
            return OrthogonalMeasurement(None, nan, nan, nan, seen)
        i, j = self.current
        model, T_world_v = self.pairs[self.current]
        uv1, uv2 = pixels[i], pixels[j]
        assert uv1 is not None and uv2 is not None
        X_v = model.position(uv1, uv2)
        return OrthogonalMeasurement(
            self.current, T_world_v.act(X_v), X_v, model.pixel_position(uv1, uv2), seen
        )


__all__ = ["OrthogonalMeasurement", "OrthogonalPair", "OrthogonalRig"]
