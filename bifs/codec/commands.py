"""BIFS command frames (ISO/IEC 14496-11 CommandFrame(), SceneReplace and the updates).

An access unit is { code(2) body moreCommands(1) } ... then zero padding to a byte, with
code 0 Insert, 1 Delete, 2 Replace, 3 SceneReplace and a 2-bit sub-code for the first three:
0 node, 1 field (Replace only), 2 indexed value, 3 route.
"""

from __future__ import annotations

from typing import Any

from bifs.nodes import FieldDef, Node, NodeType, Use
from bifs.scene import (
    EXTENDED_COMMANDS,
    FieldReplace,
    GlobalQuantizer,
    IndexedValueDelete,
    IndexedValueInsert,
    IndexedValueReplace,
    MultipleIndexedReplace,
    MultipleReplace,
    NodeDelete,
    NodeDeleteEx,
    NodeInsert,
    NodeReplace,
    ProtoDelete,
    ProtoDeleteAll,
    ProtoInsert,
    Route,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneReplace,
)
from mp4fba.bits import BitReader, BitWriter, bits_for
from mp4fba.errors import Mp4fbaError

from .nodes import NodeDecoder, NodeEncoder, plug_command_buffer, plug_routes, qp_values

INSERT, DELETE, REPLACE, SCENE_REPLACE = 0, 1, 2, 3
SUB_NODE, SUB_FIELD, SUB_INDEXED, SUB_ROUTE = 0, 1, 2, 3
POS_EXPLICIT, POS_BEGIN, POS_END = 0, 2, 3
MAX_COMMANDS = 1 << 20
# GPAC's extended updates (Insert, sub-code 1, then this 8-bit type; README §4.10)
EXT_PROTO_INSERT, EXT_PROTO_DELETE, EXT_PROTO_DELETE_ALL = 0, 1, 2
EXT_MULTIPLE_INDEXED_REPLACE, EXT_MULTIPLE_REPLACE, EXT_GLOBAL_QUANTIZER = 3, 4, 5
EXT_NODE_DELETE_EX = 6


# ================================================================== encoding


def _target(enc: NodeEncoder, name: str) -> tuple[int, Node]:
    node_id = enc.node_id_of(name)
    node = enc.ids.by_name.get(name)
    if node is None:
        raise Mp4fbaError(f"command target {name!r} is not a DEF'd node")
    return node_id, node


def _field_index(ntype: NodeType, field_name: str, mode: str) -> tuple[int, int, FieldDef]:
    fdef = ntype.field(field_name)
    index = fdef.index[mode]
    if index is None:
        raise Mp4fbaError(
            f"{ntype.name}.{field_name} ({fdef.event}) cannot be used in {mode.upper()} mode here"
        )
    return index, bits_for(ntype.counts[mode] - 1), fdef


def _write_position(out: BitWriter, position: Any, width: int) -> None:
    """BEGIN, END or an explicit position; GPAC codes an explicit 0 as BEGIN (the same place)."""
    if position == "BEGIN" or (not isinstance(position, str) and int(position) == 0):
        out.write(POS_BEGIN, 2)
    elif position == "END":
        out.write(POS_END, 2)
    else:
        value = int(position)
        if not 0 <= value < (1 << width):
            raise Mp4fbaError(f"position {value} does not fit {width} bits")
        out.write(POS_EXPLICIT, 2)
        out.write(value, width)


def write_route(enc: NodeEncoder, out: BitWriter, route: Route, *, with_def: bool) -> None:
    """[isDEF routeID-1 name] outNodeID-1 outField(OUT) inNodeID-1 inField(IN)."""
    if with_def:
        out.write_bool(route.def_name is not None)
        if route.def_name is not None:
            write_route_id(enc, out, route.def_name)
            if enc.use_names:
                enc.write_name(out, route.def_name)
    write_route_ends(enc, out, route)


