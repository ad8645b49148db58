"""`mp4fba --help` and `mp4fba COMMAND --help` stay quick: they import no heavy library.

The subcommand modules import their libraries when they run; the few constants their options
need are copied into them, and these tests keep the copies equal to the library's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mp4fba.cli import build_parser, command_names, main, requested_command

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "numba", "lxml", "construct", "tqdm", "bifs.codec", "mp4fba.fba")

PROBE = """\
import contextlib, io, json, sys
from mp4fba.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main(sys.argv[1:])
    except SystemExit:
        pass
print(json.dumps(sorted(sys.modules)))
"""


def modules_loaded_by(*argv: str) -> set[str]:
    """The modules a fresh interpreter has imported after running `mp4fba argv...`."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *argv],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=60,
    )
    return set(json.loads(done.stdout.splitlines()[-1]))


def heavy_among(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY))


def test_top_level_help_imports_no_library() -> None:
    assert heavy_among(modules_loaded_by("--help")) == []


@pytest.mark.parametrize("command", command_names())
def test_command_help_imports_no_library(command: str) -> None:
    loaded = modules_loaded_by(command, "--help")
    assert heavy_among(loaded) == []
    others = {f"mp4fba.cli.{name}" for name in command_names()} - {f"mp4fba.cli.{command}"}
    assert not loaded & others, "only the named subcommand's module is imported"


def test_requested_command_is_the_first_word_only() -> None:
    assert requested_command(["decode", "x.fba"]) == "decode"
    assert requested_command(["--version"]) is None
    assert requested_command(["x.fba", "decode"]) is None
    assert requested_command([]) is None


def test_an_unknown_command_still_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["nosuch"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err
    assert all(name in err for name in command_names())


def test_the_parser_of_one_command_is_that_of_the_whole() -> None:
    whole = build_parser().parse_args(["decode", "a.fba", "--bap", "b.bap"])
    alone = build_parser("decode").parse_args(["decode", "a.fba", "--bap", "b.bap"])
    assert vars(whole).keys() == vars(alone).keys()
    assert {k: v for k, v in vars(whole).items() if k != "func"} == {
        k: v for k, v in vars(alone).items() if k != "func"
    }


def test_option_constants_copied_into_the_cli_match_the_library() -> None:
    from mp4fba.cli import bvh, render, speak
    from mp4fba.compositor import framing
    from mp4fba.mocap import rigs
    from mp4fba.tts import espeak

    assert bvh.RIG_NAMES == rigs.RIG_NAMES
    assert (render.CAMERA_MODES, render.DEFAULT_CAMERA) == (
        framing.CAMERA_MODES,
        framing.DEFAULT_CAMERA,
    )
    assert (speak.DEFAULT_VOICE, speak.DEFAULT_RATE_WPM) == (
        espeak.DEFAULT_VOICE,
        espeak.DEFAULT_RATE_WPM,
    )


def test_info_on_an_fba_stream_imports_no_numpy(tmp_path: Path) -> None:
    """`info x.fba` decodes without numpy (issue 13: under 0.3 s; numpy alone costs ~0.2 s)."""
    from mp4fba.animation import FaceTrack, Track
    from mp4fba.fba import encode

    face = FaceTrack.empty(5)
    face.mask[:, 2:10] = True
    face.values[:, 2:10] = 7
    stream = tmp_path / "small.fba"
    stream.write_bytes(encode(Track(fps=25.0, face=face)))
    loaded = modules_loaded_by("info", str(stream))
    assert "mp4fba.fba.report" in loaded
    assert not {m for m in loaded if m == "numpy" or m.startswith("numpy.")}


def test_decode_to_a_listing_imports_no_numpy(tmp_path: Path) -> None:
    """`decode x.fba --dec-txt OUT` (what the C reference decoder does) runs without numpy."""
    from mp4fba.animation import BodyTrack, Track
    from mp4fba.fba import encode

    body = BodyTrack.empty(5)
    body.mask[:, [0, 40, 100]] = True
    body.values[:, [0, 40, 100]] = [[-300, 7, 1200]]
    stream = tmp_path / "small.fba"
    stream.write_bytes(encode(Track(fps=25.0, body=body)))
    loaded = modules_loaded_by("decode", str(stream), "--dec-txt", str(tmp_path / "out.txt"))
    assert "mp4fba.fba.dectxt" in loaded
    assert not {m for m in loaded if m == "numpy" or m.startswith("numpy.")}
    bap_lines = [
        line.split()
        for line in (tmp_path / "out.txt").read_text().splitlines()
        if line.startswith("BAP ")
    ]
    assert [line[1] for line in bap_lines] == ["0", "1", "2", "3", "4"]
    assert all(len(line) == 5 for line in bap_lines)  # "BAP", n and the three values
