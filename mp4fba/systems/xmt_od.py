"""XMT-A object descriptors (`bifs.scene.Descriptor`, the XML elements as read) to and from the
14496-1 descriptor model (`systems/descriptors`).

The attributes are the model's fields: each field's XMT-A spelling and the child element holding
it are metadata of the field (`descriptors.xmt`), so the reader and the writer below walk the
model's fields instead of keeping name tables of their own. The element wrappers (`Descr`,
`esDescr`, `decConfigDescr`, `slConfigDescr`, `Profiles`) are GPAC's, as ISO/IEC 14496-11's
XMT-A schema names them (docs/reference/standards.md). Names such as
`od20` / `es20` resolve through `binaryID`, else through their digits; a name with neither gets
the next free number (docs/decisions.md). The BIFSConfig inside a decSpecificInfo is not coded
here: the muxer puts the BIFS stream's own config into its track.
"""

from __future__ import annotations

import dataclasses
import re
import urllib.parse
from typing import Any, Protocol, TypeAlias

from bifs import scene
from bifs.scene import Descriptor
from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od

OTI_NAMES = {"mpeg4systems1": 0x01, "mpeg4systems2": 0x02, "mpeg4visual": 0x20, "mpeg4audio": 0x40}
STREAM_TYPE_NAMES = {
    "objectdescriptor": 0x01,
    "clockreference": 0x02,
    "scenedescription": 0x03,
    "visual": 0x04,
    "audio": 0x05,
    "mpeg7": 0x06,
    "ipmp": 0x07,
    "oci": 0x08,
    "mpegj": 0x09,
    "interaction": 0x0A,
    "text": 0x0D,
}


class Element(Protocol):
    """What a `bifs.scene.Descriptor` offers."""

    element: str
    attributes: dict[str, str]
    children: list[Any]
    line: int | None


class Names:
    """XMT names of ODs and ESs (`od20`, `es1`) to binary IDs, shared across one document."""

    def __init__(self) -> None:
        self.ids: dict[str, dict[str, int]] = {"od": {}, "es": {}}

    def number(self, space: str, name: str | None, binary: str | None) -> int:
        """The binary ID of `name` (binaryID first, then the digits, then the next free one)."""
        table = self.ids[space]
        if binary is not None and binary.strip().isdigit():
            value = int(binary)
        elif name is not None and name.strip() in table:
            return table[name.strip()]
        elif name is not None and re.fullmatch(r"[A-Za-z_]*\d+", name.strip()):
            value = int(re.sub(r"^\D+", "", name.strip()))
        elif name is not None:
            value = max(table.values(), default=0 if space == "es" else 1) + 1
        else:
            return 0
        if name is not None:
            table[name.strip()] = value
        table[str(value)] = value
        return value

    def lookup(self, space: str, name: str | None) -> int | None:
        """The ID a reference (dependsOn_ES_ID, objectDescriptorId) names."""
        if name is None or not name.strip():
            return None
        return self.number(space, name, None)


def _error(element: Element, message: str) -> Mp4fbaError:
    return Mp4fbaError(
        f"<{element.element}>: {message}",
        line=element.line,
        rule="XMT-A object descriptors (ISO/IEC 14496-11 / GPAC odf_parse.c)",
    )


def _int(
    element: Element, name: str, default: int | None = None, *, names: dict[str, int] | None = None
) -> int | None:
    text = element.attributes.get(name)
    if text is None:
        return default
    text = text.strip()
    if names is not None and text.lower() in names:
        return names[text.lower()]
    try:
        return int(text, 0)
    except ValueError:
        raise _error(element, f"{name}={text!r} is not a number") from None


def _bool(element: Element, name: str) -> bool:
    return element.attributes.get(name, "false").strip().lower() in ("true", "1")


def _child(element: Element, *path: str) -> Element | None:
    found: Element | None = element
    for name in path:
        found = next((c for c in found.children if c.element == name), None) if found else None
    return found


def _url(element: Element, *names: str) -> bytes | None:
    for name in names:
        if name in element.attributes:
            return element.attributes[name].encode("utf-8")
    return None


def _data_url(element: Element) -> bytes:
    """A DecoderSpecificInfo given as `src="data:application/octet-string,%12%34"` or `info=`."""
    text = element.attributes.get("src") or element.attributes.get("info") or ""
    if text.startswith("data:"):
        text = text.split(",", 1)[1] if "," in text else ""
    elif text.startswith("file:"):
        raise _error(element, "file: decoder specific info is not read (give it inline)")
    return urllib.parse.unquote_to_bytes(text)


# the XMT-A words for objectTypeIndication and streamType values (GPAC's)
VALUE_NAMES = {"objectTypeIndication": OTI_NAMES, "streamType": STREAM_TYPE_NAMES}


