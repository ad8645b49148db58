"""examples/wave.bap: made by examples/make_wave.py, codable at every bap_quant, a real wave."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from mp4fba.body.skeleton import SKELETON
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.formats import parse_animation
from mp4fba.params import BAP_PRED_SCALE, bap, bap_steps

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
WAVE = EXAMPLES / "wave.bap"
RANGE_LIMIT = 1860  # |quantised level| <= 1860 // bap_pred_scale (refstreams README §3.8)


def load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_wave", EXAMPLES / "make_wave.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def script() -> ModuleType:
    return load_script()


@pytest.fixture(scope="module")
def values(script: ModuleType) -> np.ndarray:
    track = script.wave_track()
    return np.where(track.body.mask, track.body.values, 0)


def quantise(x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The encoder's quantiser (refstreams README §3.9): level 0 up to s//2, else (|x|+s//2)//s."""
    level = (np.abs(x) + step // 2) // step
    return np.sign(x) * np.where(np.abs(x) <= step // 2, 0, level)


def test_the_file_is_what_the_script_makes(script: ModuleType, tmp_path: Path) -> None:
    out = tmp_path / "wave.bap"
    assert script.main(["-o", str(out)]) == 0
    assert out.read_bytes() == WAVE.read_bytes()


def test_the_file_reads_back_as_the_track(script: ModuleType) -> None:
    parsed = parse_animation(WAVE)
    assert parsed.version == "3.2" and not parsed.warnings
    assert parsed.track.equals(script.wave_track())
    assert parsed.track.fps == 30 and parsed.track.n_frames == 120  # 4 s
    assert parsed.track.face is None


def test_values_fit_the_standard_step_table(values: np.ndarray) -> None:
    limits = RANGE_LIMIT * bap_steps("std")
    assert np.all(np.abs(values) <= limits)
    worst = np.abs(values).max(0) / limits
    assert 0.5 < worst.max() < 0.95  # the arm really moves, with a margin to the limit


@pytest.mark.parametrize("bap_quant", range(1, 32))
def test_every_bap_quant_codes_it_in_the_closed_loop(values: np.ndarray, bap_quant: int) -> None:
    step = bap_steps("std") * BAP_PRED_SCALE[bap_quant]
    limit = RANGE_LIMIT // BAP_PRED_SCALE[bap_quant]
    recon = np.zeros(values.shape[1], np.int64)
    for index, frame in enumerate(values):  # one I frame, then P frames predicting from recon
        level = quantise(frame - (recon if index else 0), step)
        assert np.abs(level).max() <= limit, f"frame {index}"
        recon = (recon if index else 0) + level * step


@pytest.mark.parametrize("bap_quant", [1, 16])
def test_it_encodes_with_the_std_table(
    values: np.ndarray, script: ModuleType, bap_quant: int
) -> None:
    track = script.wave_track()
    data = encode(track, EncoderSettings(bap_quant=bap_quant, bap_steps="std"))
    decoded = decode(data, bap_steps="std").track
    assert decoded.body is not None and np.array_equal(decoded.body.mask, track.body.mask)
    step = bap_steps("std") * BAP_PRED_SCALE[bap_quant]
    assert np.all(np.abs(decoded.body.values - values) <= step // 2)


def test_it_starts_and_ends_in_the_default_pose_and_moves_smoothly(values: np.ndarray) -> None:
    assert not values[0].any() and not values[-1].any()
    degrees = values * 18e-4 / np.pi
    assert np.abs(np.diff(degrees, axis=0)).max() < 5.0  # per frame: under 150 degrees/s
    assert np.abs(np.diff(degrees, 2, axis=0)).max() < 2.0  # no kinks: the wave itself needs 1.7


def positions(frame: np.ndarray) -> dict[str, np.ndarray]:
    return {**SKELETON.joint_positions(frame), **SKELETON.site_positions(frame)}


def test_the_right_arm_goes_up_and_out_and_the_hand_waves(values: np.ndarray) -> None:
    waving = range(36, 90)  # 1.2 s to 3.0 s
    poses = [positions(values[k]) for k in waving]
    for pose in poses:
        assert pose["r_wrist"][1] > pose["r_shoulder"][1] + 0.15  # above the shoulder
        assert pose["r_wrist"][0] < pose["r_shoulder"][0] - 0.25  # out to its right (-x)
        assert pose["l_wrist"][1] < pose["l_shoulder"][1] - 0.4  # the left arm stays down
    tips = np.array([pose["r_middle_distal_tip"][0] for pose in poses])
    assert tips.max() - tips.min() > 0.15  # side to side
    crossings = np.count_nonzero(np.diff(np.sign(tips - tips.mean())))
    assert 4 <= crossings <= 8  # about three waves
    hand = poses[0]
    up = hand["r_middle1"] - hand["r_wrist"]
    across = hand["r_index1"] - hand["r_pinky1"]
    palm = np.cross(across, up)
    assert palm[2] / np.linalg.norm(palm) > 0.8  # the palm faces forward (+z)


def test_the_feet_stay_on_or_above_the_ground(values: np.ndarray) -> None:
    for frame in values[::5]:
        pose = positions(frame)
        for point in ("l_forefoot_tip", "r_forefoot_tip", "l_ankle", "r_ankle"):
            assert pose[point][1] >= 0.0


def test_the_gesture_moves_head_spine_and_legs_too(values: np.ndarray) -> None:
    moved = {bap(n + 1).joint for n in np.flatnonzero(np.abs(values).max(0) > 1000)}
    assert {
        "skullbase",
        "vl3",
        "vt6",
        "r_hip",
        "r_knee",
        "r_shoulder",
        "r_elbow",
        "r_wrist",
    } <= moved
