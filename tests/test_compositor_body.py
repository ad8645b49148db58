"""The default body: finger joints, a head on a body-only avatar, the root moving the figure."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.avatar import FINGERS, default_body, default_face
from mp4fba.compositor.body import BodyPoser
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.model import BodyModel, Segment
from mp4fba.compositor.render import BACKGROUND, Camera, Renderer
from mp4fba.params import bap_by_name

FINGER_JOINTS = [f"{s}_{f}{k}" for s in "lr" for f in FINGERS for k in range(4)] + [
    f"{s}_thumb{k}" for s in "lr" for k in range(1, 4)
]


def bap_frame(**values: float) -> np.ndarray:
    frame = np.zeros(296)
    for name, value in values.items():
        frame[bap_by_name(name).number - 1] = value
    return frame


def finger_baps(side: str) -> list[str]:
    """Every flexion, pivot and twisting BAP of one hand's fingers."""
    return [
        SKELETON.dofs[bap].name
        for joint in FINGER_JOINTS
        if joint.startswith(side)
        for bap in SKELETON.joint(joint).baps.values()
    ]


def test_every_finger_joint_of_the_default_body_has_a_segment() -> None:
    joints = {segment.joint for segment in default_body().segments}
    assert set(FINGER_JOINTS) <= joints


@pytest.mark.parametrize("name", finger_baps("l") + finger_baps("r"))
def test_every_finger_bap_moves_its_finger_and_nothing_of_the_other_hand(name: str) -> None:
    figure = Figure(None, default_body())
    rest = figure.points(None, None)
    moved = figure.points(None, bap_frame(**{name: 40000})) - rest
    distance = np.linalg.norm(moved, axis=1)
    assert distance.max() > 0.004  # a finger segment moves by millimetres at least
    other = "r" if name.startswith("l") else "l"
    for segment in default_body().segments:
        if segment.joint.startswith(other + "_"):
            assert np.all(distance[figure.mesh_slice(segment.mesh.name)] == 0.0)


def hand_only(side: str) -> BodyModel:
    body = default_body()
    hand = {f"{side}_wrist", *[j for j in FINGER_JOINTS if j.startswith(side)]}
    return BodyModel([s for s in body.segments if s.joint in hand], body.centers)


@pytest.mark.usefixtures("needs_moderngl")
def test_finger_flexion_curls_the_fingers_seen_from_the_side() -> None:
    """From the hand's outer side (camera on +x), flexed fingers come forward (+z: towards the
    thumb, the BAP table's -x flexion axis) and up: the silhouette's lowest row rises."""
    figure = Figure(None, hand_only("l"))
    wrist = SKELETON.joint("l_wrist").center
    target = wrist + [0.0, -0.09, 0.03]
    camera = Camera(tuple(target + [1.0, 0.0, 0.0]), tuple(target), 20.0)  # type: ignore[arg-type]
    renderer = Renderer(figure.triangles, figure.colors, (200, 200), camera)
    try:
        flex = {f"l_{f}{k}_flexion": 50000 for f in FINGERS for k in (1, 2, 3)}
        images = [
            renderer.render(*figure.points_and_normals(None, frame))
            for frame in (np.zeros(296), bap_frame(**flex))
        ]
    finally:
        renderer.release()
    background = np.rint(np.array(BACKGROUND) * 255)
    masks = [np.any(np.abs(img.astype(int) - background) > 12, axis=2) for img in images]
    rows = [np.nonzero(m.any(axis=1))[0] for m in masks]
    columns = [np.nonzero(m)[1].mean() for m in masks]
    assert rows[1].max() < rows[0].max() - 20  # the fingertips came up by a tenth of the view
    # screen left is +z from this side: the curled fingers reach further forward
    assert columns[1] < columns[0] - 4
    assert masks[1].sum() < masks[0].sum()  # curled fingers hide behind each other


def test_the_poser_keeps_the_finger_joints_of_a_body_with_fingers() -> None:
    poser = BodyPoser(default_body())
    assert set(FINGER_JOINTS) <= {j.name for j in poser.skeleton.joints}


def test_a_body_without_a_head_carries_the_default_face_on_its_skullbase() -> None:
    figure = Figure(None, default_body())
    assert figure.face is default_face()
    high = figure.bounds()[1]
    assert high[1] > SKELETON.sites["skull_tip"][1][1] - 0.03  # the head reaches the skull tip
    # a head turn (BAP on skullbase) turns the face with it
    nose = figure.mesh_slice(default_face().meshes[0].name)
    turned = figure.points(None, bap_frame(skullbase_torsion=50000))[nose]
    assert not np.allclose(turned, figure.points(None, None)[nose])


def test_a_body_with_its_own_head_gets_no_second_one() -> None:
    body = default_body()
    head = Segment("skullbase", body.segments[0].mesh)
    assert Figure(None, BodyModel([*body.segments, head], body.centers)).face is None


@pytest.mark.usefixtures("needs_moderngl")
def test_the_body_only_avatar_scene_renders_a_head(tmp_path) -> None:
    from mp4fba.compositor.avatar import write_avatar_scenes
    from mp4fba.compositor.framing import camera_box
    from mp4fba.compositor.sources import load_parts

    [scene] = write_avatar_scenes(tmp_path, only=("avatar_body.xmt",))
    presentation = load_parts(scene=scene)
    assert presentation.face is None and presentation.body is not None
    figure = Figure(presentation.face, presentation.body)
    size = (160, 240)
    low, high = camera_box(figure)
    camera = Camera.framing(low, high, size[0] / size[1])
    renderer = Renderer(figure.triangles, figure.colors, size, camera)
    try:
        image = renderer.render(*figure.points_and_normals(None, None))
    finally:
        renderer.release()
    clip = camera.matrix(size[0] / size[1]) @ np.append(
        SKELETON.joint("skullbase").center + [0.0, 0.08, 0.05], 1.0
    )
    x, y = clip[:2] / clip[3]
    column, row = int((x + 1) / 2 * size[0]), int((1 - y) / 2 * size[1])
    face_pixel = image[row, column].astype(int)
    assert np.abs(face_pixel - np.rint(np.array(BACKGROUND) * 255)).max() > 30  # not background


