"""`mp4fba export OUT.glb`: morph targets, skin and animation reproduce the compositor, the FBA map
drives the model alone, the Khronos validator finds nothing, bad GLB files say where."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.body.skeleton import _axis_rotations
from mp4fba.cli import main
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.face import FaceDeformer, interval_overlaps
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.sources import Presentation
from mp4fba.errors import Mp4fbaError
from mp4fba.export.glb import GlbScene, read_glb
from mp4fba.export.gltf import export_glb, glb_json, interval_weights, target_scales
from mp4fba.export.source import Sampled, load_avatar, sample
from tests.gltf_check import assert_valid

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SCENE = EXAMPLES / "face_body_tts.xmt"


@pytest.fixture(scope="module")
def face():
    return default_face()


@pytest.fixture(scope="module")
def body():
    return default_body()


def _mesh_order(presentation: Presentation) -> list[str]:
    face = [m.name for m in presentation.face.meshes] if presentation.face else []
    return face + (["Body"] if presentation.body else [])


def _compare_with_compositor(
    presentation: Presentation, sampled: Sampled, glb: GlbScene, every: int = 1
) -> float:
    """Largest distance (m) between the glTF evaluated as a player does and the compositor."""
    figure = Figure(presentation.face, presentation.body)
    names = _mesh_order(presentation)
    worst = 0.0
    for k in range(0, sampled.n_frames, every):
        faps = sampled.faps[k] if sampled.faps is not None else None
        baps = sampled.baps[k] if sampled.baps is not None else None
        expected = figure.points(faps, baps)
        placed = glb.points_at(float(sampled.times[k]))
        got = np.concatenate([placed[name] for name in names])
        worst = max(worst, float(np.abs(got - expected).max()))
    return worst


@pytest.fixture(scope="module")
def waving(tmp_path_factory):
    """The example scene with the wave .bap and the joy .fap exported, and its GLB read back."""
    folder = tmp_path_factory.mktemp("gltf")
    made = {}
    for anim in ("wave.bap", "xface_joy.fap"):
        presentation = load_avatar(SCENE, EXAMPLES / anim)
        sampled = sample(presentation)
        data = export_glb(presentation, sampled)
        path = folder / f"{Path(anim).stem}.glb"
        path.write_bytes(data)
        made[anim] = (presentation, sampled, read_glb(data, str(path)), path)
    return made


@given(
    st.lists(st.integers(-2048, 2048), min_size=2, max_size=6, unique=True), st.floats(-5000, 5000)
)
@settings(max_examples=200, deadline=None)
def test_target_weights_sum_to_the_tables_piecewise_linear_displacement(borders, amplitude):
    borders = sorted(borders)
    if not borders[0] <= 0 <= borders[-1]:
        borders = sorted({*borders, 0})
    borders = np.array(borders)
    weights = interval_weights(borders, np.array([amplitude]))[0] / target_scales(borders)
    displacements = np.random.default_rng(len(borders)).normal(size=(7, len(borders) - 1, 3))
    expected = np.tensordot(displacements, interval_overlaps(borders, amplitude), ([1], [0]))
    targets = displacements * target_scales(borders)[None, :, None]  # what the exporter stores
    got = np.tensordot(targets, weights, ([1], [0]))
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_the_still_avatar_is_valid_gltf_and_rests_where_the_compositor_draws_it(
    face, body, tmp_path
):
    presentation = Presentation(face=face, body=body)
    data = export_glb(presentation)
    path = tmp_path / "avatar.glb"
    path.write_bytes(data)
    glb = read_glb(data, str(path))
    figure = Figure(face, body)
    placed = glb.points_at(0.0)
    got = np.concatenate([placed[name] for name in _mesh_order(presentation)])
    assert np.abs(got - figure.points(None, None)).max() < 1e-6
    document = glb_json(data)
    assert "animations" not in document
    targets = sum(len(p.get("targets", [])) for m in document["meshes"] for p in m["primitives"])
    intervals = sum(len(fdm.interval_borders) - 1 for t in face.tables.values() for fdm in t.meshes)
    assert targets == intervals
    face_only = tmp_path / "face.glb"
    face_only.write_bytes(export_glb(Presentation(face=face)))
    assert_valid(path, face_only)


@pytest.mark.parametrize("anim", ["wave.bap", "xface_joy.fap"])
def test_the_exported_animation_moves_every_vertex_as_the_compositor_does(waving, anim):
    presentation, sampled, glb, _ = waving[anim]
    assert sampled.n_frames == presentation.track.n_frames
    assert _compare_with_compositor(presentation, sampled, glb) < 2e-6


def test_every_exported_file_passes_the_khronos_validator(waving):
    assert_valid(*(path for *_, path in waving.values()))


def test_keys_are_at_the_streams_frame_rate_and_hold_their_value(waving):
    presentation, _, glb, _ = waving["wave.bap"]
    document = glb.gltf
    [animation] = document.animations
    assert {s.interpolation for s in animation.samplers} == {"STEP"}
    times = glb.accessor(animation.samplers[0].input)[:, 0]
    assert np.allclose(
        times, np.arange(presentation.track.n_frames) / presentation.track.fps, atol=1e-6
    )
    paths = {(document.nodes[c.target.node].name, c.target.path) for c in animation.channels}
    assert any(name == "l_shoulder" or name == "r_shoulder" for name, _ in paths)


def _player_weights(fba_map: dict, faps: np.ndarray) -> dict[int, np.ndarray]:
    """Morph weights per mesh node from FAP amplitudes, using only extras.mp4fba (docs/gltf.md)."""
    weights: dict[int, np.ndarray] = {}
    sizes: dict[int, int] = {}
    for entry in fba_map["face"]["faps"].values():
        for morph in entry.get("morphs", []):
            sizes[morph["node"]] = max(sizes.get(morph["node"], 0), max(morph["targets"]) + 1)
    for node, size in sizes.items():
        weights[node] = np.zeros(size)
    for number, entry in fba_map["face"]["faps"].items():
        amplitude = faps[int(number) - 1]
        for morph in entry.get("morphs", []):
            borders = np.array(morph["borders"], float)
            lo, hi = borders[:-1].copy(), borders[1:].copy()
            lo[0], hi[-1] = -np.inf, np.inf
            overlap = np.clip(amplitude, lo, hi) - np.clip(0.0, lo, hi)
            weights[morph["node"]][morph["targets"]] = overlap / np.array(morph["scales"])
    return weights


def _player_joint_rotations(fba_map: dict, baps: np.ndarray) -> dict[int, np.ndarray]:
    """Joint node rotations from BAP values, using only extras.mp4fba (docs/gltf.md)."""
    by_node: dict[int, list[dict]] = {}
    for number, info in fba_map["body"]["baps"].items():
        if info["kind"] == "rotation":
            by_node.setdefault(info["node"], []).append({**info, "number": int(number)})
    result = {}
    for node, dofs in by_node.items():
        rotation = np.eye(3)
        for letter in fba_map["body"]["jointOrder"]:
            for dof in dofs:
                axis = np.array(dof["axis"])
                if "xyz"[int(np.argmax(np.abs(axis)))] == letter:
                    angle = baps[dof["number"] - 1] * dof["radiansPerUnit"]
                    rotation = rotation @ _axis_rotations(axis, np.array([angle]))[0]
        result[node] = rotation
    return result


def _animated_value(glb: GlbScene, node: int, path: str, t: float) -> np.ndarray | None:
    return glb._animated(t).get((node, path))


def test_the_fba_map_alone_gives_the_animations_weights_and_rotations(waving):
    from mp4fba.mocap.rotations import quaternion_to_matrix

    for anim in ("xface_joy.fap", "wave.bap"):
        _, sampled, glb, _ = waving[anim]
        fba_map = glb.fba_map
        assert fba_map["version"] == 1 and fba_map["frameRate"] == sampled.fps
        for k in (0, sampled.n_frames // 2, sampled.n_frames - 1):
            t = float(sampled.times[k])
            if sampled.faps is not None:
                for node, weights in _player_weights(fba_map, sampled.faps[k]).items():
                    animated = _animated_value(glb, node, "weights", t)
                    if animated is not None:
                        assert np.allclose(animated, weights, atol=1e-6)
            if sampled.baps is not None:
                for node, rotation in _player_joint_rotations(fba_map, sampled.baps[k]).items():
                    animated = _animated_value(glb, node, "rotation", t)
                    if animated is None:
                        assert np.allclose(rotation, np.eye(3), atol=1e-9)
                        continue
                    x, y, z, w = animated
                    assert np.allclose(
                        quaternion_to_matrix(np.array([w, x, y, z])), rotation, atol=1e-6
                    )


def test_the_map_names_the_head_eyes_and_every_predefined_bap(waving):
    fba_map = waving["wave.bap"][2].fba_map
    faps = fba_map["face"]["faps"]
    assert {t["transform"] for n in ("48", "49", "50") for t in faps[n]["transforms"]} == {"Head"}
    assert faps["23"]["transforms"][0]["transform"] == "LEye"
    assert faps["3"]["morphs"][0]["borders"] == [0, 256, 512, 1024, 1536]
    baps = fba_map["body"]["baps"]
    assert len(baps) == 186 and baps["181"]["kind"] == "translation"
    assert baps["1"]["joint"] == "sacroiliac"


def test_the_rendered_silhouette_is_the_compositors(waving):
    pytest.importorskip("moderngl")
    from mp4fba.compositor.player import Player
    from mp4fba.compositor.render import BACKGROUND, vertex_normals

    presentation, sampled, glb, _ = waving["wave.bap"]
    player = Player(presentation, (160, 120), sampled.fps, camera="full")
    names = _mesh_order(presentation)
    try:
        for k in (0, sampled.n_frames // 3, 2 * sampled.n_frames // 3):
            t = float(sampled.times[k])
            reference = player.frame(t)
            placed = glb.points_at(t)
            points = np.concatenate([placed[name] for name in names])
            ours = player.renderer.render(points, vertex_normals(points, player.figure.triangles))
            background = np.round(np.array(BACKGROUND) * 255)
            a = np.abs(reference.astype(int) - background).sum(axis=2) > 6
            b = np.abs(ours.astype(int) - background).sum(axis=2) > 6
            assert a.sum() > 500
            assert (a != b).sum() <= 0.002 * a.size
    finally:
        player.close()


def test_an_mp4s_own_fba_track_exports_through_the_command_line(tmp_path, capsys):
    from mp4fba.compositor.avatar import write_avatar_scenes
    from mp4fba.fba.encoder import encode
    from mp4fba.systems.sources import mux_files

    [scene] = write_avatar_scenes(tmp_path, only=("avatar.xmt",))
    track = Track(fps=25.0, face=FaceTrack.empty(12), body=BodyTrack.empty(12))
    track.face.mask[:, 2] = True
    track.face.values[:, 2] = np.linspace(0, 700, 12).astype(int)  # open_jaw
    track.face.mask[:, 48] = True
    track.face.values[:, 48] = 20000  # head_yaw
    track.body.mask[:, 37] = True
    track.body.values[:, 37] = np.linspace(0, 60000, 12).astype(int)  # l_elbow_flexion
    fba = tmp_path / "move.fba"
    fba.write_bytes(encode(track))
    mp4 = tmp_path / "move.mp4"
    mux_files(mp4, scene=scene, fba=fba)
    out = tmp_path / "move.glb"
    assert main(["export", str(mp4), "--anim", "-o", str(out)]) == 0
    assert "12 frames at 25 fps" in capsys.readouterr().out
    glb = read_glb(out.read_bytes(), str(out))
    presentation = load_avatar(mp4, "stream")
    sampled = sample(presentation)
    assert _compare_with_compositor(presentation, sampled, glb, every=3) < 2e-6
    still = tmp_path / "still.glb"
    assert main(["export", str(scene), "-o", str(still)]) == 0
    assert "animations" not in glb_json(still.read_bytes())
    assert_valid(out, still)


def test_export_refuses_what_it_cannot_write_and_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "x.obj"
    assert main(["export", str(SCENE), "-o", str(out)]) == 1
    assert "writes .glb or .bvh" in capsys.readouterr().err and not out.exists()
    out = tmp_path / "x.glb"
    assert main(["export", str(SCENE), "--anim", str(EXAMPLES / "speech.txt"), "-o", str(out)]) == 1
    assert "--anim takes a .fba, .fap or .bap" in capsys.readouterr().err and not out.exists()
    from mp4fba.compositor.avatar import write_avatar_scenes

    [still] = write_avatar_scenes(tmp_path, only=("avatar_face.xmt",))
    assert main(["export", str(still), "--anim", "-o", str(out)]) == 1
    assert "animates nothing itself" in capsys.readouterr().err and not out.exists()
    assert main(["export", str(SCENE), "--anim", "-o", str(out)]) == 0  # the scene's own commands
    assert "25 frames at 30 fps" in capsys.readouterr().out


# ---------------------------------------------------------------- bad GLB files


@pytest.fixture(scope="module")
def small_glb(face):
    return export_glb(Presentation(face=face))


def test_a_truncated_glb_names_the_byte(small_glb):
    for cut in (0, 10, 19, 30, len(small_glb) // 2, len(small_glb) - 1):
        with pytest.raises(Mp4fbaError) as caught:
            read_glb(small_glb[:cut], "cut.glb")
        assert caught.value.file == "cut.glb" and caught.value.byte is not None
        assert str(caught.value).count(".") >= 1


def test_an_inconsistent_glb_names_the_accessor(small_glb):
    (json_size,) = struct.unpack_from("<I", small_glb, 12)
    bin_start = 20 + json_size + 8
    short = bytearray(small_glb[: bin_start + 100])
    struct.pack_into("<I", short, 8, len(short))
    struct.pack_into("<I", short, 20 + json_size, 100)
    glb = read_glb(bytes(short), "short.glb")
    with pytest.raises(Mp4fbaError) as caught:
        glb.points_at(0.0)
    assert caught.value.path.startswith("accessors[") and "binary chunk has 100" in str(
        caught.value
    )
    with pytest.raises(Mp4fbaError, match="not a GLB file"):
        read_glb(b"GLTF" + small_glb[4:], "x.glb")
    broken = bytearray(small_glb)
    broken[20] = ord("[")
    with pytest.raises(Mp4fbaError, match="JSON chunk"):
        read_glb(bytes(broken), "x.glb")


def test_a_face_only_deformer_units_match_the_maps_unit_sizes(waving):
    presentation, _, glb, _ = waving["xface_joy.fap"]
    units = FaceDeformer(presentation.face).units
    for number, entry in glb.fba_map["face"]["faps"].items():
        assert entry["unitSize"] == pytest.approx(units[int(number) - 1])


# ---------------------------------------------------------------- malformed GLB, fuzzed


def _tiny_avatar() -> Presentation:
    """A four-point face with a jaw table and a head turn, and a one-segment body."""
    from mp4fba.compositor.model import (
        BodyModel,
        FaceDefMesh,
        FaceDefTable,
        FaceDefTransform,
        FaceModel,
        Mesh,
        Segment,
        Transform,
    )

    points = [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0.02]]
    quad = Mesh("Skin", points, [[0, 1, 2], [1, 3, 2]], np.full((4, 3), 0.7), "Head")
    jaw = FaceDefTable(
        3,
        meshes=[FaceDefMesh("Skin", [0, 512, 1024], [0, 1], np.arange(12).reshape(2, 2, 3) * 0.01)],
    )
    turn = FaceDefTable(48, transforms=[FaceDefTransform("Head", 4, np.array([1.0, 0, 0, 1]))])
    face = FaceModel(
        dict(default_face().feature_points),
        [quad],
        [Transform("Head", center=np.array([0, 0.05, 0]))],
        {3: jaw, 48: turn},
    )
    arm = Mesh("arm", points, [[0, 1, 2]], np.full((4, 3), 0.5))
    return Presentation(face=face, body=BodyModel([Segment("l_elbow", arm)]))


@pytest.fixture(scope="module")
def tiny_glb():
    presentation = _tiny_avatar()
    track = Track(fps=10.0, face=FaceTrack.empty(3), body=BodyTrack.empty(3))
    track.face.mask[:, [2, 47]] = True
    track.face.values[:, 2] = [0, 600, 1200]
    track.face.values[:, 47] = [0, 10000, 20000]
    track.body.mask[:, 37] = True
    track.body.values[:, 37] = [0, 30000, 60000]
    presentation.track, presentation.times = track, np.arange(3) / 10.0
    sampled = sample(presentation)
    data = export_glb(presentation, sampled)
    assert _compare_with_compositor(presentation, sampled, read_glb(data)) < 1e-6
    return data


def _evaluate(data: bytes) -> None:
    """Read and evaluate: a malformed file may only fail with the project's error."""
    try:
        glb = read_glb(data, "fuzz.glb")
        for t in (0.0, 0.15):
            glb.points_at(t)
    except Mp4fbaError as error:
        assert error.file == "fuzz.glb" and "\n" not in str(error)


