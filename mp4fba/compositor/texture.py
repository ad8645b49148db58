"""Textures on faces and bodies: ImageTexture and TextureCoordinate in, texels on the screen.

From the scene: a Shape's ``appearance.texture`` ImageTexture (url, repeatS, repeatT) and its
IndexedFaceSet's ``texCoord``/``texCoordIndex`` (VRML97 rules: texCoordIndex laid out like
coordIndex; empty, coordIndex indexes texCoord; no texCoord at all, the default box mapping).
The compositor keeps one texture coordinate per vertex, so a vertex that texCoordIndex gives
several coordinates (a seam) is split into copies, and the FaceDefMeshes and BodyDefTables that
move it move its copies the same way (``follow_seams``): the texture stays on the moving skin.

An FDP that sends only feature points, their texture coordinates (``textureCoord``) and an
image (an ImageTexture in its faceSceneGraph) textures the terminal's calibrated face: texture
coordinates are interpolated from the feature points' over the skin (``map_fdp_texture``).

Images are PNG or JPEG (anything Pillow reads), found relative to the scene file. One that is
missing or cannot be decoded is a note, and that mesh is drawn with its colours
(docs/decisions.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bifs.nodes import Node, Use, make_node
from mp4fba.compositor.model import BodyDefTable, FaceDefMesh, FaceModel, Mesh, Texture
from mp4fba.errors import Mp4fbaError

MAX_TEXTURE_SIDE = 8192  # pixels; checked from the image header before decoding


# ---------------------------------------------------------------- scene nodes -> texture


def fan_triangles(indices: Iterable[int]) -> np.ndarray:
    """Triangles (T, 3) of the -1-separated polygons of an index list, each fanned from its
    first index (a b c d -> a b c, a c d)."""
    triangles: list[tuple[int, int, int]] = []
    polygon: list[int] = []
    for index in [*indices, -1]:
        if index < 0:
            triangles += [
                (polygon[0], polygon[k], polygon[k + 1]) for k in range(1, len(polygon) - 1)
            ]
            polygon = []
        else:
            polygon.append(int(index))
    return np.array(triangles, np.int64).reshape(-1, 3)


def texture_of(appearance: Any) -> Texture | None:
    """The ImageTexture of an Appearance node (None without one)."""
    appearance = _node(appearance, {})
    texture = _node(appearance.get("texture"), {}) if appearance is not None else None
    if texture is None or texture.name != "ImageTexture":
        return None
    urls = list(texture.get("url"))
    url = urls[0] if urls else ""
    if isinstance(url, int):
        url = f"od://{url}"
    return Texture(str(url), bool(texture.get("repeatS")), bool(texture.get("repeatT")))


def default_texture_coordinates(points: np.ndarray) -> np.ndarray:
    """VRML97's default IndexedFaceSet mapping: s along the bounding box's longest side from 0
    to 1, t along the second longest from 0 to its length / the longest."""
    if not len(points):
        return np.zeros((0, 2))
    low, size = points.min(axis=0), np.ptp(points, axis=0)
    order = np.argsort(-size, kind="stable")
    longest = max(float(size[order[0]]), 1e-12)
    return np.stack(
        [
            (points[:, order[0]] - low[order[0]]) / longest,
            (points[:, order[1]] - low[order[1]]) / longest,
        ],
        axis=1,
    )


def split_seams(
    n_points: int, corners: np.ndarray, tex_corners: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One vertex per (point, texture coordinate) pair the triangle corners use.

    Returns (source, tex, triangles): vertex j copies point source[j] and takes texture
    coordinate tex[j]; points keep their own index for the first pair they appear in (tex -1
    for a point no triangle uses), further pairs are appended in order of first use."""
    source = list(range(n_points))
    tex = [-1] * n_points
    vertex_of: dict[tuple[int, int], int] = {}
    triangles = np.empty_like(corners)
    for (t, c), point in np.ndenumerate(corners):
        pair = (int(point), int(tex_corners[t, c]))
        vertex = vertex_of.get(pair)
        if vertex is None:
            if tex[pair[0]] < 0:
                vertex, tex[pair[0]] = pair[0], pair[1]
            else:
                vertex = len(source)
                source.append(pair[0])
                tex.append(pair[1])
            vertex_of[pair] = vertex
        triangles[t, c] = vertex
    return np.array(source, np.int64), np.array(tex, np.int64), triangles


