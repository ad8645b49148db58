"""Generate our XML Schema of the XMT-A subset we read, from the node tables.

`python -m bifs.schema_gen > schemas/xmt-a-mp4fba.xsd`. One global element per node type
(attributes = its non-node fields, typed; child elements = its node fields, holding the
nodes of the field's NDT), the command elements, and lax object descriptors. The XMT-A
sections `Header`/`Body` are local elements, because `Body` is also a BIFS node.
"""

from __future__ import annotations

import sys
from functools import cache

from lxml import etree

from bifs.nodes import NDT_NAMES, NODE_TYPES, NodeType, ndt
from bifs.xmt import EXTENDED as GPAC_EXTENDED
from bifs.xmt import XMTA_NAMESPACE

XS = "http://www.w3.org/2001/XMLSchema"
_NUMBER = r"[+\-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+\-]?[0-9]+)?"
_INTEGER = r"[+\-]?[0-9]+|[+\-]?0[xX][0-9a-fA-F]+"
_SEP = r"[\s,]+"


def _vector(size: int) -> str:
    return r"\s*" + _SEP.join([_NUMBER] * size) + r"[\s,]*"


# field type -> pattern of its attribute text (None: any string). MF number lists only
# check their characters: the reader checks the numbers (and their count) exactly.
PATTERNS: dict[str, str | None] = {
    "SFBool": r"\s*(true|false|TRUE|FALSE|True|False|1|0)\s*",
    "SFInt32": r"\s*(" + _INTEGER + r")\s*",
    "SFFloat": r"\s*" + _NUMBER + r"\s*",
    "SFTime": r"\s*" + _NUMBER + r"\s*",
    "SFVec2f": _vector(2),
    "SFVec3f": _vector(3),
    "SFColor": _vector(3),
    "SFRotation": _vector(4),
    "SFVec4f": _vector(4),
    "SFImage": r"[\s,0-9a-fA-FxX+\-]*",
    "MFBool": r"[\s,a-zA-Z01]*",
    "MFInt32": r"[\s,0-9a-fA-FxX+\-]*",
    "MFFloat": r"[\s,0-9eE+\-.]*",
    "MFTime": r"[\s,0-9eE+\-.]*",
    "MFVec2f": r"[\s,0-9eE+\-.]*",
    "MFVec3f": r"[\s,0-9eE+\-.]*",
    "MFColor": r"[\s,0-9eE+\-.]*",
    "MFRotation": r"[\s,0-9eE+\-.]*",
    "MFVec4f": r"[\s,0-9eE+\-.]*",
    "SFString": None,
    "SFURL": None,
    "MFString": None,
    "MFURL": None,
    "MFScript": None,
    "MFAttrRef": None,
}
COMMAND_ATTRIBUTES = ("atNode", "atField", "atRoute", "position", "value")
OD_COMMANDS = (
    "ObjectDescriptorUpdate",
    "ObjectDescriptorRemove",
    "ES_DescriptorUpdate",
    "ES_DescriptorRemove",
)


def _xs(parent: etree._Element, tag: str, **attributes: str) -> etree._Element:
    element = etree.SubElement(parent, f"{{{XS}}}{tag}")
    for key, value in attributes.items():
        element.set(key.rstrip("_"), value)
    return element


def _simple_types(schema: etree._Element) -> None:
    for field_type, pattern in PATTERNS.items():
        simple = _xs(schema, "simpleType", name=field_type)
        restriction = _xs(simple, "restriction", base="xs:string")
        if pattern is not None:
            _xs(restriction, "pattern", value=pattern)
    name = _xs(schema, "simpleType", name="NodeName")
    _xs(_xs(name, "restriction", base="xs:string"), "pattern", value=r"[^\s\"'<>&]+")
    position = _xs(schema, "simpleType", name="Position")
    _xs(
        _xs(position, "restriction", base="xs:string"), "pattern", value=r"\s*(BEGIN|END|[0-9]+)\s*"
    )


def _ndt_groups(schema: etree._Element) -> None:
    """One model group per NDT: a choice of every member node (any version)."""
    for ndt_name in NDT_NAMES:
        members = sorted(
            {member for version in range(1, 11) for member in ndt(ndt_name, version).members}
        )
        group = _xs(schema, "group", name=f"NDT_{ndt_name}")
        choice = _xs(group, "choice")
        if not members:
            raise ValueError(f"NDT {ndt_name} has no member node in any version")
        for member in members:
            _xs(choice, "element", ref=f"x:{member}")
        _xs(choice, "element", ref="x:ProtoInstance")  # a PROTO instance fits every slot


