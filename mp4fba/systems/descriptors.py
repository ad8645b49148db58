"""ISO/IEC 14496-1 object descriptors, ES descriptors and the OD commands of an OD stream.

Each descriptor is `tag (8) + expandable size + body` (14496-1 §7.2.2.3 / §8.3.3). The fixed
part of each body is one construct grammar named after the standard's syntax table; the
descriptors nested inside a body are read one by one with their sizes checked against the
bytes that are really there before anything is allocated. Descriptors of unknown tags are kept
as `RawDescriptor` (tag + bytes), so nothing is lost. `size_field_bytes` remembers a size field
written with more bytes than needed (0 = minimal, as GPAC writes), so files written by other
muxers (ffmpeg writes 4-byte sizes) round-trip byte for byte.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeAlias

from construct import (
    BitsInteger,
    BitStruct,
    ConstructError,
    Flag,
    GreedyBytes,
    If,
    Int8ub,
    Int16ub,
    Int24ub,
    Int32ub,
    Prefixed,
    Struct,
    this,
)

from mp4fba.bits import BitReader, BitWriter
from mp4fba.errors import Mp4fbaError

# 14496-1 Table 1 (descriptor tags); facts in ../shared/spec/systems.md §4.1.
OBJECT_DESCRIPTOR_TAG = 0x01
INITIAL_OBJECT_DESCRIPTOR_TAG = 0x02
ES_DESCRIPTOR_TAG = 0x03
DECODER_CONFIG_DESCRIPTOR_TAG = 0x04
DECODER_SPECIFIC_INFO_TAG = 0x05
SL_CONFIG_DESCRIPTOR_TAG = 0x06
ES_ID_INC_TAG = 0x0E
ES_ID_REF_TAG = 0x0F
MP4_IOD_TAG = 0x10
MP4_OD_TAG = 0x11

# OD command tags (14496-1 §7.2.2.4 / systems.md §4.1)
OBJECT_DESCRIPTOR_UPDATE_TAG = 0x01
OBJECT_DESCRIPTOR_REMOVE_TAG = 0x02
ES_DESCRIPTOR_UPDATE_TAG = 0x03
ES_DESCRIPTOR_REMOVE_TAG = 0x04

SL_PREDEFINED_CUSTOM = 0x00
SL_PREDEFINED_NULL = 0x01
SL_PREDEFINED_MP4 = 0x02

MAX_SIZE_FIELD_BYTES = 4  # 28 bits of size: 14496-1 §8.3.3 sizeOfInstance
MAX_NESTING = 64  # descriptors nest a handful of levels deep; deeper input is refused


# --- the expandable size field (14496-1 §8.3.3) -----------------------------------------------


def encode_size(size: int, width: int = 0) -> bytes:
    """The expandable size field for `size`, in `width` bytes (0: as few as possible)."""
    if not 0 <= size < 1 << 28:
        raise Mp4fbaError(f"a descriptor of {size} bytes does not fit the 28-bit size field")
    needed = max(1, (size.bit_length() + 6) // 7)
    width = width or needed
    if not needed <= width <= MAX_SIZE_FIELD_BYTES:
        raise Mp4fbaError(f"size {size} cannot be written in {width} size-field byte(s)")
    groups = [(size >> (7 * shift)) & 0x7F for shift in range(width - 1, -1, -1)]
    return bytes([g | 0x80 for g in groups[:-1]] + [groups[-1]])


# --- fixed parts of the bodies, one grammar per syntax table ---------------------------------

# 14496-1 §7.2.6.3 ObjectDescriptor (and §7.2.6.4 InitialObjectDescriptor): 16 bits of header
ObjectDescriptorHeader = BitStruct(
    "ObjectDescriptorID" / BitsInteger(10),
    "URL_Flag" / Flag,
    "reserved" / BitsInteger(5),  # 0b11111
)
InitialObjectDescriptorHeader = Struct(
    "flags"
    / BitStruct(
        "ObjectDescriptorID" / BitsInteger(10),
        "URL_Flag" / Flag,
        "includeInlineProfileLevelFlag" / Flag,
        "reserved" / BitsInteger(4),  # 0b1111
    ),
    "URLstring" / If(this.flags.URL_Flag, Prefixed(Int8ub, GreedyBytes)),
    "profiles"
    / If(
        lambda ctx: not ctx.flags.URL_Flag,
        Struct(
            "ODProfileLevelIndication" / Int8ub,
            "sceneProfileLevelIndication" / Int8ub,
            "audioProfileLevelIndication" / Int8ub,
            "visualProfileLevelIndication" / Int8ub,
            "graphicsProfileLevelIndication" / Int8ub,
        ),
    ),
)

# 14496-1 §7.2.6.5 ES_Descriptor
ESDescriptorHeader = Struct(
    "ES_ID" / Int16ub,
    "flags"
    / BitStruct(
        "streamDependenceFlag" / Flag,
        "URL_Flag" / Flag,
        "OCRstreamFlag" / Flag,
        "streamPriority" / BitsInteger(5),
    ),
    "dependsOn_ES_ID" / If(this.flags.streamDependenceFlag, Int16ub),
    "URLstring" / If(this.flags.URL_Flag, Prefixed(Int8ub, GreedyBytes)),
    "OCR_ES_ID" / If(this.flags.OCRstreamFlag, Int16ub),
)

# 14496-1 §7.2.6.6 DecoderConfigDescriptor
DecoderConfigDescriptorHeader = Struct(
    "objectTypeIndication" / Int8ub,
    "flags"
    / BitStruct(
        "streamType" / BitsInteger(6),
        "upStream" / Flag,
        "reserved" / BitsInteger(1),  # 1
    ),
    "bufferSizeDB" / Int24ub,
    "maxBitrate" / Int32ub,
    "avgBitrate" / Int32ub,
)

# 14496-1 §7.3.2.3 SLConfigDescriptor, the part present when predefined == 0
SLConfigCustom = BitStruct(
    "useAccessUnitStartFlag" / Flag,
    "useAccessUnitEndFlag" / Flag,
    "useRandomAccessPointFlag" / Flag,
    "hasRandomAccessUnitsOnlyFlag" / Flag,
    "usePaddingFlag" / Flag,
    "useTimeStampsFlag" / Flag,
    "useIdleFlag" / Flag,
    "durationFlag" / Flag,
    "timeStampResolution" / BitsInteger(32),
    "OCRResolution" / BitsInteger(32),
    "timeStampLength" / BitsInteger(8),
    "OCRLength" / BitsInteger(8),
    "AU_Length" / BitsInteger(8),
    "instantBitrateLength" / BitsInteger(8),
    "degradationPriorityLength" / BitsInteger(4),
    "AU_seqNumLength" / BitsInteger(5),
    "packetSeqNumLength" / BitsInteger(5),
    "reserved" / BitsInteger(2),  # 0b11
)
SLConfigDuration = Struct(
    "timeScale" / Int32ub,
    "accessUnitDuration" / Int16ub,
    "compositionUnitDuration" / Int16ub,
)

ESIDInc = Struct("Track_ID" / Int32ub)  # 14496-14 §3.1.2.1
ESIDRef = Struct("ref_index" / Int16ub)  # 14496-14 §3.1.2.2

# --- the dataclasses ----------------------------------------------------------------------------


@dataclass
class _Sized:
    """Remembers the width of the size field read (0 = minimal)."""

    size_field_bytes: int = field(default=0, kw_only=True)


@dataclass
class RawDescriptor(_Sized):
    """A descriptor whose tag this module does not decode, kept as its body bytes."""

    tag: int
    data: bytes = b""


@dataclass
class DecoderSpecificInfo(_Sized):
    """DecoderSpecificInfo (tag 0x05): bytes whose meaning depends on the stream's decoder."""

    data: bytes = b""


