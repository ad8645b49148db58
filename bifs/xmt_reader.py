"""The XMT-A (ISO/IEC 14496-11 §XMT) reader for the scenes of this project (`bifs.xmt` gathers
it with the writer, `bifs.xmt_writer`).

Elements are BIFS node type names, attributes are non-node field values, child elements
named after a node field hold its nodes. The reader never touches the network, refuses
DOCTYPE and entities, and limits size and depth; every error carries file, line and column.
"""

from __future__ import annotations

import bisect
import difflib
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from lxml import etree

from bifs.fields import (
    VECTOR_SIZES,
    SFImageValue,
    is_mf,
    parse_value,
    sf_type,
)
from bifs.nodes import (
    NODE_TYPES,
    FieldDef,
    Node,
    NodeType,
    Use,
    article,
    node_type,
    unknown_field_message,
)
from bifs.protos import (
    XMT_TYPES,
    ProtoDeclaration,
    ProtoField,
    script_type,
)
from bifs.scene import (
    OD_COMMANDS,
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
    Position,
    ProtoDelete,
    ProtoDeleteAll,
    ProtoInsert,
    Route,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneDocument,
    SceneReplace,
    assign_node_ids,
    proto_items,
    resolve_uses,
)
from mp4fba.errors import Mp4fbaError

XMTA_NAMESPACE = "urn:mpeg:mpeg4:xmta:schema:2002"
XSI_NAMESPACE = "http://www.w3.org/2001/XMLSchema-instance"
MAX_DOCUMENT_BYTES = 64 << 20
"""Documents larger than this are refused before parsing (a 10,000-vertex face is ~1 MB)."""
MAX_DEPTH = 100
"""Deepest nesting of nodes (each node level is two elements, node and field) or of
descriptors accepted; libxml2 without XML_PARSE_HUGE refuses more than 256 elements."""
RULE = "XMT-A"

_MARKUP = re.compile(
    r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>|<!.*?>|<(?P<tag>[A-Za-z_][^\s/>]*)", re.DOTALL
)
_DOCTYPE = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_NAME = re.compile(r"[^\s\"'<>&]+")


def _local(name: object) -> str:
    """The local part of an lxml tag or attribute name: "{namespace}local" -> "local"."""
    return str(name).rsplit("}", 1)[-1]


class _Source:
    """Maps lxml elements and their attributes to line and column in the source text."""

    def __init__(self, text: str, root: etree._Element) -> None:
        self.text = text
        self.line_starts = [0] + [m.end() for m in re.finditer("\n", text)]
        offsets = [m.start() for m in _MARKUP.finditer(text) if m.group("tag")]
        elements = [e for e in root.iter() if isinstance(e.tag, str)]
        self.elements = elements  # keeps the proxies alive, so the dict keys stay valid
        self.offset: dict[etree._Element, int] = {}
        if len(offsets) == len(elements):
            self.offset = dict(zip(elements, offsets))

    def position(self, offset: int) -> tuple[int, int]:
        index = bisect.bisect_right(self.line_starts, offset) - 1
        return index + 1, offset - self.line_starts[index] + 1

    def where(self, element: Any, attribute: str | None = None) -> tuple[int | None, int | None]:
        """(line, column) of an element's start tag, or of one of its attributes."""
        if element is None:
            return None, None
        offset = self.offset.get(element)
        if offset is None:
            return getattr(element, "sourceline", None), None
        if attribute is not None:
            end = self.text.find(">", offset)
            match = re.compile(r"\s" + re.escape(attribute) + r"\s*=").search(
                self.text, offset, end if end >= 0 else len(self.text)
            )
            if match:
                offset = match.start() + 1
        return self.position(offset)


@dataclass
class _Context:
    file: str
    source: _Source | None
    problems: list[Mp4fbaError] | None
    defined: dict[str, Node]
    depth: int = 0
    buffer_depth: int = 0  # > 0 while reading the commands of an SFCommandBuffer
    def_types: dict[str, str] | None = None  # DEF name -> node type, over the whole document
    protos: dict[str, ProtoDeclaration] = field(default_factory=dict)  # declared so far
    proto_stack: list[ProtoDeclaration] = field(default_factory=list)  # bodies being read

    def error(
        self, message: str, element: Any = None, attribute: str | None = None, rule: str = RULE
    ) -> Mp4fbaError:
        line, column = self.source.where(element, attribute) if self.source else (None, None)
        return Mp4fbaError(message, file=self.file, line=line, column=column, rule=rule)

    def locate(self, error: Mp4fbaError, element: Any, attribute: str | None = None) -> Mp4fbaError:
        line, column = self.source.where(element, attribute) if self.source else (None, None)
        return error.located(file=self.file, line=line, column=column)

    @contextmanager
    def attempt(self) -> Iterator[None]:
        """In collecting mode, record an error and go on with the next item."""
        try:
            yield
        except Mp4fbaError as error:
            if self.problems is None:
                raise
            self.problems.append(error)


# ---------------------------------------------------------------- reading


_BOMS = (b"\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff")  # UTF-8, UTF-16 LE and BE


