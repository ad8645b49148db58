"""glTF export of textures (baseColorTexture, TEXCOORD_0) and of BodyDefTables (morph targets
whose weights reproduce the tables exactly, named in extras.mp4fba, driven by the animation)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.compositor.body import table_displacement
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.model import BodyDefTable, BodyModel, Mesh, Segment
from mp4fba.errors import Mp4fbaError
from mp4fba.export.glb import GlbScene, read_glb
from mp4fba.export.gltf import body_weights, export_glb, glb_json
from mp4fba.export.source import STREAM, Sampled, load_avatar, sample
from mp4fba.params import NUM_BAPS
from tests.gltf_check import assert_valid

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def exported(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, tuple[object, Sampled, GlbScene, Path]]:
    """The two example scenes with BodyDefTables, exported with their own animation."""
    folder = tmp_path_factory.mktemp("surfaces")
    made = {}
    for name in ("body_def_tables", "textured_avatar"):
        presentation = load_avatar(EXAMPLES / f"{name}.xmt", STREAM)
        sampled = sample(presentation)
        assert sampled is not None
        data = export_glb(presentation, sampled)
        path = folder / f"{name}.glb"
        path.write_bytes(data)
        made[name] = (presentation, sampled, read_glb(data, str(path)), path)
    return made


def test_every_file_passes_the_khronos_validator(exported: dict) -> None:
    assert_valid(*(path for *_, path in exported.values()))


@pytest.mark.parametrize("name", ["body_def_tables", "textured_avatar"])
def test_every_vertex_moves_as_the_compositor_moves_it(exported: dict, name: str) -> None:
    presentation, sampled, glb, _ = exported[name]
    figure = Figure(presentation.face, presentation.body)
    names = ([m.name for m in presentation.face.meshes] if presentation.face else []) + ["Body"]
    worst = 0.0
    moved = 0.0
    for k in range(sampled.n_frames):
        faps = sampled.faps[k] if sampled.faps is not None else None
        expected = figure.points(faps, sampled.baps[k])
        placed = glb.points_at(float(sampled.times[k]))
        worst = max(
            worst, float(np.abs(np.concatenate([placed[n] for n in names]) - expected).max())
        )
        body = figure.mesh_slice(presentation.body.segments[0].mesh.name)
        moved = max(moved, float(np.abs(expected[body] - figure.points(faps, None)[body]).max()))
    assert moved > 0.02  # the tables really move the body (3 cm breath)
    assert worst < 2e-6


def test_the_map_says_which_bap_drives_which_targets(exported: dict) -> None:
    _, _, glb, path = exported["body_def_tables"]
    body = glb.fba_map["body"]
    tables = body["bodyDefTables"]
    assert [t["mesh"] for t in tables] == ["Chest", "lUpperArm"]
    assert [t["baps"] for t in tables] == [[188], [38]]
    assert tables[1]["keys"] == [[0.0], [80000.0], [160000.0]]
    assert body["bapTables"] == {"38": [1], "188": [0]}
    assert body["baps"]["38"]["kind"] == "rotation"  # l_elbow_flexion turns the elbow too
    assert "188" not in body["baps"]  # an extension BAP turns no joint: only its table
    document = glb_json(path.read_bytes())
    mesh = document["nodes"][tables[0]["node"]]["mesh"]
    assert document["meshes"][mesh]["extras"]["targetNames"] == [
        "body0.0",
        "body0.1",
        "body1.0",
        "body1.1",
        "body1.2",
    ]
    assert sorted(t for entry in tables for t in entry["targets"]) == list(range(5))


def _weights_from_map(table: dict, baps: np.ndarray) -> np.ndarray:
    """docs/gltf.md's rule, written from the map alone: nearest point of the key polyline."""
    keys = np.array(table["keys"], float)
    values = np.array([baps[n - 1] for n in table["baps"]], float)
    best, weights = np.inf, np.zeros(len(keys))
    for k in range(len(keys) - 1):
        step = keys[k + 1] - keys[k]
        length = float(step @ step)
        t = float(np.clip((values - keys[k]) @ step / length, 0, 1)) if length else 0.0
        distance = float(np.linalg.norm(keys[k] + t * step - values))
        if distance < best:
            best, weights = distance, np.zeros(len(keys))
            weights[k], weights[k + 1] = 1 - t, t
    return weights


