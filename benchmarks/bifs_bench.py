"""BIFS benchmark: XMT-A parse, BIFS encode and decode of a face whose FDP holds a
10,000-vertex IndexedFaceSet. Prints MB/s (of XMT text for parsing, of BIFS bytes for coding)
and nodes/s.

    .venv/bin/python benchmarks/bifs_bench.py [--vertices 10000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import time

from bifs.codec import decode_scene, encode_scene, node_count
from bifs.xmt import read_xmt

HEADER = """<?xml version="1.0" encoding="UTF-8"?>
<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002">
 <Header><InitialObjectDescriptor objectDescriptorID="od1" binaryID="1"><Descr><esDescr>
  <ES_Descriptor ES_ID="es1" binaryID="1"><decConfigDescr>
   <DecoderConfigDescriptor objectTypeIndication="1" streamType="3"><decSpecificInfo>
    <BIFSConfig><commandStream pixelMetric="false"><size pixelWidth="640" pixelHeight="480"/>
    </commandStream></BIFSConfig></decSpecificInfo></DecoderConfigDescriptor>
  </decConfigDescr></ES_Descriptor></esDescr></Descr></InitialObjectDescriptor></Header>
"""


def face_scene(vertices: int) -> bytes:
    """An XMT-A face: FDP with feature points, a mesh of `vertices` points, FaceDefTables."""
    side = max(2, int(math.sqrt(vertices)))
    points = []
    for index in range(vertices):
        u, v = index % side, index // side
        points.append(f"{u / side:.5f} {v / side:.5f} {0.1 * math.sin(u * 0.3 + v * 0.2):.5f}")
    faces = []
    for v in range(vertices // side - 1):
        for u in range(side - 1):
            a = v * side + u
            faces.append(f"{a} {a + 1} {a + side} -1 {a + 1} {a + side + 1} {a + side} -1")
    tex = " ".join(f"{(i % side) / side:.4f} {(i // side) / side:.4f}" for i in range(vertices))
    borders = " ".join(str(i * 64) for i in range(8))
    indices = " ".join(str(i) for i in range(0, vertices, 97))
    displacements = " ".join("0 -0.01 0.002" for _ in range(0, vertices, 97))
    tables = "".join(
        f"""
       <FaceDefTables fapID="{fap}" highLevelSelect="1"><faceDefMesh>
        <FaceDefMesh intervalBorders="{borders}" coordIndex="{indices}"
         displacements="{displacements}"><faceSceneGraphNode><Shape USE="SKIN"/>
        </faceSceneGraphNode></FaceDefMesh></faceDefMesh></FaceDefTables>"""
        for fap in range(3, 19)
    )
    body = f"""<Body><par begin="0"><Replace><Scene><Group><children>
 <Face DEF="FACE"><fap><FAP DEF="FAPS" open_jaw="120"/></fap><fdp><FDP>
  <featurePointsCoord><Coordinate point="0 0 0 0.1 0.2 0.3 0.5 0.5 0.1"/></featurePointsCoord>
  <faceSceneGraph><Transform DEF="HEAD"><children><Shape DEF="SKIN">
   <appearance><Appearance><material><Material diffuseColor="0.9 0.7 0.6"/></material>
   </Appearance></appearance>
   <geometry><IndexedFaceSet coordIndex="{" ".join(faces)}" solid="false">
    <coord><Coordinate point="{", ".join(points)}"/></coord>
    <texCoord><TextureCoordinate point="{tex}"/></texCoord>
   </IndexedFaceSet></geometry></Shape></children></Transform></faceSceneGraph>
  <faceDefTables>{tables}</faceDefTables></FDP></fdp></Face>
</children></Group></Scene></Replace></par></Body></XMT-A>
"""
    return (HEADER + body).encode()


def best_of(repeat: int, work):  # type: ignore[no-untyped-def]
    """The fastest of `repeat` runs of `work()` and its last result."""
    best, result = math.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = work()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    """Run the three steps and print their rates."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--vertices", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    text = face_scene(args.vertices)
    parse_s, doc = best_of(args.repeat, lambda: read_xmt(text, "bench.xmt"))
    nodes = node_count(doc)
    encode_s, coded = best_of(args.repeat, lambda: encode_scene(doc))
    size = sum(len(data) for _, data in coded.access_units)
    decode_s, back = best_of(
        args.repeat,
        lambda: decode_scene(
            coded.config, coded.access_units, object_type_indication=coded.object_type_indication
        ),
    )
    assert node_count(back) == nodes
    mb = 1e6
    print(
        f"scene: {args.vertices} vertices, {nodes} nodes, XMT {len(text) / mb:.2f} MB, "
        f"BIFS {size / mb:.3f} MB"
    )
    print(
        f"XMT parse   {parse_s * 1e3:8.1f} ms  {len(text) / mb / parse_s:7.2f} MB/s (XMT)   "
        f"{nodes / parse_s:9.0f} nodes/s"
    )
    print(
        f"BIFS encode {encode_s * 1e3:8.1f} ms  {size / mb / encode_s:7.2f} MB/s (BIFS)  "
        f"{nodes / encode_s:9.0f} nodes/s"
    )
    print(
        f"BIFS decode {decode_s * 1e3:8.1f} ms  {size / mb / decode_s:7.2f} MB/s (BIFS)  "
        f"{nodes / decode_s:9.0f} nodes/s"
    )
    total = parse_s + encode_s + decode_s
    print(
        f"all three   {total * 1e3:8.1f} ms  {len(text) / mb / total:7.2f} MB/s (XMT in)  "
        f"{nodes / total:9.0f} nodes/s"
    )


if __name__ == "__main__":
    main()