def write_route_id(enc: NodeEncoder, out: BitWriter, name: str) -> None:
    """routeID-1 in routeIDbits."""
    route_id = enc.ids.routes.get(name)
    if route_id is None:
        raise Mp4fbaError(f"route {name!r} is not DEF'd")
    bits = enc.config.routeIDbits
    if not 1 <= route_id <= (1 << bits):
        raise Mp4fbaError(f"route ID {route_id} does not fit routeIDbits={bits}")
    out.write(route_id - 1, bits)


def write_route_ends(enc: NodeEncoder, out: BitWriter, route: Route) -> None:
    """The source (OUT field) and destination (IN field) of a route."""
    from_id, from_node = _target(enc, route.from_node)
    to_id, to_node = _target(enc, route.to_node)
    out_index, out_bits, _ = _field_index(from_node.type, route.from_field, "out")
    in_index, in_bits, _ = _field_index(to_node.type, route.to_field, "in")
    enc.write_node_id(out, from_id)
    out.write(out_index, out_bits)
    enc.write_node_id(out, to_id)
    out.write(in_index, in_bits)


def write_routes(enc: NodeEncoder, out: BitWriter, routes: list[Route]) -> None:
    out.write_bool(bool(routes))
    if not routes:
        return
    nbits = bits_for(len(routes))
    use_list = nbits + 5 > len(routes)
    out.write_bool(use_list)
    if not use_list:
        out.write(nbits, 5)
        out.write(len(routes), nbits)
    for index, route in enumerate(routes):
        write_route(enc, out, route, with_def=True)
        if use_list:
            out.write_bool(index + 1 < len(routes))


def write_command(enc: NodeEncoder, out: BitWriter, command: Any) -> None:
    """One command: code, sub-code and body."""
    if isinstance(command, SceneReplace):
        out.write(SCENE_REPLACE, 2)
        out.write(0, 6)
        out.write_bool(enc.use_names)
        enc.coded.clear()  # GPAC forgets which nodes it coded at a SceneReplace
        enc.write_proto_list(out, command.protos)  # GPAC writes moreProtos in v1 too (§4.3)
        enc.write_node(out, command.root, "SFTopNode")
        write_routes(enc, out, command.routes)
    elif isinstance(command, NodeInsert):
        out.write(INSERT, 2)
        out.write(SUB_NODE, 2)
        node_id, target = _target(enc, command.target)
        enc.write_node_id(out, node_id)
        _write_position(out, command.position, 8)
        child_ndt = target.type.child_ndt
        if child_ndt is None:
            raise Mp4fbaError(f"{target.type.name} has no children field to insert a node into")
        enc.write_node(out, command.node, child_ndt)
    elif isinstance(command, (IndexedValueInsert, IndexedValueReplace, IndexedValueDelete)):
        code = {
            IndexedValueInsert: INSERT,
            IndexedValueReplace: REPLACE,
            IndexedValueDelete: DELETE,
        }[type(command)]
        out.write(code, 2)
        out.write(SUB_INDEXED, 2)
        node_id, target = _target(enc, command.target)
        enc.write_node_id(out, node_id)
        index, bits, fdef = _field_index(target.type, command.field, "in")
        if not fdef.is_mf:
            raise Mp4fbaError(
                f"{target.type.name}.{command.field} is not an MF field, so it "
                "has no indexed values"
            )
        out.write(index, bits)
        _write_position(out, command.position, 16)
        if not isinstance(command, IndexedValueDelete):
            enc.write_sf(out, fdef, "SF" + fdef.type[2:], command.value)
    elif isinstance(command, NodeDelete):
        out.write(DELETE, 2)
        out.write(SUB_NODE, 2)
        enc.write_node_id(out, _target(enc, command.target)[0])
    elif isinstance(command, NodeReplace):
        out.write(REPLACE, 2)
        out.write(SUB_NODE, 2)
        enc.write_node_id(out, _target(enc, command.target)[0])
        enc.write_node(out, command.node, "SFWorldNode")
    elif isinstance(command, FieldReplace):
        out.write(REPLACE, 2)
        out.write(SUB_FIELD, 2)
        node_id, target = _target(enc, command.target)
        enc.write_node_id(out, node_id)
        index, bits, fdef = _field_index(target.type, command.field, "in")
        out.write(index, bits)
        enc.write_field(out, target, fdef, command.value)
    elif isinstance(command, RouteInsert):
        out.write(INSERT, 2)
        out.write(SUB_ROUTE, 2)
        write_route(enc, out, command.route, with_def=True)
    elif isinstance(command, RouteDelete):
        out.write(DELETE, 2)
        out.write(SUB_ROUTE, 2)
        write_route_id(enc, out, command.route)
    elif isinstance(command, RouteReplace):
        out.write(REPLACE, 2)
        out.write(SUB_ROUTE, 2)
        write_route_id(enc, out, command.route)
        write_route_ends(enc, out, command.new)
    elif isinstance(command, EXTENDED_COMMANDS):
        out.write(INSERT, 2)
        out.write(SUB_FIELD, 2)
        write_extended(enc, out, command)
    else:
        raise Mp4fbaError(f"{type(command).__name__} is not a BIFS command")


