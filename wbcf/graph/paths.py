"""Motion generators for task targets: spiral search, rectangle wiping, straight line.

A path gives, at a time t [s] since it started, a displacement of the target from where the
frame was when it started (world frame), its velocity and acceleration, and says when it is done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Param, declare

Array = npt.NDArray[np.float64]
#: A path's displacement, velocity and acceleration, each as 3 Python floats (see
#: :func:`sample_floats`).
Floats = tuple[list[float], list[float], list[float]]


def _arrays(floats: Floats) -> tuple[Array, Array, Array]:
    offset, velocity, acceleration = floats
    return np.array(offset), np.array(velocity), np.array(acceleration)


def plane_axes(normal: Array) -> tuple[Array, Array]:
    """Unit axes u, v of the plane normal to ``normal`` (u, v, n right-handed): the axes the
    paths are laid out on."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


@dataclass
class SpiralPath:
    """Archimedean spiral r = b θ (b = pitch / 2π) in the plane normal to ``normal``, run at a
    constant speed along the curve, out to ``max_radius``.

    The angular rate is v / √(r² + b²) (arc length per radian), bounded by ``max_rate`` near the
    centre, where it would otherwise be v / b (250 rad/s for a 0.5 mm pitch at 20 mm/s).

    Args:
        pitch: distance between turns [m] (for a peg search: the diametral clearance).
        speed: speed along the spiral [m/s].
        max_radius: where the search ends [m].
        normal: normal of the search plane (world frame).
        max_rate: bound on the angular rate [rad/s].
    """

    pitch: float
    speed: float
    max_radius: float
    normal: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    max_rate: float = 4 * math.pi

    def __post_init__(self) -> None:
        SPIRAL.check_numbers(self)
        u, v = plane_axes(self.normal)
        self._uv = list(zip(u.tolist(), v.tolist(), strict=True))  # per axis (see point)
        self._b = self.pitch / (2 * math.pi)
        self.theta, self._t = 0.0, 0.0

    @property
    def radius(self) -> float:
        return self._b * self.theta

    def rate(self, theta: float | None = None) -> float:
        """Angular rate at an angle (default: the current one) [rad/s]."""
        theta = self.theta if theta is None else theta
        return min(self.max_rate, self.speed / math.hypot(self._b * theta, self._b))

    def advance(self, dt: float) -> None:
        """Move along the spiral for dt [s] (midpoint rule)."""
        self.theta += dt * self.rate(self.theta + 0.5 * dt * self.rate())

    def sample(self, t: float) -> tuple[Array, Array, Array]:
        """Displacement [m], velocity [m/s] and acceleration [m/s²] at time t (t increases
        monotonically; the angle is integrated in steps of at most 1 ms)."""
        return _arrays(self.sample_floats(t))

    def sample_floats(self, t: float) -> Floats:
        """:meth:`sample` as lists of Python floats."""
        while self._t < t - 1e-12 and not self.done(t):
            step = min(1e-3, t - self._t)
            self.advance(step)
            self._t += step
        return self.point_floats()

    def point(self) -> tuple[Array, Array, Array]:
        """Displacement [m], velocity [m/s] and acceleration [m/s²] at the current angle."""
        return _arrays(self.point_floats())

    def point_floats(self) -> Floats:
        """:meth:`point` as lists of Python floats."""
        theta, b = self.theta, self._b
        c, s = math.cos(theta), math.sin(theta)
        w = 0.0 if self.done(0.0) else self.rate()
        # ẇ = dw/dθ · θ̇ where the rate is not bounded: w = v / (b √(θ² + 1))
        uncapped = w > 0 and w < self.max_rate
        w_dot = -(w**4) * (b / self.speed) ** 2 * theta if uncapped else 0.0
        # the point at b θ (c u + s v), d1 = its derivative in θ, d2 the second one: computed
        # per axis in Python floats (numpy's per-call cost is most of the time on 3 entries)
        a1, b1, a2, b2, radius = (
            c - theta * s,
            s + theta * c,
            -2 * s - theta * c,
            2 * c - theta * s,
            b * theta,
        )
        offset, velocity, acceleration = [], [], []
        for u, v in self._uv:
            d1 = b * (a1 * u + b1 * v)
            d2 = b * (a2 * u + b2 * v)
            offset.append(radius * (c * u + s * v))
            velocity.append(d1 * w)
            acceleration.append(d2 * w * w + d1 * w_dot)
        return offset, velocity, acceleration

    def done(self, t: float) -> bool:
        return self.radius >= self.max_radius


