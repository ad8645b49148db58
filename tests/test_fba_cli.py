"""`mp4fba encode`, `decode`, `info` and `check` on FBA streams."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
from conftest import shared_path

from mp4fba.cli import main
from mp4fba.cli.encode import demo_step
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap
from mp4fba.mocap.tracks import read_animation_files


def test_encode_gives_the_reference_bytes_and_decode_writes_every_output(tmp_path: Path, capsys):
    fap = shared_path("data", "fap", "xface_joy.fap")
    out = tmp_path / "joy.fba"
    assert (
        main(["encode", str(fap), "-o", str(out), "--fap-quant", "16", "--policy", "reference"])
        == 0
    )
    assert out.read_bytes() == shared_path("refstreams", "xface_joy__fq16.fba").read_bytes()
    assert "108 frames" in capsys.readouterr().out
    assert (
        main(
            [
                "decode",
                str(out),
                "--fap",
                str(tmp_path / "joy.fap"),
                "--dec-txt",
                str(tmp_path / "joy.dec.txt"),
            ]
        )
        == 0
    )
    text = (tmp_path / "joy.dec.txt").read_text()
    expected = shared_path("refstreams", "xface_joy__fq16.dec.txt").read_text()
    assert text == expected.replace("xface_joy__fq16.fba", "joy.fba")
    decoded = read_fap(tmp_path / "joy.fap")
    assert decoded.n_frames == 108 and decoded.face is not None


def test_bap_decode_writes_a_296_value_3_2_file(tmp_path: Path):
    stream = shared_path("refstreams", "vreng_hi__bq04__std.fba")
    target = tmp_path / "hi.bap"
    assert main(["decode", str(stream), "--bap", str(target)]) == 0
    header, mask = target.read_text().splitlines()[:2]
    assert header.startswith("3.2 ") and len(mask.split()) == 296
    assert read_bap(target).n_frames == 49


def test_face_and_body_in_one_stream(tmp_path: Path):
    # the two shared files differ in length: cut the BAP file's frames to match by writing one
    fap = shared_path("data", "fap", "vreng_eyes.fap")
    bap = shared_path("data", "bap", "vreng_hi.bap")
    with pytest.raises(Mp4fbaError, match="same number of frames"):
        read_animation_files([fap, bap])
    face_track = read_fap(fap)
    body_track = read_bap(bap)
    from mp4fba.animation import BodyTrack, Track
    from mp4fba.formats.bapfile import write_bap

    n = min(face_track.n_frames, body_track.n_frames)
    assert body_track.body is not None
    cut = Track(
        body_track.fps, body=BodyTrack(body_track.body.mask[:n], body_track.body.values[:n])
    )
    write_bap(cut, tmp_path / "cut.bap")
    face_cut = tmp_path / "eyes.fap"
    lines = fap.read_text().splitlines()
    face_cut.write_text("\n".join([lines[0]] + lines[1 : 1 + 2 * n]) + "\n")
    out = tmp_path / "both.fba"
    assert (
        main(
            [
                "encode",
                str(face_cut),
                str(tmp_path / "cut.bap"),
                "-o",
                str(out),
                "--start-codes",
                "--ranges",
                "tight",
                "--intra-period",
                "5",
            ]
        )
        == 0
    )
    assert main(["info", str(out), "--json"]) == 0


def test_info_and_check(capsys):
    stream = str(shared_path("refstreams", "vreng_hi__bq04.fba"))
    assert main(["info", stream, "--json", "--bap-steps", "visage"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert (
        report["frames"] == 49 and report["intra_frames"] == 8 and report["predicted_frames"] == 41
    )
    assert report["kbit_s"] == pytest.approx(1954 * 8 / (49 / 15) / 1000, rel=1e-3)
    assert sum(g["bits"] for g in report["groups"].values()) == pytest.approx(
        report["bits"]["BAP part (its headers included)"]
        - report["bits"]["plane headers, I-frame part headers, masks and ranges"]
        + 8 * 19
        + 41 * 4,
        abs=1,
    )  # the plane headers are not in the BAP part
    assert [a["number"] for a in report["active_baps"]][:2] == [32, 33]
    assert main(["info", stream]) == 0
    assert "8 I and 41 P frames" in capsys.readouterr().out
    assert main(["check", stream]) == 0


def test_errors_leave_no_output_file(tmp_path: Path, capsys):
    bap = shared_path("data", "bap", "vreng_hi.bap")
    out = tmp_path / "x.fba"
    assert (
        main(["encode", str(bap), "-o", str(out), "--bap-quant", "0", "--policy", "reference"]) == 1
    )
    err = capsys.readouterr().err
    assert "BAP 32 (l_shoulder_flexion)" in err and "bap_quant that holds every value" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    broken = tmp_path / "broken.fba"
    broken.write_bytes(shared_path("refstreams", "xface_joy__fq04.fba").read_bytes()[:-40])
    target = tmp_path / "out.fap"
    assert (
        main(["decode", str(broken), "--fap", str(target), "--dec-txt", str(tmp_path / "t")]) == 1
    )
    assert "bit" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.fba"]
    assert main(["check", str(broken)]) == 1
    assert "problem" in capsys.readouterr().out


def test_help_explains(capsys):
    with pytest.raises(SystemExit):
        main(["encode", "--help"])
    text = capsys.readouterr().out
    assert "--ranges" in text and "smallest" in text and "--bap-steps" in text
    with pytest.raises(SystemExit):
        main(["decode", "--help"])
    assert "--dec-txt" in capsys.readouterr().out


def test_demo_step(tmp_path: Path):
    examples = tmp_path / "examples"
    examples.mkdir()
    (examples / "joy.fap").write_bytes(shared_path("data", "fap", "xface_joy.fap").read_bytes())
    lines = demo_step(examples, tmp_path)
    assert len(lines) == 1 and "kbit/s" in lines[0] and (tmp_path / "joy.fba").exists()
    efficient = (tmp_path / "joy.fba").read_bytes()
    demo_step(examples, tmp_path, policy="reference")
    reference = (tmp_path / "joy.fba").read_bytes()
    track = read_animation_files([examples / "joy.fap"])
    assert reference == encode(track, EncoderSettings())  # byte for byte the reference
    assert len(efficient) < 0.5 * len(reference)  # efficient is the demo's default


def test_demo_passes_its_policy_to_the_steps_that_code(tmp_path: Path, monkeypatch) -> None:
    from mp4fba.cli import demo

    seen: list[tuple[str, str]] = []

    def codes(examples: Path, out: Path, policy: str = "efficient") -> list[str]:
        seen.append(("codes", policy))
        return []

    def plain(examples: Path, out: Path) -> list[str]:
        seen.append(("plain", ""))
        return []

    monkeypatch.setattr(demo, "STEPS", [("a", "x:codes"), ("b", "x:plain")])
    monkeypatch.setattr(demo, "load_step", lambda target: codes if target == "x:codes" else plain)
    assert main(["demo", str(tmp_path), "-o", str(tmp_path / "out"), "--policy", "reference"]) == 0
    assert seen == [("codes", "reference"), ("plain", "")]
    assert main(["demo", str(tmp_path), "-o", str(tmp_path / "out")]) == 0
    assert seen[-2] == ("codes", "efficient")


def test_reader_warnings_are_printed_one_line_each_on_stderr(tmp_path: Path, capsys):
    hi = shared_path("data", "bap", "vreng_hi.bap")
    assert main(["encode", str(hi), "-o", str(tmp_path / "hi.fba")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [line for line in err if line.startswith("warning: ")] == err
    assert any(
        "vreng_hi.bap:" in line and "186-value masks is VREng's dialect" in line for line in err
    )
    greta = tmp_path / "greta.fap"
    mask = " ".join(["1"] + ["0"] * 67)
    greta.write_text(f"2.1 g 25 3\n{mask}\n0 7\n{mask}\n4 8\n")
    assert main(["encode", str(greta), "-o", str(tmp_path / "g.fba")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("warning: ") for line in err)
    assert any("announces 3 frames, the file holds 2" in line for line in err)
    assert any("one value for FAP 1" in line for line in err)
    assert any("go from 0 to 4" in line for line in err)


def test_check_warns_where_reference_decoders_stop_on_a_whole_stuffing_byte(tmp_path: Path, capsys):
    fap = shared_path("data", "fap", "xface_joy.fap")
    out = tmp_path / "sc.fba"
    assert main(["encode", str(fap), "-o", str(out), "--start-codes"]) == 0
    capsys.readouterr()
    data = out.read_bytes()
    decoded = decode(data)
    aligned = [
        f for p, f in itertools.pairwise(decoded.frames) if (p.bit_offset + p.bit_length) % 8 == 0
    ]
    assert aligned, "the test stream needs a plane ending on a byte boundary"
    stuffing_at = aligned[0].start_code_offset - 8
    assert data[stuffing_at // 8] == 0x7F  # next_start_code() on a boundary: a whole byte
    assert main(["check", str(out)]) == 0  # conforming: a warning, not a problem
    lines = capsys.readouterr().out.splitlines()
    warning = next(line for line in lines if line.startswith("warning: "))
    assert f"frame {aligned[0].number}:" in warning and "0x7F" in warning
    assert f"bit {stuffing_at} " in warning and "reference software" in warning
    assert lines[-1] == f"{out}: OK, 1 warning(s)"
    plain = tmp_path / "plain.fba"
    assert main(["encode", str(fap), "-o", str(plain)]) == 0
    assert main(["check", str(plain)]) == 0
    assert "warning" not in capsys.readouterr().out


def test_check_goes_on_after_an_unreadable_file(tmp_path: Path, capsys):
    stream = shared_path("refstreams", "vreng_yes__bq04.fba")
    # exit 2: an input could not be checked (check --help); the others still are
    assert main(["check", str(tmp_path / "missing.fba"), str(tmp_path), str(stream)]) == 2
    out = capsys.readouterr().out
    assert out.count("cannot be checked") == 2 and f"{stream}: OK" in out


def test_decode_without_an_output_says_what_it_would_write(capsys):
    stream = shared_path("refstreams", "vreng_yes__bq04.fba")
    assert main(["decode", str(stream)]) == 0
    captured = capsys.readouterr()
    assert "nothing written: give --bap OUT.bap" in captured.err and "--fap" not in captured.err
    assert "4 frames" in captured.out
