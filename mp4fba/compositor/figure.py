"""A face and/or a body as one triangle soup for the renderer, posed frame by frame."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mp4fba.compositor.avatar import default_face
from mp4fba.compositor.body import BodyPoser
from mp4fba.compositor.face import FaceDeformer, FacePose
from mp4fba.compositor.model import BodyModel, FaceModel, Mesh
from mp4fba.compositor.render import corner_columns, summed_normals, unit_rows, vertex_normals
from mp4fba.compositor.skinning import Influences, blend, smooth_weights
from mp4fba.errors import Mp4fbaError

FACE_ON_BODY_JOINT = "skullbase"


@dataclass(eq=False)
class FigurePose:
    """One frame before skinning: points and normals in their rest place, and the palette of
    4x4 matrices (body joints, then face transforms) that ``Figure.influences`` blend."""

    points: np.ndarray
    normals: np.ndarray
    palette: np.ndarray


def has_head(body: BodyModel) -> bool:
    """Whether a body has a segment of its own on the head joint (``skullbase``)."""
    return any(segment.joint == FACE_ON_BODY_JOINT for segment in body.segments)


class Figure:
    """The meshes of a face (deformed by FAPs) and a body (posed by BAPs) in one point array.

    A body without a head of its own (no segment on ``skullbase``) and no face carries the
    default face, at rest unless FAPs come."""

    def __init__(self, face: FaceModel | None, body: BodyModel | None) -> None:
        if face is None and body is None:
            raise Mp4fbaError("there is nothing to draw: the scene has neither a face nor a body")
        if face is None and body is not None and not has_head(body):
            face = default_face()
        self.face, self.body = face, body
        self.deformer = FaceDeformer(face) if face is not None else None
        self.poser = BodyPoser(body) if body is not None else None
        meshes = (list(face.meshes) if face else []) + (
            [s.mesh for s in body.segments] if body else []
        )
        offsets = np.cumsum([0] + [len(m.points) for m in meshes])
        self.offsets = offsets
        self.triangles = np.concatenate([m.triangles + offsets[i] for i, m in enumerate(meshes)])
        self.colors = np.concatenate([m.colors for m in meshes])
        self.n_face_meshes = len(face.meshes) if face else 0
        self.meshes = meshes
        self.rest_normals = [vertex_normals(m.points, m.triangles) for m in meshes]
        self._touching: dict[int, np.ndarray] = {}  # FaceDefMesh id -> triangles using its vertices
        # (mesh, FaceDefMesh ids) -> the vertices they move and the triangles touching them
        self._moving: dict[tuple[object, ...], tuple[np.ndarray, tuple[np.ndarray, ...]]] = {}
        if face is not None:
            for table in [*face.tables.values(), *face.high_level_tables.values()]:
                for fdm in table.meshes:
                    tris = face.mesh(fdm.mesh).triangles
                    moving = np.zeros(len(face.mesh(fdm.mesh).points), bool)
                    moving[fdm.coord_index] = True
                    self._touching[id(fdm)] = np.nonzero(moving[tris].any(axis=1))[0]
        self.face_offset = np.zeros(3)
        self._rest_face_points: np.ndarray | None = None
        # the palette: the body's joints, then the face's root and transforms
        self.joint_slots = (
            {j.name: k for k, j in enumerate(self.poser.skeleton.joints)} if self.poser else {}
        )
        face_names = ["", *(t.name for t in face.transforms)] if face is not None else []
        self.face_slots = {name: len(self.joint_slots) + k for k, name in enumerate(face_names)}
        self.palette_size = max(len(self.joint_slots) + len(self.face_slots), 1)
        self.body_influences = (
            smooth_weights(body, self.poser.skeleton, self.joint_slots)
            if body is not None and self.poser is not None
            else None
        )
        parts = [
            Influences.rigid(np.full(len(m.points), self.face_slots[m.parent]))
            for m in meshes[: self.n_face_meshes]
        ]
        self.influences = Influences.concatenate(
            parts + ([self.body_influences] if self.body_influences is not None else [])
        )
        self._points = np.concatenate([m.points for m in meshes])
        self._point_normals = np.concatenate(self.rest_normals)
        self._changed: set[int] = set()
        if face is not None and body is not None:
            skull = self.poser.skeleton.joint(FACE_ON_BODY_JOINT).center  # type: ignore[union-attr]
            self.face_offset = skull - face.feature_points.get("7.1", skull)

    def mesh_slice(self, name: str) -> slice:
        """Where the points of the mesh called `name` are in the figure's point array."""
        for k, mesh in enumerate(self.meshes):
            if mesh.name == name:
                return slice(int(self.offsets[k]), int(self.offsets[k + 1]))
        raise Mp4fbaError(f"the figure has no mesh called {name}")

    @property
    def n_points(self) -> int:
        """Number of points drawn."""
        return int(self.offsets[-1])

    def points(
        self,
        fap_amplitudes: np.ndarray | None,
        bap_values: np.ndarray | None,
        bap_mask: np.ndarray | None = None,
    ) -> np.ndarray:
        """All points for one frame (FAP amplitudes: 68 values; BAP values: 296)."""
        return self.points_and_normals(fap_amplitudes, bap_values, bap_mask)[0]

    def points_and_normals(
        self,
        fap_amplitudes: np.ndarray | None,
        bap_values: np.ndarray | None,
        bap_mask: np.ndarray | None = None,
        high_level: Sequence[tuple[int, int, float]] = (),
    ) -> tuple[np.ndarray, np.ndarray]:
        """All points and vertex normals for one frame, posed on the CPU (the renderer poses
        ``pose`` on the GPU the same way); `high_level`: visemes/expressions shown through the
        face's own tables (``FaceDeformer.deform``)."""
        return self.posed(self.pose(fap_amplitudes, bap_values, bap_mask, high_level))

    def pose(
        self,
        fap_amplitudes: np.ndarray | None,
        bap_values: np.ndarray | None,
        bap_mask: np.ndarray | None = None,
        high_level: Sequence[tuple[int, int, float]] = (),
    ) -> FigurePose:
        """One frame before skinning: every point and normal in its rest place (face meshes
        deformed by their FaceDefTables in the face frame, body segments displaced by their
        BodyDefTables) and the palette that poses them (normals recomputed only where
        deformed). The arrays are the figure's own, overwritten by the next frame."""
        palette = np.tile(np.eye(4), (self.palette_size, 1, 1))
        matrices = None
        if self.poser is not None:
            values = np.zeros(296) if bap_values is None else bap_values
            matrices = self.poser.matrices(values, bap_mask)
            for name, slot in self.joint_slots.items():
                palette[slot] = matrices[name]
        changed: set[int] = set()
        if self.face is not None and self.deformer is not None:
            face_pose: FacePose = self.deformer.deform(
                np.zeros(68) if fap_amplitudes is None else fap_amplitudes, high_level
            )
            place = np.eye(4)
            place[:3, 3] = self.face_offset
            if matrices is not None:
                place = matrices[FACE_ON_BODY_JOINT] @ place
            palette[self.face_slots[""]] = place
            for name, matrix in face_pose.matrices.items():
                palette[self.face_slots[name]] = place @ matrix
            for k, mesh in enumerate(self.face.meshes):
                if mesh.name in face_pose.moved:
                    local = face_pose.points[mesh.name]
                    self._write(k, local, self._normals(mesh, local, face_pose, k))
                    changed.add(k)
        if self.poser is not None and self.poser.deformed_meshes:
            first = self.n_face_meshes
            local_points = self.poser.local_points(bap_values, bap_mask)
            for k, segment in enumerate(self.body.segments):  # type: ignore[union-attr]
                if segment.mesh.name in self.poser.deformed_meshes:
                    local = local_points[k]
                    self._write(first + k, local, vertex_normals(local, segment.mesh.triangles))
                    changed.add(first + k)
        for k in self._changed - changed:  # back to rest
            self._write(k, self.meshes[k].points, self.rest_normals[k])
        self._changed = changed
        return FigurePose(self._points, self._point_normals, palette)

    def _write(self, k: int, points: np.ndarray, normals: np.ndarray) -> None:
        where = slice(int(self.offsets[k]), int(self.offsets[k + 1]))
        self._points[where], self._point_normals[where] = points, normals

    def posed(self, pose: FigurePose) -> tuple[np.ndarray, np.ndarray]:
        """The points and normals of a frame after skinning, on the CPU: face meshes follow
        their transform, body vertices blend their joints (``skinning.blend``)."""
        points = np.empty_like(pose.points)
        normals = np.empty_like(pose.normals)
        for k, mesh in enumerate(self.meshes[: self.n_face_meshes]):
            where = slice(int(self.offsets[k]), int(self.offsets[k + 1]))
            m = pose.palette[self.face_slots[mesh.parent]]
            points[where] = pose.points[where] @ m[:3, :3].T + m[:3, 3]
            normals[where] = pose.normals[where] @ m[:3, :3].T
        if self.body_influences is not None:
            body = slice(int(self.offsets[self.n_face_meshes]), None)
            points[body], normals[body] = blend(
                pose.points[body], pose.normals[body], self.body_influences, pose.palette
            )
        return points, normals

    def _normals(self, mesh: Mesh, points: np.ndarray, pose: FacePose, k: int) -> np.ndarray:
        """Vertex normals after a deformation, recomputed only for the vertices that moved."""
        tables = [fdm for fdm in pose.active if fdm.mesh == mesh.name]
        key = (mesh.name, *(id(fdm) for fdm in tables))
        if key not in self._moving:  # the same tables move the face frame after frame
            if len(self._moving) > 256:
                self._moving.clear()
            vertices = np.unique(np.concatenate([fdm.coord_index for fdm in tables]))
            touching = np.unique(np.concatenate([self._touching[id(fdm)] for fdm in tables]))
            self._moving[key] = (vertices, corner_columns(mesh.triangles[touching]))
        vertices, columns = self._moving[key]
        if len(vertices) > len(points) * 9 // 10:
            return vertex_normals(points, mesh.triangles)
        normals = self.rest_normals[k].copy()
        normals[vertices] = unit_rows(summed_normals(points, columns)[vertices])
        return normals

    def points_with_rest_face(
        self, bap_values: np.ndarray | None, bap_mask: np.ndarray | None = None
    ) -> np.ndarray:
        """All points for a BAP frame with the face at rest (fast: no FaceDefTable is applied)."""
        parts: list[np.ndarray] = []
        matrices = None
        if self.poser is not None:
            values = np.zeros(296) if bap_values is None else bap_values
            matrices = self.poser.matrices(values, bap_mask)
        if self.face is not None:
            place = np.eye(4)
            place[:3, 3] = self.face_offset
            if matrices is not None:
                place = matrices[FACE_ON_BODY_JOINT] @ place
            parts.append(self._rest_face() @ place[:3, :3].T + place[:3, 3])
        if self.poser is not None and matrices is not None and self.body_influences is not None:
            palette = np.tile(np.eye(4), (self.palette_size, 1, 1))
            for name, slot in self.joint_slots.items():
                palette[slot] = matrices[name]
            rest = np.concatenate(self.poser.local_points(bap_values, bap_mask))
            parts.append(blend(rest, rest, self.body_influences, palette)[0])
        return np.concatenate(parts)

    def _rest_face(self) -> np.ndarray:
        """The face's points at rest, in the face's own coordinates (computed once)."""
        if self._rest_face_points is None:
            assert self.face is not None and self.deformer is not None
            pose = self.deformer.deform(np.zeros(68))
            parts = []
            for mesh in self.face.meshes:
                m = pose.matrices[mesh.parent] if mesh.parent else np.eye(4)
                parts.append(pose.points[mesh.name] @ m[:3, :3].T + m[:3, 3])
            self._rest_face_points = np.concatenate(parts)
        return self._rest_face_points

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The rest pose's bounding box."""
        points = self.points(None, None)
        return points.min(axis=0), points.max(axis=0)
