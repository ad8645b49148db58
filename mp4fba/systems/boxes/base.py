"""The ISO BMFF box: header, the registry of payload grammars, reading and writing a box tree.

ISO/IEC 14496-12 §4.2: `size (32) type (32) [largesize (64)] [usertype (128)]`, then the
payload. A box family module registers `BoxSpec(grammar, has_children)` for each type it knows;
the payload is parsed with the grammar, and if the box has children the bytes after the
grammar are read as boxes. Unknown boxes keep their payload byte for byte. Every size is
checked against the parent before anything is read or allocated, and errors name the box path
(`moov/trak[1]/mdia/minf/stbl/stsz`, indices 1-based as in XPath) and its byte offset.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from construct import (
    Adapter,
    BitsInteger,
    BitStruct,
    Bytes,
    Construct,
    ConstructError,
    Container,
    Default,
    Int8ub,
    Int24ub,
    Struct,
)

if TYPE_CHECKING:  # numpy is imported when a table is read: an .fba stream's info needs none
    import numpy as np
from construct.core import evaluate, stream_read, stream_write

from mp4fba.errors import Mp4fbaError

MAX_DEPTH = 32  # real files nest about 10 deep (moov/trak/mdia/minf/stbl/stsd/mp4a/esds)
RULE = "ISO/IEC 14496-12 §4.2"


@dataclass
class BoxSpec:
    """How to read the payload of one box type."""

    grammar: Construct | None  # fields at the start of the payload (None: no fields)
    has_children: bool = False  # the bytes after the fields are boxes


REGISTRY: dict[bytes, BoxSpec] = {}
RAW_INSIDE: set[tuple[bytes, bytes]] = set()  # (parent, child): a child type that means
# something else there (QuickTime's 12-byte 'mp4a' atom inside 'wave'), kept as bytes


def register(box_type: str, grammar: Construct | None, has_children: bool = False) -> None:
    """Teach the reader one box type (one line per box in each family module)."""
    REGISTRY[box_type.encode("latin-1")] = BoxSpec(grammar, has_children)


def keep_raw_inside(parent: str, box_type: str) -> None:
    """Read `box_type` as bytes where its parent is `parent` (the registry's grammar is not
    that box's there)."""
    RAW_INSIDE.add((parent.encode("latin-1"), box_type.encode("latin-1")))


def _parent_type(path: str) -> bytes:
    parts = path.split("/")
    return parts[-2].split("[")[0].encode("latin-1") if len(parts) > 1 else b""


@dataclass
class Box:
    """One box: its type, parsed fields, children, and the payload of boxes read as bytes."""

    type: bytes
    fields: Container | dict[str, Any] | None = None
    children: list[Box] = field(default_factory=list)
    payload: bytes | memoryview | None = None  # unknown boxes, mdat, free: the payload as is
    trailing: bytes = b""  # bytes after a known box's fields that are not boxes (kept)
    usertype: bytes | None = None  # 'uuid' boxes
    large_size: bool = False  # written with size == 1 and a 64-bit largesize
    offset: int = 0  # where the box starts in the file read
    size: int = 0  # its size as read
    path: str = ""

    def first(self, box_type: str) -> Box | None:
        """The first child of `box_type`, or None."""
        wanted = box_type.encode("latin-1")
        return next((c for c in self.children if c.type == wanted), None)

    def all(self, box_type: str) -> list[Box]:
        """All children of `box_type`, in order."""
        wanted = box_type.encode("latin-1")
        return [c for c in self.children if c.type == wanted]

    def find(self, path: str) -> Box | None:
        """The first box down a `/`-separated path of types, e.g. `mdia/minf/stbl`."""
        box: Box | None = self
        for part in path.split("/"):
            box = box.first(part) if box is not None else None
        return box

    @property
    def name(self) -> str:
        """The four-character type as text."""
        return self.type.decode("latin-1")


# --- grammar helpers ------------------------------------------------------------------------------

# FullBox (§4.2): spread into a grammar with `*FullBox` (construct 2.10 has no Embedded)
FullBox = ("version" / Default(Int8ub, 0), "flags" / Default(Int24ub, 0))
FullBoxHeader = Struct(*FullBox)


class NumpyTable(Construct):  # type: ignore[misc]
    """`count` records of a fixed numpy dtype, read at once; the count is checked first."""

    def __init__(self, count: Any, dtype: Any) -> None:
        super().__init__()
        self.count = count
        self.dtype = dtype

    def _dtype(self, context: Any) -> np.dtype[Any]:
        import numpy as np

        dtype: np.dtype[Any] = np.dtype(evaluate(self.dtype, context))
        return dtype

    def _parse(self, stream: Any, context: Any, path: str) -> np.ndarray[Any, Any]:
        count = evaluate(self.count, context)
        dtype = self._dtype(context)
        here = stream.tell()
        left = stream.seek(0, io.SEEK_END) - here
        stream.seek(here)
        if count * dtype.itemsize > left:
            raise ConstructError(
                f"the table claims {count} entries of {dtype.itemsize} bytes "
                f"but the box has {left} bytes left"
            )
        import numpy as np

        return np.frombuffer(stream_read(stream, count * dtype.itemsize, path), dtype).copy()

    def _build(self, obj: Any, stream: Any, context: Any, path: str) -> Any:
        import numpy as np

        data = np.asarray(obj).astype(self._dtype(context), copy=False).tobytes()
        stream_write(stream, data, len(data), path)
        return obj


class FourCC(Adapter):  # type: ignore[misc]
    """A four-character code as text (brands, handler types)."""

    def __init__(self) -> None:
        super().__init__(Bytes(4))

    def _decode(self, obj: bytes, context: Any, path: str) -> str:
        return obj.decode("latin-1")

    def _encode(self, obj: str, context: Any, path: str) -> bytes:
        return obj.encode("latin-1")


Language = BitStruct("pad" / Default(BitsInteger(1), 0), "code" / BitsInteger(15))


def language_code(text: str) -> int:
    """ISO 639-2/T code as three 5-bit letters (14496-12 §8.4.2.3), e.g. 'und'."""
    return sum((ord(c) - 0x60) << (10 - 5 * i) for i, c in enumerate(text[:3]))


# --- reading --------------------------------------------------------------------------------------


def _error(message: str, path: str, offset: int) -> Mp4fbaError:
    return Mp4fbaError(message, path=path, byte=offset, rule=RULE)


def printable_type(box_type: bytes) -> str:
    """A box type as text, with bytes outside printable ASCII as \\xNN."""
    return "".join(chr(b) if 0x20 <= b < 0x7F else f"\\x{b:02x}" for b in box_type)


def _child_path(parent: str, box_type: bytes, seen: dict[bytes, int]) -> str:
    seen[box_type] = seen.get(box_type, 0) + 1
    name = printable_type(box_type)
    index = seen[box_type]
    step = f"{name}[{index}]" if index > 1 or box_type == b"trak" else name
    return f"{parent}/{step}" if parent else step


def read_box_header(
    data: Any, offset: int, end: int, path: str
) -> tuple[bytes, int, int, bool, bytes | None]:
    """Type, payload start, box end, 64-bit flag and usertype of the box at `offset`, checked."""
    if end - offset < 8:
        raise _error(
            f"{end - offset} byte(s) left where a box header (8 bytes) should be", path, offset
        )
    size = int.from_bytes(data[offset : offset + 4], "big")
    box_type = bytes(data[offset + 4 : offset + 8])
    start = offset + 8
    large = False
    if size == 1:
        if end - offset < 16:
            raise _error("the 64-bit size of this box is cut off", path, offset)
        size = int.from_bytes(data[offset + 8 : offset + 16], "big")
        start += 8
        large = True
    elif size == 0:  # the box extends to the end of its parent (the file, for mdat)
        size = end - offset
    if size < start - offset:
        raise _error(f"box size {size} is smaller than its own header", path, offset)
    if size > end - offset:
        raise _error(
            f"box '{printable_type(box_type)}' claims {size} bytes but its parent "
            f"has only {end - offset} left",
            path,
            offset,
        )
    usertype = None
    if box_type == b"uuid":
        if size < start - offset + 16:
            raise _error("a 'uuid' box is too small for its usertype", path, offset)
        usertype = bytes(data[start : start + 16])
        start += 16
    return box_type, start, offset + size, large, usertype


def read_boxes(
    data: Any, start: int = 0, end: int | None = None, path: str = "", depth: int = 0
) -> list[Box]:
    """Read the boxes that fill `data[start:end]` (bytes, memoryview or mmap)."""
    end = len(data) if end is None else end
    if depth > MAX_DEPTH:
        raise _error(f"boxes nest more than {MAX_DEPTH} levels deep", path, start)
    boxes: list[Box] = []
    seen: dict[bytes, int] = {}
    offset = start
    while offset < end:
        box_type = bytes(data[offset + 4 : offset + 8]) if end - offset >= 8 else b"????"
        box_path = _child_path(path, box_type, seen)
        box = read_box(data, offset, end, box_path, depth)
        boxes.append(box)
        offset += box.size
    return boxes


def read_box(data: Any, offset: int, end: int, path: str, depth: int = 0) -> Box:
    """Read one box at `offset` whose parent ends at `end`."""
    box_type, start, stop, large, usertype = read_box_header(data, offset, end, path)
    box = Box(
        box_type, usertype=usertype, large_size=large, offset=offset, size=stop - offset, path=path
    )
    spec = REGISTRY.get(box_type)
    if spec is not None and RAW_INSIDE and (_parent_type(path), box_type) in RAW_INSIDE:
        spec = None
    if spec is None:
        box.payload = memoryview(data)[start:stop]  # no copy: mdat stays where it is
        return box
    position = start
    if spec.grammar is not None:
        stream = io.BytesIO(
            bytes(data[start:stop])
            if not spec.has_children
            else bytes(data[start : min(stop, start + 4096)])
        )
        try:
            box.fields = spec.grammar.parse_stream(stream)
        except (ConstructError, ValueError, KeyError, IndexError, TypeError) as error:
            raise _error(
                f"the '{box.name}' box is cut off or malformed: {error}", path, offset
            ) from None
        position += stream.tell()
        if spec.has_children and position > stop:  # pragma: no cover - grammar read past stop
            raise _error(f"the fields of '{box.name}' run past the box", path, offset)
    if spec.has_children:
        box.children = read_boxes(data, position, stop, path, depth + 1)
    else:
        box.trailing = bytes(data[position:stop])
    return box


# --- writing --------------------------------------------------------------------------------------


def box_header(
    box_type: bytes, payload_size: int, *, large: bool = False, usertype: bytes | None = None
) -> bytes:
    """The header of a box whose payload has `payload_size` bytes (64-bit when needed)."""
    extra = 16 if usertype is not None else 0
    size = 8 + extra + payload_size
    if large or size > 0xFFFFFFFF:
        head = (1).to_bytes(4, "big") + box_type + (size + 8).to_bytes(8, "big")
    else:
        head = size.to_bytes(4, "big") + box_type
    return head + (usertype or b"")


def build_payload(box: Box) -> bytes:
    """The payload bytes of `box` (fields, then children or trailing bytes)."""
    if box.payload is not None:
        return bytes(box.payload)
    spec = REGISTRY.get(box.type)
    out = b""
    if spec is not None and spec.grammar is not None:
        try:
            out = spec.grammar.build(box.fields or {})
        except (ConstructError, ValueError, TypeError) as error:
            raise Mp4fbaError(
                f"cannot write the '{box.name}' box: {error}", path=box.path
            ) from None
    return out + b"".join(build_box(child) for child in box.children) + box.trailing


def build_box(box: Box) -> bytes:
    """The bytes of `box` with its header."""
    payload = build_payload(box)
    return box_header(box.type, len(payload), large=box.large_size, usertype=box.usertype) + payload


def make(
    box_type: str,
    fields: dict[str, Any] | None = None,
    children: list[Box] | None = None,
    payload: bytes | None = None,
) -> Box:
    """A new box for writing."""
    return Box(box_type.encode("latin-1"), fields=fields, children=children or [], payload=payload)


BoxVisitor = Callable[[Box, int], None]


def walk(boxes: list[Box], visit: BoxVisitor, depth: int = 0) -> None:
    """Call `visit(box, depth)` on every box of the tree, parents first."""
    for box in boxes:
        visit(box, depth)
        walk(box.children, visit, depth + 1)
