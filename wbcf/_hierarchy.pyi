"""Type stub of the compiled kernel wbcf/_hierarchy.pyx."""

import enum
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from wbcf.tasks.task import TaskTerms

Array = npt.NDArray[np.float64]

class Why(enum.IntEnum):
    KEPT = 0
    NONFINITE_TERMS = 1
    BREAKS_PRIORITY = 2
    NONFINITE_RESULT = 3
    SVD_FAILED = 4

def hierarchy(
    Lit: Array,
    h: Array,
    M: Array,
    groups: list[Sequence[TaskTerms]],
    hold: Array,
    rcond: float,
    threshold: float,
    damping: float,
    negligible2: float,
    tolerance: float,
) -> tuple[Array, Array, int, int, int, float]: ...
def whitening(M: Array) -> Array: ...
