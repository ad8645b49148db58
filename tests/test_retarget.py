"""Retargeting BVH onto the H-Anim skeleton: every rig's end effectors follow the BVH's own FK."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.body.skeleton import SKELETON, joint_positions
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.bvh import Bvh, BvhJoint, euler_angles, read_bvh, with_rotation_order, write_bvh
from mp4fba.mocap.retarget import CODABLE_LIMIT, END_EFFECTORS, GIMBAL_TOLERANCE, bvh_to_track
from mp4fba.mocap.rigs import detect_rig, load_rig, parse_rig_map
from mp4fba.mocap.rotations import (
    continuous_euler,
    first_angle_intervals,
    rotation_from_vector,
    steady_near_gimbal,
    unwrap_within,
)
from mp4fba.params import bap_by_name
from tests.conftest import shared_path

TOLERANCE = 0.02  # metres, after scaling the BVH to the H-Anim figure's height

# CMU (cgspeed BVH conversion) skeleton: name, parent, offset; T-pose, units of the conversion.
CMU = [
    ("Hips", None, (0, 0, 0)),
    ("LHipJoint", "Hips", (0, 0, 0)),
    ("LeftUpLeg", "LHipJoint", (1.6559, -1.7395, 0.8498)),
    ("LeftLeg", "LeftUpLeg", (2.3684, -6.507, 0)),
    ("LeftFoot", "LeftLeg", (2.5327, -6.9585, 0)),
    ("LeftToeBase", "LeftFoot", (0.1594, -0.4378, 1.9451)),
    ("RHipJoint", "Hips", (0, 0, 0)),
    ("RightUpLeg", "RHipJoint", (-1.683, -1.7395, 0.8498)),
    ("RightLeg", "RightUpLeg", (-2.4471, -6.7233, 0)),
    ("RightFoot", "RightLeg", (-2.4384, -6.6995, 0)),
    ("RightToeBase", "RightFoot", (-0.2085, -0.573, 2.0217)),
    ("LowerBack", "Hips", (0, 0, 0)),
    ("Spine", "LowerBack", (-0.0156, 2.2397, -0.0371)),
    ("Spine1", "Spine", (0.0549, 2.1923, -0.1909)),
    ("Neck", "Spine1", (0, 0, 0)),
    ("Neck1", "Neck", (-0.124, 1.4317, 0.2759)),
    ("Head", "Neck1", (0.1786, 1.4617, -0.3258)),
    ("LeftShoulder", "Spine1", (0, 0, 0)),
    ("LeftArm", "LeftShoulder", (3.2765, 0.8563, 0.054)),
    ("LeftForeArm", "LeftArm", (4.9676, 0, 0)),
    ("LeftHand", "LeftForeArm", (3.3575, 0, 0)),
    ("LeftFingerBase", "LeftHand", (0, 0, 0)),
    ("LeftHandIndex1", "LeftFingerBase", (0.797, 0, 0)),
    ("LThumb", "LeftHand", (0, 0, 0)),
    ("RightShoulder", "Spine1", (0, 0, 0)),
    ("RightArm", "RightShoulder", (-3.2443, 1.0203, 0.3469)),
    ("RightForeArm", "RightArm", (-5.2186, 0, 0)),
    ("RightHand", "RightForeArm", (-3.365, 0, 0)),
    ("RightFingerBase", "RightHand", (0, 0, 0)),
    ("RightHandIndex1", "RightFingerBase", (-0.6204, 0, 0)),
    ("RThumb", "RightHand", (0, 0, 0)),
]
CMU_ENDS = {
    "LeftToeBase": (0, 0, 1.0066),
    "RightToeBase": (0, 0, 1.0559),
    "Head": (0.0722, 1.5159, -0.1454),
    "LeftHandIndex1": (0.6425, 0, 0),
    "LThumb": (0.6524, 0, 0.6524),
    "RightHandIndex1": (-0.5002, 0, 0),
    "RThumb": (-0.5079, 0, 0.5079),
}

# Mixamo (Y Bot-like proportions, cm, T-pose), names with the usual "mixamorig:" namespace.
MIXAMO = [
    ("Hips", None, (0, 100, 0)),
    ("Spine", "Hips", (0, 9.9, 1.2)),
    ("Spine1", "Spine", (0, 11.7, 0)),
    ("Spine2", "Spine1", (0, 13.4, 0)),
    ("Neck", "Spine2", (0, 15.0, 0)),
    ("Head", "Neck", (0, 10.3, 3.2)),
]
for _side, _sign in (("Left", 1), ("Right", -1)):
    MIXAMO += [
        (f"{_side}Shoulder", "Spine2", (_sign * 6.1, 9.1, 0.8)),
        (f"{_side}Arm", f"{_side}Shoulder", (_sign * 12.9, 0, 0)),
        (f"{_side}ForeArm", f"{_side}Arm", (_sign * 27.4, 0, 0)),
        (f"{_side}Hand", f"{_side}ForeArm", (_sign * 27.6, 0, 0)),
    ]
    for _finger, _z in (
        ("Thumb", 3.0),
        ("Index", 2.7),
        ("Middle", 0.5),
        ("Ring", -1.6),
        ("Pinky", -3.5),
    ):
        _base = (_sign * 3.0, -1.0, _z) if _finger == "Thumb" else (_sign * 9.3, 0.1, _z)
        MIXAMO += [
            (f"{_side}Hand{_finger}1", f"{_side}Hand", _base),
            (f"{_side}Hand{_finger}2", f"{_side}Hand{_finger}1", (_sign * 3.5, 0, 0)),
            (f"{_side}Hand{_finger}3", f"{_side}Hand{_finger}2", (_sign * 2.6, 0, 0)),
        ]
    MIXAMO += [
        (f"{_side}UpLeg", "Hips", (_sign * 9.1, -6.6, 0)),
        (f"{_side}Leg", f"{_side}UpLeg", (0, -40.6, -0.4)),
        (f"{_side}Foot", f"{_side}Leg", (0, -42.0, -3.0)),
        (f"{_side}ToeBase", f"{_side}Foot", (0, -8.8, 10.7)),
    ]
MIXAMO_ENDS = {"Head": (0, 18.5, 5.6), "LeftToeBase": (0, 0, 10.0), "RightToeBase": (0, 0, 10.0)}
MIXAMO_ENDS.update(
    {
        f"{s}Hand{f}3": (sign * 2.3, 0, 0)
        for s, sign in (("Left", 1), ("Right", -1))
        for f in ("Thumb", "Index", "Middle", "Ring", "Pinky")
    }
)

AMPLITUDE = {
    "Hips": 25,
    "Spine": 12,
    "Neck": 15,
    "Head": 25,
    "Shoulder": 10,
    "Arm": 45,
    "ForeArm": 45,
    "Hand": 35,
    "UpLeg": 35,
    "Leg": 45,
    "Foot": 25,
    "Toe": 15,
}


def _amplitude(name: str) -> float:
    bare = name.replace("Left", "").replace("Right", "").replace("mixamorig:", "")
    for key in (
        "ForeArm",
        "UpLeg",
        "Shoulder",
        "Arm",
        "Hand",
        "Foot",
        "Toe",
        "Leg",
        "Spine",
        "Neck",
        "Head",
        "Hips",
    ):
        if bare.startswith(key) or key in bare:
            return AMPLITUDE[key]
    return 10.0


def _hinge_axis(name: str) -> str | None:
    """Toes and the outer finger joints bend about one axis only (H-Anim gives them flexion only)."""
    if "Toe" in name:
        return "X"
    if "Hand" in name and name[-1] in "23" and "Thumb" not in name:
        return "Z"  # fingers point along x in the T-pose, palms down: they curl about z
    return None


def synthetic_bvh(rows, ends, prefix="", order="ZYX", frames=60, still=(), seed=0) -> Bvh:
    """A BVH with the given skeleton and smooth random motion (sums of sines) on every joint.

    Joints in `still` do not move (CMU's hip and finger-base joints hold zero in real captures),
    nor do thumb joints 2-3; toes and outer finger joints bend about their hinge axis only.
    """
    rng = np.random.default_rng(seed)
    names = [name for name, _, _ in rows]
    joints, columns, start = [], [], 0
    t = np.arange(frames) / 30.0
    for name, parent, offset in rows:
        root = parent is None
        channels = (("Xposition", "Yposition", "Zposition") if root else ()) + tuple(
            f"{a}rotation" for a in order
        )
        sites = [np.array(ends[name], float)] if name in ends else []
        joints.append(
            BvhJoint(
                prefix + name,
                None if root else names.index(parent),
                np.array(offset, float),
                channels,
                start,
                sites,
            )
        )
        start += len(channels)
        if root:
            scale = 30.0 if prefix else 3.0
            columns += [
                scale * np.sin(0.7 * t),
                offset[1] + 0.05 * scale * np.sin(2.1 * t),
                scale * t,
            ]
        hinge = _hinge_axis(name)
        for axis in order:
            if (
                name in still
                or (hinge is not None and axis != hinge)
                or ("Thumb" in name and name[-1] in "23")
            ):
                columns.append(np.zeros(frames))
                continue
            amplitude = _amplitude(name)
            phases = rng.uniform(0, 2 * np.pi, 2)
            speeds = rng.uniform(0.5, 3.0, 2)
            columns.append(
                amplitude
                * (
                    0.7 * np.sin(speeds[0] * t + phases[0])
                    + 0.3 * np.sin(speeds[1] * t + phases[1])
                )
            )
    return Bvh(joints, 1 / 30.0, np.stack(columns, axis=1), "synthetic.bvh")


def cmu_bvh(**options) -> Bvh:
    return synthetic_bvh(
        CMU,
        CMU_ENDS,
        still=("LHipJoint", "RHipJoint", "LeftFingerBase", "RightFingerBase"),
        **options,
    )


def mixamo_bvh(**options) -> Bvh:
    return synthetic_bvh(MIXAMO, MIXAMO_ENDS, prefix="mixamorig:", order="ZXY", **options)


def end_effector_errors(bvh: Bvh, result) -> dict[str, float]:
    """Largest distance (m) over all frames between the BAP pose and the BVH's FK, per end effector."""
    expected = result.bvh_points(bvh)
    body = result.track.body
    got = result.skeleton.positions(body.values, body.mask)
    checked = [name for name in expected if name in END_EFFECTORS or name.startswith("end:")]
    return {
        name: float(np.linalg.norm(got[name] - expected[name], axis=1).max()) for name in checked
    }


def _assert_end_effectors(bvh: Bvh, result, must_have: set[str]) -> None:
    errors = end_effector_errors(bvh, result)
    assert must_have <= set(errors), f"missing end effectors {must_have - set(errors)}"
    assert max(errors.values()) < TOLERANCE, {k: round(v * 100, 2) for k, v in errors.items()}


def test_mocapbank_file_end_effectors_follow_the_bvh():
    path = shared_path("data", "bvh", "bvhtoolbox_test_mocapbank.bvh")
    bvh = read_bvh(path.read_bytes(), path.name)
    result = bvh_to_track(bvh, "auto")
    assert result.rig == "mocapbank" and result.unmapped == [] and result.track.n_frames == 455
    _assert_end_effectors(
        bvh, result, set(END_EFFECTORS) | {"end:Head", "end:LeftWrist", "end:RightAnkle"}
    )


def test_cmu_rig_end_effectors_follow_the_bvh():
    bvh = cmu_bvh()
    result = bvh_to_track(bvh, "auto")
    assert result.rig == "cmu" and result.unmapped == []
    assert set(result.ignored) == {"LHipJoint", "RHipJoint", "LeftFingerBase", "RightFingerBase"}
    _assert_end_effectors(
        bvh, result, set(END_EFFECTORS) | {"end:Head", "end:LeftToeBase", "end:LThumb"}
    )


def test_mixamo_rig_end_effectors_follow_the_bvh():
    bvh = mixamo_bvh()
    result = bvh_to_track(bvh, "auto")
    assert result.rig == "mixamo" and result.unmapped == []
    _assert_end_effectors(
        bvh,
        result,
        set(END_EFFECTORS)
        | {"end:mixamorig:Head", "end:mixamorig:LeftHandIndex3", "end:mixamorig:RightToeBase"},
    )


def test_t_pose_rest_gives_arms_down_at_zero_and_raised_arms_in_the_rest_pose():
    bvh = mixamo_bvh(frames=2)
    bvh.motion[:, 3:] = 0  # the rest pose itself: a T-pose
    result = bvh_to_track(bvh, "mixamo")
    positions = joint_positions(result.track.body.values[0], result.track.body.mask[0])
    for side in ("l", "r"):
        arm = positions[f"{side}_wrist"] - positions[f"{side}_shoulder"]
        assert abs(arm[1]) < 0.05 * np.linalg.norm(arm)  # horizontal
        assert np.sign(arm[0]) == (1 if side == "l" else -1)
    abduct = result.track.body.values[0, [33, 34]]  # l/r_shoulder_abduct
    assert (
        abduct[0] > 140000 and abduct[1] < -140000
    )  # about +-90 degrees (same axis for both sides)


def test_rotation_order_does_not_change_the_baps():
    path = shared_path("data", "bvh", "bvhtoolbox_test_mocapbank.bvh")
    bvh = read_bvh(path.read_bytes(), path.name)
    reference = bvh_to_track(bvh).track.body
    for order in ("XYZ", "YXZ"):
        other = read_bvh(write_bvh(with_rotation_order(bvh, order), precision=9))
        assert other.joints[3].rotation_order == order
        body = bvh_to_track(other).track.body
        assert np.array_equal(body.mask, reference.mask)
        assert np.abs(body.values - reference.values).max() <= 1


def test_resampling_to_another_frame_rate():
    bvh = cmu_bvh(frames=61)  # 2 s at 30 fps
    result = bvh_to_track(bvh, "cmu", fps=25)
    assert result.track.fps == 25 and result.track.n_frames == 51
    assert np.allclose(result.frame_times, np.arange(51) / 25)
    native = bvh_to_track(bvh, "cmu")
    # frames at common times (every 0.2 s) give the same pose: each path unwraps its own way and
    # holds a joint near its Euler lock its own way, within GIMBAL_TOLERANCE of the rotation
    ours = result.skeleton.positions(result.track.body.values[::5], result.track.body.mask[::5])
    theirs = native.skeleton.positions(native.track.body.values[::6], native.track.body.mask[::6])
    apart = max(float(np.linalg.norm(ours[name] - theirs[name], axis=1).max()) for name in ours)
    assert apart < 2 * GIMBAL_TOLERANCE * 0.6  # two lags, on an arm of about 0.6 m
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))


