"""The `.bifs` file of `mp4fba scene encode`: a BIFSConfig and timed access units in one file.

Layout (all integers big-endian; docs/decisions.md):

    magic                 8 bytes  "MP4FBIFS"
    format_version        u8       1
    objectTypeIndication  u8       1 (BIFS v1) or 2 (BIFS v2)
    config_length         u16      then config_length bytes of BIFSConfig
    unit_count            u32      then unit_count units:
        stream_type       u8       3 = scene description (BIFS), 1 = object descriptor
        time              f64      composition time in seconds (IEEE double)
        length            u32      then length bytes of the access unit

Nothing may follow the last unit; times never decrease within one stream. The reader checks
every size against the bytes present before it slices anything.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from mp4fba.errors import Mp4fbaError

MAGIC = b"MP4FBIFS"
FORMAT_VERSION = 1
SCENE_STREAM = 3
OD_STREAM = 1
_HEADER = struct.Struct(">8sBBH")
_UNIT = struct.Struct(">BdI")


@dataclass
class BifsFile:
    """What a `.bifs` file holds: OTI, BIFSConfig bytes, BIFS AUs and OD AUs (time, bytes)."""

    object_type_indication: int
    config: bytes
    access_units: list[tuple[float, bytes]]
    od_access_units: list[tuple[float, bytes]] = field(default_factory=list)


def build_bifs_file(content: BifsFile) -> bytes:
    """The bytes of a `.bifs` file."""
    if content.object_type_indication not in (1, 2):
        raise Mp4fbaError(
            f"objectTypeIndication {content.object_type_indication} is not BIFS v1 or v2"
        )
    if len(content.config) > 0xFFFF:
        raise Mp4fbaError("a BIFSConfig longer than 65535 bytes cannot be stored")
    parts = [
        _HEADER.pack(MAGIC, FORMAT_VERSION, content.object_type_indication, len(content.config)),
        content.config,
    ]
    units = [(SCENE_STREAM, t, data) for t, data in content.access_units]
    units += [(OD_STREAM, t, data) for t, data in content.od_access_units]
    parts.append(struct.pack(">I", len(units)))
    for stream, time, data in units:
        if not math.isfinite(time) or time < 0:
            raise Mp4fbaError(f"access unit time {time} is not a finite time >= 0")
        parts.append(_UNIT.pack(stream, time, len(data)))
        parts.append(bytes(data))
    return b"".join(parts)


def parse_bifs_file(data: bytes, name: str | None = None) -> BifsFile:
    """Read a `.bifs` file; every inconsistency is an Mp4fbaError with the byte offset."""

    def fail(message: str, offset: int) -> Mp4fbaError:
        return Mp4fbaError(message, file=name, byte=offset)

    if len(data) < _HEADER.size + 4:
        raise fail(f"{len(data)} bytes are too few for a .bifs file header", 0)
    magic, version, oti, config_length = _HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise fail("not a .bifs file (the first 8 bytes are not 'MP4FBIFS')", 0)
    if version != FORMAT_VERSION:
        raise fail(f".bifs format version {version} is not supported (only 1)", 8)
    if oti not in (1, 2):
        raise fail(f"objectTypeIndication {oti} is not BIFS v1 or v2", 9)
    offset = _HEADER.size
    if offset + config_length + 4 > len(data):
        raise fail(f"the BIFSConfig of {config_length} bytes runs past the end of the file", 10)
    config = data[offset : offset + config_length]
    offset += config_length
    (count,) = struct.unpack_from(">I", data, offset)
    if count * _UNIT.size > len(data) - offset - 4:
        raise fail(f"{count} access units cannot fit in the rest of the file", offset)
    offset += 4
    result = BifsFile(oti, bytes(config), [], [])
    last = {SCENE_STREAM: -math.inf, OD_STREAM: -math.inf}
    for index in range(count):
        if offset + _UNIT.size > len(data):
            raise fail(f"access unit {index + 1} header runs past the end of the file", offset)
        stream, time, length = _UNIT.unpack_from(data, offset)
        if stream not in last:
            raise fail(
                f"access unit {index + 1} has stream type {stream} (only 3 = BIFS and 1 = OD)",
                offset,
            )
        if not math.isfinite(time) or time < 0 or time < last[stream]:
            raise fail(
                f"access unit {index + 1} has time {time}, not a finite time at or "
                "after the previous unit of its stream",
                offset + 1,
            )
        last[stream] = time
        offset += _UNIT.size
        if offset + length > len(data):
            raise fail(
                f"access unit {index + 1} of {length} bytes runs past the end of the file",
                offset - 4,
            )
        unit = bytes(data[offset : offset + length])
        offset += length
        target = result.access_units if stream == SCENE_STREAM else result.od_access_units
        target.append((time, unit))
    if offset != len(data):
        raise fail(f"{len(data) - offset} bytes follow the last access unit", offset)
    return result
