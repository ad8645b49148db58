"""BVH reader and writer: variants in the wild, malformed files, rotation orders."""

from __future__ import annotations

import contextlib
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.formats.bvh import (
    Bvh,
    BvhJoint,
    axis_rotations,
    euler_angles,
    read_bvh,
    with_rotation_order,
    write_bvh,
)
from tests.conftest import shared_path

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 20 0
    }
  }
  JOINT LeftHip
  {
    OFFSET 9 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftKnee
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 -45 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 90 2 0 0 0 0 0 0 0 0 0 0 0 0
1 90 2 0 0 90 0 0 0 0 45 0 0 0 0
"""


def test_reads_the_small_file():
    bvh = read_bvh(SMALL, "small.bvh")
    assert [j.name for j in bvh.joints] == ["Hips", "Chest", "LeftHip", "LeftKnee"]
    assert [j.parent for j in bvh.joints] == [None, 0, 0, 2]
    assert bvh.n_frames == 2 and bvh.n_channels == 15 and bvh.fps == pytest.approx(25)
    assert bvh.joints[0].rotation_order == "ZXY"
    assert np.allclose(bvh.joints[3].end_sites[0], [0, -45, 0])
    _, positions = bvh.forward_kinematics()
    assert np.allclose(positions[0, 3], [10, 45, 2])
    # frame 1: the root turns 90 degrees about Y, the hip 45 about X: the knee swings forward-left
    assert np.allclose(positions[1, 2], [1, 90, -7])
    assert np.allclose(
        positions[1, 3], [1 - 45 * np.sin(np.radians(45)), 90 - 45 * np.cos(np.radians(45)), -7]
    )


@pytest.mark.parametrize("variant", ["crlf", "tabs", "spaces", "braces", "case", "bom"])
def test_variants_in_the_wild_read_the_same(variant):
    text = SMALL
    if variant == "crlf":
        text = text.replace("\n", "\r\n")
    elif variant == "tabs":
        text = text.replace("  ", "\t")
    elif variant == "spaces":
        text = "\n\n" + text.replace(" ", "   ").replace("\n", "  \n").replace(
            "MOTION", "MOTION\n\n"
        )
    elif variant == "braces":
        text = text.replace("ROOT Hips\n{", "ROOT Hips {").replace(
            "JOINT Chest\n  {", "JOINT Chest {"
        )
    elif variant == "case":
        text = text.replace("Zrotation", "ZROTATION").replace("End Site", "End site")
    data = text.encode()
    if variant == "bom":
        data = b"\xef\xbb\xbf" + data
    reference, bvh = read_bvh(SMALL), read_bvh(data)
    assert [j.name for j in bvh.joints] == [j.name for j in reference.joints]
    assert np.array_equal(bvh.motion, reference.motion)
    assert [j.channels for j in bvh.joints] == [j.channels for j in reference.joints]


def test_joint_without_channels_and_frame_header_spacing():
    text = (
        SMALL.replace("    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site", "    End Site")
        .replace("Frames: 2", "Frames:2")
        .replace("Frame Time: 0.04", "Frame Time:\t0.04")
    )
    text = text.replace("1 90 2 0 0 0 0 0 0 0 0 0 0 0 0", "1 90 2 0 0 0 0 0 0 0 0 0")
    text = text.replace("1 90 2 0 0 90 0 0 0 0 45 0 0 0 0", "1 90 2 0 0 90 0 45 0 0 0 0")
    bvh = read_bvh(text)
    assert bvh.joints[1].channels == () and bvh.n_channels == 12


def _error_line(text: str) -> int | None:
    with pytest.raises(Mp4fbaError) as caught:
        read_bvh(text, "bad.bvh")
    assert caught.value.file == "bad.bvh"
    return caught.value.line


def _line_of(text: str, needle: str) -> int:
    return next(n for n, line in enumerate(text.splitlines(), 1) if line.strip() == needle)


def test_channel_count_mismatch_names_the_line():
    text = SMALL.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT LeftKnee",
        "CHANNELS 3 Zrotation Xrotation\n    JOINT LeftKnee",
    )
    assert _error_line(text) == _line_of(text, "CHANNELS 3 Zrotation Xrotation")


def test_frame_with_too_few_values_names_the_line():
    text = SMALL.replace("1 90 2 0 0 90 0 0 0 0 45 0 0 0 0", "1 90 2 0 0 90 0 0 0 0 45 0 0 0")
    assert _error_line(text) == len(text.splitlines())


def test_truncated_motion_is_an_error():
    text = SMALL.replace("Frames: 2", "Frames: 5")
    line = _error_line(text)
    assert line == len(text.splitlines()) + 1


def test_truncated_hierarchy_is_an_error():
    text = SMALL[: SMALL.index("JOINT LeftKnee")]
    assert _error_line(text) is not None


def test_non_numeric_values_name_the_line():
    text = SMALL.replace("0 0 45 0 0 0 0", "0 0 4x5 0 0 0 0")
    assert _error_line(text) == len(text.splitlines())
    text = SMALL.replace("OFFSET 9 0 0", "OFFSET 9 nan 0")
    assert _error_line(text) == _line_of(text, "OFFSET 9 nan 0")
    text = SMALL.replace("Frame Time: 0.04", "Frame Time: fast")
    assert _error_line(text) == _line_of(text, "Frame Time: fast")


@pytest.mark.parametrize(
    "change",
    [
        ("HIERARCHY", "HIERARCH"),
        ("Frame Time: 0.04", "Frame Time: 0"),
        ("Frames: 2", "Frames: -1"),
        ("CHANNELS 6", "CHANNELS 7"),
        ("Zrotation Xrotation Yrotation\n    JOINT", "Zrotation Zrotation Yrotation\n    JOINT"),
        ("Xposition", "Wposition"),
        ("OFFSET 0 10 0", "OFFSET 0 10"),
        ("MOTION", "MOTON"),
    ],
)
def test_malformed_files_give_an_error_with_a_line(change):
    text = SMALL.replace(*change)
    assert text != SMALL
    assert _error_line(text) is not None


def test_more_frames_than_declared_is_an_error():
    text = SMALL.replace("Frames: 2", "Frames: 1")
    assert _error_line(text) == len(text.splitlines())


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(SMALL) - 1), st.integers(1, 20), st.text(max_size=4))
def test_damaged_files_fail_only_with_mp4fbaerror(start, length, insert):
    text = SMALL[:start] + insert + SMALL[start + length :]
    with contextlib.suppress(Mp4fbaError):
        read_bvh(text)


def test_euler_angles_invert_every_order():
    rng = np.random.default_rng(7)
    for order in ("".join(p) for p in itertools.permutations("XYZ")):
        angles = rng.uniform(-170, 170, (200, 3))
        angles[:5, 1] = 90
        rotation = (
            axis_rotations(order[0], np.radians(angles[:, 0]))
            @ axis_rotations(order[1], np.radians(angles[:, 1]))
            @ axis_rotations(order[2], np.radians(angles[:, 2]))
        )
        back = euler_angles(rotation, order)
        again = (
            axis_rotations(order[0], np.radians(back[:, 0]))
            @ axis_rotations(order[1], np.radians(back[:, 1]))
            @ axis_rotations(order[2], np.radians(back[:, 2]))
        )
        assert np.allclose(rotation, again, atol=1e-9)


def test_the_shared_mocapbank_file_reads_and_round_trips():
    path = shared_path("data", "bvh", "bvhtoolbox_test_mocapbank.bvh")
    bvh = read_bvh(path.read_bytes(), path.name)
    assert len(bvh.joints) == 19 and bvh.n_frames == 455
    assert bvh.fps == pytest.approx(30, rel=1e-4)
    again = read_bvh(write_bvh(bvh))
    assert np.array_equal(again.motion, bvh.motion)
    assert [j.offset.tolist() for j in again.joints] == [j.offset.tolist() for j in bvh.joints]


@pytest.mark.parametrize("order", ["XYZ", "YZX", "ZYX"])
def test_changing_the_rotation_order_keeps_the_motion(order):
    bvh = read_bvh(SMALL)
    rng = np.random.default_rng(3)
    bvh.motion[:, 3:] = rng.uniform(-120, 120, bvh.motion[:, 3:].shape)
    changed = read_bvh(write_bvh(with_rotation_order(bvh, order), precision=9))
    assert changed.joints[2].rotation_order == order
    _, before = bvh.forward_kinematics()
    _, after = changed.forward_kinematics()
    assert np.allclose(before, after, atol=1e-6)


@st.composite
def random_bvh(draw):
    count = draw(st.integers(1, 6))
    joints = []
    start = 0
    orders = ["".join(p) for p in itertools.permutations("XYZ")]
    for index in range(count):
        parent = None if index == 0 else draw(st.integers(0, index - 1))
        rotation = draw(st.sampled_from(orders + [""]))
        positions = (
            ("Xposition", "Yposition", "Zposition") if index == 0 or draw(st.booleans()) else ()
        )
        channels = positions + tuple(f"{a}rotation" for a in rotation)
        offset = np.array(draw(st.lists(st.floats(-100, 100), min_size=3, max_size=3)))
        sites = [offset * 0.5] if draw(st.booleans()) else []
        joints.append(BvhJoint(f"joint{index}", parent, offset, channels, start, sites))
        start += len(channels)
    frames = draw(st.integers(0, 4))
    motion = np.array(
        draw(st.lists(st.floats(-360, 360), min_size=frames * start, max_size=frames * start))
    )
    return Bvh(joints, draw(st.floats(0.001, 1.0)), motion.reshape(frames, start))


@settings(max_examples=60, deadline=None)
@given(random_bvh())
def test_write_then_read_gives_the_same_file(bvh):
    again = read_bvh(write_bvh(bvh, precision=9))

    def described(b):
        return {
            j.name: (
                b.joints[j.parent].name if j.parent is not None else None,
                j.channels,
                len(j.end_sites),
            )
            for j in b.joints
        }

    assert described(again) == described(bvh)
    assert again.n_frames == bvh.n_frames
    assert again.frame_time == pytest.approx(bvh.frame_time, abs=1e-9)
    order = [again.index(j.name) for j in bvh.joints]
    for joint in bvh.joints:
        other = again.joints[again.index(joint.name)]
        assert np.allclose(
            again.motion[:, other.channel_start : other.channel_start + len(other.channels)],
            bvh.motion[:, joint.channel_start : joint.channel_start + len(joint.channels)],
            atol=1e-8,
        )
    _, before = bvh.forward_kinematics()
    _, after = again.forward_kinematics()
    assert np.allclose(before, after[:, order], atol=1e-6)
