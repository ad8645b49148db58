"""Smooth skinning of the body: the weights, the GPU and CPU posing alike, joints that bend
without a crack (pixels), and a gap the pixel check does see."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.avatar import default_body
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.model import BodyModel, Mesh, Segment
from mp4fba.compositor.render import BACKGROUND, Camera, Renderer
from mp4fba.compositor.skinning import INFLUENCES, smooth_weights
from mp4fba.params import bap_by_name


def bap_frame(**values: float) -> np.ndarray:
    frame = np.zeros(296)
    for name, value in values.items():
        frame[bap_by_name(name).number - 1] = value
    return frame


def limb_only(*joints: str) -> BodyModel:
    body = default_body()
    return BodyModel([s for s in body.segments if s.joint in joints], body.centers)


def test_every_body_vertex_has_four_normalised_influences_on_its_own_or_neighbouring_joints():
    figure = Figure(None, default_body())
    influences = figure.body_influences
    assert influences is not None
    first = figure.n_face_meshes  # the default face rides on a body without a head
    start = int(figure.offsets[first])
    assert influences.joints.shape == (figure.n_points - start, INFLUENCES)
    assert np.allclose(influences.weights.sum(axis=1), 1.0, rtol=0, atol=1e-6)
    assert np.all(influences.weights >= 0) and np.all(np.diff(influences.weights, axis=1) <= 0)
    names = [j.name for j in figure.poser.skeleton.joints]  # type: ignore[union-attr]
    blended = 0
    for k, segment in enumerate(figure.body.segments):  # type: ignore[union-attr]
        rows = slice(
            int(figure.offsets[first + k]) - start, int(figure.offsets[first + k + 1]) - start
        )
        used = {
            names[j]
            for j, w in zip(influences.joints[rows].ravel(), influences.weights[rows].ravel())
            if w > 0
        }
        # its own joint, joints above it and joints of the segments below it, none far away
        assert segment.joint in used
        for other in used - {segment.joint}:
            above = other in _ancestors(segment.joint)
            below = segment.joint in _ancestors(other)
            assert above or below, (segment.mesh.name, other)
        blended += len(used) > 1
    assert blended > 40  # limbs, torso, hands and fingers all blend at their joints


def _ancestors(name: str) -> set[str]:
    found = set()
    parent = SKELETON.joint(name).parent
    while parent is not None:
        found.add(parent)
        parent = SKELETON.joint(parent).parent
    return found


def test_a_vertex_far_from_every_joint_keeps_its_segment_rigidly():
    figure = Figure(None, default_body())
    shin = figure.mesh_slice("lShin")
    knee, ankle = SKELETON.joint("l_knee").center, SKELETON.joint("l_ankle").center
    points = figure.points(None, None)[shin]
    middle = np.abs((points - knee) @ (ankle - knee) / np.sum((ankle - knee) ** 2) - 0.5) < 0.1
    assert middle.sum() >= 16
    weights = figure.influences.weights[shin][middle]
    assert np.all(weights[:, 0] == 1.0)


def test_the_weights_do_not_depend_on_the_palette_order():
    body = default_body()
    names = [j.name for j in SKELETON.joints]
    forward = smooth_weights(body, SKELETON, {n: k for k, n in enumerate(names)})
    backward = smooth_weights(body, SKELETON, {n: len(names) - 1 - k for k, n in enumerate(names)})

    def by_joint(influences, slot_of_name):
        dense = np.zeros((len(influences.joints), len(names)))
        rows = np.arange(len(dense))[:, None].repeat(4, axis=1)
        columns = np.array([slot_of_name[s] for s in influences.joints.ravel()]).reshape(-1, 4)
        np.add.at(dense, (rows, columns), influences.weights)
        return dense

    identity = {k: k for k in range(len(names))}
    reverse = {len(names) - 1 - k: k for k in range(len(names))}
    assert np.allclose(by_joint(forward, identity), by_joint(backward, reverse), atol=1e-6)


@pytest.mark.usefixtures("needs_moderngl")
def test_the_vertex_shader_poses_the_body_as_the_cpu_does():
    figure = Figure(None, default_body())
    camera = Camera((0.0, 1.0, 4.2), (0.0, 1.0, 0.0), 30.0)
    frame = bap_frame(
        l_knee_flexion=-120000,
        r_elbow_flexion=120000,
        r_shoulder_abduct=-90000,
        l_wrist_twisting=60000,
        vl5_tilt=20000,
    )
    renderer = Renderer(
        figure.triangles,
        figure.colors,
        (160, 160),
        camera,
        0,
        figure.influences,
        figure.palette_size,
    )
    try:
        pose = figure.pose(None, frame)
        on_gpu = renderer.render(pose.points, pose.normals, pose.palette).astype(int)
        on_cpu = renderer.render(*figure.posed(pose)).astype(int)
    finally:
        renderer.release()
    differ = np.abs(on_gpu - on_cpu).max(axis=2) > 24
    assert differ.sum() <= 6  # float32 on the GPU: a pixel or two along an edge


def _bend_view(figure: Figure, frame: np.ndarray, chain: tuple[str, str, str], size: int = 240):
    """The posed figure seen along the normal of the plane of the bend at chain[1], framed on
    the joint; returns the image and a function from a point of the posed figure to a pixel."""
    matrices = figure.poser.matrices(frame)  # type: ignore[union-attr]
    posed = [matrices[j][:3, :3] @ SKELETON.joint(j).center + matrices[j][:3, 3] for j in chain]
    normal = np.cross(posed[1] - posed[0], posed[2] - posed[1])
    normal /= np.linalg.norm(normal)
    if normal[0] < 0:
        normal = -normal
    camera = Camera(tuple(posed[1] + 1.4 * normal), tuple(posed[1]), 24.0)  # type: ignore[arg-type]
    matrix = camera.matrix(1.0)
    renderer = Renderer(
        figure.triangles,
        figure.colors,
        (size, size),
        camera,
        0,
        figure.influences,
        figure.palette_size,
    )
    try:
        pose = figure.pose(None, frame)
        image = renderer.render(pose.points, pose.normals, pose.palette)
    finally:
        renderer.release()

    def pixel(point: np.ndarray) -> np.ndarray:
        clip = matrix @ np.append(point, 1.0)
        return np.asarray((clip[:2] / clip[3] + 1) / 2 * size * np.array([1, -1]) + [0, size])

    return image, pixel, posed


def background_inside_limb(image: np.ndarray, pixel, posed: list[np.ndarray], radius: float) -> int:
    """Background pixels inside the limb: enclosed by it (a hole in the silhouette), within
    half its radius of either bone (from one radius off the joint to 0.8 of the way to the far
    joint), or within 0.35 of its radius of the joint. Linear blend skinning pulls the outer corner of a
    bend in towards the joint (to cos(angle/2) of the radius): that is the outline, not a gap."""
    size = image.shape[0]
    background = np.all(np.abs(image.astype(int) - np.rint(np.array(BACKGROUND) * 255)) <= 12, 2)
    rows, columns = np.mgrid[0:size, 0:size]
    centres = np.stack([columns + 0.5, rows + 0.5], axis=-1)
    scale = np.linalg.norm(pixel(posed[1]) - pixel(posed[1] + [0.0, radius, 0.0]))
    joint = pixel(posed[1])
    inside = np.linalg.norm(centres - joint, axis=-1) < 0.35 * scale
    for far in (posed[0], posed[2]):
        along = (far - posed[1]) / np.linalg.norm(far - posed[1])
        a, b = pixel(posed[1] + radius * along), pixel(posed[1] + 0.8 * (far - posed[1]))
        t = np.clip(((centres - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        inside |= np.linalg.norm(centres - (a + t[..., None] * (b - a)), axis=-1) < 0.5 * scale
    assert inside.sum() > 500
    return int(np.sum(background & inside)) + int(np.sum(_enclosed(background)))


def _enclosed(background: np.ndarray) -> np.ndarray:
    """Background pixels that no path of background pixels joins to the image's border."""
    reached = np.zeros_like(background)
    reached[[0, -1], :], reached[:, [0, -1]] = background[[0, -1], :], background[:, [0, -1]]
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= background
        if np.array_equal(grown, reached):
            return background & ~reached
        reached = grown


