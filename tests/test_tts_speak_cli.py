"""`mp4fba speak` and its demo step."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np
import pytest

from mp4fba.cli import main
from mp4fba.cli.speak import demo_step
from mp4fba.fba.rate import fba_frame_rate
from mp4fba.formats.fapfile import read_fap
from mp4fba.tts.ttsi_file import read_ttsi_file

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


pytestmark = pytest.mark.usefixtures("needs_espeak")


def test_speak_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = {kind: tmp_path / f"hello.{kind}" for kind in ("fba", "wav", "ttsi", "fap")}
    text = "Hello <FAP 2 1 50 400>world. <FAP 31 300 200>Goodbye!"
    status = main(
        [
            "speak",
            text,
            "-o",
            str(out["fba"]),
            "--wav",
            str(out["wav"]),
            "--ttsi",
            str(out["ttsi"]),
            "--fap",
            str(out["fap"]),
            "--fps",
            "25",
        ]
    )
    assert status == 0
    assert "3 words" in capsys.readouterr().out
    with wave.open(str(out["wav"]), "rb") as audio:
        seconds = audio.getnframes() / audio.getframerate()
    track = read_fap(out["fap"])
    assert track.fps == 25 and abs(track.n_frames / 25 - seconds) <= 1 / 25
    stream = read_ttsi_file(out["ttsi"])
    assert "".join(s.TTS_Text for _t, s in stream.decoded()) == text
    assert stream.duration_ms == pytest.approx(seconds * 1000)
    from mp4fba.fba import decode
    from mp4fba.fba.skips import held_track

    decoded = held_track(decode(out["fba"].read_bytes()))  # skipped frames held
    assert decoded.n_frames == track.n_frames and decoded.face is not None
    assert track.face is not None
    # the efficient policy may write a mix in another form ((s1, s2, b) = (s2, s1, 63 - b))
    from mp4fba.fba.speech import viseme_mouth

    assert np.allclose(viseme_mouth(decoded.face.viseme), viseme_mouth(track.face.viseme))


def test_fba_frame_rates_are_the_codable_ones(tmp_path: Path) -> None:
    assert fba_frame_rate(30.0) == (30.0, 0) and fba_frame_rate(12.5) == (12.5, 0)
    assert fba_frame_rate(29.97) == (30000 / 1001, 1)
    assert fba_frame_rate(23.976) == (24000 / 1001, 1)
    assert fba_frame_rate(33.3) == (33 + 5 / 16, 0)
    out = tmp_path / "ntsc.fba"
    assert (
        main(["speak", "Testing the rate. <FAP 31 300 300>Up.", "-o", str(out), "--fps", "29.97"])
        == 0
    )
    from mp4fba.fba import decode

    assert decode(out.read_bytes()).track.fps == pytest.approx(30000 / 1001)


def test_text_file_voice_and_mouth_options(tmp_path: Path) -> None:
    source = tmp_path / "in.txt"
    source.write_bytes("\ufeffGuten Tag <FAP 2 6 40 300>zusammen.\n".encode())
    fap = tmp_path / "out.fap"
    assert (
        main(
            [
                "speak",
                "--text-file",
                str(source),
                "--fap",
                str(fap),
                "--voice",
                "de",
                "--mouth",
                "visemes",
                "--rate",
                "200",
            ]
        )
        == 0
    )
    track = read_fap(fap)
    assert track.face is not None and not track.face.mask[:, 2].any()
    assert track.face.mask[:, 0].all() and 6 in track.face.expression[:, 0]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["speak", "", "--wav", "x.wav"], "nothing to speak"),
        (["speak", "<just a note>", "--wav", "x.wav"], "nothing to speak"),
        (["speak", "hi"], "nothing to write"),
        (["speak", "hi <FAP 70 1 1>", "--wav", "x.wav"], "FAP 70 does not exist"),
        (["speak", "hi <FAP 31 99999 1>", "--wav", "x.wav"], "outside FAP 31"),
        (["speak", "hi", "--text-file", "t.txt", "--wav", "x.wav"], "not both"),
        (["speak", "--text-file", "missing.txt", "--wav", "x.wav"], "cannot open"),
        (["speak", "hi", "--voice", "zz-none", "--wav", "x.wav"], "no voice"),
        (["speak", "hi", "--fap-quant", "40", "-o", "x.fba"], "fap_quant"),
        (["speak", "hi", "--fps", "0", "--fap", "x.fap"], "frame rate"),
    ],
)
def test_bad_input_is_one_clear_error_and_writes_nothing(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    words: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(args) == 1
    assert words in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_failing_output_leaves_no_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    wav = tmp_path / "ok.wav"
    status = main(["speak", "Hi there.", "--wav", str(wav), "--fap", str(blocked / "x.fap")])
    assert status == 1 and "not a folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # not even the WAV


def test_demo_step_speaks_the_bundled_text(tmp_path: Path) -> None:
    text = (EXAMPLES / "speech.txt").read_text(encoding="utf-8")
    assert "<FAP 2 " in text and "<FAP 31 " in text
    lines = demo_step(EXAMPLES, tmp_path)
    for kind in ("wav", "ttsi", "fap", "fba"):
        assert (tmp_path / f"speech.{kind}").stat().st_size > 0
    assert any("bookmarks" in line for line in lines)
    stream = read_ttsi_file(tmp_path / "speech.ttsi")
    assert "".join(s.TTS_Text for _t, s in stream.decoded()) == text
