"""Generate examples/body_def_tables.xmt: a small body whose BDP has BodyDefTables.

Run ``python examples/make_body_def_tables.py`` (or with ``-o PATH``) to rebuild it. Three box
segments sit on H-Anim joints (chest on vl1, upper arm on l_shoulder, forearm on l_elbow). Two
BodyDefTables deform them: extension BAP 188 (0 to 1000) pushes the chest's front 3 cm out, as
a breath; l_elbow_flexion (BAP 38) bulges the upper arm's front by 1.5 cm at 80000 and 2 cm at
160000, piecewise linear in between. The scene's own BAP commands breathe in at 1 s and bend
the elbow at 2 s: ``mp4fba render examples/body_def_tables.xmt out.mp4`` shows it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from lxml import etree

from bifs.xmt import write_xmt
from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.avatar_proportions import SHIRT, SKIN
from mp4fba.compositor.model import BodyDefTable, BodyModel, Segment
from mp4fba.compositor.scene_document import avatar_document
from mp4fba.compositor.shapes import orient_outward, solid_mesh

COMMANDS = (  # (time in s, BAP field, value): the scene animates itself
    (1.0, "extensionBap188", 1000),
    (2.0, "l_elbow_flexion", 80000),
    (3.0, "l_elbow_flexion", 160000),
    (3.0, "extensionBap188", 0),
)


def box(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box: 8 corners (bit 0 picks x, bit 1 y, bit 2 z) and 12 triangles."""
    corners = np.array(
        [[(low, high)[(i >> axis) & 1][axis] for axis in range(3)] for i in range(8)]
    )
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    triangles = [(a, b, c) for a, b, c, _ in quads] + [(a, c, d) for a, _, c, d in quads]
    return corners, orient_outward(corners, np.array(triangles), (low + high) / 2)


def body() -> BodyModel:
    """The three segments and their two BodyDefTables."""
    c = {joint.name: joint.center for joint in SKELETON.joints}
    chest = box(np.array([-0.15, 1.05, -0.12]), np.array([0.15, 1.45, 0.06]))
    upper = box(c["l_shoulder"] + [-0.04, -0.27, -0.04], c["l_shoulder"] + [0.04, 0.0, 0.04])
    fore = box(c["l_elbow"] + [-0.035, -0.27, -0.035], c["l_elbow"] + [0.035, 0.0, 0.035])
    segments = [
        Segment("vl1", solid_mesh("Chest", *chest, SHIRT, "vl1")),
        Segment("l_shoulder", solid_mesh("lUpperArm", *upper, SHIRT, "l_shoulder")),
        Segment("l_elbow", solid_mesh("lForearm", *fore, SKIN, "l_elbow")),
    ]
    front = [4, 5, 6, 7]  # the corners with the larger z
    out = np.array([0.0, 0.0, 1.0])
    tables = [
        BodyDefTable(
            "Chest",
            np.array([188]),
            np.array(front),
            np.array([0, 1000]),
            np.stack([np.zeros((4, 3)), np.tile(0.03 * out, (4, 1))]),
        ),
        BodyDefTable(
            "lUpperArm",
            np.array([38]),
            np.array(front),
            np.array([0, 80000, 160000]),
            np.stack([np.zeros((4, 3)), np.tile(0.015 * out, (4, 1)), np.tile(0.02 * out, (4, 1))]),
        ),
    ]
    return BodyModel(segments, {}, tables)


def scene_text() -> bytes:
    """The XMT-A document: the body scene, then the BAP commands at their times."""
    text = write_xmt(avatar_document(None, body()))
    root = etree.fromstring(text.encode() if isinstance(text, str) else text)
    namespace = root.nsmap[None]
    timeline = root.find(f"{{{namespace}}}Body")
    assert timeline is not None
    for time in sorted({t for t, _, _ in COMMANDS}):
        par = etree.SubElement(timeline, f"{{{namespace}}}par", begin=f"{time:g}")
        for _, field, value in (c for c in COMMANDS if c[0] == time):
            etree.SubElement(
                par, f"{{{namespace}}}Replace", atNode="BAP", atField=field, value=str(value)
            )
    etree.indent(root, space="  ")
    return bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "-o", "--output", type=Path, default=Path(__file__).with_name("body_def_tables.xmt")
    )
    args = parser.parse_args()
    args.output.write_bytes(scene_text())
    print(args.output)


if __name__ == "__main__":
    main()
