"""BIFS quantisation (ISO/IEC 14496-11 QuantizationParameter; GPAC `quantize.c`/`unquantize.c`).

A QuantizationParameter (QP) node met in an MFNode list becomes the active QP for its later
siblings (or, when `isLocal`, for the next sibling only). While a QP is active, every field
with a quantisation category in the node table is coded with that category's scheme:

* categories 1-8, 11, 12 (floats): `value - min` scaled to `nbBits` over [min, max], where the
  bounds are the node table's, narrowed by the QP's; only when the QP switches the category on;
* 13 (linear scalar, integers): `value - min` in the node table's `qt13_bits`, always on;
* 14 (coordinate index): `value - min` in ceil(log2(nCoord + 1)) bits, always on, where nCoord
  is the point count of the last Coordinate coded (as GPAC's quantiser counts it);
* 9, 10 (normals, rotations): direction on the unit cube (see `write_unit_sphere`).

Float arithmetic follows GPAC's float build (32-bit `Fixed`), so the integers match its bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mp4fba.bits import BitReader, BitWriter
from mp4fba.errors import Mp4fbaError

F32 = np.float32
FLOAT32_MAX = float(np.finfo(np.float32).max)

# category -> (switch field, nbBits field, min field, max field) of QuantizationParameter
CATEGORY_FIELDS: dict[int, tuple[str, str, str | None, str | None]] = {
    1: ("position3DQuant", "position3DNbBits", "position3DMin", "position3DMax"),
    2: ("position2DQuant", "position2DNbBits", "position2DMin", "position2DMax"),
    3: ("drawOrderQuant", "drawOrderNbBits", "drawOrderMin", "drawOrderMax"),
    4: ("colorQuant", "colorNbBits", "colorMin", "colorMax"),
    5: (
        "textureCoordinateQuant",
        "textureCoordinateNbBits",
        "textureCoordinateMin",
        "textureCoordinateMax",
    ),
    6: ("angleQuant", "angleNbBits", "angleMin", "angleMax"),
    7: ("scaleQuant", "scaleNbBits", "scaleMin", "scaleMax"),
    8: ("keyQuant", "keyNbBits", "keyMin", "keyMax"),
    9: ("normalQuant", "normalNbBits", None, None),
    10: ("normalQuant", "normalNbBits", None, None),
    11: ("sizeQuant", "sizeNbBits", "sizeMin", "sizeMax"),
    12: ("sizeQuant", "sizeNbBits", "sizeMin", "sizeMax"),
}
FLOAT_CATEGORIES = frozenset({1, 2, 3, 4, 5, 6, 7, 8, 11, 12})
LINEAR_SCALAR = 13
COORD_INDEX = 14
QUANTISABLE_TYPES = frozenset({"SFInt32", "SFFloat", "SFRotation", "SFVec2f", "SFVec3f", "SFColor"})


@dataclass(frozen=True)
class Quant:
    """How one field value is quantised: category, bit count and per-component bounds."""

    category: int
    nbits: int
    bmin: tuple[float, float, float]
    bmax: tuple[float, float, float]
    int_min: int = 0


def table_bound(text: Any, *, integer: bool) -> float:
    """A `gpac_bounds` entry as GPAC holds it: +I/-I become +-FLT_MAX (the INT range for ints)."""
    word = str(text)
    if word in ("+I", "I"):
        return float(2**31 - 1) if integer else FLOAT32_MAX
    if word == "-I":
        return float(-(2**31)) if integer else -FLOAT32_MAX
    return float(F32(float(word)))


class QuantState:
    """The active QP, the QP stack and the coordinate count that category 14 needs."""

    def __init__(self) -> None:
        self.active: dict[str, Any] | None = None
        self.stack: list[dict[str, Any]] = []
        self.coord_stored = False
        self.storing_coord = False
        self.num_coord = 0

    # QP activation (GPAC gf_bifs_enc_qp_set / _remove, without a scene-global QP)
    def push(self, qp: dict[str, Any]) -> None:
        """Make `qp` (QuantizationParameter field values) the active QP."""
        if self.active is not None:
            self.stack.insert(0, self.active)
        self.active = qp

    def remove(self, activate_previous: bool) -> None:
        """Drop the active QP; with `activate_previous`, restore the one below it."""
        self.active = None
        if activate_previous and self.stack:
            self.active = self.stack.pop(0)

    # category 14 bookkeeping
    def enter_coord(self, enter: bool) -> None:
        """Entering (True) or leaving (False) a Coordinate/Coordinate2D node."""
        if self.active is None:
            return
        if enter:
            self.storing_coord = True
        else:
            if self.storing_coord:
                self.coord_stored = True
            self.storing_coord = False

    def reset_coords(self) -> None:
        """Forget the stored coordinate count (leaving the geometry that used it)."""
        self.coord_stored = False
        self.storing_coord = False
        self.num_coord = 0

    def set_length(self, count: int) -> None:
        """An MF field of `count` items ended; inside a Coordinate this is the point count."""
        if self.active is None or not self.storing_coord or self.coord_stored:
            return
        self.num_coord = count

    def coord_index_bits(self) -> int:
        """Bits of a category-14 index: ceil(log(nCoord + 1) / log 2), 0 when nothing is stored."""
        if self.active is None or not self.coord_stored:
            return 0
        return math.ceil(math.log1p(self.num_coord) / math.log(2))

    def for_field(
        self, field_type: str, category: int | None, qt13_bits: int | None, gpac_bounds: Any
    ) -> Quant | None:
        """The quantisation of a field under the active QP, or None for plain coding."""
        qp = self.active
        if qp is None or not category or field_type not in QUANTISABLE_TYPES:
            return None
        integer = field_type == "SFInt32"
        if gpac_bounds:
            low = table_bound(gpac_bounds[0], integer=integer)
            high = table_bound(gpac_bounds[1], integer=integer)
        else:
            low = high = 0.0  # GPAC: a %q without %b has bounds [0, 0]
        if category == LINEAR_SCALAR:
            return Quant(category, int(qt13_bits or 0), (low,) * 3, (high,) * 3, int(low))
        if category == COORD_INDEX:
            nbits = self.coord_index_bits()
            if not nbits:
                raise Mp4fbaError(
                    "a coordinate index is quantised (category 14) before any "
                    "Coordinate was coded, so its bit count is unknown"
                )
            return Quant(category, nbits, (low,) * 3, (high,) * 3, int(low))
        if category not in CATEGORY_FIELDS:
            return None
        switch, nbits_name, min_name, max_name = CATEGORY_FIELDS[category]
        if not qp[switch]:
            return None
        nbits = int(qp[nbits_name])
        if not 1 <= nbits <= 32:
            raise Mp4fbaError(f"QuantizationParameter {nbits_name}={nbits} is outside 1..32")
        if category in (9, 10):
            return Quant(category, nbits, (0.0,) * 3, (1.0,) * 3)
        qmin = _three(qp[min_name]) if min_name else (low,) * 3
        qmax = _three(qp[max_name]) if max_name else (high,) * 3
        if category in (1, 2, 8):  # per component
            bmin = tuple(max(low, q) for q in qmin)
            bmax = tuple(min(high, q) for q in qmax)
        else:  # GPAC: one scalar bound (x) for every component
            bmin = (max(low, qmin[0]),) * 3
            bmax = (min(high, qmax[0]),) * 3
        return Quant(category, nbits, bmin, bmax)  # type: ignore[arg-type]


def _three(value: Any) -> tuple[float, float, float]:
    if isinstance(value, (tuple, list)):
        items = [float(v) for v in value] + [0.0] * (3 - len(value))
        return (items[0], items[1], items[2])
    return (float(value),) * 3


def quantize(low: float, high: float, nbits: int, value: float) -> int:
    """GPAC `Q_Quantize` in 32-bit float arithmetic: the integer for `value` in [low, high]."""
    lo, hi, v = F32(low), F32(high), F32(value)
    if v <= lo:
        return 0
    if v >= hi:
        return (1 << nbits) - 1
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = F32(v - lo) * F32((1 << nbits) - 1) / F32(hi - lo)
    return math.floor(float(F32(float(scaled) + 0.5)))


def inverse_quantize(low: float, high: float, nbits: int, value: int) -> float:
    """GPAC `Q_InverseQuantize`: the float a quantised integer stands for."""
    if value == 0:
        return float(F32(low))
    if value == (1 << nbits) - 1:
        return float(F32(high))
    with np.errstate(over="ignore", invalid="ignore"):
        step = F32(F32(high) - F32(low)) * F32(value) / F32((1 << nbits) - 1)
        return float(F32(F32(low) + step))


def write_quantized(out: BitWriter, field_type: str, value: Any, quant: Quant) -> None:
    """Write one SF value with its quantisation."""
    category = quant.category
    if category in (LINEAR_SCALAR, COORD_INDEX):
        if field_type != "SFInt32":
            raise Mp4fbaError(
                f"quantisation category {category} applies to integers, not to {field_type}"
            )
        shifted = int(value) - quant.int_min
        if not 0 <= shifted < (1 << quant.nbits):
            raise Mp4fbaError(
                f"{value} does not fit quantisation category {category} "
                f"({quant.nbits} bits from {quant.int_min})"
            )
        out.write(shifted, quant.nbits)
        return
    if category == 9:
        if field_type != "SFVec3f":
            raise Mp4fbaError("normal quantisation (category 9) applies to SFVec3f only")
        write_unit_sphere(out, quant.nbits, _normalised(value))
        return
    if category == 10:
        if field_type != "SFRotation":
            raise Mp4fbaError("rotation quantisation (category 10) applies to SFRotation only")
        write_unit_sphere(out, quant.nbits, _quaternion(value))
        return
    if field_type in ("SFInt32", "SFRotation"):
        raise Mp4fbaError(f"a {field_type} cannot be quantised as category {category}")
    components = (value,) if field_type == "SFFloat" else tuple(value)
    for index, component in enumerate(components):
        out.write(
            quantize(quant.bmin[index], quant.bmax[index], quant.nbits, component), quant.nbits
        )


def read_quantized(reader: BitReader, field_type: str, quant: Quant) -> Any:
    """Read one SF value with its quantisation."""
    category = quant.category
    if category in (LINEAR_SCALAR, COORD_INDEX):
        if field_type != "SFInt32":
            raise reader.error(f"quantisation category {category} applies to integers only")
        return reader.read(quant.nbits, f"a category-{category} integer") + quant.int_min
    if category == 9:
        comp = read_unit_sphere(reader, quant.nbits, 2)
        return _normalised(comp)
    if category == 10:
        return _rotation_from_quaternion(read_unit_sphere(reader, quant.nbits, 3))
    if field_type in ("SFInt32", "SFRotation"):
        raise reader.error(f"a {field_type} cannot be quantised as category {category}")
    count = {"SFFloat": 1, "SFVec2f": 2}.get(field_type, 3)
    values = tuple(
        inverse_quantize(
            quant.bmin[i], quant.bmax[i], quant.nbits, reader.read(quant.nbits, "a quantised value")
        )
        for i in range(count)
    )
    return values[0] if field_type == "SFFloat" else values


# ------------------------------------------------------------------ normals and rotations


def write_unit_sphere(out: BitWriter, nbits: int, comp: tuple[float, ...]) -> None:
    """Write a unit vector (2 free components) or quaternion (3) on the unit cube.

    The largest component picks the face ('orientation'); each other component c becomes
    v = (4/pi) atan(c / c_max), quantised in nbits-1 bits around the middle. This is the
    inverse of the decoder's tan(pi/4 v) (GPAC's encoder uses atan2(c_max, c), which its own
    decoder does not invert; see docs/decisions.md).
    """
    if nbits < 2:
        raise Mp4fbaError(f"normal/rotation quantisation needs at least 2 bits, not {nbits}")
    free = len(comp) - 1
    orientation = max(range(len(comp)), key=lambda i: abs(comp[i]))
    if free == 2:
        out.write(0 if comp[orientation] > 0 else 1, 1)
    out.write(orientation, 2)
    for i in range(free):
        other = comp[(orientation + i + 1) % len(comp)]
        big = comp[orientation]
        v = (4.0 / math.pi) * math.atan(other / big) if big else 0.0
        magnitude = quantize(0.0, 1.0, nbits - 1, abs(v))
        out.write((1 << (nbits - 1)) + (magnitude if v >= 0 else -magnitude), nbits)


def read_unit_sphere(reader: BitReader, nbits: int, free: int) -> tuple[float, ...]:
    """Read what `write_unit_sphere` wrote: free+1 components of a unit vector."""
    if not 2 <= nbits <= 32:
        raise reader.error(f"normal/rotation quantisation with {nbits} bits is not allowed")
    direction = 1.0
    if free == 2:
        direction = -1.0 if reader.read(1, "a normal direction") else 1.0
    orientation = reader.read(2, "an orientation")
    if free == 2 and orientation == 3:
        raise reader.error("a quantised normal has orientation 3, but only 0-2 exist")
    tangents = []
    for _ in range(free):
        value = reader.read(nbits, "a quantised component") - (1 << (nbits - 1))
        sign = 1.0 if value >= 0 else -1.0
        tangents.append(
            math.tan(math.pi / 4 * sign * inverse_quantize(0.0, 1.0, nbits - 1, int(abs(value))))
        )
    delta = direction / math.sqrt(1.0 + sum(t * t for t in tangents))
    comp = [0.0] * (free + 1)
    comp[orientation] = delta
    for i, tangent in enumerate(tangents):
        comp[(orientation + i + 1) % (free + 1)] = tangent * delta
    return tuple(float(F32(c)) for c in comp)


def _normalised(value: Any) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in value)
    length = math.sqrt(x * x + y * y + z * z)
    if not length:
        return (0.0, 0.0, 1.0)
    return (float(F32(x / length)), float(F32(y / length)), float(F32(z / length)))


def _quaternion(value: Any) -> tuple[float, float, float, float]:
    x, y, z, angle = (float(v) for v in value)
    length = math.sqrt(x * x + y * y + z * z) or 1.0
    s = math.sin(angle / 2) / length
    return (math.cos(angle / 2), x * s, y * s, z * s)


def _rotation_from_quaternion(comp: tuple[float, ...]) -> tuple[float, float, float, float]:
    q = 2 * math.acos(max(-1.0, min(1.0, comp[0])))
    s = math.sin(q / 2)
    if abs(s) <= 1e-6:
        return (0.0, 0.0, 1.0, float(F32(q)))
    return (
        float(F32(comp[1] / s)),
        float(F32(comp[2] / s)),
        float(F32(comp[3] / s)),
        float(F32(q)),
    )


# ------------------------------------------------------------------ whole MF fields at once

_BULK_WIDTHS = {"SFFloat": 1, "SFVec2f": 2, "SFVec3f": 3, "SFColor": 3, "SFInt32": 1}


def _bulk_width(field_type: str, quant: Quant) -> int | None:
    """Components per value when the category is fixed-width (not normals or rotations)."""
    width = _BULK_WIDTHS.get(field_type)
    if width is None or quant.category in (9, 10):
        return None
    if (quant.category in (LINEAR_SCALAR, COORD_INDEX)) != (field_type == "SFInt32"):
        return None
    return width


def write_quantized_bulk(out: BitWriter, field_type: str, values: Any, quant: Quant) -> bool:
    """Write every value of an MF field with one quantisation in one go (the bits of
    `write_quantized` value by value); False when the field has no fixed-width form."""
    width = _bulk_width(field_type, quant)
    if width is None or not len(values):
        return False
    try:
        array = np.asarray(values, np.float64).reshape(len(values), width)
    except (TypeError, ValueError):
        return False
    top = (1 << quant.nbits) - 1
    if field_type == "SFInt32":
        codes = array[:, 0].astype(np.int64) - quant.int_min
        bad = np.flatnonzero((codes < 0) | (codes > top))
        if len(bad):
            raise Mp4fbaError(
                f"{int(array[bad[0], 0])} does not fit quantisation category "
                f"{quant.category} ({quant.nbits} bits from {quant.int_min})"
            )
        codes = codes[:, None]
    else:
        low = np.array(quant.bmin[:width], np.float32)
        high = np.array(quant.bmax[:width], np.float32)
        v = array.astype(np.float32)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            scaled = (v - low) * np.float32(top) / (high - low)
        codes = np.floor((scaled.astype(np.float64) + 0.5).astype(np.float32)).astype(np.int64)
        codes = np.where(v <= low, 0, np.where(v >= high, top, codes))
    _write_fixed(out, codes.reshape(-1), quant.nbits)
    return True


def read_quantized_bulk(
    reader: BitReader, field_type: str, quant: Quant, count: int
) -> list[Any] | None:
    """Read `count` values of an MF field with one quantisation at once (None: no bulk form)."""
    width = _bulk_width(field_type, quant)
    if width is None or not count:
        return None
    codes = _read_fixed(reader, count * width, quant.nbits, f"{count} quantised values")
    if field_type == "SFInt32":
        return [int(c) for c in codes + quant.int_min]
    top = (1 << quant.nbits) - 1
    low = np.array(quant.bmin[:width], np.float32)
    high = np.array(quant.bmax[:width], np.float32)
    grid = codes.reshape(count, width).astype(np.float32)
    with np.errstate(over="ignore", invalid="ignore"):
        values = low + (high - low) * grid / np.float32(top)
    values = np.where(grid == 0, low, np.where(grid == top, high, values)).astype(np.float64)
    if field_type == "SFFloat":
        return [float(v) for v in values[:, 0]]
    return [tuple(float(x) for x in row) for row in values]


def _write_fixed(out: BitWriter, codes: np.ndarray[Any, Any], nbits: int) -> None:
    shifts = np.arange(nbits - 1, -1, -1, dtype=np.int64)
    bits = ((codes[:, None] >> shifts) & 1).astype(np.uint8).reshape(-1)
    pad = -len(bits) % 8
    packed = np.packbits(np.concatenate([np.zeros(pad, np.uint8), bits]))
    out.write(int.from_bytes(packed.tobytes(), "big"), len(bits))


def _read_fixed(reader: BitReader, count: int, nbits: int, what: str) -> np.ndarray[Any, Any]:
    total = count * nbits
    value = reader.read(total, what)
    nbytes = (total + 7) // 8
    raw = np.frombuffer(value.to_bytes(nbytes, "big"), np.uint8)
    bits = np.unpackbits(raw)[8 * nbytes - total :]
    weights = 1 << np.arange(nbits - 1, -1, -1, dtype=np.int64)
    codes: np.ndarray[Any, Any] = bits.reshape(count, nbits).astype(np.int64) @ weights
    return codes
