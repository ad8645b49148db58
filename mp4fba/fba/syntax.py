"""Fixed-length syntax of the FBA stream (14496-2 fba_object()) as construct grammars.

The grammars run over the bit-expanded stream (one byte per bit, as numpy.unpackbits gives),
so that `stream.tell()` is the bit offset and frames need not be byte aligned. The
arithmetic-coded segments are not here: the decoder and encoder run them between these
grammars (arith.py).
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Sequence
from typing import Any

from construct import BitsInteger, Construct, If, RepeatUntil, SizeofError, Struct, obj_, this
from construct.core import stream_read, stream_write

from mp4fba.errors import Mp4fbaError
from mp4fba.params import BAP_GROUPS, FAP_GROUPS

FBA_OBJECT_START_CODE = 0x000001BA
FBA_OBJECT_PLANE_START_CODE = 0x000001BB
END_CODE = 0x000001B1  # visual_object_sequence_end_code, as the reference encoder ends a stream
LEGACY_OBJECT_START_CODE = 0x00000101
LEGACY_PLANE_START_CODE = 0x00000103
PLANE_START_CODES = (FBA_OBJECT_PLANE_START_CODE, LEGACY_PLANE_START_CODE)
OBJECT_START_CODES = (FBA_OBJECT_START_CODE, LEGACY_OBJECT_START_CODE)

RANGE_DELTA = 60  # one unit of a transmitted 5-bit range, in quantised units at quant 1
RANGE_MAX = 31
FAP_RANGE_GROUPS = FAP_GROUPS[1:]  # FAPs 3..68; FAPs 1 and 2 have no ranges
RANGE_LISTS = ("is_i_new_max", "is_i_new_min", "is_p_new_max", "is_p_new_min")
RULE = "14496-2 FBA syntax"

Bit = BitsInteger(1)
_BINARY_DIGITS = bytes.maketrans(b"\x00\x01", b"01")


class MarkerBit(Construct):  # type: ignore[misc]
    """marker_bit: always '1'; anything else is an error at its bit offset."""

    def _parse(self, stream: io.BytesIO, context: Any, path: str) -> int:
        offset = stream.tell()
        bit = stream_read(stream, 1, path)
        if bit != b"\x01":
            raise Mp4fbaError(
                "marker_bit is '0'; it must be '1'", bit=context_base(context) + offset, rule=RULE
            )
        return 1

    def _build(self, obj: Any, stream: io.BytesIO, context: Any, path: str) -> int:
        stream_write(stream, b"\x01", 1, path)
        return 1

    def _sizeof(self, context: Any, path: str) -> int:
        return 1


class BapMaskType(Construct):  # type: ignore[misc]
    """bap_mask_type (2 bits): 0, 1 or 3; 2 is not allowed for BAPs."""

    def _parse(self, stream: io.BytesIO, context: Any, path: str) -> int:
        offset = stream.tell()
        raw = stream_read(stream, 2, path)
        value = int(raw[0] * 2 + raw[1])
        if value == 2:
            raise Mp4fbaError(
                "bap_mask_type is 2, which is not allowed (0, 1 or 3 only)",
                bit=context_base(context) + offset,
                rule=RULE,
            )
        return value

    def _build(self, obj: int, stream: io.BytesIO, context: Any, path: str) -> int:
        stream_write(stream, bytes(((obj >> 1) & 1, obj & 1)), 2, path)
        return obj

    def _sizeof(self, context: Any, path: str) -> int:
        return 2


class RangeList(Construct):  # type: ignore[misc]
    """One list of new min/max ranges (14496-2 decode_new_minmax()).

    For each group, position j = 0..n-1 in coding order: a marker_bit when j % 4 == 0, then
    5 bits if that parameter is masked. The mask (indexed by parameter number - 1) comes from
    the context as `mask`; the value is a dict {parameter number: 0..31}.
    """

    def __init__(self, groups: Sequence[Sequence[int]]) -> None:
        super().__init__()
        self.groups = tuple(tuple(g) for g in groups)
        self._layouts: dict[bytes, tuple[int, list[int], list[int], list[int]]] = {}

    def layout(self, mask: Any) -> tuple[int, list[int], list[int], list[int]]:
        """(bits, marker offsets, value offsets, parameter numbers) of the list for a mask."""
        key = mask if isinstance(mask, bytes) else bytes(1 if m else 0 for m in mask)
        cached = self._layouts.get(key)
        if cached is None:
            markers: list[int] = []
            starts: list[int] = []
            numbers: list[int] = []
            at = 0
            for group in self.groups:
                for j, number in enumerate(group):
                    if j % 4 == 0:
                        markers.append(at)
                        at += 1
                    if key[number - 1]:
                        starts.append(at)
                        numbers.append(number)
                        at += 5
            cached = (at, markers, starts, numbers)
            if len(self._layouts) < 256:
                self._layouts[key] = cached
        return cached

    def _parse(self, stream: io.BytesIO, context: Any, path: str) -> dict[int, int]:
        size, markers, starts, numbers = self.layout(lookup(context, "mask"))
        offset = stream.tell()
        bits = stream_read(stream, size, path)
        # whole-list steps (map, find, int of 5 digits) rather than a test per bit: up to 296
        # values a list, and the fuzzer's instrumentation weighs on every Python-level test
        zero = bytes(map(bits.__getitem__, markers)).find(0)
        if zero >= 0:
            raise Mp4fbaError(
                "marker_bit before a range value is '0'; it must be '1'",
                bit=context_base(context) + offset + markers[zero],
                rule=RULE,
            )
        digits = bits.translate(_BINARY_DIGITS)
        fields = map(slice, starts, [at + 5 for at in starts])
        return dict(zip(numbers, map(int, map(digits.__getitem__, fields), itertools.repeat(2))))

    def _build(self, obj: dict[int, int], stream: io.BytesIO, context: Any, path: str) -> Any:
        size, _markers, starts, numbers = self.layout(lookup(context, "mask"))
        bits = bytearray(b"\x01" * size)
        for number, at in zip(numbers, starts):
            value = int(obj[number])
            bits[at : at + 5] = bytes((value >> (4 - i)) & 1 for i in range(5))
        stream_write(stream, bytes(bits), size, path)
        return obj

    def _sizeof(self, context: Any, path: str) -> int:
        raise SizeofError("a range list's size depends on the group masks", path=path)


def lookup(context: Any, key: str) -> Any:
    """A value given to parse/build as a keyword, seen from a nested context."""
    while context is not None:
        if key in context:
            return context[key]
        context = context.get("_")
    raise KeyError(key)


def context_base(context: Any) -> int:
    """Bit offset of the bit-expanded buffer's first bit in the whole stream (0 if not given)."""
    while context is not None:
        base = context.get("base") if hasattr(context, "get") else None
        if base is not None:
            return int(base)
        context = context.get("_") if hasattr(context, "get") else None
    return 0


