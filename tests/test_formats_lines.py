"""The compiled row writer (formats/_lines.pyx) writes the text of the pure-Python one."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mp4fba.formats import _ascii


def python_lines(rows: np.ndarray, before: str = "", prefix: str = "") -> str:
    return "".join(f"{before}{prefix}{' '.join(map(str, row))}\n" for row in rows.tolist())


def compiled():
    if _ascii._LINES is None:
        if os.environ.get("MP4FBA_PURE_PYTHON", "") == "1":
            pytest.skip("MP4FBA_PURE_PYTHON=1: the pure-Python writer only")
        if os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail("the compiled row writer (mp4fba.formats._lines) is not built")
        pytest.skip("the compiled row writer (mp4fba.formats._lines) is not built here")
    return _ascii._LINES


@settings(max_examples=60, deadline=None)
@given(arrays(np.int64, st.tuples(st.integers(0, 6), st.integers(0, 9))),
       st.sampled_from(["", "1 0 1\n"]), st.sampled_from(["", "BAP "]))
def test_compiled_rows_are_the_python_text(rows, before, prefix):
    lines = compiled()
    want = python_lines(rows, before, prefix)
    assert lines.int_rows(np.ascontiguousarray(rows), before.encode(), prefix.encode()) == \
        want.encode()
    assert _ascii.int_lines(rows, before, prefix) == want


def test_extreme_values_and_both_paths(monkeypatch):
    rows = np.array([[np.iinfo(np.int64).min, -1, 0, 9, 10, np.iinfo(np.int64).max]], np.int64)
    want = "x\n-9223372036854775808 -1 0 9 10 9223372036854775807\n"
    assert _ascii.int_lines(rows, before="x\n") == want
    monkeypatch.setattr(_ascii, "_LINES", None)  # the pure-Python fallback
    assert _ascii.int_lines(rows, before="x\n") == want
    assert _ascii.int_lines(np.zeros((2, 0), np.int64), prefix="BAP ") == "BAP \nBAP \n"
