"""The avatar as BIFS nodes (written as XMT-A by ``bifs.xmt``), and BIFS nodes back to models.

Face: ``Face { fdp FDP { featurePointsCoord, faceSceneGraph [Transform Head {...}], faceDefTables
[...] } }``; faceSceneGraph comes before faceDefTables so every USE follows its DEF (systems.md
1.4). Feature points are listed group by group, point by point (2.1 ... 11.6). FaceDefMesh
displacements are vertex-major: for each coordIndex entry, one vector per interval.
Body: ``Body { bdp BDP { bodySceneGraph [Transform HumanoidRoot {...}] } }``, one Transform per
H-Anim joint (DEF = joint name, center = joint centre), each holding its segment's Shape.
The document declares its streams (systems.md 4.5, 4.6): an IOD with the scene and OD ESs, and at
time 0 an ObjectDescriptorUpdate with the FBA ES and (with a face) the TTSI ES that the Face's
``ttsSource`` AudioSource names.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from bifs.nodes import Node, Use, make_node
from bifs.scene import AccessUnit, Descriptor, ObjectDescriptorUpdate, SceneDocument, SceneReplace
from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.model import (
    BodyDefTable,
    BodyModel,
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
    Mesh,
    Segment,
    Transform,
)
from mp4fba.compositor.texture import (
    fan_triangles,
    follow_seams,
    texture_coordinate_fields,
    texture_fields,
    textured_mesh,
)
from mp4fba.errors import Mp4fbaError

FEATURE_POINT_GROUPS = {2: 14, 3: 14, 4: 6, 5: 4, 6: 4, 7: 1, 8: 10, 9: 15, 10: 10, 11: 6}
FEATURE_POINTS = [f"{g}.{i}" for g, n in FEATURE_POINT_GROUPS.items() for i in range(1, n + 1)]


def _f(value: float, digits: int = 5) -> float:
    return float(np.float32(round(float(value), digits)))


def _vec(values: np.ndarray, digits: int = 5) -> list[tuple[float, ...]]:
    rounded = np.round(np.asarray(values, np.float64), digits).astype(np.float32)
    return [tuple(float(v) for v in row) for row in rounded]


# ---------------------------------------------------------------- model -> nodes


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
        n.def_name: n for root in graph for n in _walk(root) if n.name == "Shape" and n.def_name
    }
    transforms = {
        n.def_name: n for root in graph for n in _walk(root) if n.name == "Transform" and n.def_name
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


# The avatar scene's streams (systems.md 4.5, 4.6): ES_IDs 1 and 2 in the IOD, the FBA and TTSI
# ESs in the object descriptors of an ObjectDescriptorUpdate at time 0 (OD ID = ES_ID).
SCENE_ES_ID = 1
OD_ES_ID = 2
FBA_ES_ID = 3
TTS_ES_ID = 4
PROFILES = {  # ODProfileLevelIndication etc.: 0xFE "no profile specified", 0x63 Simple FBA @ L1
    "ODProfileLevelIndication": 254,
    "sceneProfileLevelIndication": 254,
    "audioProfileLevelIndication": 254,
    "visualProfileLevelIndication": 0x63,
    "graphicsProfileLevelIndication": 254,
}


def _es_descriptor(
    es_id: int, stream_type: int, object_type: int, config: Descriptor | None = None
) -> Descriptor:
    """An ES_Descriptor (XMT-A form) with its DecoderConfigDescriptor and SL predefined 2."""
    dcd = Descriptor(
        "DecoderConfigDescriptor",
        {"objectTypeIndication": str(object_type), "streamType": str(stream_type)},
    )
    if config is not None:
        dcd.children.append(Descriptor("decSpecificInfo", children=[config]))
    sl = Descriptor(
        "SLConfigDescriptor", children=[Descriptor("predefined", {"value": "2"})]
    )
    return Descriptor(
        "ES_Descriptor",
        {"ES_ID": f"es{es_id}", "binaryID": str(es_id)},
        [Descriptor("decConfigDescr", children=[dcd]), Descriptor("slConfigDescr", children=[sl])],
    )


def _descriptors(*esds: Descriptor) -> Descriptor:
    return Descriptor("Descr", children=[Descriptor("esDescr", children=list(esds))])


def avatar_iod() -> Descriptor:
    """The InitialObjectDescriptor: the scene (BIFS v2, streamType 3) and OD (1) streams."""
    bifs_config = Descriptor(
        "BIFSv2Config", children=[Descriptor("commandStream", {"pixelMetric": "false"})]
    )
    profiles = Descriptor("Profiles", {k: str(v) for k, v in PROFILES.items()})
    return Descriptor(
        "InitialObjectDescriptor",
        {"objectDescriptorID": "od1", "binaryID": "1"},
        [
            profiles,
            _descriptors(
                _es_descriptor(SCENE_ES_ID, 3, 2, bifs_config), _es_descriptor(OD_ES_ID, 1, 1)
            ),
        ],
    )


def avatar_object_descriptors(face: bool, body: bool) -> ObjectDescriptorUpdate:
    """One OD per stream the avatar plays: the FBA (visual 0x04, OTI 0x20 MPEG-4 Visual) and,
    with a face, the TTSI speech (audio 0x05, OTI 0x40 MPEG-4 Audio) its ttsSource names."""
    streams = [(FBA_ES_ID, 4, 0x20)] if face or body else []
    if face:
        streams.append((TTS_ES_ID, 5, 0x40))
    return ObjectDescriptorUpdate(
        [
            Descriptor(
                "ObjectDescriptor",
                {"objectDescriptorID": f"od{es_id}", "binaryID": str(es_id)},
                [_descriptors(_es_descriptor(es_id, stream_type, object_type))],
            )
            for es_id, stream_type, object_type in streams
        ]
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
        for node in _walk(item):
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


def avatar_document(face: FaceModel | None, body: BodyModel | None) -> SceneDocument:
    """A scene with the face and/or body under one Group: the IOD in the Header, then at time 0
    the ObjectDescriptorUpdate of the FBA and TTSI streams and the SceneReplace."""
    children: list[Node | Use] = []
    if face is not None:
        node = face_node(face)
        speech = make_node("AudioSource", "SPEECH", url=[f"od://od{TTS_ES_ID}"], numChan=1)
        node.fields["ttsSource"] = speech
        children.append(node)
    if body is not None:
        children.append(body_node(body))
    if children:
        children.insert(0, quantization_node(children))
    root = make_node("Group", children=children)
    update = avatar_object_descriptors(face is not None, body is not None)
    return SceneDocument(
        iod=avatar_iod(),
        access_units=[
            AccessUnit(0.0, [update], stream="od"),
            AccessUnit(0.0, [SceneReplace(root, use_names=True)]),
        ],
    )


# ---------------------------------------------------------------- nodes -> model


def _walk(item: Node | Use | None) -> Iterator[Node]:
    if isinstance(item, Use):
        return
    if item is None:
        return
    yield item
    for fdef in item.type.fields:
        if fdef.type in ("SFNode", "MFNode") and fdef.name in item.fields:
            value = item.fields[fdef.name]
            for child in value if isinstance(value, list) else [value]:
                yield from _walk(child)


def _resolve(item: Node | Use | None, defs: dict[str, Node]) -> Node | None:
    if isinstance(item, Use):
        return item.node if item.node is not None else defs.get(item.name)
    return item


def _mesh_from_shape(
    shape: Node, name: str, parent: str, seams: dict[str, np.ndarray] | None = None
) -> Mesh | None:
    geometry = shape.get("geometry")
    if not isinstance(geometry, Node) or geometry.name != "IndexedFaceSet":
        return None
    coord = geometry.get("coord")
    if not isinstance(coord, Node):
        return None
    points = np.array(coord.get("point") or np.zeros((0, 3)), np.float64).reshape(-1, 3)
    triangles = fan_triangles(geometry.get("coordIndex"))
    color = geometry.get("color")
    appearance = shape.get("appearance")
    base = (0.8, 0.8, 0.8)
    if isinstance(appearance, Node) and isinstance(appearance.get("material"), Node):
        base = tuple(appearance.get("material").get("diffuseColor"))
    if (
        isinstance(color, Node)
        and len(color.get("color")) == len(points)
        and geometry.get("colorPerVertex")
    ):
        colors = np.array(color.get("color"), np.float32)
    else:
        colors = np.tile(np.array(base, np.float32), (len(points), 1))
    mesh, split = textured_mesh(Mesh(name, points, triangles, colors, parent), geometry, appearance)
    if split is not None and seams is not None:
        seams[name] = split
    return mesh


def _collect_graph(
    items: list[Node | Use],
    parent: str,
    meshes: list[Mesh],
    transforms: list[Transform],
    shape_names: dict[int, str],
    transform_names: dict[int, str],
    seams: dict[str, np.ndarray] | None = None,
) -> None:
    for item in items:
        node = item if isinstance(item, Node) else None
        if node is None:
            continue
        if node.name == "Shape":
            name = node.def_name or f"shape{len(meshes)}"
            mesh = _mesh_from_shape(node, name, parent, seams)
            if mesh is not None:
                meshes.append(mesh)
                shape_names[id(node)] = name
        elif node.name == "Transform":
            name = node.def_name or f"transform{len(transforms)}"
            transforms.append(
                Transform(
                    name,
                    np.array(node.get("center"), float),
                    np.array(node.get("rotation"), float),
                    np.array(node.get("scale"), float),
                    np.array(node.get("translation"), float),
                    parent,
                )
            )
            transform_names[id(node)] = name
            _collect_graph(
                list(node.get("children")), name, meshes, transforms, shape_names, transform_names,
                seams,
            )
        elif node.name in ("Group", "OrderedGroup"):
            _collect_graph(
                list(node.get("children")), parent, meshes, transforms, shape_names,
                transform_names, seams,
            )


def feature_points_of(face: Node, defs: dict[str, Node] | None = None) -> dict[str, np.ndarray]:
    """The FDP's featurePointsCoord points, named in the standard order (2.1, 2.2, ... 11.6)."""
    defs = defs or {}
    fdp = _resolve(face.get("fdp"), defs)
    points_node = _resolve(fdp.get("featurePointsCoord"), defs) if fdp is not None else None
    if not isinstance(points_node, Node):
        return {}
    points = list(points_node.get("point"))
    return {name: np.array(p, float) for name, p in zip(FEATURE_POINTS, points)}


