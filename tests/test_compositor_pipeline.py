"""The fast render path gives the reference frames: ``Player.frames`` (the next frame posed while
this one is rasterized) against ``Player.frame`` one at a time, and the GPU-skinned frames
against the figure posed wholly on the CPU (``Figure.points_and_normals``); the fast normals
and the skeleton's shortcut for joints at rest against their plain formulas, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.body.skeleton import ANGLE_UNIT, AXIS_ORDER, SKELETON, axis_rotation
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.player import Player
from mp4fba.compositor.render import vertex_normals
from mp4fba.compositor.sources import Presentation
from mp4fba.params import bap_by_name, fap_by_name

needs_gl = pytest.mark.usefixtures("needs_moderngl")

FPS = 30.0
FRAMES = 8


def moving_presentation() -> Presentation:
    """Jaw, eyelid, lips, head and brows on the face; shoulder, elbow, fingers and spine on
    the body: every kind of work a frame does (morphs, transforms, skinning) changes."""
    t = np.arange(FRAMES) / FPS
    face, body = FaceTrack.empty(FRAMES), BodyTrack.empty(FRAMES)
    for name, values in (
        ("open_jaw", 300 + 300 * np.sin(t * 9)),
        ("head_yaw", 15000 * np.sin(t)),
        ("close_t_l_eyelid", 400 * np.cos(t * 11)),
        ("stretch_l_cornerlip", 100 * np.sin(t * 5)),
        ("raise_l_i_eyebrow", 150 * np.sin(t * 2)),
    ):
        face.mask[:, fap_by_name(name).number - 1] = True
        face.values[:, fap_by_name(name).number - 1] = np.rint(values).astype(int)
    for name, values in (
        ("r_shoulder_abduct", -100000 - 30000 * np.sin(t * 4)),
        ("r_elbow_flexion", 80000 + 40000 * np.sin(t * 4)),
        ("r_index1_flexion", 60000 * np.sin(t * 3)),
        ("vl5_tilt", 5000 * np.sin(t)),
    ):
        body.mask[:, bap_by_name(name).number - 1] = True
        body.values[:, bap_by_name(name).number - 1] = np.rint(values).astype(int)
    track = Track(fps=FPS, face=face, body=body)
    return Presentation(face=default_face(), body=default_body(), track=track, times=t)


@pytest.fixture(scope="module")
def player(needs_moderngl):
    player = Player(moving_presentation(), (200, 150), FPS)
    yield player
    player.close()


@needs_gl
def test_pipelined_frames_are_the_frames_rendered_one_at_a_time(player):
    pipelined = [image for _, image in player.frames()]
    assert len(pipelined) == FRAMES
    for k, image in enumerate(pipelined):
        assert np.array_equal(image, player.frame(k / FPS)), f"frame {k}"
    assert not np.array_equal(pipelined[0], pipelined[FRAMES // 2])  # the figure moves


@needs_gl
def test_pipelined_frames_match_the_figure_posed_on_the_cpu(player):
    for k, image in list(player.frames()):  # the renderer is the generator's until it ends
        faps, baps, mask = player.parameters(k / FPS)
        points, normals = player.figure.points_and_normals(faps, baps, mask)
        reference = player.renderer.render(points, normals).astype(int)
        differ = np.abs(image.astype(int) - reference).max(axis=2) > 24
        assert differ.sum() <= 6, f"frame {k}: {differ.sum()} pixels differ"  # float32 edges


def plain_vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals the plain way: np.cross, one bincount per axis."""
    a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
    face = np.cross(b - a, c - a)
    sums = np.stack(
        [
            np.bincount(triangles.reshape(-1), np.repeat(face[:, k], 3), len(points))
            for k in range(3)
        ],
        axis=1,
    )
    return sums / np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-12)


def test_vertex_normals_are_the_plain_formula_bit_for_bit():
    rng = np.random.default_rng(18)
    points = rng.normal(size=(300, 3))
    triangles = rng.integers(0, 280, size=(700, 3))  # 20 points in no triangle: normal 0
    assert np.array_equal(
        vertex_normals(points, triangles), plain_vertex_normals(points, triangles)
    )
    assert not vertex_normals(points, triangles)[280:].any()


def test_the_face_normals_at_the_moved_vertices_are_those_of_the_whole_mesh():
    figure = Figure(default_face(), None)
    faps = np.zeros(68)
    faps[fap_by_name("open_jaw").number - 1] = 400
    faps[fap_by_name("raise_l_i_eyebrow").number - 1] = 150
    pose = figure.pose(faps, None)
    moved_meshes = 0
    for k, mesh in enumerate(figure.meshes):
        where = figure.mesh_slice(mesh.name)
        normals, expected = (
            pose.normals[where],
            plain_vertex_normals(pose.points[where], mesh.triangles),
        )
        moved = (pose.points[where] != mesh.points).any(axis=1)
        moved_meshes += bool(moved.any())
        assert np.array_equal(normals[moved], expected[moved]), mesh.name
        # a vertex the tables leave in place keeps its rest normal (or has the whole one)
        kept = (normals == figure.rest_normals[k]).all(axis=1) | (normals == expected).all(axis=1)
        assert kept.all(), mesh.name
    assert moved_meshes >= 2


def plain_pose(values: np.ndarray) -> dict[str, np.ndarray]:
    """Every joint's world matrix with every joint's matrix worked out, at rest or not."""
    transforms: dict[str, np.ndarray] = {}
    for joint in SKELETON.joints:
        rotation = np.eye(3)
        for letter in AXIS_ORDER:
            for bap in joint.baps.values():
                dof = SKELETON.dofs[bap]
                if dof.kind == "rotation" and dof.axis_letter == letter and values[bap - 1]:
                    rotation = rotation @ axis_rotation(dof.axis, values[bap - 1] * ANGLE_UNIT)
        local = np.eye(4)
        local[:3, :3] = rotation
        local[:3, 3] = joint.center - rotation @ joint.center
        parent = transforms[joint.parent] if joint.parent is not None else np.eye(4)
        transforms[joint.name] = parent @ local
    return transforms


def test_joints_at_rest_take_their_parents_matrix_as_the_full_product_does():
    values = np.zeros(296)
    for name, value in (("r_elbow_flexion", 80000), ("vl5_tilt", 5000), ("l_knee_flexion", -9000)):
        values[bap_by_name(name).number - 1] = value
    fast, plain = SKELETON.pose(values), plain_pose(values)
    assert fast.keys() == plain.keys()
    for name, matrix in plain.items():
        assert np.array_equal(fast[name], matrix), name
    assert fast["r_wrist"] is not fast["r_elbow"]  # each joint its own array
