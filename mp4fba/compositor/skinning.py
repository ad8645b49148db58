"""Smooth skinning of a body's segments on the H-Anim skeleton (linear blend skinning).

A BDP gives segments bound to joints and nothing about skin weights, so the weights are derived
from the geometry (docs/decisions.md): where a segment meets the nearest segment above it in the
skeleton, at the lower segment's own joint, vertices of both blend the two joints' transforms
over a band a little wider than the limb there. The band runs across the plane through the
joint centre whose normal bisects the directions of the two segments (from the upper segment's
centroid to the joint, from the joint to the lower segment's centroid), and it fades out beyond
about two limb radii from the joint, so knuckles side by side do not pull on each other. Both
segments use the same function of position near the joint, so their surfaces move alike there:
bending opens no gap. Each vertex keeps its four largest influences (what glTF's
JOINTS_0/WEIGHTS_0 hold).

``blend`` poses points and normals with a palette of 4x4 matrices on the CPU; the renderer's
vertex shader does the same sum (``render.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mp4fba.body.skeleton import Skeleton
from mp4fba.compositor.model import BodyModel

INFLUENCES = 4  # per vertex, as glTF's JOINTS_0/WEIGHTS_0 and the vertex shader take them
BAND = 1.25  # the blend runs over +-BAND x the limb radius across the joint's plane
REACH = (1.5, 2.5)  # x the limb radius: full blend within the first, none beyond the second


@dataclass(eq=False)
class Influences:
    """Per vertex: up to four palette slots and their weights (each row sums to 1)."""

    joints: np.ndarray  # (n, 4) int: palette slot (0 where the weight is 0)
    weights: np.ndarray  # (n, 4) float32, largest first

    @classmethod
    def rigid(cls, slots: np.ndarray) -> Influences:
        """Each vertex fully on one slot."""
        joints = np.zeros((len(slots), INFLUENCES), np.int64)
        joints[:, 0] = slots
        weights = np.zeros((len(slots), INFLUENCES), np.float32)
        weights[:, 0] = 1.0
        return cls(joints, weights)

    @classmethod
    def concatenate(cls, parts: list[Influences]) -> Influences:
        return cls(
            np.concatenate([p.joints for p in parts]), np.concatenate([p.weights for p in parts])
        )


@dataclass(frozen=True)
class _Seam:
    """Where segment `lower` meets segment `upper`: plane through `center` with `normal`
    (pointing into `lower`), limb radius `radius`."""

    upper: int
    lower: int
    center: np.ndarray
    normal: np.ndarray
    radius: float


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return fallback if norm < 1e-9 else np.asarray(v / norm)


def _seams(body: BodyModel, skeleton: Skeleton) -> list[_Seam]:
    """Every joint seam between a segment and the nearest segment above it."""
    first_segment: dict[str, int] = {}
    for k, segment in enumerate(body.segments):
        first_segment.setdefault(segment.joint, k)
    centroids = [segment.mesh.points.mean(axis=0) for segment in body.segments]
    seams = []
    for k, segment in enumerate(body.segments):
        if first_segment[segment.joint] != k:
            continue  # a joint's second mesh moves with its first
        parent = skeleton.joint(segment.joint).parent
        while parent is not None and parent not in first_segment:
            parent = skeleton.joint(parent).parent
        if parent is None:
            continue  # the topmost segment: nothing above to blend with
        upper = first_segment[parent]
        center = skeleton.joint(segment.joint).center  # the lower segment's own joint
        down = np.array([0.0, -1.0, 0.0])
        into_upper = _unit(center - centroids[upper], down)
        into_lower = _unit(centroids[k] - center, into_upper)
        normal = _unit(into_upper + into_lower, into_lower)
        radius = _limb_radius(segment.mesh.points - center, into_lower)
        seams.append(_Seam(upper, k, np.asarray(center, float), normal, radius))
    return seams


def _limb_radius(offsets: np.ndarray, axis: np.ndarray) -> float:
    """The median distance from the axis of the vertices near the joint (within two median
    radii of it along the axis)."""
    along = offsets @ axis
    radial = np.linalg.norm(offsets - along[:, None] * axis, axis=1)
    typical = max(float(np.median(radial)), 1e-3)
    near = radial[np.abs(along) < 2 * typical]
    return max(float(np.median(near)) if len(near) else typical, 1e-3)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    t = np.clip(x, 0.0, 1.0)
    return np.asarray(t * t * (3.0 - 2.0 * t))


def smooth_weights(body: BodyModel, skeleton: Skeleton, slots: dict[str, int]) -> Influences:
    """The smooth influences of every body vertex (segments in the model's order), as palette
    slots: `slots` maps a joint name to its slot."""
    sizes = [len(segment.mesh.points) for segment in body.segments]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    own = np.array([slots[segment.joint] for segment in body.segments])
    # raw weights: one column per (vertex, other slot) pair, gathered as sparse triples
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for seam in _seams(body, skeleton):
        for segment, other, into in ((seam.upper, seam.lower, 1.0), (seam.lower, seam.upper, -1.0)):
            points = body.segments[segment].mesh.points
            offset = points - seam.center
            across = into * (offset @ seam.normal) / (BAND * seam.radius)
            # the other side's share: 1/2 on the plane, 0 deep inside this segment
            share = _smoothstep((across + 1.0) / 2.0)
            distance = np.linalg.norm(offset, axis=1) / seam.radius
            reach = 1.0 - _smoothstep((distance - REACH[0]) / (REACH[1] - REACH[0]))
            weight = share * reach
            moving = np.nonzero(weight > 1e-4)[0]
            rows.append(moving + offsets[segment])
            cols.append(np.full(len(moving), own[other]))
            values.append(weight[moving])
    n = int(offsets[-1])
    vertex_slot = np.repeat(own, sizes)
    return _top_influences(
        n,
        vertex_slot,
        np.concatenate(rows or [np.zeros(0, int)]),
        np.concatenate(cols or [np.zeros(0, int)]),
        np.concatenate(values or [np.zeros(0)]),
    )


def _top_influences(
    n: int, own: np.ndarray, rows: np.ndarray, cols: np.ndarray, values: np.ndarray
) -> Influences:
    """Each vertex's own slot takes what the others leave (the others scaled down if they
    sum past 1); the four largest are kept and renormalised."""
    order = np.lexsort((cols, rows))
    rows, cols, values = rows[order], cols[order], values[order]
    # merge repeated (vertex, slot) pairs
    if len(rows):
        first = np.ones(len(rows), bool)
        first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
        groups = np.cumsum(first) - 1
        merged = np.zeros(int(groups[-1]) + 1)
        np.add.at(merged, groups, values)
        rows, cols, values = rows[first], cols[first], merged
    others = np.zeros(n)
    np.add.at(others, rows, values)
    scale = np.where(others > 1.0, 1.0 / np.maximum(others, 1e-12), 1.0)
    values = values * scale[rows]
    own_weight = 1.0 - np.minimum(others, 1.0)
    # a table of (n, slots per vertex): own first, then the others in order
    counts = np.bincount(rows, minlength=n)
    width = int(counts.max(initial=0)) + 1
    table_w = np.zeros((n, width))
    table_j = np.zeros((n, width), np.int64)
    table_w[:, 0], table_j[:, 0] = own_weight, own
    if len(rows):
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        position = np.arange(len(rows)) - starts[rows] + 1
        table_w[rows, position], table_j[rows, position] = values, cols
    best = np.argsort(-table_w, axis=1, kind="stable")[:, :INFLUENCES]
    if best.shape[1] < INFLUENCES:
        best = np.pad(best, ((0, 0), (0, INFLUENCES - best.shape[1])), constant_values=width)
        table_w = np.pad(table_w, ((0, 0), (0, 1)))
        table_j = np.pad(table_j, ((0, 0), (0, 1)))
    weights = np.take_along_axis(table_w, best, axis=1)
    joints = np.take_along_axis(table_j, best, axis=1)
    joints[weights <= 0.0] = 0
    weights = np.where(weights > 0.0, weights, 0.0)
    weights = weights / weights.sum(axis=1, keepdims=True)
    return Influences(joints, normalized_float32(weights))


def normalized_float32(weights: np.ndarray) -> np.ndarray:
    """Weights as float32 whose rows sum to 1 in float32 (the largest takes the rounding)."""
    w = np.asarray(weights, np.float32).copy()
    w[:, 0] = np.float32(1.0) - w[:, 1:].sum(axis=1, dtype=np.float32)
    return w


def blend(
    points: np.ndarray, normals: np.ndarray, influences: Influences, palette: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals posed by linear blend skinning: sum of weight x slot matrix."""
    matrices = np.einsum("nk,nkij->nij", influences.weights, palette[influences.joints])
    posed = np.einsum("nij,nj->ni", matrices[:, :3, :3], points) + matrices[:, :3, 3]
    turned = np.einsum("nij,nj->ni", matrices[:, :3, :3], normals)
    length = np.linalg.norm(turned, axis=1, keepdims=True)
    return posed, turned / np.maximum(length, 1e-12)