def textured_mesh(mesh: Mesh, geometry: Any, appearance: Any) -> tuple[Mesh, np.ndarray | None]:
    """The mesh with its texture coordinates and ImageTexture, if its Shape has a texture;
    and the point each of its vertices copies when seams were split (None if none were)."""
    texture = texture_of(appearance)
    if texture is None:
        return mesh, None
    corners = fan_triangles(geometry.get("coordIndex"))
    tex_node = _node(geometry.get("texCoord"), {})
    tex_points = np.array(
        tex_node.get("point") if tex_node is not None else [], np.float64
    ).reshape(-1, 2)
    if not len(tex_points):
        uv = default_texture_coordinates(mesh.points)
        return _with_texture(mesh, mesh.points, mesh.triangles, mesh.colors, uv, texture), None
    tex_index = list(geometry.get("texCoordIndex"))
    tex_corners = fan_triangles(tex_index) if tex_index else corners
    if tex_corners.shape != corners.shape:
        raise Mp4fbaError(
            f"mesh {mesh.name}: texCoordIndex gives {len(tex_corners)} triangles where "
            f"coordIndex gives {len(corners)}; it must have the same faces"
        )
    if len(tex_corners) and (tex_corners.max() >= len(tex_points)):
        raise Mp4fbaError(
            f"mesh {mesh.name}: texCoordIndex names texture coordinate {tex_corners.max()} "
            f"of {len(tex_points)}"
        )
    source, tex, triangles = split_seams(len(mesh.points), corners, tex_corners)
    uv = np.where((tex >= 0)[:, None], tex_points[np.maximum(tex, 0)], 0.0)
    split = source if len(source) > len(mesh.points) else None
    textured = _with_texture(mesh, mesh.points[source], triangles, mesh.colors[source], uv, texture)
    return textured, split


def _with_texture(
    mesh: Mesh,
    points: np.ndarray,
    triangles: np.ndarray,
    colors: np.ndarray,
    uv: np.ndarray,
    texture: Texture,
) -> Mesh:
    return Mesh(mesh.name, points, triangles, colors, mesh.parent, uv, texture)


def _copies(source: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For vertex indices of the unsplit mesh: the split copies of them (appended vertices)
    and, for each, the position in `indices` it copies."""
    extra = np.nonzero(source != np.arange(len(source)))[0]
    position = {int(v): k for k, v in enumerate(indices)}
    rows = [(int(j), position[int(source[j])]) for j in extra if int(source[j]) in position]
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    vertices, copied = np.array(rows, np.int64).T
    return vertices, copied


def follow_seams(table: FaceDefMesh | BodyDefTable, source: np.ndarray) -> None:
    """Make a FaceDefMesh or BodyDefTable of a seam-split mesh move every copy of the vertices
    it names as it moves the vertex itself."""
    if isinstance(table, FaceDefMesh):
        vertices, rows = _copies(source, table.coord_index)
        table.coord_index = np.concatenate([table.coord_index, vertices])
        table.displacements = np.concatenate([table.displacements, table.displacements[rows]])
    else:
        vertices, rows = _copies(source, table.vertex_ids)
        table.vertex_ids = np.concatenate([table.vertex_ids, vertices])
        table.displacements = np.concatenate(
            [table.displacements, table.displacements[:, rows]], axis=1
        )


def texture_coordinate_fields(mesh: Mesh) -> dict[str, Any]:
    """The IndexedFaceSet fields that write a textured mesh's coordinates (one per point, so
    coordIndex indexes them and no texCoordIndex is needed)."""
    if mesh.texture is None or mesh.uv is None:
        return {}
    rounded = np.round(mesh.uv, 5).astype(np.float32)
    return {
        "texCoord": make_node("TextureCoordinate", point=[(float(s), float(t)) for s, t in rounded])
    }


def texture_fields(mesh: Mesh) -> dict[str, Any]:
    """The Appearance field that writes a textured mesh's ImageTexture."""
    if mesh.texture is None:
        return {}
    texture = mesh.texture
    return {
        "texture": make_node(
            "ImageTexture", url=[texture.url], repeatS=texture.repeat_s, repeatT=texture.repeat_t
        )
    }


# ---------------------------------------------------------------- FDP textureCoord


def skin_mesh(face: FaceModel) -> Mesh:
    """The face mesh that holds the most feature points (the skin a face texture covers)."""

    def held(mesh: Mesh) -> int:
        if not len(mesh.points):
            return 0
        points = np.array(list(face.feature_points.values())).reshape(-1, 3)
        distance = np.linalg.norm(points[:, None] - mesh.points[None], axis=2).min(axis=1)
        return int(np.sum(distance < 1e-4))

    return max(face.meshes, key=held)


