"""The error type, atomic outputs and the command line skeleton."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output


def test_error_names_file_line_and_column() -> None:
    error = Mp4fbaError("expected 68 mask values, found 12", file="a.fap", line=3, column=7)
    assert str(error) == "a.fap:3:7: expected 68 mask values, found 12"


def test_error_names_bit_and_byte() -> None:
    assert str(Mp4fbaError("bad marker bit", bit=77)) == "bit 77 (byte 9, bit 5): bad marker bit"


def test_located_fills_only_unknown_fields() -> None:
    error = Mp4fbaError("x", line=2).located(file="f.bap", line=9)
    assert (error.file, error.line) == ("f.bap", 2)


def test_atomic_output_leaves_nothing_on_failure(tmp_path) -> None:
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError), atomic_output(target) as handle:
        handle.write(b"partial")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_atomic_output_writes_whole_file(tmp_path) -> None:
    target = tmp_path / "sub" / "out.bin"
    with atomic_output(target) as handle:
        handle.write(b"whole")
    assert target.read_bytes() == b"whole"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.bin"]


def test_cli_help_lists_commands() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "mp4fba", "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0
    assert "demo" in result.stdout


def test_atomic_output_has_the_usual_file_mode(tmp_path) -> None:
    import os

    target = tmp_path / "out.bin"
    with atomic_output(target) as handle:
        handle.write(b"x")
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