def face_model_from_node(
    face: Node, defs: dict[str, Node] | None = None
) -> tuple[FaceModel | None, list[str]]:
    """A FaceModel from a Face node's FDP, and sentences about what is missing."""
    defs = defs or {}
    notes: list[str] = []
    fdp = _resolve(face.get("fdp"), defs)
    if fdp is None:
        return None, ["the Face node has no FDP, so the face has no geometry to draw"]
    meshes: list[Mesh] = []
    transforms: list[Transform] = []
    shape_names: dict[int, str] = {}
    transform_names: dict[int, str] = {}
    seams: dict[str, np.ndarray] = {}
    _collect_graph(
        list(fdp.get("faceSceneGraph")), "", meshes, transforms, shape_names, transform_names,
        seams,
    )
    if not meshes:
        return None, [
            "the FDP has no faceSceneGraph meshes (IndexedFaceSet), so there is no face to draw"
        ]
    feature_points = feature_points_of(face, defs)
    if len(feature_points) < len(FEATURE_POINTS):
        notes.append(f"the FDP gives {len(feature_points)} of {len(FEATURE_POINTS)} feature points")
    tables: dict[int, FaceDefTable] = {}
    high_level: dict[tuple[int, int], FaceDefTable] = {}
    for item in fdp.get("faceDefTables"):
        node = _resolve(item, defs)
        if node is None:
            continue
        table = FaceDefTable(int(node.get("fapID")), int(node.get("highLevelSelect")))
        for sub in node.get("faceDefMesh"):
            mesh_node = _resolve(_resolve(sub, defs).get("faceSceneGraphNode"), defs)  # type: ignore[union-attr]
            target = shape_names.get(id(mesh_node)) if mesh_node is not None else None
            if target is None:
                notes.append(
                    f"a FaceDefMesh of FAP {table.fap_id} names no mesh of the face; it is ignored"
                )
                continue
            fdm = _resolve(sub, defs)
            assert fdm is not None
            table.meshes.append(
                FaceDefMesh(
                    target,
                    fdm.get("intervalBorders"),
                    fdm.get("coordIndex"),
                    np.array(fdm.get("displacements"), float),
                )
            )
            if target in seams:
                follow_seams(table.meshes[-1], seams[target])
        for sub in node.get("faceDefTransform"):
            fdt = _resolve(sub, defs)
            assert fdt is not None
            target_node = _resolve(fdt.get("faceSceneGraphNode"), defs)
            target = transform_names.get(id(target_node)) if target_node is not None else None
            if target is None:
                notes.append(
                    f"a FaceDefTransform of FAP {table.fap_id} names no Transform; it is ignored"
                )
                continue
            table.transforms.append(
                FaceDefTransform(
                    target,
                    int(fdt.get("fieldId")),
                    np.array(fdt.get("rotationDef"), float),
                    np.array(fdt.get("scaleDef"), float),
                    np.array(fdt.get("translationDef"), float),
                )
            )
        if 3 <= table.fap_id <= 68 and (table.meshes or table.transforms):
            tables[table.fap_id] = table
        elif table.fap_id in (1, 2) and (table.meshes or table.transforms):
            high_level[(table.fap_id, table.high_level_select)] = table
    if high_level:
        notes.append(
            f"{len(high_level)} FaceDefTables for visemes/expressions (FAP 1/2) are the face's "
            "own; the other visemes and expressions map onto low-level FAPs (highlevel.tsv)"
        )
    if not tables and not high_level:
        notes.append("the FDP has no FaceDefTables, so the face cannot move")
    try:
        model = FaceModel(feature_points, meshes, transforms, tables, None, high_level)
        model.fapu  # noqa: B018 - the FAPU needs the feature points; fail here, not mid-render
    except Mp4fbaError as error:
        return None, [f"the FDP cannot be used: {error.message}"]
    return model, notes


