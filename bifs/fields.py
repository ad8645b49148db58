"""BIFS field types and their Python values, with the XMT-A text syntax of each.

Python value of each field type (what `Node.fields` holds):

==================  ===========================================================
SFBool              ``bool``
SFInt32             ``int`` (32-bit signed)
SFFloat, SFTime     ``float`` (SFFloat must fit a 32-bit float, SFTime is 64-bit)
SFString            ``str``
SFVec2f             ``(x, y)`` tuple of floats
SFVec3f, SFColor    ``(x, y, z)`` / ``(r, g, b)``
SFRotation          ``(x, y, z, angle)``
SFVec4f             ``(x, y, z, w)``
SFImage             ``SFImageValue(width, height, components, pixels)``
SFURL               ``str`` (a URL) or ``int`` (an object descriptor ID, ``od://20``)
SFNode              ``Node``, ``Use`` or ``None`` (NULL)
SFCommandBuffer     ``list`` of scene commands (``bifs.scene``)
MFxxx               ``list`` of the SF values (MFNode: of ``Node``/``Use``)
MFScript            ``list[str]`` (script URLs or inline source)
MFAttrRef           ``list[str]``
==================  ===========================================================

`parse_value` reads the XMT-A attribute text of a non-node field; `format_value` writes it
back so that `parse_value(t, format_value(t, v)) == v` for every valid value.
"""

from __future__ import annotations

import math
import re
import struct
import sys
from typing import Any, NamedTuple

from mp4fba.errors import Mp4fbaError

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
FLOAT32_MAX: float = struct.unpack(">f", b"\x7f\x7f\xff\xff")[0]


class SFImageValue(NamedTuple):
    """An SFImage: size, components per pixel (1-4) and one packed integer per pixel."""

    width: int
    height: int
    components: int
    pixels: tuple[int, ...]


# SF type -> number of floats in one value (the "vector" types)
VECTOR_SIZES = {"SFVec2f": 2, "SFVec3f": 3, "SFColor": 3, "SFRotation": 4, "SFVec4f": 4}
SCALAR_TYPES = ("SFBool", "SFInt32", "SFFloat", "SFTime")
TEXT_TYPES = ("SFString", "SFURL", "SFScript", "SFAttrRef")
NODE_TYPES = ("SFNode", "MFNode")
# MF types whose element type is not simply "SF" + rest
_MF_ELEMENT = {"MFScript": "SFScript", "MFAttrRef": "SFAttrRef"}

ALL_FIELD_TYPES = (
    "SFBool",
    "SFInt32",
    "SFFloat",
    "SFTime",
    "SFString",
    "SFVec2f",
    "SFVec3f",
    "SFVec4f",
    "SFColor",
    "SFRotation",
    "SFImage",
    "SFURL",
    "SFNode",
    "SFCommandBuffer",
    "MFBool",
    "MFInt32",
    "MFFloat",
    "MFTime",
    "MFString",
    "MFVec2f",
    "MFVec3f",
    "MFVec4f",
    "MFColor",
    "MFRotation",
    "MFURL",
    "MFNode",
    "MFScript",
    "MFAttrRef",
)

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+|[+-]?0[xX][0-9a-fA-F]+", re.ASCII)
_SEPARATORS = re.compile(r"[\s,]+")
# characters of a plain decimal / float list; translate() deletes them, leaving any others
_NOT_DECIMAL = str.maketrans("", "", "0123456789+-, \t\n\r")
_NOT_FLOAT = str.maketrans("", "", "0123456789+-.eE, \t\n\r")


def is_mf(field_type: str) -> bool:
    """True for multiple-value field types (MFxxx)."""
    return field_type.startswith("MF")


def is_node_field(field_type: str) -> bool:
    """True for SFNode and MFNode."""
    return field_type in NODE_TYPES


def sf_type(field_type: str) -> str:
    """The single-value type of a field type: MFVec3f -> SFVec3f, SFInt32 -> SFInt32."""
    if not is_mf(field_type):
        return field_type
    return _MF_ELEMENT.get(field_type, "SF" + field_type[2:])


def bad_value(field_type: str, text: str, why: str) -> Mp4fbaError:
    """The error for text that is not a valid value of `field_type`."""
    shown = text if len(text) <= 60 else text[:57] + "..."
    return Mp4fbaError(
        f"{shown!r} is not a valid {field_type} value: {why}", rule="XMT-A field syntax"
    )


# ---------------------------------------------------------------- reading


