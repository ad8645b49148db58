"""The default avatar's scene as BIFS: bytes of its one access unit and the time to code it.

Run: .venv/bin/python benchmarks/avatar_bench.py
Issue 10 item 6: the avatar (face with FDP and FaceDefTables, body with BDP) downloads in at most
1 MB; before its QuantizationParameter and quads it was one AU of 2,558,469 bytes.
"""

from __future__ import annotations

import time

from bifs.codec import encode_scene
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.scene_document import avatar_document
from mp4fba.compositor.scene_nodes import COLOR_BITS, POSITION_BITS


def main() -> None:
    """Print the avatar scene's size and coding time."""
    face, body = default_face(), default_body()
    points = sum(len(m.points) for m in face.meshes) + sum(
        len(s.mesh.points) for s in body.segments
    )
    vectors = sum(
        m.displacements.shape[0] * m.displacements.shape[1]
        for table in face.tables.values()
        for m in table.meshes
    )
    start = time.perf_counter()
    coded = encode_scene(avatar_document(face, body))
    seconds = time.perf_counter() - start
    size = sum(len(data) for _time, data in coded.access_units)
    print(f"avatar: {points} points, {vectors} FaceDefMesh displacement vectors")
    print(
        f"BIFS: {len(coded.access_units)} AU, {size} bytes ({size / 1e6:.3f} MB), "
        f"positions {POSITION_BITS} bits, colours {COLOR_BITS} bits, coded in {seconds:.1f} s"
    )


if __name__ == "__main__":
    main()
