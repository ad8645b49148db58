"""Node coding: USE/DEF, NDT codes with version escapes, mask and list mode field bodies
(ISO/IEC 14496-11 SFNode syntax, v2 nodes in a v1 context through the escape; GPAC
`field_encode.c`).

SFNode  := isReused(1) ( nodeID-1 (nodeIDbits)                   -- USE; all ones = NULL
                       | nodeType (per-version NDT code, 0 = escape to the next version)
                         isDEF(1) [nodeID-1 [name\\0 if USENAMES]]
                         isMask(1) ( mask bit per DEF field [value]
                                   | { endFlag=0, DEF index, value } endFlag=1 ) )
GPAC's choices, copied so bytes match: fields equal to GPAC's fresh-node value are left out,
mask mode when DEFcount < 1 + coded*(1 + DEFbits), FDP always in list mode with
faceSceneGraph (DEF 3) before faceDefTables (DEF 2) (a USE follows its DEF), and a DEF'd node coded
in full where the stream first meets it, a USE everywhere else (whether the document wrote
the DEF or a USE there).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from bifs.nodes import MAX_VERSION, FieldDef, Node, NodeType, Use, ndt, node_type
from bifs.protos import (
    EVENT_CODES,
    EVENTS_BY_CODE,
    FIELD_TYPE_CODES,
    FIELD_TYPES_BY_CODE,
    ProtoDeclaration,
    ProtoField,
    proto_of,
)
from mp4fba.bits import BitReader, BitWriter, bits_for
from mp4fba.errors import Mp4fbaError

from .config import BIFSConfig
from .fields import (
    FLOAT_COUNTS,
    read_bulk,
    read_mantissa_floats,
    read_mf_header,
    read_sf_value,
    write_bulk,
    write_mf_header,
    write_sf_value,
)
from .quant import (
    QuantState,
    read_quantized,
    read_quantized_bulk,
    write_quantized,
    write_quantized_bulk,
)

COORDINATE_NODES = frozenset({"Coordinate", "Coordinate2D"})
INDEXED_GEOMETRY_NODES = frozenset(
    {"IndexedFaceSet", "IndexedFaceSet2D", "IndexedLineSet", "IndexedLineSet2D"}
)
MAX_NAME_BYTES = 4096
MAX_DEPTH = 120  # nodes nested deeper than this are refused (keeps Python's stack safe)

# An SFCommandBuffer value is a command frame, and commands hold nodes: commands.py codes
# the frame and plugs its two functions in here at import, so this module never imports it.
CommandBufferWriter = Callable[["NodeEncoder", BitWriter, list[Any]], None]
CommandBufferReader = Callable[["NodeDecoder", BitReader], list[Any]]
_command_buffer: dict[str, Any] = {}


def plug_command_buffer(write: CommandBufferWriter, read: CommandBufferReader) -> None:
    """Let SFCommandBuffer fields be coded by `write` and `read` (commands.py calls this)."""
    _command_buffer.update(write=write, read=read)


# A PROTO body holds ROUTEs, which commands.py codes: it plugs them in here the same way.
RoutesWriter = Callable[["NodeEncoder", BitWriter, list[Any]], None]
RoutesReader = Callable[["NodeDecoder", BitReader, dict[int, str]], list[Any]]
_routes: dict[str, Any] = {}


def plug_routes(write: RoutesWriter, read: RoutesReader) -> None:
    """Let the ROUTEs of PROTO bodies be coded by `write` and `read` (commands.py calls this)."""
    _routes.update(write=write, read=read)


@cache
def _codes(ndt_name: str, version: int) -> dict[int, str]:
    """code -> node type name for one NDT table."""
    return {code: name for name, code in ndt(ndt_name, version).members.items()}


def qp_values(node: Node) -> dict[str, Any]:
    """Every QuantizationParameter field value (explicit, else GPAC's fresh-node value)."""
    return {
        f.name: node.fields.get(f.name, f.gpac_default) for f in node.type.fields if not f.is_event
    }


def _same_float32(a: Any, b: Any) -> bool:
    import struct

    try:
        return struct.pack(">f", float(a)) == struct.pack(">f", float(b))
    except (OverflowError, TypeError, ValueError):
        return False


def equals_gpac_default(fdef: FieldDef, value: Any) -> bool:
    """True if GPAC's encoder would leave this field out of a node body."""
    if fdef.type == "SFNode":
        return value is None
    if fdef.type == "MFNode":
        return not value
    default = fdef.gpac_default
    if fdef.type in ("SFFloat",):
        return _same_float32(value, default)
    if fdef.type in FLOAT_COUNTS and fdef.type != "SFFloat":
        return bool(
            isinstance(value, (tuple, list))
            and isinstance(default, (tuple, list))
            and len(value) == len(default)
            and all(_same_float32(a, b) for a, b in zip(value, default))
        )
    if fdef.type in ("MFFloat", "MFVec2f", "MFVec3f", "MFColor", "MFRotation", "MFVec4f"):
        if not isinstance(value, list) or not isinstance(default, list):
            return False
        if len(value) != len(default):
            return False
        if fdef.type == "MFFloat":
            return all(_same_float32(a, b) for a, b in zip(value, default))
        return all(
            len(a) == len(b) and all(_same_float32(x, y) for x, y in zip(a, b))
            for a, b in zip(value, default)
        )
    if fdef.type == "SFInt32" and isinstance(value, float) and math.isinf(value):
        return bool(default == -(2**31))
    return bool(value == default)


def ordered_def_fields(ntype: NodeType) -> list[FieldDef]:
    """DEF fields in the order GPAC codes them (FDP: fields 2 and 3 swapped)."""
    fields = ntype.fields_in("def")
    if ntype.name == "FDP" and len(fields) > 3:
        fields = fields[:2] + [fields[3], fields[2]] + fields[4:]
    return fields


def plain_field(quant: QuantState, fdef: FieldDef, sf_type: str) -> bool:
    """True when values of this field are coded as plain 32-bit numbers under `quant`."""
    active = quant.active
    if active is None:
        return True
    if active.get("useEfficientCoding") and sf_type in FLOAT_COUNTS:
        return False  # floats take the mantissa coding; integers stay 32-bit
    try:
        return quant.for_field(sf_type, fdef.quant, fdef.qt13_bits, fdef.gpac_bounds) is None
    except Mp4fbaError:
        return False


@contextmanager
def coordinate_scope(quant: QuantState, ntype: NodeType) -> Iterator[None]:
    """Around a node's fields: the point count of a Coordinate node (category 14 indices) is
    kept until the end of the node in which it was stored (its geometry node).

    Nothing is undone when the fields fail to code: the whole access unit fails then.
    """
    outer = None
    if quant.coord_stored and ntype.name in INDEXED_GEOMETRY_NODES:
        # a geometry's indices count its own points, not a Coordinate stored before it (an
        # FDP's featurePointsCoord; GPAC keeps that one, docs/decisions.md)
        outer = (quant.coord_stored, quant.storing_coord, quant.num_coord)
        quant.reset_coords()
    reset_coords = not quant.coord_stored
    coordinate = ntype.name in COORDINATE_NODES
    if coordinate:
        quant.enter_coord(True)
    yield
    if quant.coord_stored and reset_coords:
        quant.reset_coords()
    if coordinate:
        quant.enter_coord(False)
    if outer is not None:
        quant.coord_stored, quant.storing_coord, quant.num_coord = outer


class MFQuantRule:
    """The QuantizationParameter rule inside one MF field, the same for coding and decoding.

    A QP item switches its quantisation on for the items after it; a local one (isLocal) for
    the next item only. At the end of the field the quantisation of before the field is back.
    """

    def __init__(self, quant: QuantState) -> None:
        self.quant = quant
        self.on = False
        self.local = 0  # 2: a local QP was just coded; 1: its one item is being coded
        self.initial = quant.active is not None

    def node_coded(self, item: Node | Use | None) -> None:
        """After an SFNode item: a QuantizationParameter item takes effect."""
        if isinstance(item, Node) and item.type.name == "QuantizationParameter":
            values = qp_values(item)
            self.local = 2 if values.get("isLocal") else 0
            if self.on:
                self.quant.remove(False)
            self.quant.push(values)
            self.on = True

    def item_coded(self) -> None:
        """After every item: a local QP ends after the one item it applies to."""
        if self.on and self.local:
            if self.local == 2:
                self.local = 1
            else:
                self.quant.remove(self.initial)
                self.local = 0
                self.on = False

    def field_ended(self) -> None:
        """After the last item: the quantisation of before the field is back."""
        if self.on:
            self.quant.remove(self.initial)


_URL_FIELD = FieldDef(
    name="externProto",
    event="field",
    type="MFURL",
    ndt=None,
    default=[],
    gpac_default=[],
    index={"all": 0, "def": 0, "in": None, "out": None, "dyn": None},
    quant=None,
    anim=None,
    qt13_bits=None,
    bounds=None,
)
"""The URL list of an EXTERNPROTO, coded as an MFURL field."""


@dataclass
class NodeIds:
    """Binary IDs of DEF'd nodes and routes, by DEF name, and the nodes themselves."""

    nodes: dict[str, int] = field(default_factory=dict)
    routes: dict[str, int] = field(default_factory=dict)
    by_name: dict[str, Node] = field(default_factory=dict)


def proto_table(proto: ProtoDeclaration) -> NodeIds:
    """The DEF namespace of a PROTO body: its node and route IDs and its DEF'd nodes."""
    from bifs.scene import proto_items

    ids = NodeIds(nodes=dict(proto.node_ids), routes=dict(proto.route_ids))
    for item in proto_items(proto):
        if isinstance(item, Node) and item.def_name is not None:
            ids.by_name.setdefault(item.def_name, item)
    return ids


class NodeEncoder:
    """Writes nodes and field values; holds the QP state and the DEF/USE table."""

    def __init__(self, config: BIFSConfig, ids: NodeIds, use_names: bool) -> None:
        self.config = config
        self.ids = ids
        self.use_names = use_names
        self.quant = QuantState()
        self.depth = 0
        self.coded: set[int] = set()  # id() of every DEF'd node coded so far
        self.global_qp: dict[str, Any] | None = None  # GPAC's extended globalQuant
        self.proto_ids: dict[str, int] = {}  # PROTO name -> protoID
        self.proto: ProtoDeclaration | None = None  # the PROTO whose body is being coded

    # ---------------------------------------------------------------- nodes
    def write_null(self, out: BitWriter) -> None:
        """NULL node: a USE of the all-ones ID."""
        out.write(1, 1)
        out.write((1 << self.config.nodeIDbits) - 1, self.config.nodeIDbits)

    def node_id_of(self, name: str) -> int:
        """The binary ID of the DEF name `name`."""
        found = self.ids.nodes.get(name)
        if found is None:
            raise Mp4fbaError(f"USE of {name!r}, which no node DEFines")
        return found

    def write_node_id(self, out: BitWriter, node_id: int) -> None:
        """nodeID-1 in nodeIDbits."""
        bits = self.config.nodeIDbits
        if not 1 <= node_id < (1 << bits):
            raise Mp4fbaError(
                f"node ID {node_id} does not fit nodeIDbits={bits} (the all-ones value is NULL)"
            )
        out.write(node_id - 1, bits)

    def write_name(self, out: BitWriter, name: str) -> None:
        """A DEF name: 8-bit characters and a terminating zero (USENAMES)."""
        data = name.encode("utf-8")
        if b"\x00" in data:
            raise Mp4fbaError(f"DEF name {name!r} holds a NUL character")
        out.write_bytes(data + b"\x00")

    def write_node(self, out: BitWriter, node: Node | Use | None, ndt_name: str) -> None:
        """Write a node (or USE, or NULL) where NDT `ndt_name` is expected."""
        if node is None:
            self.write_null(out)
            return
        if isinstance(node, Use):
            target = node.node or self.ids.by_name.get(node.name)
            if target is not None and id(target) not in self.coded:
                self.write_node(out, target, ndt_name)  # GPAC: the first one coded is the DEF
                return
            out.write(1, 1)
            node_id = node.node_id if node.node_id is not None else self.node_id_of(node.name)
            self.write_node_id(out, node_id)
            if target is not None and target.type.name in COORDINATE_NODES:
                self.quant.enter_coord(True)
                self.quant.set_length(len(target.fields.get("point", [])))
                self.quant.enter_coord(False)
            return
        if node.def_name is not None and id(node) in self.coded:
            self.write_node(out, Use(node.def_name, node=node, node_id=node.node_id), ndt_name)
            return
        ntype = node.type
        entry = ntype.ndts.get(ndt_name)
        if entry is None:
            raise Mp4fbaError(
                f"a {ntype.name} node cannot stand where {ndt_name} is expected",
                line=node.line,
                column=node.column,
                rule="NDT",
            )
        if node.def_name is not None:
            self.coded.add(id(node))
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise Mp4fbaError(f"nodes nest deeper than {MAX_DEPTH} levels", line=node.line)
        out.write(0, 1)
        for width in entry.escape_widths:
            out.write(0, width)
        out.write(entry.code, entry.bits)
        proto = proto_of(node)
        if proto is not None:
            self.write_proto_id(out, self.proto_id_of(proto.name))
        if node.def_name is not None:
            out.write(1, 1)
            node_id = node.node_id if node.node_id is not None else self.node_id_of(node.def_name)
            self.write_node_id(out, node_id)
            if self.use_names:
                self.write_name(out, node.def_name)
        else:
            out.write(0, 1)
        with coordinate_scope(self.quant, ntype):
            try:
                self.write_node_fields(out, node)
            except Mp4fbaError as error:
                raise error.located(line=node.line, column=node.column) from None
        self.depth -= 1

    def write_node_fields(self, out: BitWriter, node: Node) -> None:
        """The node body: mask or list of the DEF fields that differ from GPAC's defaults."""
        ntype = node.type
        if ntype.coding == "S":
            self.write_script_fields(out, node)
            return
        if ntype.coding not in ("N", "P"):
            raise Mp4fbaError(
                f"{ntype.name} nodes use a special syntax this codec does not support"
            )
        if self.proto is not None:
            self.write_proto_body_fields(out, node)
            return
        if node.connects:
            raise Mp4fbaError(f"{ntype.name} has IS links outside a PROTO body")
        for name in node.fields:
            fdef = ntype.field(name)
            if fdef.index["def"] is None:
                raise Mp4fbaError(
                    f"{ntype.name}.{name} is an {fdef.event}; it has no value in a node body"
                )
        def_fields = ordered_def_fields(ntype)
        count = len(def_fields)
        if not count:
            out.write(0, 1)
            out.write(1, 1)
            return
        index_bits = bits_for(count - 1)
        coded = [
            f
            for f in def_fields
            if f.name in node.fields and not equals_gpac_default(f, node.fields[f.name])
        ]
        coded_names = {f.name for f in coded}
        use_list = ntype.name == "FDP" or not count < 1 + len(coded) * (1 + index_bits)
        out.write(0 if use_list else 1, 1)
        if use_list:
            for fdef in coded:
                out.write(0, 1)
                out.write(fdef.index["def"] or 0, index_bits)
                self.write_field(out, node, fdef, node.fields[fdef.name])
            out.write(1, 1)
        else:
            for fdef in def_fields:
                present = fdef.name in coded_names
                out.write_bool(present)
                if present:
                    self.write_field(out, node, fdef, node.fields[fdef.name])

    # ---------------------------------------------------------------- Script nodes
    def write_script_fields(self, out: BitWriter, node: Node) -> None:
        """A Script body (GPAC `EncNodeFields` with its 3 fixed fields): url, directOutput,
        mustEvaluate in mask or list mode; each url item carries the interface and the
        coded JavaScript (see `bifs.codec.script`)."""
        if self.proto is not None:
            raise Mp4fbaError("a Script inside a PROTO body is not coded by this encoder")
        fields = node.type.fields_in("def")[:3]
        def_bits = bits_for(node.type.counts["def"] - 1)
        coded = [
            f
            for f in fields
            if f.type == "MFScript"
            or (f.name in node.fields and not equals_gpac_default(f, node.fields[f.name]))
        ]
        use_list = 1 + len(coded) * (1 + def_bits) <= 3  # GPAC: mask when 3 < list cost
        out.write(0 if use_list else 1, 1)
        for fdef in fields:
            if fdef not in coded:
                if not use_list:
                    out.write(0, 1)
                continue
            out.write(0 if use_list else 1, 1)
            if use_list:
                out.write(fdef.index["def"] or 0, def_bits)
            if fdef.type == "MFScript":
                self.write_script_url(out, node, node.fields.get(fdef.name, []))
            else:
                self.write_field(out, node, fdef, node.fields[fdef.name])
        if use_list:
            out.write(1, 1)

    def write_script_url(self, out: BitWriter, node: Node, urls: list[Any]) -> None:
        from bifs.protos import script_interface

        from .script import encode_script

        if self.config.usePredictiveMFField:
            out.write(0, 1)
        use_list = write_mf_header(out, len(urls))
        interface = script_interface(node)
        for url in urls:
            if use_list:
                out.write(0, 1)
            self.write_script_interface(out, node, list(interface))
            encode_script(out, [f.name for f in interface], url)
        if use_list:
            out.write(1, 1)

    def write_script_interface(
        self, out: BitWriter, node: Node, interface: list[ProtoField]
    ) -> None:
        """isList(1) [nbBits(4) count] then per field: [end=0] eventType(2: field 0,
        eventIn 1, eventOut 2) fieldType(6) name [hasInitialValue(1) value]."""
        count = len(interface)
        bits = bits_for(count)
        use_list = not count + 1 > 4 + bits
        if not count:
            out.write(1, 1)
            out.write(1, 1)
            return
        out.write_bool(use_list)
        if not use_list:
            out.write(bits, 4)
            out.write(count, bits)
        for item in interface:
            if use_list:
                out.write(0, 1)
            out.write({"eventIn": 1, "eventOut": 2}.get(item.event, 0), 2)
            out.write(FIELD_TYPE_CODES[item.type], 6)
            self.write_name(out, item.name)
            if item.event in ("field", "exposedField"):
                out.write_bool(item.value is not None)
                if item.value is not None:
                    self.write_field(out, node, node.type.field(item.name), item.value)
        if use_list:
            out.write(1, 1)

    # ---------------------------------------------------------------- PROTOs
    def proto_id_of(self, name: str) -> int:
        """The protoID of the PROTO called `name` (or given by its number)."""
        found = self.proto_ids.get(name)
        if found is None and name.isdigit() and int(name) in self.proto_ids.values():
            found = int(name)
        if found is None:
            raise Mp4fbaError(f"no PROTO called {name!r} is declared")
        return found

    def write_proto_id(self, out: BitWriter, proto_id: int) -> None:
        """A protoID in protoIDbits (GPAC writes the ID itself, not ID-1)."""
        bits = self.config.protoIDbits
        if self.config.version < 2 or not 0 <= proto_id < (1 << bits):
            raise Mp4fbaError(
                f"protoID {proto_id} does not fit protoIDbits={bits} (PROTOs need a BIFSv2Config)"
            )
        out.write(proto_id, bits)

    def write_proto_list(self, out: BitWriter, protos: list[ProtoDeclaration]) -> None:
        """{moreProtos=1 declaration} ... moreProtos=0 (GPAC `BE_EncProtoList`)."""
        for proto in protos:
            out.write(1, 1)
            try:
                self.write_proto(out, proto)
            except Mp4fbaError as error:
                raise error.located(line=proto.line) from None
        out.write(0, 1)

    def write_proto(self, out: BitWriter, proto: ProtoDeclaration) -> None:
        """protoID [name], the interface, then externProto URLs or the body."""
        write_routes = _routes["write"]
        self.write_proto_id(out, self.proto_id_of(proto.name))
        if self.use_names:
            self.write_name(out, proto.name)
        outer_ids, outer_proto = self.ids, self.proto
        for item in proto.fields:
            out.write(1, 1)
            out.write(EVENT_CODES[item.event], 2)
            code = FIELD_TYPE_CODES.get(item.type)
            if code is None:
                raise Mp4fbaError(f"PROTO {proto.name}: field type {item.type} has no code")
            out.write(code, 6)
            if self.use_names:
                self.write_name(out, item.name)
            if item.event in ("field", "exposedField"):
                self.write_field(
                    out, proto.node_type(), proto.node_type().field(item.name), item.value
                )
        out.write(0, 1)
        out.write_bool(proto.is_extern)
        if proto.urls is not None:
            self.write_field(out, proto.node_type(), _URL_FIELD, proto.urls)
        else:
            self.ids, self.proto = proto_table(proto), proto
            try:
                self.write_proto_list(out, proto.protos)
                if not proto.nodes:
                    raise Mp4fbaError(f"PROTO {proto.name} has no body node")
                for index, body_node in enumerate(proto.nodes):
                    self.write_node(out, body_node, "SFWorldNode")
                    out.write_bool(index + 1 < len(proto.nodes))
                write_routes(self, out, proto.routes)
            finally:
                self.ids, self.proto = outer_ids, outer_proto
        out.write(0, 1)  # useQuant: no interface field carries a quantisation category
        out.write(0, 1)  # useAnim

    def write_proto_body_fields(self, out: BitWriter, node: Node) -> None:
        """A node body inside a PROTO: fields in ALL mode, IS'd ones by interface index
        (GPAC `EncNodeFields` with encoding_proto)."""
        assert self.proto is not None
        ntype = node.type
        fields = ntype.fields_in("all")
        proto_bits = bits_for(len(self.proto.fields) - 1)
        all_bits = bits_for(len(fields) - 1)
        def_bits = bits_for(ntype.counts["def"] - 1)
        interface = [f.name for f in self.proto.fields]
        for name in node.fields:
            if ntype.field(name).index["def"] is None:
                raise Mp4fbaError(
                    f"{ntype.name}.{name} is an {ntype.field(name).event}; it "
                    "has no value in a node body"
                )
        for name, target in node.connects.items():
            ntype.field(name)
            if target not in interface:
                raise Mp4fbaError(f"IS {target!r}: PROTO {self.proto.name} has no such field")
        coded = [
            f
            for f in fields
            if f.name in node.connects
            or (f.name in node.fields and not equals_gpac_default(f, node.fields[f.name]))
        ]
        if not fields:
            out.write(0, 1)
            out.write(1, 1)
            return
        use_list = ntype.name == "FDP" or not len(fields) < 1 + len(coded) * (1 + def_bits)
        out.write(0 if use_list else 1, 1)
        chosen = {f.name for f in coded}
        for fdef in fields:
            if fdef.name not in chosen:
                if not use_list:
                    out.write(0, 1)
                continue
            out.write(0 if use_list else 1, 1)
            if fdef.name in node.connects:
                out.write(1, 1)
                if use_list:
                    out.write(fdef.index["all"] or 0, all_bits)
                out.write(interface.index(node.connects[fdef.name]), proto_bits)
                continue
            out.write(0, 1)
            if use_list:
                out.write(fdef.index["def"] or 0, def_bits)
            self.write_field(out, node, fdef, node.fields[fdef.name])
        if use_list:
            out.write(1, 1)

    # ---------------------------------------------------------------- field values
    def write_field(
        self, out: BitWriter, node: Node | NodeType, fdef: FieldDef, value: Any
    ) -> None:
        """One field value (SF or MF, node or not) of `node`'s field `fdef`."""
        if not fdef.is_mf:
            self.write_sf(out, fdef, fdef.type, value)
            return
        if self.config.usePredictiveMFField:
            out.write(0, 1)  # usePredictive: GPAC never writes predictive MF fields
        self.write_mf(out, fdef, value)

    def write_sf(self, out: BitWriter, fdef: FieldDef, sf_type: str, value: Any) -> None:
        """One SF value, quantised when a QP is active and the field has a category."""
        if sf_type == "SFNode":
            self.write_node(out, value, fdef.ndt or "SFWorldNode")
            return
        if sf_type == "SFCommandBuffer":
            _command_buffer["write"](self, out, value)
            return
        if sf_type == "SFAttrRef":
            self.write_attr_ref(out, str(value))
            return
        quant = self.quant.for_field(sf_type, fdef.quant, fdef.qt13_bits, fdef.gpac_bounds)
        if quant is not None:
            write_quantized(out, sf_type, value, quant)
            return
        efficient = bool(self.quant.active and self.quant.active.get("useEfficientCoding"))
        write_sf_value(out, sf_type, value, efficient)

    def write_attr_ref(self, out: BitWriter, text: str) -> None:
        """SFAttrRef `NODE.field`: nodeID-1, then the field's DEF index (GPAC's syntax)."""
        name, _, field_name = text.rpartition(".")
        target = self.ids.by_name.get(name)
        if not name or target is None:
            raise Mp4fbaError(f"attribute reference {text!r} does not name a DEF'd node.field")
        fdef = target.type.field(field_name)
        if fdef.index["def"] is None:
            raise Mp4fbaError(f"attribute reference {text!r}: {field_name} has no DEF index")
        self.write_node_id(out, self.node_id_of(name))
        out.write(fdef.index["def"], bits_for(target.type.counts["def"] - 1))

    def write_mf(self, out: BitWriter, fdef: FieldDef, values: Any) -> None:
        """An MF field: header, items (QPs in MFNode lists switch quantisation on), end."""
        if not isinstance(values, (list, tuple)):
            raise Mp4fbaError(f"field {fdef.name} ({fdef.type}) needs a list of values")
        sf_type = "SF" + fdef.type[2:]
        count = len(values)
        use_list = write_mf_header(out, count)
        # bulk writing gives the same bits; a traced writer codes value by value
        if (
            not use_list
            and out.trace is None
            and plain_field(self.quant, fdef, sf_type)
            and write_bulk(out, sf_type, values)
        ):
            self.quant.set_length(count)
            return
        if not use_list and out.trace is None and sf_type != "SFNode":
            quant = self.quant.for_field(sf_type, fdef.quant, fdef.qt13_bits, fdef.gpac_bounds)
            if quant is not None and write_quantized_bulk(out, sf_type, values, quant):
                self.quant.set_length(count)
                return
        qp = MFQuantRule(self.quant)
        for item in values:
            if use_list:
                out.write(0, 1)
            if sf_type == "SFNode":
                self.write_node(out, item, fdef.ndt or "SFWorldNode")
                qp.node_coded(item)
            else:
                self.write_sf(out, fdef, sf_type, item)
            qp.item_coded()
        if use_list:
            out.write(1, 1)
        qp.field_ended()
        self.quant.set_length(count)


class NodeDecoder:
    """Reads nodes and field values; mirrors `NodeEncoder`, checking every code and index."""

    def __init__(self, config: BIFSConfig, use_names: bool = False) -> None:
        self.config = config
        self.use_names = use_names
        self.quant = QuantState()
        self.nodes: dict[int, Node] = {}
        self.depth = 0
        # (list to fill, bytes, bit offset, DEF namespace, PROTO body): command buffers,
        # decoded at the end of the AU
        self.command_buffers: list[
            tuple[list[Any], bytes, int, dict[int, Node], ProtoDeclaration | None]
        ] = []
        self.global_qp: dict[str, Any] | None = None  # GPAC's extended globalQuant
        self.protos: dict[int, ProtoDeclaration] = {}  # protoID -> declaration
        self.proto: ProtoDeclaration | None = None  # the PROTO whose body is being read

    def read_node_ref(self, reader: BitReader, what: str) -> int:
        """A nodeID-1 field, returned as the node ID."""
        return reader.read(self.config.nodeIDbits, what) + 1

    def is_null_id(self, node_id: int) -> bool:
        """The all-ones ID is the NULL node."""
        return node_id == 1 << self.config.nodeIDbits

    def read_name(self, reader: BitReader) -> str:
        """A zero-terminated DEF name."""
        start = reader.pos
        data = bytearray()
        while True:
            byte = reader.read(8, "a DEF name")
            if byte == 0:
                break
            data.append(byte)
            if len(data) > MAX_NAME_BYTES:
                raise reader.error("a DEF name has no terminating zero byte", bit=start)
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            raise reader.error("a DEF name is not valid UTF-8", bit=start) from None

    def node_name(self, node_id: int) -> str:
        """The DEF name of a node ID: its own name, else GPAC's `N<ID-1>`."""
        known = self.nodes.get(node_id)
        if known is not None and known.def_name is not None:
            return known.def_name
        return f"N{node_id - 1}"

    def read_node_type(self, reader: BitReader, ndt_name: str) -> NodeType:
        """The node type code, following the version escapes."""
        start = reader.pos
        for version in range(1, MAX_VERSION + 1):
            table = ndt(ndt_name, version)
            code = reader.read(table.bits, f"a {ndt_name} node code")
            if code == 0:
                continue
            if version == 2 and code == 1:
                proto_id = self.read_proto_id(reader)
                proto = self.protos.get(proto_id)
                if proto is None:
                    raise reader.error(
                        f"an instance of protoID {proto_id}, which no PROTO declares", bit=start
                    )
                return proto.node_type()
            name = _codes(ndt_name, version).get(code)
            if name is None:
                raise reader.error(
                    f"node code {code} is not in the version {version} table of {ndt_name}",
                    bit=start,
                )
            return node_type(name)
        raise reader.error(
            f"the {ndt_name} node code escapes past BIFS version {MAX_VERSION}", bit=start
        )

    def read_node(self, reader: BitReader, ndt_name: str) -> Node | Use | None:
        """A node (or USE, or NULL) where NDT `ndt_name` is expected."""
        start = reader.pos
        if reader.read_bool("an isReused flag"):
            node_id = self.read_node_ref(reader, "a USE node ID")
            if self.is_null_id(node_id):
                return None
            target = self.nodes.get(node_id)
            if target is None:
                raise reader.error(
                    f"USE of node ID {node_id}, which no earlier node DEFines", bit=start
                )
            if ndt_name not in target.type.ndts:
                raise reader.error(
                    f"USE of a {target.type.name} where {ndt_name} is expected", bit=start
                )
            if target.type.name in COORDINATE_NODES:
                self.quant.enter_coord(True)
                self.quant.set_length(len(target.fields.get("point", [])))
                self.quant.enter_coord(False)
            return Use(self.node_name(node_id), node=target, node_id=node_id)
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise reader.error(f"nodes nest deeper than {MAX_DEPTH} levels")
        ntype = self.read_node_type(reader, ndt_name)
        if ntype.coding not in ("N", "P", "S"):
            raise reader.error(
                f"{ntype.name} nodes use a special syntax this decoder does not support", bit=start
            )
        if self.config.use3DMeshCoding and ntype.name == "IndexedFaceSet":
            raise reader.error("3D mesh coded IndexedFaceSet (use3DMeshCoding) is not supported")
        node = Node(ntype)
        if reader.read_bool("an isDEF flag"):
            node_id = self.read_node_ref(reader, "a DEF node ID")
            if self.is_null_id(node_id):
                raise reader.error("a node is DEFined with the all-ones (NULL) ID", bit=start)
            node.node_id = node_id
            node.def_name = self.read_name(reader) if self.use_names else f"N{node_id - 1}"
            self.nodes[node_id] = node
        with coordinate_scope(self.quant, ntype):
            self.read_node_fields(reader, node)
        self.depth -= 1
        return node

    def read_node_fields(self, reader: BitReader, node: Node) -> None:
        """The node body, in mask or list mode."""
        if node.type.coding == "S":
            self.read_script_fields(reader, node)
            return
        if self.proto is not None:
            self.read_proto_body_fields(reader, node)
            return
        ntype = node.type
        def_fields = ntype.fields_in("def")
        count = len(def_fields)
        index_bits = bits_for(count - 1) if count else 0
        if reader.read_bool("an isMask flag"):
            for fdef in def_fields:
                if reader.read_bool(f"the mask bit of {ntype.name}.{fdef.name}"):
                    node.fields[fdef.name] = self.read_field(reader, fdef)
            return
        while not reader.read_bool(f"the end flag of a {ntype.name} field list"):
            start = reader.pos
            index = reader.read(index_bits, f"a {ntype.name} field index")
            if index >= count:
                raise reader.error(
                    f"field index {index} is out of range: {ntype.name} has {count} DEF fields",
                    bit=start,
                )
            fdef = def_fields[index]
            if fdef.name in node.fields:
                raise reader.error(f"{ntype.name}.{fdef.name} is coded twice", bit=start)
            node.fields[fdef.name] = self.read_field(reader, fdef)

    # ---------------------------------------------------------------- Script nodes
    def read_script_fields(self, reader: BitReader, node: Node) -> None:
        """Inverse of `NodeEncoder.write_script_fields`; the node's type gets the interface
        read with its url."""
        if self.proto is not None:
            raise reader.error("a Script inside a PROTO body is not decoded by this decoder")
        base = node.type
        fields = base.fields_in("def")[:3]
        if reader.read_bool("an isMask flag"):
            for fdef in fields:
                if reader.read_bool(f"the mask bit of Script.{fdef.name}"):
                    self.read_script_field(reader, node, fdef)
            return
        while not reader.read_bool("the end flag of a Script field list"):
            start = reader.pos
            index = reader.read(2, "a Script field index")
            if index >= 3:
                raise reader.error(f"Script field index {index} is out of range", bit=start)
            self.read_script_field(reader, node, fields[index])

    def read_script_field(self, reader: BitReader, node: Node, fdef: FieldDef) -> None:
        if fdef.type != "MFScript":
            node.fields[fdef.name] = self.read_field(reader, fdef)
            return
        from bifs.protos import script_type

        from .script import decode_script

        if self.config.usePredictiveMFField and reader.read_bool("usePredictive"):
            raise reader.error("predictive MF field coding is not supported by this decoder")
        count = read_mf_header(reader)
        urls: list[str] = []
        while True:
            if count is None:
                if reader.read_bool("the end flag of Script.url"):
                    break
            elif len(urls) >= count:
                break
            interface = self.read_script_interface(reader, node)
            if interface:
                node.type = script_type(node_type("Script"), interface)
            urls.append(decode_script(reader, [f.name for f in interface]))
        node.fields[fdef.name] = urls

    def read_script_interface(self, reader: BitReader, node: Node) -> list[ProtoField]:
        """Inverse of `NodeEncoder.write_script_interface`."""
        from bifs.protos import script_type

        interface: list[ProtoField] = []
        use_list = reader.read_bool("the Script interface isList flag")
        count = (
            None if use_list else reader.read(reader.read(4, "a field count size"), "a field count")
        )
        events = {0: "field", 1: "eventIn", 2: "eventOut"}
        while True:
            if count is None:
                if reader.read_bool("the end flag of a Script interface"):
                    break
            elif len(interface) >= count:
                break
            start = reader.pos
            event = events.get(reader.read(2, "a Script field event type"))
            field_type = FIELD_TYPES_BY_CODE.get(reader.read(6, "a Script field type"))
            if event is None or field_type is None:
                raise reader.error("a Script interface field has an unknown type", bit=start)
            item = ProtoField(self.read_name(reader), event, field_type)
            interface.append(item)
            if event == "field" and reader.read_bool("a hasInitialValue flag"):
                item.value = self.read_field(
                    reader, script_type(node_type("Script"), interface).field(item.name)
                )
            if len(interface) > MAX_NAME_BYTES:
                raise reader.error("the Script interface does not end")
        return interface

    # ---------------------------------------------------------------- PROTOs
    def read_proto_id(self, reader: BitReader) -> int:
        """A protoID (protoIDbits; GPAC codes the ID itself)."""
        if self.config.version < 2:
            raise reader.error("a protoID in a stream whose BIFSConfig is version 1")
        return reader.read(self.config.protoIDbits, "a protoID")

    def proto_name(self, proto_id: int) -> str:
        """The name of a declared PROTO, else its number."""
        found = self.protos.get(proto_id)
        return found.name if found is not None else str(proto_id)

    def read_proto_list(self, reader: BitReader) -> list[ProtoDeclaration]:
        """{moreProtos=1 declaration} ... moreProtos=0."""
        protos: list[ProtoDeclaration] = []
        while reader.read_bool("a moreProtos flag"):
            protos.append(self.read_proto(reader))
            if len(protos) > MAX_NAME_BYTES:
                raise reader.error("the PROTO list does not end")
        return protos

    def read_proto(self, reader: BitReader) -> ProtoDeclaration:
        """Inverse of `NodeEncoder.write_proto`."""
        read_routes = _routes["read"]
        start = reader.pos
        proto_id = self.read_proto_id(reader)
        name = self.read_name(reader) if self.use_names else f"Proto{proto_id - 1}"
        proto = ProtoDeclaration(name, proto_id)
        while reader.read_bool("a moreField flag"):
            event = EVENTS_BY_CODE[reader.read(2, "an interface event type")]
            code_at = reader.pos
            field_type = FIELD_TYPES_BY_CODE.get(reader.read(6, "an interface field type"))
            if field_type is None:
                raise reader.error("an interface field type code is unknown", bit=code_at)
            field_name = self.read_name(reader) if self.use_names else f"_field{len(proto.fields)}"
            item = ProtoField(field_name, event, field_type)
            proto.fields.append(item)
            if event in ("field", "exposedField"):
                item.value = self.read_field(reader, proto.node_type().field(field_name))
            if len(proto.fields) > MAX_NAME_BYTES:
                raise reader.error("the PROTO interface does not end")
        ntype = proto.node_type()
        self.protos[proto_id] = proto  # its body may hold instances of it (recursion)
        if reader.read_bool("the externProto flag"):
            proto.urls = self.read_field(reader, _URL_FIELD)
        else:
            outer_nodes, outer_proto = self.nodes, self.proto
            self.nodes, self.proto = {}, proto
            try:
                proto.protos = self.read_proto_list(reader)
                while True:
                    proto.nodes.append(self.read_node(reader, "SFWorldNode"))  # type: ignore[arg-type]
                    if not reader.read_bool("a moreNodes flag"):
                        break
                proto_routes: dict[int, str] = {}
                proto.routes = read_routes(self, reader, proto_routes)
                proto.route_ids = {name: route_id for route_id, name in proto_routes.items()}
                for node_id, node in self.nodes.items():
                    if node.def_name is not None:
                        proto.node_ids[node.def_name] = node_id
            finally:
                self.nodes, self.proto = outer_nodes, outer_proto
        if reader.read_bool("the useQuant flag") | reader.read_bool("the useAnim flag"):
            raise reader.error(
                f"PROTO {name} quantises or animates its interface fields, which "
                "this decoder does not support",
                bit=start,
            )
        assert ntype is proto.node_type()
        return proto

    def read_proto_body_fields(self, reader: BitReader, node: Node) -> None:
        """A node body inside a PROTO (ALL mode, IS'd fields by interface index)."""
        assert self.proto is not None
        proto_name = self.proto.name
        ntype = node.type
        fields = ntype.fields_in("all")
        interface = self.proto.fields
        proto_bits = bits_for(len(interface) - 1)
        all_bits = bits_for(len(fields) - 1)
        def_fields = ntype.fields_in("def")
        def_bits = bits_for(len(def_fields) - 1)

        def linked(fdef: FieldDef) -> None:
            at = reader.pos
            index = reader.read(proto_bits, "an IS interface field index")
            if index >= len(interface):
                raise reader.error(
                    f"IS names interface field {index}; PROTO {proto_name} has {len(interface)}",
                    bit=at,
                )
            node.connects[fdef.name] = interface[index].name

        if reader.read_bool("an isMask flag"):
            for fdef in fields:
                if not reader.read_bool(f"the mask bit of {ntype.name}.{fdef.name}"):
                    continue
                if reader.read_bool("an isedField flag"):
                    linked(fdef)
                elif fdef.is_event:
                    raise reader.error(f"{ntype.name}.{fdef.name} is an event: it has no value")
                else:
                    node.fields[fdef.name] = self.read_field(reader, fdef)
            return
        while not reader.read_bool(f"the end flag of a {ntype.name} field list"):
            at = reader.pos
            if reader.read_bool("an isedField flag"):
                index = reader.read(all_bits, f"a {ntype.name} ALL field index")
                if index >= len(fields):
                    raise reader.error(f"field index {index} is out of range", bit=at)
                linked(fields[index])
                continue
            index = reader.read(def_bits, f"a {ntype.name} field index")
            if index >= len(def_fields):
                raise reader.error(f"field index {index} is out of range", bit=at)
            node.fields[def_fields[index].name] = self.read_field(reader, def_fields[index])

    def read_proto_insert(self, reader: BitReader) -> Any:
        """The body of an extended ProtoInsert: a PROTO list."""
        from bifs.scene import ProtoInsert

        return ProtoInsert(self.read_proto_list(reader))

    def read_field(self, reader: BitReader, fdef: FieldDef) -> Any:
        """One field value (SF or MF)."""
        if not fdef.is_mf:
            return self.read_sf(reader, fdef, fdef.type)
        if self.config.usePredictiveMFField and reader.read_bool("usePredictive"):
            raise reader.error("predictive MF field coding is not supported by this decoder")
        return self.read_mf(reader, fdef)

    def read_sf(self, reader: BitReader, fdef: FieldDef, sf_type: str) -> Any:
        """One SF value (dequantised when a QP is active)."""
        if sf_type == "SFNode":
            return self.read_node(reader, fdef.ndt or "SFWorldNode")
        if sf_type == "SFCommandBuffer":
            return _command_buffer["read"](self, reader)
        if sf_type == "SFAttrRef":
            return self.read_attr_ref(reader)
        try:
            quant = self.quant.for_field(sf_type, fdef.quant, fdef.qt13_bits, fdef.gpac_bounds)
        except Mp4fbaError as error:
            raise error.located(bit=reader.pos) from None
        if quant is not None:
            return read_quantized(reader, sf_type, quant)
        efficient = bool(self.quant.active and self.quant.active.get("useEfficientCoding"))
        return read_sf_value(reader, sf_type, efficient)

    def read_attr_ref(self, reader: BitReader) -> str:
        """Inverse of `NodeEncoder.write_attr_ref`."""
        start = reader.pos
        node_id = self.read_node_ref(reader, "an attribute reference node ID")
        target = self.nodes.get(node_id)
        if target is None:
            raise reader.error(
                f"an attribute reference names node ID {node_id}, which no earlier node DEFines",
                bit=start,
            )
        count = target.type.counts["def"]
        index = reader.read(bits_for(count - 1), "an attribute reference field index")
        if index >= count:
            raise reader.error(
                f"field index {index} is out of range: {target.type.name} has {count} DEF fields",
                bit=start,
            )
        return f"{self.node_name(node_id)}.{target.type.fields_in('def')[index].name}"

    def read_mf(self, reader: BitReader, fdef: FieldDef) -> list[Any]:
        """An MF field (list or vector), with the QP rules of `NodeEncoder.write_mf`."""
        sf_type = "SF" + fdef.type[2:]
        count = read_mf_header(reader)
        if count and plain_field(self.quant, fdef, sf_type):
            bulk = read_bulk(reader, sf_type, count)
            if bulk is not None:
                self.quant.set_length(count)
                return bulk
        elif count and sf_type != "SFNode":
            try:
                quant = self.quant.for_field(sf_type, fdef.quant, fdef.qt13_bits, fdef.gpac_bounds)
            except Mp4fbaError as error:
                raise error.located(bit=reader.pos) from None
            found = read_quantized_bulk(reader, sf_type, quant, count) if quant else None
            width = FLOAT_COUNTS.get(sf_type)
            if (
                found is None
                and quant is None
                and width is not None
                and self.quant.active
                and self.quant.active.get("useEfficientCoding")
            ):
                numbers = read_mantissa_floats(reader, count * width)
                found = numbers if width == 1 else list(zip(*[iter(numbers)] * width))
            if found is not None:
                self.quant.set_length(count)
                return found
        items: list[Any] = []
        qp = MFQuantRule(self.quant)
        index = 0
        while True:
            if count is None:
                if reader.read_bool(f"the end flag of {fdef.name}"):
                    break
            elif index >= count:
                break
            index += 1
            if sf_type == "SFNode":
                item = self.read_node(reader, fdef.ndt or "SFWorldNode")
                items.append(item)
                qp.node_coded(item)
            else:
                items.append(self.read_sf(reader, fdef, sf_type))
            qp.item_coded()
        qp.field_ended()
        self.quant.set_length(len(items))
        return items
