"""Unquantised SF value coding and the MF field frame (ISO/IEC 14496-11 Field(), MFField()).

SF values (Python values as in `bifs.fields`):
    SFBool 1 bit; SFInt32 32-bit two's complement; SFFloat IEEE single (or GPAC's mantissa
    float when the active QP asks for useEfficientCoding); SFTime IEEE double;
    SFVec2f/3f/4f, SFColor, SFRotation 2/3/4/3/4 SFFloats;
    SFString nbBits(5) = bits(len), len(nbBits), len bytes (UTF-8);
    SFURL isOD(1) then ODID(10) or an SFString;
    SFImage width(12) height(12) numComponents-1(2) then width*height*components bytes.
MF frame: reserved(1)=0, isList(1); list: {endFlag=0, value}... endFlag=1;
    vector: nbBits(5), count(nbBits), values. GPAC picks list when bits(count)+5 > count+1.
"""

from __future__ import annotations

import struct
from typing import Any

from bifs.fields import SFImageValue
from mp4fba.bits import BitReader, BitWriter, bits_for
from mp4fba.errors import Mp4fbaError

MAX_MF_ITEMS = 1 << 24  # a list longer than this is refused (it cannot fit a sane AU anyway)


# ------------------------------------------------------------------ mantissa float


def write_mantissa_float(out: BitWriter, value: float) -> None:
    """GPAC's 'efficient' float coding (QP useEfficientCoding): lossy, 4..31 bits."""
    if value == 0:
        out.write(0, 4)
        return
    bits = int.from_bytes(struct.pack(">f", value), "big")
    sign = (bits >> 31) & 1
    mantissa = (bits & 0x7FFFFF) >> 9
    exponent = ((bits >> 23) & 0xFF) - 127
    exp_sign = 0
    if exponent:
        if exponent < 0:
            exp_sign, exponent = 1, -exponent
        top = exponent.bit_length() - 1
        exp_rest = exponent & ~(1 << top)
        exp_length = top + 1
    else:
        exp_rest, exp_length = 0, 0
    mant_bits = mantissa.bit_length()
    out.write(mant_bits + 1, 4)
    out.write(exp_length, 3)
    out.write(sign, 1)
    out.write(mantissa, mant_bits)
    if exp_length:
        out.write(exp_sign, 1)
        out.write(exp_rest, exp_length - 1)


def read_mantissa_float(reader: BitReader) -> float:
    """Inverse of `write_mantissa_float`."""
    mant_length = reader.read(4, "a mantissa length")
    if not mant_length:
        return 0.0
    exp_length = reader.read(3, "an exponent length")
    sign = reader.read(1, "a mantissa sign")
    mantissa = reader.read(mant_length - 1, "a mantissa")
    exponent = 127
    if exp_length:
        exp_sign = reader.read(1, "an exponent sign")
        rest = reader.read(exp_length - 1, "an exponent")
        exponent += (1 - 2 * exp_sign) * ((1 << (exp_length - 1)) + rest)
    bits = (sign << 31) | ((exponent & 0xFF) << 23) | ((mantissa << 9) & 0x7FFFFF)
    return float(struct.unpack(">f", bits.to_bytes(4, "big"))[0])


# ------------------------------------------------------------------ SF values

FLOAT_COUNTS = {
    "SFFloat": 1,
    "SFVec2f": 2,
    "SFVec3f": 3,
    "SFColor": 3,
    "SFRotation": 4,
    "SFVec4f": 4,
}


def write_string(out: BitWriter, text: str) -> None:
    """SFString: nbBits(5), length(nbBits), the UTF-8 bytes."""
    data = text.encode("utf-8")
    nbits = bits_for(len(data))
    if nbits > 31:
        raise Mp4fbaError(f"a string of {len(data)} bytes is too long for BIFS")
    out.write(nbits, 5)
    out.write(len(data), nbits)
    out.write_bytes(data)


def read_string(reader: BitReader) -> str:
    """Inverse of `write_string` (the length is checked against the AU before reading)."""
    start = reader.pos
    nbits = reader.read(5, "a string length size")
    length = reader.read(nbits, "a string length")
    data = reader.read_bytes(length, "a string")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise reader.error("a string is not valid UTF-8", bit=start) from None


