"""ISO/IEC 14496-1 object descriptors, ES descriptors and the OD commands of an OD stream.

One model: each descriptor (14496-1 §7.2.6, tags in §7.2.2) and each OD command (§7.2.5)
is one dataclass, registered by its tag, whose fields carry the standard's syntax names. The
fixed part of a body is the class's construct grammar `syntax`, whose field names are the
dataclass's; the descriptors nested after it fill the class's `slots` in syntax order. The
binary codec below, the XMT-A reader/writer (`systems/xmt_od`) and `mp4fba info` (`to_json`)
all read these classes and nothing else.

Each descriptor is `tag (8) + expandable size + body` (§8.3.3). Nested descriptors are read one
by one with their sizes checked against the bytes that are really there before anything is
allocated. Descriptors of unknown tags are kept as `RawDescriptor` (tag + bytes), so nothing is
lost. `size_field_bytes` remembers a size field written with more bytes than needed (0 =
minimal, as GPAC writes), so files written by other muxers (ffmpeg writes 4-byte sizes)
round-trip byte for byte.
"""

from __future__ import annotations

import dataclasses
import io
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeAlias, TypeVar

from construct import (
    Adapter,
    Array,
    BitsInteger,
    Construct,
    ConstructError,
    Flag,
    If,
    Padding,
    PrefixedArray,
    Rebuild,
    Struct,
    this,
)

from mp4fba.bitgrammar import expand_bits, pack_bits
from mp4fba.errors import Mp4fbaError

# 14496-1 §7.2.2 (descriptor tags) and 14496-14 §3.1.2 (the MP4 file forms)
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

# OD command tags (14496-1 §7.2.2, the tags of commands)
OBJECT_DESCRIPTOR_UPDATE_TAG = 0x01
OBJECT_DESCRIPTOR_REMOVE_TAG = 0x02
ES_DESCRIPTOR_UPDATE_TAG = 0x03
ES_DESCRIPTOR_REMOVE_TAG = 0x04

# SLConfigDescriptor.predefined (14496-1 §7.3.2.3)
SL_PREDEFINED_CUSTOM = 0x00
SL_PREDEFINED_NULL = 0x01
SL_PREDEFINED_MP4 = 0x02

MAX_SIZE_FIELD_BYTES = 4  # 28 bits of size: 14496-1 §8.3.3 sizeOfInstance
MAX_NESTING = 64  # descriptors nest a handful of levels deep; deeper input is refused
MAX_FIXED_BYTES = 2 + 1 + 255 + 5  # the longest fixed part: an IOD with a URL (or the profiles)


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


# --- grammar pieces ---------------------------------------------------------------------------

# The grammars below run over bit-expanded bytes (mp4fba.bitgrammar: one byte per bit), so that
# fields of any width follow each other as the syntax tables write them.
BYTE = BitsInteger(8)


class _ByteString(Adapter):  # type: ignore[misc]
    """bit(8) length; bit(8) string[length] (URLlength/URLstring), as bytes."""

    def _decode(self, obj: list[int], context: Any, path: str) -> bytes:
        return bytes(obj)

    def _encode(self, obj: bytes, context: Any, path: str) -> list[int]:
        return list(obj)


URLSTRING = _ByteString(PrefixedArray(BYTE, BYTE))


def _present(name: str) -> Callable[[Any], bool]:
    """A presence flag rebuilt from whether the optional field `name` holds a value."""
    return lambda ctx: ctx[name] is not None


def _body_size(ctx: Any) -> int:
    return int(ctx._params.body_size)


def xmt(
    name: str | None = None,
    *,
    element: tuple[str, ...] = (),
    always: bool = False,
    or_self: bool = False,
    names: str | None = None,
) -> dict[str, Any]:
    """How XMT-A (14496-11 §10.4, as GPAC writes it) spells a field, as dataclass field metadata:
    the attribute's name when it differs from the syntax name, the child element path holding
    it (`or_self`: the descriptor's own element when that child is missing), `always` written
    (else only when not 0/false), `names`: the ID space ("es", "od") an XMT name resolves in."""
    out: dict[str, Any] = {"xmt_element": element, "xmt_always": always, "xmt_or_self": or_self}
    if name is not None:
        out["xmt"] = name
    if names is not None:
        out["xmt_names"] = names
    return out