@dataclass
class SLConfigDescriptor(_Sized):
    """SLConfigDescriptor (tag 0x06); the custom fields are coded only when predefined == 0."""

    predefined: int = SL_PREDEFINED_MP4
    use_access_unit_start_flag: bool = False
    use_access_unit_end_flag: bool = False
    use_random_access_point_flag: bool = False
    has_random_access_units_only_flag: bool = False
    use_padding_flag: bool = False
    use_time_stamps_flag: bool = False
    use_idle_flag: bool = False
    duration_flag: bool = False
    time_stamp_resolution: int = 0
    ocr_resolution: int = 0
    time_stamp_length: int = 0
    ocr_length: int = 0
    au_length: int = 0
    instant_bitrate_length: int = 0
    degradation_priority_length: int = 0
    au_seq_num_length: int = 0
    packet_seq_num_length: int = 0
    reserved: int = 0b11
    time_scale: int = 0
    access_unit_duration: int = 0
    composition_unit_duration: int = 0
    start_decoding_time_stamp: int = 0
    start_composition_time_stamp: int = 0
    extension: bytes = b""  # bytes after the syntax above (later amendments), kept as they are


@dataclass
class DecoderConfigDescriptor(_Sized):
    """DecoderConfigDescriptor (tag 0x04): what decoder a stream needs and its buffer/bitrates."""

    object_type_indication: int = 0
    stream_type: int = 0
    up_stream: bool = False
    buffer_size_db: int = 0
    max_bitrate: int = 0
    avg_bitrate: int = 0
    decoder_specific_info: DecoderSpecificInfo | None = None
    extra: list[Descriptor] = field(default_factory=list)  # profileLevelIndicationIndex, ...
    reserved: int = 1


