"""The compiled row writer (mp4fba/_lines.pyx) writes the text of the pure-Python one."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mp4fba import textlines
from mp4fba.formats import _ascii


def python_lines(rows: np.ndarray, before: str = "", prefix: str = "") -> str:
    return "".join(f"{before}{prefix}{' '.join(map(str, row))}\n" for row in rows.tolist())


def compiled():
    if textlines._LINES is None:
        if os.environ.get("MP4FBA_PURE_PYTHON", "") == "1":
            pytest.skip("MP4FBA_PURE_PYTHON=1: the pure-Python writer only")
        if os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail("the compiled row writer (mp4fba._lines) is not built")
        pytest.skip("the compiled row writer (mp4fba._lines) is not built here")
    return textlines._LINES


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.int64, st.tuples(st.integers(0, 6), st.integers(1, 9))),
    st.sampled_from(["", "1 0 1\n"]),
    st.sampled_from(["", "BAP "]),
    st.randoms(),
)
def test_compiled_rows_are_the_python_text(rows, before, prefix, rng):
    compiled()
    want = python_lines(rows, before, prefix)
    assert _ascii.int_lines(rows, before, prefix) == want
    # any column order, from flat rows (the .dec.txt writer's BAPs in ascending number)
    width = rows.shape[1] - 1
    order = rng.sample(range(width), rng.randint(0, width))
    flat = rows[:, 1:].ravel().tolist()
    expect = (
        python_lines(np.column_stack([rows[:, 0], rows[:, 1:][:, order]]), before, prefix)
        if len(order)
        else "".join(f"{before}{prefix}{n}\n" for n in rows[:, 0].tolist())
    )
    assert (
        textlines.ordered_lines(rows[:, 0].tolist(), flat, width, order, before, prefix) == expect
    )
    pure = textlines._LINES
    try:
        textlines._LINES = None
        assert (
            textlines.ordered_lines(rows[:, 0].tolist(), flat, width, order, before, prefix)
            == expect
        )
    finally:
        textlines._LINES = pure


def test_extreme_values_and_both_paths(monkeypatch):
    rows = np.array([[np.iinfo(np.int64).min, -1, 0, 9, 10, np.iinfo(np.int64).max]], np.int64)
    want = "x\n-9223372036854775808 -1 0 9 10 9223372036854775807\n"
    assert _ascii.int_lines(rows, before="x\n") == want
    monkeypatch.setattr(textlines, "_LINES", None)  # the pure-Python fallback
    assert _ascii.int_lines(rows, before="x\n") == want
    assert _ascii.int_lines(np.array([[4], [5]], np.int64), prefix="BAP ") == "BAP 4\nBAP 5\n"
