"""The default face assembled: meshes, feature points, transforms (head, eyes) and
FaceDefTables, built once."""

from __future__ import annotations

from functools import lru_cache

from mp4fba.compositor.avatar_proportions import SPINE_TOP
from mp4fba.compositor.face_build import FaceBuilder
from mp4fba.compositor.face_skin import eye_center
from mp4fba.compositor.face_tables import face_tables
from mp4fba.compositor.model import FaceModel, Transform


@lru_cache(maxsize=1)
def default_face() -> FaceModel:
    """The default face (built once): meshes, feature points, transforms and FaceDefTables."""
    b = FaceBuilder()
    b.build_meshes()
    b.feature_points()
    transforms = [Transform("Head", center=SPINE_TOP.copy())]
    for side, name in ((1.0, "L"), (-1.0, "R")):
        transforms.append(Transform(f"{name}Eye", center=eye_center(side), parent="Head"))
    tables = face_tables(b)
    model = FaceModel(
        feature_points=b.points,
        meshes=list(b.meshes.values()),
        transforms=transforms,
        tables=tables,
    )
    model.bindings = b.bindings  # type: ignore[attr-defined]
    return model


def feature_point_bindings() -> dict[str, tuple[str, int]]:
    """Which mesh vertex each feature point of the default face is: name -> (mesh, index)."""
    return dict(default_face().bindings)  # type: ignore[attr-defined]
