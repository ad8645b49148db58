"""BIFS nodes back to models: a Face node's FDP to a FaceModel, a Body node's BDP to a
BodyModel, and the walks over a node tree the compositor needs (``defs_of``, ``find_nodes``).
Models to nodes: ``scene_nodes``; the avatar's scene document: ``scene_document``.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from bifs.nodes import Node, Use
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
    textured_mesh,
)
from mp4fba.errors import Mp4fbaError

FEATURE_POINT_GROUPS = {2: 14, 3: 14, 4: 6, 5: 4, 6: 4, 7: 1, 8: 10, 9: 15, 10: 10, 11: 6}
FEATURE_POINTS = [f"{g}.{i}" for g, n in FEATURE_POINT_GROUPS.items() for i in range(1, n + 1)]


def walk(item: Node | Use | None) -> Iterator[Node]:
    if isinstance(item, Use):
        return
    if item is None:
        return
    yield item
    for fdef in item.type.fields:
        if fdef.type in ("SFNode", "MFNode") and fdef.name in item.fields:
            value = item.fields[fdef.name]
            for child in value if isinstance(value, list) else [value]:
                yield from walk(child)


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
                list(node.get("children")),
                name,
                meshes,
                transforms,
                shape_names,
                transform_names,
                seams,
            )
        elif node.name in ("Group", "OrderedGroup"):
            _collect_graph(
                list(node.get("children")),
                parent,
                meshes,
                transforms,
                shape_names,
                transform_names,
                seams,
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
        list(fdp.get("faceSceneGraph")),
        "",
        meshes,
        transforms,
        shape_names,
        transform_names,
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
    _collect_graph(list(bdp.get("bodySceneGraph")), "", meshes, transforms, shape_names, {}, seams)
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
        for node in walk(_resolve(item, defs)):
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
    return {n.def_name: n for n in walk(root) if n.def_name}


def find_nodes(root: Node | None, type_name: str) -> list[Node]:
    """Every node of one type under `root`, in document order."""
    return [n for n in walk(root) if n.name == type_name]
