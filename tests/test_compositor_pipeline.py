"""The fast render path gives the reference frames: ``Player.frames`` (the next frame posed while
this one is rasterized) against ``Player.frame`` one at a time, and the GPU-skinned frames
against the figure posed wholly on the CPU (``Figure.points_and_normals``)."""

from __future__ import annotations

import numpy as np
import pytest

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.player import Player
from mp4fba.compositor.sources import Presentation
from mp4fba.params import bap_by_name, fap_by_name

pytestmark = pytest.mark.usefixtures("needs_moderngl")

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
def player():
    player = Player(moving_presentation(), (200, 150), FPS)
    yield player
    player.close()


def test_pipelined_frames_are_the_frames_rendered_one_at_a_time(player):
    pipelined = [image for _, image in player.frames()]
    assert len(pipelined) == FRAMES
    for k, image in enumerate(pipelined):
        assert np.array_equal(image, player.frame(k / FPS)), f"frame {k}"
    assert not np.array_equal(pipelined[0], pipelined[FRAMES // 2])  # the figure moves


def test_pipelined_frames_match_the_figure_posed_on_the_cpu(player):
    for k, image in list(player.frames()):  # the renderer is the generator's until it ends
        faps, baps, mask = player.parameters(k / FPS)
        points, normals = player.figure.points_and_normals(faps, baps, mask)
        reference = player.renderer.render(points, normals).astype(int)
        differ = np.abs(image.astype(int) - reference).max(axis=2) > 24
        assert differ.sum() <= 6, f"frame {k}: {differ.sum()} pixels differ"  # float32 edges
