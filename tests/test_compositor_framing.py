"""Camera framing: the head is large, a raised or outstretched arm stays inside the frame."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.animation import BodyTrack
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.framing import CAMERA_MODES, camera_box, frame_figure
from mp4fba.compositor.render import Camera
from mp4fba.compositor.timeline import BodySchedule
from mp4fba.errors import Mp4fbaError
from mp4fba.params import bap_by_name

ASPECT = 640 / 480
RAISED = -297000  # r_shoulder_abduct of -2.97 rad: the right arm up (to -x, its right)
OUTSTRETCHED = -157080  # -pi/2 rad: the right arm out to its side


@pytest.fixture(scope="module")
def figure() -> Figure:
    return Figure(default_face(), default_body())


def arm_motion(*abductions: int) -> BodySchedule:
    """One BAP frame per r_shoulder_abduct value (rest frames around them)."""
    n = len(abductions) + 2
    values = np.zeros((n, 296), np.int64)
    mask = np.zeros((n, 296), bool)
    column = bap_by_name("r_shoulder_abduct").number - 1
    values[1:-1, column] = abductions
    mask[:, column] = True
    return BodySchedule(BodyTrack(mask=mask, values=values), np.arange(n) / 30.0)


def project(camera: Camera, points: np.ndarray) -> np.ndarray:
    """Normalised device coordinates (x, y in -1..1 inside the frame)."""
    clip = np.c_[points, np.ones(len(points))] @ camera.matrix(ASPECT).T
    return np.asarray(clip[:, :2] / clip[:, 3:4])


def head_points(figure: Figure, values: np.ndarray | None = None) -> np.ndarray:
    return figure.points_with_rest_face(values, None)[: figure.offsets[figure.n_face_meshes]]


def head_height(camera: Camera, figure: Figure) -> float:
    """The head's height as a share of the frame's height."""
    y = project(camera, head_points(figure))[:, 1]
    return float(y.max() - y.min()) / 2


def posed(schedule: BodySchedule, figure: Figure) -> list[np.ndarray]:
    return [
        figure.points_with_rest_face(schedule.values[i], schedule.known[i])
        for i in range(len(schedule.times))
    ]


def test_a_raised_arm_stays_in_the_upper_framing_and_the_head_stays_large(figure) -> None:
    motion = arm_motion(RAISED, OUTSTRETCHED)
    camera = frame_figure(figure, ASPECT, "upper", motion)
    fingers = [f"r{f}{k}" for f in ("Index", "Middle", "Ring", "Pinky") for k in range(4)]
    hand = np.concatenate(
        [
            np.arange(figure.n_points)[figure.mesh_slice(name)]
            for name in ["rPalm", *fingers, "rThumb1", "rThumb2", "rThumb3"]
        ]
    )
    raised, outstretched = posed(motion, figure)[1:3]
    assert raised[hand, 1].min() > head_points(figure)[:, 1].max()  # the hand is up
    for points in (raised, outstretched):
        ndc = project(camera, points[hand])
        assert np.all(np.abs(ndc) < 1.0)
    assert head_height(camera, figure) > 0.22  # over 105 of 480 lines


def test_the_upper_framing_follows_the_motion_only_on_its_side(figure) -> None:
    rest_low, rest_high = camera_box(figure, "upper")
    low, high = camera_box(figure, "upper", arm_motion(OUTSTRETCHED))
    assert low[0] < rest_low[0] - 0.3  # the right arm reaches out to -x
    assert high[0] == pytest.approx(rest_high[0])  # nothing moved to +x
    assert high[1] == pytest.approx(rest_high[1])  # a horizontal arm does not raise the top


def test_framings_from_close_to_far(figure) -> None:
    motion = arm_motion(RAISED)
    heights = [head_height(frame_figure(figure, ASPECT, m, motion), figure) for m in CAMERA_MODES]
    face, upper, full = heights
    assert face > 0.6 and face > upper > full
    camera = frame_figure(figure, ASPECT, "full", motion)
    for points in posed(motion, figure):
        assert np.all(np.abs(project(camera, points)) < 1.0)  # feet and hand included


def test_a_wide_box_keeps_its_top_at_the_top_of_the_frame() -> None:
    low, high = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.2, 0.0])
    camera = Camera.framing(low, high, ASPECT, margin=1.0, keep_top=True)
    corners = project(camera, np.array([[-1.0, 0.2, 0.0], [1.0, 0.0, 0.0]]))
    assert corners[0] == pytest.approx([-1.0, 1.0], abs=1e-6)
    assert corners[1][0] == pytest.approx(1.0, abs=1e-6) and corners[1][1] > -1.0
    centred = Camera.framing(low, high, ASPECT, margin=1.0)
    assert project(centred, np.array([[0.0, 0.1, 0.0]]))[0] == pytest.approx([0, 0], abs=1e-6)


def test_a_face_alone_is_framed_as_a_head_in_every_mode() -> None:
    head = Figure(default_face(), None)
    boxes = [camera_box(head, mode) for mode in CAMERA_MODES]
    for low, high in boxes[1:]:
        assert np.array_equal(low, boxes[0][0]) and np.array_equal(high, boxes[0][1])


def test_an_unknown_framing_is_refused(figure) -> None:
    with pytest.raises(Mp4fbaError, match="face, upper, full"):
        camera_box(figure, "wide")