def test_the_map_alone_gives_the_animations_weights(exported: dict) -> None:
    _, sampled, glb, _ = exported["body_def_tables"]
    tables = glb.fba_map["body"]["bodyDefTables"]
    node = tables[0]["node"]
    for k in range(0, sampled.n_frames, 7):
        animated = glb._animated(float(sampled.times[k]))[(node, "weights")]
        expected = np.zeros(len(animated))
        for table in tables:
            expected[table["targets"]] = _weights_from_map(table, sampled.baps[k])
        assert np.allclose(animated, expected, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-3000, 3000), min_size=2, max_size=5, unique=True),
    st.floats(-5000, 5000),
    st.floats(-5000, 5000),
)
def test_key_weights_times_key_displacements_are_the_table(
    keys: list[float], a: float, b: float
) -> None:
    count = len(keys)
    combinations = np.stack([np.sort(keys), np.array(keys)], axis=1)  # a 2-BAP polyline
    rng = np.random.default_rng(count)
    table = BodyDefTable(
        "m", np.array([40, 200]), np.array([0, 3]), combinations, rng.normal(size=(count, 2, 3))
    )
    baps = np.zeros(NUM_BAPS)
    baps[39], baps[199] = a, b
    holder = Mesh("m", np.zeros((4, 3)), np.zeros((0, 3)), np.zeros((4, 3)))
    weights = body_weights(BodyModel([Segment("vl1", holder)], {}, [table]), baps[None])[0]
    assert np.isclose(weights.sum(), 1.0) and np.count_nonzero(weights) <= 2
    assert np.allclose(
        np.tensordot(weights, table.displacements, axes=1),
        table_displacement(table, baps),
        atol=1e-12,
    )


def test_the_textures_go_in_as_png_with_their_coordinates(exported: dict) -> None:
    from PIL import Image

    presentation, _, _, path = exported["textured_avatar"]
    data = path.read_bytes()
    document = glb_json(data)
    assert [i["name"] for i in document["images"]] == ["textured_chest.png", "textured_face.png"]
    (size,) = np.frombuffer(data[12:16], "<u4")
    binary = data[20 + int(size) + 8 :]
    skin = presentation.face.mesh("Skin")
    chest = presentation.body.segments[0].mesh
    for mesh, wanted in ((chest, "textured_chest.png"), (skin, "textured_face.png")):
        primitive = next(
            p
            for m in document["meshes"]
            for p in m["primitives"]
            if "TEXCOORD_0" in p["attributes"]
            and document["materials"][p["material"]]["name"] == wanted
        )
        material = document["materials"][primitive["material"]]
        texture = document["textures"][
            material["pbrMetallicRoughness"]["baseColorTexture"]["index"]
        ]
        image = document["images"][texture["source"]]
        view = document["bufferViews"][image["bufferView"]]
        png = binary[view.get("byteOffset", 0) : view.get("byteOffset", 0) + view["byteLength"]]
        pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))
        assert np.array_equal(pixels, mesh.texture.image)
        accessor = document["accessors"][primitive["attributes"]["TEXCOORD_0"]]
        view = document["bufferViews"][accessor["bufferView"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        uv = np.frombuffer(binary, "<f4", accessor["count"] * 2, start).reshape(-1, 2)
        assert np.allclose(uv, mesh.uv * [1, -1] + [0, 1], atol=1e-6)
        colour = document["accessors"][primitive["attributes"]["COLOR_0"]]
        assert colour["count"] == len(uv)


def test_a_texture_that_did_not_load_exports_untextured(tmp_path: Path) -> None:
    import shutil

    for name in ("textured_avatar.xmt", "textured_face.png"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    presentation = load_avatar(tmp_path / "textured_avatar.xmt")
    assert any("textured_chest.png is not there" in n for n in presentation.notes)
    path = tmp_path / "out.glb"
    path.write_bytes(export_glb(presentation))
    document = glb_json(path.read_bytes())
    assert [i["name"] for i in document["images"]] == ["textured_face.png"]
    assert_valid(path)


def test_export_refuses_a_scene_whose_texcoordindex_does_not_fit(tmp_path: Path) -> None:
    text = (EXAMPLES / "textured_avatar.xmt").read_text(encoding="utf-8")
    assert 'texCoordIndex="0 1 2 3 -1' in text
    broken = tmp_path / "broken.xmt"
    broken.write_text(
        text.replace('texCoordIndex="0 1 2 3 -1', 'texCoordIndex="0 1 9 3 -1'), encoding="utf-8"
    )
    with pytest.raises(Mp4fbaError, match="names texture coordinate 9 of 4"):
        load_avatar(broken)
