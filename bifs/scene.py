"""A scene document: timed access units of BIFS commands and OD commands, routes, descriptors.

Nodes are referred to by DEF name in commands and routes (`target`, `from_node` ...); the
binary node IDs are in `SceneDocument.node_ids` (GPAC's numbering, `assign_node_ids`).
Object descriptors are kept as a lossless element tree (`Descriptor`), as written in XMT-A.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, TypeAlias

from bifs.fields import VECTOR_SIZES, float32, is_mf, sf_type
from bifs.jstokens import script_tokens
from bifs.nodes import Node, Use
from bifs.protos import ProtoDeclaration, all_protos, proto_of, script_interface

# ---------------------------------------------------------------- routes and descriptors


@dataclass(eq=True)
class Route:
    """ROUTE from_node.from_field TO to_node.to_field (nodes by DEF name); `def_name` and
    `route_id` when the route is DEF'd (needed to delete or replace it later)."""

    from_node: str
    from_field: str
    to_node: str
    to_field: str
    def_name: str | None = None
    route_id: int | None = None
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class Descriptor:
    """An object-descriptor XML element kept as written: element name, attributes (text),
    child elements, and text content. Lossless for every descriptor XMT-A can hold."""

    element: str
    attributes: dict[str, str] = dataclasses.field(default_factory=dict)
    children: list[Descriptor] = dataclasses.field(default_factory=list)
    text: str | None = None
    line: int | None = dataclasses.field(default=None, compare=False)

    def find(self, element: str) -> Descriptor | None:
        """The first descendant (or self) with this element name, depth first."""
        for found in self.iter(element):
            return found
        return None

    def iter(self, element: str | None = None) -> Iterator[Descriptor]:
        """Self and every descendant (depth first), optionally only those named `element`."""
        if element is None or self.element == element:
            yield self
        for child in self.children:
            yield from child.iter(element)


# ---------------------------------------------------------------- BIFS commands

Position: TypeAlias = int | str
"""An insertion/index position: an int, or "BEGIN" / "END"."""


@dataclass(eq=True)
class SceneReplace:
    """Replace the whole scene by `root` (a node of SFTopNode) and its `routes`."""

    root: Node | None
    routes: list[Route] = dataclasses.field(default_factory=list)
    use_names: bool = False
    line: int | None = dataclasses.field(default=None, compare=False)
    protos: list[ProtoDeclaration] = dataclasses.field(default_factory=list)


@dataclass(eq=True)
class NodeInsert:
    """Insert `node` into the children of node `target` at `position`."""

    target: str
    position: Position
    node: Node | Use
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class NodeDelete:
    """Delete node `target` everywhere it is used."""

    target: str
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class NodeReplace:
    """Replace node `target` by `node` (None = NULL)."""

    target: str
    node: Node | Use | None
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class FieldReplace:
    """Replace the value of `target.field` (an IN field) by `value`."""

    target: str
    field: str
    value: Any
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class IndexedValueInsert:
    """Insert `value` (one SF value, or a node for MFNode) into MF field `target.field`."""

    target: str
    field: str
    position: Position
    value: Any
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class IndexedValueDelete:
    """Delete the value at `position` of MF field `target.field`."""

    target: str
    field: str
    position: Position
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class IndexedValueReplace:
    """Replace the value at `position` of MF field `target.field` by `value`."""

    target: str
    field: str
    position: Position
    value: Any
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class RouteInsert:
    """Add `route` to the scene."""

    route: Route
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class RouteDelete:
    """Delete the DEF'd route called `route`."""

    route: str
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class RouteReplace:
    """Replace the DEF'd route called `route` by `new`."""

    route: str
    new: Route
    line: int | None = dataclasses.field(default=None, compare=False)


# ---------------------------------------------------------------- GPAC's extended commands
# (Insert + sub-code 1 + an 8-bit type; XMT-A `extended="..."`, README §4.10)


