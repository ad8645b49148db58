"""The H-Anim skeleton: data tables, BAP axes and forward kinematics."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.body.skeleton import SKELETON, axis_rotation, joint_positions, pose
from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_BAPS
from tests.conftest import shared_path


def frame(**baps: int) -> np.ndarray:
    values = np.zeros(NUM_BAPS, np.int64)
    for name, value in baps.items():
        values[_number(name) - 1] = value
    return values


def _number(name: str) -> int:
    return next(d.bap for d in SKELETON.dofs.values() if d.name == name)


def test_parents_come_before_children_and_root_is_humanoidroot():
    seen: set[str] = set()
    for joint in SKELETON.joints:
        assert joint.parent is None or joint.parent in seen
        seen.add(joint.name)
    assert SKELETON.joints[0].name == "HumanoidRoot" and SKELETON.joints[0].parent is None
    assert [j.name for j in SKELETON.joints if j.parent is None] == ["HumanoidRoot"]


def test_every_predefined_bap_has_a_joint_and_a_unit_axis():
    assert sorted(SKELETON.dofs) == list(range(1, 187))
    for bap in range(1, 187):
        joint, axis = SKELETON.bap_joint(bap)
        assert joint in SKELETON
        assert np.isclose(np.linalg.norm(axis), 1.0) and np.count_nonzero(axis) == 1
        assert SKELETON.joint(joint).baps[SKELETON.dofs[bap].role] == bap
    with pytest.raises(Mp4fbaError):
        SKELETON.bap_joint(187)


def test_joints_and_axes_agree_with_the_spec_table():
    rows = list(csv.reader(shared_path("spec", "bap_table.tsv").open(), delimiter="\t"))
    letters = {1: "x", 2: "y", 3: "z", 4: "x", 5: "y", 6: "z"}
    for row in rows[1:187]:
        bap, joint, code = int(row[0]), row[5], int(row[12])
        assert SKELETON.bap_joint(bap)[0] == joint
        dof = SKELETON.dofs[bap]
        assert dof.name == row[1]
        assert dof.axis_letter == letters[abs(code)] and dof.axis_sign == (1 if code > 0 else -1)


def test_zero_pose_is_the_default_pose():
    positions = joint_positions(np.zeros(NUM_BAPS, np.int64))
    for joint in SKELETON.joints:
        assert np.allclose(positions[joint.name], joint.center)
    for transform in pose(np.zeros(NUM_BAPS)).values():
        assert np.allclose(transform, np.eye(4))


def test_left_elbow_flexion_of_90_degrees_brings_the_forearm_forward():
    elbow = SKELETON.joint("l_elbow").center
    wrist = SKELETON.joint("l_wrist").center
    moved = joint_positions(frame(l_elbow_flexion=157080))
    forearm_before = wrist - elbow
    forearm_after = moved["l_wrist"] - moved["l_elbow"]
    assert np.allclose(moved["l_elbow"], elbow)
    angle = np.degrees(
        np.arccos(
            forearm_before
            @ forearm_after
            / np.linalg.norm(forearm_before)
            / np.linalg.norm(forearm_after)
        )
    )
    assert angle == pytest.approx(90.0, abs=0.01)
    assert np.isclose(np.linalg.norm(forearm_after), np.linalg.norm(forearm_before))
    # forearm hangs down by default; flexed, it points forward (+z) and the hand is at elbow height
    assert forearm_after[2] > 0.25 and abs(forearm_after[1]) < 0.02
    assert np.allclose(moved["r_wrist"], SKELETON.joint("r_wrist").center)


def test_shoulder_flexion_raises_the_arm_forward_and_abduction_is_about_z():
    moved = joint_positions(frame(l_shoulder_flexion=157080, l_shoulder_abduct=0))
    assert moved["l_wrist"][2] > SKELETON.joint("l_shoulder").center[2] + 0.5
    moved = joint_positions(frame(l_shoulder_abduct=157080))
    assert moved["l_wrist"][0] > SKELETON.joint("l_shoulder").center[0] + 0.5  # out to the left


def test_root_translation_is_in_millimetres():
    moved = joint_positions(
        frame(
            HumanoidRoot_tr_vertical=1000, HumanoidRoot_tr_lateral=-250, HumanoidRoot_tr_frontal=500
        )
    )
    for joint in SKELETON.joints:
        assert np.allclose(moved[joint.name] - joint.center, [-0.25, 1.0, 0.5])


def test_rotations_of_one_joint_compose_x_then_z_then_y():
    moved = pose(
        frame(l_shoulder_flexion=30000, l_shoulder_abduct=40000, l_shoulder_twisting=50000)
    )
    expected = (
        axis_rotation(np.array([-1.0, 0, 0]), 0.3)
        @ axis_rotation(np.array([0, 0, 1.0]), 0.4)
        @ axis_rotation(np.array([0, -1.0, 0]), 0.5)
    )
    assert np.allclose(moved["l_shoulder"][:3, :3], expected)


def test_mask_clears_values():
    values = frame(l_elbow_flexion=157080)
    mask = np.zeros(NUM_BAPS, bool)
    positions = joint_positions(values, mask)
    assert np.allclose(positions["l_wrist"], SKELETON.joint("l_wrist").center)


def _moves_something(bap: int) -> bool:
    base = SKELETON.joint_positions(np.zeros(NUM_BAPS))
    base_sites = SKELETON.site_positions(np.zeros(NUM_BAPS))
    values = np.zeros(NUM_BAPS)
    values[bap - 1] = 20000
    moved = SKELETON.joint_positions(values)
    moved_sites = SKELETON.site_positions(values)
    return any(np.linalg.norm(moved[k] - base[k]) > 1e-4 for k in base) or any(
        np.linalg.norm(moved_sites[k] - base_sites[k]) > 1e-4 for k in base_sites
    )


def test_every_predefined_bap_moves_something():
    still = [bap for bap in range(1, 187) if not _moves_something(bap)]
    assert still == []


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(-300000, 300000), min_size=186, max_size=186))
def test_rotations_keep_bone_lengths(values):
    frame_values = np.array(values + [0] * (NUM_BAPS - 186))
    frame_values[180:183] = 0
    moved = joint_positions(frame_values)
    for joint in SKELETON.joints:
        if joint.parent is not None:
            before = np.linalg.norm(joint.center - SKELETON.joint(joint.parent).center)
            after = np.linalg.norm(moved[joint.name] - moved[joint.parent])
            assert after == pytest.approx(before, abs=1e-9)


def test_bad_frames_are_refused():
    with pytest.raises(Mp4fbaError):
        pose(np.zeros(10))
    with pytest.raises(Mp4fbaError):
        pose(np.zeros(NUM_BAPS), np.zeros(5, bool))


@settings(max_examples=10, deadline=None)
@given(
    st.lists(
        st.lists(st.integers(-300000, 300000), min_size=186, max_size=186), min_size=1, max_size=4
    )
)
def test_many_frames_at_once_match_one_at_a_time(frames):
    values = np.zeros((len(frames), NUM_BAPS))
    values[:, :186] = frames
    mask = np.random.default_rng(len(frames)).random(values.shape) < 0.8
    together = SKELETON.positions(values, mask)
    for f in range(len(frames)):
        alone = SKELETON.joint_positions(values[f], mask[f])
        sites = SKELETON.site_positions(values[f], mask[f])
        for name, point in {**alone, **sites}.items():
            assert np.allclose(together[name][f], point)