# --- the model ----------------------------------------------------------------------------------


@dataclass
class Slot:
    """Nested descriptors of a body, in syntax order: the field, the classes it takes, and
    whether it holds a list (`DecoderSpecificInfo decSpecificInfo[0..1]` holds one)."""

    name: str
    kinds: tuple[type, ...]
    many: bool = False


@dataclass
class _Sized:
    """Remembers the width of the size field read (0 = minimal)."""

    size_field_bytes: int = field(default=0, kw_only=True)


@dataclass
class BaseDescriptor(_Sized):
    """A descriptor or OD command the model decodes (14496-1 §7.2.2.2 BaseDescriptor).

    Class attributes: `tag`; `syntax`, the grammar of the fixed part (its field names are
    the dataclass's fields; presence flags are rebuilt from the optional fields); `slots`, the
    nested descriptors; `rest`, the field taking the bytes after the syntax, if any.
    """

    tag: ClassVar[int]
    syntax: ClassVar[Construct] = Struct()
    slots: ClassVar[tuple[Slot, ...]] = ()
    rest: ClassVar[str | None] = None

    def syntax_values(self) -> dict[str, Any]:
        """The fixed part's fields by their syntax names (what `syntax` builds)."""
        skip = {slot.name for slot in self.slots} | {"extra", "size_field_bytes", self.rest}
        return {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip
        }


@dataclass
class RawDescriptor(_Sized):
    """A descriptor whose tag this module does not decode, kept as its body bytes."""

    tag: int
    data: bytes = b""


@dataclass
class RawCommand(_Sized):
    """An OD command this module does not decode (IPMP updates, ...), kept as bytes."""

    tag: int
    data: bytes = b""


Descriptor: TypeAlias = BaseDescriptor | RawDescriptor
ODCommand: TypeAlias = BaseDescriptor | RawCommand

DESCRIPTORS: dict[int, type[BaseDescriptor]] = {}
COMMANDS: dict[int, type[BaseDescriptor]] = {}

_D = TypeVar("_D", bound=type[BaseDescriptor])


def register(registry: dict[int, type[BaseDescriptor]]) -> Callable[[_D], _D]:
    """Class decorator: the class reads and writes its tag in `registry`."""

    def add(cls: _D) -> _D:
        registry[cls.tag] = cls
        return cls

    return add


@register(DESCRIPTORS)
@dataclass
class DecoderSpecificInfo(BaseDescriptor):
    """DecoderSpecificInfo (14496-1 §7.2.6.7): bytes whose meaning depends on the decoder."""

    tag: ClassVar[int] = DECODER_SPECIFIC_INFO_TAG
    rest: ClassVar[str | None] = "data"

    data: bytes = b""


_IN_CUSTOM = ("custom",)  # XMT-A: <SLConfigDescriptor><custom ..><Duration ../>...
_DURATION = ("custom", "Duration")
_STAMPS = ("custom", "noUseTimeStamps")


def _custom(subcon: Construct) -> Construct:
    """A field of SLConfigDescriptor coded only when predefined == 0."""
    return If(this.predefined == SL_PREDEFINED_CUSTOM, subcon)


def _stamp(ctx: Any) -> bool:
    return bool(
        ctx.predefined == SL_PREDEFINED_CUSTOM and not ctx.useTimeStampsFlag and ctx.timeStampLength
    )