def parse_xml(
    data: bytes, name: str = "<xmt>", max_bytes: int = MAX_DOCUMENT_BYTES
) -> tuple[etree._Element, _Source]:
    """Parse XML safely (no DTD, entities or network; size and depth limited)."""
    if len(data) > max_bytes:
        raise Mp4fbaError(
            f"the document is {len(data)} bytes, more than the {max_bytes} this reader accepts",
            file=name,
            rule=RULE,
        )
    if not data.lstrip(b" \t\r\n").startswith((b"<", *_BOMS)):
        from mp4fba.inputs import looks_like  # what it is instead: an FBA stream, a .bifs ...

        raise Mp4fbaError(
            f"this is not an XML document (an XMT-A scene begins with '<'): {looks_like(data)}"
            if data.strip()
            else "the document is empty: an XMT-A scene begins with '<XMT-A'",
            file=name,
            byte=0,
            rule=RULE,
        )
    match = _DOCTYPE.search(data)
    if match:
        line = data.count(b"\n", 0, match.start()) + 1
        raise Mp4fbaError(
            "DOCTYPE and ENTITY declarations are not allowed in XMT-A documents "
            "(no DTDs, no entities)",
            file=name,
            line=line,
            column=match.start() - data.rfind(b"\n", 0, match.start()),
            rule=RULE,
        )
    parser = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        huge_tree=False,
        load_dtd=False,
        dtd_validation=False,
        remove_blank_text=False,
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as error:
        line, column = error.position if error.position else (None, None)
        message = error.msg or str(error)
        if "depth" in message.lower():
            message = f"elements nested too deeply ({message})"
        raise Mp4fbaError(
            f"not well-formed XML: {message}", file=name, line=line, column=column, rule="XML 1.0"
        ) from None
    if root.getroottree().docinfo.doctype:
        raise Mp4fbaError("DOCTYPE declarations are not allowed", file=name, line=1, rule=RULE)
    text = data.decode("utf-8", errors="replace")
    return root, _Source(text, root)


def read_xmt(
    data: bytes,
    name: str = "<xmt>",
    *,
    max_bytes: int = MAX_DOCUMENT_BYTES,
    problems: list[Mp4fbaError] | None = None,
) -> SceneDocument:
    """Read an XMT-A document into a SceneDocument.

    Raises the first Mp4fbaError (file, line, column) unless `problems` is a list: then every
    problem found is appended to it and the reader goes on past the bad parts.
    """
    root, source = parse_xml(data, name, max_bytes)
    return read_parsed(root, source, name, problems)


def read_parsed(
    root: etree._Element, source: _Source, name: str, problems: list[Mp4fbaError] | None = None
) -> SceneDocument:
    """`read_xmt` on a tree `parse_xml` already made (the checker parses once)."""
    return _read_document(root, _Context(name, source, problems, {}))


def read_xmt_file(path: str) -> SceneDocument:
    """Read an XMT-A file (see `read_xmt`)."""
    from mp4fba.inputs import read_input

    return read_xmt(read_input(path, MAX_DOCUMENT_BYTES), str(path))


def _elements(element: etree._Element) -> list[etree._Element]:
    return [child for child in element if isinstance(child.tag, str)]


def _check_no_text(element: etree._Element, context: _Context) -> None:
    """Refuse text content where XMT-A allows only elements."""
    pieces = [element.text] + [child.tail for child in element]
    if any(piece and piece.strip() for piece in pieces):
        raise context.error(f"unexpected text inside <{_local(element.tag)}>", element)


def _attributes(element: etree._Element) -> dict[str, str]:
    """Attributes without a namespace (xsi:* and xml:* are not fields)."""
    return {key: value for key, value in element.attrib.items() if "}" not in key}


def _read_document(root: etree._Element, context: _Context) -> SceneDocument:
    if _local(root.tag) != "XMT-A":
        raise context.error(f"the root element is <{_local(root.tag)}>, not <XMT-A>", root)
    namespace = etree.QName(root).namespace
    if namespace not in (None, XMTA_NAMESPACE):
        raise context.error(f"the XMT-A namespace is {XMTA_NAMESPACE}, not {namespace}", root)
    doc = SceneDocument(file=context.file)
    units: dict[tuple[float, str], AccessUnit] = {}
    seen_body = False
    _check_no_text(root, context)
    for section in _elements(root):
        tag = _local(section.tag)
        with context.attempt():
            if tag == "Header":
                doc.iod = _read_header(section, context)
            elif tag == "Body":
                seen_body = True
                _read_body(section, 0.0, units, context)
            else:
                raise context.error(f"<{tag}> is not an XMT-A section (Header or Body)", section)
    if not seen_body:
        with context.attempt():
            raise context.error("the document has no <Body>", root)
    order = {"od": 0, "bifs": 1}
    doc.access_units = sorted(units.values(), key=lambda au: (au.time, order[au.stream]))
    with context.attempt():
        _resolve(doc, context)
    assign_node_ids(doc)
    return doc


def _read_header(section: etree._Element, context: _Context) -> Descriptor | None:
    _check_no_text(section, context)
    iod = None
    for child in _elements(section):
        if _local(child.tag) != "InitialObjectDescriptor":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed in <Header>; only <InitialObjectDescriptor>",
                child,
            )
        iod = read_descriptor(child, context)
    return iod


def read_descriptor(element: etree._Element, context: _Context) -> Descriptor:
    """An object-descriptor element as a lossless Descriptor tree."""
    context.depth += 1
    try:
        if context.depth > MAX_DEPTH:
            raise context.error(f"descriptors nested deeper than {MAX_DEPTH} levels", element)
        text = element.text.strip() if element.text and element.text.strip() else None
        children = [read_descriptor(child, context) for child in _elements(element)]
        line, _ = context.source.where(element) if context.source else (None, None)
        return Descriptor(_local(element.tag), _attributes(element), children, text, line)
    finally:
        context.depth -= 1


def _parse_time(element: etree._Element, context: _Context) -> float:
    text = element.get("begin", "0").strip()
    if text.endswith("s") and not text.endswith("ms"):
        text = text[:-1]
    try:
        value = float(parse_value("SFTime", text))
    except Mp4fbaError:
        raise context.error(
            f"begin={element.get('begin')!r} is not a time in seconds", element, "begin"
        ) from None
    if value < 0:
        raise context.error("begin must not be negative", element, "begin")
    return value


def _read_body(
    element: etree._Element,
    time: float,
    units: dict[tuple[float, str], AccessUnit],
    context: _Context,
) -> None:
    _check_no_text(element, context)
    for child in _elements(element):
        tag = _local(child.tag)
        with context.attempt():
            if tag == "par":
                _read_body(child, time + _parse_time(child, context), units, context)
                continue
            for command in read_command(child, context):
                stream = "od" if isinstance(command, OD_COMMANDS) else "bifs"
                unit = units.get((time, stream))
                if unit is None:
                    line, _ = context.source.where(child) if context.source else (None, None)
                    unit = units[(time, stream)] = AccessUnit(time, [], stream, line)
                unit.commands.append(command)


