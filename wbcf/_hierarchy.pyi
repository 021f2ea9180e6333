"""Type stub of the compiled kernel wbcf/_hierarchy.pyx."""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from wbcf.tasks.task import TaskTerms

Array = npt.NDArray[np.float64]

KEPT_ALL: int
TERMS_NOT_FINITE: int
PRIORITY_BROKEN: int
RESULT_NOT_FINITE: int
SVD_FAILURE: int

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
