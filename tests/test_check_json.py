"""`mp4fba check --json`: every problem with file, place, rule, clause and severity, a summary
per file, and the exit statuses 0 (clean), 1 (problems), 2 (usage or unreadable input)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mp4fba import conformance
from mp4fba.animation import FaceTrack, Track
from mp4fba.cli import main
from mp4fba.cli.check import DESCRIPTION
from mp4fba.fba import EncoderSettings, encode
from mp4fba.systems.demux import read_mp4
from mp4fba.systems.sources import mux_files

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def face_stream() -> bytes:
    face = FaceTrack.empty(20)
    face.mask[:, [2, 47]] = True
    face.values[:, 2] = np.round(200 * np.sin(np.arange(20) / 3)).astype(np.int64)
    return encode(Track(25.0, face=face), EncoderSettings(intra_period=5))


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, Any]]:
    status = main(["check", "--json", *argv])
    return status, json.loads(capsys.readouterr().out)


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    good = tmp_path / "good.fba"
    good.write_bytes(face_stream())
    cut = tmp_path / "cut.fba"
    cut.write_bytes(face_stream()[:120])
    scene = tmp_path / "bad.xmt"
    text = (EXAMPLES / "face_fdp.xmt").read_text(encoding="utf-8")
    scene.write_text(text.replace("<Face", '<Face nosuchfield="1"', 1), encoding="utf-8")
    mp4 = tmp_path / "damaged.mp4"
    mux_files(tmp_path / "good.mp4", scene=EXAMPLES / "face_body_tts.xmt", fba=good)
    data = bytearray((tmp_path / "good.mp4").read_bytes())
    fba = next(t for t in read_mp4(bytes(data)).tracks if t.kind == "fba")
    last = int(fba.layout.offsets[1] + fba.layout.sizes[1] - 1)  # stuffing before a start code
    data[last] ^= 0xFF
    mp4.write_bytes(bytes(data))
    other = tmp_path / "notes.txt"
    other.write_text("just some text\n", encoding="utf-8")
    return {
        "good": good,
        "cut": cut,
        "scene": scene,
        "mp4": mp4,
        "other": other,
        "missing": tmp_path / "missing.fba",
        "good_mp4": tmp_path / "good.mp4",
    }


def test_a_clean_file_exits_0_with_a_clean_summary(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    status, report = run_json(capsys, str(files["good"]), str(files["good_mp4"]))
    assert status == 0 == report["exit_status"]
    assert [f["status"] for f in report["files"]] == ["clean", "clean"]
    assert [f["kind"] for f in report["files"]] == ["fba", "mp4"]
    assert report["summary"] == {
        "files": 2,
        "clean": 2,
        "with_problems": 0,
        "unreadable": 0,
        "problems": 0,
    }


def test_a_cut_stream_gives_its_bit_offset_and_rule(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    status, report = run_json(capsys, str(files["cut"]))
    assert status == 1 == report["exit_status"]
    entry = report["files"][0]
    assert entry["status"] == "problems" and entry["summary"]["problems"] == len(entry["problems"])
    problem = entry["problems"][0]
    assert problem["file"] == str(files["cut"]) and problem["severity"] == "error"
    assert problem["standard"] == "ISO/IEC 14496-2" and problem["rule"].startswith("14496-2")
    place = problem["place"]
    assert place["byte"] == place["bit"] // 8 and place["bit_in_byte"] == place["bit"] % 8
    assert place["bit"] <= 8 * 120
    assert entry["summary"]["rules"] == sorted({p["rule"] for p in entry["problems"]})


def test_a_scene_problem_has_its_xml_line(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    status, report = run_json(capsys, str(files["scene"]))
    assert status == 1
    lines = [p["place"].get("line") for p in report["files"][0]["problems"]]
    text = files["scene"].read_text(encoding="utf-8").splitlines()
    face_line = next(i for i, line in enumerate(text, 1) if "nosuchfield" in line)
    assert face_line in lines


def test_an_mp4_stream_problem_has_its_box_path_track_and_sample(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    status, report = run_json(capsys, str(files["mp4"]))
    assert status == 1
    places = [p["place"] for p in report["files"][0]["problems"]]
    in_sample = [p for p in places if "sample" in p]
    assert in_sample, places
    place = in_sample[0]
    assert place["sample"] == 2 and place["box_path"].startswith("moov/trak")
    assert place["bit"] // 8 == place["byte"]
    assert {"track_id", "sample_bit"} <= place.keys()


def test_unreadable_and_unknown_inputs_exit_2_and_the_others_are_still_checked(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    status, report = run_json(capsys, str(files["cut"]), str(files["missing"]), str(files["other"]))
    assert status == 2 == report["exit_status"]
    assert [f["status"] for f in report["files"]] == ["problems", "unreadable", "unreadable"]
    assert "cannot open" in report["files"][1]["unreadable"]
    assert report["files"][2]["kind"] == "text"
    assert report["summary"]["unreadable"] == 2 and report["summary"]["with_problems"] == 1


def test_text_output_keeps_its_lines_and_the_same_exit_statuses(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", str(files["good"])]) == 0
    assert capsys.readouterr().out == f"{files['good']}: OK\n"
    assert main(["check", str(files["cut"])]) == 1
    out = capsys.readouterr().out
    assert out.endswith(" problem(s)\n") and "[14496-2" in out
    assert main(["check", str(files["missing"])]) == 2
    assert "cannot be checked" in capsys.readouterr().out


def test_a_wrong_command_line_exits_2() -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["check"])
    assert exit_info.value.code == 2


def test_the_exit_statuses_are_documented_in_the_help() -> None:
    assert (conformance.EXIT_CLEAN, conformance.EXIT_PROBLEMS, conformance.EXIT_UNREADABLE) == (
        0,
        1,
        2,
    )
    assert "Exit status: 0 when every file conforms, 1 when any problem was found, 2 when" in (
        " ".join(DESCRIPTION.split())
    )


@pytest.mark.parametrize(
    ("rule", "expected"),
    [
        ("ISO/IEC 14496-12 §8.4.2", ("ISO/IEC 14496-12", "§8.4.2")),
        ("14496-2 FBA syntax", ("ISO/IEC 14496-2", None)),
        ("ISO/IEC 14496-2 Annex N", ("ISO/IEC 14496-2", "Annex N")),
        ("ISO/IEC 14496-14 §3.1.2", ("ISO/IEC 14496-14", "§3.1.2")),
        ("XMT-A DEF/USE", (None, None)),
        (None, (None, None)),
    ],
)
def test_standard_and_clause_of_a_rule(
    rule: str | None, expected: tuple[str | None, str | None]
) -> None:
    assert conformance.standard_and_clause(rule) == expected
