"""The top-level Python API: quick to import, every name there, and the README's examples."""

from __future__ import annotations

import doctest
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import mp4fba
from mp4fba import api

REPO = Path(__file__).resolve().parents[1]


def test_import_mp4fba_loads_no_library() -> None:
    probe = "import json, sys, mp4fba; print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    loaded = set(json.loads(done.stdout))
    heavy = sorted(
        m
        for m in loaded
        if m.split(".")[0] in ("numpy", "lxml", "construct", "bifs")
        or m.startswith(("mp4fba.fba", "mp4fba.systems", "mp4fba.compositor"))
    )
    assert heavy == []


@pytest.mark.parametrize("name", mp4fba.__all__)
def test_every_top_level_name_resolves(name: str) -> None:
    assert getattr(mp4fba, name) is not None
    assert name in dir(mp4fba)


def test_the_api_functions_are_all_top_level() -> None:
    assert set(api.__all__) <= set(mp4fba.__all__)
    assert all(getattr(mp4fba, name) is getattr(api, name) for name in api.__all__)


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        _ = mp4fba.nosuch  # type: ignore[attr-defined]


def test_decode_of_a_file_names_the_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.fba"
    broken.write_bytes(b"\x00\x00\x01\xba" + bytes(10))
    with pytest.raises(mp4fba.Mp4fbaError) as error:
        mp4fba.decode(broken)
    assert error.value.file == str(broken)


def test_write_animation_refuses_an_unknown_suffix(tmp_path: Path) -> None:
    track = mp4fba.read_animation(REPO / "examples" / "wave.bap")
    with pytest.raises(mp4fba.Mp4fbaError, match=r"name it \.fap or \.bap"):
        mp4fba.write_animation(track, tmp_path / "wave.txt")
    mp4fba.write_animation(track, tmp_path / "wave.bap")
    back = mp4fba.read_animation(tmp_path / "wave.bap")
    assert back.body is not None and track.body is not None
    assert (back.body.values == track.body.values).all()


def test_encode_takes_settings_or_keywords_not_both() -> None:
    track = mp4fba.read_animation(REPO / "examples" / "xface_joy.fap")
    assert mp4fba.encode(track, mp4fba.EncoderSettings(fap_quant=4)) == mp4fba.encode(
        track, fap_quant=4
    )
    with pytest.raises(TypeError):
        mp4fba.encode(track, mp4fba.EncoderSettings(), fap_quant=4)


def test_readme_examples(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    result = doctest.testfile(
        str(REPO / "README.md"),
        module_relative=False,
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
    )
    assert result.attempted > 10
    assert result.failed == 0
