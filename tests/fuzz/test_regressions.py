"""Every input the fuzzers found that once escaped with another error than Mp4fbaError (or
hung) now gives the project's error or a clean result, within a bounded time.

The inputs live in tests/fuzz/regressions/TARGET/, one file each, named after what broke.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.fuzz.targets import TARGETS, run_target

REGRESSIONS = Path(__file__).resolve().parent / "regressions"
SECONDS_PER_INPUT = 20.0  # far above any of them; a hang was one of the bugs


def _cases() -> list[tuple[str, Path]]:
    if not REGRESSIONS.is_dir():
        return []
    return [
        (folder.name, path)
        for folder in sorted(REGRESSIONS.iterdir())
        if folder.is_dir()
        for path in sorted(folder.iterdir())
        if path.is_file()
    ]


def test_every_regression_folder_names_a_target() -> None:
    assert {target for target, _ in _cases()} <= set(TARGETS)


@pytest.mark.parametrize("target, path", _cases(), ids=lambda v: getattr(v, "name", v))
def test_a_kept_fuzz_input_gives_the_project_error_or_a_result(target: str, path: Path) -> None:
    started = time.perf_counter()
    run_target(target, path.read_bytes())  # anything but Mp4fbaError propagates and fails
    assert time.perf_counter() - started < SECONDS_PER_INPUT
