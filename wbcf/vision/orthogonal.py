"""Orthogonal cameras (§4.2): the composite model of two orthogonal cameras (4.7-4.23), a
rig of four that picks, at every update, two orthogonal cameras still seeing the target, and
its simulated sensor (:class:`OrthogonalSensor`: the markers' corners located by the pair in
use, frames a :class:`~wbcf.vision.FeatureTracker` reads as it reads a stereo rig's).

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
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.sim import MujocoPlant
from wbcf.vision.camera import PinholeCamera
from wbcf.vision.geometry import fit_rigid
from wbcf.vision.sensor import (
    FrameClock,
    Marker,
    MarkerView,
    Obstacle,
    PoseSource,
    StereoFrame,
    Visibility,
    check_sensor_settings,
)
from wbcf.vision.stereo import StereoRig
from wbcf.vision.virtual import composite_J_o, vector3

Array = npt.NDArray[np.float64]


def _rot2(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


#: The axes of camera 1 and camera 2 in :math:`O_v` that the composite model assumes (θ = 0):
#: the transposes of the maps from :math:`O_v` to each camera (see
#: :meth:`OrthogonalPair.transform_virtual_to_camera`).
_AXES1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_AXES2 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _angle(R: Array) -> float:
    """The rotation angle of a rotation matrix [rad]."""
    return float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))


def orthogonal_frame(R1: npt.ArrayLike, R2: npt.ArrayLike) -> tuple[Array, float]:
    """:math:`R_v^w` of two cameras (4.27-4.28) and how far they are from the orthogonal
    configuration [rad] (0: camera 1 looks along :math:`-y_v = -x_{c_2}` and both images' v
    axes are parallel).

    Args:
        R1, R2: the cameras' rotations (camera to world).
    """
    R1, R2 = np.asarray(R1, dtype=np.float64), np.asarray(R2, dtype=np.float64)
    rows = np.vstack((R1[:, 0], R2[:, 0], R2[:, 1]))  # R_v^w (4.28)
    U, _, Vt = np.linalg.svd(rows)
    R_vw = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    error = max(_angle(R_vw @ R1 @ _AXES1.T), _angle(R_vw @ R2 @ _AXES2.T))
    return R_vw, error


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
        x, y, z = vector3(X_v, "X_v")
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
        return composite_J_o(X_v, self.lam1, self.lam2, (self.o11, self.o21, self.o22))

    def jacobian(self, X_v: npt.ArrayLike) -> Array:
        """:math:`\\partial X_s / \\partial X_v`; :math:`R_\\alpha J_o` (4.17) for θ1 = 0.

        For θ1 ≠ 0, :math:`u_1` also varies through :math:`v_1` (the :math:`-\\gamma_2 v_1` of
        4.11), and that term is included.
        """
        x, y, z = vector3(X_v, "X_v")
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
        rhs = vector3(X_s, "X_s") - self.rho(v1)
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
        R_vw, error = orthogonal_frame(
            transform_camera1_to_world.rotation, transform_camera2_to_world.rotation
        )
        if error > tolerance:
            raise ConfigurationError(
                f"the cameras are not orthogonal as the composite model needs (off by "
                f"{math.degrees(error):.2f}°): camera 1 must look along −y_v = −x_c2 and both "
                "images' v axes must be parallel; swap the cameras if camera 1 is on the wrong "
                "side of camera 2"
            )
        o = vector3(origin, "origin")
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


def orthogonality_errors(rotations: Sequence[npt.ArrayLike]) -> dict[tuple[int, int], float]:
    """For each ordered pair of cameras (i, j), how far camera i as camera one and camera j as
    camera two are from the orthogonal configuration [rad] (:func:`orthogonal_frame`)."""
    return {
        (i, j): orthogonal_frame(rotations[i], rotations[j])[1]
        for i in range(len(rotations))
        for j in range(len(rotations))
        if i != j
    }


def unpaired(
    k: int, errors: dict[tuple[int, int], float], tolerance: float, name: str = "camera"
) -> str | None:
    """Why camera ``k`` is in no orthogonal pair (None if it is in one), from
    :func:`orthogonality_errors`."""
    others = sorted({j for i, j in errors if i == k})
    off = {j: min(errors[(k, j)], errors[(j, k)]) for j in others}
    if min(off.values(), default=math.inf) <= tolerance:
        return None
    listed = ", ".join(f"{math.degrees(e):.2f}° from {name} {j}" for j, e in off.items())
    return (
        f"{name} {k} is orthogonal to no other (tolerance {math.degrees(tolerance):.2f}°): "
        f"{listed}; two orthogonal cameras have perpendicular optical axes and parallel "
        "image v axes"
    )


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
        tolerance: how far two cameras may be from the orthogonal configuration [rad].

    Raises:
        ConfigurationError: fewer than two cameras; a camera in no orthogonal pair (the
            message gives, for each other camera, how far the two are from it); ``origin``
            not in front of both cameras of an orthogonal pair.
    """

    def __init__(
        self,
        cameras: Sequence[PinholeCamera],
        transforms_camera_to_world: Sequence[pin.SE3],
        origin: npt.ArrayLike = (0.0, 0.0, 0.0),
        noise_px: float = 0.0,
        seed: int | None = None,
        tolerance: float = math.radians(1.0),
    ) -> None:
        if len(cameras) != len(transforms_camera_to_world) or len(cameras) < 2:
            raise ConfigurationError("give at least two cameras, each with its pose")
        for k, camera in enumerate(cameras):
            if not isinstance(camera, PinholeCamera):
                raise ConfigurationError(
                    f"camera {k}: expected a PinholeCamera, got {type(camera).__name__}"
                )
        if not (math.isfinite(tolerance) and 0.0 < tolerance < math.pi / 4):
            raise ConfigurationError(f"tolerance must be in (0, π/4) rad, got {tolerance!r}")
        self.cameras = list(cameras)
        self.poses = list(transforms_camera_to_world)
        self.origin = vector3(origin, "origin")
        self.tolerance = float(tolerance)
        rotations = [np.asarray(T.rotation) for T in self.poses]
        errors = orthogonality_errors(rotations)
        self.pairs: dict[tuple[int, int], tuple[OrthogonalPair, pin.SE3]] = {}
        for (i, j), error in errors.items():
            if error > tolerance:
                continue
            try:
                self.pairs[(i, j)] = OrthogonalPair.from_cameras(
                    cameras[i], self.poses[i], cameras[j], self.poses[j], self.origin, tolerance
                )
            except ConfigurationError as exc:  # λ ≤ 0: the origin behind a camera
                raise ConfigurationError(
                    f"cameras {i} and {j} are orthogonal but the origin of O_v "
                    f"{self.origin.tolist()} is not in front of both ({exc})"
                ) from None
        for k in range(len(cameras)):
            why = unpaired(k, errors, tolerance)
            if why is not None:
                raise ConfigurationError(why)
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
        c = vector3(centre, "centre")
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

    def select(
        self, seen: Sequence[bool], current: tuple[int, int] | None
    ) -> tuple[int, int] | None:
        """The pair to use when camera k sees the target iff ``seen[k]``: ``current`` while
        both its cameras see it, else the first orthogonal pair that does (None if none)."""
        usable = [pair for pair in self.pairs if seen[pair[0]] and seen[pair[1]]]
        if current in usable:
            return current
        return usable[0] if usable else None

    def locate(self, pair: tuple[int, int], uv1: npt.ArrayLike, uv2: npt.ArrayLike) -> Array:
        """World positions (N, 3) [m] of points seen at ``uv1`` (N, 2) by the pair's camera one
        and ``uv2`` by its camera two (4.20-4.23, 4.30)."""
        model, T_world_v = self.pairs[pair]
        a = np.atleast_2d(np.asarray(uv1, dtype=np.float64))
        b = np.atleast_2d(np.asarray(uv2, dtype=np.float64))
        X_v = np.array([model.position(p, q) for p, q in zip(a, b, strict=True)])
        return np.asarray(X_v @ np.asarray(T_world_v.rotation).T + T_world_v.translation)

    def measure(
        self, point_world: npt.ArrayLike, obstacles: Sequence[Obstacle] = ()
    ) -> OrthogonalMeasurement:
        """Observe a target point with the four cameras and locate it with two orthogonal ones."""
        point = vector3(point_world, "point_world")
        pixels = [self._observe(k, point, obstacles) for k in range(len(self.cameras))]
        seen = tuple(p is not None for p in pixels)
        self.current = self.select(seen, self.current)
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


