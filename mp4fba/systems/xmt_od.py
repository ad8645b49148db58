"""XMT-A object descriptors (as `bifs.scene.Descriptor` element trees) to the 14496-1 dataclasses.

Element and attribute names follow GPAC's reader (../shared/spec/systems.md §3.3). Names such as
`od20` / `es20` resolve through `binaryID`, else through their digits; a name with neither gets
the next free number (docs/decisions.md). The BIFSConfig inside a decSpecificInfo is not coded
here: the muxer puts the BIFS stream's own config into its track.
"""

from __future__ import annotations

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
# the custom SLConfigDescriptor fields as XMT-A attributes (the standard's names): the flags and
# the numbers, from the descriptor model's one map
SL_FLAGS = {name: field for name, field in od.SL_CUSTOM_FIELDS.items() if name.endswith("Flag")}
SL_NUMBERS = {
    name: field
    for name, field in od.SL_CUSTOM_FIELDS.items()
    if not name.endswith("Flag") and name != "reserved"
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
        object_type_indication=_int(element, "objectTypeIndication", 0, names=OTI_NAMES) or 0,
        stream_type=_int(element, "streamType", 0, names=STREAM_TYPE_NAMES) or 0,
        up_stream=_bool(element, "upStream"),
        buffer_size_db=_int(element, "bufferSizeDB", 0) or 0,
        max_bitrate=_int(element, "maxBitRate", 0) or 0,
        avg_bitrate=_int(element, "avgBitRate", 0) or 0,
        decoder_specific_info=dsi,
    )


def sl_config(element: Element) -> od.SLConfigDescriptor:
    """An SLConfigDescriptor element: `<predefined value=..>` or `<custom ...>`."""
    predefined = _child(element, "predefined")
    if predefined is not None:
        return od.SLConfigDescriptor(predefined=_int(predefined, "value", 2) or 0)
    custom = _child(element, "custom")
    slc = od.SLConfigDescriptor(predefined=0)
    if custom is None:
        return od.SLConfigDescriptor(predefined=2)
    for name, attr in SL_FLAGS.items():
        setattr(slc, attr, _bool(custom, name))
    for name, attr in SL_NUMBERS.items():
        setattr(slc, attr, _int(custom, name, 0))
    duration = _child(custom, "Duration")
    if duration is not None:
        slc.time_scale = _int(duration, "timescale", 0) or 0
        slc.access_unit_duration = _int(duration, "accessUnitDuration", 0) or 0
        slc.composition_unit_duration = _int(duration, "compositionUnitDuration", 0) or 0
    stamps = _child(custom, "noUseTimeStamps")
    if stamps is not None:
        slc.start_decoding_time_stamp = _int(stamps, "startDecodingTimeStamp", 0) or 0
        slc.start_composition_time_stamp = _int(stamps, "startCompositionTimeStamp", 0) or 0
    return slc


def es_descriptor(element: Element, names: Names) -> od.ESDescriptor:
    """An ES_Descriptor element."""
    es_id = names.number("es", element.attributes.get("ES_ID"), element.attributes.get("binaryID"))
    dcd = _child(element, "decConfigDescr", "DecoderConfigDescriptor")
    slc = _child(element, "slConfigDescr", "SLConfigDescriptor")
    return od.ESDescriptor(
        es_id=es_id,
        depends_on_es_id=names.lookup("es", element.attributes.get("dependsOn_ES_ID")),
        url=_url(element, "URLstring", "URLString"),
        ocr_es_id=names.lookup("es", element.attributes.get("OCR_ES_ID")),
        stream_priority=_int(element, "streamPriority", 0) or 0,
        decoder_config=decoder_config(dcd) if dcd is not None else None,
        sl_config=sl_config(slc) if slc is not None else od.SLConfigDescriptor(),
    )


def _es_list(element: Element, names: Names) -> list[od.ESDescriptor]:
    holder = _child(element, "Descr", "esDescr") or _child(element, "esDescr")
    if holder is None:
        return []
    return [es_descriptor(c, names) for c in holder.children if c.element == "ES_Descriptor"]