@register(DESCRIPTORS)
@dataclass
class SLConfigDescriptor(BaseDescriptor):
    """SLConfigDescriptor (14496-1 §7.3.2.3); the custom fields are coded when predefined == 0."""

    tag: ClassVar[int] = SL_CONFIG_DESCRIPTOR_TAG
    syntax: ClassVar[Construct] = Struct(
        "predefined" / BitsInteger(8),
        "useAccessUnitStartFlag" / _custom(Flag),
        "useAccessUnitEndFlag" / _custom(Flag),
        "useRandomAccessPointFlag" / _custom(Flag),
        "hasRandomAccessUnitsOnlyFlag" / _custom(Flag),
        "usePaddingFlag" / _custom(Flag),
        "useTimeStampsFlag" / _custom(Flag),
        "useIdleFlag" / _custom(Flag),
        "durationFlag" / _custom(Flag),
        "timeStampResolution" / _custom(BitsInteger(32)),
        "OCRResolution" / _custom(BitsInteger(32)),
        "timeStampLength" / _custom(BitsInteger(8)),
        "OCRLength" / _custom(BitsInteger(8)),
        "AU_Length" / _custom(BitsInteger(8)),
        "instantBitrateLength" / _custom(BitsInteger(8)),
        "degradationPriorityLength" / _custom(BitsInteger(4)),
        "AU_seqNumLength" / _custom(BitsInteger(5)),
        "packetSeqNumLength" / _custom(BitsInteger(5)),
        "reserved" / _custom(BitsInteger(2)),  # 0b11
        "timeScale" / If(lambda ctx: ctx.durationFlag, BitsInteger(32)),
        "accessUnitDuration" / If(lambda ctx: ctx.durationFlag, BitsInteger(16)),
        "compositionUnitDuration" / If(lambda ctx: ctx.durationFlag, BitsInteger(16)),
        "startDecodingTimeStamp" / If(_stamp, BitsInteger(this.timeStampLength)),
        "startCompositionTimeStamp" / If(_stamp, BitsInteger(this.timeStampLength)),
        Padding(lambda ctx: -2 * ctx.timeStampLength % 8 if _stamp(ctx) else 0),
    )
    rest: ClassVar[str | None] = "extension"

    predefined: int = SL_PREDEFINED_MP4
    useAccessUnitStartFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    useAccessUnitEndFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    useRandomAccessPointFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    hasRandomAccessUnitsOnlyFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    usePaddingFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    useTimeStampsFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    useIdleFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    durationFlag: bool = field(default=False, metadata=xmt(element=_IN_CUSTOM))
    timeStampResolution: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    OCRResolution: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    timeStampLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    OCRLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    AU_Length: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    instantBitrateLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    degradationPriorityLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    AU_seqNumLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    packetSeqNumLength: int = field(default=0, metadata=xmt(element=_IN_CUSTOM))
    reserved: int = 0b11
    timeScale: int = field(default=0, metadata=xmt("timescale", element=_DURATION, always=True))
    accessUnitDuration: int = field(default=0, metadata=xmt(element=_DURATION, always=True))
    compositionUnitDuration: int = field(default=0, metadata=xmt(element=_DURATION, always=True))
    startDecodingTimeStamp: int = field(default=0, metadata=xmt(element=_STAMPS, always=True))
    startCompositionTimeStamp: int = field(default=0, metadata=xmt(element=_STAMPS, always=True))
    extension: bytes = b""  # bytes after the syntax above (later amendments), kept as they are


@register(DESCRIPTORS)
@dataclass
class DecoderConfigDescriptor(BaseDescriptor):
    """DecoderConfigDescriptor (14496-1 §7.2.6.6): the decoder a stream needs, its buffer and
    bitrates, and its DecoderSpecificInfo."""

    tag: ClassVar[int] = DECODER_CONFIG_DESCRIPTOR_TAG
    syntax: ClassVar[Construct] = Struct(
        "objectTypeIndication" / BitsInteger(8),
        "streamType" / BitsInteger(6),
        "upStream" / Flag,
        "reserved" / BitsInteger(1),  # 1
        "bufferSizeDB" / BitsInteger(24),
        "maxBitrate" / BitsInteger(32),
        "avgBitrate" / BitsInteger(32),
    )
    slots: ClassVar[tuple[Slot, ...]] = (Slot("decSpecificInfo", (DecoderSpecificInfo,)),)

    objectTypeIndication: int = field(default=0, metadata=xmt(always=True))
    streamType: int = field(default=0, metadata=xmt(always=True))
    upStream: bool = False
    bufferSizeDB: int = 0
    maxBitrate: int = field(default=0, metadata=xmt("maxBitRate"))
    avgBitrate: int = field(default=0, metadata=xmt("avgBitRate"))
    decSpecificInfo: DecoderSpecificInfo | None = None
    extra: list[Descriptor] = field(default_factory=list)  # profileLevelIndicationIndex, ...
    reserved: int = 1


