"""The BIFS node model: every node type of the tables as data, and generic scene nodes.

The tables (`bifs/tables/nodes.json`, `ndt.tsv`) come from GPAC's node templates (BIFS
versions 1-10, the node tables of ISO/IEC 14496-11). There is no class per node type:
a `NodeType` describes a node's fields, codes and index widths, and a `Node` is one
instance in a scene (its type and the fields given explicitly).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

from bifs.fields import is_mf, is_node_field, parse_gpac_default, parse_table_default
from mp4fba.errors import Mp4fbaError

MODES = ("all", "def", "in", "out", "dyn")
"""Field index modes: ALL (PROTO bodies), DEF (node bodies), IN (Replace/Insert targets and
ROUTE destinations), OUT (ROUTE sources), DYN (BIFS-Anim)."""

EVENT_TYPES = ("field", "exposedField", "eventIn", "eventOut")


@dataclass(frozen=True)
class Bounds:
    """The node template's `%b` bounds of a field; infinite ends are +-math.inf."""

    min: float
    max: float
    min_inclusive: bool
    max_inclusive: bool
    raw: str

    def contains(self, number: float) -> bool:
        """True if `number` lies inside the bounds."""
        low_ok = number >= self.min if self.min_inclusive else number > self.min
        high_ok = number <= self.max if self.max_inclusive else number < self.max
        return (low_ok or self.min == -math.inf) and (high_ok or self.max == math.inf)

    def contains_inclusive(self, number: float) -> bool:
        """True if `number` lies in [min, max], reading every finite end as inclusive.

        The templates write some bounds as open although the default sits on the end
        (Viseme.viseme_select1 is `(0,31)` with default 0); GPAC quantises in [min, max].
        """
        return self.min <= number <= self.max


@dataclass(frozen=True, eq=False)
class FieldDef:
    """One field of a node type, as the node tables define it.

    `index[mode]` is the field's index in that mode (None if not in it); `default` is the
    template default as a value (`+I` -> math.inf); `gpac_default` is what a fresh GPAC node
    holds (GPAC's encoder skips fields equal to it; `+I` ints are -2**31).
    """

    name: str
    event: str
    type: str
    ndt: str | None
    default: Any
    gpac_default: Any
    index: dict[str, int | None]
    quant: int | None
    anim: int | None
    qt13_bits: int | None
    bounds: Bounds | None
    template_type: str | None = None
    gpac_bounds: tuple[str, str] | None = None
    default_text: str | None = None

    @property
    def is_node(self) -> bool:
        """SFNode or MFNode."""
        return is_node_field(self.type)

    @property
    def is_mf(self) -> bool:
        """A multiple-value field."""
        return is_mf(self.type)

    @property
    def is_event(self) -> bool:
        """eventIn or eventOut: no value in a node body."""
        return self.event in ("eventIn", "eventOut")


@dataclass(frozen=True)
class NdtEntry:
    """A node type's code in one NDT: code, code width in the node's version, escape widths."""

    code: int
    bits: int
    escape_widths: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class NodeType:
    """One BIFS node type: fields in ALL order, NDT codes, field index widths per mode."""

    name: str
    version: int
    coding: str
    ndts: dict[str, NdtEntry]
    fields: tuple[FieldDef, ...]
    index_bits: dict[str, int | None]
    counts: dict[str, int]
    child_ndt: str | None = None
    _by_name: dict[str, FieldDef] = field(default_factory=dict, repr=False, compare=False)

    def field(self, name: str) -> FieldDef:
        """The field called `name` (Mp4fbaError naming the 14496-2 meaning if there is one)."""
        found = self._by_name.get(name)
        if found is None:
            raise Mp4fbaError(unknown_field_message(self, name), rule="node table")
        return found

    def has_field(self, name: str) -> bool:
        """True if the node type has a field called `name`."""
        return name in self._by_name

    def fields_in(self, mode: str) -> list[FieldDef]:
        """The fields that have an index in `mode`, ordered by that index."""
        if mode not in MODES:
            raise Mp4fbaError(f"unknown field index mode {mode!r}; modes are {', '.join(MODES)}")
        chosen = [f for f in self.fields if f.index[mode] is not None]
        return sorted(chosen, key=lambda f: f.index[mode])  # type: ignore[arg-type, return-value]

    def field_by_index(self, mode: str, index: int) -> FieldDef:
        """The field with index `index` in `mode` (Mp4fbaError if out of range)."""
        fields = self.fields_in(mode)
        if not 0 <= index < len(fields):
            raise Mp4fbaError(
                f"{self.name} has {len(fields)} fields in {mode.upper()} mode; "
                f"index {index} is out of range",
                rule="node table",
            )
        return fields[index]

    def in_ndt(self, ndt_name: str) -> bool:
        """True if this node type may appear where `ndt_name` is expected."""
        return ndt_name in self.ndts