def test_spine_joint_spreads_its_rotation_over_the_vertebrae():
    bvh = mixamo_bvh(frames=3)
    result = bvh_to_track(bvh, "mixamo")
    values = result.track.body.values
    lumbar = [SKELETON.joint(name).baps["tilt"] - 1 for name in ("vl5", "vl4", "vl3", "vl2", "vl1")]
    assert np.all(values[:, lumbar].std(axis=1) <= 1.0)  # the same share each
    assert np.all(np.abs(values[:, lumbar[0]]) > 0)


def test_without_spreading_the_first_vertebra_takes_the_whole_rotation():
    bvh = mixamo_bvh(frames=20)
    result = bvh_to_track(bvh, "mixamo", spread=False)
    values = result.track.body.values
    for name in ("vl4", "vl3", "vt11", "vc6", "vc1"):
        assert not values[:, SKELETON.joint(name).baps["tilt"] - 1].any()
    assert values[:, SKELETON.joint("vl5").baps["tilt"] - 1].any()
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))


def test_detect_rig_and_unmapped_joints():
    bvh = cmu_bvh(frames=2)
    bvh.joints.append(BvhJoint("Tail", 0, np.array([0.0, -1.0, -1.0]), (), 0))
    result = bvh_to_track(bvh)
    assert result.unmapped == ["Tail"]
    assert detect_rig(mixamo_bvh(frames=2)).name == "mixamo"
    odd = Bvh(
        [BvhJoint("Root", None, np.zeros(3), ()), BvhJoint("Thing", 0, np.ones(3), ())],
        0.1,
        np.zeros((1, 0)),
    )
    with pytest.raises(Mp4fbaError, match="match no built-in rig"):
        detect_rig(odd)