# ---------------------------------------------------------------- commands


def read_command(element: etree._Element, context: _Context) -> list[Any]:
    """One command element (Replace, Insert, Delete, OD commands) as command objects."""
    tag = _local(element.tag)
    readers: dict[str, Callable[[etree._Element, _Context], list[Any]]] = {
        "Replace": _read_replace,
        "Insert": _read_insert,
        "Delete": _read_delete,
        "ObjectDescriptorUpdate": _read_od_update,
        "ObjectDescriptorRemove": _read_od_remove,
        "ES_DescriptorUpdate": _read_esd_update,
        "ES_DescriptorRemove": _read_esd_remove,
    }
    reader = readers.get(tag)
    if reader is None:
        hint = (
            ' (a PROTO is declared inside <Scene> or <Insert extended="protos">)'
            if tag.startswith("Proto")
            else ""
        )
        raise context.error(
            f"<{tag}> is not a command this reader supports{hint}; commands "
            f"are {', '.join(readers)}",
            element,
        )
    return reader(element, context)


def _line(element: etree._Element, context: _Context) -> int | None:
    return context.source.where(element)[0] if context.source else None


def _allowed(element: etree._Element, context: _Context, names: tuple[str, ...]) -> dict[str, str]:
    attributes = _attributes(element)
    for key in attributes:
        if key not in names:
            raise context.error(
                f"<{_local(element.tag)}> has no attribute {key!r} here; "
                f"allowed: {', '.join(names) or 'none'}",
                element,
                key,
            )
    return attributes


def _target(element: etree._Element, context: _Context) -> tuple[str, Node | None]:
    name = element.get("atNode", "")
    node = context.defined.get(name)
    if node is None and context.buffer_depth:
        node = _buffer_target(element, name, context)
    if node is None:
        where = "in the document" if context.buffer_depth else "before this command"
        raise context.error(
            f"atNode={name!r}: no node is DEF'd with this name {where}",
            element,
            "atNode",
            rule="XMT-A DEF/USE",
        )
    return name, node


def _buffer_target(element: etree._Element, name: str, context: _Context) -> Node | None:
    """A command buffer runs when its node (a Conditional) is activated, so it may name nodes
    DEF'd anywhere in the document: a stand-in node of the DEF'd type (only its type is used)."""
    if context.def_types is None:
        root = element.getroottree().getroot()
        context.def_types = {}
        for item in root.iter():
            if isinstance(item.tag, str) and item.get("DEF") and _local(item.tag) in NODE_TYPES:
                context.def_types.setdefault(item.get("DEF", ""), _local(item.tag))
    type_name = context.def_types.get(name)
    return Node(node_type(type_name)) if type_name is not None else None


def _target_field(
    element: etree._Element, node: Node, context: _Context, mode: str = "in"
) -> FieldDef:
    name = element.get("atField", "")
    if not node.type.has_field(name):
        raise context.error(unknown_field_message(node.type, name), element, "atField")
    fdef = node.type.field(name)
    if fdef.index[mode] is None:
        raise context.error(
            f"{node.type.name}.{name} is {article(fdef.event)}; commands can only "
            "change eventIn/exposedField fields",
            element,
            "atField",
        )
    return fdef


def _position(element: etree._Element, context: _Context, default: Position | None) -> Position:
    text = element.get("position")
    if text is None:
        if default is None:
            raise context.error("a position is required here", element)
        return default
    text = text.strip()
    if text in ("BEGIN", "END"):
        return text
    if re.fullmatch(r"\d+", text):
        return int(text)
    raise context.error(
        f"position={text!r} must be BEGIN, END or a non-negative integer", element, "position"
    )


def _node_children(
    element: etree._Element, context: _Context, allow_null: bool
) -> list[Node | Use | None]:
    """The node elements inside a command or field element (or NULL)."""
    nodes: list[Node | Use | None] = []
    text = (element.text or "").strip()
    children = _elements(element)
    if any(child.tail and child.tail.strip() for child in children):
        raise context.error(f"unexpected text inside <{_local(element.tag)}>", element)
    if text:
        if text != "NULL" or not allow_null or children:
            raise context.error(
                f"unexpected text {text[:30]!r} inside <{_local(element.tag)}>"
                + ("; only NULL may be written here" if allow_null else ""),
                element,
            )
        return [None]
    for child in children:
        with context.attempt():
            nodes.append(read_node(child, context))
    return nodes


def _one_node(element: etree._Element, context: _Context) -> Node | Use | None:
    nodes = _node_children(element, context, allow_null=True)
    if len(nodes) != 1:
        raise context.error(
            f"<{_local(element.tag)}> must hold exactly one node (or NULL), it holds {len(nodes)}",
            element,
        )
    return nodes[0]


def _field_value(
    element: etree._Element, fdef: FieldDef, context: _Context, element_value: bool
) -> Any:
    """The `value` attribute, or the child nodes, of a field command."""
    field_type = sf_type(fdef.type) if element_value else fdef.type
    if fdef.is_node:
        if "value" in element.attrib:
            raise context.error(
                f"{fdef.name} is a node field: give the node as a child "
                "element, not a value attribute",
                element,
                "value",
            )
        if field_type == "MFNode":
            return [n for n in _node_children(element, context, False)]
        return _one_node(element, context)
    if fdef.type == "SFCommandBuffer":
        return _read_commands_in(element, context)
    if "value" not in element.attrib:
        raise context.error(f"a value attribute is required for {fdef.name}", element)
    _check_no_text(element, context)
    if _elements(element):
        raise context.error(
            f"{fdef.name} is a {fdef.type} field: child elements are not allowed", element
        )
    try:
        return parse_value(field_type, element.attrib["value"])
    except Mp4fbaError as error:
        raise context.locate(error, element, "value") from None


EXTENDED = {
    "Replace": ("globalQuant", "fields", "indices"),
    "Insert": ("proto", "protos"),
    "Delete": ("deleteOrder", "allProtos", "proto", "protos"),
}
"""GPAC's extended commands: `<Replace extended="fields">` etc., per command element."""


