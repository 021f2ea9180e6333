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
            return self.value
        if x.ndim == 1 and x.shape == self.value.shape:
            # the common case, channel by channel in Python floats: the arrays' operations
            # (x − y, α ·, y +), in their order, so their bits; one sum is finite iff every
            # output is, which a NaN or an infinity in x or y makes none (α > 0)
            a = self.alpha
            out = [y + a * (s - y) for s, y in zip(x.tolist(), self.value.tolist(), strict=True)]
            if math.isfinite(sum(out)):
                self.value = np.array(out)
                return self.value
        if all_finite(x) and all_finite(self.value):  # an overflow: the arrays' inf
            self.value = self.value + self.alpha * (x - self.value)
        else:  # keep each channel that reads NaN/inf; start those that had no finite sample
            good = np.isfinite(x)
            started = np.isfinite(self.value)
            step = np.where(started, self.value + self.alpha * (x - self.value), x)
            self.value = np.where(good, step, self.value)
        return self.value


__all__ = ["LowPass"]