def _attribute_fields(cls: type, path: tuple[str, ...]) -> list[dataclasses.Field[Any]]:
    """The number and flag fields of `cls` XMT-A writes as attributes of the element at `path`
    (below the descriptor's element), in syntax order; IDs that XMT names are left to `Names`."""
    return [
        f
        for f in dataclasses.fields(cls)
        if f.type in ("int", "bool")
        and f.name not in ("reserved", "size_field_bytes", "predefined")
        and "xmt_names" not in f.metadata
        and f.metadata.get("xmt_element", ()) == path
    ]


def _paths(cls: type) -> list[tuple[str, ...]]:
    return list(dict.fromkeys(f.metadata.get("xmt_element", ()) for f in dataclasses.fields(cls)))


def _read_fields(cls: type, element: Element) -> dict[str, Any]:
    """The fields of `cls` given as attributes of `element` (and its children, as the model's
    metadata places them); a field not given keeps its default."""
    values: dict[str, Any] = {}
    for path in _paths(cls):
        holder = _child(element, *path) if path else element
        for f in _attribute_fields(cls, path):
            where = holder if holder is not None or not f.metadata.get("xmt_or_self") else element
            name = f.metadata.get("xmt", f.name)
            if where is None or name not in where.attributes:
                continue
            if f.type == "bool":
                values[f.name] = _bool(where, name)
            else:
                values[f.name] = _int(where, name, names=VALUE_NAMES.get(f.name))
    return values


def _write_fields(item: Any, path: tuple[str, ...]) -> dict[str, str]:
    """The attributes of the element at `path` for `item`: its numbers (those not 0, or all
    when the field says `always`), then its true flags."""
    fields = _attribute_fields(type(item), path)
    out = {
        f.metadata.get("xmt", f.name): str(getattr(item, f.name))
        for f in fields
        if f.type == "int" and (getattr(item, f.name) or f.metadata.get("xmt_always"))
    }
    out.update(
        {
            f.metadata.get("xmt", f.name): "true"
            for f in fields
            if f.type == "bool" and getattr(item, f.name)
        }
    )
    return out


def decoder_config(element: Element) -> od.DecoderConfigDescriptor:
    """A DecoderConfigDescriptor element."""
    dsi = None
    holder = _child(element, "decSpecificInfo")
    if holder is not None:
        generic = _child(holder, "DecoderSpecificInfo") or _child(
            holder, "DecoderSpecificInfoString"
        )
        if generic is not None:
            dsi = od.DecoderSpecificInfo(_data_url(generic))
    return od.DecoderConfigDescriptor(
        **_read_fields(od.DecoderConfigDescriptor, element), decSpecificInfo=dsi
    )


def sl_config(element: Element) -> od.SLConfigDescriptor:
    """An SLConfigDescriptor element: `<predefined value=..>` or `<custom ...>`."""
    predefined = _child(element, "predefined")
    if predefined is not None:
        return od.SLConfigDescriptor(predefined=_int(predefined, "value", 2) or 0)
    if _child(element, "custom") is None:
        return od.SLConfigDescriptor(predefined=od.SL_PREDEFINED_MP4)
    return od.SLConfigDescriptor(
        predefined=od.SL_PREDEFINED_CUSTOM, **_read_fields(od.SLConfigDescriptor, element)
    )


def es_descriptor(element: Element, names: Names) -> od.ES_Descriptor:
    """An ES_Descriptor element."""
    es_id = names.number("es", element.attributes.get("ES_ID"), element.attributes.get("binaryID"))
    dcd = _child(element, "decConfigDescr", "DecoderConfigDescriptor")
    slc = _child(element, "slConfigDescr", "SLConfigDescriptor")
    return od.ES_Descriptor(
        ES_ID=es_id,
        dependsOn_ES_ID=names.lookup("es", element.attributes.get("dependsOn_ES_ID")),
        URLstring=_url(element, "URLstring", "URLString"),
        OCR_ES_ID=names.lookup("es", element.attributes.get("OCR_ES_ID")),
        decConfigDescr=decoder_config(dcd) if dcd is not None else None,
        slConfigDescr=sl_config(slc) if slc is not None else od.SLConfigDescriptor(),
        **_read_fields(od.ES_Descriptor, element),
    )


def _es_list(element: Element, names: Names) -> list[od.ES_Descriptor]:
    holder = _child(element, "Descr", "esDescr") or _child(element, "esDescr")
    if holder is None:
        return []
    return [es_descriptor(c, names) for c in holder.children if c.element == "ES_Descriptor"]


def _object_descriptor_id(element: Element, names: Names) -> int:
    return names.number(
        "od", element.attributes.get("objectDescriptorID"), element.attributes.get("binaryID")
    )