def _read_extended(element: etree._Element, context: _Context) -> list[Any]:
    """A command with GPAC's `extended` attribute."""
    tag = _local(element.tag)
    kind = element.get("extended", "")
    line = _line(element, context)
    if kind not in EXTENDED[tag]:
        raise context.error(
            f"<{tag} extended={kind!r}> is not one of GPAC's extended commands; "
            f"<{tag}> takes extended= {', '.join(EXTENDED[tag])}",
            element,
            "extended",
        )
    if kind == "globalQuant":
        _allowed(element, context, ("extended",))
        node = _one_node(element, context)
        return [GlobalQuantizer(node, line)]
    if kind == "fields":
        _allowed(element, context, ("extended", "atNode"))
        target, node = _target(element, context)
        assert node is not None
        return [MultipleReplace(target, _replaced_fields(element, node, context), line)]
    if kind == "indices":
        _allowed(element, context, ("extended", "atNode", "atField"))
        target, node = _target(element, context)
        assert node is not None
        fdef = _target_field(element, node, context)
        _require_mf(element, fdef, context)
        return [
            MultipleIndexedReplace(
                target, fdef.name, _replaced_values(element, fdef, context), line
            )
        ]
    if kind == "deleteOrder":
        _allowed(element, context, ("extended", "atNode"))
        _check_no_text(element, context)
        return [NodeDeleteEx(_target(element, context)[0], line)]
    if kind == "allProtos":
        _allowed(element, context, ("extended",))
        return [ProtoDeleteAll(line)]
    if tag == "Delete":
        attributes = _allowed(element, context, ("extended", "value"))
        return [ProtoDelete(attributes.get("value", "").split(), line)]
    return [_read_proto_insert(element, context)]


def _replaced_fields(element: etree._Element, node: Node, context: _Context) -> dict[str, Any]:
    """The <repField> children of a multiple field replace: `atField` with a value attribute
    or node children, or (GPAC's dump) the field element itself inside <repField>."""
    values: dict[str, Any] = {}
    _check_no_text(element, context)
    for child in _elements(element):
        if _local(child.tag) != "repField":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed here; a multiple field "
                "replace holds <repField> elements",
                child,
            )
        attributes = _allowed(child, context, ("atField", "value"))
        if "atField" in attributes:
            fdef = _target_field(child, node, context)
            value = _field_value(child, fdef, context, element_value=False)
        else:
            inner = _elements(child)
            if len(inner) != 1:
                raise context.error("<repField> needs atField, or one field element inside", child)
            holder = Node(node.type)
            _read_element_field(inner[0], holder, context)
            fdef = node.type.field(_local(inner[0].tag))
            value = holder.fields[fdef.name]
        if fdef.name in values:
            raise context.error(f"{node.type.name}.{fdef.name} is replaced twice", child)
        if fdef.index["def"] is None:
            raise context.error(
                f"{node.type.name}.{fdef.name} is {article(fdef.event)}; a "
                "multiple replace sets fields and exposedFields",
                child,
            )
        values[fdef.name] = value
    return values


def _replaced_values(
    element: etree._Element, fdef: FieldDef, context: _Context
) -> list[tuple[int, Any]]:
    """The <repValue position=... value=.../> children of a multiple indexed replace."""
    items: list[tuple[int, Any]] = []
    _check_no_text(element, context)
    for child in _elements(element):
        if _local(child.tag) != "repValue":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed here; a multiple indexed "
                "replace holds <repValue> elements",
                child,
            )
        _allowed(child, context, ("position", "value"))
        position = _position(child, context, None)
        if position == "END":
            raise context.error(
                "a multiple indexed replace needs explicit positions (or BEGIN), not END",
                child,
                "position",
            )
        value = _field_value(child, fdef, context, element_value=True)
        items.append((0 if position == "BEGIN" else int(position), value))
    return items


def _read_replace(element: etree._Element, context: _Context) -> list[Any]:
    line = _line(element, context)
    if "extended" in element.attrib:
        return _read_extended(element, context)
    if "atRoute" in element.attrib:
        _allowed(element, context, ("atRoute",))
        routes = [_read_route(r, context) for r in _route_children(element, context)]
        if len(routes) != 1:
            raise context.error("<Replace atRoute> must hold exactly one <ROUTE>", element)
        return [RouteReplace(element.get("atRoute", ""), routes[0], line)]
    if "atNode" not in element.attrib:
        _allowed(element, context, ())
        children = _elements(element)
        _check_no_text(element, context)
        if len(children) != 1 or _local(children[0].tag) != "Scene":
            raise context.error("<Replace> without atNode/atRoute must hold one <Scene>", element)
        return [_read_scene(children[0], context)]
    target, node = _target(element, context)
    if "atField" not in element.attrib:
        _allowed(element, context, ("atNode",))
        return [NodeReplace(target, _one_node(element, context), line)]
    _allowed(element, context, ("atNode", "atField", "position", "value"))
    assert node is not None
    fdef = _target_field(element, node, context)
    if "position" in element.attrib:
        _require_mf(element, fdef, context)
        position = _position(element, context, None)
        value = _field_value(element, fdef, context, element_value=True)
        return [IndexedValueReplace(target, fdef.name, position, value, line)]
    return [FieldReplace(target, fdef.name, _field_value(element, fdef, context, False), line)]


def _require_mf(element: etree._Element, fdef: FieldDef, context: _Context) -> None:
    if not is_mf(fdef.type):
        raise context.error(
            f"{fdef.name} is a {fdef.type} field: an indexed command needs "
            "a multiple-value (MF) field",
            element,
            "position",
        )