def body_model_from_node(
    body: Node, defs: dict[str, Node] | None = None
) -> tuple[BodyModel | None, list[str]]:
    """A BodyModel from a Body node's BDP (segments bound to the joint Transforms they sit in)."""
    defs = defs or {}
    bdp = _resolve(body.get("bdp"), defs)
    if bdp is None:
        return None, ["the Body node has no BDP, so the body has no geometry to draw"]
    meshes: list[Mesh] = []
    transforms: list[Transform] = []
    shape_names: dict[int, str] = {}
    seams: dict[str, np.ndarray] = {}
    _collect_graph(
        list(bdp.get("bodySceneGraph")), "", meshes, transforms, shape_names, {}, seams
    )
    segments = [Segment(m.parent, m) for m in meshes if m.parent in SKELETON]
    notes = []
    if len(segments) < len(meshes):
        notes.append(
            f"{len(meshes) - len(segments)} body meshes sit under no H-Anim joint: not drawn"
        )
    if not segments:
        return None, ["the BDP has no segments under H-Anim joints, so there is no body to draw"]
    centers = {t.name: t.center for t in transforms if t.name in SKELETON}
    aliases = _mesh_aliases(list(bdp.get("bodySceneGraph")), shape_names, defs)
    drawn = {segment.mesh.name for segment in segments}
    tables = []
    for item in bdp.get("bodyDefTables"):
        node = _resolve(item, defs)
        if node is None or node.name != "BodyDefTable":
            continue
        target = str(node.get("bodySceneGraphNodeName"))
        mesh = aliases.get(target, target)
        if mesh not in drawn:
            notes.append(f"a BodyDefTable deforms {target!r}, which is no body segment: ignored")
            continue
        keys = int(node.get("numInterpolateKeys"))
        combinations = list(node.get("bapCombinations"))
        if keys * len(list(node.get("bapIDs"))) != len(combinations):
            notes.append(
                f"the BodyDefTable of {target} gives {len(combinations)} bapCombinations "
                f"values, not numInterpolateKeys ({keys}) x its BAPs: the values are used"
            )
        try:
            tables.append(
                BodyDefTable(
                    mesh,
                    np.array(node.get("bapIDs"), np.int64),
                    np.array(node.get("vertexIds"), np.int64),
                    np.array(combinations, np.float64),
                    np.array(node.get("displacements"), np.float64),
                )
            )
            if mesh in seams:
                follow_seams(tables[-1], seams[mesh])
            BodyModel(segments, centers, tables[-1:])  # vertex indices inside the mesh
        except Mp4fbaError as error:
            tables = tables[:-1]
            notes.append(f"a BodyDefTable cannot be used: {error.message}")
    return BodyModel(segments, centers, tables), notes


def _mesh_aliases(
    items: list[Node | Use], shape_names: dict[int, str], defs: dict[str, Node]
) -> dict[str, str]:
    """The mesh name each DEF name of a body Shape, its IndexedFaceSet or its Coordinate
    stands for (what a BodyDefTable's bodySceneGraphNodeName may give)."""
    aliases: dict[str, str] = {}
    for item in items:
        for node in _walk(_resolve(item, defs)):
            if node.name != "Shape" or id(node) not in shape_names:
                continue
            geometry = _resolve(node.get("geometry"), defs)
            coord = _resolve(geometry.get("coord"), defs) if geometry is not None else None
            for named in (geometry, coord):
                if named is not None and named.def_name:
                    aliases[named.def_name] = shape_names[id(node)]
    return aliases


def defs_of(root: Node | None) -> dict[str, Node]:
    """Every DEF'd node under `root`, by name."""
    return {n.def_name: n for n in _walk(root) if n.def_name}


def find_nodes(root: Node | None, type_name: str) -> list[Node]:
    """Every node of one type under `root`, in document order."""
    return [n for n in _walk(root) if n.name == type_name]