def write_extended(enc: NodeEncoder, out: BitWriter, command: Any) -> None:
    """The 8-bit type and body of one of GPAC's extended updates."""
    if isinstance(command, MultipleReplace):
        out.write(EXT_MULTIPLE_REPLACE, 8)
        node_id, target = _target(enc, command.target)
        enc.write_node_id(out, node_id)
        for name in command.values:
            fdef = target.type.field(name)
            if fdef.index["def"] is None:
                raise Mp4fbaError(
                    f"{target.type.name}.{name} ({fdef.event}) cannot be replaced "
                    "in a multiple field replace (it has no DEF index)"
                )
        out.write(1, 1)  # isMask: GPAC's rule `count < 1 + count*(1+bits)` always picks mask
        for fdef in target.type.fields_in("def"):
            present = fdef.name in command.values
            out.write_bool(present)
            if present:
                enc.write_field(out, target, fdef, command.values[fdef.name])
    elif isinstance(command, MultipleIndexedReplace):
        out.write(EXT_MULTIPLE_INDEXED_REPLACE, 8)
        node_id, target = _target(enc, command.target)
        enc.write_node_id(out, node_id)
        index, bits, fdef = _field_index(target.type, command.field, "in")
        if not fdef.is_mf:
            raise Mp4fbaError(f"{target.type.name}.{command.field} is not an MF field")
        out.write(index, bits)
        positions = [_explicit_position(position) for position, _ in command.items]
        position_bits = bits_for(max(positions, default=0))
        count_bits = bits_for(len(positions))
        out.write(position_bits, 5)
        out.write(count_bits, 5)
        out.write(len(positions), count_bits)
        for position, (_, value) in zip(positions, command.items):
            out.write(position, position_bits)
            enc.write_sf(out, fdef, "SF" + fdef.type[2:], value)
    elif isinstance(command, GlobalQuantizer):
        out.write(EXT_GLOBAL_QUANTIZER, 8)
        node = command.node
        if isinstance(node, Node) and node.fields.get("isLocal"):
            raise Mp4fbaError("a global QuantizationParameter cannot be isLocal")
        enc.write_node(out, node, "SFWorldNode")
        quantiser = node.node if isinstance(node, Use) else node
        enc.global_qp = qp_values(quantiser) if isinstance(quantiser, Node) else None
        enc.quant.active, enc.quant.stack = enc.global_qp, []
    elif isinstance(command, NodeDeleteEx):
        out.write(EXT_NODE_DELETE_EX, 8)
        enc.write_node_id(out, _target(enc, command.target)[0])
    elif isinstance(command, ProtoDeleteAll):
        out.write(EXT_PROTO_DELETE_ALL, 8)
    elif isinstance(command, ProtoInsert):
        out.write(EXT_PROTO_INSERT, 8)
        enc.write_proto_list(out, command.protos)
    elif isinstance(command, ProtoDelete):
        out.write(EXT_PROTO_DELETE, 8)
        ids = [enc.proto_id_of(name) for name in command.protos]
        nbits = bits_for(len(ids))
        use_list = nbits + 5 > len(ids)
        out.write_bool(use_list)
        if not use_list:
            out.write(nbits, 5)
            out.write(len(ids), nbits)
        for proto_id in ids:
            if use_list:
                out.write(1, 1)
            enc.write_proto_id(out, proto_id)
        if use_list:
            out.write(0, 1)
    else:
        raise Mp4fbaError(f"{type(command).__name__} is not an extended BIFS command")


