"""The package's bit reader and bit writer: fields of any width, most significant bit first.

Every bit syntax of the standards here is written MSB first with no alignment between fields:
the FBA stream (14496-2), BIFS commands (14496-11, as GPAC's `gf_bs_*`), the SL packet header
and OD commands (14496-1), the decoder configs. `BitReader` and `BitWriter` serve them all;
`read_bits_at` is the positional read of the decoders that keep their own bit offset (the FBA
decoder). Reading past the end raises `Mp4fbaError` with the bit offset, so a cut stream never
escapes as another exception. The compiled arithmetic coder (mp4fba/fba/_sac.pyx) keeps its
own inner loop; the grammars over bit-expanded bytes are in `mp4fba.bitgrammar`.
"""

from __future__ import annotations

import struct

from mp4fba.errors import Mp4fbaError

_FLUSH_BITS = 64  # the writer moves whole bytes out of its accumulator past this size
_DIGITS = bytes.maketrans(b"\x00\x01", b"01")


def bits_for(value: int) -> int:
    """Smallest k with value < 2**k (GPAC `gf_get_bit_size`): bits(0)=0, bits(1)=1, bits(4)=3."""
    return int(value).bit_length() if value > 0 else 0


def read_bits_at(data: bytes, pos: int, nbits: int) -> int:
    """The unsigned `nbits`-bit field at bit `pos` of `data` (the caller checks the end)."""
    first = pos >> 3
    last = (pos + nbits + 7) >> 3
    return (int.from_bytes(data[first:last], "big") >> (last * 8 - pos - nbits)) & (
        (1 << nbits) - 1
    )


def bit_at(data: bytes, pos: int) -> int:
    """The bit at offset `pos` of `data`."""
    return (data[pos >> 3] >> (7 - (pos & 7))) & 1


class BitWriter:
    """Append bit fields MSB first; `getvalue()` pads the last byte with zeros."""

    __slots__ = ("_acc", "_nacc", "_out", "trace")

    def __init__(self, trace: list[tuple[int, int, int]] | None = None) -> None:
        self._out = bytearray()
        self._acc = 0
        self._nacc = 0
        self.trace = trace  # when a list: (bit offset, nbits, value) of every write, for tests

    def write(self, value: int, nbits: int) -> None:
        """Write the low `nbits` of `value` (two's complement for negative values)."""
        if nbits <= 0:
            return
        if self.trace is not None:
            self.trace.append((self.tell(), nbits, value & ((1 << nbits) - 1)))
        self._acc = (self._acc << nbits) | (value & ((1 << nbits) - 1))
        self._nacc += nbits
        if self._nacc >= _FLUSH_BITS:
            self._flush()

    def write_bool(self, flag: bool) -> None:
        """One bit: 1 for true."""
        self.write(1 if flag else 0, 1)

    def write_float(self, value: float) -> None:
        """IEEE-754 single precision, 32 bits (GPAC `gf_bs_write_float`)."""
        self.write(int.from_bytes(struct.pack(">f", value), "big"), 32)

    def write_double(self, value: float) -> None:
        """IEEE-754 double precision, 64 bits (SFTime)."""
        self.write(int.from_bytes(struct.pack(">d", value), "big"), 64)

    def write_bytes(self, data: bytes) -> None:
        """Write whole bytes at the current (possibly unaligned) position."""
        for byte in data:
            self.write(byte, 8)

    def write_bitbytes(self, bits: bytes) -> None:
        """Append bits given one per byte (0 or 1), as construct's bit grammars build them."""
        if bits:
            self.write(int(bits.translate(_DIGITS), 2), len(bits))

    def tell(self) -> int:
        """Bits written so far."""
        return len(self._out) * 8 + self._nacc

    def _flush(self) -> None:
        whole = self._nacc // 8
        rest = self._nacc - whole * 8
        self._out += (self._acc >> rest).to_bytes(whole, "big")
        self._acc &= (1 << rest) - 1
        self._nacc = rest

    def getvalue(self) -> bytes:
        """The bytes written, the last one padded with zero bits (`gf_bs_align`)."""
        self._flush()
        if self._nacc:
            return bytes(self._out) + bytes([(self._acc << (8 - self._nacc)) & 0xFF])
        return bytes(self._out)


class BitReader:
    """Read bit fields MSB first from bytes; every overrun is an `Mp4fbaError` with the bit.

    `unit` names the data in the messages ("the access unit"), `hint` follows them ("
    (truncated or corrupt BIFS)").
    """

    def __init__(
        self,
        data: bytes,
        *,
        start_bit: int = 0,
        end_bit: int | None = None,
        unit: str = "the data",
        hint: str = "",
    ) -> None:
        self.data = bytes(data)
        self.pos = start_bit
        self.end = len(self.data) * 8 if end_bit is None else end_bit
        self.unit = unit
        self.hint = hint

    def remaining(self) -> int:
        """Bits left before the end of the data."""
        return self.end - self.pos

    def error(self, message: str, *, bit: int | None = None) -> Mp4fbaError:
        """An error located at `bit` (default: the current position)."""
        return Mp4fbaError(message, bit=self.pos if bit is None else bit)

    def read(self, nbits: int, what: str = "a field") -> int:
        """Read an unsigned `nbits`-bit integer."""
        if nbits <= 0:
            return 0
        pos = self.pos
        if pos + nbits > self.end:
            raise self.error(
                f"{self.unit} ends at bit {self.end}, but {what} needs {nbits} bits here{self.hint}"
            )
        self.pos = pos + nbits
        return read_bits_at(self.data, pos, nbits)

    def read_signed(self, nbits: int, what: str = "a signed field") -> int:
        """Read a two's-complement `nbits`-bit integer."""
        value = self.read(nbits, what)
        if nbits and value >= 1 << (nbits - 1):
            value -= 1 << nbits
        return value

    def read_bool(self, what: str = "a flag") -> bool:
        """Read one bit as a bool."""
        return self.read(1, what) == 1

    def read_float(self, what: str = "an SFFloat") -> float:
        """Read a 32-bit IEEE-754 single."""
        return float(struct.unpack(">f", self.read(32, what).to_bytes(4, "big"))[0])

    def read_double(self, what: str = "an SFTime") -> float:
        """Read a 64-bit IEEE-754 double."""
        return float(struct.unpack(">d", self.read(64, what).to_bytes(8, "big"))[0])

    def read_bytes(self, count: int, what: str = "a byte string") -> bytes:
        """Read `count` whole bytes at the current (possibly unaligned) position."""
        if count < 0 or self.pos + 8 * count > self.end:
            raise self.error(
                f"{what} of {count} bytes runs past the end of {self.unit} at bit {self.end}"
            )
        if self.pos % 8 == 0:
            start = self.pos >> 3
            self.pos += 8 * count
            return self.data[start : start + count]
        value = self.read(8 * count, what) if count else 0
        return value.to_bytes(count, "big")
