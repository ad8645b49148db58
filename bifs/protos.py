"""PROTO and EXTERNPROTO declarations, and their instances as nodes (ISO/IEC 14496-11 BIFS v2).

A `ProtoDeclaration` holds its interface (`ProtoField`s), its body (nodes and routes, in a
DEF namespace of its own) or, for an EXTERNPROTO, the URLs of the library that defines it.
An instance is a plain `Node` whose type is the declaration's `ProtoNodeType`: its fields are
the interface, indexed as the node tables index a node's fields, so node coding, XMT-A and
the checker treat it as any other node. Inside a body, `Node.connects` holds the IS links
(node field -> interface field).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from bifs.fields import is_node_field, sf_type
from bifs.nodes import FieldDef, NdtEntry, Node, NodeType, Use, ndt

# GPAC's field type codes (6 bits in PROTO interfaces): SF types, MF = SF + 32, URLs apart
FIELD_TYPE_CODES = {
    "SFBool": 0,
    "SFFloat": 1,
    "SFTime": 2,
    "SFInt32": 3,
    "SFString": 4,
    "SFVec3f": 5,
    "SFVec2f": 6,
    "SFColor": 7,
    "SFRotation": 8,
    "SFImage": 9,
    "SFNode": 10,
    "SFVec4f": 11,
    "SFURL": 50,
    "MFURL": 51,
    "SFCommandBuffer": 52,
    "SFScript": 53,
    "MFScript": 54,
}
for _name, _code in list(FIELD_TYPE_CODES.items()):
    if _code < 32 and _name not in ("SFImage",):
        FIELD_TYPE_CODES["MF" + _name[2:]] = _code + 32
FIELD_TYPES_BY_CODE = {code: name for name, code in FIELD_TYPE_CODES.items()}

# GPAC's event type codes (2 bits)
EVENT_CODES = {"field": 0, "exposedField": 1, "eventIn": 2, "eventOut": 3}
EVENTS_BY_CODE = {code: name for name, code in EVENT_CODES.items()}

# XMT-A interface type names (<field type="Vector2">) <-> BIFS field types
XMT_TYPES = {
    "Boolean": "SFBool",
    "Integer": "SFInt32",
    "Float": "SFFloat",
    "Time": "SFTime",
    "String": "SFString",
    "Vector2": "SFVec2f",
    "Vector3": "SFVec3f",
    "Color": "SFColor",
    "Rotation": "SFRotation",
    "Image": "SFImage",
    "Node": "SFNode",
    "URL": "SFURL",
    "Booleans": "MFBool",
    "Integers": "MFInt32",
    "Floats": "MFFloat",
    "Times": "MFTime",
    "Strings": "MFString",
    "Vector2Array": "MFVec2f",
    "Vector3Array": "MFVec3f",
    "Colors": "MFColor",
    "Rotations": "MFRotation",
    "Nodes": "MFNode",
    "URLs": "MFURL",
}
XMT_TYPE_NAMES = {bifs: xmt for xmt, bifs in XMT_TYPES.items()}
XMT_TYPES.update({"Vector2s": "MFVec2f", "Vector3s": "MFVec3f"})  # GPAC reads these too

# the value attribute of an interface field / fieldValue, by SF type (GPAC's dump names)
VALUE_ATTRIBUTES = {
    "SFBool": "booleanValue",
    "SFInt32": "intValue",
    "SFFloat": "floatValue",
    "SFTime": "timeValue",
    "SFString": "stringValue",
    "SFVec2f": "vector2Value",
    "SFVec3f": "vector3Value",
    "SFColor": "colorValue",
    "SFRotation": "rotationValue",
    "SFImage": "imageValue",
    "SFURL": "urlValue",
}


def value_attribute(field_type: str) -> str:
    """The XMT-A attribute that holds a value of `field_type` in <field>/<fieldValue>."""
    return VALUE_ATTRIBUTES.get(sf_type(field_type), "value")


@dataclass(eq=True)
class ProtoField:
    """One interface field: name, event type, BIFS field type, default value (None for
    events; for node fields a node or a list of nodes)."""

    name: str
    event: str
    type: str
    value: Any = None


class _AnyNdt(dict[str, NdtEntry]):
    """A PROTO instance may stand in any node slot: v1 escape, then v2 code 1 (README §3)."""

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str)

    def get(self, key: str, default: Any = None) -> NdtEntry:
        return self[key]

    def __missing__(self, key: str) -> NdtEntry:
        return NdtEntry(1, ndt(key, 2).bits, (ndt(key, 1).bits,))


@dataclass(frozen=True, eq=False)
class ProtoNodeType(NodeType):
    """The node type of a PROTO's instances (coding "P")."""

    proto: ProtoDeclaration | None = None


