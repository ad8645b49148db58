"""The default avatar's geometry, on vertex positions: FaceDefTables, transforms, posing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.body.skeleton import SKELETON, axis_rotation
from mp4fba.compositor.avatar import default_body, default_face, feature_point_bindings
from mp4fba.compositor.face import FaceDeformer, interval_overlaps
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.model import FaceModel
from mp4fba.compositor.scene import FEATURE_POINTS
from mp4fba.errors import Mp4fbaError
from mp4fba.params import bap_by_name, fap_by_name


def amplitudes(**values: float) -> np.ndarray:
    frame = np.zeros(68)
    for name, value in values.items():
        frame[fap_by_name(name).number - 1] = value
    return frame


def feature_point(deformer: FaceDeformer, faps: np.ndarray, name: str) -> np.ndarray:
    return deformer.feature_point(deformer.deform(faps), name, feature_point_bindings())


@pytest.fixture(scope="module")
def deformer() -> FaceDeformer:
    return FaceDeformer(default_face())


def test_the_face_has_every_feature_point_and_a_table_for_every_low_level_fap() -> None:
    face = default_face()
    assert set(FEATURE_POINTS) <= set(face.feature_points)
    assert sorted(face.tables) == list(range(3, 69))
    fapu = face.fapu
    assert 0.015 < fapu.mns * 1024 < 0.03  # a human mouth-nose separation, in metres
    assert fapu.es * 1024 == pytest.approx(0.064)


def test_open_jaw_512_lowers_the_chin_by_half_the_mouth_nose_separation(
    deformer: FaceDeformer,
) -> None:
    rest = feature_point(deformer, np.zeros(68), "2.1")
    opened = feature_point(deformer, amplitudes(open_jaw=512), "2.1")
    mns0 = default_face().fapu.mns * 1024
    assert rest[1] - opened[1] == pytest.approx(mns0 / 2, rel=1e-6)
    # and the nose does not move
    assert np.allclose(
        feature_point(deformer, amplitudes(open_jaw=512), "9.3"),
        feature_point(deformer, np.zeros(68), "9.3"),
    )


def test_open_jaw_is_linear_in_the_chin_drop_between_borders(deformer: FaceDeformer) -> None:
    rest = feature_point(deformer, np.zeros(68), "2.1")[1]
    mns = default_face().fapu.mns
    for value in (100, 300, 700, 1300, 2000):
        drop = rest - feature_point(deformer, amplitudes(open_jaw=value), "2.1")[1]
        assert drop == pytest.approx(value * mns, rel=1e-6)


def test_head_yaw_157080_turns_the_head_90_degrees_to_its_left(deformer: FaceDeformer) -> None:
    pivot = default_face().feature_points["7.1"]
    before = feature_point(deformer, np.zeros(68), "9.3") - pivot
    after = feature_point(deformer, amplitudes(head_yaw=157080), "9.3") - pivot
    # a turn about the vertical through 7.1: measured in the horizontal plane, heights kept
    heading_before = np.degrees(np.arctan2(before[0], before[2]))
    heading_after = np.degrees(np.arctan2(after[0], after[2]))
    assert heading_after - heading_before == pytest.approx(90.0, abs=1e-3)  # 157080e-5 rad
    assert after[0] > 0.05  # the nose now points to the face's left, +x
    assert after[1] == pytest.approx(before[1])


def test_eyeball_yaw_turns_only_that_eye(deformer: FaceDeformer) -> None:
    left = feature_point(deformer, amplitudes(yaw_l_eyeball=20000), "3.5")
    right = feature_point(deformer, amplitudes(yaw_l_eyeball=20000), "3.6")
    assert left[0] > default_face().feature_points["3.5"][0]
    assert np.allclose(right, default_face().feature_points["3.6"])


def test_eyelids_close_when_top_and_bottom_add_up_to_1024(deformer: FaceDeformer) -> None:
    faps = amplitudes(close_t_l_eyelid=700, close_b_l_eyelid=324)
    top, bottom = feature_point(deformer, faps, "3.1"), feature_point(deformer, faps, "3.3")
    assert top[1] == pytest.approx(bottom[1], abs=1e-9)
    rest_top, rest_bottom = (
        default_face().feature_points["3.1"],
        default_face().feature_points["3.3"],
    )
    assert rest_top[1] - rest_bottom[1] == pytest.approx(default_face().fapu.irisd * 1024)


def test_a_fap_without_a_table_moves_nothing_and_is_reported_once() -> None:
    face = default_face()
    tables = {n: t for n, t in face.tables.items() if n != 12}
    model = FaceModel(face.feature_points, face.meshes, face.transforms, tables)
    deformer = FaceDeformer(model)
    rest = deformer.deform(np.zeros(68))
    for _ in range(3):
        pose = deformer.deform(amplitudes(raise_l_cornerlip=500))
        for name, points in pose.points.items():
            assert np.array_equal(points, rest.points[name])
    assert len(deformer.reports) == 1 and "FAP 12" in deformer.reports[0]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(-3000, 3000), min_size=2, max_size=6, unique=True)
    .map(sorted)
    .filter(lambda b: b[0] <= 0 <= b[-1]),
    st.floats(-5000, 5000),
)
def test_interval_overlaps_add_up_to_the_amplitude(borders: list[int], amplitude: float) -> None:
    parts = interval_overlaps(np.array(borders), amplitude)
    assert parts.sum() == pytest.approx(amplitude, abs=1e-9)
    assert np.all(np.sign(parts) * np.sign(amplitude) >= 0)


def test_every_table_moves_the_face_and_zero_moves_nothing(deformer: FaceDeformer) -> None:
    rest = deformer.deform(np.zeros(68))
    for mesh in default_face().meshes:
        assert np.array_equal(rest.points[mesh.name], mesh.points)
    for number in range(3, 69):
        faps = np.zeros(68)
        faps[number - 1] = 300
        pose = deformer.deform(faps)
        moved = any(not np.array_equal(pose.points[m], rest.points[m]) for m in pose.points)
        turned = any(not np.allclose(pose.matrices[t], rest.matrices[t]) for t in pose.matrices)
        assert moved or turned, f"FAP {number} moves nothing"


def test_l_elbow_flexion_157080_bends_the_left_forearm_90_degrees_about_the_elbow() -> None:
    figure = Figure(None, default_body())
    forearm_points = figure.mesh_slice("lForearm")
    baps = np.zeros(296)
    baps[bap_by_name("l_elbow_flexion").number - 1] = 157080
    rest = figure.points(None, np.zeros(296))[forearm_points]
    bent = figure.points(None, baps)[forearm_points]
    elbow = SKELETON.joint("l_elbow").center
    joint, axis = SKELETON.bap_joint(bap_by_name("l_elbow_flexion").number)
    assert joint == "l_elbow"
    rotation = axis_rotation(axis, 157080e-5)
    # the forearm's vertices bound to the elbow alone turn rigidly; those by the elbow and the
    # wrist blend (smooth skinning) and lie between
    influences = figure.influences
    only_elbow = (influences.weights[forearm_points, 0] == 1.0) & (
        influences.joints[forearm_points, 0] == figure.joint_slots["l_elbow"]
    )
    assert only_elbow.sum() > len(rest) / 3
    assert np.allclose(bent[only_elbow] - elbow, (rest[only_elbow] - elbow) @ rotation.T, atol=1e-9)
    # the forearm's own direction (elbow to wrist) turns by 90 degrees about the flexion axis
    forearm = SKELETON.joint("l_wrist").center - elbow
    across = forearm - axis * (forearm @ axis)
    turned = rotation @ across
    assert np.degrees(np.arccos(across @ turned / (across @ across))) == pytest.approx(
        90.0, abs=1e-3
    )
    # the upper arm stays where it was, but for its end by the elbow, which follows the forearm
    upper = figure.mesh_slice("lUpperArm")
    still = np.linalg.norm(figure.points(None, np.zeros(296))[upper] - elbow, axis=1) > 0.1
    assert still.sum() > (upper.stop - upper.start) / 2
    assert np.allclose(
        figure.points(None, baps)[upper][still], figure.points(None, np.zeros(296))[upper][still]
    )


def test_the_face_sits_on_the_skullbase_and_turns_with_it() -> None:
    figure = Figure(default_face(), default_body())
    skull = SKELETON.joint("skullbase").center
    assert np.allclose(default_face().feature_points["7.1"] + figure.face_offset, skull)
    baps = np.zeros(296)
    baps[bap_by_name("skullbase_torsion").number - 1] = 30000
    assert not np.allclose(figure.points(None, baps)[:100], figure.points(None, None)[:100])


def test_a_face_model_with_a_table_for_an_unknown_mesh_is_refused() -> None:
    face = default_face()
    from mp4fba.compositor.model import FaceDefMesh, FaceDefTable

    bad = {3: FaceDefTable(3, meshes=[FaceDefMesh("Nowhere", [0, 10], [0], [[0, 1, 0]])])}
    with pytest.raises(Mp4fbaError, match="unknown mesh"):
        FaceModel(face.feature_points, face.meshes, face.transforms, bad)
    with pytest.raises(Mp4fbaError, match="enclose 0"):
        FaceDefMesh("Skin", [10, 20], [0], [[0, 1, 0]])


def test_the_committed_avatar_scene_is_what_the_generator_writes() -> None:
    from importlib import resources

    from bifs.xmt import write_xmt
    from mp4fba.compositor.scene_document import avatar_document

    committed = resources.files("mp4fba.compositor").joinpath("data/avatar.xmt").read_bytes()
    assert committed == write_xmt(avatar_document(default_face(), default_body())), (
        "run python -m mp4fba.compositor.avatar to regenerate data/avatar.xmt"
    )


def test_calibration_takes_the_feature_points_onto_the_given_ones() -> None:
    from mp4fba.compositor.calibrate import calibrate

    face = default_face()
    scaled = {name: point * 1.1 + [0.0, 0.01, 0.0] for name, point in face.feature_points.items()}
    fitted = calibrate(face, scaled)
    for mesh, made in zip(fitted.meshes, face.meshes):  # an affine map is reproduced exactly
        assert np.allclose(mesh.points, made.points * 1.1 + [0.0, 0.01, 0.0], atol=1e-9)
    assert fitted.fapu.mns == pytest.approx(face.fapu.mns * 1.1)
    # a local change: a wider mouth moves the corners and leaves the forehead alone
    wide = dict(face.feature_points)
    wide["8.3"] = wide["8.3"] + [0.004, 0.0, 0.0]
    wide["2.4"] = wide["2.4"] + [0.004, 0.0, 0.0]
    fitted = calibrate(face, wide)
    deformer = FaceDeformer(fitted)
    rest = deformer.deform(np.zeros(68))
    corner = deformer.feature_point(rest, "2.4", feature_point_bindings())
    assert corner == pytest.approx(wide["2.4"], abs=1e-9)
    brow = deformer.feature_point(rest, "4.3", feature_point_bindings())
    assert np.linalg.norm(brow - face.feature_points["4.3"]) < 0.0015


def test_an_fdp_with_only_feature_points_calibrates_the_default_face(tmp_path) -> None:
    from bifs.nodes import make_node
    from bifs.scene import AccessUnit, SceneDocument, SceneReplace
    from bifs.xmt import write_xmt
    from mp4fba.compositor.sources import load_parts

    points = [
        tuple(float(v) * 1.2 for v in default_face().feature_points[n]) for n in FEATURE_POINTS
    ]
    fdp = make_node("FDP", featurePointsCoord=make_node("Coordinate", point=points))
    root = make_node("Group", children=[make_node("Face", fdp=fdp)])
    scene = tmp_path / "points.xmt"
    scene.write_bytes(
        write_xmt(SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])]))
    )
    presentation = load_parts(scene=scene)
    assert any("calibrated" in note for note in presentation.notes)
    assert presentation.face.fapu.es == pytest.approx(default_face().fapu.es * 1.2, rel=1e-5)
