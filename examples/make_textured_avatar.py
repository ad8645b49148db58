"""Generate examples/textured_avatar.xmt and its two texture images (face paint, body check).

Run ``python examples/make_textured_avatar.py`` (or with ``-o FOLDER``) to rebuild them. The
Face's FDP sends only feature points, their texture coordinates (``textureCoord``, an
orthographic projection of the points: ``useOrthoTexture TRUE``) and an image, so the terminal
textures its own calibrated face: a skin tone with hair on top, lips, a red patch on the left cheek,
a blue one on the right, a green one on the chin. The Body is one chest box (on vl1) with an
ImageTexture and texCoordIndex giving each box side the whole image (so every corner is a
texture seam), breathing out by extension BAP 188 through a BodyDefTable. The scene animates
itself: the jaw opens at 1 s (FAP 3), the chest breathes at 2 s; ``mp4fba render
examples/textured_avatar.xmt out.mp4`` shows it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from lxml import etree
from PIL import Image

from bifs.nodes import Node, make_node
from bifs.xmt import write_xmt
from mp4fba.compositor.avatar import SHIRT, default_face
from mp4fba.compositor.model import BodyDefTable, BodyModel, Mesh, Segment
from mp4fba.compositor.scene import FEATURE_POINTS
from mp4fba.compositor.scene_document import avatar_document

FACE_IMAGE, BODY_IMAGE = "textured_face.png", "textured_chest.png"
SIZE = 128  # pixels a side
HAIR, SKIN, LIPS = (0.30, 0.18, 0.10), (0.86, 0.67, 0.55), (0.70, 0.33, 0.33)
PAINT = {"5.1": (0.90, 0.10, 0.10), "5.2": (0.10, 0.25, 0.90)}  # left, right cheek
CHIN, CHIN_COLOUR = "2.10", (0.10, 0.75, 0.20)
COMMANDS = (  # (time in s, node, field, value)
    (1.0, "FAP", "open_jaw", 600),
    (2.0, "BAP", "extensionBap188", 1000),
)


def ortho_coordinates(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(s, t) of points seen from the front: x, y scaled from the box low..high to 0..1."""
    return (points[:, :2] - low[:2]) / (high[:2] - low[:2])


def face_layout() -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """The default face's feature points and the front box the face texture spans."""
    face = default_face()
    skin = face.mesh("Skin").points
    return face.feature_points, skin.min(axis=0), skin.max(axis=0)


def face_image() -> np.ndarray:
    """The face texture (SIZE x SIZE RGB, top row first)."""
    points, low, high = face_layout()
    s, t = np.meshgrid((np.arange(SIZE) + 0.5) / SIZE, 1 - (np.arange(SIZE) + 0.5) / SIZE)
    hairline = ortho_coordinates(points["11.1"][None], low, high)[0, 1]
    image = np.where((t > hairline)[..., None], HAIR, SKIN)
    lips = np.array([ortho_coordinates(points[f"8.{k}"][None], low, high)[0] for k in range(1, 9)])
    around = np.arctan2(*(lips - lips.mean(axis=0)).T[::-1])
    inside = _inside_polygon(s, t, lips[np.argsort(around)])
    image[inside] = LIPS
    for name, colour in [*PAINT.items(), (CHIN, CHIN_COLOUR)]:
        centre = ortho_coordinates(points[name][None], low, high)[0]
        inside = np.hypot(s - centre[0], t - centre[1]) < 0.07
        image[inside] = colour
    return np.asarray(np.round(image * 255), np.uint8)


