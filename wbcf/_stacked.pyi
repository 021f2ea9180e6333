"""Type stub of the compiled kernel wbcf/_stacked.pyx."""

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

__all__: list[str]

FOUND: int
BROKEN: int
NONFINITE: int
OVERFLOW: int

def minimizer(
    H: Array,
    g: Array,
    Z: Array | None,
    qdd: Array | None,
    flat: Array | None,
    C: Array,
    lo: Array,
    hi: Array,
) -> tuple[int, Array | None]: ...
def takes_all(A: Array, Z: Array, gram: Array | None, s2: float) -> bool: ...
def split(A: Array, Z: Array, tol: float) -> tuple[Array, Array | None, Array, Array] | None: ...
def widen(C: Array, x: Array, lo: Array, hi: Array, margin: float) -> tuple[Array, Array]: ...
def inverse_and_trace(M: Array) -> tuple[Array, float]: ...
def weighted_rows(
    J: Array, r: Array, w: Array, epsM: Array, epsh: Array, inverse: Array | None
) -> tuple[Array, Array, float, float, float, tuple[Array, Array, Array, float] | None] | None: ...
def add_inequalities(
    C_before: Array, lo0: Array, hi0: Array, robot: object, h: Array, constraints: object
) -> tuple[Array, Array, Array, bool] | None: ...
