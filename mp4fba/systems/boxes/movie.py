"""Movie and track structure boxes (14496-12 §8.2-8.6): moov, mvhd, iods, trak, tkhd, tref, edts."""

from __future__ import annotations

from construct import (
    Adapter,
    Array,
    Bytes,
    Default,
    GreedyBytes,
    GreedyRange,
    IfThenElse,
    Int16sb,
    Int16ub,
    Int32sb,
    Int32ub,
    Int64ub,
    Struct,
    this,
)

from mp4fba.systems import descriptors
from mp4fba.systems.boxes.base import FullBox, NumpyTable, register

UNITY_MATRIX = [0x00010000, 0, 0, 0, 0x00010000, 0, 0, 0, 0x40000000]


# times and durations are 64-bit in version 1 of mvhd/tkhd/mdhd
Time = IfThenElse(this.version == 1, Int64ub, Int32ub)


# §8.2.2 MovieHeaderBox
MovieHeaderBox = Struct(
    *FullBox,
    "creation_time" / Default(Time, 0),
    "modification_time" / Default(Time, 0),
    "timescale" / Int32ub,
    "duration" / Time,
    "rate" / Default(Int32sb, 0x00010000),  # 16.16
    "volume" / Default(Int16sb, 0x0100),  # 8.8
    "reserved" / Default(Bytes(10), bytes(10)),
    "matrix" / Default(Array(9, Int32sb), UNITY_MATRIX),
    "pre_defined" / Default(Bytes(24), bytes(24)),
    "next_track_ID" / Int32ub,
)

# §8.3.2 TrackHeaderBox
TrackHeaderBox = Struct(
    *FullBox,
    "creation_time" / Default(Time, 0),
    "modification_time" / Default(Time, 0),
    "track_ID" / Int32ub,
    "reserved1" / Default(Int32ub, 0),
    "duration" / Time,
    "reserved2" / Default(Bytes(8), bytes(8)),
    "layer" / Default(Int16sb, 0),
    "alternate_group" / Default(Int16sb, 0),
    "volume" / Default(Int16sb, 0),
    "reserved3" / Default(Int16ub, 0),
    "matrix" / Default(Array(9, Int32sb), UNITY_MATRIX),
    "width" / Default(Int32ub, 0),  # 16.16
    "height" / Default(Int32ub, 0),
)

# §8.3.3 TrackReferenceTypeBox (mpod, dpnd, sync, ... inside tref)
TrackReferenceTypeBox = Struct("track_IDs" / GreedyRange(Int32ub))

# §8.6.6 EditListBox
EditListBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "entries"
    / NumpyTable(
        this.entry_count,
        lambda ctx: [
            ("segment_duration", ">u8" if ctx.version == 1 else ">u4"),
            ("media_time", ">i8" if ctx.version == 1 else ">i4"),
            ("media_rate_integer", ">i2"),
            ("media_rate_fraction", ">i2"),
        ],
    ),
)


class DescriptorAdapter(Adapter):  # type: ignore[misc]
    """The rest of the box as one 14496-1 descriptor (object, not bytes)."""

    def _decode(self, obj: bytes, context: object, path: str) -> descriptors.Descriptor:
        return descriptors.parse_descriptor(obj)

    def _encode(self, obj: descriptors.Descriptor, context: object, path: str) -> bytes:
        return descriptors.build_descriptor(obj)


# 14496-14 §3.1.2 ObjectDescriptorBox: FullBox + MP4_IOD
ObjectDescriptorBox = Struct(*FullBox, "OD" / DescriptorAdapter(GreedyBytes))

for _container in ("moov", "trak", "tref", "edts"):
    register(_container, None, has_children=True)
register("mvhd", MovieHeaderBox)
register("tkhd", TrackHeaderBox)
register("elst", EditListBox)
register("iods", ObjectDescriptorBox)
# 14496-12 §8.3.3.3 / 14496-14 §3.1.3 reference types
for _reference in ("mpod", "dpnd", "sync", "ipir", "hint", "cdsc", "font", "vdep", "subt"):
    register(_reference, TrackReferenceTypeBox)
