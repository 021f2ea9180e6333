"""Teaching by showing (§7.3.1): a demonstration moved by hand, recorded as the stereo
features the sensor delivered, and the smooth desired features a replay follows.

A :class:`Demonstration` is a hand path of a square marker: segments of minimum-jerk motion
(:func:`minimum_jerk`: :math:`s(u) = 10u^3 - 15u^4 + 6u^5`, zero velocity and acceleration
at both ends, the profile of a human reaching movement) with rests between them. A segment
moves straight (:class:`Straight`: the position along a line, the rotation along the geodesic
between two orientations) or over a sphere (:class:`OverSphere`: the marker lies on the
surface, its normal turning about an axis through the centre, turned about the normal on
the way). :func:`table_and_sphere` makes §7.3.1's: two orthogonal straight lines on a table
and a curve over a sphere, translation and rotation mixed, drawn anew for each seed.

:func:`record` films it with a :class:`~wbcf.vision.MarkerSensor` (its pixel noise, the
corners it does not see: behind the props, read at a grazing angle, outside the image) and a
detector that misses frames now and then (``miss_rate``, bursts of a few frames: motion
blur, a hand in the way). The :class:`Recording` holds, per frame, the corner pixels of both
cameras as the teaching interface saved them: where the marker was not detected, the last
good sample (§7.3.1: "it saves the last available data"), flagged as not fresh. It also holds
the demonstration's true pose (the simulation's ground truth, for scoring only).

:class:`ReplayTrajectory` turns a recording into desired features for a replay: each fresh
sample is measured as the replaying task measures its own marker (the same scheme, rig model
and pose refinement: taught features must come from the same measurement), the angles
unwrapped, and a local quadratic regression with Gaussian weights (width ``window``) gives
the features at any time and, by differences of that smooth curve, their velocity and
acceleration. The regression is zero-phase (the whole recording is known before the
replay): it removes the pixel noise without the lag of a causal filter. Gaps of missed
frames up to ``max_gap`` are bridged by the samples around them; in a longer gap the held
sample counts, so the replay waits where the teacher's marker was last seen.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.vision.sensor import Marker, MarkerSensor, MarkerView, Visibility

Array = npt.NDArray[np.float64]


def minimum_jerk(u: npt.ArrayLike) -> Array:
    """The minimum-jerk profile :math:`10u^3 - 15u^4 + 6u^5` of u clipped to [0, 1]."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return np.asarray(u**3 * (10.0 + u * (-15.0 + 6.0 * u)))


# ---------------------------------------------------------------------------- the hand path
@dataclass(frozen=True)
class Straight:
    """From one pose to another: the position on the line between them, the rotation on the
    geodesic (both at the same fraction); equal poses: a rest.

    Args:
        start, end: the marker's poses (marker to world).
        duration: [s].
    """

    start: pin.SE3
    end: pin.SE3
    duration: float

    def at(self, s: float) -> pin.SE3:
        R0 = np.asarray(self.start.rotation)
        turn = pin.log3(R0.T @ np.asarray(self.end.rotation))
        p0, p1 = np.asarray(self.start.translation), np.asarray(self.end.translation)
        return pin.SE3(R0 @ pin.exp3(s * turn), p0 + s * (p1 - p0))


@dataclass(frozen=True)
class OverSphere:
    """On a sphere's surface: the marker's normal (its z axis) turns from ``start``'s by
    ``angle`` about ``axis`` (through the centre, perpendicular to the normal), and the marker
    turns by ``twist`` about its normal on the way.

    Args:
        center: the sphere's centre (world) [m]; radius: [m].
        start: the marker's rotation at the start (marker to world); its z axis is the
            normal where it starts.
        axis: unit vector (world) the normal turns about.
        angle: how far [rad]; twist: [rad]; duration: [s].
    """

    center: Array
    radius: float
    start: Array
    axis: Array
    angle: float
    twist: float
    duration: float

    def at(self, s: float) -> pin.SE3:
        turn = pin.exp3(s * self.angle * np.asarray(self.axis))
        R = turn @ np.asarray(self.start) @ pin.exp3(np.array([0.0, 0.0, s * self.twist]))
        return pin.SE3(R, np.asarray(self.center) + self.radius * R[:, 2])


Segment = Straight | OverSphere


@dataclass(frozen=True)
class Prop:
    """A prop of the teaching scene the sensor sees (it hides the marker behind it): a box
    (``half_extents``) or a sphere (``radius``)."""

    kind: str
    center: Array
    size: Array