@dataclass(eq=True)
class MultipleReplace:
    """Replace several fields of node `target` at once (`extended="fields"`): field name ->
    new value, in the order written."""

    target: str
    values: dict[str, Any] = dataclasses.field(default_factory=dict)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class MultipleIndexedReplace:
    """Replace several values of MF field `target.field` (`extended="indices"`): a list of
    (position, new value)."""

    target: str
    field: str
    items: list[tuple[int, Any]] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class GlobalQuantizer:
    """Make `node` (a QuantizationParameter, or None) the stream's global quantiser from now
    on (`extended="globalQuant"`)."""

    node: Node | Use | None
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class NodeDeleteEx:
    """Delete node `target` and its children from every parent (`extended="deleteOrder"`)."""

    target: str
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ProtoDeleteAll:
    """Delete every PROTO declared in the scene (`extended="allProtos"`)."""

    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ProtoDelete:
    """Delete the PROTOs named (name or protoID, as written) (`<Delete extended="protos">`)."""

    protos: list[str] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ProtoInsert:
    """Add PROTO declarations to the scene (`<Insert extended="protos">`)."""

    protos: list[ProtoDeclaration] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


EXTENDED_COMMANDS = (
    MultipleReplace,
    MultipleIndexedReplace,
    GlobalQuantizer,
    NodeDeleteEx,
    ProtoDeleteAll,
    ProtoDelete,
    ProtoInsert,
)


# ---------------------------------------------------------------- OD commands


@dataclass(eq=True)
class ObjectDescriptorUpdate:
    """OD command: add or update these ObjectDescriptors (Descriptor trees)."""

    descriptors: list[Descriptor] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ObjectDescriptorRemove:
    """OD command: remove the ODs with these objectDescriptorIDs (as written: names or ids)."""

    od_ids: list[str] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ESDescriptorUpdate:
    """OD command: add ES_Descriptors to OD `od_id`."""

    od_id: str
    descriptors: list[Descriptor] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class ESDescriptorRemove:
    """OD command: remove ES_Descriptors `es_ids` from OD `od_id`."""

    od_id: str
    es_ids: list[str] = dataclasses.field(default_factory=list)
    line: int | None = dataclasses.field(default=None, compare=False)


BIFS_COMMANDS = (
    SceneReplace,
    NodeInsert,
    NodeDelete,
    NodeReplace,
    FieldReplace,
    IndexedValueInsert,
    IndexedValueDelete,
    IndexedValueReplace,
    RouteInsert,
    RouteDelete,
    RouteReplace,
    *EXTENDED_COMMANDS,
)
OD_COMMANDS = (
    ObjectDescriptorUpdate,
    ObjectDescriptorRemove,
    ESDescriptorUpdate,
    ESDescriptorRemove,
)
Command: TypeAlias = (
    SceneReplace
    | NodeInsert
    | NodeDelete
    | NodeReplace
    | FieldReplace
    | IndexedValueInsert
    | IndexedValueDelete
    | IndexedValueReplace
    | RouteInsert
    | RouteDelete
    | RouteReplace
    | ObjectDescriptorUpdate
    | ObjectDescriptorRemove
    | ESDescriptorUpdate
    | ESDescriptorRemove
    | MultipleReplace
    | MultipleIndexedReplace
    | GlobalQuantizer
    | NodeDeleteEx
    | ProtoDeleteAll
    | ProtoDelete
    | ProtoInsert
)


@dataclass(eq=True)
class AccessUnit:
    """The commands of one stream ("bifs" or "od") at one time (seconds)."""

    time: float
    commands: list[Any] = dataclasses.field(default_factory=list)
    stream: str = "bifs"
    line: int | None = dataclasses.field(default=None, compare=False)