@register(DESCRIPTORS)
@dataclass
class ES_Descriptor(BaseDescriptor):
    """ES_Descriptor (14496-1 §7.2.6.5): one elementary stream."""

    tag: ClassVar[int] = ES_DESCRIPTOR_TAG
    syntax: ClassVar[Construct] = Struct(
        "ES_ID" / BitsInteger(16),
        "streamDependenceFlag" / Rebuild(Flag, _present("dependsOn_ES_ID")),
        "URL_Flag" / Rebuild(Flag, _present("URLstring")),
        "OCRstreamFlag" / Rebuild(Flag, _present("OCR_ES_ID")),
        "streamPriority" / BitsInteger(5),
        "dependsOn_ES_ID" / If(this.streamDependenceFlag, BitsInteger(16)),
        "URLstring" / If(this.URL_Flag, URLSTRING),
        "OCR_ES_ID" / If(this.OCRstreamFlag, BitsInteger(16)),
    )
    slots: ClassVar[tuple[Slot, ...]] = (
        Slot("decConfigDescr", (DecoderConfigDescriptor,)),
        Slot("slConfigDescr", (SLConfigDescriptor,)),
    )

    ES_ID: int = field(default=0, metadata=xmt(names="es"))
    dependsOn_ES_ID: int | None = field(default=None, metadata=xmt(names="es"))
    URLstring: bytes | None = None
    OCR_ES_ID: int | None = field(default=None, metadata=xmt(names="es"))
    streamPriority: int = 0
    decConfigDescr: DecoderConfigDescriptor | None = None
    slConfigDescr: SLConfigDescriptor | None = None
    extra: list[Descriptor] = field(default_factory=list)  # IPI, language, QoS, ... in order


@register(DESCRIPTORS)
@dataclass
class ES_ID_Inc(BaseDescriptor):
    """ES_ID_Inc (14496-14 §3.1.2.1, MP4 files only): a track of the file, by its Track_ID."""

    tag: ClassVar[int] = ES_ID_INC_TAG
    syntax: ClassVar[Construct] = Struct("Track_ID" / BitsInteger(32))

    Track_ID: int = 0


@register(DESCRIPTORS)
@dataclass
class ES_ID_Ref(BaseDescriptor):
    """ES_ID_Ref (14496-14 §3.1.2.2, MP4 files only): 1-based index into the OD track's 'mpod'
    track references."""

    tag: ClassVar[int] = ES_ID_REF_TAG
    syntax: ClassVar[Construct] = Struct("ref_index" / BitsInteger(16))

    ref_index: int = 0


_STREAM_SLOTS = (
    Slot("esDescr", (ES_Descriptor,), many=True),
    Slot("esIdIncDescr", (ES_ID_Inc,), many=True),
    Slot("esIdRefDescr", (ES_ID_Ref,), many=True),
)


@register(DESCRIPTORS)
@dataclass
class ObjectDescriptor(BaseDescriptor):
    """ObjectDescriptor (14496-1 §7.2.6.3): the streams of one media object."""

    tag: ClassVar[int] = OBJECT_DESCRIPTOR_TAG
    syntax: ClassVar[Construct] = Struct(
        "ObjectDescriptorID" / BitsInteger(10),
        "URL_Flag" / Rebuild(Flag, _present("URLstring")),
        "reserved" / BitsInteger(5),  # 0b11111
        "URLstring" / If(this.URL_Flag, URLSTRING),
    )
    slots: ClassVar[tuple[Slot, ...]] = _STREAM_SLOTS

    ObjectDescriptorID: int = field(default=0, metadata=xmt("objectDescriptorID", names="od"))
    URLstring: bytes | None = None
    esDescr: list[ES_Descriptor] = field(default_factory=list)
    esIdIncDescr: list[ES_ID_Inc] = field(default_factory=list)
    esIdRefDescr: list[ES_ID_Ref] = field(default_factory=list)
    extra: list[Descriptor] = field(default_factory=list)  # OCI, IPMP, extensions, in order
    reserved: int = 0b11111