def object_descriptor(element: Element, names: Names) -> od.ObjectDescriptor:
    """An ObjectDescriptor element."""
    if element.element not in ("ObjectDescriptor", "MP4ObjectDescriptor"):
        raise _error(element, "an ObjectDescriptor was expected")
    url_child = _child(element, "URL")  # GPAC's dump: <URL URLstring=.../>
    url = _url(element, "URLstring", "URLString")
    if url is None and url_child is not None:
        url = _url(url_child, "URLstring", "URLString")
    return od.ObjectDescriptor(
        object_descriptor_id=names.number(
            "od", element.attributes.get("objectDescriptorID"), element.attributes.get("binaryID")
        ),
        url=url,
        es_descriptors=_es_list(element, names),
    )


def initial_object_descriptor(element: Element, names: Names) -> od.InitialObjectDescriptor:
    """An InitialObjectDescriptor element (profiles from its <Profiles> child)."""
    profiles = _child(element, "Profiles") or element
    level = {
        name: _int(profiles, f"{attr}ProfileLevelIndication", 0xFF)
        for name, attr in (
            ("od", "OD"),
            ("scene", "scene"),
            ("audio", "audio"),
            ("visual", "visual"),
            ("graphics", "graphics"),
        )
    }
    return od.InitialObjectDescriptor(
        object_descriptor_id=names.number(
            "od", element.attributes.get("objectDescriptorID"), element.attributes.get("binaryID")
        )
        or 1,
        url=_url(element, "URLstring", "URLString"),
        include_inline_profile_level_flag=_bool(profiles, "includeInlineProfileLevelFlag"),
        od_profile_level_indication=level["od"] or 0,
        scene_profile_level_indication=level["scene"] or 0,
        audio_profile_level_indication=level["audio"] or 0,
        visual_profile_level_indication=level["visual"] or 0,
        graphics_profile_level_indication=level["graphics"] or 0,
        es_descriptors=_es_list(element, names),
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
                od.ESDescriptorUpdate(
                    names.lookup("od", command.od_id) or 0,
                    [es_descriptor(d, names) for d in command.descriptors],
                )
            )
        elif kind == "ESDescriptorRemove":
            out.append(
                od.ESDescriptorRemove(
                    names.lookup("od", command.od_id) or 0,
                    [names.lookup("es", n) or 0 for n in command.es_ids],
                    reserved=0b111111,
                )
            )
        else:
            raise Mp4fbaError(f"{kind} is not an OD command")
    return out


# --- the reverse: 14496-1 dataclasses to XMT-A element trees --------------------------------------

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


def _attributes(item: Any, table: dict[str, str], flags: dict[str, str]) -> dict[str, str]:
    """The non-default numbers and the true flags of `item`, as XMT attributes."""
    out = {name: str(getattr(item, attr)) for name, attr in table.items() if getattr(item, attr)}
    out.update({name: "true" for name, attr in flags.items() if getattr(item, attr)})
    return out


def sl_config_element(slc: od.SLConfigDescriptor) -> Descriptor:
    """An SLConfigDescriptor element: `<predefined value=..>`, or `<custom ..>` with its
    `<Duration>` and `<noUseTimeStamps>` children when those fields are coded."""
    if slc.extension:
        raise _cannot("an SLConfigDescriptor with bytes after its syntax")
    if slc.predefined != od.SL_PREDEFINED_CUSTOM:
        return _make("SLConfigDescriptor", [_make("predefined", value=str(slc.predefined))])
    children: list[Descriptor] = []
    if slc.duration_flag:
        children.append(
            _make(
                "Duration",
                timescale=str(slc.time_scale),
                accessUnitDuration=str(slc.access_unit_duration),
                compositionUnitDuration=str(slc.composition_unit_duration),
            )
        )
    if not slc.use_time_stamps_flag:
        children.append(
            _make(
                "noUseTimeStamps",
                startDecodingTimeStamp=str(slc.start_decoding_time_stamp),
                startCompositionTimeStamp=str(slc.start_composition_time_stamp),
            )
        )
    custom = _make("custom", children, **_attributes(slc, SL_NUMBERS, SL_FLAGS))
    return _make("SLConfigDescriptor", [custom])


