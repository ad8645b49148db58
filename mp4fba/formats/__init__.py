"""Animation file formats: ASCII .fap and .bap files (and which one a file is)."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.formats._ascii import ParsedFile, kept_lines, load_source
from mp4fba.formats.bapfile import (
    BAP_UNITS,
    bap_from_source,
    format_bap,
    parse_bap,
    read_bap,
    write_bap,
)
from mp4fba.formats.fapfile import fap_from_source, format_fap, parse_fap, read_fap, write_fap

ANIMATION_KINDS = ("fap", "bap")


def animation_kind(path: str | os.PathLike[str], text: str | None = None) -> str:
    """ "fap" or "bap": by the extension, else by the header version (2.x / 3.x) or mask length."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix in ANIMATION_KINDS:
        return suffix
    if text is None:
        text = load_source(path, None, str(path)).text
    lines = [line.split() for _, line in itertools.islice(kept_lines(text), 2)]
    if lines and lines[0] and lines[0][0].startswith("2."):
        return "fap"
    if lines and lines[0] and lines[0][0].startswith("3."):
        return "bap"
    if len(lines) == 2 and len(lines[1]) in (68, 69):
        return "fap"
    if len(lines) == 2 and len(lines[1]) in (186, 296):
        return "bap"
    raise Mp4fbaError(
        "cannot tell whether this is a .fap or a .bap file: name it .fap or .bap", file=str(path)
    )


def parse_animation(path: str | os.PathLike[str], *, bap_units: str = "rad1e5") -> ParsedFile:
    """Read a .fap or .bap file (by extension, else by content), with its warnings."""
    source = load_source(path, None, str(path))
    if animation_kind(path, source.text) == "fap":
        return fap_from_source(source)
    return bap_from_source(source, bap_units)


def read_animation(path: str | os.PathLike[str], *, bap_units: str = "rad1e5") -> Track:
    """Read a .fap or .bap file into a track (by extension, else by content)."""
    return parse_animation(path, bap_units=bap_units).track


__all__ = [
    "ANIMATION_KINDS",
    "BAP_UNITS",
    "ParsedFile",
    "animation_kind",
    "format_bap",
    "format_fap",
    "parse_animation",
    "parse_bap",
    "parse_fap",
    "read_animation",
    "read_bap",
    "read_fap",
    "write_bap",
    "write_fap",
]
