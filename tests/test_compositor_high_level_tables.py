"""FAP 1 and 2 through the FDP's own FaceDefTables (visemes, expressions), built-in otherwise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mp4fba.animation import FaceTrack
from mp4fba.compositor.avatar import default_face
from mp4fba.compositor.face import FaceDeformer
from mp4fba.compositor.highlevel import viseme_faps
from mp4fba.compositor.model import FaceDefMesh, FaceDefTable, FaceModel
from mp4fba.compositor.scene import face_model_from_node
from mp4fba.compositor.scene_nodes import face_node
from mp4fba.compositor.timeline import FaceSchedule

VISEME = 3  # an ordinary viseme of the built-in table
MOVED = np.array([0, 1, 2])
SHIFT = np.array([0.0, -0.004, 0.001])  # the full viseme's displacement (m)


def face_with_own_viseme() -> FaceModel:
    face = default_face()
    mesh = face.meshes[0].name
    own = FaceDefTable(
        1,
        VISEME,
        meshes=[FaceDefMesh(mesh, np.array([0, 63]), MOVED, np.tile(SHIFT, (len(MOVED), 1)))],
    )
    return dataclasses.replace(face, high_level_tables={(1, VISEME): own})


def viseme_track(select1: int, select2: int, blend: int) -> FaceTrack:
    track = FaceTrack.empty(1)
    track.mask[0, 0] = True
    track.viseme[0, :3] = (select1, select2, blend)
    return track


def test_the_own_table_moves_its_vertices_in_proportion_to_the_intensity() -> None:
    face = face_with_own_viseme()
    deformer = FaceDeformer(face)
    mesh = face.meshes[0].name
    rest = deformer.deform(np.zeros(68)).points[mesh]
    for intensity, part in ((63.0, 1.0), (31.5, 0.5), (21.0, 1 / 3)):
        moved = deformer.deform(np.zeros(68), [(1, VISEME, intensity)]).points[mesh]
        assert np.allclose(moved[MOVED] - rest[MOVED], part * SHIFT, atol=1e-12)
        others = np.setdiff1d(np.arange(len(rest)), MOVED)
        assert np.array_equal(moved[others], rest[others])


def test_a_viseme_with_its_own_table_skips_the_built_in_one() -> None:
    times = np.array([0.0])
    track = viseme_track(VISEME, 0, 40)  # 40/63 of viseme 3, 23/63 of viseme 0 (silence)
    built_in = FaceSchedule(track, times)
    own = FaceSchedule(track, times, own_tables=frozenset({(1, VISEME)}))
    assert np.allclose(built_in.at(0.0)[2:], viseme_faps(VISEME, 0, 40)[2:])
    assert np.any(built_in.at(0.0)) and not np.any(own.at(0.0))
    assert built_in.high_level_at(0.0) == []
    assert own.high_level_at(0.0) == [(1, VISEME, pytest.approx(40.0))]


def test_an_expression_the_face_has_no_table_for_stays_built_in() -> None:
    track = FaceTrack.empty(1)
    track.mask[0, 1] = True
    track.expression[0, :4] = (1, 63, 0, 0)  # joy at full intensity
    schedule = FaceSchedule(track, np.array([0.0]), own_tables=frozenset({(1, VISEME)}))
    assert np.any(schedule.at(0.0)) and schedule.high_level_at(0.0) == []


def test_the_fdp_keeps_its_viseme_tables_through_the_scene() -> None:
    node = face_node(face_with_own_viseme())
    model, notes = face_model_from_node(node, {})
    assert model is not None
    assert list(model.high_level_tables) == [(1, VISEME)]
    table = model.high_level_tables[(1, VISEME)].meshes[0]
    assert np.array_equal(table.coord_index, MOVED)
    assert np.allclose(table.displacements[:, 0], SHIFT, atol=1e-5)
    assert any("own" in note for note in notes)


def test_the_player_shows_a_sent_viseme_through_the_face_s_own_table() -> None:
    from mp4fba.animation import Track
    from mp4fba.compositor.player import Player
    from mp4fba.compositor.sources import Presentation

    face = face_with_own_viseme()
    track = Track(fps=30.0, face=viseme_track(VISEME, 0, 63), body=None)
    player = Player(Presentation(face=face, track=track, times=np.array([0.0])), (64, 64))
    shown = player.points(0.0)
    rest = player.figure.points(None, None)
    mesh = player.figure.mesh_slice(face.meshes[0].name)
    assert np.allclose(shown[mesh][MOVED] - rest[mesh][MOVED], SHIFT, atol=1e-12)
    player.close()
