"""`mp4fba bvh` and `mp4fba encode IN.bvh`."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.cli import main
from mp4fba.cli.bvh import demo_step
from mp4fba.fba.decoder import decode
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.bvh import read_bvh
from mp4fba.mocap.retarget import bvh_to_track
from mp4fba.params import bap_steps
from tests.conftest import shared_path


@pytest.fixture
def mocapbank():
    return shared_path("data", "bvh", "bvhtoolbox_test_mocapbank.bvh")


def test_bvh_command_writes_the_retargeted_baps(mocapbank, tmp_path, capsys):
    out = tmp_path / "mb.bap"
    assert main(["bvh", str(mocapbank), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "455 frames" in printed and "rig mocapbank" in printed
    assert "l_shoulder_flexion" in printed  # goes past the standard table's I-frame limit
    written = read_bap(out)
    expected = bvh_to_track(read_bvh(mocapbank.read_bytes())).track
    assert written.body is not None and written.body.equals(expected.body)
    assert written.fps == pytest.approx(expected.fps, rel=1e-4)


def test_bvh_command_resamples_and_takes_a_rig_and_a_map(mocapbank, tmp_path, capsys):
    out = tmp_path / "mb25.bap"
    assert main(["bvh", str(mocapbank), "-o", str(out), "--fps", "25", "--rig", "mocapbank"]) == 0
    assert read_bap(out).fps == 25 and read_bap(out).n_frames == 379
    rig = tmp_path / "mine.tsv"
    rig.write_text("bvh_joint\thanim\nHips\tHumanoidRoot\nChest2\tvt12 vt11\nLeftHip\tl_hip\n")
    assert main(["bvh", str(mocapbank), "-o", str(tmp_path / "m.bap"), "--map", str(rig)]) == 0
    printed = capsys.readouterr().out
    assert "unmapped BVH joints" in printed and "LeftKnee" in printed and "rig mine" in printed


def test_bvh_command_reports_malformed_input_with_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.bvh"
    bad.write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation\n}\nMOTION\n"
    )
    out = tmp_path / "bad.bap"
    assert main(["bvh", str(bad), "-o", str(out)]) == 1
    assert "bad.bvh:5" in capsys.readouterr().err
    assert not out.exists()


def test_encode_reads_a_bvh_directly(mocapbank, tmp_path, capsys):
    out = tmp_path / "mb.fba"
    assert (
        main(
            [
                "encode",
                str(mocapbank),
                "-o",
                str(out),
                "--bap-steps",
                "visage",
                "--bap-quant",
                "4",
                "--policy",
                "reference",
            ]
        )
        == 0
    )
    decoded = decode(out.read_bytes(), bap_steps="visage").track
    expected = bvh_to_track(read_bvh(mocapbank.read_bytes())).track.body
    assert decoded.body is not None and np.array_equal(decoded.body.mask, expected.mask)
    assert decoded.body.n_frames == 455
    half_step = bap_steps("visage") * 5 / 2  # bap_pred_scale[4] = 5
    error = np.abs(decoded.body.values - expected.values)
    assert np.all(
        error[expected.mask] <= np.broadcast_to(half_step + 1, error.shape)[expected.mask]
    )


def test_encode_resamples_a_bvh_to_the_fps_asked(mocapbank, tmp_path):
    out = tmp_path / "mb25.fba"
    assert (
        main(["encode", str(mocapbank), "-o", str(out), "--bap-steps", "visage", "--fps", "25"])
        == 0
    )
    decoded = decode(out.read_bytes(), bap_steps="visage")
    assert decoded.track.body is not None and decoded.track.body.n_frames == 379
    assert decoded.frames[1].pts_ms == pytest.approx(40, abs=1)


def test_demo_step_converts_examples(mocapbank, tmp_path):
    examples = tmp_path / "examples"
    examples.mkdir()
    (examples / "walk.bvh").write_bytes(mocapbank.read_bytes())
    lines = demo_step(examples, tmp_path)
    assert (tmp_path / "walk.bap").exists() and "rig mocapbank" in lines[0]


def test_bvh_map_names_a_line_without_a_tab_and_joints_the_bvh_lacks(mocapbank, tmp_path, capsys):
    rig = tmp_path / "mine.tsv"
    rig.write_text("bvh_joint\thanim\nHips\tHumanoidRoot\nLeft Hip l_hip\n")
    assert main(["bvh", str(mocapbank), "-o", str(tmp_path / "a.bap"), "--map", str(rig)]) == 1
    err = capsys.readouterr().err
    assert f"{rig}:3" in err and "no tab" in err and "'Left'" in err
    rig.write_text(
        "bvh_joint\thanim\nHips\tHumanoidRoot\nLeftHip\tl_hip\nLeftHipp\tr_hip\nTail\t-\n"
    )
    assert main(["bvh", str(mocapbank), "-o", str(tmp_path / "b.bap"), "--map", str(rig)]) == 0
    out = capsys.readouterr().out
    assert "rig map joints not in the BVH" in out and "lefthipp, tail" in out
