"""Camera framing: which part of the avatar the fixed camera shows, from the avatar's geometry.

Three framings (``mp4fba render --camera``), each a box in the scene that the camera fits:

``face``
    The head: the face meshes of the FDP, placed on the body's skullbase joint, wherever the BAPs
    take them. For a talking head.
``upper`` (the default)
    The upper body: from the waist (the spine joint vl3, at elbow height in the rest pose) up to
    the top of the head, across the shoulders, grown to hold every point the BAPs move above the
    waist (a raised or waving hand stays in the picture).
``full``
    Every point of the figure, wherever the BAPs take it.

The box is the union over every distinct decoded BAP frame (the motion is known before the first
frame is drawn), so the camera is fixed and the same for every run. It is fitted with a margin;
when the box is wider than the frame's aspect, the top of the box stays at the top of the frame
and the spare height shows more of the body below. The box is not centred on the figure: a
waving arm gets the room it needs on its side only, which keeps the head as large as it can be.
A face without a body is framed as the head in every mode.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from mp4fba.compositor.figure import FACE_ON_BODY_JOINT, Figure
from mp4fba.compositor.render import Camera
from mp4fba.compositor.timeline import BodySchedule
from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_BAPS

CAMERA_MODES = ("face", "upper", "full")
DEFAULT_CAMERA = "upper"
WAIST_JOINT = "vt6"  # the cut line of the upper-body framing: mid-chest
NECK_CUT = 0.02  # metres of the face mesh's neck left out below the head framing
MARGINS = {"face": 1.25, "upper": 1.08, "full": 1.06}


def camera_box(
    figure: Figure, mode: str = DEFAULT_CAMERA, schedule: BodySchedule | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The box (low, high corners) a framing mode shows, over every BAP frame of `schedule`."""
    if mode not in CAMERA_MODES:
        raise Mp4fbaError(f"the camera framing is one of {', '.join(CAMERA_MODES)}, not {mode!r}")
    boxes = [_box_of_pose(figure, mode, values, mask) for values, mask in _poses(schedule)]
    low = np.min([b[0] for b in boxes], axis=0)
    high = np.max([b[1] for b in boxes], axis=0)
    return low, high


def frame_figure(
    figure: Figure,
    aspect: float,
    mode: str = DEFAULT_CAMERA,
    schedule: BodySchedule | None = None,
) -> Camera:
    """The fixed camera of a framing mode for a figure and its body motion."""
    low, high = camera_box(figure, mode, schedule)
    return Camera.framing(low, high, aspect, margin=MARGINS[mode], keep_top=True)


def _poses(schedule: BodySchedule | None) -> Iterator[tuple[np.ndarray | None, np.ndarray | None]]:
    """The rest pose, then each distinct decoded BAP frame once."""
    yield None, None
    if schedule is None or not len(schedule.values):
        return
    both = np.concatenate([schedule.values, schedule.known.astype(np.float64)], axis=1)
    for row in np.unique(both, axis=0):
        yield row[:NUM_BAPS], row[NUM_BAPS:].astype(bool)


def _box_of_pose(
    figure: Figure, mode: str, values: np.ndarray | None, mask: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    points = figure.points_with_rest_face(values, mask)
    n_face = int(figure.offsets[figure.n_face_meshes])
    if figure.body is None or mode == "face":
        head = points[:n_face] if n_face else points
        if n_face:
            low, high = head.min(axis=0), head.max(axis=0)
            return low + [0.0, NECK_CUT, 0.0], high
        return _head_of_body(figure, points, values, mask)
    if mode == "full":
        return points.min(axis=0), points.max(axis=0)
    waist = _joint_height(figure, WAIST_JOINT, values, mask)
    upper = points[points[:, 1] >= waist]
    low, high = upper.min(axis=0), upper.max(axis=0)
    low[1] = waist
    return low, high


def _head_of_body(
    figure: Figure, points: np.ndarray, values: np.ndarray | None, mask: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """A body without a face: its points above the skullbase joint less a neck."""
    neck = _joint_height(figure, FACE_ON_BODY_JOINT, values, mask) - 0.1
    head = points[points[:, 1] >= neck]
    low, high = head.min(axis=0), head.max(axis=0)
    low[1] = neck
    return low, high


def _joint_height(
    figure: Figure, joint: str, values: np.ndarray | None, mask: np.ndarray | None
) -> float:
    assert figure.poser is not None
    skeleton = figure.poser.skeleton
    if joint not in skeleton:
        return float(figure.bounds()[0][1])
    matrices = figure.poser.matrices(np.zeros(296) if values is None else values, mask)
    centre = skeleton.joint(joint).center
    return float(matrices[joint][1, :3] @ centre + matrices[joint][1, 3])