@register(DESCRIPTORS)
@dataclass
class MP4_OD(ObjectDescriptor):
    """MP4_OD (14496-14 §3.1.2): an ObjectDescriptor in an MP4 OD track, whose streams are
    ES_ID_Refs."""

    tag: ClassVar[int] = MP4_OD_TAG


_IN_PROFILES = xmt(element=("Profiles",), or_self=True)  # XMT-A: <Profiles ..>, or on the IOD


def _profile(name: str) -> Construct:
    return name / If(lambda ctx: not ctx.URL_Flag, BitsInteger(8))


@register(DESCRIPTORS)
@dataclass
class InitialObjectDescriptor(BaseDescriptor):
    """InitialObjectDescriptor (14496-1 §7.2.6.4): the profiles and the first streams of a
    presentation."""

    tag: ClassVar[int] = INITIAL_OBJECT_DESCRIPTOR_TAG
    syntax: ClassVar[Construct] = Struct(
        "ObjectDescriptorID" / BitsInteger(10),
        "URL_Flag" / Rebuild(Flag, _present("URLstring")),
        "includeInlineProfileLevelFlag" / Flag,
        "reserved" / BitsInteger(4),  # 0b1111
        "URLstring" / If(this.URL_Flag, URLSTRING),
        _profile("ODProfileLevelIndication"),
        _profile("sceneProfileLevelIndication"),
        _profile("audioProfileLevelIndication"),
        _profile("visualProfileLevelIndication"),
        _profile("graphicsProfileLevelIndication"),
    )
    slots: ClassVar[tuple[Slot, ...]] = _STREAM_SLOTS

    ObjectDescriptorID: int = field(default=1, metadata=xmt("objectDescriptorID", names="od"))
    URLstring: bytes | None = None
    includeInlineProfileLevelFlag: bool = field(default=False, metadata=_IN_PROFILES)
    ODProfileLevelIndication: int = field(default=0xFF, metadata=_IN_PROFILES)
    sceneProfileLevelIndication: int = field(default=0xFF, metadata=_IN_PROFILES)
    audioProfileLevelIndication: int = field(default=0xFF, metadata=_IN_PROFILES)
    visualProfileLevelIndication: int = field(default=0xFF, metadata=_IN_PROFILES)
    graphicsProfileLevelIndication: int = field(default=0xFF, metadata=_IN_PROFILES)
    esDescr: list[ES_Descriptor] = field(default_factory=list)
    esIdIncDescr: list[ES_ID_Inc] = field(default_factory=list)
    esIdRefDescr: list[ES_ID_Ref] = field(default_factory=list)
    extra: list[Descriptor] = field(default_factory=list)
    reserved: int = 0b1111


@register(DESCRIPTORS)
@dataclass
class MP4_IOD(InitialObjectDescriptor):
    """MP4_IOD (14496-14 §3.1.2): the InitialObjectDescriptor of an 'iods' box, whose streams
    are ES_ID_Incs."""

    tag: ClassVar[int] = MP4_IOD_TAG


_MP4_FORMS: dict[type[BaseDescriptor], type[BaseDescriptor]] = {
    ObjectDescriptor: MP4_OD,
    InitialObjectDescriptor: MP4_IOD,
}


def mp4_form(item: Any, mp4: bool = True) -> Any:
    """The OD/IOD `item` as its MP4 file form (MP4_OD/MP4_IOD, 14496-14 §3.1.2), or back from
    it (`mp4=False`): the same fields under the other tag."""
    base = next(plain for plain in _MP4_FORMS if isinstance(item, plain))
    target = _MP4_FORMS[base] if mp4 else base
    values = {f.name: getattr(item, f.name) for f in dataclasses.fields(item)}
    return target(**values)


# --- OD commands (14496-1 §7.2.5) -----------------------------------------------------------------

_ANY_DESCRIPTOR = (BaseDescriptor, RawDescriptor)


def _od_id_count(ctx: Any) -> int:
    if ctx._building:
        return len(ctx.objectDescriptorId)
    return _body_size(ctx) * 8 // 10