def _read_insert(element: etree._Element, context: _Context) -> list[Any]:
    line = _line(element, context)
    if "extended" in element.attrib:
        return _read_extended(element, context)
    if "atNode" not in element.attrib:
        _allowed(element, context, ())
        routes = _route_children(element, context)
        if not routes:
            raise context.error("<Insert> needs atNode, or <ROUTE> children", element)
        return [RouteInsert(_read_route(r, context), line) for r in routes]
    target, node = _target(element, context)
    assert node is not None
    if "atField" not in element.attrib:
        _allowed(element, context, ("atNode", "position"))
        position = _position(element, context, "END")
        nodes = _node_children(element, context, False)
        if len(nodes) != 1 or nodes[0] is None:
            raise context.error(
                f"<Insert atNode> must hold exactly one node, it holds {len(nodes)}", element
            )
        return [NodeInsert(target, position, nodes[0], line)]
    _allowed(element, context, ("atNode", "atField", "position", "value"))
    fdef = _target_field(element, node, context)
    _require_mf(element, fdef, context)
    position = _position(element, context, "END")
    value = _field_value(element, fdef, context, element_value=True)
    return [IndexedValueInsert(target, fdef.name, position, value, line)]


def _read_delete(element: etree._Element, context: _Context) -> list[Any]:
    line = _line(element, context)
    if "extended" in element.attrib:
        return _read_extended(element, context)
    _check_no_text(element, context)
    if _elements(element):
        raise context.error("<Delete> has no child elements", element)
    if "atRoute" in element.attrib:
        _allowed(element, context, ("atRoute",))
        return [RouteDelete(element.get("atRoute", ""), line)]
    target, node = _target(element, context)
    assert node is not None
    if "atField" in element.attrib:
        _allowed(element, context, ("atNode", "atField", "position"))
        fdef = _target_field(element, node, context)
        _require_mf(element, fdef, context)
        return [IndexedValueDelete(target, fdef.name, _position(element, context, None), line)]
    _allowed(element, context, ("atNode",))
    return [NodeDelete(target, line)]


def _route_children(element: etree._Element, context: _Context) -> list[etree._Element]:
    _check_no_text(element, context)
    children = _elements(element)
    for child in children:
        if _local(child.tag) != "ROUTE":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed here; expected <ROUTE>", child
            )
    return children


def _read_route(element: etree._Element, context: _Context) -> Route:
    attributes = _allowed(element, context, ("DEF", "fromNode", "fromField", "toNode", "toField"))
    for key in ("fromNode", "fromField", "toNode", "toField"):
        if not attributes.get(key):
            raise context.error(f"<ROUTE> needs a {key} attribute", element)
    return Route(
        attributes["fromNode"],
        attributes["fromField"],
        attributes["toNode"],
        attributes["toField"],
        attributes.get("DEF"),
        None,
        _line(element, context),
    )


def _read_scene(element: etree._Element, context: _Context) -> SceneReplace:
    attributes = _allowed(element, context, ("USENAMES",))
    use_names = attributes.get("USENAMES", "false").strip().lower() == "true"
    if (element.text or "").strip() == "NULL" and not _elements(element):
        context.defined.clear()
        return SceneReplace(None, [], use_names, _line(element, context))  # GPAC's empty scene
    _check_no_text(element, context)
    roots: list[Node | Use] = []
    routes: list[Route] = []
    context.defined.clear()  # a SceneReplace starts a new scene graph
    protos: list[ProtoDeclaration] = []
    context.protos = {}
    for child in _elements(element):
        with context.attempt():
            if _local(child.tag) == "ProtoDeclare":
                if roots or routes:
                    raise context.error("the scene's PROTOs come before its node", child)
                protos.append(_read_proto_declare(child, context))
            elif _local(child.tag) == "ROUTE":
                routes.append(_read_route(child, context))
            else:
                if routes:
                    raise context.error("the scene's node must come before its ROUTEs", child)
                roots.append(read_node(child, context))
    if len(roots) > 1:
        raise context.error(
            f"<Scene> must hold one top node (Group, OrderedGroup, Layer2D or "
            f"Layer3D), it holds {len(roots)}",
            element,
        )
    root = roots[0] if roots else None
    if isinstance(root, Use):
        raise context.error("the scene's top node cannot be a USE", element)
    return SceneReplace(root, routes, use_names, _line(element, context), protos)


def _read_commands_in(element: etree._Element, context: _Context) -> list[Any]:
    _check_no_text(element, context)
    commands: list[Any] = []
    context.buffer_depth += 1
    try:
        for child in _elements(element):
            with context.attempt():
                commands.extend(read_command(child, context))
    finally:
        context.buffer_depth -= 1
    return commands


GPAC_DESCRIPTORS = {("MP4ObjectDescriptor", "ObjectDescriptor")}
"""(element, where it stands): the MP4 file forms MP4Box -xmt writes in OD updates."""


def _od_list(
    element: etree._Element, context: _Context, wrapper: str, inner: str
) -> list[Descriptor]:
    """The descriptors of an OD command: <wrapper><inner .../></wrapper> or <inner/> directly."""
    _check_no_text(element, context)
    found: list[Descriptor] = []
    for child in _elements(element):
        if _local(child.tag) == wrapper:
            _check_no_text(child, context)
            found.extend(read_descriptor(d, context) for d in _elements(child))
        else:
            found.append(read_descriptor(child, context))
    for descriptor in found:
        if descriptor.element != inner and (descriptor.element, inner) not in GPAC_DESCRIPTORS:
            raise context.error(
                f"<{descriptor.element}> found where <{inner}> was expected", element
            )
    return found


def _read_od_update(element: etree._Element, context: _Context) -> list[Any]:
    _allowed(element, context, ())
    return [
        ObjectDescriptorUpdate(
            _od_list(element, context, "OD", "ObjectDescriptor"), _line(element, context)
        )
    ]


def _read_od_remove(element: etree._Element, context: _Context) -> list[Any]:
    attributes = _allowed(element, context, ("objectDescriptorId",))
    return [
        ObjectDescriptorRemove(
            attributes.get("objectDescriptorId", "").split(), _line(element, context)
        )
    ]


def _read_esd_update(element: etree._Element, context: _Context) -> list[Any]:
    attributes = _allowed(element, context, ("objectDescriptorId",))
    return [
        ESDescriptorUpdate(
            attributes.get("objectDescriptorId", ""),
            _od_list(element, context, "esDescr", "ES_Descriptor"),
            _line(element, context),
        )
    ]