@dataclass(eq=True)
class SceneDocument:
    """An XMT-A document: the Header's InitialObjectDescriptor and the timed access units
    (in time order; BIFS and OD units kept apart). `node_ids`/`route_ids` map DEF names to
    binary IDs."""

    iod: Descriptor | None = None
    access_units: list[AccessUnit] = dataclasses.field(default_factory=list)
    node_ids: dict[str, int] = dataclasses.field(default_factory=dict)
    route_ids: dict[str, int] = dataclasses.field(default_factory=dict)
    file: str | None = dataclasses.field(default=None, compare=False)

    def stream_units(self, stream: str) -> list[AccessUnit]:
        """The access units of one stream ("bifs" or "od"), in time order."""
        return [au for au in self.access_units if au.stream == stream]

    def bifs_config(self) -> Descriptor | None:
        """The BIFSConfig / BIFSv2Config element of the IOD's scene ES, if there is one."""
        if self.iod is None:
            return None
        return self.iod.find("BIFSConfig") or self.iod.find("BIFSv2Config")

    def object_descriptors(self) -> list[Descriptor]:
        """Every ObjectDescriptor of the document's OD updates, in document order."""
        found: list[Descriptor] = []
        for au in self.stream_units("od"):
            for command in au.commands:
                if isinstance(command, ObjectDescriptorUpdate):
                    for descriptor in command.descriptors:
                        found.extend(descriptor.iter("ObjectDescriptor"))
                        found.extend(descriptor.iter("MP4ObjectDescriptor"))  # GPAC's dump
        return found

    def items(self) -> Iterator[Node | Use]:
        """Every Node and Use of the document's commands, in document order, depth first."""
        for au in self.access_units:
            for command in au.commands:
                for top in command_nodes(command):
                    yield from walk_items(top)

    def nodes(self) -> Iterator[Node]:
        """Every Node of the document (not Uses), in document order, depth first."""
        return (item for item in self.items() if isinstance(item, Node))

    def routes(self) -> Iterator[Route]:
        """Every route the document's commands define, in document order."""
        for au in self.access_units:
            for command in au.commands:
                yield from command_routes(command)

    def protos(self) -> list[ProtoDeclaration]:
        """Every PROTO the document declares (also nested ones), in document order."""
        found: list[ProtoDeclaration] = []
        for au in self.access_units:
            for command in au.commands:
                found.extend(all_protos(command_protos(command)))
        return found


# ---------------------------------------------------------------- traversal helpers


def node_children(node: Node) -> Iterator[tuple[str, Node | Use]]:
    """(field name, child) for every node value in `node`'s explicitly given fields."""
    for name, value in node.fields.items():
        for child in field_nodes(node, name, value):
            yield name, child


def field_nodes(node: Node, name: str, value: Any) -> Iterator[Node | Use]:
    """The nodes/uses inside one field value (SFNode, MFNode, or a command buffer)."""
    field_type = node.type.field(name).type if node.type.has_field(name) else ""
    if field_type == "SFNode":
        if value is not None:
            yield value
    elif field_type == "MFNode":
        yield from value
    elif field_type == "SFCommandBuffer":
        for command in value:
            yield from command_nodes(command)


def command_nodes(command: Any) -> Iterator[Node | Use]:
    """The top-level nodes/uses a command carries."""
    if isinstance(command, SceneReplace):
        if command.root is not None:
            yield command.root
    elif isinstance(command, (NodeInsert, NodeReplace)):
        if command.node is not None:
            yield command.node
    elif isinstance(command, (FieldReplace, IndexedValueInsert, IndexedValueReplace)):
        values = command.value if isinstance(command.value, list) else [command.value]
        yield from (v for v in values if isinstance(v, (Node, Use)))
    elif isinstance(command, GlobalQuantizer):
        if command.node is not None:
            yield command.node
    elif isinstance(command, (MultipleReplace, MultipleIndexedReplace)):
        pieces = (
            command.values.values()
            if isinstance(command, MultipleReplace)
            else [value for _, value in command.items]
        )
        for value in pieces:
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, (Node, Use)):
                    yield item


def walk_items(item: Node | Use | None) -> Iterator[Node | Use]:
    """`item` and every Node or Use below it, in field (document) order."""
    if item is None:
        return
    yield item
    if isinstance(item, Node):
        for _, child in node_children(item):
            yield from walk_items(child)


