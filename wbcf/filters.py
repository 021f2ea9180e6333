"""Signal filters of the control loop."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from wbcf.checks import all_finite
from wbcf.errors import ConfigurationError

Array = npt.NDArray[np.float64]


class LowPass:
    """First-order low-pass filter y += α (x − y), α = dt / (dt + 1 / (2π f_c)), as the
    electronics of a force/torque sensor apply it; starts at the first sample.

    A NaN or infinite entry of a sample leaves that channel's output where it was (a bad
    sample must not poison the state for ever); until a channel has had a finite sample, its
    output is NaN.

    Args:
        cutoff: cut-off frequency f_c [Hz].
        dt: sampling period [s].
    """

    def __init__(self, cutoff: float, dt: float) -> None:
        if not (cutoff > 0 and dt > 0):
            raise ConfigurationError(f"low-pass cutoff and dt must be > 0, got {cutoff}, {dt}")
        self.cutoff, self.dt = cutoff, dt
        self.alpha = dt / (dt + 1.0 / (2 * math.pi * cutoff))
        self.value: Array | None = None

    def reset(self) -> None:
        self.value = None

    def __call__(self, sample: npt.ArrayLike) -> Array:
        x = np.asarray(sample, dtype=np.float64)
        if self.value is None:
            self.value = x.copy()
        elif all_finite(x) and all_finite(self.value):
            self.value = self.value + self.alpha * (x - self.value)
        else:  # keep each channel that reads NaN/inf; start those that had no finite sample
            good = np.isfinite(x)
            started = np.isfinite(self.value)
            step = np.where(started, self.value + self.alpha * (x - self.value), x)
            self.value = np.where(good, step, self.value)
        return self.value


__all__ = ["LowPass"]