def parse_value(field_type: str, text: str) -> Any:
    """Parse the XMT-A text of a non-node field value of `field_type` (Mp4fbaError if invalid)."""
    if field_type in NODE_TYPES or field_type == "SFCommandBuffer":
        raise bad_value(field_type, text, "node and command fields are written as child elements")
    if field_type not in ALL_FIELD_TYPES:
        raise Mp4fbaError(f"unknown field type {field_type}")
    if field_type in ("MFString", "MFURL", "MFScript", "MFAttrRef"):
        items = split_strings(text, field_type)
        return [_parse_url_item(item) if field_type == "MFURL" else item for item in items]
    if is_mf(field_type):
        return _parse_number_list(field_type, text)
    return _parse_single(field_type, text)


def _parse_single(field_type: str, text: str) -> Any:
    if field_type == "SFString":
        return text
    if field_type == "SFURL":
        items = split_strings(text, field_type) if text.strip().startswith(('"', "'")) else [text]
        if len(items) != 1:
            raise bad_value(field_type, text, "an SFURL holds exactly one URL")
        return _parse_url_item(items[0])
    if field_type == "SFImage":
        return _parse_image(text)
    words = [w for w in _SEPARATORS.split(text.strip()) if w]
    if field_type == "SFBool":
        if len(words) != 1:
            raise bad_value(field_type, text, "expected true or false")
        return _parse_bool(field_type, words[0])
    size = VECTOR_SIZES.get(field_type, 1)
    if len(words) != size:
        raise bad_value(
            field_type, text, f"expected {size} number{'s' if size > 1 else ''}, found {len(words)}"
        )
    if field_type == "SFInt32":
        return _parse_int(field_type, words[0])
    numbers = tuple(_parse_float(field_type, w) for w in words)
    return numbers[0] if size == 1 else numbers


def _parse_number_list(field_type: str, text: str) -> list[Any]:
    element = sf_type(field_type)
    words = text.replace(",", " ").split()
    if element == "SFBool":
        return [_parse_bool(field_type, w) for w in words]
    if element == "SFInt32":
        return _parse_int_list(field_type, text, words)
    size = VECTOR_SIZES.get(element, 1)
    if len(words) % size:
        raise bad_value(
            field_type, text, f"{len(words)} numbers do not make whole {size}-component values"
        )
    numbers = _parse_float_list(field_type, text, words)
    if size == 1:
        return numbers
    return [tuple(numbers[i : i + size]) for i in range(0, len(numbers), size)]


def _parse_int_list(field_type: str, text: str, words: list[str]) -> list[int]:
    """Integers of an MF list. Fast path: the text holds only digits, signs and separators,
    so int() accepts exactly what the strict syntax does; anything else takes the slow path,
    which names the bad word."""
    if not text.translate(_NOT_DECIMAL):
        try:
            values = list(map(int, words))
        except ValueError:
            values = None
        if values is not None and (
            not values or (min(values) >= INT32_MIN and max(values) <= INT32_MAX)
        ):
            return values
    return [_parse_int(field_type, w) for w in words]


def _parse_float_list(field_type: str, text: str, words: list[str]) -> list[float]:
    """Numbers of an MF list. Fast path: only digits, signs, '.', 'e', 'E' and separators,
    so float() accepts exactly the strict decimal syntax (no inf, nan or '_')."""
    if not text.translate(_NOT_FLOAT):
        try:
            values = list(map(float, words))
        except ValueError:
            values = None
        limit = sys.float_info.max if sf_type(field_type) == "SFTime" else FLOAT32_MAX
        if values is not None and (not values or max(map(abs, values)) <= limit):
            return values
    return [_parse_float(field_type, w) for w in words]


def _parse_bool(field_type: str, word: str) -> bool:
    lowered = word.lower()
    if lowered in ("true", "1"):
        return True
    if lowered in ("false", "0"):
        return False
    raise bad_value(field_type, word, "expected true or false")


def _parse_int(field_type: str, word: str) -> int:
    if not _INTEGER.fullmatch(word):
        raise bad_value(field_type, word, "expected an integer")
    value = int(word, 0) if "x" in word.lower() else int(word)
    if not INT32_MIN <= value <= INT32_MAX:
        raise bad_value(field_type, word, "outside the 32-bit signed range")
    return value


def _parse_float(field_type: str, word: str) -> float:
    if not _NUMBER.fullmatch(word):
        raise bad_value(field_type, word, "expected a decimal number")
    value = float(word)
    if not math.isfinite(value) or (sf_type(field_type) != "SFTime" and abs(value) > FLOAT32_MAX):
        limit = "a 64-bit" if sf_type(field_type) == "SFTime" else "a 32-bit"
        raise bad_value(field_type, word, f"does not fit {limit} float")
    return value


def _parse_pixel(word: str, components: int) -> int:
    """An SFImage pixel: an unsigned number of `components` bytes (0xFFFFFF00 is RGBA)."""
    if not _INTEGER.fullmatch(word):
        raise bad_value("SFImage", word, "expected an integer pixel")
    value = int(word, 0) if "x" in word.lower() else int(word)
    if not 0 <= value < 1 << (8 * max(components, 1)):
        raise bad_value(
            "SFImage",
            word,
            f"a pixel of {components} component(s) is an unsigned "
            f"number below 2^{8 * max(components, 1)}",
        )
    return value