@dataclass(frozen=True)
class Demonstration:
    """A hand path: segments, each a minimum-jerk motion over its duration, one after the
    other; ``names`` says what each is (for plots and reports).

    Attributes:
        segments: the motions, in order.
        names: one per segment ("line 1", "rest", ...).
        props: what the teaching scene has besides the marker (the table, the sphere).
    """

    segments: tuple[Segment, ...]
    names: tuple[str, ...]
    props: tuple[Prop, ...] = ()

    def __post_init__(self) -> None:
        if not self.segments or len(self.names) != len(self.segments):
            raise ConfigurationError("a demonstration needs segments, one name each")
        for segment in self.segments:
            if not (math.isfinite(segment.duration) and segment.duration > 0.0):
                raise ConfigurationError(f"a segment's duration must be > 0 s: {segment!r}")

    @property
    def starts(self) -> Array:
        """Start time of each segment [s]."""
        return np.concatenate(([0.0], np.cumsum([s.duration for s in self.segments])[:-1]))

    @property
    def duration(self) -> float:
        return float(sum(s.duration for s in self.segments))

    def pose(self, t: float) -> pin.SE3:
        """The marker's true pose at t [s] (marker to world); before 0 its start, after the
        end its end."""
        starts = self.starts
        k = int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1))
        segment = self.segments[k]
        u = (t - starts[k]) / segment.duration
        return segment.at(float(minimum_jerk(u)))

    def segment_at(self, t: float) -> str:
        starts = self.starts
        k = int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1))
        return self.names[k]


def _yaw(angle: float) -> Array:
    return np.asarray(pin.rpy.rpyToMatrix(0.0, 0.0, angle))


def table_and_sphere(
    seed: int,
    *,
    start: Sequence[float] = (0.55, -0.25),
    table_height: float = 0.3,
    line_length: float = 0.18,
    sphere_center: Sequence[float] = (0.72, 0.17),
    sphere_radius: float = 0.1,
    arc: float = math.radians(80.0),
    speed: float = 0.08,
    turn: float = math.radians(25.0),
    yaw: float = math.radians(90.0),
    rest: float = 0.4,
    spread: float = 0.15,
) -> Demonstration:
    """§7.3.1's demonstration, drawn for a seed: the marker lies on a table (face up) at
    ``start``, slides along +y for ``line_length`` while it turns by up to ``turn`` about its
    normal, rests, slides along +x (orthogonal) turning back, rests, is lifted onto the side
    of a sphere standing on the table, and goes over its top along a curve (its normal turning
    by ``arc`` about the world x axis, twisting about itself), then rests.

    The seed draws the lengths, turns and durations within ``spread`` (relative) of the
    nominal ones; each segment's duration gives a mean speed of about ``speed`` (the peak of a
    minimum-jerk profile is 1.875 times its mean).

    Args:
        start: the first line's start on the table, x, y (world) [m].
        table_height: the table top's height [m].
        line_length: nominal length of each line [m].
        sphere_center: the sphere's centre, x, y (it stands on the table) [m].
        sphere_radius: [m]; arc: the curve's angle over it [rad].
        speed: mean speed of a motion [m/s]; turn: nominal turn about the normal [rad].
        yaw: the marker's heading on the table where it starts (its x axis from the world's
            x, about the vertical) [rad].
        rest: nominal rest between motions [s]; spread: relative spread of the draws.
    """
    if not 0.0 <= spread < 1.0:
        raise ConfigurationError(f"spread must be in [0, 1), got {spread!r}")
    if not (speed > 0.0 and line_length > 0.0 and sphere_radius > 0.0 and rest > 0.0):
        raise ConfigurationError("speed, line_length, sphere_radius and rest must be > 0")
    rng = np.random.default_rng(seed)

    def draw(value: float) -> float:
        return float(value * (1.0 + spread * rng.uniform(-1.0, 1.0)))

    z = table_height
    p0 = np.array([start[0], start[1], z])
    R0 = _yaw(yaw)
    a = pin.SE3(R0, p0)
    b = pin.SE3(_yaw(yaw - draw(turn)), p0 + np.array([0.0, draw(line_length), 0.0]))
    yaw_c = yaw + draw(turn) * (1.0 if rng.uniform() < 0.5 else -1.0) * 0.5
    c = pin.SE3(_yaw(yaw_c), b.translation + np.array([draw(line_length), 0.0, 0.0]))
    center = np.array([sphere_center[0], sphere_center[1], z + sphere_radius])
    half = 0.5 * draw(arc)
    # the curve starts on the sphere's -y side, the normal tilted by half the arc
    R_on = pin.exp3(np.array([half, 0.0, 0.0])) @ _yaw(yaw_c)
    on = pin.SE3(R_on, center + sphere_radius * R_on[:, 2])
    # the hand lifts the marker and lays it on the sphere along its normal
    hover = pin.SE3(R_on, center + (sphere_radius + 0.1) * R_on[:, 2])
    twist = draw(turn) * (1.0 if rng.uniform() < 0.5 else -1.0)

    def moving(start_: pin.SE3, end_: pin.SE3) -> float:
        distance = float(np.linalg.norm(end_.translation - start_.translation))
        return max(draw(distance / speed), 0.8)

    def still(pose: pin.SE3) -> Straight:
        return Straight(pose, pose, draw(rest))

    arc_length = sphere_radius * 2.0 * half
    segments: list[Segment] = [
        still(a),
        Straight(a, b, moving(a, b)),
        still(b),
        Straight(b, c, moving(b, c)),
        still(c),
        Straight(c, hover, moving(c, hover)),
        Straight(hover, on, moving(hover, on)),
        still(on),
        OverSphere(
            center,
            sphere_radius,
            R_on,
            np.array([1.0, 0.0, 0.0]),
            -2.0 * half,
            twist,
            max(draw(arc_length / speed), 0.8),
        ),
    ]
    end = segments[-1].at(1.0)
    segments.append(still(end))
    names = (
        "rest",
        "line 1",
        "rest",
        "line 2",
        "rest",
        "lift",
        "onto the sphere",
        "rest",
        "curve",
        "rest",
    )
    table = Prop(
        "box",
        np.array([start[0] + 0.1, start[1] + 0.2, z - 0.02]),
        np.array([0.35, 0.45, 0.0199]),
    )
    sphere = Prop("sphere", center, np.array([sphere_radius - 0.002]))
    return Demonstration(tuple(segments), names, (table, sphere))


