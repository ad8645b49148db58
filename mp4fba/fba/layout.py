"""What encoder and decoder share: parameter order, steps, ranges, model sizes (§1.4-1.5, §3.8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.syntax import RANGE_DELTA, RANGE_MAX
from mp4fba.params import (
    BAP_GROUPS,
    BAP_PRED_SCALE,
    BAP_STEP_TABLES,
    FAP_GROUPS,
    FAPS,
    NUM_BAPS,
    NUM_FAPS,
    bap_steps,
    fap_steps,
)

LOW_LEVEL_FAPS = tuple(range(3, NUM_FAPS + 1))
BAP_CODING_ORDER = tuple(b for group in BAP_GROUPS for b in group)
FAP_QP = fap_steps()
VISEME_SELECT_MAX = 14
EXPRESSION_SELECT_MAX = 6
BLEND_MAX = 63

# Ranges (5-bit values v, limit = v*60 // scaler; index = parameter number) used before any are
# sent: FAPs from the default I/P limits of the FAP table rounded up to a multiple of 60
# (fba_stream.md §1.5); BAPs 31, from visage's +-1859 (NOT FOUND in the standard; decisions.md).
DEFAULT_FAP_I_RANGE = np.array(
    [0, 0, 0] + [-(-FAPS[n - 1].i_range // RANGE_DELTA) for n in LOW_LEVEL_FAPS], np.int64)
DEFAULT_FAP_P_RANGE = np.array(
    [0, 0, 0] + [-(-FAPS[n - 1].p_range // RANGE_DELTA) for n in LOW_LEVEL_FAPS], np.int64)
DEFAULT_BAP_RANGE = RANGE_MAX

FAP_GROUP_OF = np.zeros(NUM_FAPS + 1, np.int64)
for _g, _group in enumerate(FAP_GROUPS):
    for _n in _group:
        FAP_GROUP_OF[_n] = _g + 1
BAP_GROUP_OF = np.zeros(NUM_BAPS + 1, np.int64)
for _g, _group in enumerate(BAP_GROUPS):
    for _n in _group:
        BAP_GROUP_OF[_n] = _g + 1


def fap_scaler(fap_quant: int) -> int:
    """Divisor of the FAP range limits: fap_quant, or 1 when it is 0."""
    return fap_quant or 1


def bap_scaler(bap_quant: int) -> int:
    """Divisor of the BAP range limits: bap_pred_scale[bap_quant], or 1 when that is 0."""
    return BAP_PRED_SCALE[bap_quant] or 1


def range_limit(v: int | np.ndarray, scaler: int) -> int | np.ndarray:
    """The symbol-range limit of a transmitted range value v (0..31)."""
    return (v * RANGE_DELTA) // scaler


def smallest_range(level: int | np.ndarray, scaler: int) -> int | np.ndarray:
    """The smallest v whose limit v*60//scaler holds a quantised level >= 0 (may exceed 31)."""
    # v*60 // scaler >= level  <=>  v*60 >= level*scaler  <=>  v >= ceil(level*scaler / 60)
    return -(-(np.asarray(level) * scaler) // RANGE_DELTA)


def fap_step_array(fap_quant: int) -> np.ndarray:
    """Step per FAP (index = FAP number - 1): QP * fap_quant, with 1 where that is 0."""
    steps = FAP_QP * fap_quant
    return np.where(steps == 0, 1, steps)


def bap_step_array(bap_quant: int, table: str) -> np.ndarray:
    """Step per BAP (index = BAP number - 1): BQP * bap_pred_scale[bap_quant], 1 where 0."""
    steps = bap_steps(table) * BAP_PRED_SCALE[bap_quant]
    return np.where(steps == 0, 1, steps)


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
    return SubModels((s + 1, s + 1, lv + 1), (2 * s + 1, 2 * s + 1, 2 * lv + 1), (s, s, lv),
                     (False, False, True))


def expression_models(fap_quant: int) -> SubModels:
    """expression_select1, expression_intensity1, expression_select2, expression_intensity2."""
    lv = blend_levels(fap_quant)
    s = EXPRESSION_SELECT_MAX
    return SubModels((s + 1, lv + 1, s + 1, lv + 1), (2 * s + 1, 2 * lv + 1, 2 * s + 1, 2 * lv + 1),
                     (s, lv, s, lv), (False, True, False, True))


def check_bap_table(table: str) -> str:
    """Refuse an unknown BAP step table name."""
    if table not in BAP_STEP_TABLES:
        raise Mp4fbaError(f"unknown BAP step table {table!r}: use {' or '.join(BAP_STEP_TABLES)}")
    return table