def _explicit_position(position: Any) -> int:
    if position == "BEGIN":
        return 0
    if isinstance(position, str):
        raise Mp4fbaError(
            f"position {position} has no number in a multiple indexed replace "
            "(GPAC codes explicit positions only)"
        )
    return int(position)


def encode_commands(
    enc: NodeEncoder, commands: list[Any], trace: list[tuple[int, int, int]] | None = None
) -> bytes:
    """One access unit: the commands, moreCommands flags and zero padding (`trace` collects
    every written field as (bit offset, nbits, value))."""
    if not commands:
        raise Mp4fbaError("a BIFS access unit needs at least one command")
    out = BitWriter(trace)
    for index, command in enumerate(fold_route_inserts(commands)):
        if index:
            out.write(1, 1)  # moreCommands of the previous command
        try:
            write_command(enc, out, command)
        except Mp4fbaError as error:
            raise error.located(line=getattr(command, "line", None)) from None
    out.write(0, 1)
    return out.getvalue()


def fold_route_inserts(commands: list[Any]) -> list[Any]:
    """GPAC's encoder codes the Route Inserts that directly follow a SceneReplace as routes
    of that scene; do the same so the bytes match."""
    folded: list[Any] = []
    for command in commands:
        previous = folded[-1] if folded else None
        if isinstance(command, RouteInsert) and isinstance(previous, SceneReplace):
            folded[-1] = SceneReplace(
                previous.root,
                [*previous.routes, command.route],
                use_names=previous.use_names,
                line=previous.line,
            )
        else:
            folded.append(command)
    return folded


def encode_command_buffer(enc: NodeEncoder, out: BitWriter, commands: list[Any]) -> None:
    """SFCommandBuffer: nbBits(5) size(nbBits) then the bytes of a command frame."""
    if not commands:
        out.write(0, 5)
        return
    data = encode_commands(enc, commands)
    nbits = bits_for(len(data))
    out.write(nbits, 5)
    out.write(len(data), nbits)
    out.write_bytes(data)


# ================================================================== decoding


def _read_target(dec: NodeDecoder, reader: BitReader) -> tuple[str, Node]:
    start = reader.pos
    node_id = dec.read_node_ref(reader, "a command target node ID")
    node = dec.nodes.get(node_id)
    if node is None:
        raise reader.error(f"a command targets node ID {node_id}, which no node DEFines", bit=start)
    return dec.node_name(node_id), node


def _read_field_index(reader: BitReader, ntype: NodeType, mode: str) -> FieldDef:
    start = reader.pos
    count = ntype.counts[mode]
    if not count:
        raise reader.error(f"{ntype.name} has no field in {mode.upper()} mode")
    index = reader.read(bits_for(count - 1), f"a {ntype.name} {mode.upper()} field index")
    if index >= count:
        raise reader.error(
            f"field index {index} is out of range: {ntype.name} has {count} "
            f"fields in {mode.upper()} mode",
            bit=start,
        )
    return ntype.fields_in(mode)[index]


