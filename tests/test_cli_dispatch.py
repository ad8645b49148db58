"""`mp4fba info` and `mp4fba check` pick the right layer by the file's first bytes."""

from __future__ import annotations

from pathlib import Path

import pytest

from mp4fba.cli import main
from mp4fba.cli._common import BAP_STEP_CHOICES
from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import read_input, sniff_kind
from mp4fba.params import BAP_STEP_TABLES
from mp4fba.tts.ttsi_file import format_ttsi, write_ttsi_file
from mp4fba.tts.ttsi_speech import text_stream


@pytest.mark.parametrize(
    ("head", "kind"),
    [
        (b"\x00\x00\x01\xba\x80", "fba"),
        (b"TTSI\x01", "ttsi"),
        (b"MP4FBIFS\x01\x00", "bifs"),
        (b"\x00\x00\x00\x18ftypisom", "mp4"),
        (b"  <?xml version='1.0'?><XMT-A/>", "xml"),
        (b"2.1 joy 25 108\n", "text"),
    ],
)
def test_sniff_kind(head: bytes, kind: str) -> None:
    assert sniff_kind(head) == kind


def test_read_input_names_a_folder_and_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(Mp4fbaError, match="folder") as folder:
        read_input(tmp_path)
    assert folder.value.file == str(tmp_path)
    with pytest.raises(Mp4fbaError, match="cannot open the input") as missing:
        read_input(tmp_path / "none.fba")
    assert missing.value.file == str(tmp_path / "none.fba")


def test_bap_steps_option_offers_every_step_table() -> None:
    assert BAP_STEP_CHOICES == BAP_STEP_TABLES


def test_info_and_check_of_a_ttsi_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    speech_file = tmp_path / "s.ttsi"
    write_ttsi_file(speech_file, text_stream([(0.0, "Good morning.")], duration_ms=900.0))
    assert main(["info", str(speech_file)]) == 0
    assert "Good morning." in capsys.readouterr().out
    assert main(["check", str(speech_file)]) == 0
    assert "OK" in capsys.readouterr().out
    damaged = tmp_path / "bad.ttsi"
    damaged.write_bytes(speech_file.read_bytes()[:-3])
    assert main(["check", str(damaged)]) == 1


def test_info_refuses_an_unknown_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    other = tmp_path / "x.bin"
    other.write_bytes(b"\x12\x34not a stream")
    assert main(["info", str(other)]) == 1
    assert "info describes FBA streams" in capsys.readouterr().err


def test_demo_check_step_reports_each_file(tmp_path: Path) -> None:
    from mp4fba.cli.demo import check_step
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.formats import read_animation

    track = read_animation(Path(__file__).resolve().parents[1] / "examples" / "wave.bap")
    good = tmp_path / "wave.fba"
    good.write_bytes(encode(track, EncoderSettings(start_codes=True)))
    bad = tmp_path / "cut.fba"
    bad.write_bytes(good.read_bytes()[:200])
    lines = check_step(tmp_path, tmp_path)
    assert f"{good}: OK" in lines
    assert f"{bad}: 1 problem(s)" in lines


def test_the_library_tells_which_layer_checks_and_describes_a_file(tmp_path: Path) -> None:
    from mp4fba.systems.files import can_check, check_file, describe_file

    speech = format_ttsi(text_stream([(0.0, "Good morning.")], duration_ms=900.0))
    assert can_check(speech) and check_file(speech, "s.ttsi") == []
    report, text = describe_file(speech, "s.ttsi")
    assert "Good morning." in text and isinstance(report, dict)
    problems = check_file(speech[:-3], "bad.ttsi")
    assert problems and all(p.file == "bad.ttsi" for p in problems)
    for call in (check_file, describe_file):
        with pytest.raises(Mp4fbaError, match="FBA stream"):
            call(b"\x12\x34not a stream", "x.bin")


def test_a_scene_is_told_by_its_content(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mp4fba.inputs import sniff_file
    from mp4fba.systems.sources import scene_input

    not_a_scene = tmp_path / "s.fba"
    not_a_scene.write_bytes(b"\x00\x00\x01\xba\x80")
    assert sniff_file(not_a_scene) == "fba"
    assert main(["mux", "--scene", str(not_a_scene), "-o", str(tmp_path / "x.mp4")]) == 1
    assert "not a scene" in capsys.readouterr().err
    with pytest.raises(Mp4fbaError, match="folder"):
        sniff_file(tmp_path)
    xmt = Path(__file__).resolve().parents[1] / "examples" / "face_fdp.xmt"
    renamed = tmp_path / "scene.bifs"  # an XMT-A document, whatever its name says
    renamed.write_bytes(xmt.read_bytes())
    assert scene_input(renamed).bifs.samples