# ---------------------------------------------------------------------------- the recording
@dataclass
class Recording:
    """What the teaching interface saved, one row per frame, and the truth beside it.

    Attributes:
        t: capture time of each frame [s], (N,).
        pixels_left, pixels_right: the four corners' pixels, (N, 4, 2) [px]; where the
            marker was not detected, the last good sample's.
        fresh: whether the frame's sample is its own (the marker detected), (N,).
        marker_size: the demonstration marker's side [m].
        truth_t: times of the ground truth [s], (M,); truth_position (M, 3) [m] and
            truth_rotation (M, 3, 3): the demonstration's true marker pose (world).
        segment: the demonstration's segment name at each truth time, (M,).
    """

    t: Array
    pixels_left: Array
    pixels_right: Array
    fresh: npt.NDArray[np.bool_]
    marker_size: float
    truth_t: Array
    truth_position: Array
    truth_rotation: Array
    segment: npt.NDArray[np.str_] = field(default_factory=lambda: np.array([], dtype=str))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @property
    def dropout_fraction(self) -> float:
        """The fraction of frames whose sample is a held one."""
        return float(1.0 - np.mean(self.fresh)) if len(self.fresh) else 0.0

    def truth(self, t: float) -> pin.SE3:
        """The demonstration's true pose at t [s] (the nearest truth sample)."""
        k = int(np.clip(np.searchsorted(self.truth_t, t), 0, len(self.truth_t) - 1))
        if k > 0 and abs(self.truth_t[k - 1] - t) < abs(self.truth_t[k] - t):
            k -= 1
        return pin.SE3(self.truth_rotation[k], self.truth_position[k])

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(
            path,
            t=self.t,
            pixels_left=self.pixels_left,
            pixels_right=self.pixels_right,
            fresh=self.fresh,
            marker_size=np.float64(self.marker_size),
            truth_t=self.truth_t,
            truth_position=self.truth_position,
            truth_rotation=self.truth_rotation,
            segment=self.segment,
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> Recording:
        try:
            with np.load(path, allow_pickle=False) as data:
                items = {key: data[key] for key in data.files}
        except (OSError, ValueError) as error:
            raise ConfigurationError(f"{path}: not a recording ({error})") from None
        missing = {f.name for f in cls.__dataclass_fields__.values()} - set(items)
        if missing:
            raise ConfigurationError(f"{path}: not a recording (no {sorted(missing)})")
        items["marker_size"] = float(items["marker_size"])
        items["fresh"] = items["fresh"].astype(bool)
        return cls(**items)


def record(
    demonstration: Demonstration,
    sensor: MarkerSensor,
    marker: Marker,
    *,
    miss_rate: float = 0.0,
    miss_frames: int = 3,
    seed: int = 0,
    truth_rate: float = 500.0,
) -> Recording:
    """Film a demonstration: a frame at each of the sensor's periods over the demonstration
    (the sensor's noise and visibility), the detector missing the marker in bursts (each frame
    after the first starts one with probability ``miss_rate``, lasting 1 to ``miss_frames``
    frames); a frame
    without the marker complete in both images keeps the last good sample.

    Args:
        sensor: the rig, at its pose; its markers must include ``marker`` (by name); the
            props are added to its obstacles while it records.
        marker: the demonstration's marker (fixed in the world: its pose is the hand's).
        truth_rate: rate of the ground truth kept beside [Hz].

    Raises:
        ConfigurationError: the marker is not seen in the first frame (nothing to hold).
    """
    from wbcf.vision.sensor import BoxObstacle, SphereObstacle

    if not 0.0 <= miss_rate < 1.0:
        raise ConfigurationError(f"miss_rate must be in [0, 1), got {miss_rate!r}")
    if marker.name not in sensor.markers:
        raise ConfigurationError(f"the sensor does not observe marker {marker.name!r}")
    rng = np.random.default_rng(seed)
    obstacles = sensor.obstacles
    sensor.obstacles = tuple(obstacles) + tuple(
        BoxObstacle(p.center, p.size) if p.kind == "box" else SphereObstacle(p.center, p.size[0])
        for p in demonstration.props
    )
    n = math.floor(demonstration.duration * sensor.rate) + 1
    times = np.arange(n) / sensor.rate
    left = np.full((n, 4, 2), np.nan)
    right = np.full((n, 4, 2), np.nan)
    fresh = np.zeros(n, dtype=bool)
    missing = 0
    try:
        for k, t in enumerate(times):
            frame = sensor.capture(float(t), {marker.name: demonstration.pose(float(t))})
            view = frame[marker.name]
            if k > 0 and missing == 0 and rng.uniform() < miss_rate:
                missing = int(rng.integers(1, miss_frames + 1))
            detected = view.complete and missing == 0
            missing = max(missing - 1, 0)
            if detected:
                left[k], right[k], fresh[k] = view.pixels_left, view.pixels_right, True
            elif k == 0:
                raise ConfigurationError(
                    f"the rig does not see the demonstration's marker where it starts "
                    f"(left {view.visibility_left.tolist()}, right "
                    f"{view.visibility_right.tolist()}; 0 = seen)"
                )
            else:
                left[k], right[k] = left[k - 1], right[k - 1]
    finally:
        sensor.obstacles = obstacles
    truth_t = np.arange(math.floor(demonstration.duration * truth_rate) + 1) / truth_rate
    poses = [demonstration.pose(float(t)) for t in truth_t]
    return Recording(
        t=times,
        pixels_left=left,
        pixels_right=right,
        fresh=fresh,
        marker_size=marker.size,
        truth_t=truth_t,
        truth_position=np.array([np.asarray(p.translation) for p in poses]),
        truth_rotation=np.array([np.asarray(p.rotation) for p in poses]),
        segment=np.array([demonstration.segment_at(float(t)) for t in truth_t]),
    )


# ---------------------------------------------------------------------------- the replay
def local_quadratic(t: Array, y: Array, weight: Array, grid: Array, window: float) -> Array:
    """The values at ``grid`` of a local quadratic regression of samples y(t) (N, d) with
    Gaussian weights of width ``window`` [s] times ``weight`` (N,) (0 leaves a sample out).

    Returns:
        (len(grid), d).
    """
    if not (math.isfinite(window) and window > 0.0):
        raise ConfigurationError(f"window must be > 0 s, got {window!r}")
    out = np.empty((len(grid), y.shape[1]))
    chunk = 512
    for i in range(0, len(grid), chunk):
        g = grid[i : i + chunk]
        d = t[None, :] - g[:, None]  # (G, N)
        w = weight[None, :] * np.exp(-0.5 * (d / window) ** 2)
        w[np.abs(d) > 4.0 * window] = 0.0
        powers = np.stack((np.ones_like(d), d, d * d), axis=-1)  # (G, N, 3)
        A = np.einsum("gn,gni,gnj->gij", w, powers, powers)
        b = np.einsum("gn,gni,nd->gid", w, powers, y)
        A += 1e-12 * np.eye(3)
        out[i : i + chunk] = np.linalg.solve(A, b)[:, 0, :]
    return out


class ReplayTrajectory:
    """The desired features of a replay (see the module docstring), on a grid of step dt.

    Args:
        recording: what was taught.
        measure: the replaying task's measurement of a view: ``tracker.measure`` of a
            :class:`~wbcf.vision.FeatureTracker` (pose in the left frame, features), or None
            when a corner is not seen.
        marker: a marker of the recording's size (the view's geometry).
        rig: the rig model the views carry.
        angle_rows: the feature rows that are angles (unwrapped before the regression).
        dt: grid step [s]; window: the regression's width [s]; max_gap: gaps of missed
            frames up to this are bridged [s].

    Attributes:
        t: the grid [s]; s, velocity, acceleration: (len(t), dim); position: the desired
            marker centre in the left frame (len(t), 3) [m], for reports.
    """

    def __init__(
        self,
        recording: Recording,
        measure: Any,
        marker: Marker,
        rig: Any,
        angle_rows: Sequence[int],
        *,
        dt: float,
        window: float = 0.1,
        max_gap: float = 0.5,
    ) -> None:
        period = float(np.median(np.diff(recording.t))) if len(recording.t) > 1 else 0.0
        if not window >= period:
            raise ConfigurationError(
                f"window must be at least the recording's frame period ({period:.4f} s), got "
                f"{window!r} s: a narrower regression has fewer than three samples"
            )
        seen = np.zeros(4, dtype=np.int_) + int(Visibility.SEEN)
        rows, positions, rotations = [], [], []
        for left, right in zip(recording.pixels_left, recording.pixels_right, strict=True):
            view = MarkerView(marker, rig, left, right, seen, seen)
            measured = measure(view)
            if measured is None:
                raise ConfigurationError("a recorded sample has a corner that was not seen")
            pose, features = measured
            rows.append(features)
            positions.append(np.asarray(pose.translation))
            rotations.append(np.asarray(pose.rotation))
        s = np.asarray(rows, dtype=np.float64)
        angle_rows = list(angle_rows)
        if angle_rows:
            s[:, angle_rows] = np.unwrap(s[:, angle_rows], axis=0)
        weight = self._weights(recording, max_gap)
        y = np.hstack((s, np.asarray(positions)))
        t0 = recording.t[0]
        self.t = np.arange(0.0, recording.t[-1] - t0 + 0.5 * dt, dt)
        fit = local_quadratic(recording.t - t0, y, weight, self.t, window)
        self.dim = s.shape[1]
        self.s = fit[:, : self.dim]
        self.position = fit[:, self.dim :]
        self.velocity = np.gradient(self.s, dt, axis=0)
        self.acceleration = np.gradient(self.velocity, dt, axis=0)
        self.dt = float(dt)
        self.raw_t = recording.t - t0
        self.raw_s = s
        self._rotations = np.asarray(rotations)

    @staticmethod
    def _weights(recording: Recording, max_gap: float) -> Array:
        """1 for fresh samples and for held ones in a gap longer than max_gap, else 0."""
        weight = recording.fresh.astype(np.float64)
        k, n = 0, len(weight)
        while k < n:
            if recording.fresh[k]:
                k += 1
                continue
            end = k
            while end < n and not recording.fresh[end]:
                end += 1
            if recording.t[min(end, n - 1)] - recording.t[k - 1] > max_gap or end == n:
                weight[k:end] = 1.0
            k = end
        return weight

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def index(self, tau: float) -> int:
        return int(np.clip(round(tau / self.dt), 0, len(self.t) - 1))

    def at(self, tau: float) -> tuple[Array, Array, Array]:
        """Features, velocity and acceleration at replay time tau [s] (held before 0 and
        after the end, at rest)."""
        k = self.index(tau)
        if tau < 0.0 or tau > self.duration:
            return self.s[k].copy(), np.zeros(self.dim), np.zeros(self.dim)
        return self.s[k].copy(), self.velocity[k].copy(), self.acceleration[k].copy()


__all__ = [
    "Demonstration",
    "OverSphere",
    "Prop",
    "Recording",
    "ReplayTrajectory",
    "Straight",
    "local_quadratic",
    "minimum_jerk",
    "record",
    "table_and_sphere",
]