time_code = Struct(
    "time_code_hours" / BitsInteger(5),
    "time_code_minutes" / BitsInteger(6),
    "marker_bit" / MarkerBit(),
    "time_code_seconds" / BitsInteger(6),
)

frame_rate_fields = Struct(
    "frame_rate" / BitsInteger(8),
    "seconds" / BitsInteger(4),
    "frequency_offset" / Bit,
)

temporal_header = Struct(
    "is_frame_rate" / Bit,
    "frame_rate" / If(this.is_frame_rate == 1, frame_rate_fields),
    "is_time_code" / Bit,
    "time_code" / If(this.is_time_code == 1, time_code),
)

fba_object_plane_header = Struct(
    "is_intra" / Bit,
    "fba_paramset_mask" / BitsInteger(2),
    "temporal" / If(this.is_intra == 1, temporal_header),
    "skip_frames" / Bit,
    "number_of_frames_to_skip" / If(this.skip_frames == 1, RepeatUntil(obj_ != 15, BitsInteger(4))),
)


def _fap_group(size: int) -> Struct:
    return Struct(
        "marker_bit" / MarkerBit(),
        "fap_mask_type" / BitsInteger(2),
        "fap_group_mask"
        / If((this.fap_mask_type == 1) | (this.fap_mask_type == 2), BitsInteger(size)),
    )


def _bap_group(size: int) -> Struct:
    return Struct(
        "marker_bit" / MarkerBit(),
        "bap_mask_type" / BapMaskType(),
        "bap_group_mask" / If(this.bap_mask_type == 1, BitsInteger(size)),
    )


new_minmax_flags = Struct(*[name / Bit for name in RANGE_LISTS])

fap_intra_header = Struct(
    "fap_quant" / BitsInteger(5),
    *[f"group{g + 1}" / _fap_group(len(group)) for g, group in enumerate(FAP_GROUPS)],
    "suggested_gender" / Bit,
    "coding_type" / Bit,
    "flags" / If(this.coding_type == 0, new_minmax_flags),
)

bap_intra_header = Struct(
    "bap_quant" / BitsInteger(5),
    *[f"group{g + 1}" / _bap_group(len(group)) for g, group in enumerate(BAP_GROUPS)],
    "suggested_gender" / Bit,
    "coding_type" / Bit,
    "flags" / If(this.coding_type == 0, new_minmax_flags),
)


def _range_lists(groups: Sequence[Sequence[int]]) -> Struct:
    return Struct(
        *[
            name[3:] / If(lambda ctx, n=name: lookup(ctx, "flags")[n], RangeList(groups))
            for name in RANGE_LISTS
        ]
    )


fap_range_lists = _range_lists(FAP_RANGE_GROUPS)
bap_range_lists = _range_lists(BAP_GROUPS)

# Compiled parsers of the grammars every frame needs (about 4x faster, STYLE.md), compiled when
# first used (7 to 30 ms each): a face stream never needs the BAP one, a body stream the FAP one.
_COMPILED_PARSERS = {
    "plane_header_parser": fba_object_plane_header,
    "fap_intra_parser": fap_intra_header,
    "bap_intra_parser": bap_intra_header,
}


def __getattr__(name: str) -> Any:
    grammar = _COMPILED_PARSERS.get(name)
    if grammar is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    parser = globals()[name] = grammar.compile()
    return parser


def group_mask_bits(mask: Sequence[bool] | Any, group: Sequence[int]) -> int:
    """The group mask as an integer, the first parameter of the group in the top bit."""
    value = 0
    for number in group:
        value = (value << 1) | (1 if mask[number - 1] else 0)
    return value


def mask_type_of(bits: int, size: int) -> int:
    """mask_type for a group mask: 0 none, 3 all, 1 some (the reference never writes 2)."""
    if bits == 0:
        return 0
    if bits == (1 << size) - 1:
        return 3
    return 1