def _read_esd_remove(element: etree._Element, context: _Context) -> list[Any]:
    attributes = _allowed(element, context, ("objectDescriptorId", "ES_ID"))
    return [
        ESDescriptorRemove(
            attributes.get("objectDescriptorId", ""),
            attributes.get("ES_ID", "").split(),
            _line(element, context),
        )
    ]


# ---------------------------------------------------------------- nodes


def _unknown_node_message(name: str) -> str:
    close = difflib.get_close_matches(name, list(NODE_TYPES), n=3)
    hint = f" (did you mean {' or '.join(close)}?)" if close else ""
    return f"unknown node type <{name}>: not a BIFS node of the node tables{hint}"


def read_node(element: etree._Element, context: _Context) -> Node | Use:
    """A node element (or a USE of a DEF'd node) with all its fields."""
    name = _local(element.tag)
    context.depth += 1
    try:
        if context.depth > MAX_DEPTH:
            raise context.error(f"nodes nested deeper than {MAX_DEPTH} levels", element)
        attributes = _attributes(element)
        line, column = context.source.where(element) if context.source else (None, None)
        if name == "ProtoInstance":
            if "USE" in attributes:
                return _read_use(element, attributes, context, line, column)
            return _read_proto_instance(element, attributes, context, line, column)
        if name not in NODE_TYPES:
            raise context.error(_unknown_node_message(name), element, rule="node table")
        ntype = node_type(name)
        if "USE" in attributes:
            return _read_use(element, attributes, context, line, column)
        if name == "Script":
            ntype = _script_type(element, ntype, context)
        node = Node(ntype, line=line, column=column)
        if "DEF" in attributes:
            node.def_name = _def_name(element, attributes["DEF"], context)
        for key, text in attributes.items():
            if key == "DEF":
                continue
            with context.attempt():
                _read_attribute_field(element, node, key, text, context)
        if element.text and element.text.strip():
            raise context.error(f"unexpected text inside <{name}>", element)
        for child in _elements(element):
            with context.attempt():
                if child.tail and child.tail.strip():
                    raise context.error(f"unexpected text inside <{name}>", element)
                if _local(child.tag) == "IS":
                    _read_is(child, node, context)
                elif name == "Script" and _local(child.tag) == "field":
                    continue  # the interface, read by _script_type
                else:
                    _read_element_field(child, node, context)
        if node.def_name is not None:
            context.defined[node.def_name] = node
        return node
    finally:
        context.depth -= 1


# ---------------------------------------------------------------- PROTOs


def _read_proto_declare(element: etree._Element, context: _Context) -> ProtoDeclaration:
    """<ProtoDeclare name protoID [locations]>: interface <field>s, body nodes, ROUTEs and
    nested PROTOs; `locations` (GPAC's form) makes it an EXTERNPROTO without a body."""
    attributes = _allowed(element, context, ("name", "protoID", "locations"))
    name = attributes.get("name", "")
    if not _NAME.fullmatch(name):
        raise context.error("<ProtoDeclare> needs a name (no spaces or quotes)", element)
    proto = ProtoDeclaration(name, line=_line(element, context))
    if "protoID" in attributes:
        text = attributes["protoID"].strip()
        if not text.isdigit() or int(text) < 1:
            raise context.error(f"protoID={text!r} must be a positive integer", element, "protoID")
        proto.proto_id = int(text)
    if "locations" in attributes:
        try:
            proto.urls = parse_value("MFURL", attributes["locations"])
        except Mp4fbaError as error:
            raise context.locate(error, element, "locations") from None
    _check_no_text(element, context)
    outer, outer_protos = context.defined, dict(context.protos)
    context.defined = {}
    context.proto_stack.append(proto)
    try:
        for child in _elements(element):
            with context.attempt():
                _read_proto_part(child, proto, context)
    finally:
        context.proto_stack.pop()
        context.defined = outer
        context.protos = outer_protos
    if proto.is_extern and (proto.nodes or proto.routes or proto.protos):
        raise context.error(f"EXTERNPROTO {name} (locations=) cannot have a body", element)
    context.protos[name] = proto
    return proto


def _read_proto_part(child: etree._Element, proto: ProtoDeclaration, context: _Context) -> None:
    tag = _local(child.tag)
    if tag == "field":
        if proto.nodes or proto.routes:
            raise context.error("the interface <field>s of a PROTO come before its body", child)
        proto.fields.append(
            _read_interface_field(child, f"PROTO {proto.name}", proto.fields, context)
        )
        proto.node_type()
    elif tag == "ProtoDeclare":
        proto.protos.append(_read_proto_declare(child, context))
        context.protos[proto.protos[-1].name] = proto.protos[-1]
    elif tag == "ROUTE":
        proto.routes.append(_read_route(child, context))
    else:
        context.protos[proto.name] = proto  # a body may instantiate its own PROTO's siblings
        proto.nodes.append(read_node(child, context))


def _read_interface_field(
    element: etree._Element, owner: str, declared: list[ProtoField], context: _Context
) -> ProtoField:
    """An interface <field> of a PROTO or a Script (`owner` names it in messages)."""
    attributes = _attributes(element)
    name, kind = attributes.get("name", ""), attributes.get("type", "")
    event = attributes.get("vrml97Hint", "field")
    if not _NAME.fullmatch(name):
        raise context.error("an interface <field> needs a name", element)
    if any(f.name == name for f in declared):
        raise context.error(f"{owner} declares field {name!r} twice", element)
    if kind not in XMT_TYPES:
        raise context.error(
            f"type={kind!r} is not an XMT-A field type; types are {', '.join(sorted(XMT_TYPES))}",
            element,
            "type",
        )
    if event not in ("field", "exposedField", "eventIn", "eventOut"):
        raise context.error(
            f"vrml97Hint={event!r} must be field, exposedField, eventIn or eventOut",
            element,
            "vrml97Hint",
        )
    field_type = XMT_TYPES[kind]
    item = ProtoField(name, event, field_type)
    values = [k for k in attributes if k.endswith("Value")]
    for key in attributes:
        if key not in ("name", "type", "vrml97Hint") and key not in values:
            raise context.error(f"<field> has no attribute {key!r}", element, key)
    if event in ("eventIn", "eventOut"):
        if values or _elements(element):
            raise context.error(f"{name} is an {event}: it has no value", element)
        return item
    item.value = _typed_value(element, field_type, values, context)
    return item