def test_user_rig_map(tmp_path):
    bvh = mixamo_bvh(frames=4)
    for joint in bvh.joints:
        joint.name = (
            joint.name.replace("mixamorig:", "Char_").replace("Left", "L_").replace("Right", "R_")
        )
    text = load_rig_text("mixamo").replace("Left", "L_").replace("Right", "R_")
    map_file = tmp_path / "rig.tsv"
    map_file.write_text(
        text.replace("bvh_joint\thanim\n", "bvh_joint\thanim\n").replace("\nHips", "\nChar_Hips")
    )
    rig = parse_rig_map(map_file.read_text(), str(map_file))
    assert rig.hanim_joints("X:Char_Hips") == ("HumanoidRoot",)
    result = bvh_to_track(bvh, map_file=map_file)
    assert result.rig == "rig"
    assert result.unmapped == [] or all("Char_" in name for name in result.unmapped)


def load_rig_text(name: str) -> str:
    from importlib import resources

    return resources.files("mp4fba.mocap").joinpath("rigs", f"{name}.tsv").read_text()


@pytest.mark.parametrize(
    "text, message",
    [
        ("Hips\tpelvis\n", "not an H-Anim joint"),
        ("Hips\tHumanoidRoot\nChest\tHumanoidRoot\n", "already driven"),
        ("Chest\tvl5 vt1\n", "not a child"),
        ("justonefield\n", "rig map line"),
        ("# only a comment\n", "names no joints"),
    ],
)
def test_bad_rig_maps(text, message):
    with pytest.raises(Mp4fbaError, match=message):
        parse_rig_map(text, "bad.tsv")


