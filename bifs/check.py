"""`mp4fba check SCENE.xmt`: our XML Schema, then the semantic rules a schema cannot express.

Rules beyond the schema: every USE names a node DEF'd before it; every node sits in a field
whose node data type (NDT) allows it; values lie inside the node table's bounds; FAP, BAP,
viseme and expression numbers exist; ROUTEs join an OUT field to an IN field of the same
type; command targets, route names and `od://` links exist. Every problem carries its line.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
from lxml import etree

from bifs.fields import VECTOR_SIZES, is_mf, sf_type
from bifs.nodes import FieldDef, Node, Use, article, field_name_note, is_other_parameter
from bifs.protos import ProtoDeclaration
from bifs.scene import (
    FieldReplace,
    IndexedValueDelete,
    IndexedValueInsert,
    IndexedValueReplace,
    NodeDelete,
    NodeInsert,
    NodeReplace,
    ProtoInsert,
    Route,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneDocument,
    SceneReplace,
    command_nodes,
    command_routes,
    walk_items,
)
from bifs.xmt import MAX_DOCUMENT_BYTES, od_names, parse_xml, read_parsed
from mp4fba.errors import Mp4fbaError

try:
    from mp4fba.params import NUM_BAPS, NUM_EXPRESSIONS, NUM_FAPS, NUM_VISEMES
except ImportError:  # the parameter tables are another part of the project
    NUM_FAPS, NUM_BAPS, NUM_VISEMES, NUM_EXPRESSIONS = 68, 296, 15, 7

MAX_NODE_INSERT_POSITION = 255  # 14496-11 NodeInsertion: position in 8 bits
MAX_INDEXED_POSITION = 65535  # IndexedValueInsertion/Replacement/Deletion: 16 bits

# (node, field) -> (first valid number, last valid number, what the numbers are)
PARAMETER_NUMBERS: dict[tuple[str, str], tuple[int, int, str]] = {
    ("FaceDefTables", "fapID"): (1, NUM_FAPS, "a FAP number"),
    ("BodyDefTable", "bapIDs"): (1, NUM_BAPS, "a BAP number"),
    ("FIT", "Graph"): (0, NUM_FAPS, "a FAP number (0 = none)"),
    ("Viseme", "viseme_select1"): (0, NUM_VISEMES - 1, "a viseme number of ISO/IEC 14496-2"),
    ("Viseme", "viseme_select2"): (0, NUM_VISEMES - 1, "a viseme number of ISO/IEC 14496-2"),
    ("Expression", "expression_select1"): (
        0,
        NUM_EXPRESSIONS - 1,
        "an expression number of ISO/IEC 14496-2",
    ),
    ("Expression", "expression_select2"): (
        0,
        NUM_EXPRESSIONS - 1,
        "an expression number of ISO/IEC 14496-2",
    ),
}
# FIT.FAPs lists FAP numbers, with -1 separating groups
FIT_FAPS_RANGE = (1, NUM_FAPS)


def check(data: bytes, name: str, **options: Any) -> list[Mp4fbaError]:
    """Every problem of an XMT-A document: XML syntax, schema, reading and semantic rules.

    Options: `max_bytes` (document size limit); `name_notes=True` also reports FAP/BAP
    fields written with a name that is another parameter's name in ISO/IEC 14496-2
    (`stretch_l_cornerlip` is FAP 53 in the node but FAP 6 in 14496-2).
    """
    try:
        root, source = parse_xml(data, name, options.get("max_bytes", MAX_DOCUMENT_BYTES))
    except Mp4fbaError as error:
        return [error]
    reader_problems: list[Mp4fbaError] = []
    try:
        doc = read_parsed(root, source, name, reader_problems)
    except Mp4fbaError as error:  # not an XMT-A document at all: nothing more to check
        return [error]
    semantic = check_document(doc, name_notes=bool(options.get("name_notes", False)))
    found = reader_problems + semantic
    lines = {p.line for p in found}
    schema = [p for p in schema_problems(root, name) if p.line not in lines]
    problems = _unique(found + schema)
    return sorted(problems, key=lambda p: (p.line or 0, p.column or 0))


def _unique(problems: list[Mp4fbaError]) -> list[Mp4fbaError]:
    seen: set[tuple[Any, ...]] = set()
    kept = []
    for problem in problems:
        key = (problem.line, problem.column, problem.message)
        if key not in seen:
            seen.add(key)
            kept.append(problem)
    return kept


@cache
def _schema() -> etree.XMLSchema:
    from bifs.schema_gen import schema_bytes

    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    return etree.XMLSchema(etree.fromstring(schema_bytes(), parser))


def schema_problems(root: etree._Element, name: str) -> list[Mp4fbaError]:
    """Violations of our XMT-A schema (`schemas/xmt-a-mp4fba.xsd`), each with its line."""
    schema = _schema()
    if schema.validate(root):
        return []
    return [
        Mp4fbaError(
            entry.message,
            file=name,
            line=entry.line,
            column=entry.column or None,
            rule="XMT-A schema (schemas/xmt-a-mp4fba.xsd)",
        )
        for entry in schema.error_log
    ]


# ---------------------------------------------------------------- semantic rules


class _Checker:
    def __init__(self, doc: SceneDocument, name_notes: bool = False) -> None:
        self.doc = doc
        self.name_notes = name_notes
        self.file = doc.file
        self.problems: list[Mp4fbaError] = []
        self.defined: dict[str, Node] = {}
        self.routes: set[str] = set()
        self.od_names = od_names(doc)
        self.removed: set[str] = set()
        self.buffers: list[Any] = []  # command-buffer commands, checked at the end of the AU

    def report(self, message: str, line: int | None, rule: str, column: int | None = None) -> None:
        self.problems.append(
            Mp4fbaError(message, file=self.file, line=line, column=column, rule=rule)
        )

    # -- nodes

    def slot(
        self, item: Node | Use | None, ndt_name: str | None, where: str, line: int | None
    ) -> None:
        """Check a node (or USE) placed where NDT `ndt_name` is expected, then its insides."""
        if item is None or ndt_name is None:
            return
        node = item if isinstance(item, Node) else item.node
        if isinstance(item, Use):
            if node is None:
                self.report(
                    f"USE {item.name!r} names no node DEF'd before it",
                    item.line,
                    "XMT-A DEF/USE",
                    item.column,
                )
                return
            if item.type_name is not None and item.type_name != node.type.name:
                self.report(
                    f"<{item.type_name} USE={item.name!r}/> refers to a {node.type.name} node",
                    item.line,
                    "XMT-A DEF/USE",
                    item.column,
                )
        assert node is not None
        if not node.type.in_ndt(ndt_name):
            allowed = ndt_name
            self.report(
                f"a {node.type.name} node cannot be used in {where}: the field takes "
                f"{allowed} nodes, and {node.type.name} is not one of them",
                getattr(item, "line", None) or line,
                "BIFS node data type",
                getattr(item, "column", None),
            )
        if isinstance(item, Node):
            self.node(item)

    def node(self, node: Node) -> None:
        for name in node.connects:
            if name in node.fields:
                self.report(
                    f"{node.type.name}.{name} is IS-linked to the PROTO's "
                    f"{node.connects[name]!r} and also given a value: BIFS codes only "
                    "the IS link",
                    node.field_lines.get(name) or node.line,
                    "XMT-A PROTO",
                    node.column,
                )
        if node.def_name is not None:
            if node.def_name in self.defined and self.defined[node.def_name] is not node:
                self.report(
                    f"DEF name {node.def_name!r} is already used by another node of this scene",
                    node.line,
                    "XMT-A DEF/USE",
                    node.column,
                )
            self.defined[node.def_name] = node
        for name, value in node.fields.items():
            fdef = node.type.field(name)
            line = node.field_lines.get(name) or node.line
            where = f"{node.type.name}.{name}"
            if fdef.type == "SFNode":
                self.slot(value, fdef.ndt, where, line)
            elif fdef.type == "MFNode":
                for child in value:
                    self.slot(child, fdef.ndt, where, line)
            elif fdef.type == "SFCommandBuffer":
                self.buffers.extend(value)
            else:
                self.value(
                    node.type.name, fdef, value, line, fdef.type, node.field_columns.get(name)
                )

    # -- values

    def value(
        self,
        node_name: str,
        fdef: FieldDef,
        value: Any,
        line: int | None,
        field_type: str,
        column: int | None = None,
    ) -> None:
        """Bounds, parameter numbers and OD links of one field value (SF or MF)."""
        where = f"{node_name}.{fdef.name}"
        element = sf_type(field_type)
        if self.name_notes and is_other_parameter(node_name, fdef.name):
            self.report(
                f"{where}: {field_name_note(node_name, fdef.name)}; check that the "
                "node field was meant",
                line,
                "FAP/BAP names (notice)",
                column,
            )
        items = value if is_mf(field_type) else [value]
        note = field_name_note(node_name, fdef.name)
        suffix = f" ({note})" if note else ""
        bad: set[int] = set()
        if (
            fdef.bounds is not None
            and items
            and (element in ("SFInt32", "SFFloat", "SFTime") or element in VECTOR_SIZES)
        ):
            numbers = np.asarray(items, dtype=np.float64).reshape(len(items), -1)
            inside = ((numbers >= fdef.bounds.min) & (numbers <= fdef.bounds.max)).all(axis=1)
            bad = {int(i) for i in np.flatnonzero(~inside)}
            if bad:
                first = min(bad)
                row = numbers[first]
                number = next(v for v in row if not fdef.bounds.contains_inclusive(v))
                self.report(
                    f"{_indexed(where, first, field_type)} = {_show(number)} is outside "
                    f"the node table's bounds {fdef.bounds.raw}{suffix}"
                    + _more(len(bad), len(items)),
                    line,
                    "node table bounds",
                    column,
                )
        rule = PARAMETER_NUMBERS.get((node_name, fdef.name))
        if (node_name, fdef.name) == ("FIT", "FAPs"):
            low, high = FIT_FAPS_RANGE
            rule = (low, high, f"a FAP number ({low}..{high}) or -1")
        if rule is not None and element == "SFInt32":
            low, high, what = rule
            wrong = [
                i
                for i, item in enumerate(items)
                if i not in bad
                and not low <= item <= high
                and not (item == -1 and fdef.name == "FAPs")
            ]
            if wrong:
                shown = what if "(" in what else f"{what} ({low}..{high})"
                self.report(
                    f"{_indexed(where, wrong[0], field_type)} = {items[wrong[0]]} is "
                    f"not {shown}" + _more(len(wrong), len(items)),
                    line,
                    "FAP/BAP numbers",
                    column,
                )
        if element == "SFURL":
            for item in items:
                self.url(where, item, line)

    def url(self, where: str, item: Any, line: int | None) -> None:
        if isinstance(item, int):
            if item not in self.od_names.values():
                self.report(
                    f"{where} points at object descriptor {item}, which no "
                    "InitialObjectDescriptor or ObjectDescriptorUpdate of the document "
                    "defines",
                    line,
                    "OD links",
                )
        elif isinstance(item, str) and item.strip().startswith("od:"):
            self.report(
                f"{where} = {item!r} names no object descriptor of this document", line, "OD links"
            )

    # -- commands and routes

    def target(self, name: str, line: int | None) -> Node | None:
        node = self.defined.get(name)
        if node is None:
            why = (
                "an earlier command deleted or replaced it"
                if name in self.removed
                else "it is not a node DEF'd before the command"
            )
            self.report(
                f"command target {name!r} does not exist at this time: {why}", line, "XMT-A DEF/USE"
            )
        return node

    def remove(self, name: str) -> None:
        """A NodeDelete/NodeReplace ends the life of the node DEF'd as `name`."""
        if self.defined.pop(name, None) is not None:
            self.removed.add(name)

    def proto(self, proto: ProtoDeclaration) -> None:
        """A PROTO body in a DEF namespace of its own: its nodes, nested PROTOs and routes."""
        outer = (self.defined, self.routes, self.removed)
        self.defined, self.routes, self.removed = {}, set(), set()
        for nested in proto.protos:
            self.proto(nested)
        for item in proto.fields:
            for value in item.value if isinstance(item.value, list) else [item.value]:
                if isinstance(value, (Node, Use)):
                    self.slot(value, "SFWorldNode", f"{proto.name}.{item.name}", proto.line)
        for node in proto.nodes:
            self.slot(node, "SFWorldNode", f"the body of PROTO {proto.name}", proto.line)
        for route in proto.routes:
            self.route(route)
        self.buffered_commands()
        self.defined, self.routes, self.removed = outer

    def command(self, command: Any) -> None:
        line = getattr(command, "line", None)
        if isinstance(command, ProtoInsert):
            for proto in command.protos:
                self.proto(proto)
        if isinstance(command, SceneReplace):
            self.defined = {}
            self.routes = set()
            self.removed = set()
            for proto in command.protos:
                self.proto(proto)
            if command.root is not None:
                self.slot(command.root, "SFTopNode", "the scene's top node", line)
            for route in command.routes:
                self.route(route)
        elif isinstance(command, NodeReplace):
            if self.target(command.target, line) is not None:
                self.remove(command.target)
                self.slot(command.node, "SFWorldNode", f"the place of {command.target}", line)
        elif isinstance(command, NodeDelete):
            if self.target(command.target, line) is not None:
                self.remove(command.target)
        elif isinstance(command, NodeInsert):
            target = self.target(command.target, line)
            if target is not None:
                child_ndt = target.type.child_ndt
                if child_ndt is None:
                    self.report(
                        f"{target.type.name} {command.target!r} has no children field "
                        "to insert a node into",
                        line,
                        "BIFS NodeInsertion",
                    )
                else:
                    self.slot(command.node, child_ndt, f"{command.target}'s children", line)
            self.position(command.position, MAX_NODE_INSERT_POSITION, line)
        elif isinstance(
            command, (FieldReplace, IndexedValueInsert, IndexedValueReplace, IndexedValueDelete)
        ):
            target = self.target(command.target, line)
            if target is not None and target.type.has_field(command.field):
                fdef = target.type.field(command.field)
                single = not isinstance(command, FieldReplace)
                field_type = sf_type(fdef.type) if single else fdef.type
                where = f"{command.target}.{command.field}"
                if isinstance(command, IndexedValueDelete):
                    pass
                elif field_type == "SFNode":
                    self.slot(command.value, fdef.ndt, where, line)
                elif field_type == "MFNode":
                    for child in command.value:
                        self.slot(child, fdef.ndt, where, line)
                elif field_type != "SFCommandBuffer":
                    self.value(target.type.name, fdef, command.value, line, field_type)
            if not isinstance(command, FieldReplace):
                self.position(command.position, MAX_INDEXED_POSITION, line)
        elif isinstance(command, RouteInsert):
            self.route(command.route)
        elif isinstance(command, RouteDelete):
            if command.route not in self.routes:
                self.report(
                    f"route {command.route!r} is not a DEF'd route of the scene",
                    line,
                    "XMT-A DEF/USE",
                )
        elif isinstance(command, RouteReplace):
            if command.route not in self.routes:
                self.report(
                    f"route {command.route!r} is not a DEF'd route of the scene",
                    line,
                    "XMT-A DEF/USE",
                )
            self.route(command.new)

    def position(self, position: Any, limit: int, line: int | None) -> None:
        if isinstance(position, int) and position > limit:
            self.report(
                f"position {position} does not fit the command's position field (at most {limit})",
                line,
                "BIFS command syntax",
            )

    def route(self, route: Route) -> None:
        ends = []
        for node_name, field_name, mode, role in (
            (route.from_node, route.from_field, "out", "source"),
            (route.to_node, route.to_field, "in", "destination"),
        ):
            node = self.defined.get(node_name)
            if node is None:
                self.report(
                    f"ROUTE {role} node {node_name!r} is not DEF'd in the scene",
                    route.line,
                    "ROUTE",
                )
                continue
            if not node.type.has_field(field_name):
                note = field_name_note(node.type.name, field_name)
                self.report(
                    f"ROUTE {role}: {node.type.name} has no field {field_name!r}"
                    + (f" ({note})" if note else ""),
                    route.line,
                    "ROUTE",
                )
                continue
            fdef = node.type.field(field_name)
            if fdef.index[mode] is None:
                kind = "eventOut or exposedField" if mode == "out" else "eventIn or exposedField"
                self.report(
                    f"ROUTE {role} {node_name}.{field_name} is {article(fdef.event)}; a "
                    f"route {role} must be an {kind}",
                    route.line,
                    "ROUTE",
                )
                continue
            ends.append(fdef)
        if len(ends) == 2 and ends[0].type != ends[1].type:
            self.report(
                f"ROUTE {route.from_node}.{route.from_field} ({ends[0].type}) -> "
                f"{route.to_node}.{route.to_field} ({ends[1].type}): the field types "
                "differ",
                route.line,
                "ROUTE",
            )
        if route.def_name is not None:
            self.routes.add(route.def_name)

    def buffered_commands(self) -> None:
        """The commands of the command buffers met in an access unit. They run when their
        node (a Conditional) is activated, after the unit: they may name any node or route
        DEF'd in the unit, also in a later buffer, and leave the unit's scene as it was."""
        while self.buffers:
            commands, self.buffers = self.buffers, []
            for node in scene_nodes(commands):
                if node.def_name is not None:
                    self.defined.setdefault(node.def_name, node)
            for command in commands:
                self.routes.update(r.def_name for r in command_routes(command) if r.def_name)
            saved = (dict(self.defined), set(self.routes), set(self.removed))
            for command in commands:
                self.command(command)
            self.defined, self.routes, self.removed = saved

    def run(self) -> list[Mp4fbaError]:
        for au in self.doc.access_units:
            for command in au.commands:
                self.command(command)
            self.buffered_commands()
        return self.problems


def scene_nodes(commands: list[Any]) -> list[Node]:
    """Every Node the commands carry, depth first (also inside nested command buffers)."""
    return [
        item
        for command in commands
        for top in command_nodes(command)
        for item in walk_items(top)
        if isinstance(item, Node)
    ]


def _indexed(where: str, index: int, field_type: str) -> str:
    return f"{where}[{index}]" if is_mf(field_type) else where


def _more(count: int, total: int) -> str:
    return f" ({count} of its {total} values are)" if count > 1 else ""


def _show(number: float) -> str:
    number = float(number)
    return str(int(number)) if number == int(number) else repr(number)


def check_document(doc: SceneDocument, *, name_notes: bool = False) -> list[Mp4fbaError]:
    """The semantic problems of a document read by `bifs.xmt.read_xmt` (`name_notes`: see
    `check`)."""
    return _Checker(doc, name_notes).run()
