"""What encoder and decoder share: parameter order, steps, ranges, model sizes (§1.4-1.5, §3.8)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.syntax import RANGE_DELTA, RANGE_MAX
from mp4fba.params import (
    BAP_GROUPS,
    BAP_PRED_SCALE,
    BAP_STEP_TABLES,
    BAP_STEPS,
    FAP_GROUPS,
    FAP_STEPS,
    FAPS,
    NUM_BAPS,
    NUM_FAPS,
    fap_steps,
)

if TYPE_CHECKING:  # the decoder needs no numpy: the array functions import it when called
    import numpy as np

    FAP_QP: np.ndarray

LOW_LEVEL_FAPS = tuple(range(3, NUM_FAPS + 1))
BAP_CODING_ORDER = tuple(b for group in BAP_GROUPS for b in group)
VISEME_SELECT_MAX = 14
EXPRESSION_SELECT_MAX = 6
BLEND_MAX = 63

# Ranges (5-bit values v, limit = v*60 // scaler; index = parameter number) used before any are
# sent: FAPs from the default I/P limits of the FAP table rounded up to a multiple of 60
# (14496-2 decode_new_minmax()); BAPs 31, from visage's +-1859 (NOT FOUND in the standard;
# decisions.md).
DEFAULT_FAP_I_RANGE = (0, 0, 0, *(-(-FAPS[n - 1].i_range // RANGE_DELTA) for n in LOW_LEVEL_FAPS))
DEFAULT_FAP_P_RANGE = (0, 0, 0, *(-(-FAPS[n - 1].p_range // RANGE_DELTA) for n in LOW_LEVEL_FAPS))
DEFAULT_BAP_RANGE = RANGE_MAX


def _group_of(groups: tuple[tuple[int, ...], ...], count: int) -> tuple[int, ...]:
    """Group number (from 1) of every parameter, index = parameter number (0 unused)."""
    group_of = [0] * (count + 1)
    for g, group in enumerate(groups):
        for number in group:
            group_of[number] = g + 1
    return tuple(group_of)


FAP_GROUP_OF = _group_of(FAP_GROUPS, NUM_FAPS)
BAP_GROUP_OF = _group_of(BAP_GROUPS, NUM_BAPS)


def __getattr__(name: str) -> Any:
    if name == "FAP_QP":  # QP of every FAP as an int64 array (index = FAP number - 1)
        return fap_steps()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def fap_scaler(fap_quant: int) -> int:
    """Divisor of the FAP range limits: fap_quant, or 1 when it is 0."""
    return fap_quant or 1


def bap_scaler(bap_quant: int) -> int:
    """Divisor of the BAP range limits: bap_pred_scale[bap_quant], or 1 when that is 0."""
    return BAP_PRED_SCALE[bap_quant] or 1


def range_limit(v: Any, scaler: int) -> Any:
    """The symbol-range limit of a transmitted range value v (0..31)."""
    return (v * RANGE_DELTA) // scaler


def smallest_range(level: int | np.ndarray, scaler: int) -> int | np.ndarray:
    """The smallest v whose limit v*60//scaler holds a quantised level >= 0 (may exceed 31)."""
    # v*60 // scaler >= level  <=>  v*60 >= level*scaler  <=>  v >= ceil(level*scaler / 60)
    import numpy as np

    return -(-(np.asarray(level) * scaler) // RANGE_DELTA)


def fap_step_list(fap_quant: int) -> list[int]:
    """Step per FAP (index = FAP number - 1): QP * fap_quant, with 1 where that is 0."""
    return [qp * fap_quant or 1 for qp in FAP_STEPS]


def bap_step_list(bap_quant: int, table: str) -> list[int]:
    """Step per BAP (index = BAP number - 1): BQP * bap_pred_scale[bap_quant], 1 where 0."""
    scale = BAP_PRED_SCALE[bap_quant]
    return [bqp * scale or 1 for bqp in BAP_STEPS[check_bap_table(table)]]


def fap_step_array(fap_quant: int) -> np.ndarray:
    """fap_step_list as an int64 array."""
    import numpy as np

    return np.array(fap_step_list(fap_quant), np.int64)


def bap_step_array(bap_quant: int, table: str) -> np.ndarray:
    """bap_step_list as an int64 array."""
    import numpy as np

    return np.array(bap_step_list(bap_quant, table), np.int64)


def blend_levels(fap_quant: int) -> int:
    """Lv: the largest quantised viseme_blend / expression_intensity (§3.8)."""
    if fap_quant == 0:
        return BLEND_MAX
    return (BLEND_MAX + fap_quant // 2) // fap_quant


@dataclass(frozen=True)
class SubModels:
    """Model sizes and P offsets of the viseme (3) or expression (4) sub-values."""

    i_sizes: tuple[int, ...]
    p_sizes: tuple[int, ...]
    p_offsets: tuple[int, ...]
    quantised: tuple[bool, ...]  # blend/intensity are quantised with fap_quant


def viseme_models(fap_quant: int) -> SubModels:
    """viseme_select1, viseme_select2, viseme_blend."""
    lv = blend_levels(fap_quant)
    s = VISEME_SELECT_MAX
    return SubModels(
        (s + 1, s + 1, lv + 1), (2 * s + 1, 2 * s + 1, 2 * lv + 1), (s, s, lv), (False, False, True)
    )


def expression_models(fap_quant: int) -> SubModels:
    """expression_select1, expression_intensity1, expression_select2, expression_intensity2."""
    lv = blend_levels(fap_quant)
    s = EXPRESSION_SELECT_MAX
    return SubModels(
        (s + 1, lv + 1, s + 1, lv + 1),
        (2 * s + 1, 2 * lv + 1, 2 * s + 1, 2 * lv + 1),
        (s, lv, s, lv),
        (False, True, False, True),
    )


def check_bap_table(table: str) -> str:
    """Refuse an unknown BAP step table name."""
    if table not in BAP_STEP_TABLES:
        raise Mp4fbaError(f"unknown BAP step table {table!r}: use {' or '.join(BAP_STEP_TABLES)}")
    return table