def object_descriptor(element: Element, names: Names) -> od.ObjectDescriptor:
    """An ObjectDescriptor element."""
    if element.element not in ("ObjectDescriptor", "MP4ObjectDescriptor"):
        raise _error(element, "an ObjectDescriptor was expected")
    url_child = _child(element, "URL")  # GPAC's dump: <URL URLstring=.../>
    url = _url(element, "URLstring", "URLString")
    if url is None and url_child is not None:
        url = _url(url_child, "URLstring", "URLString")
    return od.ObjectDescriptor(
        ObjectDescriptorID=_object_descriptor_id(element, names),
        URLstring=url,
        esDescr=_es_list(element, names),
    )


def initial_object_descriptor(element: Element, names: Names) -> od.InitialObjectDescriptor:
    """An InitialObjectDescriptor element (profiles from its <Profiles> child)."""
    return od.InitialObjectDescriptor(
        ObjectDescriptorID=_object_descriptor_id(element, names) or 1,
        URLstring=_url(element, "URLstring", "URLString"),
        esDescr=_es_list(element, names),
        **_read_fields(od.InitialObjectDescriptor, element),
    )


def od_commands(commands: list[Any], names: Names) -> list[od.ODCommand]:
    """`bifs.scene` OD commands to 14496-1 OD commands."""
    out: list[od.ODCommand] = []
    for command in commands:
        kind = type(command).__name__
        if kind == "ObjectDescriptorUpdate":
            out.append(
                od.ObjectDescriptorUpdate(
                    [object_descriptor(d, names) for d in command.descriptors]
                )
            )
        elif kind == "ObjectDescriptorRemove":
            out.append(
                od.ObjectDescriptorRemove([names.lookup("od", n) or 0 for n in command.od_ids])
            )
        elif kind == "ESDescriptorUpdate":
            out.append(
                od.ES_DescriptorUpdate(
                    names.lookup("od", command.od_id) or 0,
                    [es_descriptor(d, names) for d in command.descriptors],
                )
            )
        elif kind == "ESDescriptorRemove":
            out.append(
                od.ES_DescriptorRemove(
                    names.lookup("od", command.od_id) or 0,
                    [names.lookup("es", n) or 0 for n in command.es_ids],
                )
            )
        else:
            raise Mp4fbaError(f"{kind} is not an OD command")
    return out


# --- the reverse: the descriptor model to XMT-A elements ------------------------------------------

XmtODCommand: TypeAlias = (
    scene.ObjectDescriptorUpdate
    | scene.ObjectDescriptorRemove
    | scene.ESDescriptorUpdate
    | scene.ESDescriptorRemove
)


def _make(name: str, children: list[Descriptor] | None = None, **attributes: str) -> Descriptor:
    return Descriptor(name, attributes, children or [])


def _cannot(what: str) -> Mp4fbaError:
    return Mp4fbaError(
        f"{what} has no XMT-A form here, so the OD access unit cannot be written as XMT-A",
        rule="XMT-A object descriptors (ISO/IEC 14496-11)",
    )


def _text(value: bytes, what: str) -> str:
    """A URL as attribute text: UTF-8 without control characters (XML cannot hold those)."""
    try:
        text = value.decode("utf-8")
    except UnicodeDecodeError:
        raise _cannot(f"the {what} {value!r}, not UTF-8,") from None
    if any(ord(c) < 0x20 or 0xD800 <= ord(c) <= 0xDFFF or ord(c) in (0xFFFE, 0xFFFF) for c in text):
        raise _cannot(f"the {what} {text!r}, holding a control character,")
    return text


def _no_extra(items: list[Any], where: str) -> None:
    if items:
        raise _cannot(f"the {type(items[0]).__name__} inside a {where}")


def sl_config_element(slc: od.SLConfigDescriptor) -> Descriptor:
    """An SLConfigDescriptor element: `<predefined value=..>`, or `<custom ..>` with its
    `<Duration>` and `<noUseTimeStamps>` children when those fields are coded."""
    if slc.extension:
        raise _cannot("an SLConfigDescriptor with bytes after its syntax")
    if slc.predefined != od.SL_PREDEFINED_CUSTOM:
        return _make("SLConfigDescriptor", [_make("predefined", value=str(slc.predefined))])
    coded = {"Duration": slc.durationFlag, "noUseTimeStamps": not slc.useTimeStampsFlag}
    children = [
        Descriptor(path[-1], _write_fields(slc, path), [])
        for path in _paths(od.SLConfigDescriptor)
        if len(path) == 2 and coded[path[-1]]
    ]
    custom = Descriptor("custom", _write_fields(slc, ("custom",)), children)
    return _make("SLConfigDescriptor", [custom])