@dataclass
class ESDescriptor(_Sized):
    """ES_Descriptor (tag 0x03): one elementary stream."""

    es_id: int = 0
    depends_on_es_id: int | None = None
    url: bytes | None = None
    ocr_es_id: int | None = None
    stream_priority: int = 0
    decoder_config: DecoderConfigDescriptor | None = None
    sl_config: SLConfigDescriptor | None = None
    extra: list[Descriptor] = field(default_factory=list)  # IPI, language, QoS, ... in order


@dataclass
class ESIDIncDescriptor(_Sized):
    """ES_ID_Inc (tag 0x0E, MP4 files only): a track of the file, by its track_ID."""

    track_id: int = 0


@dataclass
class ESIDRefDescriptor(_Sized):
    """ES_ID_Ref (tag 0x0F, MP4 files only): 1-based index into the OD track's 'mpod' list."""

    ref_index: int = 0


@dataclass
class ObjectDescriptor(_Sized):
    """ObjectDescriptor (tag 0x01), or MP4_OD (tag 0x11) whose streams are ES_ID_Refs."""

    object_descriptor_id: int = 0
    url: bytes | None = None
    es_descriptors: list[ESDescriptor] = field(default_factory=list)
    es_id_incs: list[ESIDIncDescriptor] = field(default_factory=list)
    es_id_refs: list[ESIDRefDescriptor] = field(default_factory=list)
    extra: list[Descriptor] = field(default_factory=list)  # OCI, IPMP, extensions, in order
    tag: int = OBJECT_DESCRIPTOR_TAG
    reserved: int = 0b11111


@dataclass
class InitialObjectDescriptor(_Sized):
    """InitialObjectDescriptor (tag 0x02), or MP4_IOD (tag 0x10) as found in an 'iods' box."""

    object_descriptor_id: int = 1
    url: bytes | None = None
    include_inline_profile_level_flag: bool = False
    od_profile_level_indication: int = 0xFF
    scene_profile_level_indication: int = 0xFF
    audio_profile_level_indication: int = 0xFF
    visual_profile_level_indication: int = 0xFF
    graphics_profile_level_indication: int = 0xFF
    es_descriptors: list[ESDescriptor] = field(default_factory=list)
    es_id_incs: list[ESIDIncDescriptor] = field(default_factory=list)
    es_id_refs: list[ESIDRefDescriptor] = field(default_factory=list)
    extra: list[Descriptor] = field(default_factory=list)
    tag: int = INITIAL_OBJECT_DESCRIPTOR_TAG
    reserved: int = 0b1111


Descriptor: TypeAlias = (
    RawDescriptor
    | DecoderSpecificInfo
    | SLConfigDescriptor
    | DecoderConfigDescriptor
    | ESDescriptor
    | ESIDIncDescriptor
    | ESIDRefDescriptor
    | ObjectDescriptor
    | InitialObjectDescriptor
)


# --- OD commands (14496-1 §7.2.5) -----------------------------------------------------------------


@dataclass
class ObjectDescriptorUpdate(_Sized):
    """ObjectDescriptorUpdate (command tag 0x01): ODs (or MP4_ODs) to add or replace."""

    object_descriptors: list[Descriptor] = field(default_factory=list)


@dataclass
class ObjectDescriptorRemove(_Sized):
    """ObjectDescriptorRemove (command tag 0x02): ODs to remove, 10-bit ids."""

    object_descriptor_ids: list[int] = field(default_factory=list)


@dataclass
class ESDescriptorUpdate(_Sized):
    """ES_DescriptorUpdate (command tag 0x03): ES descriptors (or ES_ID_Refs) of one OD."""

    object_descriptor_id: int = 0
    es_descriptors: list[Descriptor] = field(default_factory=list)
    reserved: int = 0


@dataclass
class ESDescriptorRemove(_Sized):
    """ES_DescriptorRemove (command tag 0x04): ES_IDs (mpod indices in MP4) removed from one OD."""

    object_descriptor_id: int = 0
    es_ids: list[int] = field(default_factory=list)
    reserved: int = 0b111111


