"""Motion generators for task targets: spiral search, rectangle wiping, straight line.

A path gives, at a time t [s] since its phase started, a displacement of the target from where
the frame was when the phase started (world frame) and its velocity, and says when it is done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from wbcf.errors import ConfigurationError

Array = npt.NDArray[np.float64]


def _plane_axes(normal: Array) -> tuple[Array, Array]:
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


@dataclass
class SpiralPath:
    """Archimedean spiral r = pitch · θ / 2π in the plane normal to ``normal``, run at a
    constant speed along the curve, out to ``max_radius``.

    Args:
        pitch: distance between turns [m] (for a peg search: the diametral clearance).
        speed: speed along the spiral [m/s].
        max_radius: where the search ends [m].
        normal: normal of the search plane (world frame).
    """

    pitch: float
    speed: float
    max_radius: float
    normal: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        for name in ("pitch", "speed", "max_radius"):
            if not getattr(self, name) > 0:
                raise ConfigurationError(f"spiral {name} must be > 0, got {getattr(self, name)}")
        self._u, self._v = _plane_axes(self.normal)
        self._theta, self._t = 0.0, 0.0

    @property
    def radius(self) -> float:
        return self.pitch * self._theta / (2 * math.pi)

    def sample(self, t: float) -> tuple[Array, Array]:
        """Displacement [m] and velocity [m/s] at time t (t increases monotonically)."""
        b = self.pitch / (2 * math.pi)
        while self._t < t and not self.done(t):  # integrate dθ/dt = v / sqrt(r² + b²)
            step = min(1e-3, t - self._t)
            r = b * self._theta
            self._theta += self.speed / math.hypot(r, b) * step
            self._t += step
        theta = self._theta
        r = b * theta
        direction = math.cos(theta) * self._u + math.sin(theta) * self._v
        tangent = -math.sin(theta) * self._u + math.cos(theta) * self._v
        rate = self.speed / math.hypot(r, b) if not self.done(t) else 0.0
        velocity = (b * direction + r * tangent) * rate
        return r * direction, velocity

    def done(self, t: float) -> bool:
        return self.radius >= self.max_radius


@dataclass
class RectanglePath:
    """A rectangle of ``size`` (along u, v of the plane normal to ``normal``) from the start
    point as a corner, run ``loops`` times at ``speed``.

    Args:
        size: side lengths [m, m].
        speed: speed along the sides [m/s].
        loops: how many times round.
        normal: normal of the rectangle's plane (world frame).
    """

    size: Array
    speed: float
    loops: int = 1
    normal: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        if np.any(np.asarray(self.size) <= 0) or not self.speed > 0 or self.loops < 1:
            raise ConfigurationError("rectangle size and speed must be > 0, loops ≥ 1")
        u, v = _plane_axes(self.normal)
        a, b = float(self.size[0]), float(self.size[1])
        self._corners = [np.zeros(3), a * u, a * u + b * v, b * v, np.zeros(3)]
        self._lengths = [a, b, a, b]
        self._perimeter = 2 * (a + b)

    def sample(self, t: float) -> tuple[Array, Array]:
        s = min(self.speed * t, self._perimeter * self.loops)
        if s >= self._perimeter * self.loops:
            return np.zeros(3), np.zeros(3)
        s %= self._perimeter
        for i, length in enumerate(self._lengths):
            if s <= length:
                start, end = self._corners[i], self._corners[i + 1]
                direction = (end - start) / length
                return start + direction * s, direction * self.speed
            s -= length
        return np.zeros(3), np.zeros(3)

    def done(self, t: float) -> bool:
        return self.speed * t >= self._perimeter * self.loops


@dataclass
class LinePath:
    """A straight segment of ``length`` along ``direction`` at ``speed``."""

    direction: Array
    length: float
    speed: float

    def __post_init__(self) -> None:
        d = np.asarray(self.direction, dtype=float)
        if not np.linalg.norm(d) > 0 or not self.length > 0 or not self.speed > 0:
            raise ConfigurationError("line direction must be nonzero, length and speed > 0")
        self._d = d / np.linalg.norm(d)

    def sample(self, t: float) -> tuple[Array, Array]:
        s = min(self.speed * t, self.length)
        return self._d * s, self._d * (self.speed if s < self.length else 0.0)

    def done(self, t: float) -> bool:
        return self.speed * t >= self.length


Path = SpiralPath | RectanglePath | LinePath

__all__ = ["LinePath", "Path", "RectanglePath", "SpiralPath"]
