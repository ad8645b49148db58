"""Sample table boxes (14496-12 §8.5-8.7): stbl, stts, ctts, stss, stsc, stsz, stco, co64.

Tables are numpy structured arrays, read in one go after their entry count is checked
against the bytes of the box.
"""

from __future__ import annotations

from construct import Default, If, Int8ub, Int24ub, Int32ub, Struct, Switch, this

from mp4fba.systems.boxes.base import FullBox, NumpyTable, register

# §8.6.1.2 TimeToSampleBox
TimeToSampleBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "entries" / NumpyTable(this.entry_count, [("sample_count", ">u4"), ("sample_delta", ">u4")]),
)

# §8.6.1.3 CompositionOffsetBox (version 1: signed offsets)
CompositionOffsetBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "entries"
    / NumpyTable(
        this.entry_count,
        lambda ctx: [
            ("sample_count", ">u4"),
            ("sample_offset", ">i4" if ctx.version == 1 else ">u4"),
        ],
    ),
)

# §8.6.2 SyncSampleBox
SyncSampleBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "sample_number" / NumpyTable(this.entry_count, ">u4"),
)

# §8.7.4 SampleToChunkBox
SampleToChunkBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "entries"
    / NumpyTable(
        this.entry_count,
        [("first_chunk", ">u4"), ("samples_per_chunk", ">u4"), ("sample_description_index", ">u4")],
    ),
)

# §8.7.3.2 SampleSizeBox
SampleSizeBox = Struct(
    *FullBox,
    "sample_size" / Int32ub,
    "sample_count" / Int32ub,
    "entry_size" / If(this.sample_size == 0, NumpyTable(this.sample_count, ">u4")),
)

# §8.7.3.3 CompactSampleSizeBox: 4-, 8- or 16-bit sizes (4-bit ones two to a byte, kept packed)
CompactSampleSizeBox = Struct(
    *FullBox,
    "reserved" / Default(Int24ub, 0),
    "field_size" / Int8ub,
    "sample_count" / Int32ub,
    "entry_size"
    / Switch(
        this.field_size,
        {
            4: NumpyTable((this.sample_count + 1) // 2, ">u1"),
            8: NumpyTable(this.sample_count, ">u1"),
            16: NumpyTable(this.sample_count, ">u2"),
        },
    ),
)

# §8.7.5 ChunkOffsetBox and ChunkLargeOffsetBox
ChunkOffsetBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "chunk_offset" / NumpyTable(this.entry_count, ">u4"),
)
ChunkLargeOffsetBox = Struct(
    *FullBox,
    "entry_count" / Int32ub,
    "chunk_offset" / NumpyTable(this.entry_count, ">u8"),
)

register("stbl", None, has_children=True)
register("stts", TimeToSampleBox)
register("ctts", CompositionOffsetBox)
register("stss", SyncSampleBox)
register("stsc", SampleToChunkBox)
register("stsz", SampleSizeBox)
register("stz2", CompactSampleSizeBox)
register("stco", ChunkOffsetBox)
register("co64", ChunkLargeOffsetBox)