@given(st.data())
@settings(max_examples=25, deadline=None)
def test_a_corrupted_glb_fails_only_with_a_located_sentence(tiny_glb, data):
    raw = bytearray(tiny_glb)
    for _ in range(data.draw(st.integers(1, 4))):
        where = data.draw(st.integers(0, len(raw) - 1))
        raw[where] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    _evaluate(bytes(raw))


def _integer_places(value, path=()):
    """Paths to every whole-number field of a glTF document (indices, counts, offsets)."""
    if isinstance(value, dict):
        for key, item in value.items():
            if isinstance(item, int) and not isinstance(item, bool):
                yield (*path, key)
            yield from _integer_places(item, (*path, key))
    elif isinstance(value, list):
        for k, item in enumerate(value):
            if isinstance(item, int) and not isinstance(item, bool):
                yield (*path, k)
            yield from _integer_places(item, (*path, k))


@given(st.data())
@settings(max_examples=25, deadline=None)
def test_an_inconsistent_glb_document_fails_only_with_a_located_sentence(tiny_glb, data):
    import json

    document = glb_json(tiny_glb)
    (size,) = struct.unpack_from("<I", tiny_glb, 12)
    blob = tiny_glb[20 + size + 8 :]
    places = sorted(_integer_places(document), key=str)
    for _ in range(data.draw(st.integers(1, 2))):
        *parents, last = data.draw(st.sampled_from(places))
        holder = document
        for key in parents:
            holder = holder[key]
        holder[last] = data.draw(st.sampled_from([-1, 0, 1, 2, 3, 5, 40, 5000, 10**6]))
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0")
    _evaluate(struct.pack("<4sII", b"glTF", 2, 12 + len(body) + len(blob)) + body + blob)