def _node_element(schema: etree._Element, node: NodeType) -> None:
    element = _xs(schema, "element", name=node.name)
    complex_type = _xs(element, "complexType")
    node_fields = [
        f
        for f in node.fields
        if not f.is_event and (f.is_node or f.type in ("SFCommandBuffer", "MFAttrRef"))
    ]
    choice = _xs(complex_type, "choice", minOccurs="0", maxOccurs="unbounded")
    _xs(choice, "element", ref="x:IS")  # IS links, in a PROTO body
    if node.name == "Script":  # its interface declarations
        _xs(choice, "element", name="field", type="x:InterfaceField")
    if node_fields:
        for f in node_fields:
            holder = _xs(choice, "element", name=f.name)
            holder_type = _xs(holder, "complexType")
            if f.type == "MFAttrRef":  # GPAC's form: <store node=... field=.../>
                store = _xs(
                    _xs(holder_type, "sequence"),
                    "element",
                    name="store",
                    minOccurs="0",
                    maxOccurs="unbounded",
                )
                store_type = _xs(store, "complexType")
                for key in ("node", "field"):
                    _xs(store_type, "attribute", name=key, type="xs:string", use="required")
                continue
            if f.type == "SFCommandBuffer":
                _xs(
                    _xs(holder_type, "sequence"),
                    "group",
                    ref="x:Commands",
                    minOccurs="0",
                    maxOccurs="unbounded",
                )
                continue
            if f.type == "SFNode":
                holder_type.set("mixed", "true")  # NULL may be written as text
            _xs(
                holder_type,
                "group",
                ref=f"x:NDT_{f.ndt}",
                minOccurs="0",
                maxOccurs="1" if f.type == "SFNode" else "unbounded",
            )
    _xs(complex_type, "attribute", name="DEF", type="x:NodeName")
    _xs(complex_type, "attribute", name="USE", type="x:NodeName")
    for f in node.fields:
        if f.is_event or f.is_node or f.type == "SFCommandBuffer":
            continue
        _xs(complex_type, "attribute", name=f.name, type=f"x:{f.type}")


def _proto_elements(schema: etree._Element) -> None:
    """ProtoDeclare (interface <field>s, nested PROTOs, body nodes, ROUTEs), ProtoInstance
    (<fieldValue>s) and IS/connect. Values are `*Value` attributes, checked by the reader."""
    links = _xs(_xs(schema, "element", name="IS"), "complexType")
    connect = _xs(
        _xs(links, "sequence"), "element", name="connect", minOccurs="0", maxOccurs="unbounded"
    )
    connect_type = _xs(connect, "complexType")
    for key in ("nodeField", "protoField"):
        _xs(connect_type, "attribute", name=key, type="xs:string", use="required")

    def valued(parent: etree._Element, name: str, *required: str) -> None:
        if parent is schema:
            holder_type = _xs(schema, "complexType", name=name, mixed="true")
        else:
            holder = _xs(parent, "element", name=name)
            holder_type = _xs(holder, "complexType", mixed="true")
        inner = _xs(holder_type, "choice", minOccurs="0", maxOccurs="unbounded")
        wrapper = _xs(inner, "element", name="node")
        _xs(
            _xs(wrapper, "complexType", mixed="true"),
            "group",
            ref="x:NDT_SFWorldNode",
            minOccurs="0",
            maxOccurs="unbounded",
        )
        _xs(inner, "group", ref="x:NDT_SFWorldNode")
        for key in required:
            _xs(holder_type, "attribute", name=key, type="xs:string", use="required")
        _xs(holder_type, "anyAttribute", processContents="skip")

    declare = _xs(schema, "element", name="ProtoDeclare")
    declare_type = _xs(declare, "complexType")
    parts = _xs(declare_type, "choice", minOccurs="0", maxOccurs="unbounded")
    valued(schema, "InterfaceField", "name", "type")
    _xs(parts, "element", name="field", type="x:InterfaceField")
    _xs(parts, "element", ref="x:ProtoDeclare")
    _xs(parts, "element", ref="x:ROUTE")
    _xs(parts, "group", ref="x:NDT_SFWorldNode")
    _xs(declare_type, "attribute", name="name", type="x:NodeName", use="required")
    _xs(declare_type, "attribute", name="protoID", type="xs:positiveInteger")
    _xs(declare_type, "attribute", name="locations", type="xs:string")

    instance = _xs(schema, "element", name="ProtoInstance")
    instance_type = _xs(instance, "complexType")
    fields = _xs(instance_type, "choice", minOccurs="0", maxOccurs="unbounded")
    valued(fields, "fieldValue", "name")
    _xs(fields, "element", ref="x:IS")
    for key in ("name", "DEF", "USE"):
        _xs(instance_type, "attribute", name=key, type="x:NodeName")