@dataclass
class RawCommand(_Sized):
    """An OD command this module does not decode (IPMP updates, ...), kept as bytes."""

    tag: int
    data: bytes = b""


ODCommand: TypeAlias = (
    ObjectDescriptorUpdate
    | ObjectDescriptorRemove
    | ESDescriptorUpdate
    | ESDescriptorRemove
    | RawCommand
)


# --- reading --------------------------------------------------------------------------------------


def _fail(message: str, offset: int) -> Mp4fbaError:
    return Mp4fbaError(message, byte=offset, rule="ISO/IEC 14496-1 §7.2")


def read_header(data: bytes | memoryview, offset: int, end: int) -> tuple[int, int, int, int]:
    """Read tag and size at `offset`: (tag, body start, body end, size field width), checked."""
    if offset >= end:
        raise _fail("a descriptor was expected but the data ends here", offset)
    tag = data[offset]
    size = 0
    position = offset + 1
    for _ in range(MAX_SIZE_FIELD_BYTES):
        if position >= end:
            raise _fail(f"the size field of descriptor tag 0x{tag:02X} is cut off", position)
        byte = data[position]
        position += 1
        size = size << 7 | byte & 0x7F
        if not byte & 0x80:
            break
    else:
        raise _fail(
            f"the size field of descriptor tag 0x{tag:02X} is longer than 4 bytes", offset + 1
        )
    if size > end - position:
        raise _fail(
            f"descriptor tag 0x{tag:02X} claims {size} bytes but only {end - position} "
            "are left in its parent",
            offset,
        )
    width = position - offset - 1
    return tag, position, position + size, width


def _minimal(width: int, size: int) -> int:
    return 0 if width == len(encode_size(size)) else width


def _parse_fixed(
    grammar: Struct, data: bytes | memoryview, start: int, end: int, what: str
) -> tuple[Any, int]:
    stream = io.BytesIO(bytes(data[start:end]))
    try:
        value = grammar.parse_stream(stream)
    except ConstructError as error:
        raise _fail(f"{what} is cut off or malformed ({error.__class__.__name__})", start) from None
    return value, start + stream.tell()


def _read_list(data: bytes | memoryview, start: int, end: int, depth: int) -> list[Descriptor]:
    items: list[Descriptor] = []
    position = start
    while position < end:
        item, position = read_descriptor(data, position, end, depth=depth + 1)
        items.append(item)
    return items


def _read_dsi(data: bytes | memoryview, start: int, end: int, depth: int) -> DecoderSpecificInfo:
    return DecoderSpecificInfo(bytes(data[start:end]))


DescriptorReader: TypeAlias = Callable[[bytes | memoryview, int, int, int], Descriptor]
"""Reads a descriptor's body: (data, body start, body end, nesting depth) -> descriptor."""


def _read_raw(tag: int) -> DescriptorReader:
    def read(data: bytes | memoryview, start: int, end: int, depth: int) -> RawDescriptor:
        return RawDescriptor(tag, bytes(data[start:end]))

    return read


def _read_sl_config(
    data: bytes | memoryview, start: int, end: int, depth: int
) -> SLConfigDescriptor:
    if start >= end:
        raise _fail("an SLConfigDescriptor needs at least its predefined byte", start)
    slc = SLConfigDescriptor(predefined=data[start])
    position = start + 1
    if slc.predefined == SL_PREDEFINED_CUSTOM:
        custom, position = _parse_fixed(SLConfigCustom, data, position, end, "SLConfigDescriptor")
        for name, value in custom.items():
            if name != "_io":
                setattr(slc, SL_CUSTOM_FIELDS[name], value)
        if slc.duration_flag:
            duration, position = _parse_fixed(
                SLConfigDuration, data, position, end, "SLConfigDescriptor duration"
            )
            slc.time_scale = duration.timeScale
            slc.access_unit_duration = duration.accessUnitDuration
            slc.composition_unit_duration = duration.compositionUnitDuration
        if not slc.use_time_stamps_flag:
            bits = 2 * slc.time_stamp_length
            count = (bits + 7) // 8
            if count > end - position:
                raise _fail("the start time stamps of an SLConfigDescriptor are cut off", position)
            stamps = BitReader(bytes(data[position : position + count]))
            slc.start_decoding_time_stamp = stamps.read(slc.time_stamp_length)
            slc.start_composition_time_stamp = stamps.read(slc.time_stamp_length)
            position += count
    slc.extension = bytes(data[position:end])
    return slc


