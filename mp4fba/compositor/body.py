"""Body posing: the BAPs turn the H-Anim skeleton (``mp4fba.body.skeleton``), the segments'
vertices follow their joints' matrices blended (``skinning.py``); BodyDefTables first displace
segment vertices (in the segment's own coordinates)."""

from __future__ import annotations

import numpy as np

from mp4fba.body.skeleton import SKELETON, Skeleton
from mp4fba.compositor.model import BodyDefTable, BodyModel
from mp4fba.errors import Mp4fbaError


class BodyPoser:
    """Poses a body model's segments for BAP frames (1e-5 rad; root translations in mm)."""

    def __init__(self, model: BodyModel, skeleton: Skeleton = SKELETON) -> None:
        self.model = model
        full = skeleton.with_centers(model.centers) if model.centers else skeleton
        for segment in model.segments:
            if segment.joint not in full:
                raise Mp4fbaError(
                    f"body segment {segment.mesh.name} is bound to an unknown joint {segment.joint}"
                )
        self.skeleton = _needed_joints(full, {s.joint for s in model.segments} | {"skullbase"})
        self._cache: tuple[bytes, dict[str, np.ndarray]] | None = None
        self._segment_index = {s.mesh.name: k for k, s in enumerate(model.segments)}
        self.deformed_meshes = {table.mesh for table in model.tables}  # their normals change

    def matrices(
        self, bap_values: np.ndarray, mask: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """World 4x4 matrix of every joint for one BAP frame."""
        values = np.asarray(bap_values, np.float64)
        key = values.tobytes() + (b"" if mask is None else np.asarray(mask, bool).tobytes())
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self.skeleton.pose(values, mask))
        return self._cache[1]

    def local_points(
        self, bap_values: np.ndarray | None, mask: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """Each segment's points before posing: its mesh, displaced by its BodyDefTables
        (BAPs the mask leaves out count as 0)."""
        points = [segment.mesh.points for segment in self.model.segments]
        if bap_values is None or not self.model.tables:
            return points
        values = np.asarray(bap_values, np.float64).reshape(-1)
        if mask is not None:
            values = np.where(np.asarray(mask, bool).reshape(-1), values, 0.0)
        for table in self.model.tables:
            k = self._segment_index[table.mesh]
            if points[k] is self.model.segments[k].mesh.points:
                points[k] = points[k].copy()
            points[k][table.vertex_ids] += table_displacement(table, values)
        return points


def table_displacement(table: BodyDefTable, bap_values: np.ndarray) -> np.ndarray:
    """The displacements (len(vertex_ids), 3) a BodyDefTable gives for one BAP frame: its keys'
    displacements weighted by ``key_weights``."""
    return np.asarray(np.tensordot(key_weights(table, bap_values), table.displacements, axes=1))


def key_weights(table: BodyDefTable, bap_values: np.ndarray) -> np.ndarray:
    """The weight of each key of a BodyDefTable for one BAP frame (they sum to 1).

    The keys are a polyline in the space of its BAPs' values; the frame's values (BAPs not
    sent are 0) go to the nearest point of it (the first piece of the nearest), at t along that
    piece: its two keys weigh 1 - t and t, the others 0. With one BAP the displacement is
    piecewise linear in its value, held at the first and last keys beyond them.
    """
    values = np.zeros(len(table.bap_ids))
    known = table.bap_ids <= len(bap_values)
    values[known] = bap_values[table.bap_ids[known] - 1]
    starts, ends = table.combinations[:-1], table.combinations[1:]
    steps = ends - starts
    lengths = np.einsum("ij,ij->i", steps, steps)
    along = np.einsum("ij,ij->i", values - starts, steps) / np.where(lengths > 0, lengths, 1.0)
    along = np.clip(along, 0.0, 1.0)
    nearest = starts + along[:, None] * steps
    piece = int(np.argmin(np.linalg.norm(nearest - values, axis=1)))
    t = float(along[piece])
    weights = np.zeros(len(table.combinations))
    weights[piece], weights[piece + 1] = 1.0 - t, t
    return weights


def _needed_joints(skeleton: Skeleton, joints: set[str]) -> Skeleton:
    """The skeleton cut down to `joints` and their ancestors (fingers without segments go)."""
    keep: set[str] = set()
    for name in joints:
        while name and name not in keep:
            keep.add(name)
            parent = skeleton.joint(name).parent
            name = parent or ""
    return Skeleton([j for j in skeleton.joints if j.name in keep], skeleton.dofs, {})
