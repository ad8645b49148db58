"""Calibrating the default face to an FDP's feature points (an FDP that sends no mesh).

14496-1 lets a scene send only featurePointsCoord, to adapt the terminal's own face model. The
compositor warps its default face by a radial basis function (kernel r, plus an affine part)
that takes the default feature points exactly onto the given ones; every mesh point and
transform centre moves with it, the FaceDefTables stay (their displacements are in FAPU, and
the FAPU follow from the new feature points).
"""

from __future__ import annotations

import numpy as np

from mp4fba.compositor.model import FaceModel, Mesh, Transform
from mp4fba.errors import Mp4fbaError


class FeaturePointWarp:
    """The smooth map R^3 -> R^3 that sends source points onto target points."""

    def __init__(self, source: np.ndarray, target: np.ndarray) -> None:
        source, target = _merge_coincident(np.asarray(source, float), np.asarray(target, float))
        n = len(source)
        if n < 4:
            raise Mp4fbaError("calibrating a face needs at least 4 distinct feature points")
        kernel = np.linalg.norm(source[:, None] - source[None], axis=2)
        affine = np.hstack([np.ones((n, 1)), source])
        system = np.zeros((n + 4, n + 4))
        system[:n, :n], system[:n, n:], system[n:, :n] = kernel, affine, affine.T
        rhs = np.vstack([target - source, np.zeros((4, 3))])
        solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
        self.source, self.weights, self.affine = source, solution[:n], solution[n:]

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Where the points go."""
        p = np.asarray(points, float).reshape(-1, 3)
        out = np.empty_like(p)
        for start in range(0, len(p), 4096):  # bounded memory for big meshes
            chunk = p[start : start + 4096]
            kernel = np.linalg.norm(chunk[:, None] - self.source[None], axis=2)
            out[start : start + 4096] = (
                chunk
                + kernel @ self.weights
                + np.hstack([np.ones((len(chunk), 1)), chunk]) @ self.affine
            )
        return out


def _merge_coincident(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feature points that share a place in the neutral face (closed lips) become one."""
    keys = np.round(source, 7)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    merged = np.zeros((len(first), 3))
    np.add.at(merged, inverse.reshape(-1), target)
    counts = np.bincount(inverse.reshape(-1), minlength=len(first))[:, None]
    return source[first], merged / counts


def calibrate(face: FaceModel, targets: dict[str, np.ndarray]) -> FaceModel:
    """The face warped so that each feature point named in `targets` lands on its target."""
    names = [name for name in face.feature_points if name in targets]
    warp = FeaturePointWarp(
        np.array([face.feature_points[n] for n in names]), np.array([targets[n] for n in names])
    )
    meshes = [
        Mesh(m.name, warp(m.points), m.triangles, m.colors, m.parent, m.uv, m.texture)
        for m in face.meshes
    ]
    transforms = [
        Transform(
            t.name,
            warp(t.center)[0],
            t.rotation.copy(),
            t.scale.copy(),
            t.translation.copy(),
            t.parent,
        )
        for t in face.transforms
    ]
    points = {name: warp(point)[0] for name, point in face.feature_points.items()}
    points.update({name: np.asarray(targets[name], float) for name in names})
    model = FaceModel(points, meshes, transforms, face.tables, face.placement)
    bindings = getattr(face, "bindings", None)
    if bindings is not None:
        model.bindings = bindings  # type: ignore[attr-defined]
    return model
