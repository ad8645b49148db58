"""The XMT-A writer: a `SceneDocument` as XMT-A text that `bifs.xmt_reader` reads back to the
same document (numbers written shortest-exact, DEF names and PROTOs kept)."""

from __future__ import annotations

from typing import Any

import numpy as np
from lxml import etree

from bifs.fields import (
    VECTOR_SIZES,
    format_number,
    format_value,
    is_mf,
    sf_type,
)
from bifs.nodes import (
    Node,
    Use,
)
from bifs.protos import (
    XMT_TYPE_NAMES,
    ProtoDeclaration,
    ProtoField,
    proto_of,
    script_interface,
    value_attribute,
)
from bifs.scene import (
    AccessUnit,
    Descriptor,
    ESDescriptorRemove,
    ESDescriptorUpdate,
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
    ObjectDescriptorRemove,
    ObjectDescriptorUpdate,
    ProtoDelete,
    ProtoDeleteAll,
    ProtoInsert,
    Route,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneDocument,
    SceneReplace,
    resolve_uses,
)
from bifs.xmt_reader import XMTA_NAMESPACE, XSI_NAMESPACE
from mp4fba.errors import Mp4fbaError


def format_float32(value: float, exact: bool | None = None) -> str:
    """Shortest text of a value that is exactly a 32-bit float (else full precision).

    `exact` says whether it is one, when the caller already knows."""
    if value == int(value) and abs(value) < 1e15:
        return format_number(value)
    if exact is None:
        exact = float(np.float32(value)) == float(value)
    if not exact:
        return repr(float(value))
    text = str(np.float32(value))
    return text[:-2] if text.endswith(".0") else text


def format_field(field_type: str, value: Any) -> str:
    """XMT-A text of a field value; SFFloat-family values print as short as they read back."""
    element = sf_type(field_type)
    if element in ("SFFloat", *VECTOR_SIZES):
        items = value if is_mf(field_type) else [value]
        flat = [float(n) for item in items for n in (item if isinstance(item, tuple) else (item,))]
        numbers = np.asarray(flat, dtype=np.float64)
        with np.errstate(over="ignore"):
            exact = (numbers.astype(np.float32).astype(np.float64) == numbers).tolist()
        return " ".join(format_float32(n, e) for n, e in zip(flat, exact))
    return format_value(field_type, value)


