"""Bit-expanded streams for construct grammars: one byte (0 or 1) per bit, MSB first.

construct's BitStruct insists on whole bytes; a grammar of BitsInteger fields run over the
bit-expanded bytes (as numpy.unpackbits gives; made here without numpy, which the decoders'
start-up need not pay for) reads fields of any width back to back, with
no byte alignment (STYLE.md). These are the conversions every such grammar needs, and the
check of the zero bits that pad its last field to a whole byte.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from construct import Adapter

from mp4fba.errors import Mp4fbaError

_DIGITS_TO_BITS = bytes.maketrans(b"01", b"\x00\x01")
_BITS_TO_DIGITS = bytes.maketrans(b"\x00\x01", b"01")


def expand_bits(data: bytes | bytearray | memoryview) -> bytes:
    """One byte (0 or 1) per bit of `data`, most significant bit first."""
    data = bytes(data)
    if not data:
        return b""
    digits = format(int.from_bytes(data, "big"), f"0{len(data) * 8}b")
    return digits.encode("ascii").translate(_DIGITS_TO_BITS)


def pack_bits(bits: bytes | bytearray | memoryview) -> bytes:
    """The bytes of a bit-expanded string (each byte 0 or 1); the last byte is padded with
    zero bits."""
    bits = bytes(bits)
    if not bits:
        return b""
    pad = -len(bits) % 8
    value = int(bits.translate(_BITS_TO_DIGITS), 2) << pad
    return value.to_bytes((len(bits) + pad) // 8, "big")


def check_padding(bits: bytes, end: int, what: str) -> None:
    """Refuse what follows bit `end` (the end of `what`) unless it is < 8 zero bits."""
    rest = bits[end:]
    if len(rest) >= 8:
        raise Mp4fbaError(f"{len(rest) // 8} bytes follow the end of the {what}", bit=end)
    if any(rest):
        raise Mp4fbaError(f"the bits that pad the {what} to a whole byte must be 0", bit=end)


_Record = TypeVar("_Record")


def record_of(cls: type[_Record], parsed: Mapping[str, Any], **given: Any) -> _Record:
    """The dataclass `cls` from what a grammar parsed, the dataclass's fields having the
    grammar's names: a field the syntax left out (None) keeps its default, a list becomes a
    tuple, and the fields the grammar rebuilds (lengths, presence flags) are not the
    dataclass's. `given` fills fields the bits do not hold."""
    names = {f.name for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    values = {
        name: tuple(value) if isinstance(value, list) else value
        for name, value in parsed.items()
        if name in names and value is not None
    }
    return cls(**values, **given)


def fields_of(record: Any) -> dict[str, Any]:
    """A dataclass's fields by name: what the grammar named alike builds from."""
    return {f.name: getattr(record, f.name) for f in dataclasses.fields(record)}


class Record(Adapter):  # type: ignore[misc]
    """A grammar whose fields are the dataclass `cls`'s, parsed into and built from it."""

    def __init__(self, cls: type, subcon: Any) -> None:
        super().__init__(subcon)
        self.cls = cls

    def _decode(self, obj: Mapping[str, Any], context: Any, path: str) -> Any:
        return record_of(self.cls, obj)

    def _encode(self, obj: Any, context: Any, path: str) -> dict[str, Any]:
        return fields_of(obj)