def command_protos(command: Any) -> list[ProtoDeclaration]:
    """The PROTOs a command declares (SceneReplace, ProtoInsert; nested ones not included)."""
    if isinstance(command, (SceneReplace, ProtoInsert)):
        return list(command.protos)
    return []


def proto_items(proto: ProtoDeclaration) -> Iterator[Node | Use]:
    """Every Node and Use of a PROTO's body (its own DEF namespace), also in the default
    values of its interface's node fields."""
    for item in proto.fields:
        values = item.value if isinstance(item.value, list) else [item.value]
        for value in values:
            if isinstance(value, (Node, Use)):
                yield from walk_items(value)
    for top in proto.nodes:
        yield from walk_items(top)


def command_routes(command: Any) -> list[Route]:
    """The routes a command defines."""
    if isinstance(command, SceneReplace):
        return list(command.routes)
    if isinstance(command, RouteInsert):
        return [command.route]
    if isinstance(command, RouteReplace):
        return [command.new]
    return []


def resolve_uses(doc: SceneDocument) -> list[Use]:
    """Point every Use at the node last DEF'd with its name (document order); return the
    Uses whose name was not DEF'd before them."""
    defined: dict[str, Node] = {}
    unresolved: list[Use] = []
    for item in doc.items():
        if isinstance(item, Node):
            if item.def_name is not None:
                defined[item.def_name] = item
        elif item.name in defined:
            item.node = defined[item.name]
        else:
            item.node = None
            unresolved.append(item)
    return unresolved


_GPAC_NAME = re.compile(r"N(\d+)")
_GPAC_ROUTE_NAME = re.compile(r"R(\d+)")


def _assign_ids(names: Iterator[str], pattern: re.Pattern[str]) -> dict[str, int]:
    """GPAC's XMT loader rule: `N<k>` (`R<k>`) gets ID k+1, other names the next free ID."""
    ids: dict[str, int] = {}
    used: set[int] = set()
    for name in names:
        if name in ids:
            continue
        match = pattern.fullmatch(name)
        wanted = int(match.group(1)) + 1 if match else None
        if wanted is None or wanted in used:
            wanted = max(used, default=0) + 1
        ids[name] = wanted
        used.add(wanted)
    return ids


def assign_node_ids(doc: SceneDocument) -> None:
    """Number DEF'd nodes and routes as GPAC's XMT loader does (document order) and store the
    IDs in `doc.node_ids`/`doc.route_ids`, on each Node/Use (`node_id`) and Route."""
    names = (node.def_name for node in doc.nodes() if node.def_name is not None)
    doc.node_ids = _assign_ids(names, _GPAC_NAME)
    route_names = (route.def_name for route in doc.routes() if route.def_name is not None)
    doc.route_ids = _assign_ids(route_names, _GPAC_ROUTE_NAME)
    for item in doc.items():
        name = item.def_name if isinstance(item, Node) else item.name
        if name is not None:
            item.node_id = doc.node_ids.get(name)
    for route in doc.routes():
        if route.def_name is not None:
            route.route_id = doc.route_ids.get(route.def_name)
    assign_proto_ids(doc.protos())


def assign_proto_ids(protos: list[ProtoDeclaration]) -> None:
    """Number PROTOs (protoID as written, else the next free one) and the DEF'd nodes and
    routes of each body, in a namespace of its own (GPAC's proto scene graph)."""
    used = {p.proto_id for p in protos if p.proto_id is not None}
    for proto in protos:
        if proto.proto_id is None:
            proto.proto_id = max(used, default=0) + 1
            used.add(proto.proto_id)
        items = list(proto_items(proto))
        proto.node_ids = _assign_ids(
            (i.def_name for i in items if isinstance(i, Node) and i.def_name is not None),
            _GPAC_NAME,
        )
        proto.route_ids = _assign_ids(
            (r.def_name for r in proto.routes if r.def_name is not None), _GPAC_ROUTE_NAME
        )
        for item in items:
            name = item.def_name if isinstance(item, Node) else item.name
            if name is not None:
                item.node_id = proto.node_ids.get(name)
        for route in proto.routes:
            if route.def_name is not None:
                route.route_id = proto.route_ids.get(route.def_name)