def _read_position(reader: BitReader, width: int) -> Any:
    start = reader.pos
    kind = reader.read(2, "a position")
    if kind == POS_BEGIN:
        return "BEGIN"
    if kind == POS_END:
        return "END"
    if kind == POS_EXPLICIT:
        return reader.read(width, "an explicit position")
    raise reader.error("position code 1 is reserved", bit=start)


def read_route(
    dec: NodeDecoder, reader: BitReader, routes: dict[int, str], *, with_def: bool
) -> Route:
    """Inverse of `write_route`; DEF'd routes are entered in `routes` (ID -> name)."""
    def_name = None
    route_id = None
    if with_def and reader.read_bool("a route isDEF flag"):
        route_id = reader.read(dec.config.routeIDbits, "a route ID") + 1
        def_name = dec.read_name(reader) if dec.use_names else f"R{route_id - 1}"
        routes[route_id] = def_name
    from_name, from_node = _read_target(dec, reader)
    from_field = _read_field_index(reader, from_node.type, "out")
    to_name, to_node = _read_target(dec, reader)
    to_field = _read_field_index(reader, to_node.type, "in")
    return Route(
        from_name, from_field.name, to_name, to_field.name, def_name=def_name, route_id=route_id
    )


def _read_route_name(dec: NodeDecoder, reader: BitReader, routes: dict[int, str]) -> str:
    route_id = reader.read(dec.config.routeIDbits, "a route ID") + 1
    return routes.get(route_id, f"R{route_id - 1}")


def _read_scene_replace(
    dec: NodeDecoder, reader: BitReader, routes: dict[int, str]
) -> SceneReplace:
    reader.read(6, "SceneReplace reserved bits")
    dec.use_names = reader.read_bool("the USENAMES flag")
    dec.nodes.clear()
    dec.protos.clear()
    routes.clear()
    protos = dec.read_proto_list(reader)
    root = dec.read_node(reader, "SFTopNode")
    if root is not None and not isinstance(root, Node):
        raise reader.error("the scene's top node is a USE")
    scene_routes = read_routes(dec, reader, routes)
    return SceneReplace(root, scene_routes, use_names=dec.use_names, protos=protos)


def read_routes(dec: NodeDecoder, reader: BitReader, routes: dict[int, str]) -> list[Route]:
    """hasROUTEs, then a list or a counted vector of routes (inverse of `write_routes`)."""
    found: list[Route] = []
    if reader.read_bool("the hasROUTEs flag"):
        if reader.read_bool("the routes isList flag"):
            while True:
                found.append(read_route(dec, reader, routes, with_def=True))
                if not reader.read_bool("the moreRoutes flag"):
                    break
                if len(found) > MAX_COMMANDS:
                    raise reader.error("the route list does not end")
        else:
            nbits = reader.read(5, "a route count size")
            count = reader.read(nbits, "a route count")
            if count > reader.remaining():
                raise reader.error(f"{count} routes cannot fit in the rest of the access unit")
            found = [read_route(dec, reader, routes, with_def=True) for _ in range(count)]
    return found