def test_builtin_maps_load_and_root_must_map_to_humanoidroot():
    for name in ("cmu", "mixamo", "mocapbank"):
        assert load_rig(name).hanim_joints("Hips") == ("HumanoidRoot",)
    bvh = cmu_bvh(frames=2)
    rig = parse_rig_map("Hips\tsacroiliac\nLeftUpLeg\tl_hip\n")
    with pytest.raises(Mp4fbaError, match="HumanoidRoot"):
        bvh_to_track(bvh, rig)


def turned_rig(bvh: Bvh, turn: np.ndarray) -> Bvh:
    """The same capture in another world frame: every offset, rotation and position turned by `turn`."""
    rotations = bvh.local_rotations()
    joints, columns, start = [], [], 0
    for j, joint in enumerate(bvh.joints):
        joints.append(
            BvhJoint(
                joint.name,
                joint.parent,
                turn @ joint.offset,
                joint.channels,
                start,
                [turn @ site for site in joint.end_sites],
            )
        )
        start += len(joint.channels)
        positions = np.zeros((bvh.n_frames, 3))
        for k, channel in enumerate(joint.channels):
            if channel.endswith("position"):
                positions[:, "XYZ".index(channel[0])] = bvh.motion[:, joint.channel_start + k]
        positions = positions @ turn.T
        angles = euler_angles(turn @ rotations[:, j] @ turn.T, joint.rotation_order)
        rotation_index = 0
        for channel in joint.channels:
            if channel.endswith("position"):
                columns.append(positions[:, "XYZ".index(channel[0])])
            else:
                columns.append(angles[:, rotation_index])
                rotation_index += 1
    return Bvh(joints, bvh.frame_time, np.stack(columns, axis=1), bvh.name)