def max_node_id(doc: SceneDocument) -> int:
    """The largest binary node ID in the document (0 if nothing is DEF'd)."""
    return max(doc.node_ids.values(), default=0)


# ---------------------------------------------------------------- canonical form


def canonical(
    doc: SceneDocument,
    *,
    names: bool = False,
    header: bool = True,
    single_precision: bool = True,
    streams: tuple[str, ...] = ("bifs", "od"),
) -> tuple[Any, ...]:
    """A comparable form of the scene, equal for documents that code the same scene.

    Fields are in ALL order, fields equal to their GPAC default are dropped (an encoder
    skips them), a DEF'd node is spelled out where the traversal first meets it (node or
    USE) and later occurrences refer to it. With `names` False, DEF names become numbers in
    order of first appearance (names are not kept in BIFS without USENAMES). With
    `single_precision`, SFFloat-family values compare as 32-bit floats (BIFS codes them so).
    `header` False leaves the IOD out (BIFS streams do not carry it); `streams` picks the
    access units compared (("bifs",) for a BIFS stream decoded alone). Units are compared in
    (time, OD before BIFS) order.
    """
    resolve_uses(doc)
    state = _Canon(names, single_precision)
    units = []
    order = {"od": 0, "bifs": 1}
    chosen = [au for au in doc.access_units if au.stream in streams]
    for au in sorted(chosen, key=lambda au: (au.time, order.get(au.stream, 2))):
        commands = tuple(state.command(c) for c in au.commands)
        units.append((au.stream, round(au.time, 6), commands))
    head = _canon_descriptor(doc.iod) if header and doc.iod is not None else None
    return (head, tuple(units))


def _position(position: Position) -> Position:
    """Position 0 and BEGIN name the same place (GPAC codes an explicit 0 as BEGIN)."""
    return "BEGIN" if not isinstance(position, str) and int(position) == 0 else position


def _canon_descriptor(d: Descriptor) -> tuple[Any, ...]:
    return (
        d.element,
        tuple(sorted(d.attributes.items())),
        tuple(_canon_descriptor(c) for c in d.children),
        (d.text or "").strip(),
    )