def _mode_indices(fields: list[ProtoField]) -> list[dict[str, int | None]]:
    counters = {"all": 0, "def": 0, "in": 0, "out": 0}
    members = {
        "def": ("field", "exposedField"),
        "in": ("eventIn", "exposedField"),
        "out": ("eventOut", "exposedField"),
    }
    indices = []
    for item in fields:
        index: dict[str, int | None] = {"all": counters["all"], "dyn": None}
        counters["all"] += 1
        for mode, events in members.items():
            if item.event in events:
                index[mode] = counters[mode]
                counters[mode] += 1
            else:
                index[mode] = None
        indices.append(index)
    return indices


def _field_def(item: ProtoField, index: dict[str, int | None]) -> FieldDef:
    return FieldDef(
        name=item.name,
        event=item.event,
        type=item.type,
        ndt="SFWorldNode" if is_node_field(item.type) else None,
        default=item.value,
        gpac_default=item.value if not is_node_field(item.type) else None,
        index=index,
        quant=None,
        anim=None,
        qt13_bits=None,
        bounds=None,
    )


@dataclass(eq=True)
class ProtoDeclaration:
    """A PROTO (body in `nodes`/`routes`, nested `protos`) or an EXTERNPROTO (`urls`)."""

    name: str
    proto_id: int | None = None
    fields: list[ProtoField] = dataclasses.field(default_factory=list)
    nodes: list[Node | Use] = dataclasses.field(default_factory=list)
    routes: list[Any] = dataclasses.field(default_factory=list)
    protos: list[ProtoDeclaration] = dataclasses.field(default_factory=list)
    urls: list[Any] | None = None
    node_ids: dict[str, int] = dataclasses.field(default_factory=dict, compare=False)
    route_ids: dict[str, int] = dataclasses.field(default_factory=dict, compare=False)
    line: int | None = dataclasses.field(default=None, compare=False)
    _type: ProtoNodeType | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def is_extern(self) -> bool:
        """True for an EXTERNPROTO (defined by a library at `urls`)."""
        return self.urls is not None

    def node_type(self) -> ProtoNodeType:
        """The node type of this PROTO's instances (built once the interface is complete)."""
        if self._type is None or len(self._type.fields) != len(self.fields):
            fields = tuple(
                _field_def(f, i) for f, i in zip(self.fields, _mode_indices(self.fields))
            )
            counts = {
                mode: sum(1 for f in fields if f.index[mode] is not None)
                for mode in ("all", "def", "in", "out", "dyn")
            }
            self._type = ProtoNodeType(
                name=self.name,
                version=2,
                coding="P",
                ndts=_AnyNdt(),
                fields=fields,
                index_bits={},
                counts=counts,
                child_ndt=None,
                _by_name={f.name: f for f in fields},
                proto=self,
            )
        return self._type


def proto_of(node: Node) -> ProtoDeclaration | None:
    """The declaration a PROTO instance node was made from (None for a table node)."""
    return node.type.proto if isinstance(node.type, ProtoNodeType) else None


def all_protos(protos: list[ProtoDeclaration]) -> list[ProtoDeclaration]:
    """`protos` and every PROTO nested in their bodies, depth first."""
    found: list[ProtoDeclaration] = []
    for proto in protos:
        found.append(proto)
        found.extend(all_protos(proto.protos))
    return found


# ---------------------------------------------------------------- Script interfaces


@dataclass(frozen=True, eq=False)
class ScriptNodeType(NodeType):
    """The node type of one Script node: the table's url, directOutput and mustEvaluate,
    then the node's own interface declarations (indexed after them, as GPAC does)."""

    interface: tuple[ProtoField, ...] = ()


def script_type(base: NodeType, interface: list[ProtoField]) -> ScriptNodeType:
    """A Script node type with `interface` declared after `base`'s (the table's) fields."""
    counts = dict(base.counts)
    fields = list(base.fields)
    for item, index in zip(interface, _mode_indices(interface)):
        shifted = {
            mode: None if value is None else value + counts.get(mode, 0)
            for mode, value in index.items()
        }
        fields.append(_field_def(item, shifted))
    for mode in ("all", "def", "in", "out"):
        counts[mode] = sum(1 for f in fields if f.index[mode] is not None)
    return ScriptNodeType(
        name=base.name,
        version=base.version,
        coding=base.coding,
        ndts=dict(base.ndts),
        fields=tuple(fields),
        index_bits={},
        counts=counts,
        child_ndt=None,
        _by_name={f.name: f for f in fields},
        interface=tuple(interface),
    )


def script_interface(node: Node) -> tuple[ProtoField, ...]:
    """The interface declarations of a Script node (empty for other nodes)."""
    return node.type.interface if isinstance(node.type, ScriptNodeType) else ()
