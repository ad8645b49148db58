"""The compositor's model of a face and a body: meshes, transforms, FaceDefTables, segments.

This is the in-memory form of an FDP (feature points, face scene graph, FaceDefTables) and a
BDP (body segments bound to H-Anim joints). ``avatar.py`` builds the default one, ``scene.py``
writes it as XMT-A and reads it back from BIFS nodes. Lengths are in metres, in the face frame
(x to the face's left, y up, z out of the face) or the body frame (the same axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_BAPS, Fapu, fapu_from_feature_points

# Transform field indices (ALL index, 14496-11 node tables) that a FaceDefTransform.fieldId names.
TRANSFORM_ROTATION = 4
TRANSFORM_SCALE = 5
TRANSFORM_TRANSLATION = 7


@dataclass(eq=False)
class Texture:
    """An ImageTexture: its url as the scene gives it, its wrap modes, and its pixels once
    loaded ((height, width, 4) uint8 RGBA, top row first; None while not loaded or unusable)."""

    url: str
    repeat_s: bool = True
    repeat_t: bool = True
    image: np.ndarray | None = None


@dataclass(eq=False)
class Mesh:
    """A triangle mesh with per-vertex colours, placed under a named transform ("" = root);
    a textured mesh has a texture coordinate (s, t) per vertex and its Texture."""

    name: str
    points: np.ndarray
    triangles: np.ndarray
    colors: np.ndarray
    parent: str = ""
    uv: np.ndarray | None = None
    texture: Texture | None = None

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, np.float64).reshape(-1, 3)
        self.triangles = np.asarray(self.triangles, np.int64).reshape(-1, 3)
        self.colors = np.asarray(self.colors, np.float32).reshape(-1, 3)
        if len(self.colors) != len(self.points):
            raise Mp4fbaError(
                f"mesh {self.name} has {len(self.points)} points and {len(self.colors)} colours"
            )
        if len(self.triangles) and (
            self.triangles.min() < 0 or self.triangles.max() >= len(self.points)
        ):
            raise Mp4fbaError(
                f"mesh {self.name} has a face index outside its {len(self.points)} points"
            )
        if self.uv is not None:
            self.uv = np.asarray(self.uv, np.float64).reshape(-1, 2)
            if len(self.uv) != len(self.points):
                raise Mp4fbaError(
                    f"mesh {self.name} has {len(self.points)} points and {len(self.uv)} "
                    "texture coordinates"
                )


@dataclass(eq=False)
class Transform:
    """A VRML Transform: center, rotation (axis x y z, angle), scale, translation, parent."""

    name: str
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0, 0.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    parent: str = ""


@dataclass(eq=False)
class FaceDefMesh:
    """Vertex displacements of one mesh, piecewise linear over the FAP's interval borders."""

    mesh: str
    interval_borders: np.ndarray
    coord_index: np.ndarray
    displacements: np.ndarray  # (len(coord_index), intervals, 3), in FAPU per FAPU

    def __post_init__(self) -> None:
        self.interval_borders = np.asarray(self.interval_borders, np.int64).reshape(-1)
        self.coord_index = np.asarray(self.coord_index, np.int64).reshape(-1)
        intervals = len(self.interval_borders) - 1
        if intervals < 1 or np.any(np.diff(self.interval_borders) <= 0):
            raise Mp4fbaError(
                f"FaceDefMesh of {self.mesh}: intervalBorders must be at least two "
                "increasing values"
            )
        if not self.interval_borders[0] <= 0 <= self.interval_borders[-1]:
            raise Mp4fbaError(f"FaceDefMesh of {self.mesh}: the intervalBorders must enclose 0")
        flat = np.asarray(self.displacements, np.float64).reshape(-1)
        expected = len(self.coord_index) * intervals * 3
        if flat.size != expected:
            raise Mp4fbaError(
                f"FaceDefMesh of {self.mesh}: {len(self.coord_index)} vertices x "
                f"{intervals} intervals need {expected // 3} displacements, "
                f"not {flat.size // 3}"
            )
        self.displacements = flat.reshape(len(self.coord_index), intervals, 3)


@dataclass(eq=False)
class FaceDefTransform:
    """How a FAP changes one field of a Transform (rotation, scale or translation)."""

    transform: str
    field_id: int
    rotation_def: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0, 0.0]))
    scale_def: np.ndarray = field(default_factory=lambda: np.ones(3))
    translation_def: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(eq=False)
class FaceDefTable:
    """The FaceDefTables node of one FAP (or of one viseme/expression for FAP 1/2)."""

    fap_id: int
    high_level_select: int = 1
    meshes: list[FaceDefMesh] = field(default_factory=list)
    transforms: list[FaceDefTransform] = field(default_factory=list)