def map_fdp_texture(
    face: FaceModel, coordinates: dict[str, np.ndarray], texture: Texture, ortho: bool
) -> Mesh:
    """Texture the face's skin from the FDP's feature point texture coordinates.

    Each skin vertex gets the coordinates of a smooth interpolant (kernel r plus an affine
    part, as the calibration warp) through the feature points' (s, t); with useOrthoTexture
    the interpolant runs over the points' (x, y) only, as for an orthographic projection.
    Returns the textured skin mesh (it replaces the old one in `face.meshes`)."""
    from mp4fba.compositor.calibrate import FeaturePointWarp

    names = [n for n in coordinates if n in face.feature_points]
    source = np.array([face.feature_points[n] for n in names], np.float64).reshape(-1, 3)
    if ortho:
        source = source * np.array([1.0, 1.0, 0.0])
    # the warp sends each source point onto its target: (s, t, z), so x, y become s, t
    target = source.copy()
    target[:, :2] = np.array([coordinates[n] for n in names]).reshape(-1, 2)
    warp = FeaturePointWarp(source, target)
    skin = skin_mesh(face)
    points = skin.points * np.array([1.0, 1.0, 0.0]) if ortho else skin.points
    uv = warp(points)[:, :2]
    textured = Mesh(skin.name, skin.points, skin.triangles, skin.colors, skin.parent, uv, texture)
    face.meshes[face.meshes.index(skin)] = textured
    return textured


def _node(item: Any, defs: dict[str, Any]) -> Node | None:
    """A field's node, a USE resolved through its DEF (None for anything else)."""
    if isinstance(item, Use):
        item = item.node if item.node is not None else defs.get(item.name)
    return item if isinstance(item, Node) else None


def _first_image_texture(items: Iterable[Any], defs: dict[str, Any]) -> Texture | None:
    for item in items:
        node = _node(item, defs)
        if node is None:
            continue
        if node.name == "Shape":
            texture = texture_of(_node(node.get("appearance"), defs))
            if texture is not None:
                return texture
        elif node.name in ("Transform", "Group", "OrderedGroup"):
            texture = _first_image_texture(node.get("children"), defs)
            if texture is not None:
                return texture
    return None


def texture_calibrated_face(
    face: FaceModel,
    face_node: Any,
    defs: dict[str, Any],
    names: Sequence[str],
    notes: list[str],
) -> None:
    """Texture a calibrated face as its FDP says: textureCoord gives the feature points'
    texture coordinates (in the standard order, `names`), an ImageTexture in faceSceneGraph the
    image. Nothing happens when the FDP has no textureCoord."""
    fdp = _node(face_node.get("fdp"), defs)
    coords = _node(fdp.get("textureCoord"), defs) if fdp is not None else None
    if fdp is None or coords is None:
        return
    points = np.array(coords.get("point"), np.float64).reshape(-1, 2)
    texture = _first_image_texture(fdp.get("faceSceneGraph"), defs)
    if texture is None:
        notes.append(
            "the FDP has texture coordinates but no ImageTexture in its "
            "faceSceneGraph: the face is drawn without a texture"
        )
        return
    if len(points) < 4:
        notes.append(
            f"the FDP gives {len(points)} feature point texture coordinates, too few "
            "to texture the face (4 or more are needed)"
        )
        return
    if len(points) < len(names):
        notes.append(
            f"the FDP gives texture coordinates for {len(points)} of {len(names)} "
            "feature points: the texture follows those"
        )
    coordinates = dict(zip(names, points))
    map_fdp_texture(face, coordinates, texture, bool(fdp.get("useOrthoTexture")))


# ---------------------------------------------------------------- loading images


def load_textures(meshes: Iterable[Mesh], base: Path, notes: list[str]) -> None:
    """Read every mesh texture's image (relative to `base`, the scene's folder), once per url.
    An image that cannot be used is one note; its meshes keep their colours."""
    cache: dict[str, np.ndarray | None] = {}
    for mesh in meshes:
        texture = mesh.texture
        if texture is None or texture.image is not None:
            continue
        if texture.url not in cache:
            try:
                cache[texture.url] = read_image(texture.url, base)
            except Mp4fbaError as error:
                cache[texture.url] = None
                notes.append(f"{error.message}: drawn without its texture")
        texture.image = cache[texture.url]


