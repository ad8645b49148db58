"""Bit-expanded streams for construct grammars: one byte (0 or 1) per bit, MSB first.

construct's BitStruct insists on whole bytes; a grammar of BitsInteger fields run over the
bit-expanded bytes (as numpy.unpackbits gives; made here without numpy, which the decoders'
start-up need not pay for) reads fields of any width back to back, with
no byte alignment (STYLE.md). These are the conversions every such grammar needs, and the
check of the zero bits that pad its last field to a whole byte.
"""

from __future__ import annotations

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