def test_a_z_up_rig_facing_elsewhere_gives_the_same_baps():
    path = shared_path("data", "bvh", "bvhtoolbox_test_mocapbank.bvh")
    bvh = read_bvh(path.read_bytes(), path.name)
    z_up = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # y -> z
    facing = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # then a quarter turn about the new up
    turned = turned_rig(bvh, facing @ z_up)
    _, before = bvh.forward_kinematics()
    _, after = turned.forward_kinematics()
    assert np.allclose(after, before @ (facing @ z_up).T, atol=1e-6)
    reference = bvh_to_track(bvh).track.body
    body = bvh_to_track(turned).track.body
    assert np.array_equal(body.mask, reference.mask)
    assert np.abs(body.values - reference.values).max() <= 2


def test_a_bvh_without_frames_is_refused():
    bvh = cmu_bvh(frames=1)
    bvh.motion = bvh.motion[:0]
    with pytest.raises(Mp4fbaError, match="no frames"):
        bvh_to_track(bvh)


def test_turning_on_the_spot_keeps_the_body_turn_continuous():
    bvh = mixamo_bvh(frames=90)
    root = bvh.joints[0]
    turn = root.channel_start + 3 + root.rotation_order.index("Y")
    bvh.motion[:, root.channel_start + 3 : root.channel_start + 6] = 0
    bvh.motion[:, turn] = np.linspace(0, 540, 90)  # one and a half turns
    result = bvh_to_track(bvh, "mixamo")
    body_turn = result.track.body.values[:, SKELETON.joint("HumanoidRoot").baps["rt_body_turn"] - 1]
    bap = SKELETON.joint("HumanoidRoot").baps["rt_body_turn"]
    limit = CODABLE_LIMIT[bap - 1] / 1e-5
    steps = np.diff(body_turn)
    # continuous while it can be coded (the widest BAP range, about 181 degrees); past it, one
    # whole turn back, where the same pose is codable
    turn = 2 * np.pi / 1e-5
    assert np.abs(body_turn).max() <= limit + 1
    assert np.abs(steps - turn * np.round(steps / turn)).max() < 20000
    assert np.count_nonzero(np.abs(steps) > 20000) == 1
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))


@settings(max_examples=8, deadline=None)
@given(
    st.integers(0, 10_000),
    st.sampled_from(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]),
    st.sampled_from(["cmu", "mixamo"]),
)
def test_any_rotation_order_gives_the_same_baps(seed, order, rig):
    bvh = (cmu_bvh if rig == "cmu" else mixamo_bvh)(frames=6, seed=seed)
    reference = bvh_to_track(bvh, rig).track.body
    other = read_bvh(write_bvh(with_rotation_order(bvh, order), precision=10))
    body = bvh_to_track(other, rig).track.body
    assert np.array_equal(body.mask, reference.mask)
    assert np.abs(body.values - reference.values).max() <= 1


def _set_rotation(bvh: Bvh, name: str, degrees: dict[str, float]) -> None:
    joint = bvh.joints[bvh.index(name)]
    for k, axis in enumerate(joint.rotation_order):
        bvh.motion[:, joint.channel_start + k] = degrees.get(axis, 0.0)


def _degrees(result, name: str) -> np.ndarray:
    return result.track.body.values[:, bap_by_name(name).number - 1] * 1e-5 * 180 / np.pi


def test_mixamo_fingers_curled_about_their_own_axis_give_that_flexion():
    # the real capture: right fingers constant Z 65, Y 3, X 4; the left hand near 0
    bvh = mixamo_bvh(frames=20)
    for finger in ("Index", "Middle", "Ring", "Pinky"):
        for k in (1, 2, 3):
            _set_rotation(bvh, f"mixamorig:RightHand{finger}{k}", {"Z": 65, "Y": 3, "X": 4})
            _set_rotation(bvh, f"mixamorig:LeftHand{finger}{k}", {})
    result = bvh_to_track(bvh, "mixamo")
    for finger in ("index", "middle", "ring", "pinky"):
        for k in (2, 3):
            assert np.all(np.abs(_degrees(result, f"r_{finger}{k}_flexion") - 65) < 5)
            assert np.all(np.abs(_degrees(result, f"l_{finger}{k}_flexion")) < 1)
    _assert_end_effectors(
        bvh, result, {"end:mixamorig:RightHandPinky3", "end:mixamorig:LeftHandIndex3"}
    )
    encode(result.track, EncoderSettings(bap_steps="visage"))
    try:  # the std table cannot code a T-pose shoulder (about 80 degrees), but every finger
        encode(result.track, EncoderSettings(bap_steps="std"))
    except Mp4fbaError as error:
        assert "shoulder" in error.message, error.message