def decoder_config_element(dcd: od.DecoderConfigDescriptor) -> Descriptor:
    """A DecoderConfigDescriptor element; its DecoderSpecificInfo as a data: URL."""
    _no_extra(dcd.extra, "DecoderConfigDescriptor")
    attributes = {
        "objectTypeIndication": str(dcd.object_type_indication),
        "streamType": str(dcd.stream_type),
    }
    attributes.update(
        _attributes(
            dcd,
            {
                "bufferSizeDB": "buffer_size_db",
                "maxBitRate": "max_bitrate",
                "avgBitRate": "avg_bitrate",
            },
            {"upStream": "up_stream"},
        )
    )
    children: list[Descriptor] = []
    if dcd.decoder_specific_info is not None:
        src = "data:application/octet-string," + urllib.parse.quote_from_bytes(
            dcd.decoder_specific_info.data, safe=""
        )
        children.append(
            _make("decSpecificInfo", [_make("DecoderSpecificInfo", type="auto", src=src)])
        )
    return _make("DecoderConfigDescriptor", children, **attributes)


def es_descriptor_element(esd: od.ESDescriptor) -> Descriptor:
    """An ES_Descriptor element named `es<ES_ID>` with that binaryID."""
    _no_extra(esd.extra, "ES_Descriptor")
    attributes = {"ES_ID": f"es{esd.es_id}", "binaryID": str(esd.es_id)}
    if esd.stream_priority:
        attributes["streamPriority"] = str(esd.stream_priority)
    if esd.depends_on_es_id is not None:
        attributes["dependsOn_ES_ID"] = f"es{esd.depends_on_es_id}"
    if esd.ocr_es_id is not None:
        attributes["OCR_ES_ID"] = f"es{esd.ocr_es_id}"
    if esd.url is not None:
        attributes["URLstring"] = _text(esd.url, "ES_Descriptor URL")
    children: list[Descriptor] = []
    if esd.decoder_config is not None:
        children.append(_make("decConfigDescr", [decoder_config_element(esd.decoder_config)]))
    if esd.sl_config is None:
        raise _cannot("an ES_Descriptor without its (mandatory) SLConfigDescriptor")
    children.append(_make("slConfigDescr", [sl_config_element(esd.sl_config)]))
    return _make("ES_Descriptor", children, **attributes)


def _es_holder(es_descriptors: list[od.ESDescriptor]) -> list[Descriptor]:
    if not es_descriptors:
        return []
    return [_make("Descr", [_make("esDescr", [es_descriptor_element(e) for e in es_descriptors])])]


def object_descriptor_element(item: od.Descriptor) -> Descriptor:
    """An ObjectDescriptor element named `od<ID>` with that binaryID."""
    if not isinstance(item, od.ObjectDescriptor) or item.tag != od.OBJECT_DESCRIPTOR_TAG:
        raise _cannot(f"a {type(item).__name__} in an ObjectDescriptorUpdate")
    _no_extra([*item.es_id_incs, *item.es_id_refs, *item.extra], "ObjectDescriptor")
    attributes = {
        "objectDescriptorID": f"od{item.object_descriptor_id}",
        "binaryID": str(item.object_descriptor_id),
    }
    if item.url is not None:
        attributes["URLstring"] = _text(item.url, "ObjectDescriptor URL")
    return _make("ObjectDescriptor", _es_holder(item.es_descriptors), **attributes)


def _es_descriptors(items: list[od.Descriptor]) -> list[Descriptor]:
    for item in items:
        if not isinstance(item, od.ESDescriptor):
            raise _cannot(f"a {type(item).__name__} in an ES_DescriptorUpdate")
    return [es_descriptor_element(e) for e in items if isinstance(e, od.ESDescriptor)]


def xmt_od_command(command: od.ODCommand) -> XmtODCommand:
    """One 14496-1 OD command as a `bifs.scene` OD command (the inverse of `od_commands`)."""
    if isinstance(command, od.ObjectDescriptorUpdate):
        return scene.ObjectDescriptorUpdate(
            [object_descriptor_element(d) for d in command.object_descriptors]
        )
    if isinstance(command, od.ObjectDescriptorRemove):
        return scene.ObjectDescriptorRemove([f"od{n}" for n in command.object_descriptor_ids])
    if isinstance(command, od.ESDescriptorUpdate):
        return scene.ESDescriptorUpdate(
            f"od{command.object_descriptor_id}", _es_descriptors(command.es_descriptors)
        )
    if isinstance(command, od.ESDescriptorRemove):
        return scene.ESDescriptorRemove(
            f"od{command.object_descriptor_id}", [f"es{n}" for n in command.es_ids]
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