# the custom SLConfigDescriptor fields (14496-1 §7.3.2.3.1): the standard's name -> the field of
# SLConfigDescriptor, in syntax order (the one map: the XMT-A reader and writer use it too)
SL_CUSTOM_FIELDS = {
    "useAccessUnitStartFlag": "use_access_unit_start_flag",
    "useAccessUnitEndFlag": "use_access_unit_end_flag",
    "useRandomAccessPointFlag": "use_random_access_point_flag",
    "hasRandomAccessUnitsOnlyFlag": "has_random_access_units_only_flag",
    "usePaddingFlag": "use_padding_flag",
    "useTimeStampsFlag": "use_time_stamps_flag",
    "useIdleFlag": "use_idle_flag",
    "durationFlag": "duration_flag",
    "timeStampResolution": "time_stamp_resolution",
    "OCRResolution": "ocr_resolution",
    "timeStampLength": "time_stamp_length",
    "OCRLength": "ocr_length",
    "AU_Length": "au_length",
    "instantBitrateLength": "instant_bitrate_length",
    "degradationPriorityLength": "degradation_priority_length",
    "AU_seqNumLength": "au_seq_num_length",
    "packetSeqNumLength": "packet_seq_num_length",
    "reserved": "reserved",
}


def _split(items: list[Descriptor], *kinds: type) -> tuple[list[list[Any]], list[Descriptor]]:
    """Sort children into `kinds` while they come in the standard's order; the rest go to `extra`.

    Building writes the groups in order and then `extra`, so any order read comes back the same.
    """
    groups: list[list[Any]] = [[] for _ in kinds]
    current = 0
    for index, item in enumerate(items):
        kind = next((k for k, cls in enumerate(kinds) if isinstance(item, cls)), None)
        if kind is None or kind < current:
            return groups, items[index:]
        current = kind
        groups[kind].append(item)
    return groups, []


def _read_decoder_config(
    data: bytes | memoryview, start: int, end: int, depth: int
) -> DecoderConfigDescriptor:
    head, position = _parse_fixed(
        DecoderConfigDescriptorHeader, data, start, end, "DecoderConfigDescriptor"
    )
    dcd = DecoderConfigDescriptor(
        object_type_indication=head.objectTypeIndication,
        stream_type=head.flags.streamType,
        up_stream=head.flags.upStream,
        reserved=head.flags.reserved,
        buffer_size_db=head.bufferSizeDB,
        max_bitrate=head.maxBitrate,
        avg_bitrate=head.avgBitrate,
    )
    children = _read_list(data, position, end, depth)
    if children and isinstance(first := children[0], DecoderSpecificInfo):
        dcd.decoder_specific_info = first
        del children[0]
    dcd.extra = children
    return dcd


def _read_es_descriptor(data: bytes | memoryview, start: int, end: int, depth: int) -> ESDescriptor:
    head, position = _parse_fixed(ESDescriptorHeader, data, start, end, "ES_Descriptor")
    esd = ESDescriptor(
        es_id=head.ES_ID,
        depends_on_es_id=head.dependsOn_ES_ID,
        url=head.URLstring,
        ocr_es_id=head.OCR_ES_ID,
        stream_priority=head.flags.streamPriority,
    )
    children = _read_list(data, position, end, depth)
    if children and isinstance(first := children[0], DecoderConfigDescriptor):
        esd.decoder_config = first
        del children[0]
    if children and isinstance(first := children[0], SLConfigDescriptor):
        esd.sl_config = first
        del children[0]
    esd.extra = children
    return esd


def _read_object_descriptor(
    data: bytes | memoryview, start: int, end: int, depth: int, tag: int = OBJECT_DESCRIPTOR_TAG
) -> ObjectDescriptor:
    head, position = _parse_fixed(ObjectDescriptorHeader, data, start, end, "ObjectDescriptor")
    od = ObjectDescriptor(
        object_descriptor_id=head.ObjectDescriptorID, tag=tag, reserved=head.reserved
    )
    if head.URL_Flag:
        url, position = _parse_fixed(
            Prefixed(Int8ub, GreedyBytes), data, position, end, "ObjectDescriptor URL"
        )
        od.url = url
    (od.es_descriptors, od.es_id_incs, od.es_id_refs), od.extra = _split(
        _read_list(data, position, end, depth), ESDescriptor, ESIDIncDescriptor, ESIDRefDescriptor
    )
    return od