def _od_id_padding(ctx: Any) -> int:
    used = 10 * len(ctx.objectDescriptorId)
    return -used % 8 if ctx._building else _body_size(ctx) * 8 - used


def _es_id_count(ctx: Any) -> int:
    return len(ctx.ES_ID) if ctx._building else (_body_size(ctx) - 2) // 2


@register(COMMANDS)
@dataclass
class ObjectDescriptorUpdate(BaseDescriptor):
    """ObjectDescriptorUpdate (14496-1 §7.2.5): ODs (MP4_ODs in a file) to add or replace."""

    tag: ClassVar[int] = OBJECT_DESCRIPTOR_UPDATE_TAG
    slots: ClassVar[tuple[Slot, ...]] = (Slot("OD", _ANY_DESCRIPTOR, many=True),)

    OD: list[Descriptor] = field(default_factory=list)


@register(COMMANDS)
@dataclass
class ObjectDescriptorRemove(BaseDescriptor):
    """ObjectDescriptorRemove (14496-1 §7.2.5): ODs to remove, by 10-bit id."""

    tag: ClassVar[int] = OBJECT_DESCRIPTOR_REMOVE_TAG
    syntax: ClassVar[Construct] = Struct(
        "objectDescriptorId" / Array(_od_id_count, BitsInteger(10)),
        Padding(_od_id_padding),
    )

    objectDescriptorId: list[int] = field(default_factory=list)


@register(COMMANDS)
@dataclass
class ES_DescriptorUpdate(BaseDescriptor):
    """ES_DescriptorUpdate (14496-1 §7.2.5): ES descriptors (ES_ID_Refs in a file) of one
    OD."""

    tag: ClassVar[int] = ES_DESCRIPTOR_UPDATE_TAG
    syntax: ClassVar[Construct] = Struct(
        "objectDescriptorId" / BitsInteger(10), "reserved" / BitsInteger(6)
    )
    slots: ClassVar[tuple[Slot, ...]] = (Slot("esDescr", _ANY_DESCRIPTOR, many=True),)

    objectDescriptorId: int = 0
    esDescr: list[Descriptor] = field(default_factory=list)
    reserved: int = 0


@register(COMMANDS)
@dataclass
class ES_DescriptorRemove(BaseDescriptor):
    """ES_DescriptorRemove (14496-1 §7.2.5): ES_IDs (mpod indices in a file) removed from
    one OD."""

    tag: ClassVar[int] = ES_DESCRIPTOR_REMOVE_TAG
    syntax: ClassVar[Construct] = Struct(
        "objectDescriptorId" / BitsInteger(10),
        "reserved" / BitsInteger(6),
        "ES_ID" / Array(_es_id_count, BitsInteger(16)),
    )

    objectDescriptorId: int = 0
    ES_ID: list[int] = field(default_factory=list)
    reserved: int = 0b111111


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


def _parse_syntax(
    cls: type[BaseDescriptor], data: bytes | memoryview, start: int, end: int
) -> tuple[dict[str, Any], int]:
    """The fixed part's fields a body codes (a field the syntax leaves out is not there)."""
    # the fixed part of a body that has more after it is at most MAX_FIXED_BYTES long
    stop = end if cls.rest is None and not cls.slots else min(end, start + MAX_FIXED_BYTES)
    stream = io.BytesIO(expand_bits(data[start:stop]))
    try:
        value = cls.syntax.parse_stream(stream, body_size=end - start)
        if stream.tell() % 8:
            raise ConstructError("the fixed part does not end on a byte")
    except ConstructError as error:
        raise _fail(
            f"{cls.__name__} is cut off or malformed ({error.__class__.__name__})", start
        ) from None
    names = {f.name for f in dataclasses.fields(cls)}
    fields = {k: v for k, v in value.items() if k in names and v is not None}
    return {
        k: list(v) if isinstance(v, list) else v for k, v in fields.items()
    }, start + stream.tell() // 8


def _read_list(data: bytes | memoryview, start: int, end: int, depth: int) -> list[Descriptor]:
    items: list[Descriptor] = []
    position = start
    while position < end:
        item, position = read_descriptor(data, position, end, depth=depth + 1)
        items.append(item)
    return items


