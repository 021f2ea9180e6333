"""Shared helpers of the tests: random states within limits, tolerances."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

import wbcf

Array = npt.NDArray[np.float64]


def random_state(
    robot: wbcf.Robot, rng: np.random.Generator, shrink: float = 0.8
) -> tuple[Array, Array]:
    """A configuration inside the joint ranges (shrunk toward the middle) and a velocity."""
    lo, hi = robot.limits.q_min, robot.limits.q_max
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * shrink
    q = rng.uniform(mid - half, mid + half)
    v = rng.normal(scale=0.5, size=robot.nv)
    return q, v


def relative_error(a: Array, b: Array) -> float:
    """‖a − b‖ / max(1, ‖b‖)."""
    return float(np.linalg.norm(a - b) / max(1.0, float(np.linalg.norm(b))))