def test_the_hole_finder_finds_a_hole_and_only_it():
    background = np.ones((20, 20), bool)
    background[5:15, 5:15] = False
    background[8:10, 8:11] = True
    assert np.argwhere(_enclosed(background)).tolist() == [
        [8, 8],
        [8, 9],
        [8, 10],
        [9, 8],
        [9, 9],
        [9, 10],
    ]


KNEE = (("l_hip", "l_knee", "l_ankle"), ("l_hip", "l_knee", "l_ankle"), "l_knee_flexion", 0.05)
ELBOW = (
    ("l_shoulder", "l_elbow", "l_wrist"),
    ("l_shoulder", "l_elbow", "l_wrist"),
    "l_elbow_flexion",
    0.036,
)


@pytest.mark.usefixtures("needs_moderngl")
@pytest.mark.parametrize("case", [KNEE, ELBOW], ids=["knee", "elbow"])
@pytest.mark.parametrize("angle", [0.8, 1.57, 2.2])
def test_a_bent_joint_shows_no_background_inside_the_limb(case, angle: float) -> None:
    joints, chain, bap, radius = case
    sign = -1 if bap == "l_knee_flexion" else 1  # the knee bends backwards with negative values
    figure = Figure(None, limb_only(*joints))
    image, pixel, posed = _bend_view(figure, bap_frame(**{bap: sign * angle * 1e5}), chain)
    assert background_inside_limb(image, pixel, posed, radius) == 0


@pytest.mark.usefixtures("needs_moderngl")
def test_the_pixel_check_sees_a_gap_at_the_joint() -> None:
    """The same check on a leg whose shin is pulled 12 cm (more than the knee is wide) off
    the knee finds the background."""
    leg = limb_only("l_hip", "l_knee", "l_ankle")
    knee, ankle = SKELETON.joint("l_knee").center, SKELETON.joint("l_ankle").center
    off = 0.12 * (ankle - knee) / np.linalg.norm(ankle - knee)
    segments = []
    for segment in leg.segments:
        m = segment.mesh
        moved = m.points + (off if segment.joint != "l_hip" else 0.0)
        segments.append(
            Segment(segment.joint, Mesh(m.name, moved, m.triangles, m.colors, m.parent))
        )
    figure = Figure(None, BodyModel(segments, leg.centers))
    image, pixel, posed = _bend_view(figure, bap_frame(l_knee_flexion=-157080), KNEE[1])
    assert background_inside_limb(image, pixel, posed, KNEE[3]) > 20


def test_raising_an_arm_leaves_the_torso_below_the_collarbone_in_place():
    """The collarbone's segment blends with the torso round its own joint, not lower down the
    spine where the path between their joints starts."""
    figure = Figure(None, default_body())
    torso = figure.mesh_slice("Torso")
    raised = bap_frame(
        l_sternoclavicular_abduct=30000, l_acromioclavicular_abduct=20000, l_shoulder_abduct=150000
    )
    rest = figure.points(None, None)[torso]
    moved = np.linalg.norm(figure.points(None, raised)[torso] - rest, axis=1) > 1e-9
    collarbone = SKELETON.joint("l_sternoclavicular").center
    assert moved.any()
    assert rest[moved][:, 1].min() > collarbone[1] - 0.15