def write_sf_value(out: BitWriter, field_type: str, value: Any, efficient_float: bool) -> None:
    """Write one unquantised non-node SF value."""
    try:
        _write_sf(out, field_type, value, efficient_float)
    except (TypeError, ValueError, OverflowError) as error:
        raise Mp4fbaError(f"{value!r} cannot be coded as {field_type}: {error}") from None


def _write_sf(out: BitWriter, field_type: str, value: Any, efficient_float: bool) -> None:
    count = FLOAT_COUNTS.get(field_type)
    if count is not None:
        items = (value,) if count == 1 else tuple(value)
        if len(items) != count:
            raise Mp4fbaError(f"{field_type} needs {count} numbers, not {len(items)}")
        for item in items:
            if efficient_float:
                write_mantissa_float(out, float(item))
            else:
                out.write_float(float(item))
    elif field_type == "SFBool":
        out.write_bool(bool(value))
    elif field_type == "SFInt32":
        number = int(value)
        if not -(1 << 31) <= number < (1 << 31):
            raise Mp4fbaError(f"{number} does not fit an SFInt32")
        out.write(number, 32)
    elif field_type == "SFTime":
        out.write_double(float(value))
    elif field_type == "SFString":
        write_string(out, str(value))
    elif field_type == "SFURL":
        if isinstance(value, int) and not isinstance(value, bool):
            if not 0 <= value < 1024:
                raise Mp4fbaError(f"object descriptor ID {value} does not fit 10 bits")
            out.write(1, 1)
            out.write(value, 10)
        else:
            out.write(0, 1)
            write_string(out, str(value))
    elif field_type == "SFImage":
        image = SFImageValue(*value)
        if not (
            0 <= image.width < 4096 and 0 <= image.height < 4096 and 1 <= image.components <= 4
        ):
            raise Mp4fbaError(
                f"SFImage {image.width}x{image.height}x{image.components} does not "
                "fit BIFS (12-bit sizes, 1-4 components)"
            )
        if len(image.pixels) != image.width * image.height:
            raise Mp4fbaError("SFImage pixel count differs from width x height")
        out.write(image.width, 12)
        out.write(image.height, 12)
        out.write(image.components - 1, 2)
        width = 8 * image.components
        for pixel in image.pixels:
            if not 0 <= int(pixel) < 1 << width:
                raise Mp4fbaError(
                    f"SFImage pixel {pixel} does not fit {image.components} unsigned byte(s)"
                )
            out.write(int(pixel), width)
    else:
        raise Mp4fbaError(f"BIFS coding of {field_type} fields is not supported")


def read_sf_value(reader: BitReader, field_type: str, efficient_float: bool) -> Any:
    """Read one unquantised non-node SF value."""
    count = FLOAT_COUNTS.get(field_type)
    if count is not None:
        if efficient_float:
            items = tuple(read_mantissa_float(reader) for _ in range(count))
        else:
            items = tuple(reader.read_float(f"an {field_type}") for _ in range(count))
        return items[0] if count == 1 else items
    if field_type == "SFBool":
        return reader.read_bool("an SFBool")
    if field_type == "SFInt32":
        return reader.read_signed(32, "an SFInt32")
    if field_type == "SFTime":
        return reader.read_double("an SFTime")
    if field_type == "SFString":
        return read_string(reader)
    if field_type == "SFURL":
        if reader.read_bool("an SFURL isOD flag"):
            return reader.read(10, "an object descriptor ID")
        return read_string(reader)
    if field_type == "SFImage":
        width = reader.read(12, "an SFImage width")
        height = reader.read(12, "an SFImage height")
        components = reader.read(2, "an SFImage component count") + 1
        size = width * height * components
        if reader.remaining() < 8 * size:
            raise reader.error(
                f"an SFImage of {width}x{height}x{components} bytes runs past "
                "the end of the access unit"
            )
        pixels = tuple(reader.read(8 * components, "a pixel") for _ in range(width * height))
        return SFImageValue(width, height, components, pixels)
    raise reader.error(f"BIFS decoding of {field_type} fields is not supported")


# ------------------------------------------------------------------ MF vectors in bulk

_BULK_DTYPES = {
    "SFInt32": (">i4", 1),
    "SFFloat": (">f4", 1),
    "SFVec2f": (">f4", 2),
    "SFVec3f": (">f4", 3),
    "SFColor": (">f4", 3),
    "SFRotation": (">f4", 4),
    "SFVec4f": (">f4", 4),
}