@dataclass(frozen=True)
class NdtTable:
    """One node data type in one BIFS version: code width and member node codes."""

    name: str
    version: int
    bits: int
    members: dict[str, int]


# ---------------------------------------------------------------- loading the tables


def _table_text(name: str) -> str:
    return resources.files("bifs").joinpath("tables", name).read_text(encoding="utf-8")


def _bound(text: str) -> float:
    if text in ("+I", "I"):
        return math.inf
    if text == "-I":
        return -math.inf
    return float(text)


def _field_def(raw: dict[str, Any]) -> FieldDef:
    bounds = raw.get("bounds")
    return FieldDef(
        name=raw["name"],
        event=raw["event"],
        type=raw["type"],
        ndt=raw["ndt"],
        default=parse_table_default(raw["type"], raw["default"]),
        gpac_default=parse_gpac_default(raw["type"], raw.get("gpac_default")),
        index={mode: raw[mode] for mode in MODES},
        quant=raw["quant"],
        anim=raw["anim"],
        qt13_bits=raw["qt13_bits"],
        bounds=None
        if not bounds
        else Bounds(
            _bound(bounds["min"]),
            _bound(bounds["max"]),
            bounds["min_inclusive"],
            bounds["max_inclusive"],
            bounds["raw"],
        ),
        template_type=raw.get("template_type"),
        gpac_bounds=tuple(raw["gpac_bounds"]) if raw.get("gpac_bounds") else None,
        default_text=raw["default"],
    )


def _node_type(raw: dict[str, Any]) -> NodeType:
    fields = tuple(_field_def(f) for f in raw["fields"])
    return NodeType(
        name=raw["name"],
        version=raw["version"],
        coding=raw["coding"],
        ndts={
            e["ndt"]: NdtEntry(e["code"], e["bits"], tuple(e["escape_widths"])) for e in raw["ndts"]
        },
        fields=fields,
        index_bits=dict(raw["index_bits"]),
        counts=dict(raw["counts"]),
        child_ndt=raw["child_ndt"],
        _by_name={f.name: f for f in fields},
    )


@cache
def _load_node_types() -> dict[str, NodeType]:
    data = json.loads(_table_text("nodes.json"))
    return {raw["name"]: _node_type(raw) for raw in data["nodes"]}


@cache
def _load_ndts() -> dict[tuple[str, int], NdtTable]:
    tables: dict[tuple[str, int], NdtTable] = {}
    rows = csv.DictReader(_table_text("ndt.tsv").splitlines(), delimiter="\t")
    for row in rows:
        members = {}
        for item in row["members"].split():
            name, code = item.split("=")
            members[name] = int(code)
        key = (row["ndt"], int(row["version"]))
        tables[key] = NdtTable(row["ndt"], int(row["version"]), int(row["bits"]), members)
    return tables


NODE_TYPES: dict[str, NodeType] = _load_node_types()
"""Every node type of the tables (195: BIFS v1 ... v10), by name, in table order."""

NDT_NAMES: tuple[str, ...] = tuple(dict.fromkeys(name for name, _ in _load_ndts()))
"""Every node data type name (54)."""

MAX_VERSION = max(version for _, version in _load_ndts())


def node_type(name: str) -> NodeType:
    """The node type called `name` (Mp4fbaError if there is none)."""
    found = NODE_TYPES.get(name)
    if found is None:
        raise Mp4fbaError(
            f"unknown node type {name!r}: not a BIFS node in the node tables", rule="node table"
        )
    return found


def ndt(name: str, version: int) -> NdtTable:
    """The table of NDT `name` in BIFS `version` (1-10), with its code width and members."""
    found = _load_ndts().get((name, version))
    if found is None:
        raise Mp4fbaError(
            f"no node data type {name!r} in BIFS version {version}", rule="node table"
        )
    return found


def node_in_ndt(node_name: str, ndt_name: str) -> bool:
    """True if the node type `node_name` is a member of NDT `ndt_name` (in any version)."""
    found = NODE_TYPES.get(node_name)
    return found is not None and ndt_name in found.ndts


# ---------------------------------------------------------------- FAP / BAP name notes


@cache
def _iso_names(kind: str) -> tuple[dict[str, tuple[int, str]], dict[str, tuple[int, str]]]:
    """(node field name -> (number, 14496-2 name), 14496-2 name -> (number, node field name))."""
    text = _table_text(f"{kind.lower()}_node_fields.tsv")
    rows = list(csv.DictReader(text.splitlines(), delimiter="\t"))
    number_key, node_key = kind.lower(), "gpac_bifs_field_name"
    iso_key = f"research_{kind.lower()}_table_name"
    by_node = {r[node_key]: (int(r[number_key]), r[iso_key]) for r in rows}
    by_iso = {r[iso_key]: (int(r[number_key]), r[node_key]) for r in rows}
    return by_node, by_iso


