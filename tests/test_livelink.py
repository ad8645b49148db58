"""Live Link Face CSV in: each blendshape alone moves the FAPs the mapping names, the face moves
the right way, timecodes and resampling, unknown columns reported, bad files located."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.cli import main
from mp4fba.compositor.avatar import default_face, feature_point_bindings
from mp4fba.compositor.face import FaceDeformer
from mp4fba.errors import Mp4fbaError
from mp4fba.formats.livelink import column_rules, livelink_track, read_capture, read_livelink
from mp4fba.params import fap
from tests.livelink_capture import ANGLES, BLENDSHAPES, HEADER, capture_csv

FRAMES = 31


def _ramp() -> np.ndarray:
    return np.linspace(0.0, 1.0, FRAMES)


def _track(columns: dict[str, np.ndarray], fps: float | None = None, **kw):
    return livelink_track(read_capture(capture_csv(columns, FRAMES, **kw), "cap.csv"), fps)


def test_the_mapping_names_every_arkit_blendshape_and_angle_column():
    rules = column_rules()
    assert sorted(c for c, r in rules.items() if r.kind == "shape") == sorted(BLENDSHAPES)
    assert set(HEADER) <= set(rules)
    assert {c for c, r in rules.items() if r.kind == "known"} == {
        "Timecode",
        "BlendShapeCount",
        "LeftEyeRoll",
        "RightEyeRoll",
    }


@pytest.mark.parametrize("shape", BLENDSHAPES + ANGLES)
def test_each_column_alone_moves_the_faps_its_rule_names_in_their_direction(shape):
    rule = column_rules()[shape]
    values = _ramp() * (0.3 if shape in ANGLES else 1.0)
    track = _track({shape: values})
    moved = np.nonzero(np.abs(track.face.values).max(axis=0))[0] + 1
    expected = {number: 0.0 for number, _ in rule.faps}
    for number, amount in rule.faps:
        expected[number] += amount
    assert set(moved.tolist()) == {n for n, a in expected.items() if a}
    last = track.face.values[-1]
    scale = 0.3 if shape in ANGLES else 1.0
    for number, amount in expected.items():
        assert last[number - 1] == pytest.approx(amount * scale, abs=1)
        assert np.all(np.diff(track.face.values[:, number - 1]) * np.sign(amount) >= 0)


@pytest.fixture(scope="module")
def face():
    model = default_face()
    return FaceDeformer(model), feature_point_bindings()


# (column, feature point, axis, sign): the face's left is +x, up +y, forward +z
DIRECTIONS = [
    ("JawOpen", "2.1", 1, -1),
    ("JawLeft", "2.1", 0, +1),
    ("JawRight", "2.1", 0, -1),
    ("EyeBlinkLeft", "3.1", 1, -1),
    ("EyeBlinkRight", "3.2", 1, -1),
    ("EyeWideLeft", "3.1", 1, +1),
    ("EyeSquintLeft", "3.3", 1, +1),
    ("MouthSmileLeft", "8.3", 1, +1),
    ("MouthSmileRight", "8.4", 1, +1),
    ("MouthFrownLeft", "8.3", 1, -1),
    ("MouthFrownRight", "8.4", 1, -1),
    ("MouthLeft", "8.3", 0, +1),
    ("MouthRight", "8.4", 0, -1),
    ("MouthPucker", "8.1", 2, +1),
    ("MouthUpperUpLeft", "2.6", 1, +1),
    ("BrowInnerUp", "4.1", 1, +1),
    ("BrowInnerUp", "4.2", 1, +1),
    ("BrowDownLeft", "4.1", 1, -1),
    ("BrowDownRight", "4.2", 1, -1),
    ("BrowOuterUpLeft", "4.5", 1, +1),
    ("BrowOuterUpRight", "4.6", 1, +1),
    ("HeadYaw", "9.3", 0, +1),
    ("HeadPitch", "9.3", 1, -1),
    ("LeftEyeYaw", "3.5", 0, +1),
    ("RightEyePitch", "3.6", 1, -1),
]


@pytest.mark.parametrize(("column", "point", "axis", "sign"), DIRECTIONS)
def test_a_blendshape_moves_the_default_face_the_way_its_name_says(face, column, point, axis, sign):
    deformer, bindings = face
    track = _track({column: _ramp() * (0.2 if column in ANGLES else 1.0)})
    rest = deformer.feature_point(deformer.deform(np.zeros(68)), point, bindings)
    moved = deformer.feature_point(
        deformer.deform(track.face.values[-1].astype(float)), point, bindings
    )
    assert (moved - rest)[axis] * sign > 1e-4, (column, point, moved - rest)


def test_eye_rotation_columns_replace_the_eye_look_shapes():
    both = _track({"EyeLookOutLeft": _ramp(), "LeftEyeYaw": _ramp() * 0.1})
    assert both.face.values[-1, 22] == pytest.approx(10000, abs=1)
    shapes_only = _track({"EyeLookOutLeft": _ramp()})
    assert shapes_only.face.values[-1, 22] == pytest.approx(52360, abs=1)


def test_timecodes_give_the_rate_and_the_capture_is_resampled_to_fps():
    capture = read_capture(capture_csv({"JawOpen": _ramp()[:20]}, 20, rate=30), "c.csv")
    assert capture.timecode_rate == 60  # under one second: the frame field never rolls over
    long = np.linspace(0, 1, 75)
    capture = read_capture(capture_csv({"JawOpen": long}, 75, rate=30), "c.csv")
    assert capture.timecode_rate == 30 and capture.times[-1] == pytest.approx(74 / 30)
    track = livelink_track(capture, 25.0)
    assert track.fps == 25.0 and track.n_frames == int(74 / 30 * 25) + 1
    times = np.arange(track.n_frames) / 25.0
    assert np.allclose(track.face.values[:, 2], np.round(times / (74 / 30) * 1024), atol=1)


def test_unknown_columns_are_reported_not_guessed():
    header = [*HEADER, "MouthWhistle", "mysteryValue"]
    text = capture_csv({"MouthWhistle": _ramp()}, FRAMES, header=header)
    capture = read_capture(text, "c.csv")
    notes = " ".join(capture.notes)
    assert "MouthWhistle, mysteryValue" in notes and "LeftEyeRoll, RightEyeRoll" in notes
    assert not np.any(livelink_track(capture).face.values)


def test_encode_reads_a_capture_csv(tmp_path, capsys):
    from mp4fba.fba.decoder import decode

    path = tmp_path / "capture.csv"
    path.write_text(capture_csv({"JawOpen": _ramp(), "HeadYaw": _ramp() * 0.2}, FRAMES))
    out = tmp_path / "capture.fba"
    assert main(["encode", str(path), "-o", str(out), "--fps", "30"]) == 0
    assert "LeftEyeRoll" in capsys.readouterr().err
    decoded = decode(out.read_bytes())
    assert decoded.track.fps == 30.0 and decoded.track.n_frames == 16
    track, _ = read_livelink(path, 30.0)
    steps = np.array([fap(n).step for n in range(1, 69)])  # fap_quant 1: within half a step
    assert np.all(np.abs(decoded.track.face.values - track.face.values) <= steps / 2 + 1)


@pytest.mark.parametrize(
    ("edit", "message", "line"),
    [
        (lambda t: t[: len(t) * 2 // 3].rsplit(",", 3)[0], "fields but the header", "last"),
        (lambda t: t.replace("0.500000", "abc", 1), "not a number", 17),
        (lambda t: t.replace("01:00:00:05.000", "01:00:00-05", 1), "timecode", 7),
        (lambda t: t.replace("01:00:00:05.000", "01:00:00:03.000", 1), "does not come after", 7),
        (lambda t: t.replace("0.500000", "1.600000", 1), "outside 0..1", 17),
        (lambda t: "Time," + t.split(",", 1)[1], "not a Live Link Face header", 1),
        (lambda t: t.split("\n")[0] + "\n", "no frames", 1),
        (lambda t: "", "empty", 1),
    ],
)
def test_a_bad_capture_gives_one_located_sentence(edit, message, line):
    text = edit(capture_csv({"JawOpen": _ramp()}, FRAMES))
    with pytest.raises(Mp4fbaError, match=message) as caught:
        read_capture(text, "bad.csv")
    error = caught.value
    assert error.file == "bad.csv" and error.line is not None and "\n" not in str(error)
    if line == "last":
        assert error.line == len(text.rstrip("\n").split("\n"))
    elif line is not None:
        assert error.line == line


def test_angles_in_degrees_are_refused_with_the_column():
    text = capture_csv({"HeadYaw": _ramp() * 30}, FRAMES)
    with pytest.raises(Mp4fbaError, match=r"HeadYaw .* radians") as caught:
        read_capture(text, "deg.csv")
    assert caught.value.column == HEADER.index("HeadYaw") + 1


@given(st.data())
@settings(max_examples=60, deadline=None)
def test_a_mangled_capture_fails_only_with_a_located_sentence(data):
    text = capture_csv({"JawOpen": _ramp()[:6], "HeadYaw": _ramp()[:6] * 0.1}, 6)
    chars = list(text)
    for _ in range(data.draw(st.integers(1, 6))):
        where = data.draw(st.integers(0, len(chars) - 1))
        chars[where] = data.draw(st.sampled_from(list(',.:-\n9x"e ') + [""]))
    mangled = "".join(chars)[: data.draw(st.integers(0, len(text)))]
    try:
        capture = read_capture(mangled.encode(), "m.csv")
        livelink_track(capture, 30.0)
    except Mp4fbaError as error:
        assert error.file == "m.csv" and "\n" not in str(error)