def write_bulk(out: BitWriter, sf_type: str, values: Any) -> bool:
    """Write plain (unquantised, 32-bit) values back to back in one go; False if not possible
    (another type, or a value that does not fit), so the caller codes them one by one."""
    spec = _BULK_DTYPES.get(sf_type)
    if spec is None:
        return False
    dtype, width = spec
    try:
        flat = list(values) if width == 1 else [x for item in values for x in item]
        if len(flat) != width * len(values):
            return False
        if dtype == ">i4" and not all(isinstance(v, int) for v in flat):
            return False
        data = struct.pack(f">{len(flat)}{'i' if dtype == '>i4' else 'f'}", *flat)
    except (TypeError, ValueError, OverflowError, struct.error):
        return False
    out.write(int.from_bytes(data, "big"), 8 * len(data))
    return True


def read_bulk(reader: BitReader, sf_type: str, count: int) -> list[Any] | None:
    """Read `count` plain 32-bit values at once (None for types without a bulk form)."""
    spec = _BULK_DTYPES.get(sf_type)
    if spec is None:
        return None
    dtype, width = spec
    raw = reader.read_bytes(4 * width * count, f"{count} {sf_type} values")
    numbers = struct.unpack(f">{width * count}{'i' if dtype == '>i4' else 'f'}", raw)
    if width == 1:
        return list(numbers)
    return list(zip(*[iter(numbers)] * width))


# ------------------------------------------------------------------ MF frame


def mf_uses_list(count: int) -> bool:
    """GPAC's choice between list and vector MF coding."""
    return count == 0 or bits_for(count) + 5 > count + 1


def write_mf_header(out: BitWriter, count: int) -> bool:
    """Write reserved + isList (+ vector count); returns True for list mode."""
    out.write(0, 1)
    if count == 0:
        out.write(1, 1)
        return True
    use_list = mf_uses_list(count)
    out.write_bool(use_list)
    if not use_list:
        nbits = bits_for(count)
        out.write(nbits, 5)
        out.write(count, nbits)
    return use_list


def read_mf_header(reader: BitReader) -> int | None:
    """Read reserved + isList; returns the vector count, or None for list mode."""
    reader.read(1, "the MF reserved bit")
    if reader.read_bool("the MF isList flag"):
        return None
    nbits = reader.read(5, "an MF count size")
    count = reader.read(nbits, "an MF count")
    if count > MAX_MF_ITEMS or count > reader.remaining():
        raise reader.error(f"an MF field claims {count} values, more than the access unit can hold")
    return count


def read_mantissa_floats(reader: BitReader, count: int) -> list[float]:
    """`count` values of `read_mantissa_float`, read with the reader's bytes at hand (the
    same bits and checks, without a call per field)."""
    data, pos, end = reader.data, reader.pos, reader.end
    unpack = struct.Struct(">f").unpack
    out: list[float] = []

    def take(nbits: int) -> int:
        nonlocal pos
        if pos + nbits > end:
            reader.pos = pos
            raise reader.error(
                f"the access unit ends at bit {end}, but a mantissa float needs "
                f"{nbits} bits here (truncated or corrupt BIFS)"
            )
        first, last = pos >> 3, (pos + nbits + 7) >> 3
        value = (int.from_bytes(data[first:last], "big") >> (last * 8 - pos - nbits)) & (
            (1 << nbits) - 1
        )
        pos += nbits
        return value

    for _ in range(count):
        mant_length = take(4)
        if not mant_length:
            out.append(0.0)
            continue
        head = take(4)  # exponent length (3) and sign (1)
        exp_length, sign = head >> 1, head & 1
        mantissa = take(mant_length - 1) if mant_length > 1 else 0
        exponent = 127
        if exp_length:
            exp_sign = take(1)
            rest = take(exp_length - 1) if exp_length > 1 else 0
            exponent += (1 - 2 * exp_sign) * ((1 << (exp_length - 1)) + rest)
        bits = (sign << 31) | ((exponent & 0xFF) << 23) | ((mantissa << 9) & 0x7FFFFF)
        out.append(float(unpack(bits.to_bytes(4, "big"))[0]))
    reader.pos = pos
    return out