class _Canon:
    """State of one canonical() walk: labels of DEF'd nodes and names."""

    def __init__(self, names: bool, single_precision: bool) -> None:
        self.names = names
        self.single = single_precision
        self.labels: dict[tuple[str, str], Any] = {}
        self.seen: dict[int, Any] = {}
        self.defined: dict[str, Node] = {}
        self.protos: list[ProtoDeclaration] = []  # the PROTO bodies being walked
        self.proto_ids: dict[str, int | None] = {}  # PROTO name -> protoID, as met

    def label(self, name: str | None, space: str = "node") -> Any:
        if name is None:
            return None
        if self.names:
            return name
        key = (space, name)
        if key not in self.labels:
            self.labels[key] = sum(1 for s, _ in self.labels if s == space)
        return self.labels[key]

    def target_value(self, target: str, field_name: str, value: Any, element: bool) -> Any:
        """A command's value, read with the type of the target node's field when known."""
        node = self.defined.get(target)
        if node is not None and node.type.has_field(field_name):
            field_type = node.type.field(field_name).type
            return self.value(sf_type(field_type) if element else field_type, value)
        return self.any_value(value)

    def item(self, item: Node | Use | None) -> Any:
        if item is None:
            return None
        node = item if isinstance(item, Node) else item.node
        if node is None:
            return ("USE", self.label(item.name))
        if id(node) in self.seen:
            return ("USE", self.seen[id(node)])
        mark = self.label(node.def_name) if node.def_name is not None else None
        if node.def_name is not None:
            self.seen[id(node)] = mark
            self.defined[node.def_name] = node
        body = []
        for fdef in node.type.fields:
            if fdef.name not in node.fields:
                continue
            value = node.fields[fdef.name]
            if (
                not fdef.is_node
                and fdef.type != "SFCommandBuffer"
                and self.is_default(fdef.type, value, fdef.gpac_default)
            ):
                continue
            if fdef.is_node and value in (None, []):
                continue
            body.append((self.field_key(node, fdef), self.value(fdef.type, value)))
        interface = script_interface(node)
        if interface:
            body.append(
                (
                    "interface",
                    tuple(
                        (
                            f.name,
                            f.event,
                            f.type,
                            None if f.value is None else self.value(f.type, f.value),
                        )
                        for f in interface
                    ),
                )
            )
        if node.connects:
            body.append(
                (
                    "IS",
                    tuple(
                        sorted(
                            (name, self.interface_key(target))
                            for name, target in node.connects.items()
                        )
                    ),
                )
            )
        proto = proto_of(node)
        kind = node.type.name if proto is None or self.names else ("PROTO", proto.proto_id)
        return (kind, mark, tuple(body))

    def field_key(self, node: Node, fdef: Any) -> Any:
        """A field's name; a PROTO instance's field by its index unless names are kept."""
        if self.names or proto_of(node) is None:
            return fdef.name
        return fdef.index["all"]

    def interface_key(self, name: str) -> Any:
        """An interface field named by an IS link: its index unless names are kept."""
        if self.names or not self.protos:
            return name
        names = [f.name for f in self.protos[-1].fields]
        return names.index(name) if name in names else name

    def is_default(self, field_type: str, value: Any, default: Any) -> bool:
        if default is None:
            return False
        return bool(self.value(field_type, value) == self.value(field_type, default))

    def value(self, field_type: str, value: Any) -> Any:
        if field_type == "SFNode":
            return self.item(value)
        if field_type == "MFNode":
            return tuple(self.item(v) for v in value)
        if field_type == "SFCommandBuffer":
            return tuple(self.command(c) for c in value)
        if is_mf(field_type):
            return tuple(self.value(sf_type(field_type), v) for v in value)
        if field_type in ("SFFloat",) or field_type in VECTOR_SIZES:
            return self.number(value)
        if field_type == "SFTime":
            return float(value)
        if field_type == "SFImage":
            return tuple(value[:3]) + (tuple(value[3]),)
        if field_type == "SFScript":  # the JavaScript as BIFS codes it: by its tokens
            return script_tokens(str(value))
        if field_type == "SFAttrRef":  # NODE.field: the node by its label
            node_name, _, field_name = str(value).rpartition(".")
            return (self.label(node_name), field_name)
        return value

    def number(self, value: Any) -> Any:
        if isinstance(value, tuple):
            return tuple(self.number(v) for v in value)
        number = float(value)
        if self.single and math.isfinite(number):
            return float32(number)
        return number

    def proto(self, proto: ProtoDeclaration) -> tuple[Any, ...]:
        """A PROTO: interface, body (its own DEF labels) and nested PROTOs."""
        self.proto_ids[proto.name] = proto.proto_id
        outer = (self.labels, self.seen, self.defined)
        self.labels, self.seen, self.defined = {}, {}, {}
        self.protos.append(proto)
        interface = tuple(
            (
                f.name if self.names else None,
                f.event,
                f.type,
                None
                if f.value is None or f.event in ("eventIn", "eventOut")
                else self.value(f.type, f.value),
            )
            for f in proto.fields
        )
        nested = tuple(self.proto(p) for p in proto.protos)
        body = tuple(self.item(n) for n in proto.nodes)
        routes = tuple(self.route(r) for r in proto.routes)
        self.protos.pop()
        self.labels, self.seen, self.defined = outer
        urls = tuple(proto.urls) if proto.urls is not None else None
        return (
            proto.name if self.names else None,
            proto.proto_id,
            interface,
            nested,
            body,
            routes,
            urls,
        )

    def route(self, route: Route) -> tuple[Any, ...]:
        return (
            self.label(route.from_node),
            self.named_field(route.from_node, route.from_field),
            self.label(route.to_node),
            self.named_field(route.to_node, route.to_field),
            self.label(route.def_name, "route"),
        )

    def named_field(self, target: str, field_name: str) -> Any:
        """A field named in a command or route: by index when it is a PROTO interface field
        and names are not kept (BIFS without USENAMES does not carry them)."""
        node = self.defined.get(target)
        if (
            node is None
            or self.names
            or proto_of(node) is None
            or not node.type.has_field(field_name)
        ):
            return field_name
        return node.type.field(field_name).index["all"]

    def any_value(self, value: Any) -> Any:
        if isinstance(value, (Node, Use)):
            return self.item(value)
        if isinstance(value, list) and value and isinstance(value[0], (Node, Use)):
            return tuple(self.item(v) for v in value)
        if isinstance(value, list):
            return tuple(self.number(v) if isinstance(v, float) else v for v in value)
        if isinstance(value, (float, tuple)) and not isinstance(value, bool):
            try:
                return self.number(value)
            except (TypeError, ValueError):
                return value
        return value

    def command(self, command: Any) -> tuple[Any, ...]:
        kind = type(command).__name__
        if isinstance(command, SceneReplace):
            protos = tuple(self.proto(p) for p in command.protos)
            root = self.item(command.root)
            return (
                kind,
                protos,
                root,
                tuple(self.route(r) for r in command.routes),
                command.use_names,
            )
        if isinstance(command, ProtoInsert):
            return (kind, tuple(self.proto(p) for p in command.protos))
        if isinstance(command, (NodeInsert,)):
            return (
                kind,
                self.label(command.target),
                _position(command.position),
                self.item(command.node),
            )
        if isinstance(command, NodeReplace):
            return (kind, self.label(command.target), self.item(command.node))
        if isinstance(command, NodeDelete):
            return (kind, self.label(command.target))
        if isinstance(command, FieldReplace):
            return (
                kind,
                self.label(command.target),
                self.named_field(command.target, command.field),
                self.target_value(command.target, command.field, command.value, False),
            )
        if isinstance(command, (IndexedValueInsert, IndexedValueReplace)):
            return (
                kind,
                self.label(command.target),
                self.named_field(command.target, command.field),
                _position(command.position),
                self.target_value(command.target, command.field, command.value, True),
            )
        if isinstance(command, IndexedValueDelete):
            return (
                kind,
                self.label(command.target),
                self.named_field(command.target, command.field),
                _position(command.position),
            )
        if isinstance(command, RouteInsert):
            return (kind, self.route(command.route))
        if isinstance(command, RouteDelete):
            return (kind, self.label(command.route, "route"))
        if isinstance(command, RouteReplace):
            return (kind, self.label(command.route, "route"), self.route(command.new))
        if isinstance(command, MultipleReplace):
            values = {
                name: self.target_value(command.target, name, value, False)
                for name, value in command.values.items()
            }
            return (kind, self.label(command.target), tuple(sorted(values.items())))
        if isinstance(command, MultipleIndexedReplace):
            return (
                kind,
                self.label(command.target),
                command.field,
                tuple(
                    (position, self.target_value(command.target, command.field, value, True))
                    for position, value in command.items
                ),
            )
        if isinstance(command, GlobalQuantizer):
            return (kind, self.item(command.node))
        if isinstance(command, NodeDeleteEx):
            return (kind, self.label(command.target))
        if isinstance(command, ProtoDelete):
            return (
                kind,
                tuple(
                    name if self.names else self.proto_ids.get(name, name)
                    for name in command.protos
                ),
            )
        if isinstance(command, ProtoDeleteAll):
            return (kind,)
        if isinstance(command, ObjectDescriptorUpdate):
            return (kind, tuple(_canon_descriptor(d) for d in command.descriptors))
        if isinstance(command, ObjectDescriptorRemove):
            return (kind, tuple(command.od_ids))
        if isinstance(command, ESDescriptorUpdate):
            return (kind, command.od_id, tuple(_canon_descriptor(d) for d in command.descriptors))
        if isinstance(command, ESDescriptorRemove):
            return (kind, command.od_id, tuple(command.es_ids))
        return (kind, repr(command))
