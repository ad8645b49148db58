"""espeak-ng phonemes to the 15 MPEG-4 visemes, and each viseme's low-level mouth pose.

Tables (package data, loaded once): ``visemes_en.tsv`` maps espeak-ng's English phoneme
mnemonics to visemes; other languages, and English phonemes the table lacks, fall back on the
phoneme's class from its first character (``phoneme_classes.tsv``; espeak-ng names phonemes
with the same ASCII letters across languages). ``viseme_poses.tsv`` holds each viseme's pose
in FAPU for jaw, inner and outer lips, for face models that do not know visemes.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources

import numpy as np

from mp4fba import params
from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_FAPS

FALLBACK_VISEME = 11  # "E": a half-open mouth for a sound no table knows
ENGLISH = "en"


def _rows(name: str) -> list[dict[str, str]]:
    text = resources.files(__package__).joinpath(name).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    return list(csv.DictReader(lines, delimiter="\t", quoting=csv.QUOTE_NONE))


def _viseme_column(rows: list[dict[str, str]], key: str, name: str) -> dict[str, int]:
    table: dict[str, int] = {}
    for row in rows:
        viseme = int(row["viseme"])
        if not 0 <= viseme < params.NUM_VISEMES or row[key] in table:
            raise Mp4fbaError(f"{name}: bad or repeated row for {row[key]!r}")
        table[row[key]] = viseme
    return table


ENGLISH_VISEMES: dict[str, int] = _viseme_column(
    _rows("visemes_en.tsv"), "phoneme", "visemes_en.tsv"
)
CLASS_VISEMES: dict[str, int] = _viseme_column(
    _rows("phoneme_classes.tsv"), "first", "phoneme_classes.tsv"
)


def _load_poses() -> tuple[tuple[int, ...], np.ndarray]:
    rows = _rows("viseme_poses.tsv")
    faps = tuple(int(column[3:]) for column in rows[0] if column.startswith("fap"))
    poses = np.zeros((params.NUM_VISEMES, NUM_FAPS), np.int64)
    if [int(r["viseme"]) for r in rows] != list(range(params.NUM_VISEMES)):
        raise Mp4fbaError("viseme_poses.tsv must list visemes 0..14 in order")
    for row in rows:
        for fap in faps:
            poses[int(row["viseme"]), fap - 1] = int(row[f"fap{fap}"])
    return faps, poses


MOUTH_FAPS, VISEME_POSES = _load_poses()  # VISEME_POSES[v, n - 1] = FAP n of viseme v


def _is_english(voice: str) -> bool:
    return voice.lower().split("+")[0].split("-")[0] in (ENGLISH, "eng")


@lru_cache(maxsize=4096)
def viseme_of(phoneme: str, voice: str = ENGLISH) -> int:
    """The viseme (0..14) for an espeak-ng phoneme mnemonic spoken with `voice`."""
    if phoneme.startswith("_") or not phoneme:
        return 0
    if _is_english(voice) and phoneme in ENGLISH_VISEMES:
        return ENGLISH_VISEMES[phoneme]
    if phoneme in ENGLISH_VISEMES and phoneme[0] not in CLASS_VISEMES:
        return ENGLISH_VISEMES[phoneme]
    return CLASS_VISEMES.get(phoneme[0], FALLBACK_VISEME)


def viseme_pose(viseme: int) -> dict[int, int]:
    """The low-level mouth FAPs of one viseme: {FAP number: value in FAPU}."""
    return {fap: int(VISEME_POSES[viseme, fap - 1]) for fap in MOUTH_FAPS}
