"""Whole quantised MF fields coded at once give the bits of value-by-value coding, both ways."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from bifs.codec.quant import (
    Quant,
    read_quantized,
    read_quantized_bulk,
    write_quantized,
    write_quantized_bulk,
)
from mp4fba.bits import BitReader, BitWriter

FLOATS = st.floats(-3.0, 3.0, allow_nan=False, width=32)


@settings(max_examples=200, deadline=None)
@given(
    category=st.sampled_from([1, 4, 6]),
    nbits=st.integers(1, 24),
    low=st.floats(-2.0, 0.0, width=32),
    span=st.floats(0.125, 4.0, width=32),
    values=st.lists(st.tuples(FLOATS, FLOATS, FLOATS), min_size=1, max_size=40),
)
def test_float_fields(
    category: int, nbits: int, low: float, span: float, values: list[tuple[float, float, float]]
) -> None:
    field_type = "SFVec3f" if category == 1 else "SFColor" if category == 4 else "SFFloat"
    bounds = ((low, low - 0.5, low), (low + span, low + span, low + 2 * span))
    quant = Quant(category, nbits, *bounds)  # type: ignore[arg-type]
    items: list[object] = [v[0] for v in values] if field_type == "SFFloat" else list(values)
    one, bulk = BitWriter(), BitWriter()
    for item in items:
        write_quantized(one, field_type, item, quant)
    assert write_quantized_bulk(bulk, field_type, items, quant)
    assert one.getvalue() == bulk.getvalue() and one.tell() == bulk.tell()
    data = one.getvalue()
    reader = BitReader(data)
    singles = [read_quantized(reader, field_type, quant) for _ in items]
    assert read_quantized_bulk(BitReader(data), field_type, quant, len(items)) == singles


@settings(max_examples=100, deadline=None)
@given(nbits=st.integers(1, 20), data=st.data())
def test_coordinate_indices(nbits: int, data: st.DataObject) -> None:
    top = (1 << nbits) - 2
    values = data.draw(st.lists(st.integers(-1, top), min_size=1, max_size=60))
    quant = Quant(14, nbits, (-1.0,) * 3, (0.0,) * 3, -1)
    one, bulk = BitWriter(), BitWriter()
    for value in values:
        write_quantized(one, "SFInt32", value, quant)
    assert write_quantized_bulk(bulk, "SFInt32", values, quant)
    assert one.getvalue() == bulk.getvalue()
    assert read_quantized_bulk(BitReader(one.getvalue()), "SFInt32", quant, len(values)) == values


def test_normals_and_rotations_have_no_bulk_form() -> None:
    quant = Quant(9, 8, (0.0,) * 3, (1.0,) * 3)
    assert not write_quantized_bulk(BitWriter(), "SFVec3f", [(0.0, 0.0, 1.0)], quant)
    assert read_quantized_bulk(BitReader(b"\0\0"), "SFVec3f", quant, 1) is None


@settings(max_examples=100, deadline=None)
@given(values=st.lists(st.floats(-1e6, 1e6, allow_nan=False, width=32), min_size=1, max_size=50))
def test_mantissa_floats_read_at_once(values: list[float]) -> None:
    from bifs.codec.fields import read_mantissa_float, read_mantissa_floats, write_mantissa_float

    out = BitWriter()
    for value in values:
        write_mantissa_float(out, value)
    data = out.getvalue()
    reader = BitReader(data)
    singles = [read_mantissa_float(reader) for _ in values]
    many = BitReader(data)
    assert read_mantissa_floats(many, len(values)) == singles and many.pos == reader.pos
