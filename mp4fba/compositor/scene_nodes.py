"""The avatar's models as BIFS nodes (written as XMT-A by ``bifs.xmt``).

Face: ``Face { fdp FDP { featurePointsCoord, faceSceneGraph [Transform Head {...}], faceDefTables
[...] } }``; faceSceneGraph comes before faceDefTables so every USE follows its DEF (14496-11
coding order). Feature points are listed group by group, point by point (2.1 ... 11.6). FaceDefMesh
displacements are vertex-major: for each coordIndex entry, one vector per interval.
Body: ``Body { bdp BDP { bodySceneGraph [Transform HumanoidRoot {...}] } }``, one Transform per
H-Anim joint (DEF = joint name, center = joint centre), each holding its segment's Shape.
The QuantizationParameter that codes them compactly comes from ``quantization_node``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bifs.nodes import Node, Use, make_node
from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.model import (
    BodyDefTable,
    BodyModel,
    FaceDefTable,
    FaceModel,
    Mesh,
    Segment,
    Transform,
)
from mp4fba.compositor.scene import FEATURE_POINTS, walk
from mp4fba.compositor.texture import texture_coordinate_fields, texture_fields
from mp4fba.errors import Mp4fbaError


def _f(value: float, digits: int = 5) -> float:
    return float(np.float32(round(float(value), digits)))


def _vec(values: np.ndarray, digits: int = 5) -> list[tuple[float, ...]]:
    rounded = np.round(np.asarray(values, np.float64), digits).astype(np.float32)
    return [tuple(float(v) for v in row) for row in rounded]


def _faces(triangles: np.ndarray) -> list[int]:
    """coordIndex of the triangles, pairs that share an edge joined into quads whose fan
    (a b c d -> a b c, a c d, as readers triangulate) gives the same two triangles, with the
    same winding: 5 indices instead of 8. Each quad or lone triangle comes where its first
    triangle was."""
    rows = [tuple(int(v) for v in t) for t in triangles]
    by_edge: dict[tuple[int, int], int] = {}
    for index, (a, b, c) in enumerate(rows):
        for edge in ((a, b), (b, c), (c, a)):
            by_edge.setdefault(edge, index)
    taken = [False] * len(rows)
    out: list[int] = []
    for index, row in enumerate(rows):
        if taken[index]:
            continue
        taken[index] = True
        face: tuple[int, ...] = row
        for turn in range(3):
            a, b, c = row[turn:] + row[:turn]
            other = by_edge.get((a, c))  # the neighbour across edge c-a, wound the same way
            if other is None or taken[other]:
                continue
            d = next(iter(set(rows[other]) - {a, c}), b)
            if d != b:
                taken[other] = True
                face = (a, b, c, d)
                break
        out += [*face, -1]
    return out


def _shape(mesh: Mesh, def_name: str | None = None) -> Node:
    geometry = make_node(
        "IndexedFaceSet",
        coord=make_node("Coordinate", point=_vec(mesh.points)),
        coordIndex=_faces(mesh.triangles),
        color=make_node("Color", color=_vec(mesh.colors, 3)),
        colorPerVertex=True,
        creaseAngle=_f(1.2),
        **texture_coordinate_fields(mesh),
    )
    appearance = make_node("Appearance", material=make_node("Material"), **texture_fields(mesh))
    return make_node("Shape", def_name or mesh.name, appearance=appearance, geometry=geometry)


def _transform_node(t: Transform, children: list[Node | Use]) -> Node:
    fields: dict[str, Any] = {"center": tuple(_f(v) for v in t.center), "children": children}
    if np.any(t.translation):
        fields["translation"] = tuple(_f(v) for v in t.translation)
    if t.rotation[3]:
        fields["rotation"] = tuple(_f(v) for v in t.rotation)
    return make_node("Transform", t.name, **fields)


def _face_scene_graph(model: FaceModel) -> list[Node]:
    def children_of(parent: str) -> list[Node | Use]:
        items: list[Node | Use] = [_shape(m) for m in model.meshes if m.parent == parent]
        items += [
            _transform_node(t, children_of(t.name)) for t in model.transforms if t.parent == parent
        ]
        return items

    return [item for item in children_of("") if isinstance(item, Node)]


def _table_node(table: FaceDefTable, shapes: dict[str, Node], transforms: dict[str, Node]) -> Node:
    meshes = [
        make_node(
            "FaceDefMesh",
            faceSceneGraphNode=Use(fdm.mesh, node=shapes[fdm.mesh], type_name="Shape"),
            intervalBorders=[int(b) for b in fdm.interval_borders],
            coordIndex=[int(i) for i in fdm.coord_index],
            displacements=_vec(fdm.displacements.reshape(-1, 3), 4),
        )
        for fdm in table.meshes
    ]
    moves = []
    for fdt in table.transforms:
        moves.append(
            make_node(
                "FaceDefTransform",
                faceSceneGraphNode=Use(
                    fdt.transform, node=transforms[fdt.transform], type_name="Transform"
                ),
                fieldId=int(fdt.field_id),
                rotationDef=tuple(_f(v) for v in fdt.rotation_def),
                scaleDef=tuple(_f(v) for v in fdt.scale_def),
                translationDef=tuple(_f(v) for v in fdt.translation_def),
            )
        )
    fields: dict[str, Any] = {"fapID": table.fap_id, "highLevelSelect": table.high_level_select}
    if meshes:
        fields["faceDefMesh"] = meshes
    if moves:
        fields["faceDefTransform"] = moves
    return make_node("FaceDefTables", **fields)


def face_node(model: FaceModel, def_name: str = "FACE") -> Node:
    """The Face node (with its FDP) of a face model."""
    graph = _face_scene_graph(model)
    shapes = {
        n.def_name: n for root in graph for n in walk(root) if n.name == "Shape" and n.def_name
    }
    transforms = {
        n.def_name: n for root in graph for n in walk(root) if n.name == "Transform" and n.def_name
    }
    missing = [name for name in FEATURE_POINTS if name not in model.feature_points]
    if missing:
        raise Mp4fbaError(f"the face lacks feature points {', '.join(missing[:5])}")
    points = np.array([model.feature_points[name] for name in FEATURE_POINTS])
    fdp = make_node("FDP")
    fdp.fields["featurePointsCoord"] = make_node("Coordinate", point=_vec(points))
    fdp.fields["faceSceneGraph"] = graph
    fdp.fields["faceDefTables"] = [
        _table_node(t, shapes, transforms)
        for t in [*model.tables.values(), *model.high_level_tables.values()]
    ]
    face = make_node("Face", def_name, fdp=fdp, fap=make_node("FAP", "FAP"))
    return face


def body_node(model: BodyModel, def_name: str = "BODY") -> Node:
    """The Body node (with its BDP): one Transform per joint, holding its segments."""
    segments: dict[str, list[Segment]] = {}
    for segment in model.segments:
        segments.setdefault(segment.joint, []).append(segment)
    children = SKELETON.children

    def joint_node(name: str) -> Node:
        centre = model.centers.get(name, SKELETON.joint(name).center)
        items: list[Node | Use] = [_shape(s.mesh) for s in segments.get(name, [])]
        items += [
            joint_node(child)
            for child in children[name]
            if _has_segments(child, segments, children)
        ]
        return make_node("Transform", name, center=tuple(_f(v) for v in centre), children=items)

    bdp = make_node("BDP", bodySceneGraph=[joint_node(SKELETON.joints[0].name)])
    if model.tables:
        bdp.set("bodyDefTables", [_body_def_table_node(table) for table in model.tables])
    return make_node("Body", def_name, bdp=bdp, bap=make_node("BAP", "BAP"))


def _body_def_table_node(table: BodyDefTable) -> Node:
    return make_node(
        "BodyDefTable",
        bodySceneGraphNodeName=table.mesh,
        bapIDs=[int(b) for b in table.bap_ids],
        vertexIds=[int(v) for v in table.vertex_ids],
        bapCombinations=[round(float(v)) for v in table.combinations.reshape(-1)],
        displacements=_vec(table.displacements.reshape(-1, 3)),
        numInterpolateKeys=len(table.combinations),
    )


def _has_segments(
    name: str, segments: dict[str, list[Segment]], children: dict[str, list[str]]
) -> bool:
    return bool(segments.get(name)) or any(
        _has_segments(c, segments, children) for c in children[name]
    )


# The avatar's QuantizationParameter (14496-11; issue 10 item 6): positions (category 1:
# coordinates, centres, translations) in POSITION_BITS over the scene's bounding box, colours in
# COLOR_BITS, every other float (FaceDefMesh displacements, category 0) in GPAC's mantissa
# coding; angles, normals, rotations and keys are left exact. Coordinate indices (category 14)
# then take bits(point count) bits each. docs/decisions.md says why these bit counts.
POSITION_BITS = 16
COLOR_BITS = 8


def _positions(items: list[Node | Use]) -> np.ndarray:
    """Every category-1 (position 3D) value below `items`, as (n, 3)."""
    found = []
    for item in items:
        for node in walk(item):
            for fdef in node.type.fields:
                if fdef.quant != 1 or fdef.name not in node.fields:
                    continue
                value = node.fields[fdef.name]
                found.append(np.asarray(value, np.float64).reshape(-1, 3))
    return np.concatenate(found) if found else np.zeros((1, 3))


def quantization_node(items: list[Node | Use]) -> Node:
    """A QuantizationParameter for the nodes `items` (put before them in their MFNode list)."""
    points = _positions(items)
    low, high = points.min(axis=0), points.max(axis=0)
    pad = 1e-3 * max(float((high - low).max()), 1.0)
    return make_node(
        "QuantizationParameter",
        position3DQuant=True,
        position3DMin=tuple(_f(v - pad) for v in low),
        position3DMax=tuple(_f(v + pad) for v in high),
        position3DNbBits=POSITION_BITS,
        colorQuant=True,
        colorNbBits=COLOR_BITS,
        textureCoordinateQuant=False,
        angleQuant=False,
        keyQuant=False,
        normalQuant=False,
        useEfficientCoding=True,
    )
