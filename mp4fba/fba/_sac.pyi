# Types of the compiled arithmetic coder kernels (_sac.pyx). Arrays are array.array (the
# decoder's, no numpy) or numpy arrays (the encoder's): any buffer of the right item type.
from array import array

import numpy as np
import numpy.typing as npt

TRUNCATED: int
STUFFING: int

Ints = array[int] | npt.NDArray[np.int64]

def new_state(sizes: list[int], adaptive: bool) -> array[int]: ...
def decode_part(
    data: bytes,
    nbits: int,
    start: int,
    state: array[int],
    adaptive: bool,
    seg_ends: array[int],
    gaps: array[int],
    out: array[int],
    costs: array[float] | None = None,
) -> int: ...
def decode_levels(
    data: bytes,
    nbits: int,
    start: int,
    state: array[int],
    adaptive: bool,
    seg_ends: array[int],
    gaps: array[int],
    out: array[int],
    offsets: array[int],
    steps: array[int],
    recon: array[int],
    accumulate: bool,
) -> int: ...
def encode_part(
    symbols: Ints,
    state: array[int],
    adaptive: bool,
    seg_ends: array[int],
    gap_bits: Ints,
    gaps: array[int],
    out: npt.NDArray[np.uint8],
) -> int: ...
