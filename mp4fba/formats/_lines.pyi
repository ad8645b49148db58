# Types of the compiled text writer (_lines.pyx).
import numpy as np
import numpy.typing as npt

def int_rows(rows: npt.NDArray[np.int64], before: bytes, prefix: bytes) -> bytes: ...