# ---------------------------------------------------------------------------------- sensor
@dataclass(frozen=True, eq=False)
class OrthogonalView(MarkerView):
    """One marker as an orthogonal rig locates it: its corners' pixels in every camera, the
    pair used and the pose fitted to the corners it located.

    ``pixels_left`` and ``pixels_right`` are the pixels of the pair's camera one and camera two
    (NaN without a pair); :attr:`complete`, :meth:`pose_in_left` and :meth:`corners_left` give
    the located marker (in the rig's reference camera frame), so a
    :class:`~wbcf.vision.FeatureTracker` (``refine=False``) reads it as it reads a stereo view.

    Attributes:
        pixels: per camera, the corners' pixels (4, 2) [px], NaN where not seen.
        visibility: per camera, a :class:`~wbcf.vision.Visibility` code per corner, (K, 4).
        pair: the pair (camera one, camera two) used, or None if no orthogonal pair saw all
            four corners.
        corners_reference: the located corners in the reference camera frame (4, 3) [m], NaN
            without a pair.
        pose: the marker's pose fitted to them (marker to reference camera), or None.
    """

    pixels: Array = field(default_factory=lambda: np.zeros((0, 4, 2)))
    visibility: npt.NDArray[np.int_] = field(default_factory=lambda: np.zeros((0, 4), int))
    pair: tuple[int, int] | None = None
    corners_reference: Array = field(default_factory=lambda: np.full((4, 3), np.nan))
    pose: pin.SE3 | None = None

    @property
    def complete(self) -> bool:
        """Whether an orthogonal pair saw all four corners (the marker is located)."""
        return self.pose is not None

    @property
    def seen(self) -> tuple[bool, ...]:
        """Per camera, whether it sees all four corners."""
        return tuple(bool(np.all(v == Visibility.SEEN)) for v in self.visibility)

    def corners_left(self, rig: StereoRig | None = None) -> Array:
        """The located corners in the reference camera frame [m] (``rig`` is not used)."""
        return self.corners_reference.copy()

    def pose_in_left(self, rig: StereoRig | None = None) -> pin.SE3 | None:
        """The located marker's pose in the reference camera frame (``rig`` is not used)."""
        return None if self.pose is None else self.pose.copy()