def _read_initial_object_descriptor(
    data: bytes | memoryview,
    start: int,
    end: int,
    depth: int,
    tag: int = INITIAL_OBJECT_DESCRIPTOR_TAG,
) -> InitialObjectDescriptor:
    head, position = _parse_fixed(
        InitialObjectDescriptorHeader, data, start, end, "InitialObjectDescriptor"
    )
    iod = InitialObjectDescriptor(
        object_descriptor_id=head.flags.ObjectDescriptorID,
        url=head.URLstring,
        include_inline_profile_level_flag=head.flags.includeInlineProfileLevelFlag,
        tag=tag,
        reserved=head.flags.reserved,
    )
    if head.profiles is not None:
        iod.od_profile_level_indication = head.profiles.ODProfileLevelIndication
        iod.scene_profile_level_indication = head.profiles.sceneProfileLevelIndication
        iod.audio_profile_level_indication = head.profiles.audioProfileLevelIndication
        iod.visual_profile_level_indication = head.profiles.visualProfileLevelIndication
        iod.graphics_profile_level_indication = head.profiles.graphicsProfileLevelIndication
    (iod.es_descriptors, iod.es_id_incs, iod.es_id_refs), iod.extra = _split(
        _read_list(data, position, end, depth), ESDescriptor, ESIDIncDescriptor, ESIDRefDescriptor
    )
    return iod


def _read_fixed(grammar: Struct, make: Callable[[Any], Descriptor], what: str) -> DescriptorReader:
    def read(data: bytes | memoryview, start: int, end: int, depth: int) -> Descriptor:
        value, position = _parse_fixed(grammar, data, start, end, what)
        if position != end:
            raise _fail(f"{what} has {end - position} byte(s) more than its syntax", position)
        return make(value)

    return read


_READERS: dict[int, DescriptorReader] = {
    OBJECT_DESCRIPTOR_TAG: _read_object_descriptor,
    INITIAL_OBJECT_DESCRIPTOR_TAG: _read_initial_object_descriptor,
    ES_DESCRIPTOR_TAG: _read_es_descriptor,
    DECODER_CONFIG_DESCRIPTOR_TAG: _read_decoder_config,
    DECODER_SPECIFIC_INFO_TAG: _read_dsi,
    SL_CONFIG_DESCRIPTOR_TAG: _read_sl_config,
    ES_ID_INC_TAG: _read_fixed(ESIDInc, lambda v: ESIDIncDescriptor(v.Track_ID), "ES_ID_Inc"),
    ES_ID_REF_TAG: _read_fixed(ESIDRef, lambda v: ESIDRefDescriptor(v.ref_index), "ES_ID_Ref"),
    MP4_IOD_TAG: lambda d, s, e, depth: _read_initial_object_descriptor(
        d, s, e, depth, MP4_IOD_TAG
    ),
    MP4_OD_TAG: lambda d, s, e, depth: _read_object_descriptor(d, s, e, depth, MP4_OD_TAG),
}


def read_descriptor(
    data: bytes | memoryview, offset: int = 0, end: int | None = None, *, depth: int = 0
) -> tuple[Descriptor, int]:
    """Read the descriptor at `offset` (not past `end`); returns it and the offset after it."""
    end = len(data) if end is None else end
    if depth > MAX_NESTING:
        raise _fail(f"descriptors nest more than {MAX_NESTING} levels deep", offset)
    tag, start, stop, width = read_header(data, offset, end)
    reader = _READERS.get(tag, _read_raw(tag))
    try:
        item = reader(data, start, stop, depth)
    except Mp4fbaError as error:
        if error.path is None:
            error.path = f"descriptor 0x{tag:02X} at byte {offset}"
        raise
    item.size_field_bytes = _minimal(width, stop - start)
    return item, stop


def parse_descriptor(data: bytes | memoryview) -> Descriptor:
    """Parse exactly one descriptor that fills `data`."""
    item, end = read_descriptor(data, 0, len(data))
    if end != len(data):
        raise _fail(f"{len(data) - end} byte(s) follow the descriptor", end)
    return item


def parse_descriptors(data: bytes | memoryview) -> list[Descriptor]:
    """Parse a concatenation of descriptors filling `data`."""
    return _read_list(data, 0, len(data), 0)


# --- writing --------------------------------------------------------------------------------------


def _wrap(tag: int, body: bytes, width: int) -> bytes:
    return bytes([tag]) + encode_size(len(body), width) + body


def _build_list(items: list[Any]) -> bytes:
    return b"".join(build_descriptor(item) for item in items)