def _capture_120hz(seed: int) -> Bvh:
    """A CMU take at 120 Hz: shoulders within -110..+68 degrees on every channel (as the issue's
    real take), elbows and knees bending about their hinge axis."""
    bvh = cmu_bvh(frames=480, seed=seed)
    bvh.frame_time = 1 / 120
    for joint in bvh.joints:
        channels = slice(
            joint.channel_start + (3 if joint.parent is None else 0),
            joint.channel_start + len(joint.channels),
        )
        if joint.name in ("LeftArm", "RightArm"):
            motion = bvh.motion[:, channels]
            bvh.motion[:, channels] = -21 + 89 * motion / np.abs(motion).max(axis=0)
        hinge = {"LeftForeArm": "Y", "RightForeArm": "Y", "LeftLeg": "X", "RightLeg": "X"}.get(
            joint.name
        )
        if hinge:
            bend = 10 + 50 * (1 - np.cos(np.arange(bvh.n_frames) / 40.0))  # never quite straight
            _set_rotation(bvh, joint.name, {hinge: -bend if joint.name.endswith("Leg") else bend})
    return bvh


@pytest.mark.parametrize("seed", [0, 1])
def test_cmu_shoulders_stay_within_what_a_stream_codes(seed):
    bvh = _capture_120hz(seed)
    result = bvh_to_track(bvh, "cmu")
    body = result.track.body
    rotations = [d.bap - 1 for d in SKELETON.dofs.values() if d.kind == "rotation"]
    radians = body.values[:, rotations] * 1e-5
    assert np.all(np.abs(radians) <= CODABLE_LIMIT[rotations] + 1e-5)  # the old code: -583 degrees
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))
    encode(result.track, EncoderSettings(bap_steps="visage"))
    # the hinges follow their bend smoothly: no jump between frames beyond the motion's own
    for name in ("l_elbow_flexion", "r_knee_flexion"):
        assert np.abs(np.diff(_degrees(result, name))).max() < 3


def _t_pose_take(seed: int, frames: int = 720) -> Bvh:
    """A CMU take at 120 Hz: arms held in the rig's T-pose (about 75 degrees of abduction) with
    capture jitter for 1 s, then raised and lowered through the horizontal (the BAP shoulder's
    Euler lock) at an arm's pace; elbows and knees bent, the rest calm."""
    bvh = cmu_bvh(frames=frames, seed=seed)
    bvh.frame_time = 1 / 120
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 120
    for joint in bvh.joints:
        channels = slice(
            joint.channel_start + (3 if joint.parent is None else 0),
            joint.channel_start + len(joint.channels),
        )
        n = channels.stop - channels.start
        if joint.name in ("LeftArm", "RightArm"):
            raised = np.clip(t - 1.0, 0, 1)[:, None]
            swing = 40 * np.sin(
                2 * np.pi * rng.uniform(0.2, 0.5, n) * t[:, None] + rng.uniform(0, 6, n)
            )
            bvh.motion[:, channels] = rng.normal(0, 0.3, (frames, n)) + raised * swing
        else:
            bvh.motion[:, channels] *= 0.25
    for name in ("LeftForeArm", "RightForeArm"):
        _set_rotation(bvh, name, {"Y": 30 + 20 * np.sin(2 * t)})
    for name in ("LeftLeg", "RightLeg"):
        _set_rotation(bvh, name, {"X": -(15 + 10 * np.sin(3 * t))})
    return bvh


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cmu_t_pose_shoulders_move_no_faster_than_the_bvh(seed):
    """The issue's take: shoulders swung 54-73 degrees per frame. In the T-pose hold a shoulder
    BAP moves no more than the BVH's own channels do; passing the Euler lock it moves as fast as
    that lock asks within GIMBAL_TOLERANCE (the old code: 87 degrees per frame on seed 2)."""
    bvh = _t_pose_take(seed)
    result = bvh_to_track(bvh, "cmu")
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))
    own_step = np.abs(np.diff(bvh.motion[:, 6:], axis=0)).max()  # every rotation channel
    for side in "lr":
        flexion, abduct, twisting = (
            _degrees(result, f"{side}_shoulder_{n}") for n in ("flexion", "abduct", "twisting")
        )
        steps = np.maximum(np.abs(np.diff(flexion)), np.abs(np.diff(twisting)))
        steps = np.minimum(steps, np.abs(steps - 360))  # a whole turn kept within the codable range
        from_lock = np.minimum(np.abs(np.abs(abduct[1:]) - 90), np.abs(np.abs(abduct[:-1]) - 90))
        assert steps[:119].max() <= 2.5 * own_step, (side, steps[:119].max(), own_step)
        assert steps.max() < 25, (side, steps.max())  # the greedy lag of the last pass: 43
        assert np.all(steps[from_lock > 7] <= 10 * own_step), side