class OrthogonalSensor(FrameClock):
    """Simulated observation of markers by an :class:`OrthogonalRig` (§4.2.3, Appendix B.1).

    Every camera projects each marker's four corners (pinhole, Gaussian pixel noise); a
    corner is not seen behind a camera, outside its image, or when the segment from the
    camera's centre to it crosses an obstacle or one of the plant's visible geoms. The
    corners are points seen from every side (coloured balls, as Appendix B's cubes, not a
    printed square: no back-facing rule). At each frame the rig keeps, per marker, the pair in
    use while both its cameras see all four corners, and otherwise switches to the first pair
    that does (:meth:`OrthogonalRig.select`); that pair locates the corners in the world
    (4.20-4.23, 4.30) and the marker's pose is fitted to them. Frames come at ``rate``,
    ``latency_frames`` late, as :class:`~wbcf.vision.MarkerSensor`'s do.

    Args:
        rig: the calibrated cameras (their poses are the truth and the calibration: the rig
            is not moved).
        markers: the markers to observe (unique names).
        reference: the camera whose frame the located poses are given in (the tracker's
            "left" frame).
        noise_px, rate, latency_frames, obstacles, plant, min_depth, occlusion_margin, seed:
            as :class:`~wbcf.vision.MarkerSensor`'s.
    """

    def __init__(
        self,
        rig: OrthogonalRig,
        markers: Sequence[Marker],
        *,
        reference: int = 0,
        noise_px: float = 0.0,
        rate: float = 30.0,
        latency_frames: int = 1,
        obstacles: Sequence[Obstacle] = (),
        plant: MujocoPlant | None = None,
        min_depth: float = 0.01,
        occlusion_margin: float = 1e-3,
        seed: int | None = None,
    ) -> None:
        if not isinstance(rig, OrthogonalRig):
            raise ConfigurationError(f"rig must be an OrthogonalRig, got {type(rig).__name__}")
        check_sensor_settings(markers, noise_px, rate, latency_frames)
        if reference not in range(len(rig.cameras)):
            raise ConfigurationError(
                f"reference must be a camera index in [0, {len(rig.cameras) - 1}], got "
                f"{reference!r}"
            )
        self.rig = rig
        self.markers: dict[str, Marker] = {m.name: m for m in markers}
        self.reference = int(reference)
        self.noise_px = float(noise_px)
        self.rate = float(rate)
        self.latency_frames = int(latency_frames)
        self.obstacles = tuple(obstacles)
        self.plant = plant
        self.min_depth = float(min_depth)
        self.occlusion_margin = float(occlusion_margin)
        self._seed = seed
        self.reset()

    @property
    def transform_left_to_world(self) -> pin.SE3:
        """The reference camera's pose in the world (its calibration)."""
        return self.rig.poses[self.reference].copy()

    def reset(self) -> None:
        """Forget pending frames and the pairs in use; restart the noise from the seed."""
        self._rng = np.random.default_rng(self._seed)
        self._restart_clock()
        self.current: dict[str, tuple[int, int] | None] = dict.fromkeys(self.markers)

    def _occluded(self, origin: Array, corner: Array) -> bool:
        length = float(np.linalg.norm(corner - origin))
        if length == 0.0:
            return False
        s_max = 1.0 - self.occlusion_margin / length
        if any(o.hit(origin, corner) < s_max for o in self.obstacles):
            return True
        if self.plant is not None:
            geom = np.full(1, -1, dtype=np.int32)
            s = mujoco.mj_ray(
                self.plant.model, self.plant.data, origin, corner - origin, None, True, -1, geom
            )
            if 0.0 <= s < s_max:
                return True
        return False

    def capture(self, t: float, source: PoseSource = None) -> StereoFrame:
        """Observe the markers now (no latency) and locate them."""
        if self.plant is not None:
            self.plant.forward()
        rig, K = self.rig, len(self.rig.cameras)
        T_ref = self.rig.poses[self.reference]
        views: dict[str, MarkerView] = {}
        for marker in self.markers.values():
            T = marker.transform_to_world(source)
            corners = marker.corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
            noise = self._rng.normal(scale=self.noise_px, size=(K, 4, 2))
            pixels = np.full((K, 4, 2), np.nan)
            visibility = np.full((K, 4), int(Visibility.SEEN))
            for k, (camera, pose) in enumerate(zip(rig.cameras, rig.poses, strict=True)):
                X = (corners - np.asarray(pose.translation)) @ np.asarray(pose.rotation)
                visibility[k, X[:, 2] <= self.min_depth] = Visibility.BEHIND_CAMERA
                with np.errstate(divide="ignore", invalid="ignore"):
                    uv = np.column_stack(
                        (
                            camera.fx * X[:, 0] / X[:, 2] + camera.cx,
                            camera.fy * X[:, 1] / X[:, 2] + camera.cy,
                        )
                    )
                inside = camera.in_image(np.nan_to_num(uv, nan=-1.0, posinf=-1.0, neginf=-1.0))
                visibility[k, (visibility[k] == Visibility.SEEN) & ~inside] = (
                    Visibility.OUTSIDE_IMAGE
                )
                centre = np.asarray(pose.translation)
                for i in np.flatnonzero(visibility[k] == Visibility.SEEN):
                    if self._occluded(centre, corners[i]):
                        visibility[k, i] = Visibility.OCCLUDED
                seen = visibility[k] == Visibility.SEEN
                pixels[k, seen] = uv[seen] + noise[k, seen]
            complete = [bool(np.all(v == Visibility.SEEN)) for v in visibility]
            pair = rig.select(complete, self.current[marker.name])
            self.current[marker.name] = pair
            located, pose_ref = np.full((4, 3), np.nan), None
            left = right = np.full((4, 2), np.nan)
            v_left = v_right = np.full(4, int(Visibility.OCCLUDED))
            if pair is not None:
                one, two = pair
                world = rig.locate(pair, pixels[one], pixels[two])
                located = (world - np.asarray(T_ref.translation)) @ np.asarray(T_ref.rotation)
                fit = fit_rigid(marker.corners, located)
                pose_ref = pin.SE3(fit.R, fit.t)
                left, right = pixels[one], pixels[two]
                v_left, v_right = visibility[one], visibility[two]
            views[marker.name] = OrthogonalView(
                marker=marker,
                rig=None,  # type: ignore[arg-type]  # no stereo rig: the pose is located
                pixels_left=left.copy(),
                pixels_right=right.copy(),
                visibility_left=np.asarray(v_left).copy(),
                visibility_right=np.asarray(v_right).copy(),
                pixels=pixels,
                visibility=visibility,
                pair=pair,
                corners_reference=located,
                pose=pose_ref,
            )
        return StereoFrame(
            index=math.floor(t * self.rate + 1e-9),
            t_capture=float(t),
            t_available=float(t) + self.latency_frames / self.rate,
            views=views,
        )


__all__ = [
    "OrthogonalMeasurement",
    "OrthogonalPair",
    "OrthogonalRig",
    "OrthogonalSensor",
    "OrthogonalView",
    "orthogonal_frame",
    "orthogonality_errors",
    "unpaired",
]