def _parse_image(text: str) -> SFImageValue:
    words = [w for w in _SEPARATORS.split(text.strip()) if w]
    if len(words) < 3:
        raise bad_value("SFImage", text, "expected width, height and components")
    width, height, components = (_parse_int("SFImage", w) for w in words[:3])
    if width < 0 or height < 0 or not 0 <= components <= 4:
        raise bad_value("SFImage", text, "negative size or components outside 0-4")
    pixels = tuple(_parse_pixel(w, components) for w in words[3:])
    if len(pixels) != width * height:
        raise bad_value(
            "SFImage", text, f"{width}x{height} needs {width * height} pixels, found {len(pixels)}"
        )
    return SFImageValue(width, height, components, pixels)


_OD_URL = re.compile(r"od:(?://)?(\d+)", re.ASCII)


def _parse_url_item(item: str) -> str | int:
    """An URL item: `od://N` or `od:N` with a number is the object descriptor ID N."""
    match = _OD_URL.fullmatch(item.strip())
    if match:
        return int(match.group(1))
    return item


def split_strings(text: str, field_type: str = "MFString") -> list[str]:
    """Split `"a" "b"` (or 'a' 'b', commas allowed) into items; unquoted text is one item."""
    stripped = text.strip()
    if not stripped:
        return []
    if stripped[0] not in "\"'":
        return [text]
    items: list[str] = []
    position = 0
    length = len(text)
    while True:
        while position < length and (text[position].isspace() or text[position] == ","):
            position += 1
        if position >= length:
            return items
        quote = text[position]
        if quote not in "\"'":
            raise bad_value(field_type, text, f"text outside quotes at character {position + 1}")
        position += 1
        chars: list[str] = []
        while True:
            if position >= length:
                raise bad_value(field_type, text, "a quoted string is not closed")
            char = text[position]
            if char == "\\" and position + 1 < length:
                chars.append(text[position + 1])
                position += 2
                continue
            position += 1
            if char == quote:
                break
            chars.append(char)
        items.append("".join(chars))


# ---------------------------------------------------------------- writing


def format_number(value: float) -> str:
    """Shortest text that reads back as the same float (integers without a fraction, and
    -0 keeps its sign: BIFS codes it with the sign bit set)."""
    if value == 0 and math.copysign(1.0, value) < 0:
        return "-0"
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


def quote_string(item: str) -> str:
    """One MFString item in double quotes, with \\ and \" escaped."""
    return '"' + item.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _format_url(item: str | int) -> str:
    return f"od://{item}" if isinstance(item, int) else item


def format_value(field_type: str, value: Any) -> str:
    """Write a non-node field value as XMT-A attribute text (inverse of `parse_value`)."""
    if field_type in NODE_TYPES or field_type == "SFCommandBuffer":
        raise Mp4fbaError(f"{field_type} values are written as child elements, not as text")
    if field_type in ("MFString", "MFURL", "MFScript", "MFAttrRef"):
        items = [_format_url(v) for v in value] if field_type == "MFURL" else list(value)
        return " ".join(quote_string(item) for item in items)
    if is_mf(field_type):
        element = sf_type(field_type)
        return " ".join(_format_single(element, item) for item in value)
    if field_type == "SFURL":
        text = _format_url(value)
        return quote_string(text) if text[:1] in ('"', "'") or text != text.strip() else text
    return _format_single(field_type, value)


def _format_single(field_type: str, value: Any) -> str:
    if field_type == "SFBool":
        return "true" if value else "false"
    if field_type == "SFInt32":
        return str(int(value))
    if field_type == "SFString":
        return str(value)
    if field_type == "SFImage":
        image = SFImageValue(*value)
        return " ".join(
            str(int(n)) for n in (image.width, image.height, image.components, *image.pixels)
        )
    if field_type in VECTOR_SIZES:
        return " ".join(format_number(v) for v in value)
    return format_number(value)


# ---------------------------------------------------------------- values in code