@dataclass(eq=False)
class FaceModel:
    """An FDP: feature points, the face scene graph (transforms, meshes) and FaceDefTables."""

    feature_points: dict[str, np.ndarray]
    meshes: list[Mesh]
    transforms: list[Transform]
    tables: dict[int, FaceDefTable]
    placement: Transform | None = None  # where the face sits in the scene (e.g. on a body)
    # the FDP's own tables of visemes (FAP 1) and expressions (FAP 2): (fapID, highLevelSelect)
    high_level_tables: dict[tuple[int, int], FaceDefTable] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = {t.name for t in self.transforms}
        placed: list[Mesh | Transform] = [*self.meshes, *self.transforms]
        for item in placed:
            if item.parent and item.parent not in names:
                raise Mp4fbaError(f"{item.name} is placed under an unknown transform {item.parent}")
        mesh_names = {m.name for m in self.meshes}
        for table in [*self.tables.values(), *self.high_level_tables.values()]:
            for fdm in table.meshes:
                if fdm.mesh not in mesh_names:
                    raise Mp4fbaError(
                        f"the FaceDefTable of FAP {table.fap_id} deforms an unknown mesh {fdm.mesh}"
                    )
                size = len(self.mesh(fdm.mesh).points)
                if len(fdm.coord_index) and (
                    fdm.coord_index.min() < 0 or fdm.coord_index.max() >= size
                ):
                    raise Mp4fbaError(
                        f"the FaceDefTable of FAP {table.fap_id} names a vertex "
                        f"outside mesh {fdm.mesh} ({size} points)"
                    )
            for fdt in table.transforms:
                if fdt.transform not in names:
                    raise Mp4fbaError(
                        f"the FaceDefTable of FAP {table.fap_id} moves an unknown "
                        f"transform {fdt.transform}"
                    )

    def mesh(self, name: str) -> Mesh:
        """The mesh called `name`."""
        for mesh in self.meshes:
            if mesh.name == name:
                return mesh
        raise Mp4fbaError(f"the face has no mesh called {name}")

    @property
    def fapu(self) -> Fapu:
        """The FAPU of this face, from its feature points (14496-2: distances / 1024)."""
        return fapu_from_feature_points(
            {k: tuple(map(float, v)) for k, v in self.feature_points.items()}
        )


@dataclass(eq=False)
class Segment:
    """A rigid body segment mesh that moves with one H-Anim joint."""

    joint: str
    mesh: Mesh


@dataclass(eq=False)
class BodyDefTable:
    """A BodyDefTable: displacements of some vertices of one segment mesh at key combinations
    of BAP values (numInterpolateKeys keys, each a value for every BAP of `bap_ids`), in the
    mesh's own coordinates (metres); between keys the displacement is linear."""

    mesh: str
    bap_ids: np.ndarray
    vertex_ids: np.ndarray
    combinations: np.ndarray  # (keys, len(bap_ids)) BAP values
    displacements: np.ndarray  # (keys, len(vertex_ids), 3)

    def __post_init__(self) -> None:
        self.bap_ids = np.asarray(self.bap_ids, np.int64).reshape(-1)
        self.vertex_ids = np.asarray(self.vertex_ids, np.int64).reshape(-1)
        where = f"the BodyDefTable of {self.mesh or 'an unnamed mesh'}"
        if not len(self.bap_ids) or self.bap_ids.min() < 1 or self.bap_ids.max() > NUM_BAPS:
            raise Mp4fbaError(f"{where} needs bapIDs in 1..{NUM_BAPS}, not {list(self.bap_ids)}")
        if len(self.vertex_ids) and self.vertex_ids.min() < 0:
            raise Mp4fbaError(f"{where} names a negative vertex index")
        combinations = np.asarray(self.combinations, np.float64).reshape(-1)
        if combinations.size % len(self.bap_ids) or combinations.size < 2 * len(self.bap_ids):
            raise Mp4fbaError(
                f"{where}: {combinations.size} bapCombinations values are not two or more "
                f"keys of {len(self.bap_ids)} BAP values"
            )
        self.combinations = combinations.reshape(-1, len(self.bap_ids))
        keys = len(self.combinations)
        flat = np.asarray(self.displacements, np.float64).reshape(-1)
        if flat.size != keys * len(self.vertex_ids) * 3:
            raise Mp4fbaError(
                f"{where}: {keys} keys x {len(self.vertex_ids)} vertices need "
                f"{keys * len(self.vertex_ids)} displacements, not {flat.size // 3}"
            )
        self.displacements = flat.reshape(keys, len(self.vertex_ids), 3)


@dataclass(eq=False)
class BodyModel:
    """A BDP: body segments bound to skeleton joints (default H-Anim centres unless given),
    and the BodyDefTables that deform segment meshes."""

    segments: list[Segment]
    centers: dict[str, np.ndarray] = field(default_factory=dict)
    tables: list[BodyDefTable] = field(default_factory=list)

    def __post_init__(self) -> None:
        meshes = {segment.mesh.name: segment.mesh for segment in self.segments}
        for table in self.tables:
            mesh = meshes.get(table.mesh)
            if mesh is None:
                raise Mp4fbaError(f"a BodyDefTable deforms {table.mesh}, which is no body segment")
            if len(table.vertex_ids) and table.vertex_ids.max() >= len(mesh.points):
                raise Mp4fbaError(
                    f"the BodyDefTable of {table.mesh} moves vertex {table.vertex_ids.max()} "
                    f"of a mesh of {len(mesh.points)} points"
                )
