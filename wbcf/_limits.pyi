"""Type stub of the compiled kernel wbcf/_limits.pyx."""

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

PACK_ROWS: tuple[str, ...]
BRAKE_SHARE: float
A_FLOOR: float

def bounds(
    pack: Array, q: Array, v: Array, dt: float, M: Array | None, h: Array | None
) -> tuple[Array, Array, bool]: ...
def near_or_fast(pack: Array, q: Array, v: Array, M: Array | None, h: Array | None) -> bool: ...
