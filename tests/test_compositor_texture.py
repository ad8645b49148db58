"""Textures: ImageTexture + TextureCoordinate on body meshes, FDP textureCoord on the calibrated
face; seams split and followed by the deformation tables; texels on screen; bad images noted."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bifs.codec import decode_scene, encode_scene
from bifs.nodes import make_node
from bifs.xmt import read_xmt, write_xmt
from mp4fba.compositor.model import BodyDefTable, FaceDefMesh
from mp4fba.compositor.player import Player
from mp4fba.compositor.scene import FEATURE_POINTS
from mp4fba.compositor.scene_document import avatar_document
from mp4fba.compositor.sources import Presentation, first_root, load_parts, models_from_scene
from mp4fba.compositor.texture import (
    default_texture_coordinates,
    fan_triangles,
    follow_seams,
    read_image,
    split_seams,
)
from mp4fba.errors import Mp4fbaError

EXAMPLES = Path(__file__).parent.parent / "examples"
EXAMPLE = EXAMPLES / "textured_avatar.xmt"
IMAGES = ("textured_face.png", "textured_chest.png")
SIDES = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def copy_example(folder: Path) -> Path:
    for name in ("textured_avatar.xmt", *IMAGES):
        shutil.copy(EXAMPLES / name, folder / name)
    return folder / "textured_avatar.xmt"


@pytest.fixture(scope="module")
def example() -> Presentation:
    return load_parts(scene=EXAMPLE)


# ---------------------------------------------------------------- texture coordinates


def test_a_seam_splits_a_vertex_and_keeps_the_first_use_in_place() -> None:
    corners = np.array([[0, 1, 2], [0, 2, 3]])
    tex = np.array([[0, 1, 2], [5, 2, 3]])  # point 0 has coordinate 0, then 5
    source, tex_of, triangles = split_seams(5, corners, tex)
    assert list(source) == [0, 1, 2, 3, 4, 0]
    assert list(tex_of) == [0, 1, 2, 3, -1, 5]
    assert triangles.tolist() == [[0, 1, 2], [5, 2, 3]]


@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 3)), min_size=3, max_size=30))
def test_split_vertices_are_each_one_point_with_one_coordinate(
    pairs: list[tuple[int, int]],
) -> None:
    usable = len(pairs) // 3 * 3
    corners = np.array([p for p, _ in pairs[:usable]]).reshape(-1, 3)
    tex = np.array([t for _, t in pairs[:usable]]).reshape(-1, 3)
    source, tex_of, triangles = split_seams(6, corners, tex)
    assert np.array_equal(source[triangles], corners)
    assert np.array_equal(tex_of[triangles], tex)
    assert len({(int(s), int(t)) for s, t in zip(source, tex_of) if t >= 0}) == np.count_nonzero(
        tex_of >= 0
    )


def test_tables_move_the_copies_of_their_vertices() -> None:
    source = np.array([0, 1, 2, 0, 2])  # vertices 3 and 4 copy points 0 and 2
    fdm = FaceDefMesh("m", [0, 100], [2, 1], np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    follow_seams(fdm, source)
    assert list(fdm.coord_index) == [2, 1, 4]
    assert np.array_equal(fdm.displacements[2], fdm.displacements[0])
    table = BodyDefTable("m", [188], [0], [0, 1000], np.array([[0, 0, 0], [0, 0, 0.03]]))
    follow_seams(table, source)
    assert list(table.vertex_ids) == [0, 3]
    assert np.array_equal(table.displacements[:, 1], table.displacements[:, 0])


def test_the_default_mapping_follows_the_longest_sides_of_the_box() -> None:
    points = np.array([[0.0, 0, 0], [0, 2, 0], [0, 2, 1], [0, 0, 1]])  # y longest, then z
    uv = default_texture_coordinates(points)
    assert np.allclose(uv, [[0, 0], [1, 0], [1, 0.5], [0, 0.5]])


def test_polygons_fan_from_their_first_index() -> None:
    assert fan_triangles([0, 1, 2, 3, -1, 4, 5, 6]).tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6]]


# ---------------------------------------------------------------- the example scene


def test_the_chest_box_splits_at_its_seams_and_its_table_follows(example: Presentation) -> None:
    assert example.body is not None
    chest = example.body.segments[0].mesh
    assert chest.texture is not None and chest.texture.url == "textured_chest.png"
    assert chest.texture.image is not None and chest.texture.image.shape == (128, 128, 4)
    # one vertex per (corner, texture coordinate) pair the sides use: 8 corners become more
    pairs = {(corner, k) for side in SIDES for k, corner in enumerate(side)}
    assert chest.uv is not None and len(chest.points) == len(pairs) > 8
    table = example.body.tables[0]
    front = np.nonzero(np.isclose(chest.points[:, 2], chest.points[:, 2].max()))[0]
    assert len(front) > 4 and sorted(table.vertex_ids) == list(front)  # every copy moves
    # each side holds the whole image
    for side in range(6):
        used = np.unique(chest.triangles[[2 * side, 2 * side + 1]])  # a quad fans to two
        assert sorted(map(tuple, chest.uv[used])) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_the_calibrated_face_takes_the_fdp_texture_coordinates(example: Presentation) -> None:
    assert example.face is not None
    skin = example.face.mesh("Skin")
    assert skin.texture is not None and skin.texture.url == "textured_face.png"
    assert skin.uv is not None
    # the interpolant passes through every feature point's (s, t): orthographic, so x, y -> s, t
    points = np.array([example.face.feature_points[n] for n in FEATURE_POINTS])
    low, high = skin.points.min(axis=0), skin.points.max(axis=0)
    expected = (points[:, :2] - low[:2]) / (high[:2] - low[:2])
    on_skin = np.linalg.norm(points[:, None] - skin.points[None], axis=2).argmin(axis=1)
    near = np.linalg.norm(points - skin.points[on_skin], axis=1) < 1e-6
    assert near.sum() > 40
    assert np.allclose(skin.uv[on_skin[near]], expected[near], atol=1e-6)
    assert np.all(skin.uv > -0.05) and np.all(skin.uv < 1.05)


def _colour_mask(image: np.ndarray, channel: int) -> np.ndarray:
    """Pixels where one channel clearly dominates the other two (painted texels)."""
    rgb = image.astype(int)
    others = [c for c in range(3) if c != channel]
    return (rgb[..., channel] > 90) & np.all(
        rgb[..., channel, None] > rgb[..., others] + 100, axis=-1
    )


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([rows.mean(), cols.mean()])


def test_the_face_shows_its_texture_and_the_texture_moves_with_the_jaw(
    example: Presentation,
) -> None:
    player = Player(example, size=(320, 320), camera="face")
    try:
        rest, open_jaw = player.frame(0.5), player.frame(1.5)
    finally:
        player.renderer.release()
    red, green, blue = (_colour_mask(rest, c) for c in range(3))
    assert red.sum() > 50 and blue.sum() > 50 and green.sum() > 30
    # the left cheek's red (the face's left: the viewer's right), the right cheek's blue
    assert _centroid(red)[1] > 160 > _centroid(blue)[1]
    assert _centroid(green)[0] > _centroid(red)[0]  # the chin's green below the cheeks
    # open_jaw (FAP 3, at 1 s) carries the chin's paint down, the cheeks' stay nearly put
    moved = _centroid(_colour_mask(open_jaw, 1)) - _centroid(green)
    assert moved[0] > 3
    assert abs(_centroid(_colour_mask(open_jaw, 0))[0] - _centroid(red)[0]) < moved[0] / 2


def test_the_chest_shows_its_check(example: Presentation) -> None:
    player = Player(example, size=(240, 320), camera="full")
    try:
        image = player.frame(0.0)
    finally:
        player.renderer.release()
    yellow = (image[..., 0] > 150) & (image[..., 1] > 130) & (image[..., 2] < 90)
    blue = _colour_mask(image, 2)
    assert yellow.sum() > 200 and blue.sum() > 200
    rows = np.nonzero(yellow.any(axis=1))[0]
    # a 4 x 4 check: going down one column the colour changes several times
    column = int(np.median(np.nonzero(yellow)[1]))
    runs = np.count_nonzero(np.diff(yellow[rows.min() : rows.max(), column].astype(int)))
    assert runs >= 2


# ---------------------------------------------------------------- bad images


def test_a_missing_image_is_a_note_and_the_mesh_keeps_its_colours(tmp_path: Path) -> None:
    scene = copy_example(tmp_path)
    (tmp_path / "textured_chest.png").unlink()
    presentation = load_parts(scene=scene)
    notes = " ".join(presentation.notes)
    assert "the texture textured_chest.png is not there" in notes
    assert "drawn without its texture" in notes
    assert presentation.body is not None
    chest = presentation.body.segments[0].mesh
    assert chest.texture is not None and chest.texture.image is None
    player = Player(presentation, size=(160, 160), camera="full")
    try:
        image = player.frame(0.0)
    finally:
        player.renderer.release()
    assert not ((image[..., 0] > 150) & (image[..., 1] > 130) & (image[..., 2] < 90)).any()


def test_an_undecodable_image_is_a_note(tmp_path: Path) -> None:
    scene = copy_example(tmp_path)
    (tmp_path / "textured_face.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    presentation = load_parts(scene=scene)
    assert any("the texture textured_face.png cannot be decoded" in n for n in presentation.notes)


def test_an_image_is_read_relative_to_the_scene_not_the_working_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "a").mkdir()
    scene = copy_example(tmp_path / "a")
    monkeypatch.chdir(tmp_path)
    presentation = load_parts(scene=scene)
    assert presentation.face is not None
    assert presentation.face.mesh("Skin").texture.image is not None  # type: ignore[union-attr]


def test_remote_and_oversized_images_are_refused(tmp_path: Path) -> None:
    with pytest.raises(Mp4fbaError, match="not a file next to the scene"):
        read_image("http://example.org/face.png", tmp_path)
    from PIL import Image

    Image.new("RGB", (9000, 1)).save(tmp_path / "wide.png")
    with pytest.raises(Mp4fbaError, match=r"9000x1 pixels, outside 1\.\.8192"):
        read_image("wide.png", tmp_path)


# ---------------------------------------------------------------- writing and BIFS


def test_a_textured_model_writes_and_reads_back(example: Presentation) -> None:
    assert example.body is not None
    again = read_xmt(write_xmt(avatar_document(None, example.body)), "again.xmt")
    presentation = Presentation()
    models_from_scene(
        first_root(again, "again.xmt"),
        presentation,
        want_face=False,
        want_body=False,
        base=EXAMPLES,
    )
    assert presentation.body is not None
    before, after = example.body.segments[0].mesh, presentation.body.segments[0].mesh
    assert after.uv is not None and before.uv is not None
    assert np.allclose(after.uv[after.triangles], before.uv[before.triangles], atol=1e-5)
    assert after.texture is not None and after.texture.image is not None


def test_the_textured_scene_round_trips_through_bifs() -> None:
    doc = read_xmt(EXAMPLE.read_bytes(), str(EXAMPLE))
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    original, decoded = Presentation(), Presentation()
    models_from_scene(
        first_root(doc, "a"), original, want_face=False, want_body=False, base=EXAMPLES
    )
    models_from_scene(
        first_root(back, "b"), decoded, want_face=False, want_body=False, base=EXAMPLES
    )
    assert original.body is not None and decoded.body is not None
    a, b = original.body.segments[0].mesh, decoded.body.segments[0].mesh
    assert b.texture is not None and b.texture.url == "textured_chest.png"
    assert b.uv is not None and a.uv is not None
    assert np.allclose(a.uv, b.uv, atol=1e-3) and np.array_equal(a.triangles, b.triangles)
    assert original.face is not None and decoded.face is not None
    skin_a, skin_b = original.face.mesh("Skin"), decoded.face.mesh("Skin")
    assert skin_b.texture is not None and skin_b.uv is not None and skin_a.uv is not None
    assert np.allclose(skin_a.uv, skin_b.uv, atol=1e-3)


def test_a_face_mesh_of_its_own_keeps_its_texture_on_through_its_face_def_tables() -> None:
    from mp4fba.compositor.avatar import default_face
    from mp4fba.compositor.face import FaceDeformer
    from mp4fba.compositor.scene import face_model_from_node, find_nodes

    document = avatar_document(default_face(), None)
    root = document.access_units[1].commands[0].root  # type: ignore[attr-defined]
    skin = next(n for n in find_nodes(root, "Shape") if n.def_name == "Skin")
    geometry = skin.get("geometry")
    coord_index = list(geometry.get("coordIndex"))
    faces = coord_index.count(-1)
    # the left half of the faces take texture coordinate 0 at every corner, the rest 1:
    # every vertex on the border between them is a seam
    tex_index, face = [], 0
    for index in coord_index:
        tex_index.append(-1 if index < 0 else int(face >= faces // 2))
        face += index < 0
    geometry.fields["texCoord"] = make_node("TextureCoordinate", point=[(0.1, 0.2), (0.7, 0.9)])
    geometry.fields["texCoordIndex"] = tex_index
    skin.get("appearance").fields["texture"] = make_node("ImageTexture", url=["skin.png"])
    again = read_xmt(write_xmt(document), "face.xmt")
    face_node = find_nodes(first_root(again, "face.xmt"), "Face")[0]
    model, _ = face_model_from_node(face_node)
    assert model is not None
    mesh = model.mesh("Skin")
    source, _, _ = split_seams(
        len(default_face().mesh("Skin").points),
        fan_triangles(coord_index),
        fan_triangles(tex_index),
    )
    assert len(mesh.points) == len(source) > len(default_face().mesh("Skin").points)
    assert mesh.uv is not None and set(map(tuple, mesh.uv.round(6))) <= {(0.1, 0.2), (0.7, 0.9)}
    faps = np.zeros(68)
    faps[2], faps[4] = 600, 200  # open_jaw, a lip
    moved = FaceDeformer(model).deform(faps).points["Skin"]
    assert np.abs(moved - mesh.points).max() > 0.005
    assert np.array_equal(moved, moved[source])  # every copy where its point goes


def test_a_jpeg_texture_reads_as_rgba(tmp_path: Path) -> None:
    from PIL import Image

    pixels = np.zeros((8, 16, 3), np.uint8)
    pixels[:, 8:] = (200, 30, 30)
    Image.fromarray(pixels).save(tmp_path / "half.jpg", quality=95)
    image = read_image("half.jpg", tmp_path)
    assert image.shape == (8, 16, 4) and np.all(image[..., 3] == 255)
    assert np.abs(image[:, 12, :3].astype(int) - (200, 30, 30)).max() < 12
    assert image[:, 2, :3].max() < 12


@given(
    st.lists(st.integers(-1, 7), max_size=40),
    st.lists(st.integers(-1, 9), max_size=40),
    st.integers(0, 6),
)
def test_any_texture_indices_give_a_textured_mesh_or_one_sentence(
    coord_index: list[int], tex_index: list[int], tex_count: int
) -> None:
    from mp4fba.compositor.model import Mesh
    from mp4fba.compositor.texture import textured_mesh

    points = np.arange(24, dtype=float).reshape(8, 3)
    triangles = fan_triangles(coord_index)
    mesh = Mesh("m", points, triangles, np.ones((8, 3)))
    geometry = make_node(
        "IndexedFaceSet",
        coordIndex=coord_index,
        texCoordIndex=tex_index,
        texCoord=make_node(
            "TextureCoordinate", point=[(k / 8, 1 - k / 8) for k in range(tex_count)]
        ),
    )
    appearance = make_node("Appearance", texture=make_node("ImageTexture", url=["a.png"]))
    try:
        textured, split = textured_mesh(mesh, geometry, appearance)
    except Mp4fbaError as error:
        assert error.message.startswith("mesh m: texCoordIndex")
        return
    assert textured.uv is not None and len(textured.uv) == len(textured.points)
    source = split if split is not None else np.arange(len(points))
    assert np.array_equal(textured.points, points[source])
    assert np.array_equal(source[textured.triangles], triangles)