class _Writer:
    def __init__(self) -> None:
        self.defined: dict[str, Node] = {}
        self.anywhere: dict[str, Node] = {}  # every DEF of the document (command buffers)

    def element(self, parent: etree._Element | None, tag: str) -> etree._Element:
        qualified = f"{{{XMTA_NAMESPACE}}}{tag}"
        if parent is None:
            return etree.Element(qualified, nsmap={None: XMTA_NAMESPACE, "xsi": XSI_NAMESPACE})
        return etree.SubElement(parent, qualified)

    def set(self, element: etree._Element, key: str, value: str) -> None:
        try:
            element.set(key, value)
        except ValueError as error:
            raise Mp4fbaError(f"cannot write {key}={value[:40]!r} as XML: {error}") from None

    def document(self, doc: SceneDocument) -> etree._Element:
        resolve_uses(doc)
        for node in doc.nodes():
            if node.def_name is not None:
                self.anywhere.setdefault(node.def_name, node)
        root = self.element(None, "XMT-A")
        root.set(f"{{{XSI_NAMESPACE}}}schemaLocation", f"{XMTA_NAMESPACE} xmt-a.xsd")
        header = self.element(root, "Header")
        if doc.iod is not None:
            self.descriptor(header, doc.iod)
        body = self.element(root, "Body")
        order = {"od": 0, "bifs": 1}
        times: dict[float, list[AccessUnit]] = {}
        for au in sorted(doc.access_units, key=lambda au: (au.time, order.get(au.stream, 2))):
            times.setdefault(au.time, []).append(au)
        for time, units in times.items():
            par = self.element(body, "par")
            par.set("begin", format_number(time))
            for au in units:
                for command in au.commands:
                    self.command(par, command)
        return root

    def descriptor(self, parent: etree._Element, descriptor: Descriptor) -> None:
        element = self.element(parent, descriptor.element)
        for key, value in descriptor.attributes.items():
            self.set(element, key, value)
        if descriptor.text:
            element.text = descriptor.text
        for child in descriptor.children:
            self.descriptor(element, child)

    def node(self, parent: etree._Element, item: Node | Use | None) -> None:
        if item is None:
            parent.text = "NULL"
            return
        if isinstance(item, Use):
            type_name = item.node.type.name if item.node is not None else item.type_name
            if item.node is not None and proto_of(item.node) is not None:
                type_name = "ProtoInstance"
            if type_name is None:
                raise Mp4fbaError(f"cannot write USE {item.name!r}: its node type is unknown")
            self.set(self.element(parent, type_name), "USE", item.name)
            return
        if proto_of(item) is not None:
            self.proto_instance(parent, item)
            return
        element = self.element(parent, item.type.name)
        if item.def_name is not None:
            self.set(element, "DEF", item.def_name)
            self.defined[item.def_name] = item
        self.connects(element, item)
        for declared in script_interface(item):
            self.interface_field(element, declared)
        for name, value in item.fields.items():
            fdef = item.type.field(name)
            if fdef.is_node:
                holder = self.element(element, name)
                if fdef.type == "SFNode":
                    self.node(holder, value)
                else:
                    for child in value:
                        self.node(holder, child)
            elif fdef.type == "SFCommandBuffer":
                holder = self.element(element, name)
                for command in value:
                    self.command(holder, command)
            elif fdef.type == "MFAttrRef":
                holder = self.element(element, name)
                for reference in value:
                    node_name, _, field_name = str(reference).rpartition(".")
                    store = self.element(holder, "store")
                    self.set(store, "node", node_name)
                    self.set(store, "field", field_name)
            else:
                self.set(element, name, format_field(fdef.type, value))

    def connects(self, element: etree._Element, item: Node) -> None:
        """<IS><connect .../></IS> for the IS links of a node in a PROTO body."""
        if not item.connects:
            return
        holder = self.element(element, "IS")
        for node_field, proto_field in item.connects.items():
            connect = self.element(holder, "connect")
            self.set(connect, "nodeField", node_field)
            self.set(connect, "protoField", proto_field)

    def typed_value(self, element: etree._Element, field_type: str, value: Any) -> None:
        """A <field>/<fieldValue> value: `*Value` attribute, or nodes in a <node> wrapper."""
        if field_type in ("SFNode", "MFNode"):
            holder = self.element(element, "node")
            for child in value if isinstance(value, list) else [value]:
                self.node(holder, child)
            return
        self.set(element, value_attribute(field_type), format_field(field_type, value))

    def proto_instance(self, parent: etree._Element, item: Node) -> None:
        element = self.element(parent, "ProtoInstance")
        self.set(element, "name", item.type.name)
        if item.def_name is not None:
            self.set(element, "DEF", item.def_name)
            self.defined[item.def_name] = item
        self.connects(element, item)
        for name, value in item.fields.items():
            holder = self.element(element, "fieldValue")
            self.set(holder, "name", name)
            self.typed_value(holder, item.type.field(name).type, value)

    def interface_field(self, parent: etree._Element, item: ProtoField) -> None:
        """<field name type vrml97Hint [xxxValue]> of a PROTO or a Script."""
        declared = self.element(parent, "field")
        self.set(declared, "name", item.name)
        self.set(declared, "type", XMT_TYPE_NAMES[item.type])
        self.set(declared, "vrml97Hint", item.event)
        if item.event in ("field", "exposedField") and item.value is not None:
            self.typed_value(declared, item.type, item.value)

    def proto(self, parent: etree._Element, proto: ProtoDeclaration) -> None:
        """<ProtoDeclare>: interface, nested PROTOs, body and routes (or locations)."""
        element = self.element(parent, "ProtoDeclare")
        self.set(element, "name", proto.name)
        if proto.proto_id is not None:
            self.set(element, "protoID", str(proto.proto_id))
        if proto.urls is not None:
            self.set(element, "locations", format_field("MFURL", proto.urls))
        for item in proto.fields:
            self.interface_field(element, item)
        outer = self.defined
        self.defined = {}
        for nested in proto.protos:
            self.proto(element, nested)
        for node in proto.nodes:
            self.node(element, node)
        for route in proto.routes:
            self.route(element, route)
        self.defined = outer

    def route(self, parent: etree._Element, route: Route) -> None:
        element = self.element(parent, "ROUTE")
        if route.def_name is not None:
            self.set(element, "DEF", route.def_name)
        for key, value in (
            ("fromNode", route.from_node),
            ("fromField", route.from_field),
            ("toNode", route.to_node),
            ("toField", route.to_field),
        ):
            self.set(element, key, value)

    def value(
        self, element: etree._Element, target: str, field_name: str, value: Any, single: bool
    ) -> None:
        node = self.defined.get(target) or self.anywhere.get(target)
        field_type: str | None = None
        if node is not None and node.type.has_field(field_name):
            field_type = node.type.field(field_name).type
            field_type = sf_type(field_type) if single else field_type
        if isinstance(value, (Node, Use)) or value is None or field_type in ("SFNode",):
            self.node(element, value)
        elif field_type == "MFNode" or (
            isinstance(value, list) and value and isinstance(value[0], (Node, Use))
        ):
            for child in value:
                self.node(element, child)
        elif field_type == "SFCommandBuffer":
            for command in value:
                self.command(element, command)
        elif field_type is None:
            raise Mp4fbaError(
                f"cannot write a value for {target}.{field_name}: no node is "
                f"DEF'd as {target!r} before the command"
            )
        else:
            self.set(element, "value", format_field(field_type, value))

    def command(self, parent: etree._Element, command: Any) -> None:
        def make(tag: str, **attributes: Any) -> etree._Element:
            element = self.element(parent, tag)
            for key, value in attributes.items():
                if value is not None:
                    self.set(element, key, str(value))
            return element

        if isinstance(command, SceneReplace):
            scene = self.element(make("Replace"), "Scene")
            if command.use_names:
                scene.set("USENAMES", "true")
            self.defined.clear()
            for proto in command.protos:
                self.proto(scene, proto)
            if command.root is None and not command.routes and not command.protos:
                scene.text = "NULL"
            if command.root is not None:
                self.node(scene, command.root)
            for route in command.routes:
                self.route(scene, route)
        elif isinstance(command, NodeInsert):
            self.node(
                make("Insert", atNode=command.target, position=command.position), command.node
            )
        elif isinstance(command, NodeDelete):
            make("Delete", atNode=command.target)
        elif isinstance(command, NodeReplace):
            self.node(make("Replace", atNode=command.target), command.node)
        elif isinstance(command, FieldReplace):
            self.value(
                make("Replace", atNode=command.target, atField=command.field),
                command.target,
                command.field,
                command.value,
                False,
            )
        elif isinstance(command, (IndexedValueInsert, IndexedValueReplace)):
            tag = "Insert" if isinstance(command, IndexedValueInsert) else "Replace"
            self.value(
                make(tag, atNode=command.target, atField=command.field, position=command.position),
                command.target,
                command.field,
                command.value,
                True,
            )
        elif isinstance(command, IndexedValueDelete):
            make("Delete", atNode=command.target, atField=command.field, position=command.position)
        elif isinstance(command, RouteInsert):
            self.route(make("Insert"), command.route)
        elif isinstance(command, RouteDelete):
            make("Delete", atRoute=command.route)
        elif isinstance(command, RouteReplace):
            self.route(make("Replace", atRoute=command.route), command.new)
        elif isinstance(command, MultipleReplace):
            element = make("Replace", extended="fields", atNode=command.target)
            for name, value in command.values.items():
                holder = self.element(element, "repField")
                self.set(holder, "atField", name)
                self.value(holder, command.target, name, value, False)
        elif isinstance(command, MultipleIndexedReplace):
            element = make(
                "Replace", extended="indices", atNode=command.target, atField=command.field
            )
            for position, value in command.items:
                holder = self.element(element, "repValue")
                self.set(holder, "position", str(position))
                self.value(holder, command.target, command.field, value, True)
        elif isinstance(command, GlobalQuantizer):
            self.node(make("Replace", extended="globalQuant"), command.node)
        elif isinstance(command, NodeDeleteEx):
            make("Delete", extended="deleteOrder", atNode=command.target)
        elif isinstance(command, ProtoDeleteAll):
            make("Delete", extended="allProtos")
        elif isinstance(command, ProtoDelete):
            make("Delete", extended="protos", value=" ".join(command.protos))
        elif isinstance(command, ProtoInsert):
            element = make("Insert", extended="protos")
            for proto in command.protos:
                self.proto(element, proto)
        elif isinstance(command, ObjectDescriptorUpdate):
            holder = self.element(make("ObjectDescriptorUpdate"), "OD")
            for descriptor in command.descriptors:
                self.descriptor(holder, descriptor)
        elif isinstance(command, ObjectDescriptorRemove):
            make("ObjectDescriptorRemove", objectDescriptorId=" ".join(command.od_ids))
        elif isinstance(command, ESDescriptorUpdate):
            holder = self.element(
                make("ES_DescriptorUpdate", objectDescriptorId=command.od_id), "esDescr"
            )
            for descriptor in command.descriptors:
                self.descriptor(holder, descriptor)
        elif isinstance(command, ESDescriptorRemove):
            make(
                "ES_DescriptorRemove",
                objectDescriptorId=command.od_id,
                ES_ID=" ".join(command.es_ids),
            )
        else:
            raise Mp4fbaError(f"cannot write a {type(command).__name__} as XMT-A")


def write_xmt(doc: SceneDocument) -> bytes:
    """The document as XMT-A (UTF-8, indented); `read_xmt` gives back the same scene."""
    root = _Writer().document(doc)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
