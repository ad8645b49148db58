# Types of the compiled text writer (_lines.pyx): any buffer of int64 items.
from array import array

import numpy as np
import numpy.typing as npt

Ints = array[int] | npt.NDArray[np.int64]

def int_rows(
    numbers: Ints, flat: Ints, width: int, order: Ints, before: bytes, prefix: bytes
) -> bytes: ...