def _command_elements(schema: etree._Element) -> None:
    route = _xs(schema, "element", name="ROUTE")
    route_type = _xs(route, "complexType")
    _xs(route_type, "attribute", name="DEF", type="x:NodeName")
    for key in ("fromNode", "fromField", "toNode", "toField"):
        _xs(route_type, "attribute", name=key, type="xs:string", use="required")

    scene = _xs(schema, "element", name="Scene")
    scene_type = _xs(scene, "complexType", mixed="true")  # NULL: GPAC's empty scene
    sequence = _xs(scene_type, "sequence")
    _xs(sequence, "element", ref="x:ProtoDeclare", minOccurs="0", maxOccurs="unbounded")
    _xs(sequence, "group", ref="x:NDT_SFTopNode", minOccurs="0")
    _xs(sequence, "element", ref="x:ROUTE", minOccurs="0", maxOccurs="unbounded")
    _xs(scene_type, "attribute", name="USENAMES", type="xs:boolean")

    for tag in ("Replace", "Insert", "Delete"):
        command = _xs(schema, "element", name=tag)
        command_type = _xs(command, "complexType", mixed="true")
        choice = _xs(command_type, "choice", minOccurs="0", maxOccurs="unbounded")
        if tag != "Delete":
            if tag == "Replace":
                _xs(choice, "element", ref="x:Scene")
                _xs(choice, "group", ref="x:Commands")  # a Conditional's new buffer
                for holder in ("repField", "repValue"):  # GPAC's extended fields/indices
                    rep = _xs(choice, "element", name=holder)
                    rep_type = _xs(rep, "complexType", mixed="true")
                    _xs(
                        _xs(rep_type, "sequence"),
                        "any",
                        processContents="lax",
                        minOccurs="0",
                        maxOccurs="unbounded",
                        namespace="##targetNamespace",
                    )
                    for key in ("atField", "position", "value"):
                        _xs(rep_type, "attribute", name=key, type="xs:string")
            else:
                _xs(choice, "element", ref="x:ProtoDeclare")  # extended="protos"
            _xs(choice, "element", ref="x:ROUTE")
            _xs(choice, "group", ref="x:NDT_SFWorldNode")
        extended = _xs(_xs(command_type, "attribute", name="extended"), "simpleType")
        restriction = _xs(extended, "restriction", base="xs:string")
        for kind in GPAC_EXTENDED[tag]:
            _xs(restriction, "enumeration", value=kind)
        for key in COMMAND_ATTRIBUTES:
            kind = "x:Position" if key == "position" else "xs:string"
            _xs(command_type, "attribute", name=key, type=kind)

    for tag in OD_COMMANDS:
        command = _xs(schema, "element", name=tag)
        command_type = _xs(command, "complexType")
        _xs(
            _xs(command_type, "sequence"),
            "any",
            processContents="skip",
            minOccurs="0",
            maxOccurs="unbounded",
            namespace="##targetNamespace",
        )
        for key in ("objectDescriptorId", "ES_ID"):
            _xs(command_type, "attribute", name=key, type="xs:string")

    commands = _xs(schema, "group", name="Commands")
    choice = _xs(commands, "choice")
    for tag in ("Replace", "Insert", "Delete", *OD_COMMANDS):
        _xs(choice, "element", ref=f"x:{tag}")

    par = _xs(schema, "complexType", name="Par")
    choice = _xs(par, "choice", minOccurs="0", maxOccurs="unbounded")
    _xs(choice, "element", name="par", type="x:Par")
    _xs(choice, "group", ref="x:Commands")
    _xs(par, "attribute", name="begin", type="xs:string")


def _root_element(schema: etree._Element) -> None:
    root = _xs(schema, "element", name="XMT-A")
    root_type = _xs(root, "complexType")
    sequence = _xs(root_type, "sequence")
    header = _xs(sequence, "element", name="Header", minOccurs="0")
    header_type = _xs(header, "complexType")
    iod = _xs(
        _xs(header_type, "sequence"), "element", name="InitialObjectDescriptor", minOccurs="0"
    )
    iod_type = _xs(iod, "complexType")
    _xs(
        _xs(iod_type, "sequence"),
        "any",
        processContents="skip",
        minOccurs="0",
        maxOccurs="unbounded",
        namespace="##targetNamespace",
    )
    _xs(iod_type, "anyAttribute", processContents="skip")
    _xs(sequence, "element", name="Body", type="x:Par")


@cache
def schema_bytes() -> bytes:
    """The generated XSD document (UTF-8)."""
    schema = etree.Element(f"{{{XS}}}schema", nsmap={"xs": XS, "x": XMTA_NAMESPACE})
    schema.set("targetNamespace", XMTA_NAMESPACE)
    schema.set("elementFormDefault", "qualified")
    schema.append(
        etree.Comment(
            " XMT-A subset read by mp4fba. Generated by `python -m bifs.schema_gen` from the BIFS "
            "node tables (bifs/tables/nodes.json, ndt.tsv); do not edit by hand. "
        )
    )
    _root_element(schema)
    _command_elements(schema)
    _proto_elements(schema)
    _simple_types(schema)
    _ndt_groups(schema)
    for node in NODE_TYPES.values():
        _node_element(schema, node)
    return etree.tostring(schema, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def main() -> None:
    """Write the schema to standard output."""
    sys.stdout.buffer.write(schema_bytes())


if __name__ == "__main__":
    main()
