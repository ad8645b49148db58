"""XMT-A benchmark: read, write and check a face whose FDP mesh has N vertices.

    .venv/bin/python benchmarks/xmt_bench.py [--vertices 10000] [--repeat 3]

Prints MB/s of XMT text and nodes/s for the reader, the writer and `mp4fba check`
(schema + semantic rules).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

from bifs.check import check
from bifs.nodes import Use, make_node
from bifs.scene import AccessUnit, FieldReplace, SceneDocument, SceneReplace, assign_node_ids
from bifs.xmt import read_xmt, write_xmt


def face_document(vertices: int) -> SceneDocument:
    """Face with FAP, and an FDP whose face scene graph is one `vertices`-point mesh."""
    side = max(2, int(math.sqrt(vertices)))
    points = [
        (u / side, v / side, 0.1 * math.sin(u * 0.3 + v * 0.2))
        for v in range(vertices // side + 1)
        for u in range(side)
    ][:vertices]
    faces: list[int] = []
    for v in range(vertices // side - 1):
        for u in range(side - 1):
            a = v * side + u
            faces += [a, a + 1, a + side, -1, a + 1, a + side + 1, a + side, -1]
    mesh = make_node(
        "IndexedFaceSet",
        "MESH",
        coordIndex=faces,
        coord=make_node("Coordinate", "SKINPOINTS", point=points),
    )
    skin = make_node("Shape", "SKIN", geometry=mesh)
    tables = [
        make_node(
            "FaceDefTables",
            fapID=fap,
            faceDefMesh=[
                make_node(
                    "FaceDefMesh",
                    faceSceneGraphNode=Use("SKIN", node=skin, type_name="Shape"),
                    intervalBorders=[0, 512, 1024],
                    coordIndex=list(range(0, vertices, 97)),
                    displacements=[(0.0, -0.01, 0.002)] * (2 * len(range(0, vertices, 97))),
                )
            ],
        )
        for fap in range(3, 19)
    ]
    fdp = make_node(
        "FDP",
        faceSceneGraph=[skin],
        faceDefTables=tables,
        featurePointsCoord=make_node("Coordinate", point=points[:80]),
    )
    face = make_node("Face", "FACE", fap=make_node("FAP", "FAPS", open_jaw=10), fdp=fdp)
    root = make_node("Group", children=[face])
    doc = SceneDocument(
        None,
        [
            AccessUnit(0.0, [SceneReplace(root)]),
            AccessUnit(0.5, [FieldReplace("FAPS", "open_jaw", 300)]),
        ],
    )
    assign_node_ids(doc)
    return doc


def timed(work: Callable[[], object], repeat: int) -> float:
    """Best wall time of `repeat` runs, in seconds."""
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    """Run the benchmark and print one line per step."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    doc = face_document(args.vertices)
    data = write_xmt(doc)
    nodes = sum(1 for _ in doc.nodes())
    megabytes = len(data) / 1e6
    print(f"scene: {args.vertices} vertices, {nodes} nodes, XMT {megabytes:.2f} MB")
    assert check(data, "bench.xmt") == []
    for label, work in (
        ("XMT read", lambda: read_xmt(data)),
        ("XMT write", lambda: write_xmt(doc)),
        ("check", lambda: check(data, "bench.xmt")),
    ):
        seconds = timed(work, args.repeat)
        print(
            f"{label:10s} {seconds * 1e3:8.1f} ms {megabytes / seconds:8.2f} MB/s "
            f"{nodes / seconds:10.0f} nodes/s"
        )


if __name__ == "__main__":
    main()