def read_command(dec: NodeDecoder, reader: BitReader, routes: dict[int, str]) -> Any:
    """One command (code, sub-code, body)."""
    code = reader.read(2, "a command code")
    if code == SCENE_REPLACE:
        return _read_scene_replace(dec, reader, routes)
    start = reader.pos
    sub = reader.read(2, "a command sub-code")
    if sub == SUB_ROUTE:
        if code == INSERT:
            return RouteInsert(read_route(dec, reader, routes, with_def=True))
        name = _read_route_name(dec, reader, routes)
        if code == DELETE:
            return RouteDelete(name)
        return RouteReplace(name, read_route(dec, reader, routes, with_def=False))
    if sub == SUB_FIELD and code == INSERT:
        return read_extended(dec, reader)
    if sub == SUB_FIELD and code == DELETE:
        raise reader.error("Delete sub-code 1 is reserved", bit=start)
    target_name, target = _read_target(dec, reader)
    if sub == SUB_NODE:
        if code == INSERT:
            position = _read_position(reader, 8)
            child_ndt = target.type.child_ndt
            if child_ndt is None:
                raise reader.error(
                    f"a node is inserted into a {target.type.name}, which has no children field"
                )
            node = dec.read_node(reader, child_ndt)
            if node is None:
                raise reader.error("a NULL node is inserted")
            return NodeInsert(target_name, position, node)
        if code == DELETE:
            return NodeDelete(target_name)
        return NodeReplace(target_name, dec.read_node(reader, "SFWorldNode"))
    fdef = _read_field_index(reader, target.type, "in")
    if sub == SUB_FIELD:
        return FieldReplace(target_name, fdef.name, dec.read_field(reader, fdef))
    if not fdef.is_mf:
        raise reader.error(
            f"an indexed command targets {target.type.name}.{fdef.name}, which is not an MF field"
        )
    position = _read_position(reader, 16)
    if code == DELETE:
        return IndexedValueDelete(target_name, fdef.name, position)
    value = dec.read_sf(reader, fdef, "SF" + fdef.type[2:])
    if code == INSERT:
        return IndexedValueInsert(target_name, fdef.name, position, value)
    return IndexedValueReplace(target_name, fdef.name, position, value)


def read_extended(dec: NodeDecoder, reader: BitReader) -> Any:
    """One of GPAC's extended updates (after Insert + sub-code 1): 8-bit type, then body."""
    start = reader.pos
    kind = reader.read(8, "an extended update type")
    if kind == EXT_MULTIPLE_REPLACE:
        name, target = _read_target(dec, reader)
        fields = target.type.fields_in("def")
        values: dict[str, Any] = {}
        if reader.read_bool("an isMask flag"):
            for fdef in fields:
                if reader.read_bool(f"the mask bit of {target.type.name}.{fdef.name}"):
                    values[fdef.name] = dec.read_field(reader, fdef)
        else:
            while not reader.read_bool("the end flag of a multiple replace"):
                fdef = _read_field_index(reader, target.type, "def")
                values[fdef.name] = dec.read_field(reader, fdef)
        return MultipleReplace(name, values)
    if kind == EXT_MULTIPLE_INDEXED_REPLACE:
        name, target = _read_target(dec, reader)
        fdef = _read_field_index(reader, target.type, "in")
        if not fdef.is_mf:
            raise reader.error(
                f"a multiple indexed replace targets {target.type.name}."
                f"{fdef.name}, which is not an MF field"
            )
        position_bits = reader.read(5, "a position size")
        count = reader.read(reader.read(5, "a count size"), "a value count")
        if count > reader.remaining():
            raise reader.error(f"{count} values cannot fit in the rest of the access unit")
        items = []
        for _ in range(count):
            position = reader.read(position_bits, "a position")
            items.append((position, dec.read_sf(reader, fdef, "SF" + fdef.type[2:])))
        return MultipleIndexedReplace(name, fdef.name, items)
    if kind == EXT_GLOBAL_QUANTIZER:
        node = dec.read_node(reader, "SFWorldNode")
        quantiser = node.node if isinstance(node, Use) else node
        if quantiser is not None and quantiser.type.name != "QuantizationParameter":
            raise reader.error(
                f"a global quantizer is a {quantiser.type.name}, not a QuantizationParameter",
                bit=start,
            )
        dec.global_qp = qp_values(quantiser) if quantiser is not None else None
        dec.quant.active, dec.quant.stack = dec.global_qp, []
        return GlobalQuantizer(node)
    if kind == EXT_NODE_DELETE_EX:
        return NodeDeleteEx(_read_target(dec, reader)[0])
    if kind == EXT_PROTO_DELETE_ALL:
        return ProtoDeleteAll()
    if kind == EXT_PROTO_DELETE:
        ids: list[int] = []
        if reader.read_bool("a proto list isList flag"):
            while reader.read_bool("a moreProto flag"):
                ids.append(dec.read_proto_id(reader))
                if len(ids) > MAX_COMMANDS:
                    raise reader.error("the proto list does not end")
        else:
            count = reader.read(reader.read(5, "a proto count size"), "a proto count")
            if count > reader.remaining():
                raise reader.error(f"{count} proto IDs cannot fit in the rest of the unit")
            ids = [dec.read_proto_id(reader) for _ in range(count)]
        return ProtoDelete([dec.proto_name(proto_id) for proto_id in ids])
    if kind == EXT_PROTO_INSERT:
        return dec.read_proto_insert(reader)
    raise reader.error(f"extended update type {kind} is unknown (GPAC knows 0-6)", bit=start)


