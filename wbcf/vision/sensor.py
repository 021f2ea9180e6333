"""A simulated AR-marker stereo sensor: 4 corners per marker, noise, 30 Hz, latency, occlusion.

Each :class:`Marker` is a square whose four corners lie in its frame's xy plane, printed face
towards +z (ArUco's convention: corners top-left, top-right, bottom-right, bottom-left, i.e.
:math:`(-s/2, s/2)`, :math:`(s/2, s/2)`, :math:`(s/2, -s/2)`, :math:`(-s/2, -s/2)`). A marker
is attached to a robot frame (the TX90's ``flange``) or fixed in the world (a target).

:class:`MarkerSensor` projects the corners into both cameras of a :class:`StereoRig` placed at
a pose in the world that only the sensor knows (the controller does not), adds Gaussian pixel
noise, optionally rounds to integer pixels, and delivers frames at ``rate`` with a latency of
whole frames. A corner that the camera could not see is reported as not seen, with a reason
(:class:`Visibility`), and NaN pixels; it is never guessed:

* behind the camera (depth below ``min_depth``),
* the marker seen from behind or at a grazing angle (beyond ``max_view_angle``), a marker
  detector cannot read it,
* out of the image,
* hidden: the segment from the optical centre to the corner crosses an obstacle
  (:class:`BoxObstacle`, :class:`SphereObstacle`) or, if a MuJoCo plant is given, one of its
  visible geoms (``mujoco.mj_ray``).
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, FrameNotFound, NotFoundError, WbcfError
from wbcf.robot import Robot
from wbcf.sim import MujocoPlant
from wbcf.vision.geometry import fit_rigid, skew
from wbcf.vision.stereo import StereoRig

Array = npt.NDArray[np.float64]

#: What the marker poses come from: the robot model (updated with the true state), the
#: simulated plant, or explicit world poses by marker name.
PoseSource = Robot | MujocoPlant | Mapping[str, pin.SE3] | None


class Visibility(enum.IntEnum):
    """Why a corner is, or is not, seen by a camera."""

    SEEN = 0
    BEHIND_CAMERA = 1
    BACK_FACING = 2
    OUTSIDE_IMAGE = 3
    OCCLUDED = 4


def _se3(value: pin.SE3, what: str) -> pin.SE3:
    if not isinstance(value, pin.SE3):
        raise ConfigurationError(f"{what} must be a pinocchio.SE3, got {type(value).__name__}")
    return value


# ---------------------------------------------------------------------------------- markers
@dataclass(frozen=True, eq=False)
class Marker:
    """A square AR marker.

    Args:
        name: unique name of the marker.
        size: side length of the printed square [m].
        frame: robot frame (pinocchio frame of :class:`wbcf.Robot`, or MuJoCo site / body of
            the plant) the marker is fixed to; None: fixed in the world.
        placement: the marker's pose in ``frame`` (maps marker coordinates to frame
            coordinates), or in the world if ``frame`` is None.
    """

    name: str
    size: float
    frame: str | None = None
    placement: pin.SE3 = field(default_factory=pin.SE3.Identity)

    def __post_init__(self) -> None:
        if not (math.isfinite(float(self.size)) and self.size > 0.0):
            raise ConfigurationError(f"marker {self.name!r}: size must be > 0 m, got {self.size!r}")
        _se3(self.placement, f"marker {self.name!r}: placement")

    @property
    def corners(self) -> Array:
        """The 4 corners in the marker frame [m], shape (4, 3), ArUco order."""
        h = 0.5 * self.size
        return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])

    def transform_to_world(self, source: PoseSource = None) -> pin.SE3:
        """The marker's pose in the world (maps marker coordinates to world coordinates).

        Args:
            source: for a marker on a robot frame: a :class:`wbcf.Robot` updated with the
                state to observe, or a :class:`wbcf.MujocoPlant` (its current state; the
                frame is a site or a body of the plant), or a mapping from marker names to
                world poses. Ignored for a world-fixed marker unless it is a mapping that
                holds this marker.
        """
        if isinstance(source, Mapping) and self.name in source:
            return _se3(source[self.name], f"pose of marker {self.name!r}")
        if self.frame is None:
            return self.placement
        if isinstance(source, Robot):
            return source.transform(self.frame) * self.placement
        if isinstance(source, MujocoPlant):
            return _plant_frame(source, self.frame) * self.placement
        raise ConfigurationError(
            f"marker {self.name!r} is on frame {self.frame!r}: its pose needs a Robot, a "
            f"MujocoPlant or a mapping with its name, got {type(source).__name__}"
        )

    def jacobian(self, robot: Robot) -> Array:
        """World-aligned Jacobian (6 × nv) of the marker frame: its origin and its rotation.

        :math:`v_m = v_f + \\omega \\times r`, :math:`r = R_f p`: rows 0-2 are
        :math:`J_{lin} - [r]_\\times J_{ang}`, rows 3-5 :math:`J_{ang}` of the parent frame.
        """
        if self.frame is None:
            raise ConfigurationError(f"marker {self.name!r} is fixed in the world: no Jacobian")
        J = robot.jacobian(self.frame)
        r = robot.rotation(self.frame) @ self.placement.translation
        return np.vstack((J[:3] - skew(r) @ J[3:], J[3:]))


def _plant_frame(plant: MujocoPlant, name: str) -> pin.SE3:
    """Pose in the world of a site (or else a body) of the plant, at its current state."""
    plant.forward()
    m, d = plant.model, plant.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
    if site >= 0:
        return pin.SE3(d.site_xmat[site].reshape(3, 3).copy(), d.site_xpos[site].copy())
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    if body >= 0:
        return pin.SE3(d.xmat[body].reshape(3, 3).copy(), d.xpos[body].copy())
    names = [m.site(i).name for i in range(m.nsite)] + [m.body(i).name for i in range(m.nbody)]
    raise FrameNotFound(name, names, where="the plant's sites and bodies")


# ---------------------------------------------------------------------------------- obstacles
@dataclass(frozen=True, eq=False)
class BoxObstacle:
    """An opaque box in the world.

    Args:
        center: centre in the world [m].
        half_extents: half side lengths along the box's axes [m].
        rotation: the box's axes in the world (maps box coordinates to world); identity if
            omitted.
    """

    center: npt.ArrayLike
    half_extents: npt.ArrayLike
    rotation: npt.ArrayLike | None = None

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=np.float64)
        h = np.asarray(self.half_extents, dtype=np.float64)
        R = np.eye(3) if self.rotation is None else np.asarray(self.rotation, dtype=np.float64)
        if c.shape != (3,) or h.shape != (3,) or R.shape != (3, 3) or np.any(h <= 0.0):
            raise ConfigurationError(
                "box obstacle: center (3,), half_extents (3,) > 0 and rotation (3, 3) expected"
            )
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_extents", h)
        object.__setattr__(self, "rotation", R)

    def hit(self, origin: Array, end: Array) -> float:
        """Smallest s in [0, 1] with origin + s (end − origin) in the box, or inf (slabs)."""
        R = np.asarray(self.rotation)
        o = R.T @ (origin - np.asarray(self.center))
        d = R.T @ (end - origin)
        h = np.asarray(self.half_extents)
        s_in, s_out = 0.0, 1.0
        for k in range(3):
            if abs(d[k]) < 1e-300:
                if abs(o[k]) > h[k]:
                    return math.inf
                continue
            s1, s2 = (-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]
            s_in, s_out = max(s_in, min(s1, s2)), min(s_out, max(s1, s2))
            if s_in > s_out:
                return math.inf
        return s_in


@dataclass(frozen=True, eq=False)
class SphereObstacle:
    """An opaque sphere in the world.

    Args:
        center: centre in the world [m].
        radius: radius [m].
    """

    center: npt.ArrayLike
    radius: float

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=np.float64)
        if c.shape != (3,) or not self.radius > 0.0:
            raise ConfigurationError("sphere obstacle: center (3,) and radius > 0 expected")
        object.__setattr__(self, "center", c)

    def hit(self, origin: Array, end: Array) -> float:
        """Smallest s in [0, 1] with origin + s (end − origin) in the sphere, or inf."""
        d = end - origin
        m = origin - np.asarray(self.center)
        a, b, c = d @ d, 2.0 * (m @ d), m @ m - self.radius**2
        if c <= 0.0:
            return 0.0  # the segment starts inside
        disc = b * b - 4.0 * a * c
        if disc < 0.0 or a == 0.0:
            return math.inf
        s = (-b - math.sqrt(disc)) / (2.0 * a)
        return s if 0.0 <= s <= 1.0 else math.inf


Obstacle = BoxObstacle | SphereObstacle


# ---------------------------------------------------------------------------------- frames
@dataclass(frozen=True, eq=False)
class MarkerView:
    """One marker in one stereo frame.

    Attributes:
        marker: the marker.
        rig: the rig that took the frame (intrinsics and left-to-right transform).
        pixels_left: corner pixels in the left image, shape (4, 2) [px], NaN where not seen.
        pixels_right: the same in the right image.
        visibility_left: a :class:`Visibility` code per corner, shape (4,).
        visibility_right: the same for the right camera.
    """

    marker: Marker
    rig: StereoRig
    pixels_left: Array
    pixels_right: Array
    visibility_left: npt.NDArray[np.int_]
    visibility_right: npt.NDArray[np.int_]

    @property
    def name(self) -> str:
        return self.marker.name

    @property
    def seen_left(self) -> npt.NDArray[np.bool_]:
        """Per corner, whether the left camera sees it."""
        return np.asarray(self.visibility_left == Visibility.SEEN)

    @property
    def seen_right(self) -> npt.NDArray[np.bool_]:
        """Per corner, whether the right camera sees it."""
        return np.asarray(self.visibility_right == Visibility.SEEN)

    @property
    def complete(self) -> bool:
        """Whether all 4 corners are seen by both cameras (what a marker detector needs)."""
        return bool(self.seen_left.all() and self.seen_right.all())

    def corners_left(self, rig: StereoRig | None = None) -> Array:
        """Triangulated corners in the left camera frame [m], shape (4, 3); NaN if unseen.

        Args:
            rig: the rig model to triangulate with (e.g. with erroneous intrinsics); the
                frame's own rig if omitted.
        """
        return (rig or self.rig).triangulate(self.pixels_left, self.pixels_right)

    def pose_in_left(self, rig: StereoRig | None = None) -> pin.SE3 | None:
        """The marker's pose in the left camera frame (marker to left), or None if incomplete.

        The marker model's corners are fitted to the triangulated ones by SVD
        (:func:`~wbcf.vision.geometry.fit_rigid`); the translation is the marker centre
        (the mean of the four triangulated corners).
        """
        if not self.complete:
            return None
        fit = fit_rigid(self.marker.corners, self.corners_left(rig))
        return pin.SE3(fit.R, fit.t)

    def center_left(self, rig: StereoRig | None = None) -> Array | None:
        """The marker centre in the left camera frame [m], or None if incomplete."""
        pose = self.pose_in_left(rig)
        return None if pose is None else np.array(pose.translation)


@dataclass(frozen=True, eq=False)
class StereoFrame:
    """One stereo image pair, as delivered by :class:`MarkerSensor`.

    Attributes:
        index: frame number (``floor(t_capture · rate)``).
        t_capture: simulated time the images were taken [s].
        t_available: time from which the frame is delivered (capture + latency) [s].
        views: one :class:`MarkerView` per marker, by name.
    """

    index: int
    t_capture: float
    t_available: float
    views: Mapping[str, MarkerView]

    def __getitem__(self, name: str) -> MarkerView:
        try:
            return self.views[name]
        except KeyError:
            raise NotFoundError(name, list(self.views), where="the stereo frame") from None


# ---------------------------------------------------------------------------------- sensor
class FrameClock:
    """The frame timing of a simulated camera system: a frame captured at the first
    :meth:`update` of each period of ``1 / rate`` and delivered ``latency_frames / rate``
    later. A sensor sets ``rate`` and ``latency_frames``, calls :meth:`_restart_clock` when it
    resets and implements :meth:`capture`."""

    rate: float
    latency_frames: int

    def _restart_clock(self) -> None:
        """Forget pending frames."""
        self._queue: deque[StereoFrame] = deque()
        self._latest: StereoFrame | None = None
        self._next_index: int | None = None
        self._last_t = -math.inf

    def capture(self, t: float, source: PoseSource = None) -> StereoFrame:
        """One frame now (no latency, no frame timing)."""
        raise NotImplementedError

    def update(self, t: float, source: PoseSource = None) -> StereoFrame | None:
        """The newest frame available at time t, capturing a new one when one is due.

        Call it every control tick with the current time and state. A frame is captured at
        the first call in each period of ``1 / rate`` and delivered ``latency_frames /
        rate`` later. Before the first delivery it returns None.

        Args:
            t: simulated time [s], non-decreasing between calls (call ``reset`` to start
                over).
            source: the state to observe (see :meth:`Marker.transform_to_world`).

        Raises:
            WbcfError: time went backwards.
        """
        t = float(t)
        if t < self._last_t:
            raise WbcfError(
                f"{type(self).__name__}.update: time went backwards ({t} s after "
                f"{self._last_t} s); call reset() to start over"
            )
        self._last_t = t
        index = math.floor(t * self.rate + 1e-9)
        if self._next_index is None or index >= self._next_index:
            self._queue.append(self.capture(t, source))
            self._next_index = index + 1
        while self._queue and self._queue[0].t_available <= t + 1e-12:
            self._latest = self._queue.popleft()
        return self._latest


def check_sensor_settings(
    markers: Sequence[Marker], noise_px: float, rate: float, latency_frames: int
) -> None:
    """The settings every marker sensor checks: unique marker names (at least one), a finite
    noise >= 0 px, a finite rate > 0 Hz, an integer latency >= 0 frames."""
    names = [m.name for m in markers]
    if len(set(names)) != len(names) or not names:
        raise ConfigurationError(f"markers need unique names (at least one), got {names}")
    if not (math.isfinite(noise_px) and noise_px >= 0.0):
        raise ConfigurationError(f"noise_px must be finite and >= 0 px, got {noise_px!r}")
    if not (math.isfinite(rate) and rate > 0.0):
        raise ConfigurationError(f"rate must be finite and > 0 Hz, got {rate!r}")
    if int(latency_frames) != latency_frames or latency_frames < 0:
        raise ConfigurationError(f"latency_frames must be an integer >= 0, got {latency_frames!r}")


class MarkerSensor(FrameClock):
    """Simulated stereo observation of AR markers.

    Args:
        rig: the stereo rig (intrinsics, left-to-right transform).
        markers: the markers to observe (unique names).
        transform_left_to_world: the true pose of the left camera in the world (maps
            left-camera coordinates to world coordinates); unknown to the controller, changed
            with :meth:`move_rig`.
        noise_px: standard deviation of the Gaussian pixel noise [px], per coordinate.
        quantize: round the (noisy) pixels to integers.
        rate: frame rate [Hz].
        latency_frames: whole frames between capture and delivery (≥ 0).
        obstacles: opaque boxes and spheres in the world.
        plant: if given, the plant's visible geoms occlude too (``mujoco.mj_ray``; the plant
            must be at the state being observed).
        exclude_body: a plant body whose geoms never occlude (e.g. a marker plate).
        max_view_angle: largest angle between the marker's normal and the direction to the
            camera at which it can be read [rad], in (0, π/2].
        min_depth: a corner closer than this along the optical axis counts as behind the
            camera [m].
        occlusion_margin: an obstacle this close to the corner along the ray does not count
            (the surface the marker is printed on) [m].
        seed: seed of the noise generator (the sensor is deterministic given it).
    """

    def __init__(
        self,
        rig: StereoRig,
        markers: Sequence[Marker],
        transform_left_to_world: pin.SE3,
        *,
        noise_px: float = 0.0,
        quantize: bool = False,
        rate: float = 30.0,
        latency_frames: int = 1,
        obstacles: Sequence[Obstacle] = (),
        plant: MujocoPlant | None = None,
        exclude_body: str | None = None,
        max_view_angle: float = math.radians(80.0),
        min_depth: float = 0.01,
        occlusion_margin: float = 1e-3,
        seed: int | None = None,
    ) -> None:
        check_sensor_settings(markers, noise_px, rate, latency_frames)
        if not 0.0 < max_view_angle <= math.pi / 2:
            raise ConfigurationError(
                f"max_view_angle must be in (0, π/2] rad, got {max_view_angle!r}"
            )
        for obstacle in obstacles:
            if not isinstance(obstacle, BoxObstacle | SphereObstacle):
                raise ConfigurationError(
                    "obstacles must be BoxObstacle or SphereObstacle, got "
                    f"{type(obstacle).__name__}"
                )
        self.rig = rig
        self.markers: dict[str, Marker] = {m.name: m for m in markers}
        self.noise_px = float(noise_px)
        self.quantize = bool(quantize)
        self.rate = float(rate)
        self.latency_frames = int(latency_frames)
        self.obstacles = tuple(obstacles)
        self.plant = plant
        self.max_view_angle = float(max_view_angle)
        self.min_depth = float(min_depth)
        self.occlusion_margin = float(occlusion_margin)
        self._exclude_body = -1
        if exclude_body is not None:
            if plant is None:
                raise ConfigurationError("exclude_body needs a plant")
            self._exclude_body = mujoco.mj_name2id(
                plant.model, mujoco.mjtObj.mjOBJ_BODY, exclude_body
            )
            if self._exclude_body < 0:
                m = plant.model
                raise NotFoundError(
                    exclude_body, [m.body(i).name for i in range(m.nbody)], "the plant's bodies"
                )
        self._seed = seed
        self._transform_left_to_world = _se3(transform_left_to_world, "transform_left_to_world")
        self.reset()

    # ------------------------------------------------------------------ rig placement
    @property
    def transform_left_to_world(self) -> pin.SE3:
        """The true pose of the left camera in the world (simulation truth)."""
        return self._transform_left_to_world.copy()

    def move_rig(self, transform_left_to_world: pin.SE3) -> None:
        """Put the rig at a new pose (as a person moving the tripod would); frames already
        captured are still delivered."""
        self._transform_left_to_world = _se3(transform_left_to_world, "transform_left_to_world")

    def reset(self) -> None:
        """Forget pending frames and restart the noise generator from the seed."""
        self._rng = np.random.default_rng(self._seed)
        self._restart_clock()

    # ------------------------------------------------------------------ observation
    def capture(self, t: float, source: PoseSource = None) -> StereoFrame:
        """Take one image pair now (no latency, no frame timing).

        Args:
            t: simulated time, stamped on the frame [s].
            source: where the marker poses come from (see :meth:`Marker.transform_to_world`).
        """
        T_world_left = self._transform_left_to_world
        T_world_right = T_world_left * self.rig.transform_left_to_right.inverse()
        cameras = (
            (self.rig.left, T_world_left.inverse(), T_world_left.translation),
            (self.rig.right, T_world_right.inverse(), T_world_right.translation),
        )
        views = {}
        if self.plant is not None:
            self.plant.forward()
        for marker in self.markers.values():
            T_world_marker = marker.transform_to_world(source)
            corners_world = marker.corners @ T_world_marker.rotation.T + T_world_marker.translation
            noise = self._rng.normal(scale=self.noise_px, size=(2, 4, 2))
            out = []
            for k, (camera, T_cam_world, centre) in enumerate(cameras):
                T_cam_marker = T_cam_world * T_world_marker
                X = corners_world @ T_cam_world.rotation.T + T_cam_world.translation
                visibility = np.full(4, int(Visibility.SEEN))
                visibility[X[:, 2] <= self.min_depth] = Visibility.BEHIND_CAMERA
                p = T_cam_marker.translation
                normal = T_cam_marker.rotation[:, 2]
                distance = float(np.linalg.norm(p))
                if distance == 0.0 or -(normal @ p) / distance < math.cos(self.max_view_angle):
                    visibility[visibility == Visibility.SEEN] = Visibility.BACK_FACING
                uv = camera.project(X)
                outside = ~camera.in_image(np.nan_to_num(uv, nan=-1.0, posinf=-1.0, neginf=-1.0))
                visibility[(visibility == Visibility.SEEN) & outside] = Visibility.OUTSIDE_IMAGE
                for i in np.flatnonzero(visibility == Visibility.SEEN):
                    if self._occluded(centre, corners_world[i]):
                        visibility[i] = Visibility.OCCLUDED
                uv = uv + noise[k]
                if self.quantize:
                    uv = np.round(uv)
                uv[visibility != Visibility.SEEN] = np.nan
                out.append((uv, visibility))
            views[marker.name] = MarkerView(
                marker=marker,
                rig=self.rig,
                pixels_left=out[0][0],
                pixels_right=out[1][0],
                visibility_left=out[0][1],
                visibility_right=out[1][1],
            )
        index = math.floor(t * self.rate + 1e-9)
        return StereoFrame(
            index=index,
            t_capture=float(t),
            t_available=float(t) + self.latency_frames / self.rate,
            views=views,
        )

    def _occluded(self, origin: Array, corner: Array) -> bool:
        """Whether something opaque lies on the segment from the optical centre to the corner."""
        length = float(np.linalg.norm(corner - origin))
        if length == 0.0:
            return False
        s_max = 1.0 - self.occlusion_margin / length
        for obstacle in self.obstacles:
            if obstacle.hit(origin, corner) < s_max:
                return True
        if self.plant is not None:
            geom = np.full(1, -1, dtype=np.int32)
            s = mujoco.mj_ray(
                self.plant.model,
                self.plant.data,
                np.asarray(origin, dtype=np.float64),
                np.asarray(corner - origin, dtype=np.float64),
                None,
                True,
                self._exclude_body,
                geom,
            )
            if 0.0 <= s < s_max:
                return True
        return False


__all__ = [
    "BoxObstacle",
    "FrameClock",
    "Marker",
    "MarkerSensor",
    "MarkerView",
    "Obstacle",
    "PoseSource",
    "SphereObstacle",
    "StereoFrame",
    "Visibility",
]