def decoder_config_element(dcd: od.DecoderConfigDescriptor) -> Descriptor:
    """A DecoderConfigDescriptor element; its DecoderSpecificInfo as a data: URL."""
    _no_extra(dcd.extra, "DecoderConfigDescriptor")
    children: list[Descriptor] = []
    if dcd.decSpecificInfo is not None:
        src = "data:application/octet-string," + urllib.parse.quote_from_bytes(
            dcd.decSpecificInfo.data, safe=""
        )
        children.append(
            _make("decSpecificInfo", [_make("DecoderSpecificInfo", type="auto", src=src)])
        )
    return Descriptor("DecoderConfigDescriptor", _write_fields(dcd, ()), children)


def es_descriptor_element(esd: od.ES_Descriptor) -> Descriptor:
    """An ES_Descriptor element named `es<ES_ID>` with that binaryID."""
    _no_extra(esd.extra, "ES_Descriptor")
    attributes = {"ES_ID": f"es{esd.ES_ID}", "binaryID": str(esd.ES_ID)}
    attributes.update(_write_fields(esd, ()))
    if esd.dependsOn_ES_ID is not None:
        attributes["dependsOn_ES_ID"] = f"es{esd.dependsOn_ES_ID}"
    if esd.OCR_ES_ID is not None:
        attributes["OCR_ES_ID"] = f"es{esd.OCR_ES_ID}"
    if esd.URLstring is not None:
        attributes["URLstring"] = _text(esd.URLstring, "ES_Descriptor URL")
    children: list[Descriptor] = []
    if esd.decConfigDescr is not None:
        children.append(_make("decConfigDescr", [decoder_config_element(esd.decConfigDescr)]))
    if esd.slConfigDescr is None:
        raise _cannot("an ES_Descriptor without its (mandatory) SLConfigDescriptor")
    children.append(_make("slConfigDescr", [sl_config_element(esd.slConfigDescr)]))
    return _make("ES_Descriptor", children, **attributes)


def _es_holder(es_descriptors: list[od.ES_Descriptor]) -> list[Descriptor]:
    if not es_descriptors:
        return []
    return [_make("Descr", [_make("esDescr", [es_descriptor_element(e) for e in es_descriptors])])]


def object_descriptor_element(item: od.Descriptor) -> Descriptor:
    """An ObjectDescriptor element named `od<ID>` with that binaryID."""
    if type(item) is not od.ObjectDescriptor:
        raise _cannot(f"a {type(item).__name__} in an ObjectDescriptorUpdate")
    _no_extra([*item.esIdIncDescr, *item.esIdRefDescr, *item.extra], "ObjectDescriptor")
    attributes = {
        "objectDescriptorID": f"od{item.ObjectDescriptorID}",
        "binaryID": str(item.ObjectDescriptorID),
    }
    if item.URLstring is not None:
        attributes["URLstring"] = _text(item.URLstring, "ObjectDescriptor URL")
    return _make("ObjectDescriptor", _es_holder(item.esDescr), **attributes)


def _es_descriptors(items: list[od.Descriptor]) -> list[Descriptor]:
    for item in items:
        if not isinstance(item, od.ES_Descriptor):
            raise _cannot(f"a {type(item).__name__} in an ES_DescriptorUpdate")
    return [es_descriptor_element(e) for e in items if isinstance(e, od.ES_Descriptor)]


def xmt_od_command(command: od.ODCommand) -> XmtODCommand:
    """One 14496-1 OD command as a `bifs.scene` OD command (the inverse of `od_commands`)."""
    if isinstance(command, od.ObjectDescriptorUpdate):
        return scene.ObjectDescriptorUpdate([object_descriptor_element(d) for d in command.OD])
    if isinstance(command, od.ObjectDescriptorRemove):
        return scene.ObjectDescriptorRemove([f"od{n}" for n in command.objectDescriptorId])
    if isinstance(command, od.ES_DescriptorUpdate):
        return scene.ESDescriptorUpdate(
            f"od{command.objectDescriptorId}", _es_descriptors(command.esDescr)
        )
    if isinstance(command, od.ES_DescriptorRemove):
        return scene.ESDescriptorRemove(
            f"od{command.objectDescriptorId}", [f"es{n}" for n in command.ES_ID]
        )
    raise _cannot(f"OD command tag 0x{command.tag:02X}")


def xmt_od_commands(data: bytes, *, unit: int | None = None) -> list[XmtODCommand]:
    """The OD commands of one OD access unit's bytes as `bifs.scene` OD commands."""
    where = f"OD access unit {unit}" if unit is not None else "OD access unit"
    try:
        return [xmt_od_command(c) for c in od.parse_od_commands(data)]
    except Mp4fbaError as error:
        error.path = f"{where}, {error.path}" if error.path else where
        raise error from None