def _xzy_matrices(angles: np.ndarray) -> np.ndarray:
    """R = Rx(a) Rz(b) Ry(c) per frame of angles (frames, 3)."""
    x, z, y = (angles[:, k, None] * np.eye(3)[axis] for k, axis in ((0, 0), (1, 2), (2, 1)))
    return rotation_from_vector(x) @ rotation_from_vector(z) @ rotation_from_vector(y)


def _missed(one: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The angle (rad) between two stacks of rotations."""
    between = np.swapaxes(one, 1, 2) @ other
    return np.arccos(np.clip((np.trace(between, axis1=1, axis2=2) - 1) / 2, -1, 1))


def test_steady_near_gimbal_holds_the_locked_angles_within_the_tolerance():
    frames = 200
    t = np.linspace(0, 1, frames)
    b = np.radians(
        89.8 + 0.1 * np.sin(6 * t)
    )  # a shoulder held a fraction of a degree off the lock
    a = np.pi * np.clip(
        (t - 0.45) * 10, 0, 1
    )  # whose exact a (and c) swing half a turn in 20 frames
    exact = np.stack([a, b, a + 0.4 + 0.3 * t], axis=1)  # c - a slow, as at a real lock
    steps = np.full(frames, 0.05)
    held = steady_near_gimbal(_xzy_matrices(exact), exact, steps, 0.02)
    assert _missed(_xzy_matrices(exact), _xzy_matrices(held)).max() <= 0.02 + 1e-6
    # a at the rotation's own pace, c with it plus the slow drift of c - a
    assert np.abs(np.diff(held[:, [0, 2]], axis=0)).max() <= 0.05 + 0.3 / (frames - 1) + 1e-5
    assert np.abs(np.diff(exact[:, 0])).max() > 0.15


def least_first_angle_step(rotations: np.ndarray, first: np.ndarray, tolerance: float):
    """The lower bound on the largest frame-to-frame step of a (R = Rx(a) Rz(b) Ry(c)) over
    every angle set within `tolerance` of its rotation, from pairs of frames; the step beyond
    which a path might change branch (the bound holds for every path when below it); and
    whether some frame comes within `tolerance` of the lock (there a path may change branch
    at no cost, and the bound is only that of paths keeping theirs).

    A rotation within `tolerance` of R has u = R e_y within `tolerance` of its own, so its a
    (u's longitude about x, modulo pi) lies within asin(sin(tolerance) / sin d) of the exact
    one, d u's distance from +-x; from frame i to frame j a must cross the gap between those
    intervals, at least (gap) / (j - i) per frame. A path could only leave the intervals'
    continuation (centre + n pi) by a step of pi - |centre step| - both half widths.
    """
    centre, half = first_angle_intervals(rotations, first, tolerance)
    i, j = np.triu_indices(len(centre), 1)
    low, high = centre - half, centre + half
    with np.errstate(invalid="ignore"):
        gap = np.maximum(low[j] - high[i], low[i] - high[j]) / (j - i)
    bound = float(np.max(np.where(np.isfinite(gap), gap, 0.0), initial=0.0))
    finite = np.isfinite(half[1:]) & np.isfinite(half[:-1])
    branch = np.pi - np.abs(np.diff(centre)) - half[1:] - half[:-1]
    return bound, float(np.min(branch[finite], initial=np.pi)), bool(np.isinf(half).any())


def _gimbal_calls(monkeypatch, bvh: Bvh):
    """(rotations, exact angles, own steps, chosen angles) of every 3-DOF joint's fit."""
    import mp4fba.mocap.retarget as retarget

    calls = []

    def recorded(rotations, angles, steps, tolerance):
        chosen = steady_near_gimbal(rotations, angles, steps, tolerance)
        calls.append((rotations, angles, steps, chosen))
        return chosen

    monkeypatch.setattr(retarget, "steady_near_gimbal", recorded)
    return retarget.bvh_to_track(bvh, "cmu"), calls


@pytest.mark.parametrize("seed", [0, 1])
def test_passes_near_the_lock_step_no_more_than_the_tolerance_allows(monkeypatch, seed):
    """Every 3-DOF joint of the 120 Hz take: a moves at the rotation's own pace or, where the
    lock forces it, by the least step any angle set within GIMBAL_TOLERANCE allows."""
    bvh = _capture_120hz(seed)
    result, calls = _gimbal_calls(monkeypatch, bvh)
    forced = []
    for rotations, exact, own, chosen in calls:
        assert _missed(rotations, _xzy_matrices(chosen)).max() <= GIMBAL_TOLERANCE + 1e-6
        bound, branch, free = least_first_angle_step(rotations, exact[:, 0], GIMBAL_TOLERANCE)
        assert bound <= branch and not free  # no path changing branch does better
        steps = np.abs(np.diff(chosen[:, 0]))
        assert np.all(steps <= np.maximum(own[1:], bound) + 1e-6)
        if steps.max() > own.max() + 1e-6:
            assert steps.max() >= bound - 1e-6  # a lower bound: nothing goes below it
            forced.append((steps.max(), bound, _least_exact_step(exact)))
    assert forced  # the take's shoulders do pass near the lock
    for achieved, bound, exact_bound in forced:
        assert abs(achieved - bound) < 1e-6 and achieved < exact_bound
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))