def _inside_polygon(s: np.ndarray, t: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Which (s, t) samples lie inside a polygon (even-odd rule)."""
    inside = np.zeros(s.shape, bool)
    for (s0, t0), (s1, t1) in zip(corners, np.roll(corners, -1, axis=0)):
        crosses = (t0 > t) != (t1 > t)
        at = s0 + (t - t0) * (s1 - s0) / np.where(t1 != t0, t1 - t0, 1.0)
        inside ^= crosses & (s < at)
    return inside


def chest_image() -> np.ndarray:
    """The chest texture: a 4 x 4 check of two shirt colours."""
    cells = np.arange(SIZE) * 4 // SIZE
    check = (cells[:, None] + cells[None, :]) % 2
    return np.asarray(np.where(check[..., None], (230, 200, 40), (40, 60, 160)), np.uint8)


CHEST_LOW, CHEST_HIGH = np.array([-0.16, 1.05, -0.12]), np.array([0.16, 1.42, 0.07])
# the box's sides as corner quads (corner i: bit 0 picks x, bit 1 y, bit 2 z), wound outward
SIDES = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def chest() -> BodyModel:
    """The chest box segment (8 corners) and its BodyDefTable: the 4 front corners move 3 cm
    forward as BAP 188 goes from 0 to 1000."""
    corners = np.array(
        [[(CHEST_LOW, CHEST_HIGH)[(i >> axis) & 1][axis] for axis in range(3)] for i in range(8)]
    )
    triangles = np.array([(a, b, c) for a, b, c, _ in SIDES] + [(a, c, d) for a, _, c, d in SIDES])
    mesh = Mesh("Chest", corners, triangles, np.tile(SHIRT, (8, 1)), "vl1")
    front = np.array([4, 5, 6, 7])
    table = BodyDefTable(
        "Chest",
        np.array([188]),
        front,
        np.array([0, 1000]),
        np.stack([np.zeros((4, 3)), np.tile([0.0, 0.0, 0.03], (4, 1))]),
    )
    return BodyModel([Segment("vl1", mesh)], {}, [table])


def texture_chest(body: Node) -> None:
    """Give the chest Shape its ImageTexture, each side the whole image (texCoordIndex)."""
    shape = next(n for n in _nodes(body) if n.name == "Shape")
    geometry = shape.get("geometry")
    geometry.fields["coordIndex"] = [i for side in SIDES for i in (*side, -1)]
    geometry.fields["texCoord"] = make_node(
        "TextureCoordinate", point=[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    )
    geometry.fields["texCoordIndex"] = [0, 1, 2, 3, -1] * len(SIDES)
    shape.get("appearance").fields["texture"] = make_node("ImageTexture", url=[BODY_IMAGE])


def _nodes(node: Node) -> list[Node]:
    found = [node]
    for value in node.fields.values():
        for child in value if isinstance(value, list) else [value]:
            if isinstance(child, Node):
                found += _nodes(child)
    return found


def textured_fdp() -> Node:
    """An FDP of feature points, their texture coordinates and the face image."""
    points, low, high = face_layout()
    ordered = np.array([points[name] for name in FEATURE_POINTS])
    coordinates = ortho_coordinates(ordered, low, high)
    texture = make_node("ImageTexture", url=[FACE_IMAGE], repeatS=False, repeatT=False)
    holder = make_node("Shape", appearance=make_node("Appearance", texture=texture))
    return make_node(
        "FDP",
        featurePointsCoord=make_node(
            "Coordinate", point=[tuple(float(v) for v in p) for p in ordered]
        ),
        textureCoord=make_node(
            "TextureCoordinate", point=[tuple(float(v) for v in c) for c in coordinates]
        ),
        faceSceneGraph=[holder],
        useOrthoTexture=True,
    )


def scene_text() -> bytes:
    """The XMT-A document: face and chest, then the FAP/BAP commands at their times."""
    document = avatar_document(default_face(), chest())
    root_node = document.access_units[1].commands[0].root  # type: ignore[attr-defined]
    face = next(n for n in root_node.get("children") if n.name == "Face")
    face.fields["fdp"] = textured_fdp()
    texture_chest(next(n for n in root_node.get("children") if n.name == "Body"))
    text = write_xmt(document)
    root = etree.fromstring(text.encode() if isinstance(text, str) else text)
    namespace = root.nsmap[None]
    timeline = root.find(f"{{{namespace}}}Body")
    assert timeline is not None
    for time in sorted({c[0] for c in COMMANDS}):
        par = etree.SubElement(timeline, f"{{{namespace}}}par", begin=f"{time:g}")
        for _, node, field, value in (c for c in COMMANDS if c[0] == time):
            etree.SubElement(
                par, f"{{{namespace}}}Replace", atNode=node, atField=field, value=str(value)
            )
    etree.indent(root, space="  ")
    return bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path(__file__).parent,
        help="the folder to write the scene and images to",
    )
    args = parser.parse_args()
    args.output.mkdir(parents=True, exist_ok=True)
    Image.fromarray(face_image()).save(args.output / FACE_IMAGE, optimize=True)
    Image.fromarray(chest_image()).save(args.output / BODY_IMAGE, optimize=True)
    (args.output / "textured_avatar.xmt").write_bytes(scene_text())
    print(args.output / "textured_avatar.xmt")


if __name__ == "__main__":
    main()
