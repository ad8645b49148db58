"""Movie fragment boxes (14496-12 §8.8, §8.16): mvex/mehd/trex, moof/mfhd/traf/tfhd/tfdt/trun,
mfra/tfra/mfro, sidx and styp.

The optional fields of tfhd and trun are present by their flag bits; trun's per-sample records
are one numpy structured array whose columns are the flags' fields.
"""

from __future__ import annotations

from typing import Any

from construct import (
    Array,
    BytesInteger,
    Default,
    If,
    IfThenElse,
    Int16ub,
    Int32sb,
    Int32ub,
    Int64ub,
    Struct,
    this,
)

from mp4fba.systems.boxes.base import FullBox, NumpyTable, register
from mp4fba.systems.boxes.file import FileTypeBox

# §8.8.7.1 tfhd flags
BASE_DATA_OFFSET = 0x000001
SAMPLE_DESCRIPTION_INDEX = 0x000002
DEFAULT_SAMPLE_DURATION = 0x000008
DEFAULT_SAMPLE_SIZE = 0x000010
DEFAULT_SAMPLE_FLAGS = 0x000020
DURATION_IS_EMPTY = 0x010000
DEFAULT_BASE_IS_MOOF = 0x020000

# §8.8.8.1 trun flags
DATA_OFFSET = 0x000001
FIRST_SAMPLE_FLAGS = 0x000004
SAMPLE_DURATION = 0x000100
SAMPLE_SIZE = 0x000200
SAMPLE_FLAGS = 0x000400
SAMPLE_COMPOSITION_TIME_OFFSET = 0x000800

# §8.8.3.1 sample flags: sample_depends_on = 2 (depends on no other: an I frame), or
# 1 (depends on others) with sample_is_non_sync_sample set.
SYNC_SAMPLE_FLAGS = 0x02000000
NON_SYNC_SAMPLE_FLAGS = 0x01010000
NON_SYNC_BIT = 0x00010000

U64_IN_VERSION_1 = IfThenElse(this.version == 1, Int64ub, Int32ub)


def _flag(bit: int) -> Any:
    return lambda ctx: bool(ctx.flags & bit)


def _optional(bit: int, subcon: Any) -> Any:
    """A field present when flag `bit` is set (None otherwise; may be left out when writing)."""
    return Default(If(_flag(bit), subcon), None)


# §8.8.1 MovieExtendsBox is a container; §8.8.2 MovieExtendsHeaderBox
MovieExtendsHeaderBox = Struct(*FullBox, "fragment_duration" / U64_IN_VERSION_1)

# §8.8.3 TrackExtendsBox
TrackExtendsBox = Struct(
    *FullBox,
    "track_ID" / Int32ub,
    "default_sample_description_index" / Default(Int32ub, 1),
    "default_sample_duration" / Default(Int32ub, 0),
    "default_sample_size" / Default(Int32ub, 0),
    "default_sample_flags" / Default(Int32ub, 0),
)

# §8.8.5 MovieFragmentHeaderBox
MovieFragmentHeaderBox = Struct(*FullBox, "sequence_number" / Int32ub)

# §8.8.7 TrackFragmentHeaderBox
TrackFragmentHeaderBox = Struct(
    *FullBox,
    "track_ID" / Int32ub,
    "base_data_offset" / _optional(BASE_DATA_OFFSET, Int64ub),
    "sample_description_index" / _optional(SAMPLE_DESCRIPTION_INDEX, Int32ub),
    "default_sample_duration" / _optional(DEFAULT_SAMPLE_DURATION, Int32ub),
    "default_sample_size" / _optional(DEFAULT_SAMPLE_SIZE, Int32ub),
    "default_sample_flags" / _optional(DEFAULT_SAMPLE_FLAGS, Int32ub),
)

# §8.8.12 TrackFragmentBaseMediaDecodeTimeBox
TrackFragmentDecodeTimeBox = Struct(*FullBox, "baseMediaDecodeTime" / U64_IN_VERSION_1)