def _least_exact_step(exact: np.ndarray) -> float:
    """The least largest step of a over exact angle sets: a is its own interval, zero wide."""
    return float(np.abs(np.diff(np.unwrap(exact[:, 0], period=np.pi))).max())


def test_continuous_euler_picks_the_set_nearest_the_frame_before():
    angles = np.array([[0.1, 1.5, 0.2], [0.1 + np.pi, np.pi - 1.52, 0.25 + np.pi]])
    chosen = continuous_euler(angles)
    assert np.allclose(chosen[1], [0.1, 1.52, 0.25 - 2 * np.pi + 2 * np.pi], atol=1e-9)
    lacking_z = continuous_euler(np.array([[np.pi - 0.1, np.pi - 0.05, 0.0]]), (True, False, True))
    assert abs(lacking_z[0, 1]) < 0.1  # the set whose missing angle is nearest zero


def test_unwrap_within_keeps_turns_inside_the_limit():
    turning = np.linspace(0, 3 * np.pi, 50)[:, None]
    free = unwrap_within(np.angle(np.exp(1j * turning)), np.array([10.0]))
    assert np.allclose(free, turning)
    bounded = unwrap_within(np.angle(np.exp(1j * turning)), np.array([np.pi + 0.1]))
    assert np.all(np.abs(bounded) <= np.pi + 0.1)


CMU_ASF_NAMES = {
    "Hips": "root",
    "LHipJoint": "lhipjoint",
    "LeftUpLeg": "lfemur",
    "LeftLeg": "ltibia",
    "LeftFoot": "lfoot",
    "LeftToeBase": "ltoes",
    "LowerBack": "lowerback",
    "Spine": "upperback",
    "Spine1": "thorax",
    "Neck": "lowerneck",
    "Neck1": "upperneck",
    "Head": "head",
    "LeftShoulder": "lclavicle",
    "LeftArm": "lhumerus",
    "LeftForeArm": "lradius",
    "LeftHand": "lwrist",
    "LeftFingerBase": "lhand",
    "LeftHandIndex1": "lfingers",
    "LThumb": "lthumb",
}
CMU_ASF_NAMES.update(
    {
        k.replace("Left", "Right").replace("LH", "RH").replace("LT", "RT"): "r" + v[1:]
        for k, v in list(CMU_ASF_NAMES.items())
        if v.startswith("l") and v != "lowerback" and v != "lowerneck"
    }
)


def test_cmu_rig_covers_the_asf_bone_names():
    bvh = cmu_bvh(frames=30)
    for joint in bvh.joints:
        joint.name = CMU_ASF_NAMES[joint.name]
    for rig in ("cmu", "auto"):
        result = bvh_to_track(bvh, rig)
        assert result.rig == "cmu" and result.unmapped == []
    _assert_end_effectors(bvh, result, set(END_EFFECTORS))


def test_cmu_rig_covers_the_daz_friendly_names():
    names = ["hip", "abdomen", "chest", "neck", "head", "leftEye", "rightEye"]
    for s in "lr":
        names += [
            f"{s}{part}"
            for part in (
                "Collar",
                "Shldr",
                "ForeArm",
                "Hand",
                "Thumb1",
                "Thumb2",
                "Index1",
                "Index2",
                "Mid1",
                "Mid2",
                "Ring1",
                "Ring2",
                "Pinky1",
                "Pinky2",
                "Buttock",
                "Thigh",
                "Shin",
                "Foot",
            )
        ]
    bvh = Bvh(
        [BvhJoint(name, None if k == 0 else 0, np.zeros(3), ()) for k, name in enumerate(names)],
        0.1,
        np.zeros((1, 0)),
    )
    rig = load_rig("cmu", bvh)
    assert rig.share_known(bvh) == 1.0 and detect_rig(bvh).name == "cmu"
    assert rig.hanim_joints("rShin") == ("r_knee",)