def field_name_note(node_name: str, field_name: str) -> str | None:
    """For FAP/BAP fields whose 14496-2 parameter name differs from the node field name, a
    sentence naming both (e.g. `stretch_l_cornerlip` is FAP 53 in the node, FAP 6 in 14496-2)."""
    if node_name not in ("FAP", "BAP"):
        return None
    by_node, by_iso = _iso_names(node_name)
    notes = []
    if field_name in by_node:
        number, iso = by_node[field_name]
        if iso != field_name:
            notes.append(
                f"node field {field_name} is {node_name} {number}, called {iso} in ISO/IEC 14496-2"
            )
    if field_name in by_iso:
        number, node_field = by_iso[field_name]
        if node_field != field_name:
            notes.append(
                f"ISO/IEC 14496-2 {node_name} {number} {field_name} is the node field {node_field}"
            )
    return "; ".join(notes) if notes else None


def article(event: str) -> str:
    """The event type with its article: 'a field', 'an exposedField', 'an eventIn'."""
    return ("an " if event[0] in "aeiou" else "a ") + event


def is_other_parameter(node_name: str, field_name: str) -> bool:
    """True if a FAP/BAP node field name is, in ISO/IEC 14496-2, the name of a different
    parameter (`stretch_l_cornerlip`: FAP 53 in the node, FAP 6 in 14496-2)."""
    if node_name not in ("FAP", "BAP"):
        return False
    by_node, by_iso = _iso_names(node_name)
    return (
        field_name in by_node
        and field_name in by_iso
        and by_iso[field_name][0] != by_node[field_name][0]
    )


def unknown_field_message(node: NodeType, name: str) -> str:
    """The message for a field name the node type does not have, with FAP/BAP hints."""
    message = f"node {node.name} has no field {name!r}"
    note = field_name_note(node.name, name)
    if note:
        message += f" ({note})"
    return message


# ---------------------------------------------------------------- scene nodes


@dataclass(eq=True)
class Node:
    """One node instance: its type, the fields given explicitly (in document order), and
    its DEF name / binary node ID when it has one. `line`/`column` locate it in the source."""

    type: NodeType
    fields: dict[str, Any] = field(default_factory=dict)
    def_name: str | None = None
    node_id: int | None = None
    line: int | None = field(default=None, compare=False)
    column: int | None = field(default=None, compare=False)
    field_lines: dict[str, int] = field(default_factory=dict, compare=False, repr=False)
    field_columns: dict[str, int] = field(default_factory=dict, compare=False, repr=False)
    connects: dict[str, str] = field(default_factory=dict)
    """Inside a PROTO body: IS links, node field -> interface field of the PROTO."""

    @property
    def name(self) -> str:
        """The node type name."""
        return self.type.name

    def get(self, field_name: str) -> Any:
        """The field's value: given explicitly, else the node table default."""
        if field_name in self.fields:
            return self.fields[field_name]
        return self.type.field(field_name).default

    def set(self, field_name: str, value: Any) -> None:
        """Give a field a value (the field must exist; Mp4fbaError otherwise)."""
        self.type.field(field_name)
        self.fields[field_name] = value


@dataclass(eq=True)
class Use:
    """A reference to a DEF'd node (`<X USE="name"/>`). `node`, when the reader resolved
    it, is the Node the name pointed to at that place in the document; `type_name` is the
    element name the reference was written with (XMT-A repeats the node type)."""

    name: str
    line: int | None = field(default=None, compare=False)
    column: int | None = field(default=None, compare=False)
    node: Node | None = field(default=None, compare=False, repr=False)
    node_id: int | None = field(default=None, compare=False)
    type_name: str | None = field(default=None, compare=False)


def coding_rank(node: NodeType, fdef: FieldDef) -> int:
    """Where a field comes in a coded node body: DEF-index order, except that FDP codes
    faceSceneGraph (DEF 3) before faceDefTables (DEF 2), as GPAC's encoder does."""
    rank = fdef.index["def"] if fdef.index["def"] is not None else len(node.fields)
    if node.name == "FDP" and rank in (2, 3):
        return 5 - rank
    return rank


def make_node(type_name: str, def_name: str | None = None, **fields: Any) -> Node:
    """Build a Node of `type_name` with the given field values (checked against the table)."""
    node = Node(node_type(type_name), def_name=def_name)
    for name, value in fields.items():
        node.set(name, value)
    return node
