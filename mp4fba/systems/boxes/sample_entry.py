"""Sample descriptions (14496-12 §8.5.2, 14496-14 §3.1.3): stsd, mp4s, mp4v, mp4a, esds; and
the QuickTime sound description versions 1 and 2 that ffmpeg writes in .mov files."""

from __future__ import annotations

import io
from typing import Any

from construct import (
    Bytes,
    Construct,
    Default,
    Float64b,
    GreedyBytes,
    Int16sb,
    Int16ub,
    Int32ub,
    SizeofError,
    Struct,
)

from mp4fba.systems.boxes.base import FourCC, FullBox, keep_raw_inside, register
from mp4fba.systems.boxes.movie import DescriptorAdapter

# §8.5.2.2 SampleDescriptionBox: the entries are the child boxes
SampleDescriptionBox = Struct(*FullBox, "entry_count" / Int32ub)

# §8.5.2.2 SampleEntry
SampleEntryFields = (
    "reserved" / Default(Bytes(6), bytes(6)),
    "data_reference_index" / Default(Int16ub, 1),
)
SampleEntry = Struct(*SampleEntryFields)

# 14496-14 §3.1.3 MpegSampleEntry ('mp4s'): SampleEntry + esds
MpegSampleEntry = SampleEntry

# §12.1.3 VisualSampleEntry ('mp4v' in 14496-14)
VisualSampleEntry = Struct(
    *SampleEntryFields,
    "pre_defined1" / Default(Int16ub, 0),
    "reserved1" / Default(Int16ub, 0),
    "pre_defined2" / Default(Bytes(12), bytes(12)),
    "width" / Default(Int16ub, 0),
    "height" / Default(Int16ub, 0),
    "horizresolution" / Default(Int32ub, 0x00480000),  # 72 dpi, 16.16
    "vertresolution" / Default(Int32ub, 0x00480000),
    "reserved2" / Default(Int32ub, 0),
    "frame_count" / Default(Int16ub, 1),
    "compressorname" / Default(Bytes(32), bytes(32)),
    "depth" / Default(Int16ub, 0x0018),
    "pre_defined3" / Default(Int16sb, -1),
)

# QuickTime File Format, "Sound Sample Description (Version 1)" and "(Version 2)"
QuickTimeSoundV1 = Struct(
    "samples_per_packet" / Int32ub,
    "bytes_per_packet" / Int32ub,
    "bytes_per_frame" / Int32ub,
    "bytes_per_sample" / Int32ub,
)
QuickTimeSoundV2 = Struct(
    "size_of_struct_only" / Int32ub,
    "audio_sample_rate" / Float64b,
    "num_audio_channels" / Int32ub,
    "always_7f000000" / Int32ub,
    "const_bits_per_channel" / Int32ub,
    "format_specific_flags" / Int32ub,
    "const_bytes_per_audio_packet" / Int32ub,
    "const_lpcm_frames_per_audio_packet" / Int32ub,
)


def _looks_like_a_box(head: bytes, left: int) -> bool:
    size = int.from_bytes(head[:4], "big")
    return len(head) == 8 and 8 <= size <= left and all(32 <= c < 127 for c in head[4:8])


class QuickTimeSoundExtension(Construct):  # type: ignore[misc]
    """The fields a QuickTime sound description of version 1 or 2 adds after samplerate.

    An ISO AudioSampleEntryV1 (14496-12, in an 'stsd' of version 1) also says version 1 but adds
    nothing: there a box follows at once, which the QuickTime fields never look like.
    """

    def _parse(self, stream: Any, context: Any, path: str) -> Any:
        version = context.version
        if version not in (1, 2):
            return None
        here = stream.tell()
        left = stream.seek(0, io.SEEK_END) - here
        stream.seek(here)
        head = stream.read(8)
        stream.seek(here)
        if _looks_like_a_box(head, left):
            return None
        return (QuickTimeSoundV1 if version == 1 else QuickTimeSoundV2)._parsereport(
            stream, context, path
        )

    def _build(self, obj: Any, stream: Any, context: Any, path: str) -> Any:
        if obj is not None:
            grammar = QuickTimeSoundV1 if context.version == 1 else QuickTimeSoundV2
            grammar._build(obj, stream, context, path)
        return obj

    def _sizeof(self, context: Any, path: str) -> int:
        raise SizeofError("a QuickTime sound description's size depends on its version", path=path)


# §12.2.3 AudioSampleEntry ('mp4a' in 14496-14); version, revision and vendor are the reserved
# bytes of ISO, which QuickTime uses
AudioSampleEntry = Struct(
    *SampleEntryFields,
    "version" / Default(Int16ub, 0),
    "revision_level" / Default(Int16ub, 0),
    "vendor" / Default(Bytes(4), bytes(4)),
    "channelcount" / Default(Int16ub, 2),
    "samplesize" / Default(Int16ub, 16),
    "pre_defined" / Default(Int16ub, 0),  # QuickTime: compression_id
    "reserved2" / Default(Int16ub, 0),  # QuickTime: packet_size
    "samplerate" / Default(Int32ub, 0),  # 16.16
    "quicktime" / Default(QuickTimeSoundExtension(), None),
)

# 14496-14 §3.1.2 ESDBox: FullBox + ES_Descriptor
ESDBox = Struct(*FullBox, "ES" / DescriptorAdapter(GreedyBytes))

register("stsd", SampleDescriptionBox, has_children=True)
register("mp4s", MpegSampleEntry, has_children=True)
register("mp4v", VisualSampleEntry, has_children=True)
register("mp4a", AudioSampleEntry, has_children=True)
register("esds", ESDBox)
# QuickTime: 'wave' (siDecompressionParam) holds 'frma', a 12-byte 'mp4a' atom, 'esds', a terminator
register("wave", None, has_children=True)
register("frma", Struct("data_format" / FourCC()))
keep_raw_inside("wave", "mp4a")
