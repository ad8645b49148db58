"""The avatar as glTF 2.0 (GLB): face meshes with FaceDefTables as morph targets, the body as a
skinned mesh on the H-Anim joints, the animation as channels, and a FAP/BAP map in ``extras``.

Face. Each FaceDefMesh interval k of FAP n becomes one morph target of its mesh: the interval's
displacements x the FAP's unit x the interval's width (``scale``). Its weight for amplitude F is
the signed length of [0, F] inside the interval (outer intervals unbounded) / ``scale``, so the
sum of the targets is the table's piecewise-linear displacement exactly (``face.py``). A face
Transform ``T(translation) T(center) R S T(-center)`` is a node with translation + center,
rotation and scale, holding a pivot node at -center; the FaceDefTransforms animate that node.

Body. One skinned mesh of every segment, each vertex bound to up to four joints with the
compositor's smooth weights (``compositor/skinning.py``: segments blend where they meet); the
joints are nodes at their centres (rest rotation identity, inverse bind matrix a translation
by -centre), so a joint node's rotation is exactly the rotation the BAPs give that joint
(``body/skeleton.py``) and the root's translation adds BAPs 181-183. The face hangs under the
skullbase joint where the compositor places it (``compositor/figure.py``).

Animation (STEP interpolation: the compositor holds each frame until the next): one key per
frame at the stream's rate; morph weights, face node rotations/translations/scales, joint
rotations, root translation; a channel only for what moves. ``extras.mp4fba`` (docs/gltf.md)
tells a player how to turn live FAP/BAP values into the same weights and rotations.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from itertools import groupby
from typing import Any

import numpy as np
import pygltflib as gl

from mp4fba.body.skeleton import (
    ANGLE_UNIT,
    AXIS_ORDER,
    SKELETON,
    TRANSLATION_UNIT,
    Skeleton,
    _axis_rotations,
)
from mp4fba.compositor.body import key_weights
from mp4fba.compositor.face import FaceDeformer, _transform_order, _unit
from mp4fba.compositor.figure import FACE_ON_BODY_JOINT, Figure
from mp4fba.compositor.model import (
    TRANSFORM_ROTATION,
    TRANSFORM_SCALE,
    TRANSFORM_TRANSLATION,
    BodyModel,
    FaceModel,
    Mesh,
    Segment,
    Texture,
    Transform,
)
from mp4fba.compositor.skinning import smooth_weights
from mp4fba.compositor.sources import Presentation
from mp4fba.errors import Mp4fbaError
from mp4fba.export.source import Sampled
from mp4fba.mocap.rotations import matrix_to_quaternion
from mp4fba.params import NUM_BAPS, NUM_FAPS, bap, fap

MAP_VERSION = 1
GENERATOR = "mp4fba export"
_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _REPEAT, _CLAMP_TO_EDGE = 9729, 9987, 10497, 33071


def srgb_to_linear(colors: np.ndarray) -> np.ndarray:
    """sRGB colour values (0..1) to the linear values glTF's COLOR_0 holds."""
    c = np.clip(np.asarray(colors, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def quaternions(matrices: np.ndarray) -> np.ndarray:
    """glTF quaternions (x, y, z, w) of rotation matrices (..., 3, 3)."""
    q = matrix_to_quaternion(matrices)
    return np.asarray(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def interval_weights(borders: np.ndarray, amplitudes: np.ndarray) -> np.ndarray:
    """(frames, intervals): signed length of [0, F] in each interval (outer ones unbounded),
    for every amplitude F; ``face.interval_overlaps`` for many amplitudes at once."""
    lo = np.asarray(borders[:-1], np.float64).copy()
    hi = np.asarray(borders[1:], np.float64).copy()
    lo[0], hi[-1] = -np.inf, np.inf
    f = np.asarray(amplitudes, np.float64)[:, None]
    return np.asarray(np.clip(f, lo, hi) - np.clip(0.0, lo, hi))


def target_scales(borders: np.ndarray) -> np.ndarray:
    """Each interval's width: the weight of a target is its overlap / this width."""
    return np.asarray(np.diff(np.asarray(borders, np.float64)))


# ---------------------------------------------------------------- binary buffer


class _Buffer:
    """The GLB's one binary buffer: views appended 4-byte aligned, accessors over them."""

    def __init__(self, gltf: gl.GLTF2) -> None:
        self.gltf = gltf
        self.parts: list[bytes] = []
        self.size = 0

    def view(self, data: bytes, target: int | None = None) -> int:
        pad = -self.size % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        self.gltf.bufferViews.append(
            gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(data), target=target)
        )
        self.parts.append(data)
        self.size += len(data)
        return len(self.gltf.bufferViews) - 1

    def accessor(
        self,
        array: np.ndarray,
        kind: str,
        *,
        target: int | None = None,
        bounds: bool = False,
        component: int = _FLOAT,
    ) -> int:
        dtype = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}[component]
        data = np.ascontiguousarray(np.asarray(array).astype(dtype))
        count = len(data) if kind != "SCALAR" else data.size
        accessor = gl.Accessor(
            bufferView=self.view(data.tobytes(), target),
            componentType=component,
            count=int(count),
            type=kind,
        )
        if bounds:
            flat = data.reshape(count, -1)
            accessor.min = [float(v) if component == _FLOAT else int(v) for v in flat.min(0)]
            accessor.max = [float(v) if component == _FLOAT else int(v) for v in flat.max(0)]
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1

    def sparse_vec3(self, count: int, indices: np.ndarray, values: np.ndarray) -> int:
        """A VEC3 float accessor of `count` zeros except `values` at the increasing `indices`."""
        component = _USHORT if count <= 0xFFFF else _UINT
        index_view = self.view(
            np.asarray(indices, "<u2" if component == _USHORT else "<u4").tobytes()
        )
        value_data = np.asarray(values, "<f4")
        value_view = self.view(value_data.tobytes())
        low = np.minimum(value_data.min(0), 0.0) if len(value_data) else np.zeros(3)
        high = np.maximum(value_data.max(0), 0.0) if len(value_data) else np.zeros(3)
        if len(indices) == count:  # every vertex moves: the zeros are not all there
            low, high = value_data.min(0), value_data.max(0)
        sparse = gl.Sparse(
            count=len(indices),
            indices=gl.AccessorSparseIndices(bufferView=index_view, componentType=component),
            values=gl.AccessorSparseValues(bufferView=value_view),
        )
        self.gltf.accessors.append(
            gl.Accessor(
                componentType=_FLOAT,
                count=int(count),
                type="VEC3",
                sparse=sparse,
                byteOffset=None,
                min=[float(v) for v in low],
                max=[float(v) for v in high],
            )
        )
        return len(self.gltf.accessors) - 1

    def zeros_vec3(self, count: int) -> int:
        """A VEC3 float accessor of `count` zeros (no buffer view: glTF fills it with zeros)."""
        self.gltf.accessors.append(
            gl.Accessor(
                componentType=_FLOAT,
                count=int(count),
                type="VEC3",
                min=[0.0, 0.0, 0.0],
                max=[0.0, 0.0, 0.0],
            )
        )
        return len(self.gltf.accessors) - 1

    def blob(self) -> bytes:
        data = b"".join(self.parts)
        return data + b"\0" * (-len(data) % 4)


# ---------------------------------------------------------------- the document


@dataclass
class _Target:
    """One morph target: FAP, the FaceDefMesh's place in its table, interval, width."""

    fap: int
    fdm: int
    interval: int
    borders: np.ndarray
    scale: float


@dataclass
class _FaceMesh:
    node: int
    mesh: int
    targets: list[_Target] = field(default_factory=list)


@dataclass
class _Builder:
    gltf: gl.GLTF2
    buffer: _Buffer
    face_meshes: dict[str, _FaceMesh] = field(default_factory=dict)
    face_transforms: dict[str, int] = field(default_factory=dict)
    joints: dict[str, int] = field(default_factory=dict)
    materials: dict[int, int] = field(default_factory=dict)  # id(Texture) -> material
    body_node: int | None = None

    def node(self, name: str, **fields: Any) -> int:
        self.gltf.nodes.append(gl.Node(name=name, **fields))
        return len(self.gltf.nodes) - 1

    def child(self, parent: int, child: int) -> None:
        self.gltf.nodes[parent].children.append(child)


def _normals(mesh: Mesh) -> np.ndarray:
    from mp4fba.compositor.render import vertex_normals

    normals = vertex_normals(mesh.points, mesh.triangles)
    lost = np.linalg.norm(normals, axis=1) < 0.5  # vertices no triangle uses
    normals[lost] = (0.0, 0.0, 1.0)
    return normals


def _primitive(
    b: _Builder,
    points: np.ndarray,
    triangles: np.ndarray,
    colors: np.ndarray,
    normals: np.ndarray,
    surface: tuple[Texture, np.ndarray] | None = None,
    **extra: int,
) -> gl.Primitive:
    """A triangle primitive; with `surface` (a loaded texture and one (s, t) per point) it
    samples the texture (TEXCOORD_0 = (s, 1 - t)) and its colours are white, as drawn."""
    index_type = _USHORT if len(points) <= 0xFFFF else _UINT
    material = 0
    if surface is not None:
        material = _textured_material(b, surface[0])
        colors = np.ones_like(colors)
        flipped = np.asarray(surface[1], np.float64) * [1.0, -1.0] + [0.0, 1.0]
        extra["TEXCOORD_0"] = b.buffer.accessor(flipped, "VEC2", target=_ARRAY_BUFFER)
    attributes = gl.Attributes(
        POSITION=b.buffer.accessor(points, "VEC3", target=_ARRAY_BUFFER, bounds=True),
        NORMAL=b.buffer.accessor(normals, "VEC3", target=_ARRAY_BUFFER),
        COLOR_0=b.buffer.accessor(srgb_to_linear(colors), "VEC3", target=_ARRAY_BUFFER),
    )
    for name, accessor in extra.items():
        setattr(attributes, name, accessor)
    indices = b.buffer.accessor(
        triangles.reshape(-1), "SCALAR", target=_ELEMENT_ARRAY_BUFFER, component=index_type
    )
    return gl.Primitive(
        attributes=attributes, indices=indices, material=material, mode=gl.TRIANGLES
    )


def _surface(mesh: Mesh) -> tuple[Texture, np.ndarray] | None:
    """A mesh's texture and texture coordinates when it is drawn textured."""
    texture = mesh.texture
    if texture is None or texture.image is None or mesh.uv is None:
        return None
    return texture, mesh.uv


def _textured_material(b: _Builder, texture: Texture) -> int:
    """The material sampling `texture` (one per image: the image as PNG in the buffer)."""
    if id(texture) in b.materials:
        return b.materials[id(texture)]
    from io import BytesIO

    from PIL import Image

    assert texture.image is not None
    png = BytesIO()
    Image.fromarray(texture.image).save(png, format="PNG")
    gltf = b.gltf
    gltf.images.append(
        gl.Image(bufferView=b.buffer.view(png.getvalue()), mimeType="image/png", name=texture.url)
    )
    wrap = {True: _REPEAT, False: _CLAMP_TO_EDGE}
    gltf.samplers.append(
        gl.Sampler(
            magFilter=_LINEAR,
            minFilter=_LINEAR_MIPMAP_LINEAR,
            wrapS=wrap[texture.repeat_s],
            wrapT=wrap[texture.repeat_t],
        )
    )
    gltf.textures.append(gl.Texture(sampler=len(gltf.samplers) - 1, source=len(gltf.images) - 1))
    gltf.materials.append(
        gl.Material(
            name=texture.url,
            pbrMetallicRoughness=gl.PbrMetallicRoughness(
                baseColorTexture=gl.TextureInfo(index=len(gltf.textures) - 1),
                baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                metallicFactor=0.0,
                roughnessFactor=0.7,
            ),
        )
    )
    b.materials[id(texture)] = len(gltf.materials) - 1
    return b.materials[id(texture)]


def _face_targets(
    face: FaceModel, units: np.ndarray, mesh: Mesh
) -> list[tuple[_Target, np.ndarray, np.ndarray]]:
    """The morph targets of one face mesh: (target, increasing vertex indices, metres)."""
    result = []
    for number in sorted(face.tables):
        table = face.tables[number]
        for k, fdm in enumerate(table.meshes):
            if fdm.mesh != mesh.name:
                continue
            vertices, inverse = np.unique(fdm.coord_index, return_inverse=True)
            scales = target_scales(fdm.interval_borders)
            for interval in range(fdm.displacements.shape[1]):
                moved = np.zeros((len(vertices), 3))
                np.add.at(moved, inverse, fdm.displacements[:, interval, :])
                moved *= units[number - 1] * scales[interval]
                target = _Target(number, k, interval, fdm.interval_borders, float(scales[interval]))
                result.append((target, vertices, moved))
    return result


def _transform_node(b: _Builder, t: Transform) -> tuple[int, int]:
    """The node of a VRML Transform and the node its children go under (its pivot)."""
    angle = float(t.rotation[3])
    rest = _axis_rotations(_unit(t.rotation[:3]), np.array([angle]))[0]
    node = b.node(
        t.name,
        translation=[float(v) for v in t.translation + t.center],
        rotation=[float(v) for v in quaternions(rest)],
        scale=[float(v) for v in t.scale],
    )
    if not np.any(t.center):
        return node, node
    pivot = b.node(f"{t.name}.pivot", translation=[float(-v) for v in t.center])
    b.child(node, pivot)
    return node, pivot


def _add_face(b: _Builder, face: FaceModel, units: np.ndarray, translation: np.ndarray) -> int:
    """The face's node tree; returns its root node."""
    root = b.node("Face", translation=[float(v) for v in translation])
    holders = {"": root}
    for t in _transform_order(face.transforms):
        node, pivot = _transform_node(b, t)
        b.child(holders[t.parent], node)
        holders[t.name] = pivot
        b.face_transforms[t.name] = node
    for mesh in face.meshes:
        targets = _face_targets(face, units, mesh)
        primitive = _primitive(
            b, mesh.points, mesh.triangles, mesh.colors, _normals(mesh), _surface(mesh)
        )
        primitive.targets = [
            gl.Attributes(POSITION=b.buffer.sparse_vec3(len(mesh.points), v, d))
            for _, v, d in targets
        ]
        names = [f"fap{t.fap}.{t.fdm}.{t.interval}" for t, _, _ in targets]
        b.gltf.meshes.append(
            gl.Mesh(
                name=mesh.name,
                primitives=[primitive],
                weights=[0.0] * len(targets) if targets else None,
                extras={"targetNames": names} if targets else {},
            )
        )
        node = b.node(mesh.name, mesh=len(b.gltf.meshes) - 1)
        b.child(holders[mesh.parent], node)
        b.face_meshes[mesh.name] = _FaceMesh(
            node, len(b.gltf.meshes) - 1, [t for t, _, _ in targets]
        )
    return root


def body_skeleton(body: BodyModel) -> Skeleton:
    """The H-Anim skeleton with the body's own joint centres."""
    return SKELETON.with_centers(body.centers) if body.centers else SKELETON


def _add_body(b: _Builder, body: BodyModel, normals: list[np.ndarray]) -> tuple[int, int]:
    """The joint nodes and the skinned body mesh; returns (root joint node, mesh node)."""
    skeleton = body_skeleton(body)
    for joint in skeleton.joints:
        parent = skeleton.joint(joint.parent).center if joint.parent else np.zeros(3)
        b.joints[joint.name] = b.node(
            joint.name, translation=[float(v) for v in joint.center - parent]
        )
        if joint.parent:
            b.child(b.joints[joint.parent], b.joints[joint.name])
    order = [j.name for j in skeleton.joints]
    index = {name: k for k, name in enumerate(order)}
    inverse_bind = np.tile(np.eye(4), (len(order), 1, 1))
    inverse_bind[:, :3, 3] = -np.array([j.center for j in skeleton.joints])
    skin_matrices = b.buffer.accessor(inverse_bind.transpose(0, 2, 1).reshape(-1, 16), "MAT4")
    root = b.joints[order[0]]
    b.gltf.skins.append(
        gl.Skin(
            name="H-Anim",
            joints=[b.joints[n] for n in order],
            skeleton=root,
            inverseBindMatrices=skin_matrices,
        )
    )
    influences = smooth_weights(body, skeleton, index)  # the compositor's own weights
    start = 0  # the run's first vertex in the body
    component = _UBYTE if len(order) <= 0xFF else _USHORT
    primitives = []
    first = 0
    for segments in _runs(body):
        sizes = np.cumsum([0] + [len(s.mesh.points) for s in segments])
        count = int(sizes[-1])
        joint_ids = influences.joints[start : start + count]
        weights = influences.weights[start : start + count]
        start += count
        surface = _surface(segments[0].mesh)
        if surface is not None:
            uv = [s.mesh.uv for s in segments if s.mesh.uv is not None]
            surface = (surface[0], np.concatenate(uv))
        primitive = _primitive(
            b,
            np.concatenate([s.mesh.points for s in segments]),
            np.concatenate([s.mesh.triangles + sizes[k] for k, s in enumerate(segments)]),
            np.concatenate([s.mesh.colors for s in segments]),
            np.concatenate(normals[first : first + len(segments)]),
            surface,
            JOINTS_0=b.buffer.accessor(
                joint_ids, "VEC4", target=_ARRAY_BUFFER, component=component
            ),
            WEIGHTS_0=b.buffer.accessor(weights, "VEC4", target=_ARRAY_BUFFER),
        )
        primitive.targets = _body_targets(b, body, segments, count)
        primitives.append(primitive)
        first += len(segments)
    names = [
        f"body{t}.{k}"
        for t, table in enumerate(body.tables)
        for k in range(len(table.combinations))
    ]
    b.gltf.meshes.append(
        gl.Mesh(
            name="Body",
            primitives=primitives,
            weights=[float(w) for w in body_weights(body, np.zeros((1, NUM_BAPS)))[0]]
            if names
            else None,
            extras={"targetNames": names} if names else {},
        )
    )
    mesh_node = b.node("Body", mesh=len(b.gltf.meshes) - 1, skin=0)
    b.body_node = mesh_node
    return root, mesh_node


def _runs(body: BodyModel) -> list[list[Segment]]:
    """The body's segments in order, cut where the texture changes (one primitive each)."""

    def texture(segment: Segment) -> int:
        surface = _surface(segment.mesh)
        return id(surface[0]) if surface is not None else 0

    return [list(run) for _, run in groupby(body.segments, key=texture)]


def _body_targets(
    b: _Builder, body: BodyModel, segments: list[Segment], count: int
) -> list[gl.Attributes] | None:
    """One morph target per key of every BodyDefTable (its displacements at that key), for
    the primitive of `segments` (`count` vertices)."""
    if not body.tables:
        return None
    where = {s.mesh.name: k for k, s in enumerate(segments)}
    sizes = np.cumsum([0] + [len(s.mesh.points) for s in segments])
    targets = []
    for table in body.tables:
        local = where.get(table.mesh)
        # a vertex named twice takes its last displacement, as the compositor's assignment does
        last = len(table.vertex_ids) - 1 - np.unique(table.vertex_ids[::-1], return_index=True)[1]
        vertices = table.vertex_ids[last]
        for key in range(len(table.combinations)):
            if local is None:
                targets.append(gl.Attributes(POSITION=b.buffer.zeros_vec3(count)))
                continue
            targets.append(
                gl.Attributes(
                    POSITION=b.buffer.sparse_vec3(
                        count, vertices + sizes[local], table.displacements[key][last]
                    )
                )
            )
    return targets


def body_weights(body: BodyModel, baps: np.ndarray) -> np.ndarray:
    """The Body mesh's morph weights (frames, targets) for BAP frames: each BodyDefTable's
    key weights (``compositor.body.key_weights``), table after table."""
    rows = []
    for values in np.asarray(baps, np.float64).reshape(-1, NUM_BAPS):
        rows.append(
            np.concatenate([key_weights(t, values) for t in body.tables])
            if body.tables
            else np.zeros(0)
        )
    return np.array(rows).reshape(len(rows), -1)


# ---------------------------------------------------------------- animation


class _Channels:
    """Samplers and channels of the one animation, all on the same key times."""

    def __init__(self, b: _Builder, times: np.ndarray) -> None:
        self.b = b
        self.animation = gl.Animation(name="FBA")
        self.times = b.buffer.accessor(times.astype(np.float32), "SCALAR", bounds=True)

    def add(self, node: int, path: str, values: np.ndarray, kind: str) -> None:
        output = self.b.buffer.accessor(values, kind)
        self.animation.samplers.append(
            gl.AnimationSampler(input=self.times, output=output, interpolation="STEP")
        )
        self.animation.channels.append(
            gl.AnimationChannel(
                sampler=len(self.animation.samplers) - 1,
                target=gl.AnimationChannelTarget(node=node, path=path),
            )
        )


def _animate_face(
    channels: _Channels, b: _Builder, face: FaceModel, units: np.ndarray, faps: np.ndarray
) -> None:
    frames = len(faps)
    for mesh in face.meshes:
        entry = b.face_meshes[mesh.name]
        if not entry.targets:
            continue
        weights = np.zeros((frames, len(entry.targets)))
        for k, target in enumerate(entry.targets):
            overlap = interval_weights(target.borders, faps[:, target.fap - 1])
            weights[:, k] = overlap[:, target.interval] / target.scale
        if np.any(weights):
            channels.add(entry.node, "weights", weights.reshape(-1), "SCALAR")
    for t in face.transforms:
        moves = [
            (n, fdt)
            for n in sorted(face.tables)
            for fdt in face.tables[n].transforms
            if fdt.transform == t.name and np.any(faps[:, n - 1])
        ]
        if not moves:
            continue
        rotation = np.broadcast_to(
            _axis_rotations(_unit(t.rotation[:3]), np.array([float(t.rotation[3])])), (frames, 3, 3)
        )
        translation = np.tile(t.translation + t.center, (frames, 1))
        scale = np.tile(np.asarray(t.scale, float), (frames, 1))
        kinds: set[int] = set()
        for number, fdt in moves:
            amount = faps[:, number - 1] * units[number - 1]
            if fdt.field_id == TRANSFORM_ROTATION:
                angles = float(fdt.rotation_def[3]) * amount
                rotation = _axis_rotations(_unit(fdt.rotation_def[:3]), angles) @ rotation
            elif fdt.field_id == TRANSFORM_TRANSLATION:
                translation = translation + amount[:, None] * fdt.translation_def
            elif fdt.field_id == TRANSFORM_SCALE:
                scale = scale * (1.0 + amount[:, None] * fdt.scale_def)
            kinds.add(fdt.field_id)
        node = b.face_transforms[t.name]
        if TRANSFORM_ROTATION in kinds:
            channels.add(node, "rotation", quaternions(rotation), "VEC4")
        if TRANSFORM_TRANSLATION in kinds:
            channels.add(node, "translation", translation, "VEC3")
        if TRANSFORM_SCALE in kinds:
            channels.add(node, "scale", scale, "VEC3")


def _animate_body(channels: _Channels, b: _Builder, body: BodyModel, baps: np.ndarray) -> None:
    skeleton = body_skeleton(body)
    local = skeleton.local_poses(baps)
    for joint in skeleton.joints:
        rotation, translation = local[joint.name]
        if not np.allclose(rotation, np.eye(3), rtol=0.0, atol=1e-12):
            channels.add(b.joints[joint.name], "rotation", quaternions(rotation), "VEC4")
        if joint.parent is None and np.any(translation):
            channels.add(b.joints[joint.name], "translation", translation + joint.center, "VEC3")
    if body.tables and b.body_node is not None:
        weights = body_weights(body, baps)
        rest = body_weights(body, np.zeros((1, NUM_BAPS)))
        if np.any(weights != rest):
            channels.add(b.body_node, "weights", weights.reshape(-1), "SCALAR")


# ---------------------------------------------------------------- the map for players


def _fba_map(
    b: _Builder, presentation: Presentation, units: np.ndarray, sampled: Sampled | None
) -> dict[str, Any]:
    """extras.mp4fba: how FAP and BAP values drive this file's targets and nodes."""
    faps: dict[str, Any] = {}
    face = presentation.face
    if face is not None:
        fapu = face.fapu
        for number in sorted(face.tables):
            entry: dict[str, Any] = {
                "name": fap(number).name,
                "unit": fap(number).unit,
                "unitSize": float(units[number - 1]),
                "morphs": [],
            }
            for mesh_name, mesh in b.face_meshes.items():
                picked = [(k, t) for k, t in enumerate(mesh.targets) if t.fap == number]
                for fdm in sorted({t.fdm for _, t in picked}):
                    same = [(k, t) for k, t in picked if t.fdm == fdm]
                    entry["morphs"].append(
                        {
                            "node": mesh.node,
                            "mesh": mesh_name,
                            "targets": [k for k, _ in same],
                            "borders": [int(v) for v in same[0][1].borders],
                            "scales": [t.scale for _, t in same],
                        }
                    )
            for fdt in face.tables[number].transforms:
                item: dict[str, Any] = {
                    "node": b.face_transforms[fdt.transform],
                    "transform": fdt.transform,
                }
                if fdt.field_id == TRANSFORM_ROTATION:
                    item.update(
                        field="rotation",
                        axis=[float(v) for v in _unit(fdt.rotation_def[:3])],
                        radiansPerUnit=float(fdt.rotation_def[3] * units[number - 1]),
                    )
                elif fdt.field_id == TRANSFORM_TRANSLATION:
                    item.update(
                        field="translation",
                        metresPerUnit=[float(v * units[number - 1]) for v in fdt.translation_def],
                    )
                elif fdt.field_id == TRANSFORM_SCALE:
                    item.update(
                        field="scale", perUnit=[float(v * units[number - 1]) for v in fdt.scale_def]
                    )
                else:
                    continue
                entry.setdefault("transforms", []).append(item)
            if not entry["morphs"]:
                del entry["morphs"]
            faps[str(number)] = entry
        face_part = {
            "fapu": {
                "IRISD": fapu.irisd,
                "ES": fapu.es,
                "ENS": fapu.ens,
                "MNS": fapu.mns,
                "MW": fapu.mw,
                "AU": fapu.au,
            },
            "transforms": {name: node for name, node in b.face_transforms.items()},
            "faps": faps,
        }
    baps: dict[str, Any] = {}
    if presentation.body is not None:
        skeleton = body_skeleton(presentation.body)
        for number, dof in sorted(skeleton.dofs.items()):
            info: dict[str, Any] = {
                "name": bap(number).name,
                "joint": dof.joint,
                "node": b.joints[dof.joint],
                "kind": dof.kind,
                "axis": [float(v) for v in dof.axis],
            }
            if dof.kind == "rotation":
                info["radiansPerUnit"] = ANGLE_UNIT
            else:
                info["metresPerUnit"] = TRANSLATION_UNIT
            baps[str(number)] = info
    result: dict[str, Any] = {"version": MAP_VERSION}
    if sampled is not None:
        result["frameRate"] = sampled.fps
    if face is not None:
        result["face"] = face_part
    if presentation.body is not None:
        result["body"] = {"jointOrder": AXIS_ORDER, "root": skeleton.joints[0].name, "baps": baps}
        if presentation.body.tables:
            tables = _body_table_map(b, presentation.body)
            driven: dict[int, list[int]] = {}
            for k, entry in enumerate(tables):
                for number in entry["baps"]:
                    driven.setdefault(number, []).append(k)
            result["body"]["bodyDefTables"] = tables
            result["body"]["bapTables"] = {str(n): driven[n] for n in sorted(driven)}
    return result


def _body_table_map(b: _Builder, body: BodyModel) -> list[dict[str, Any]]:
    """extras.mp4fba.body.bodyDefTables: per table, the BAPs, keys and morph targets."""
    tables = []
    first = 0
    for table in body.tables:
        keys = len(table.combinations)
        tables.append(
            {
                "node": b.body_node,
                "mesh": table.mesh,
                "baps": [int(v) for v in table.bap_ids],
                "keys": [[float(v) for v in row] for row in table.combinations],
                "targets": list(range(first, first + keys)),
            }
        )
        first += keys
    return tables


# ---------------------------------------------------------------- entry point


def export_glb(presentation: Presentation, sampled: Sampled | None = None) -> bytes:
    """The presentation's avatar (and sampled animation) as GLB bytes."""
    face, body = presentation.face, presentation.body
    if face is None and body is None:
        raise Mp4fbaError("there is no face and no body to export")
    gltf = gl.GLTF2(asset=gl.Asset(generator=GENERATOR, version="2.0"))
    b = _Builder(gltf, _Buffer(gltf))
    gltf.materials.append(
        gl.Material(
            name="skin",
            pbrMetallicRoughness=gl.PbrMetallicRoughness(
                baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0, roughnessFactor=0.7
            ),
        )
    )
    figure = Figure(face, body)
    units = FaceDeformer(face).units if face is not None else np.zeros(NUM_FAPS)
    roots: list[int] = []
    if body is not None:
        joint_root, body_node = _add_body(b, body, figure.rest_normals[figure.n_face_meshes :])
        roots += [joint_root, body_node]
    if face is not None:
        skull = body_skeleton(body).joint(FACE_ON_BODY_JOINT).center if body else np.zeros(3)
        face_root = _add_face(b, face, units, figure.face_offset - skull)
        if body is not None:
            b.child(b.joints[FACE_ON_BODY_JOINT], face_root)
        else:
            roots.append(face_root)
    gltf.scenes.append(gl.Scene(name="avatar", nodes=roots))
    gltf.scene = 0
    if sampled is not None and sampled.n_frames:
        channels = _Channels(b, sampled.times)
        if face is not None and sampled.faps is not None:
            _animate_face(channels, b, face, units, sampled.faps)
        if body is not None and sampled.baps is not None:
            _animate_body(channels, b, body, sampled.baps)
        if channels.animation.channels:
            gltf.animations.append(channels.animation)
    gltf.extras = {"mp4fba": _fba_map(b, presentation, units, sampled)}
    blob = b.buffer.blob()
    gltf.buffers.append(gl.Buffer(byteLength=len(blob)))
    return _glb(gltf, blob)


def _glb(gltf: gl.GLTF2, blob: bytes) -> bytes:
    """GLB container: header, JSON chunk (space padded), BIN chunk (zero padded)."""
    text = gltf.gltf_to_json(separators=(",", ":"), indent=None).encode("utf-8")
    text += b" " * (-len(text) % 4)
    length = 12 + 8 + len(text) + 8 + len(blob)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, length),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(blob), b"BIN\0"),
            blob,
        ]
    )


def glb_json(data: bytes) -> dict[str, Any]:
    """The JSON chunk of GLB bytes (for reports and tests)."""
    (size,) = struct.unpack_from("<I", data, 12)
    result: dict[str, Any] = json.loads(data[20 : 20 + size])
    return result