def au_reader(data: bytes) -> BitReader:
    """The bit reader of one BIFS access unit (its messages name the access unit)."""
    return BitReader(data, unit="the access unit", hint=" (truncated or corrupt BIFS)")


def decode_commands(
    dec: NodeDecoder, data: bytes, routes: dict[int, str], reader: BitReader | None = None
) -> list[Any]:
    """Every command of one access unit (the padding after the last must be zero bits)."""
    reader = reader or au_reader(data)
    commands: list[Any] = []
    while True:
        commands.append(read_command(dec, reader, routes))
        if not reader.read_bool("the moreCommands flag"):
            break
        if len(commands) > MAX_COMMANDS:
            raise reader.error("the command list does not end")
    if reader.remaining() >= 8:
        raise reader.error(f"{reader.remaining()} bits are left after the last command")
    if reader.remaining() and reader.read(reader.remaining(), "padding"):
        raise reader.error("the padding after the last command is not zero")
    return commands


def decode_command_buffer(dec: NodeDecoder, reader: BitReader) -> list[Any]:
    """SFCommandBuffer: nbBits(5) size(nbBits) then a command frame of that many bytes.

    The returned list is filled by `decode_command_buffers` at the end of the access unit,
    as GPAC's decoder does: a buffer may name nodes DEF'd later in the unit."""
    nbits = reader.read(5, "a command buffer size width")
    commands: list[Any] = []
    if not nbits:
        return commands
    size = reader.read(nbits, "a command buffer size")
    start = reader.pos
    data = reader.read_bytes(size, "a command buffer")
    dec.command_buffers.append((commands, data, start, dec.nodes, dec.proto))
    return commands


def decode_command_buffers(dec: NodeDecoder, routes: dict[int, str]) -> None:
    """Decode the command buffers met in an access unit (and those inside them); a buffer
    naming a node DEF'd in a later buffer is tried again after the others."""
    while dec.command_buffers:
        waiting, dec.command_buffers = dec.command_buffers, []
        failed = []
        first_error: Mp4fbaError | None = None
        outer = (dec.nodes, dec.proto)
        for commands, data, start, nodes, proto in waiting:
            dec.nodes, dec.proto = nodes, proto  # a buffer in a PROTO body names its nodes
            try:
                scope = (
                    routes
                    if proto is None
                    else {route_id: name for name, route_id in proto.route_ids.items()}
                )
                commands[:] = decode_commands(dec, data, scope, au_reader(data))
            except Mp4fbaError as error:
                if error.bit is not None:
                    error.bit += start
                first_error = first_error or error
                failed.append((commands, data, start, nodes, proto))
            finally:
                dec.nodes, dec.proto = outer
        if failed and len(failed) == len(waiting) and not dec.command_buffers:
            assert first_error is not None
            raise first_error
        dec.command_buffers.extend(failed)


plug_command_buffer(encode_command_buffer, decode_command_buffer)
plug_routes(write_routes, read_routes)
