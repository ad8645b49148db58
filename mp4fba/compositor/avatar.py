"""The project's default avatar: a face with the MPEG-4 feature points, its FaceDefTables, a body.

Everything is generated from a few proportions (no model file from elsewhere): the face's skin
(``face_skin``), meshes and feature points (``face_build``) and FaceDefTables (``face_tables``),
assembled in ``avatar_face``; the body in ``avatar_body``; colours and proportions in
``avatar_proportions``. ``python -m mp4fba.compositor.avatar`` rewrites ``data/avatar.xmt``
(face on body; ``mp4fba avatar -o DIR`` also writes the face and the body alone).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bifs.xmt import write_xmt
from mp4fba.body.skeleton import SKELETON
from mp4fba.compositor.avatar_body import FINGERS, default_body
from mp4fba.compositor.avatar_face import default_face, feature_point_bindings
from mp4fba.compositor.model import FaceModel
from mp4fba.compositor.scene_document import avatar_document
from mp4fba.outputs import write_outputs

__all__ = [
    "FINGERS",
    "default_body",
    "default_face",
    "face_on_body_offset",
    "feature_point_bindings",
    "write_avatar_scenes",
]


def face_on_body_offset(face: FaceModel) -> np.ndarray:
    """Translation that puts the face's feature point 7.1 on the skullbase joint centre."""
    return np.asarray(SKELETON.joint("skullbase").center - face.feature_points["7.1"])


def write_avatar_scenes(folder: Path, only: tuple[str, ...] | None = None) -> list[Path]:
    """Write avatar_face.xmt, avatar_body.xmt and avatar.xmt (face on body) into `folder`, all
    of them or none."""
    face, body = default_face(), default_body()
    files: list[tuple[Path, bytes | str]] = []
    for name, f, b in (
        ("avatar_face.xmt", face, None),
        ("avatar_body.xmt", None, body),
        ("avatar.xmt", face, body),
    ):
        if only is not None and name not in only:
            continue
        files.append((Path(folder) / name, write_xmt(avatar_document(f, b))))
    write_outputs(files)
    return [path for path, _ in files]


def main() -> None:
    """Regenerate the avatar XMT files in the package's data folder."""
    for path in write_avatar_scenes(Path(__file__).parent / "data", only=("avatar.xmt",)):
        print(path)


if __name__ == "__main__":
    main()
