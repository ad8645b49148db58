"""The package's one bit reader and writer (mp4fba.bits), which every bit syntax uses."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mp4fba.bitgrammar import expand_bits
from mp4fba.bits import BitReader, BitWriter, bit_at, read_bits_at
from mp4fba.errors import Mp4fbaError

fields = st.lists(
    st.integers(1, 70).flatmap(lambda n: st.tuples(st.just(n), st.integers(0, (1 << n) - 1))),
    max_size=40,
)


@given(fields)
def test_fields_read_back_as_written(items: list[tuple[int, int]]) -> None:
    out = BitWriter()
    for width, value in items:
        out.write(value, width)
    data = out.getvalue()
    assert len(data) == (out.tell() + 7) // 8
    reader = BitReader(data)
    positional = 0
    for width, value in items:
        assert read_bits_at(data, positional, width) == value
        assert reader.read(width) == value
        positional += width
    assert reader.remaining() == 8 * len(data) - out.tell()


@given(st.binary(max_size=40))
def test_bit_expanded_bytes_write_the_same_bits(data: bytes) -> None:
    out = BitWriter()
    out.write_bitbytes(expand_bits(data))
    assert out.getvalue() == data
    assert [bit_at(data, i) for i in range(8 * len(data))] == list(expand_bits(data))


def test_an_overrun_names_the_data_and_its_bit() -> None:
    reader = BitReader(b"\xa5", unit="the access unit", hint=" (truncated or corrupt BIFS)")
    assert reader.read(3) == 0b101
    with pytest.raises(Mp4fbaError) as caught:
        reader.read(6, "a node ID")
    assert caught.value.bit == 3
    assert (
        "the access unit ends at bit 8, but a node ID needs 6 bits here (truncated or "
        "corrupt BIFS)" in str(caught.value)
    )


def test_negative_values_are_written_in_twos_complement() -> None:
    out = BitWriter()
    out.write(-1, 4)
    out.write(-2, 4)
    assert out.getvalue() == b"\xfe"
    assert BitReader(b"\xfe").read_signed(4) == -1