def _body_sl_config(slc: SLConfigDescriptor) -> bytes:
    out = bytes([slc.predefined])
    if slc.predefined == SL_PREDEFINED_CUSTOM:
        out += SLConfigCustom.build(
            {name: getattr(slc, attr) for name, attr in SL_CUSTOM_FIELDS.items()}
        )
        if slc.duration_flag:
            out += SLConfigDuration.build(
                dict(
                    timeScale=slc.time_scale,
                    accessUnitDuration=slc.access_unit_duration,
                    compositionUnitDuration=slc.composition_unit_duration,
                )
            )
        if not slc.use_time_stamps_flag:
            stamps = BitWriter()
            stamps.write(slc.start_decoding_time_stamp, slc.time_stamp_length)
            stamps.write(slc.start_composition_time_stamp, slc.time_stamp_length)
            out += stamps.getvalue()
    return out + slc.extension


def _body_decoder_config(dcd: DecoderConfigDescriptor) -> bytes:
    out: bytes = DecoderConfigDescriptorHeader.build(
        dict(
            objectTypeIndication=dcd.object_type_indication,
            flags=dict(streamType=dcd.stream_type, upStream=dcd.up_stream, reserved=dcd.reserved),
            bufferSizeDB=dcd.buffer_size_db,
            maxBitrate=dcd.max_bitrate,
            avgBitrate=dcd.avg_bitrate,
        )
    )
    if dcd.decoder_specific_info is not None:
        out += build_descriptor(dcd.decoder_specific_info)
    return out + _build_list(dcd.extra)


def _body_es_descriptor(esd: ESDescriptor) -> bytes:
    out: bytes = ESDescriptorHeader.build(
        dict(
            ES_ID=esd.es_id,
            flags=dict(
                streamDependenceFlag=esd.depends_on_es_id is not None,
                URL_Flag=esd.url is not None,
                OCRstreamFlag=esd.ocr_es_id is not None,
                streamPriority=esd.stream_priority,
            ),
            dependsOn_ES_ID=esd.depends_on_es_id,
            URLstring=esd.url,
            OCR_ES_ID=esd.ocr_es_id,
        )
    )
    if esd.decoder_config is not None:
        out += build_descriptor(esd.decoder_config)
    if esd.sl_config is not None:
        out += build_descriptor(esd.sl_config)
    return out + _build_list(esd.extra)


def _body_object_descriptor(od: ObjectDescriptor) -> bytes:
    out: bytes = ObjectDescriptorHeader.build(
        dict(
            ObjectDescriptorID=od.object_descriptor_id,
            URL_Flag=od.url is not None,
            reserved=od.reserved,
        )
    )
    if od.url is not None:
        out += Prefixed(Int8ub, GreedyBytes).build(od.url)
    return out + _build_list([*od.es_descriptors, *od.es_id_incs, *od.es_id_refs, *od.extra])


def _body_initial_object_descriptor(iod: InitialObjectDescriptor) -> bytes:
    profiles = (
        None
        if iod.url is not None
        else dict(
            ODProfileLevelIndication=iod.od_profile_level_indication,
            sceneProfileLevelIndication=iod.scene_profile_level_indication,
            audioProfileLevelIndication=iod.audio_profile_level_indication,
            visualProfileLevelIndication=iod.visual_profile_level_indication,
            graphicsProfileLevelIndication=iod.graphics_profile_level_indication,
        )
    )
    out: bytes = InitialObjectDescriptorHeader.build(
        dict(
            flags=dict(
                ObjectDescriptorID=iod.object_descriptor_id,
                URL_Flag=iod.url is not None,
                includeInlineProfileLevelFlag=iod.include_inline_profile_level_flag,
                reserved=iod.reserved,
            ),
            URLstring=iod.url,
            profiles=profiles,
        )
    )
    return out + _build_list([*iod.es_descriptors, *iod.es_id_incs, *iod.es_id_refs, *iod.extra])


def _tag_and_body(item: Descriptor) -> tuple[int, bytes]:
    if isinstance(item, RawDescriptor):
        return item.tag, item.data
    if isinstance(item, DecoderSpecificInfo):
        return DECODER_SPECIFIC_INFO_TAG, item.data
    if isinstance(item, SLConfigDescriptor):
        return SL_CONFIG_DESCRIPTOR_TAG, _body_sl_config(item)
    if isinstance(item, DecoderConfigDescriptor):
        return DECODER_CONFIG_DESCRIPTOR_TAG, _body_decoder_config(item)
    if isinstance(item, ESDescriptor):
        return ES_DESCRIPTOR_TAG, _body_es_descriptor(item)
    if isinstance(item, ESIDIncDescriptor):
        return ES_ID_INC_TAG, ESIDInc.build(dict(Track_ID=item.track_id))
    if isinstance(item, ESIDRefDescriptor):
        return ES_ID_REF_TAG, ESIDRef.build(dict(ref_index=item.ref_index))
    if isinstance(item, ObjectDescriptor):
        return item.tag, _body_object_descriptor(item)
    if isinstance(item, InitialObjectDescriptor):
        return item.tag, _body_initial_object_descriptor(item)
    raise TypeError(f"not a descriptor: {item!r}")


