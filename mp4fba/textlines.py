"""Rows of integers as text lines, the hot loop of the .fap/.bap/.dec.txt writers.

A .bap file or .dec.txt listing of 3,000 full-body frames holds half a million numbers; turning
each into a Python str costs more than decoding the stream, so the loop is compiled
(mp4fba/_lines.pyx). Where that extension was not built, or MP4FBA_PURE_PYTHON=1, Python
writes the same text. No numpy here: the `.dec.txt` writer runs on the decoder's own arrays.
"""

from __future__ import annotations

import os
from array import array
from collections.abc import Sequence
from types import ModuleType
from typing import Any


def _compiled_lines() -> ModuleType | None:
    """The compiled row writer (_lines), or None where it was not built or MP4FBA_PURE_PYTHON=1
    asks for pure Python."""
    if os.environ.get("MP4FBA_PURE_PYTHON", "") == "1":
        return None
    try:
        from mp4fba import _lines
    except ImportError:
        return None
    return _lines


_LINES = _compiled_lines()


def int_text(values: list[int]) -> str:
    """Integers separated by single spaces (the fast way: one C-level repr of the list)."""
    return str(values)[1:-1].replace(", ", " ")


def ordered_lines(
    numbers: Sequence[int] | Any,
    flat: Sequence[int] | Any,
    width: int,
    order: Sequence[int] | Any,
    before: str = "",
    prefix: str = "",
) -> str:
    """One line per number: `before`, `prefix`, the number, then the values flat[i * width + k]
    for k in `order`, separated by single spaces, then a line feed. `numbers`, `flat` and
    `order` are int64 buffers (numpy arrays, array.array("q")) or sequences of ints."""
    if _LINES is not None and before.isascii() and prefix.isascii():
        text = _LINES.int_rows(
            _int64(numbers), _int64(flat), width, _int64(order), before.encode(), prefix.encode()
        )
        return str(text.decode("ascii"))
    values = list(flat)
    order = list(order)
    return "".join(
        [
            f"{before}{prefix}{number}"
            + "".join([f" {values[i * width + k]}" for k in order])
            + "\n"
            for i, number in enumerate(numbers)
        ]
    )


def _int64(values: Any) -> Any:
    """`values` as a contiguous int64 buffer (itself when it is one already)."""
    try:
        view = memoryview(values)
    except TypeError:
        return array("q", values)
    if view.format == "q" and view.c_contiguous and view.ndim == 1:
        return values
    return array("q", view.tolist() if view.ndim == 1 else list(values))
