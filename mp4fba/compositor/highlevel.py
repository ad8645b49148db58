"""High-level FAPs: visemes (FAP 1) and expressions (FAP 2) as sets of low-level FAPs.

The viseme sets are the mouth poses the speech converter mixes (``tts/viseme_poses.tsv``), so a
face driven by FAP 1 alone moves as one driven by the low-level mouth FAPs `speak` makes (the
efficient policy relies on it); the expression sets are ``data/highlevel.tsv``. FAP 1 blends two
visemes: select1 x blend/63 + select2 x (1 - blend/63); FAP 2 adds two expressions, each scaled
by its intensity/63 (14496-2 Annex C, FAP 1/2 semantics). A face whose FDP
has its own FaceDefTable for a viseme or expression shows that one through its table instead
(``skip`` leaves it out here; ``timeline.FaceSchedule.high_level_at`` gives its weight).
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_EXPRESSIONS, NUM_FAPS, NUM_VISEMES
from mp4fba.tts.visemes import VISEME_POSES

BLEND_MAX = 63


def _load() -> tuple[np.ndarray, np.ndarray]:
    text = (
        resources.files("mp4fba.compositor")
        .joinpath("data/highlevel.tsv")
        .read_text(encoding="utf-8")
    )
    visemes = np.zeros((NUM_VISEMES, NUM_FAPS))
    expressions = np.zeros((NUM_EXPRESSIONS, NUM_FAPS))
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    for line in lines[1:]:
        kind, number, _name, *rest = line.split("\t")
        table = visemes if kind == "viseme" else expressions
        for item in rest[0].split() if rest else []:
            fap, value = item.split("=")
            if not 3 <= int(fap) <= NUM_FAPS:
                raise Mp4fbaError(
                    f"highlevel.tsv: {kind} {number} names FAP {fap}, not a low-level FAP"
                )
            table[int(number), int(fap) - 1] = float(value)
    return visemes, expressions


_TABLE_VISEMES, EXPRESSION_FAPS = _load()
VISEME_FAPS = VISEME_POSES.astype(np.float64)


def viseme_weights(select1: int, select2: int, blend: int) -> list[tuple[int, float]]:
    """The two visemes of a FAP 1 value with their weights (blend/63 and 1 - blend/63)."""
    w = min(max(int(blend), 0), BLEND_MAX) / BLEND_MAX
    return [(int(select1), w), (int(select2), 1.0 - w)]


def expression_weights(
    select1: int, intensity1: int, select2: int, intensity2: int
) -> list[tuple[int, float]]:
    """The two expressions of a FAP 2 value with their weights (intensity/63 each)."""
    return [
        (int(select1), min(max(int(intensity1), 0), BLEND_MAX) / BLEND_MAX),
        (int(select2), min(max(int(intensity2), 0), BLEND_MAX) / BLEND_MAX),
    ]


def viseme_faps(
    select1: int, select2: int, blend: int, skip: frozenset[int] = frozenset()
) -> np.ndarray:
    """Low-level FAP amplitudes (68) of a FAP 1 value (visemes in `skip` left out)."""
    return _sum(VISEME_FAPS, viseme_weights(select1, select2, blend), skip)


def expression_faps(
    select1: int,
    intensity1: int,
    select2: int,
    intensity2: int,
    skip: frozenset[int] = frozenset(),
) -> np.ndarray:
    """Low-level FAP amplitudes (68) of a FAP 2 value (expressions in `skip` left out)."""
    weights = expression_weights(select1, intensity1, select2, intensity2)
    return _sum(EXPRESSION_FAPS, weights, skip)


def _sum(table: np.ndarray, weights: list[tuple[int, float]], skip: frozenset[int]) -> np.ndarray:
    result = np.zeros(NUM_FAPS)
    for number, weight in weights:
        # out-of-table selects (reserved values) show nothing rather than fail mid-video
        if number not in skip and 0 <= number < len(table):
            result = result + weight * table[number]
    return result