def read_image(url: str, base: Path) -> np.ndarray:
    """The pixels of a texture image as (height, width, 4) uint8, top row first."""
    if not url:
        raise Mp4fbaError("an ImageTexture has no url")
    if "://" in url and not url.startswith("file://"):
        raise Mp4fbaError(f"the texture {url} is not a file next to the scene (not fetched)")
    path = Path(url.removeprefix("file://"))
    path = path if path.is_absolute() else base / path
    try:
        from PIL import Image, UnidentifiedImageError
    except ImportError as error:
        raise Mp4fbaError("textures need Pillow: pip install 'mp4fba[render]'") from error
    try:
        with Image.open(path) as image:
            width, height = image.size
            if not (1 <= width <= MAX_TEXTURE_SIDE and 1 <= height <= MAX_TEXTURE_SIDE):
                raise Mp4fbaError(
                    f"the texture {url} is {width}x{height} pixels, outside "
                    f"1..{MAX_TEXTURE_SIDE} a side"
                )
            pixels = np.asarray(image.convert("RGBA"), np.uint8)
    except FileNotFoundError:
        raise Mp4fbaError(f"the texture {url} is not there ({path})") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise Mp4fbaError(f"the texture {url} cannot be decoded as an image ({error})") from None
    return np.ascontiguousarray(pixels)


# ---------------------------------------------------------------- drawing


@dataclass
class DrawRange:
    """Triangles first .. first + count of the renderer's reordered list share one texture
    (None: untextured)."""

    first: int
    count: int
    texture: Texture | None


@dataclass
class Surface:
    """What the renderer needs for textures: a texture coordinate per drawn point, vertex
    colours with textured meshes white (the texture replaces their colour, VRML97), the
    triangle order that groups triangles by texture, and the groups."""

    uv: np.ndarray
    colors: np.ndarray
    order: np.ndarray
    ranges: list[DrawRange]


def surface(meshes: Sequence[Mesh], offsets: np.ndarray) -> Surface | None:
    """The Surface of a figure's meshes (None when no mesh has a usable texture)."""
    if not any(m.texture is not None and m.texture.image is not None for m in meshes):
        return None
    uv = np.zeros((int(offsets[-1]), 2), np.float32)
    colors = np.concatenate([m.colors for m in meshes]).astype(np.float32)
    keys: list[int] = []
    textures: list[Texture | None] = [None]
    for k, mesh in enumerate(meshes):
        texture = (
            mesh.texture if mesh.texture is not None and mesh.texture.image is not None else None
        )
        if texture is not None and mesh.uv is not None:
            uv[offsets[k] : offsets[k + 1]] = mesh.uv
            colors[offsets[k] : offsets[k + 1]] = 1.0
            if texture not in textures:
                textures.append(texture)
            keys += [textures.index(texture)] * len(mesh.triangles)
        else:
            keys += [0] * len(mesh.triangles)
    key = np.array(keys, np.int64)
    order = np.argsort(key, kind="stable")
    counts = np.bincount(key, minlength=len(textures))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ranges = [DrawRange(int(s), int(c), t) for s, c, t in zip(starts, counts, textures) if c]
    return Surface(uv, colors, order, ranges)


class GLTextures:
    """The renderer's textures: one GL texture per image (mipmapped, wrapped as repeatS/T
    say), bound in turn for the triangle groups of a Surface; without one, a single draw."""

    def __init__(self, ctx: Any, program: Any, surface: Surface | None) -> None:
        self.ctx, self.program, self.surface = ctx, program, surface
        self._textured = program.get("textured", None)
        self._uv = None
        self._gl: dict[int, Any] = {}
        if surface is None:
            return
        self._uv = ctx.buffer(np.ascontiguousarray(surface.uv, np.float32).tobytes())
        for draw in surface.ranges:
            if draw.texture is not None and id(draw.texture) not in self._gl:
                self._gl[id(draw.texture)] = self._upload(draw.texture)

    def _upload(self, texture: Texture) -> Any:
        import moderngl

        assert texture.image is not None
        image = np.ascontiguousarray(texture.image[::-1])  # GL's rows start at t = 0, the bottom
        gl = self.ctx.texture((image.shape[1], image.shape[0]), 4, image.tobytes())
        gl.build_mipmaps()
        gl.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        gl.repeat_x, gl.repeat_y = texture.repeat_s, texture.repeat_t
        return gl

    def content(self) -> list[tuple[Any, str, str]]:
        """The vertex array's texture coordinate buffer (none without textures)."""
        return [] if self._uv is None else [(self._uv, "2f", "in_uv")]

    def draw(self, vao: Any, n_triangles: int) -> None:
        """Draw every triangle, each group with its texture."""
        import moderngl

        if self.surface is None:
            if self._textured is not None:
                self._textured.value = False
            vao.render(moderngl.TRIANGLES)
            return
        for draw in self.surface.ranges:
            gl = self._gl.get(id(draw.texture)) if draw.texture is not None else None
            if self._textured is not None:
                self._textured.value = gl is not None
            if gl is not None:
                gl.use(0)
            vao.render(moderngl.TRIANGLES, vertices=3 * draw.count, first=3 * draw.first)
