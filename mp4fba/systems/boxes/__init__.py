"""ISO BMFF boxes: one module per family, one registry (`base.REGISTRY`) from type to grammar.

Importing this package registers every family. A new box is one grammar and one `register`
line in its family's module; boxes not registered are kept byte for byte.
"""

from mp4fba.systems.boxes import (  # noqa: F401
    file,
    fragment,
    media,
    movie,
    sample_entry,
    sample_table,
)
from mp4fba.systems.boxes.base import (
    REGISTRY,
    Box,
    BoxSpec,
    box_header,
    build_box,
    build_payload,
    make,
    read_box,
    read_boxes,
    register,
    walk,
)

__all__ = [
    "REGISTRY",
    "Box",
    "BoxSpec",
    "box_header",
    "build_box",
    "build_payload",
    "make",
    "read_box",
    "read_boxes",
    "register",
    "walk",
]