def _typed_value(
    element: etree._Element, field_type: str, values: list[str], context: _Context
) -> Any:
    """The value of a <field>/<fieldValue>: one `*Value` attribute, or the node children
    (inside a <node> wrapper, as GPAC writes them, or directly)."""
    if field_type in ("SFNode", "MFNode"):
        if values:
            raise context.error(f"a {field_type} value is given as child nodes", element)
        children = _elements(element)
        holder = (
            children[0] if len(children) == 1 and _local(children[0].tag) == "node" else element
        )
        nodes = _node_children(holder, context, allow_null=True)
        if field_type == "SFNode":
            if len(nodes) > 1:
                raise context.error("an SFNode value holds one node", element)
            return nodes[0] if nodes else None
        return [n for n in nodes if n is not None]
    _check_no_text(element, context)
    if len(values) > 1:
        raise context.error(f"give one value attribute, not {', '.join(values)}", element)
    if not values:
        return parse_value(field_type, "") if is_mf(field_type) else _default_of(field_type)
    try:
        return parse_value(field_type, element.get(values[0], ""))
    except Mp4fbaError as error:
        raise context.locate(error, element, values[0]) from None


def _default_of(field_type: str) -> Any:
    """The value of an interface field written without a value (VRML's zero values)."""
    if field_type == "SFBool":
        return False
    if field_type == "SFInt32":
        return 0
    if field_type in ("SFString", "SFURL"):
        return ""
    if field_type in VECTOR_SIZES:
        return (0.0,) * VECTOR_SIZES[field_type]
    if field_type == "SFImage":
        return SFImageValue(0, 0, 0, ())
    return 0.0


def _read_proto_instance(
    element: etree._Element,
    attributes: dict[str, str],
    context: _Context,
    line: int | None,
    column: int | None,
) -> Node:
    name = attributes.get("name", "")
    proto = context.protos.get(name)
    if proto is None:
        raise context.error(
            f"<ProtoInstance name={name!r}>: no PROTO of this name is declared before it",
            element,
            "name",
            rule="XMT-A PROTO",
        )
    for key in attributes:
        if key not in ("name", "DEF"):
            raise context.error(f"<ProtoInstance> has no attribute {key!r}", element, key)
    ntype = proto.node_type()
    node = Node(ntype, line=line, column=column)
    if "DEF" in attributes:
        node.def_name = _def_name(element, attributes["DEF"], context)
    _check_no_text(element, context)
    for child in _elements(element):
        with context.attempt():
            tag = _local(child.tag)
            if tag == "IS":
                _read_is(child, node, context)
                continue
            if tag != "fieldValue":
                raise context.error(
                    f"<{tag}> is not allowed in <ProtoInstance>; it holds "
                    "<fieldValue> (and <IS> in a PROTO body)",
                    child,
                )
            field_name = child.get("name", "")
            fdef = _field_of(ntype, field_name, child, context, "name")
            if fdef.is_event:
                raise context.error(
                    f"{name}.{field_name} is {article(fdef.event)}: it has no value", child
                )
            values = [k for k in _attributes(child) if k.endswith("Value")]
            node.fields[field_name] = _typed_value(child, fdef.type, values, context)
    if node.def_name is not None:
        context.defined[node.def_name] = node
    return node


def _read_is(element: etree._Element, node: Node, context: _Context) -> None:
    """<IS><connect nodeField=... protoField=.../></IS> inside a PROTO body."""
    if not context.proto_stack:
        raise context.error("<IS> is only allowed inside a PROTO body", element)
    proto = context.proto_stack[-1]
    _check_no_text(element, context)
    for child in _elements(element):
        if _local(child.tag) != "connect":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed in <IS>; use <connect>", child
            )
        attributes = _allowed(child, context, ("nodeField", "protoField"))
        node_field, proto_field = attributes.get("nodeField", ""), attributes.get("protoField", "")
        fdef = _field_of(node.type, node_field, child, context, "nodeField")
        interface = next((f for f in proto.fields if f.name == proto_field), None)
        if interface is None:
            raise context.error(
                f"PROTO {proto.name} has no interface field {proto_field!r}",
                child,
                "protoField",
                rule="XMT-A PROTO",
            )
        if interface.type != fdef.type:
            raise context.error(
                f"IS joins {node.type.name}.{node_field} ({fdef.type}) to "
                f"{proto.name}.{proto_field} ({interface.type}): the types differ",
                child,
                rule="XMT-A PROTO",
            )
        node.connects[node_field] = proto_field


def _read_proto_insert(element: etree._Element, context: _Context) -> ProtoInsert:
    _allowed(element, context, ("extended",))
    _check_no_text(element, context)
    protos = []
    for child in _elements(element):
        if _local(child.tag) != "ProtoDeclare":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed here; <Insert "
                'extended="protos"> holds <ProtoDeclare>s',
                child,
            )
        protos.append(_read_proto_declare(child, context))
    return ProtoInsert(protos, _line(element, context))


def _def_name(element: etree._Element, text: str, context: _Context) -> str:
    if not _NAME.fullmatch(text):
        raise context.error(
            f"DEF={text!r} is not a usable name (no spaces or quotes)", element, "DEF"
        )
    return text


def _read_use(
    element: etree._Element,
    attributes: dict[str, str],
    context: _Context,
    line: int | None,
    column: int | None,
) -> Use:
    if len(attributes) > 1 or _elements(element) or (element.text or "").strip():
        raise context.error("a USE element has no other attributes and no content", element)
    tag = _local(element.tag)
    use = Use(attributes["USE"], line, column, type_name=None if tag == "ProtoInstance" else tag)
    target = context.defined.get(use.name)
    if target is None:
        raise context.error(
            f"USE={use.name!r}: no node is DEF'd with this name before this point",
            element,
            "USE",
            rule="XMT-A DEF/USE",
        )
    use.node = target
    return use