def cosine_ramp_profile(t: float, length: float, speed: float, ramp: float) -> tuple[float, ...]:
    """Arc length, speed and acceleration at time t of a rest-to-rest move of ``length`` [m]
    at ``speed`` [m/s], with cosine speed ramps of ``ramp`` [s] at both ends (0: none, the
    speed jumps): ṡ = v (1 − cos(π τ / T)) / 2 on a ramp, τ the time from its end at rest."""
    total = length / speed + ramp
    t = min(max(t, 0.0), total)
    if ramp <= 0.0:
        return speed * t, speed if t < total else 0.0, 0.0
    w = math.pi / ramp
    if t < ramp:
        return (
            0.5 * speed * (t - math.sin(w * t) / w),
            0.5 * speed * (1.0 - math.cos(w * t)),
            0.5 * speed * w * math.sin(w * t),
        )
    if t <= total - ramp:
        return speed * (t - 0.5 * ramp), speed, 0.0
    tau = total - t
    return (
        length - 0.5 * speed * (tau - math.sin(w * tau) / w),
        0.5 * speed * (1.0 - math.cos(w * tau)),
        -0.5 * speed * w * math.sin(w * tau),
    )


@dataclass
class RectanglePath:
    """A rectangle of ``size`` (along u, v of the plane normal to ``normal``) from the start
    point as a corner, run ``loops`` times at ``speed``.

    With ``corner_radius`` r > 0 the three corners the path turns at are quarter circles of
    radius r tangent to both sides (the speed stays constant through them); with ``ramp`` T > 0
    each loop starts and ends at rest at the start corner, the speed ramped up and down over T
    seconds (cosine profile). Both keep a pressed tool in contact: at a sharp corner the
    target's velocity turns instantly, and a flat eraser at 30 mm/s loses contact there.

    Args:
        size: side lengths [m, m].
        speed: speed along the sides [m/s].
        loops: how many times round.
        normal: normal of the rectangle's plane (world frame).
        corner_radius: radius of the rounded corners [m] (0: sharp).
        ramp: duration of the speed ramps at each loop's start and end [s] (0: none).
    """

    size: Array
    speed: float
    loops: int = 1
    normal: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    corner_radius: float = 0.0
    ramp: float = 0.0

    def __post_init__(self) -> None:
        RECTANGLE.check_numbers(self)
        if np.any(np.asarray(self.size) <= 0):
            raise ConfigurationError("rectangle size must be > 0")
        u, v = plane_axes(self.normal)
        a, b = float(self.size[0]), float(self.size[1])
        r = float(self.corner_radius)
        if not 0.0 <= r <= 0.5 * min(a, b):
            raise ConfigurationError(
                f"rectangle corner_radius must be in [0, {0.5 * min(a, b):g}] m (half the "
                f"shorter side), got {r:g}"
            )
        corners = [np.zeros(3), a * u, a * u + b * v, b * v]
        directions = [u, v, -u, -v]
        # pieces of one loop: (start, direction, length, arc centre or None, next direction)
        self._pieces: list[tuple[Array, Array, float, Array | None, Array]] = []
        for i, (corner, d) in enumerate(zip(corners, directions, strict=True)):
            lead = r if i > 0 else 0.0
            trail = r if i < 3 else 0.0
            length = (a if i % 2 == 0 else b) - lead - trail
            self._pieces.append((corner + lead * d, d, length, None, d))
            if i < 3 and r > 0:
                following = directions[i + 1]
                end = corners[i + 1]
                self._pieces.append(
                    (end - r * d, d, 0.5 * math.pi * r, end - r * d + r * following, following)
                )
        self._float_pieces = [  # the same as lists (see _geometry)
            (start.tolist(), d.tolist(), length, None if c is None else c.tolist(), f.tolist())
            for start, d, length, c, f in self._pieces
        ]
        self.length = sum(piece[2] for piece in self._pieces)  # one loop [m]
        if self.ramp < 0 or self.speed * self.ramp > self.length:
            raise ConfigurationError(
                f"rectangle ramp must be in [0, {self.length / self.speed:g}] s (a loop's "
                f"length over the speed), got {self.ramp:g}"
            )
        self._loop_time = self.length / self.speed + self.ramp

    @property
    def duration(self) -> float:
        """Time to run every loop [s]."""
        return self.loops * self._loop_time

    def geometry(self, s: float) -> tuple[Array, Array, Array]:
        """Point [m], unit tangent and curvature vector [1/m] at arc length s of one loop."""
        point, tangent, curvature = self._geometry(s)
        return np.array(point), np.array(tangent), np.array(curvature)

    def _geometry(self, s: float) -> tuple[list[float], list[float], list[float]]:
        """:meth:`geometry` per axis in Python floats (numpy's per-call cost is most of the
        time on 3 entries)."""
        last = self._float_pieces[-1][0]
        for start, d, length, centre, following in self._float_pieces:
            if s <= length or start is last:
                s = min(s, length)
                if centre is None:
                    return [p + s * x for p, x in zip(start, d, strict=True)], d, [0.0] * 3
                r = float(self.corner_radius)
                phi = s / r
                cos, sin = math.cos(phi), math.sin(phi)
                radial = [-f * cos + x * sin for f, x in zip(following, d, strict=True)]
                tangent = [x * cos + f * sin for f, x in zip(following, d, strict=True)]
                point = [c + r * x for c, x in zip(centre, radial, strict=True)]
                return point, tangent, [-x / r for x in radial]
            s -= length
        raise AssertionError("unreachable: the last piece takes the rest")

    def distance(self, points: npt.ArrayLike) -> Array:
        """Distance [m] of each point (N × 3, displacements from the start corner) to one
        loop's outline, in the rectangle's plane (the points' offsets along the normal left
        out): the least over its sides (segments) and rounded corners (quarter circles, where
        the point lies in the arc's quarter; elsewhere a side's end is nearer)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        normal = np.asarray(self.normal, dtype=float) / np.linalg.norm(self.normal)
        p = p - np.outer(p @ normal, normal)
        best = np.full(p.shape[0], np.inf)
        for start, d, length, centre, following in self._pieces:
            if centre is None:
                s = np.clip((p - start) @ d, 0.0, length)
                gap = np.linalg.norm(p - start - s[:, None] * d, axis=1)
            else:  # the arc runs from the radial -following (φ = 0) to d (φ = π/2)
                w = p - centre
                inside = (w @ -following >= 0.0) & (w @ d >= 0.0)
                gap = np.where(
                    inside, np.abs(np.linalg.norm(w, axis=1) - self.corner_radius), np.inf
                )
            best = np.minimum(best, gap)
        return best

    def sample(self, t: float) -> tuple[Array, Array, Array]:
        """Displacement [m], velocity [m/s] and acceleration [m/s²] at time t."""
        return _arrays(self.sample_floats(t))

    def sample_floats(self, t: float) -> Floats:
        """:meth:`sample` as lists of Python floats."""
        if t >= self.duration:
            return [0.0] * 3, [0.0] * 3, [0.0] * 3
        loop_t = t - self._loop_time * math.floor(t / self._loop_time)
        s, ds, dds = cosine_ramp_profile(loop_t, self.length, self.speed, self.ramp)
        point, tangent, curvature = self._geometry(s)
        velocity = [x * ds for x in tangent]
        acceleration = [x * dds + k * ds * ds for x, k in zip(tangent, curvature, strict=True)]
        return point, velocity, acceleration

    def done(self, t: float) -> bool:
        return t >= self.duration


@dataclass
class LinePath:
    """A straight segment of ``length`` along ``direction`` at ``speed``."""

    direction: Array
    length: float
    speed: float

    def __post_init__(self) -> None:
        LINE.check_numbers(self)
        d = np.asarray(self.direction, dtype=float)
        if not np.linalg.norm(d) > 0:
            raise ConfigurationError("line direction must be nonzero")
        self._d = d / np.linalg.norm(d)
        self._d_floats = self._d.tolist()

    def sample(self, t: float) -> tuple[Array, Array, Array]:
        """Displacement [m], velocity [m/s] and acceleration [m/s²] at time t."""
        return _arrays(self.sample_floats(t))

    def sample_floats(self, t: float) -> Floats:
        """:meth:`sample` as lists of Python floats."""
        s = min(self.speed * t, self.length)
        speed = self.speed if s < self.length else 0.0
        return [x * s for x in self._d_floats], [x * speed for x in self._d_floats], [0.0] * 3

    def done(self, t: float) -> bool:
        return self.speed * t >= self.length


Path = SpiralPath | RectanglePath | LinePath


def sample_floats(path: Any, t: float) -> Floats:
    """A path's ``sample(t)`` as lists of Python floats: the paths here work them out so
    (numpy's per-call cost is most of the time on 3 entries), any other object with a
    ``sample`` method gives its arrays as lists."""
    own = getattr(path, "sample_floats", None)
    if own is not None:
        return own(t)  # type: ignore[no-any-return]
    offset, velocity, acceleration = path.sample(t)
    return (
        np.asarray(offset, dtype=float).tolist(),
        np.asarray(velocity, dtype=float).tolist(),
        np.asarray(acceleration, dtype=float).tolist(),
    )


# ------------------------------------------------------------------------- task-graph entries
_NORMAL = Param("normal", "direction", default=(0.0, 0.0, 1.0), size=3, doc="plane normal (world)")
_SPEED = Param("speed", dimension="speed", low=1e-6, high=1.0)
_RESUME = Param(
    "resume",
    "bool",
    default=False,
    argument=False,
    doc="on a later visit of the phase, go on from where the path was left",
)
SPIRAL = declare(
    "path",
    "spiral",
    SpiralPath,
    "Archimedean spiral from the frame's start position",
    Param("pitch", dimension="length", low=1e-6, doc="distance between turns"),
    _SPEED,
    Param("max_radius", dimension="length", low=1e-6, high=1.0),
    _NORMAL,
    Param(
        "max_rate",
        dimension="angular_speed",
        default=4 * math.pi,
        low=1e-3,
        high=1e3,
        doc="bound on the angular rate near the centre",
    ),
    _RESUME,
)
RECTANGLE = declare(
    "path",
    "rectangle",
    RectanglePath,
    "rectangle with the start position as a corner",
    Param("size", "vector", "length", size=2),
    _SPEED,
    Param("loops", "int", default=1, low=1),
    _NORMAL,
    Param(
        "corner_radius",
        dimension="length",
        default=0.0,
        low=0.0,
        high=1.0,
        doc="round the corners the path turns at",
    ),
    Param(
        "ramp",
        dimension="time",
        default=0.0,
        low=0.0,
        high=60.0,
        doc="speed ramps at each loop's start and end",
    ),
    _RESUME,
)
LINE = declare(
    "path",
    "line",
    LinePath,
    "straight segment from the start position",
    Param("direction", "direction", size=3),
    Param("length", dimension="length", low=1e-6),
    _SPEED,
    _RESUME,
)

__all__ = [
    "LinePath",
    "Path",
    "RectanglePath",
    "SpiralPath",
    "cosine_ramp_profile",
    "plane_axes",
    "sample_floats",
]