def validate_value(field_type: str, value: Any) -> None:
    """Raise Mp4fbaError unless `value` is a well-formed Python value of a non-node field type."""
    if is_mf(field_type) and field_type not in ("MFNode",):
        if not isinstance(value, list):
            raise Mp4fbaError(f"a {field_type} value must be a list, not {type(value).__name__}")
        for item in value:
            validate_value(sf_type(field_type), item)
        return
    ok: bool
    if field_type == "SFBool":
        ok = isinstance(value, bool)
    elif field_type == "SFInt32":
        ok = (
            isinstance(value, int)
            and not isinstance(value, bool)
            and INT32_MIN <= value <= INT32_MAX
        )
    elif field_type in ("SFFloat", "SFTime"):
        ok = (
            isinstance(value, (int, float))
            and not isinstance(value, bool)
            and math.isfinite(value)
            and (field_type == "SFTime" or abs(value) <= FLOAT32_MAX)
        )
    elif field_type in ("SFString", "SFScript", "SFAttrRef"):
        ok = isinstance(value, str)
    elif field_type == "SFURL":
        ok = isinstance(value, str) or (
            isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 1024
        )
    elif field_type in VECTOR_SIZES:
        ok = (
            isinstance(value, tuple)
            and len(value) == VECTOR_SIZES[field_type]
            and all(
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and abs(v) <= FLOAT32_MAX
                for v in value
            )
        )
    elif field_type == "SFImage":
        ok = isinstance(value, tuple) and len(value) == 4 and len(value[3]) == value[0] * value[1]
    else:
        ok = True
    if not ok:
        raise Mp4fbaError(f"{value!r} is not a valid {field_type} value")


def float32(value: float) -> float:
    """The nearest 32-bit float (as BIFS codes an unquantised SFFloat)."""
    return float(struct.unpack(">f", struct.pack(">f", value))[0])


def parse_table_default(field_type: str, text: str | None) -> Any:
    """A node-table default (template text: `+I`, `NULL`, `[ 0 0 0, 1 1 1 ]`, `"PLAIN"`) as a value.

    Infinities become ``math.inf``/``-math.inf`` (also for integer fields, where they are a
    "no value" mark); events (`text` None) give None.
    """
    if text is None:
        return None
    if field_type == "SFNode":
        return None
    if is_mf(field_type) and field_type != "MFNode":
        inner = text.strip()
        if inner.startswith("[") and inner.endswith("]"):
            inner = inner[1:-1]
        if field_type in ("MFString", "MFURL", "MFScript", "MFAttrRef"):
            items = split_strings(inner, field_type) if inner.strip() else []
            return [item for item in items if item != "" or field_type == "MFString"]
        return parse_value(field_type, inner) if inner.strip() else []
    if field_type == "MFNode":
        return []
    if field_type == "SFCommandBuffer":
        return []
    if field_type in ("SFString", "SFURL"):
        stripped = text.strip()
        if stripped == "NULL":
            return ""
        return stripped[1:-1] if stripped[:1] == '"' and stripped[-1:] == '"' else stripped
    words = text.split()
    if (
        field_type in ("SFInt32", "SFFloat", "SFTime")
        and len(words) == 1
        and words[0] in ("+I", "I", "-I")
    ):
        return -math.inf if words[0] == "-I" else math.inf
    if field_type in VECTOR_SIZES and any(w in ("+I", "I", "-I") for w in words):
        return tuple(
            -math.inf if w == "-I" else math.inf if w in ("+I", "I") else float(w) for w in words
        )
    if field_type == "SFBool":
        return text.strip().upper() == "TRUE"
    if field_type == "SFFloat":
        return float32(float(text))
    return parse_value(field_type, text)


def parse_gpac_default(field_type: str, raw: Any) -> Any:
    """GPAC's fresh-node value from the table (`FIX_MAX`, INT_MIN, lists of strings) as a value.

    GPAC's encoder never writes a field equal to this value.
    """
    if raw is None:
        return None
    if field_type == "SFNode":
        return None
    if field_type == "MFNode" or field_type == "SFCommandBuffer":
        return []
    if field_type == "SFInt32":
        return int(raw)
    if field_type in ("SFString", "SFURL"):
        return str(raw)
    if field_type == "SFBool":
        return str(raw).upper() == "TRUE"

    def number(word: str) -> float:
        if word == "FIX_MAX":
            return FLOAT32_MAX
        if word == "FIX_MIN":
            return -FLOAT32_MAX
        return float(word)

    if field_type in ("SFFloat",):
        return float32(number(str(raw)))
    if field_type == "SFTime":
        return number(str(raw))
    if field_type in VECTOR_SIZES:
        return tuple(float32(number(w)) for w in str(raw).split())
    if field_type == "SFImage":
        return SFImageValue(0, 0, 0, ())
    if is_mf(field_type):
        element = sf_type(field_type)
        items = list(raw)
        if element in ("SFString", "SFURL", "SFScript", "SFAttrRef"):
            return [_parse_url_item(i) if element == "SFURL" else str(i) for i in items]
        if element == "SFInt32":
            return [int(i) for i in items]
        if element == "SFBool":
            return [str(i).upper() == "TRUE" for i in items]
        if element in VECTOR_SIZES:
            return [tuple(float32(number(w)) for w in str(i).split()) for i in items]
        if element == "SFTime":
            return [number(str(i)) for i in items]
        return [float32(number(str(i))) for i in items]
    raise Mp4fbaError(f"cannot read the GPAC default {raw!r} of a {field_type} field")