def _field_of(
    ntype: NodeType,
    name: str,
    element: etree._Element,
    context: _Context,
    attribute: str | None = None,
) -> FieldDef:
    if not ntype.has_field(name):
        raise context.error(
            unknown_field_message(ntype, name), element, attribute, rule="node table"
        )
    return ntype.field(name)


def _read_attribute_field(
    element: etree._Element, node: Node, key: str, text: str, context: _Context
) -> None:
    fdef = _field_of(node.type, key, element, context, key)
    if fdef.is_event:
        raise context.error(
            f"{node.type.name}.{key} is {article(fdef.event)}: it has no value to write",
            element,
            key,
        )
    if fdef.is_node or fdef.type == "SFCommandBuffer":
        raise context.error(
            f"{node.type.name}.{key} is a {fdef.type} field: write it as a <{key}> child element",
            element,
            key,
        )
    try:
        node.fields[key] = parse_value(fdef.type, text)
    except Mp4fbaError as error:
        raise context.locate(error, element, key) from None
    if context.source:
        line, column = context.source.where(element, key)
        if line is not None:
            node.field_lines[key] = line
        if column is not None:
            node.field_columns[key] = column


def _script_type(element: etree._Element, base: NodeType, context: _Context) -> NodeType:
    """A Script's node type with its interface (<field> children) after the table fields."""
    interface: list[ProtoField] = []
    for child in _elements(element):
        if _local(child.tag) == "field":
            with context.attempt():
                interface.append(_read_interface_field(child, "this Script", interface, context))
    return script_type(base, interface) if interface else base


def _read_element_field(child: etree._Element, node: Node, context: _Context) -> None:
    key = _local(child.tag)
    if key in NODE_TYPES and not node.type.has_field(key):
        raise context.error(
            f"<{key}> is a node, but {node.type.name} has no field of that "
            "name: put the node inside the element of the field it fills",
            child,
            rule="node table",
        )
    fdef = _field_of(node.type, key, child, context)
    if key in node.fields:
        raise context.error(f"{node.type.name}.{key} is given twice", child)
    if fdef.is_event:
        raise context.error(
            f"{node.type.name}.{key} is {article(fdef.event)}: it has no value to write", child
        )
    if _attributes(child):
        raise context.error(f"the field element <{key}> takes no attributes", child)
    if context.source:
        line, column = context.source.where(child)
        if line is not None:
            node.field_lines[key] = line
        if column is not None:
            node.field_columns[key] = column
    if fdef.type == "SFNode":
        node.fields[key] = _one_node(child, context)
    elif fdef.type == "MFNode":
        node.fields[key] = [n for n in _node_children(child, context, False) if n is not None]
    elif fdef.type == "SFCommandBuffer":
        node.fields[key] = _read_commands_in(child, context)
    elif fdef.type == "MFAttrRef":
        node.fields[key] = _read_attribute_references(child, context)
    else:
        raise context.error(
            f"{node.type.name}.{key} is a {fdef.type} field: write it as an attribute", child
        )


def _read_attribute_references(element: etree._Element, context: _Context) -> list[str]:
    """GPAC's element form of an MFAttrRef: <store node="NAME" field="FIELD"/> children,
    each kept as "NAME.FIELD" (the attribute form's text)."""
    _check_no_text(element, context)
    references = []
    for child in _elements(element):
        if _local(child.tag) != "store":
            raise context.error(
                f"<{_local(child.tag)}> is not allowed in <{_local(element.tag)}>"
                "; an attribute reference is <store node=... field=.../>",
                child,
            )
        attributes = _allowed(child, context, ("node", "field"))
        if not attributes.get("node") or not attributes.get("field"):
            raise context.error("<store> needs a node and a field attribute", child)
        references.append(f"{attributes['node']}.{attributes['field']}")
    return references


# ---------------------------------------------------------------- object descriptor links


def od_names(doc: SceneDocument) -> dict[str, int]:
    """OD name or number as written -> binary object descriptor ID, for URL links."""
    names: dict[str, int] = {}
    descriptors = list(doc.object_descriptors())
    if doc.iod is not None:
        descriptors.append(doc.iod)
    for descriptor in descriptors:
        name = descriptor.attributes.get("objectDescriptorID")
        binary = descriptor.attributes.get("binaryID")
        number: int | None = None
        if binary is not None and binary.strip().isdigit():
            number = int(binary)
        elif name is not None and re.fullmatch(r"(od)?\d+", name.strip()):
            number = int(name.strip().lstrip("od"))
        if number is not None:
            if name:
                names[name.strip()] = number
            names[str(number)] = number
    return names


_OD_NAME_URL = re.compile(r"od:(?://)?([^\s#]+)(#.*)?")


def _resolve(doc: SceneDocument, context: _Context) -> None:
    """Link `od://name` URLs to OD IDs of the document's descriptors."""
    names = od_names(doc)
    resolve_uses(doc)

    def link(item: Any) -> Any:
        if isinstance(item, str):
            match = _OD_NAME_URL.fullmatch(item.strip())
            if match and match.group(1) in names:
                return names[match.group(1)]
        return item

    protos = doc.protos()
    body_nodes = [item for proto in protos for item in proto_items(proto) if isinstance(item, Node)]
    for node in [*doc.nodes(), *body_nodes]:
        for fdef in node.type.fields:
            if fdef.name in node.fields and fdef.type in ("SFURL", "MFURL"):
                value = node.fields[fdef.name]
                node.fields[fdef.name] = (
                    [link(v) for v in value] if isinstance(value, list) else link(value)
                )
    for proto in protos:
        if proto.urls is not None:
            proto.urls = [link(v) for v in proto.urls]
        for item in proto.fields:
            if item.type in ("SFURL", "MFURL") and item.value is not None:
                item.value = (
                    [link(v) for v in item.value]
                    if isinstance(item.value, list)
                    else link(item.value)
                )