def build_descriptor(item: Descriptor) -> bytes:
    """The bytes of one descriptor: tag, size field, body."""
    try:
        tag, body = _tag_and_body(item)
    except ConstructError as error:
        raise Mp4fbaError(f"{type(item).__name__} has a value out of range: {error}") from None
    return _wrap(tag, body, item.size_field_bytes)


def build_descriptors(items: list[Descriptor]) -> bytes:
    """The bytes of a concatenation of descriptors."""
    return _build_list(items)


# --- OD commands ----------------------------------------------------------------------------------


def _read_command(data: bytes | memoryview, offset: int, end: int) -> tuple[ODCommand, int]:
    tag, start, stop, width = read_header(data, offset, end)
    command: ODCommand
    if tag == OBJECT_DESCRIPTOR_UPDATE_TAG:
        command = ObjectDescriptorUpdate(_read_list(data, start, stop, 0))
    elif tag == OBJECT_DESCRIPTOR_REMOVE_TAG:
        od_ids = BitReader(bytes(data[start:stop]))
        command = ObjectDescriptorRemove([od_ids.read(10) for _ in range((stop - start) * 8 // 10)])
    elif tag in (ES_DESCRIPTOR_UPDATE_TAG, ES_DESCRIPTOR_REMOVE_TAG):
        if stop - start < 2:
            raise _fail("an ES descriptor command needs its 16-bit objectDescriptorId field", start)
        head = int.from_bytes(bytes(data[start : start + 2]), "big")
        od_id, reserved = head >> 6, head & 0x3F
        if tag == ES_DESCRIPTOR_UPDATE_TAG:
            command = ESDescriptorUpdate(od_id, _read_list(data, start + 2, stop, 0), reserved)
        else:
            if (stop - start) % 2:
                raise _fail("an ES_DescriptorRemove holds an odd number of ES_ID bytes", start)
            ids = [int.from_bytes(bytes(data[p : p + 2]), "big") for p in range(start + 2, stop, 2)]
            command = ESDescriptorRemove(od_id, ids, reserved)
    else:
        command = RawCommand(tag, bytes(data[start:stop]))
    command.size_field_bytes = _minimal(width, stop - start)
    return command, stop


def parse_od_commands(data: bytes | memoryview) -> list[ODCommand]:
    """The OD commands of one OD-stream access unit (14496-1 §7.2.5)."""
    commands: list[ODCommand] = []
    position = 0
    while position < len(data):
        try:
            command, position = _read_command(data, position, len(data))
        except Mp4fbaError as error:
            raise error.located(path=f"OD command at byte {position}") from None
        commands.append(command)
    return commands


def _command_body(command: ODCommand) -> tuple[int, bytes]:
    if isinstance(command, ObjectDescriptorUpdate):
        return OBJECT_DESCRIPTOR_UPDATE_TAG, _build_list(command.object_descriptors)
    if isinstance(command, ObjectDescriptorRemove):
        od_ids = BitWriter()
        for od_id in command.object_descriptor_ids:
            od_ids.write(od_id, 10)
        return OBJECT_DESCRIPTOR_REMOVE_TAG, od_ids.getvalue()
    if isinstance(command, ESDescriptorUpdate):
        head = (command.object_descriptor_id << 6 | command.reserved).to_bytes(2, "big")
        return ES_DESCRIPTOR_UPDATE_TAG, head + _build_list(command.es_descriptors)
    if isinstance(command, ESDescriptorRemove):
        head = (command.object_descriptor_id << 6 | command.reserved).to_bytes(2, "big")
        return ES_DESCRIPTOR_REMOVE_TAG, head + b"".join(
            es_id.to_bytes(2, "big") for es_id in command.es_ids
        )
    if isinstance(command, RawCommand):
        return command.tag, command.data
    raise TypeError(f"not an OD command: {command!r}")


def build_od_commands(commands: list[ODCommand]) -> bytes:
    """The bytes of one OD-stream access unit holding `commands`."""
    return b"".join(_wrap(*_command_body(c), c.size_field_bytes) for c in commands)