def test_a_bifs_scene_exports_like_its_xmt(tmp_path):
    from mp4fba.compositor.avatar import write_avatar_scenes

    [scene] = write_avatar_scenes(tmp_path, only=("avatar_body.xmt",))
    coded = tmp_path / "avatar_body.bifs"
    assert main(["scene", "encode", str(scene), "-o", str(coded)]) == 0
    from_xmt = load_avatar(scene, EXAMPLES / "wave.bap")
    from_bifs = load_avatar(coded, EXAMPLES / "wave.bap")
    # a body with no head of its own carries the default face, as the compositor draws it
    assert from_bifs.face is not None and len(from_bifs.body.segments) == len(
        from_xmt.body.segments
    )
    sampled = sample(from_bifs)
    glb = read_glb(export_glb(from_bifs, sampled), "bifs.glb")
    assert _compare_with_compositor(from_xmt, sample(from_xmt), glb, every=20) < 1e-4


def test_an_anim_files_reader_warnings_are_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mp4fba.export.source import animation_file

    fap = tmp_path / "short.fap"
    fap.write_text("2.1 short 25 5\n" + " ".join(["0", "0", "1"] + ["0"] * 65) + "\n0 40\n")
    track, times = animation_file(fap)
    assert track.n_frames == 1 and times.tolist() == [0.0]
    warning = f"warning: {fap}:1: the header announces 5 frames, the file holds 1"
    assert capsys.readouterr().err.splitlines() == [warning]
