"""Input files: read whole within a size limit, and tell which kind of file the bytes are.

The counterpart of `mp4fba.outputs`: every reader of a named file goes through `read_input`,
so a missing file, a directory or an oversized file is one sentence naming the file.
"""

from __future__ import annotations

import mmap
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

from mp4fba.errors import Mp4fbaError

MAX_INPUT_BYTES = 1 << 31  # 2 GiB: larger inputs are refused before they are read

BIFS_FILE_MAGIC = b"MP4FBIFS"  # the .bifs container (bifs.codec.container, docs/decisions.md)
# fba_object_start_code and the earlier streams' object start code: mp4fba.fba.syntax's
# OBJECT_START_CODES as bytes (a test says so; this layer cannot import the codec)
FBA_START_CODES = (b"\x00\x00\x01\xba", b"\x00\x00\x01\x01")
MP4_TOP_BOXES = (b"ftyp", b"moov", b"mdat", b"free", b"skip", b"wide")

FileKind = Literal["fba", "ttsi", "bifs", "mp4", "xml", "text"]


# What a file of each kind is, for a sentence that says what a command was given instead.
KIND_NAMES: dict[str, str] = {
    "fba": "an FBA stream (.fba)",
    "ttsi": "a .ttsi speech file",
    "bifs": "a .bifs scene file",
    "mp4": "an MP4 file",
    "xml": "an XML document",
    "text": "a text file (.fap, .bap or .bvh)",
}


def looks_like(data: Any) -> str:
    """What a file (its bytes, or the first of them) looks like, as the end of a sentence."""
    head = bytes(data[:SNIFF_BYTES])
    if not head:
        return "the file is empty"
    name = recognised(head)
    return (
        f"it looks like {name}"
        if name
        else f"its first bytes ({head[:4].hex(' ').upper()}) begin none of them"
    )


def recognised(data: Any) -> str | None:
    """The kind a file's first bytes look like (a KIND_NAMES entry), None when they are none
    we know and not text either."""
    head = bytes(data[:SNIFF_BYTES])
    kind = sniff_kind(head)
    return KIND_NAMES[kind] if head and (kind != "text" or _is_text(head)) else None


def _is_text(head: bytes) -> bool:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as error:
        text = head[: error.start].decode("utf-8")
        if len(head) - error.start > 3:  # not just a character cut at the end
            return False
    return all(c.isprintable() or c in "\t\r\n" for c in text)


def read_input(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES) -> bytes:
    """Read a whole input file, refusing missing files, folders and files over `limit` bytes."""
    file = Path(path)
    try:
        if file.is_dir():
            raise Mp4fbaError("this is a folder, not a file", file=str(file))
        size = file.stat().st_size
        if size > limit:
            raise Mp4fbaError(
                f"the input is {size} bytes, more than the {limit} this command reads",
                file=str(file),
            )
        return file.read_bytes()
    except OSError as error:
        raise Mp4fbaError(f"cannot open the input: {error.strerror}", file=str(file)) from None


SNIFF_BYTES = 512  # what sniff_kind looks at


def sniff_file(path: str | os.PathLike[str]) -> FileKind:
    """The kind of the file at `path` by its first bytes (see `sniff_kind`), without reading
    the rest; a missing file or a folder is the project's error naming it."""
    file = Path(path)
    try:
        if file.is_dir():
            raise Mp4fbaError("this is a folder, not a file", file=str(file))
        with open(file, "rb") as handle:
            return sniff_kind(handle.read(SNIFF_BYTES))
    except OSError as error:
        raise Mp4fbaError(f"cannot open the input: {error.strerror}", file=str(file)) from None


def sniff_kind(data: bytes) -> FileKind:
    """Tell an FBA elementary stream ("fba"), a .ttsi file ("ttsi"), a .bifs file ("bifs"), an
    MP4 file ("mp4"), an XMT-A document ("xml") or a text .fap/.bap file ("text") apart."""
    if data[:4] in FBA_START_CODES:
        return "fba"
    if data[:4] == b"TTSI":
        return "ttsi"
    if data[:8] == BIFS_FILE_MAGIC:
        return "bifs"
    if len(data) >= 8 and data[4:8] in MP4_TOP_BOXES:
        return "mp4"
    head = data[:SNIFF_BYTES].lstrip()
    if head.startswith(b"<"):
        return "xml"
    return "text"


# Suffixes that name a binary stream, whose reader says best what is wrong with such a file.
STREAM_SUFFIXES: dict[str, FileKind] = {
    ".fba": "fba",
    ".mp4": "mp4",
    ".m4v": "mp4",
    ".m4a": "mp4",
    ".mov": "mp4",
    ".3gp": "mp4",
}


def kind_or_suffix(path: str | os.PathLike[str], kind: FileKind) -> FileKind:
    """`kind` (from the content), except that a file named as an FBA stream or an MP4 file
    whose content is not recognised is taken for what its name says, so that reading it says
    what is wrong with it (not that it is neither a .fap nor a .bap)."""
    if kind == "text":
        return STREAM_SUFFIXES.get(Path(path).suffix.lower(), kind)
    return kind


def map_file(path: str | os.PathLike[str]) -> Any:
    """The file at `path` as a read-only mmap (b"" when empty): pages are read when touched, so
    walking the boxes of a file of any size takes memory for the boxes, not for the file."""
    try:
        with open(path, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            return mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    except IsADirectoryError:
        raise Mp4fbaError("this is a folder, not a file", file=str(path)) from None
    except OSError as error:
        raise Mp4fbaError(f"cannot open the input: {error.strerror}", file=str(path)) from None
    except ValueError as error:  # not a regular file (a pipe)
        raise Mp4fbaError(f"cannot map the input: {error}", file=str(path)) from None


def read_input_or_map(path: str | os.PathLike[str]) -> Any:
    """An MP4 input as a read-only memory map (any size; memory does not grow with the file),
    any other input read whole by `read_input`."""
    if Path(path).is_dir():
        return read_input(path)  # its sentence says it is a folder
    try:
        with open(path, "rb") as handle:
            head = handle.read(512)
    except OSError as error:
        raise Mp4fbaError(f"cannot open the input: {error.strerror}", file=str(path)) from None
    if sniff_kind(head) == "mp4":
        return map_file(path)
    return read_input(path)


def print_warnings(warnings: Iterable[Mp4fbaError]) -> None:
    """A lenient reader's warnings on standard error, one line each, with their place."""
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