def test_humanoid_root_translations_move_every_point_of_the_figure_by_millimetres() -> None:
    figure = Figure(None, default_body())
    bent = bap_frame(l_elbow_flexion=60000, vl5_tilt=8000)
    moved = bent + bap_frame(
        HumanoidRoot_tr_lateral=120, HumanoidRoot_tr_vertical=-35, HumanoidRoot_tr_frontal=400
    )
    shift = figure.points(None, moved) - figure.points(None, bent)
    assert np.allclose(shift, [0.120, -0.035, 0.400], atol=1e-9)


def walking_frames(seconds: float = 3.0, fps: float = 30.0) -> np.ndarray:
    """A walk: the legs swing (hips +-0.35 rad, the swinging knee bent), the feet kept level,
    and HumanoidRoot moved (in whole millimetres) so that the lower foot stands still on the
    ground: forward by what the standing foot pushes back, down by what the hips lift it."""
    phase = 2 * np.pi * np.arange(int(seconds * fps)) / fps / 1.2
    frames = np.zeros((len(phase), 296))
    for side, sign in (("l", 1.0), ("r", -1.0)):
        hip = 0.35 * sign * np.sin(phase)
        knee = -0.9 * np.maximum(0.0, sign * np.cos(phase)) ** 2
        for dof, angle in (("hip", hip), ("knee", knee), ("ankle", -(hip + knee))):
            frames[:, bap_by_name(f"{side}_{dof}_flexion").number - 1] = np.rint(angle * 1e5)
    ankles = SKELETON.positions(frames)
    on_left = ankles["l_ankle"][:, 1] <= ankles["r_ankle"][:, 1]
    standing = np.where(on_left[:, None], ankles["l_ankle"], ankles["r_ankle"])
    before = np.where(on_left[1:, None], ankles["l_ankle"][:-1], ankles["r_ankle"][:-1])
    forward = np.concatenate([[0.0], np.cumsum(before[:, 2] - standing[1:, 2])])
    rest_height = SKELETON.joint("l_ankle").center[1]
    frames[:, 182] = np.rint(forward * 1000)  # HumanoidRoot_tr_frontal, mm
    frames[:, 180] = np.rint((rest_height - standing[:, 1]) * 1000)  # tr_vertical
    return frames


def test_a_walking_figure_neither_slides_nor_sinks() -> None:
    figure = Figure(None, default_body())
    feet = [figure.mesh_slice("lFoot"), figure.mesh_slice("rFoot")]
    ground = min(figure.points(None, None)[f][:, 1].min() for f in feet)
    frames = walking_frames()
    soles, centres = [], []
    for frame in frames:
        points = figure.points(None, frame)
        soles.append([points[f][:, 1].min() for f in feet])
        centres.append([points[f].mean(axis=0) for f in feet])
    sole, centre = np.array(soles), np.array(centres)
    lowest = sole.min(axis=1)
    assert np.all(np.abs(lowest - ground) < 0.003)  # one foot always on the ground: no sinking
    standing = sole.argmin(axis=1)
    for k in range(1, len(frames)):
        if standing[k] == standing[k - 1]:
            step = centre[k, standing[k]] - centre[k - 1, standing[k]]
            assert np.hypot(step[0], step[2]) < 0.0025  # the standing foot does not slide
    travelled = centre[-1].mean(axis=0)[2] - centre[0].mean(axis=0)[2]
    assert travelled > 0.6  # and the root carried the figure forward, 5 steps of 15 cm


@pytest.mark.usefixtures("needs_moderngl")
@pytest.mark.parametrize("flexion", [-80000, -157080, -220000])
def test_a_bent_knee_shows_no_background_inside_the_leg(flexion: int) -> None:
    """Seen from the side, the disc of the leg's radius round the bent knee is all leg: the
    rounded segment ends meet at the joint, leaving no gap on the outside of the bend."""
    figure = Figure(None, default_body())
    knee = SKELETON.joint("l_knee").center
    size = (240, 240)
    camera = Camera(tuple(knee + [1.6, 0.0, 0.0]), tuple(knee), 24.0)  # type: ignore[arg-type]
    renderer = Renderer(figure.triangles, figure.colors, size, camera)
    try:
        image = renderer.render(*figure.points_and_normals(None, bap_frame(l_knee_flexion=flexion)))
    finally:
        renderer.release()
    matrix = camera.matrix(1.0)

    def pixel(point: np.ndarray) -> np.ndarray:
        clip = matrix @ np.append(point, 1.0)
        return (clip[:2] / clip[3] + 1) / 2 * size[0] * np.array([1, -1]) + [0, size[1]]

    centre = pixel(knee)
    radius = np.linalg.norm(pixel(knee + [0.0, 0.045, 0.0]) - centre)  # the shin's knee radius
    rows, columns = np.mgrid[0 : size[1], 0 : size[0]]
    inside = np.hypot(columns + 0.5 - centre[0], rows + 0.5 - centre[1]) < radius
    background = np.all(np.abs(image.astype(int) - np.rint(np.array(BACKGROUND) * 255)) <= 12, 2)
    assert inside.sum() > 300
    assert not np.any(background & inside)