def trun_dtype(flags: int, version: int) -> list[tuple[str, str]]:
    """The numpy record of one trun sample: the fields the flags say are present."""
    columns = []
    if flags & SAMPLE_DURATION:
        columns.append(("sample_duration", ">u4"))
    if flags & SAMPLE_SIZE:
        columns.append(("sample_size", ">u4"))
    if flags & SAMPLE_FLAGS:
        columns.append(("sample_flags", ">u4"))
    if flags & SAMPLE_COMPOSITION_TIME_OFFSET:
        columns.append(("sample_composition_time_offset", ">i4" if version else ">u4"))
    return columns


# §8.8.8 TrackRunBox (a trun whose flags name no per-sample field has an empty record)
TrackRunBox = Struct(
    *FullBox,
    "sample_count" / Int32ub,
    "data_offset" / _optional(DATA_OFFSET, Int32sb),
    "first_sample_flags" / _optional(FIRST_SAMPLE_FLAGS, Int32ub),
    "samples"
    / Default(
        If(
            lambda ctx: bool(trun_dtype(ctx.flags, ctx.version)),
            NumpyTable(this.sample_count, lambda ctx: trun_dtype(ctx.flags, ctx.version)),
        ),
        None,
    ),
)

# §8.8.10 TrackFragmentRandomAccessBox
TrackFragmentRandomAccessBox = Struct(
    *FullBox,
    "track_ID" / Int32ub,
    "lengths" / Int32ub,  # reserved (26) | length_size_of_traf_num, trun_num, sample_num (2 each)
    "number_of_entry" / Int32ub,
    "entries"
    / Array(
        this.number_of_entry,
        Struct(
            "time" / IfThenElse(this._.version == 1, Int64ub, Int32ub),
            "moof_offset" / IfThenElse(this._.version == 1, Int64ub, Int32ub),
            "traf_number" / BytesInteger(lambda ctx: ((ctx._.lengths >> 4) & 3) + 1),
            "trun_number" / BytesInteger(lambda ctx: ((ctx._.lengths >> 2) & 3) + 1),
            "sample_number" / BytesInteger(lambda ctx: (ctx._.lengths & 3) + 1),
        ),
    ),
)

# §8.8.11 MovieFragmentRandomAccessOffsetBox
MovieFragmentRandomAccessOffsetBox = Struct(*FullBox, "size" / Int32ub)

# §8.16.3 SegmentIndexBox: each reference is three 32-bit words
# (reference_type 1 | referenced_size 31, subsegment_duration, starts_with_SAP 1 | SAP_type 3 |
# SAP_delta_time 28)
SegmentIndexBox = Struct(
    *FullBox,
    "reference_ID" / Int32ub,
    "timescale" / Int32ub,
    "earliest_presentation_time" / U64_IN_VERSION_1,
    "first_offset" / U64_IN_VERSION_1,
    "reserved" / Default(Int16ub, 0),
    "reference_count" / Int16ub,
    "references"
    / NumpyTable(
        this.reference_count, [("reference", ">u4"), ("subsegment_duration", ">u4"), ("sap", ">u4")]
    ),
)

for _container in ("mvex", "moof", "traf", "mfra"):
    register(_container, None, has_children=True)
register("mehd", MovieExtendsHeaderBox)
register("trex", TrackExtendsBox)
register("mfhd", MovieFragmentHeaderBox)
register("tfhd", TrackFragmentHeaderBox)
register("tfdt", TrackFragmentDecodeTimeBox)
register("trun", TrackRunBox)
register("tfra", TrackFragmentRandomAccessBox)
register("mfro", MovieFragmentRandomAccessOffsetBox)
register("sidx", SegmentIndexBox)
register("styp", FileTypeBox)  # §8.16.2 SegmentTypeBox: the fields of ftyp