def _fill_slots(
    slots: tuple[Slot, ...], children: list[Descriptor]
) -> tuple[dict[str, Any], list[Descriptor]]:
    """Children into `slots` while they come in the syntax's order; the rest go to `extra`.

    Building writes the slots in order and then `extra`, so any order read comes back the same.
    """
    filled: dict[str, Any] = {slot.name: [] for slot in slots if slot.many}
    current = 0
    for index, child in enumerate(children):
        place = next(
            (
                k
                for k in range(current, len(slots))
                if isinstance(child, slots[k].kinds)
                and (slots[k].many or slots[k].name not in filled)
            ),
            None,
        )
        if place is None:
            return filled, children[index:]
        current = place if slots[place].many else place + 1
        if slots[place].many:
            filled[slots[place].name].append(child)
        else:
            filled[slots[place].name] = child
    return filled, []


def _read_body(
    cls: type[BaseDescriptor], data: bytes | memoryview, start: int, end: int, depth: int
) -> BaseDescriptor:
    values, position = _parse_syntax(cls, data, start, end)
    if cls.rest is not None:
        values[cls.rest] = bytes(data[position:end])
    elif cls.slots:
        values_slots, extra = _fill_slots(cls.slots, _read_list(data, position, end, depth))
        values.update(values_slots)
        if extra:
            if not any(f.name == "extra" for f in dataclasses.fields(cls)):
                raise _fail(f"{cls.__name__} holds a {type(extra[0]).__name__} out of place", start)
            values["extra"] = extra
    elif position != end:
        raise _fail(f"{cls.__name__} has {end - position} byte(s) more than its syntax", position)
    return cls(**values)


def read_descriptor(
    data: bytes | memoryview, offset: int = 0, end: int | None = None, *, depth: int = 0
) -> tuple[Descriptor, int]:
    """Read the descriptor at `offset` (not past `end`); returns it and the offset after it."""
    end = len(data) if end is None else end
    if depth > MAX_NESTING:
        raise _fail(f"descriptors nest more than {MAX_NESTING} levels deep", offset)
    tag, start, stop, width = read_header(data, offset, end)
    cls = DESCRIPTORS.get(tag)
    item: Descriptor
    try:
        item = (
            RawDescriptor(tag, bytes(data[start:stop]))
            if cls is None
            else _read_body(cls, data, start, stop, depth)
        )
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


def _body(item: BaseDescriptor) -> bytes:
    out = pack_bits(item.syntax.build(item.syntax_values(), body_size=0))
    if item.rest is not None:
        out += getattr(item, item.rest)
    for slot in item.slots:
        value = getattr(item, slot.name)
        out += _build_list(value if slot.many else [] if value is None else [value])
    return out + _build_list(getattr(item, "extra", []))


def build_descriptor(item: Descriptor | ODCommand) -> bytes:
    """The bytes of one descriptor (or OD command): tag, size field, body."""
    if isinstance(item, RawDescriptor | RawCommand):
        return _wrap(item.tag, item.data, item.size_field_bytes)
    if not isinstance(item, BaseDescriptor):
        raise TypeError(f"not a descriptor: {item!r}")
    try:
        body = _body(item)
    except ConstructError as error:
        raise Mp4fbaError(f"{type(item).__name__} has a value out of range: {error}") from None
    return _wrap(item.tag, body, item.size_field_bytes)


def build_descriptors(items: list[Descriptor]) -> bytes:
    """The bytes of a concatenation of descriptors."""
    return _build_list(items)


# --- OD commands ----------------------------------------------------------------------------------


def _read_command(data: bytes | memoryview, offset: int, end: int) -> tuple[ODCommand, int]:
    tag, start, stop, width = read_header(data, offset, end)
    cls = COMMANDS.get(tag)
    command: ODCommand = (
        RawCommand(tag, bytes(data[start:stop]))
        if cls is None
        else _read_body(cls, data, start, stop, 0)
    )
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


def build_od_commands(commands: list[ODCommand]) -> bytes:
    """The bytes of one OD-stream access unit holding `commands`."""
    return b"".join(build_descriptor(c) for c in commands)
