"""Binary BIFS (ISO/IEC 14496-11): scene documents to access units and back, as GPAC codes them.

`encode_scene(doc)` gives the BIFSConfig bytes and one access unit per BIFS `AccessUnit` of
the document; `decode_scene(config, units)` reads them back into a `SceneDocument`. The
version of the config follows the content: BIFSv2Config (OTI 2) as soon as a node of BIFS
version 2 or later is present, where GPAC writes v1 (docs/decisions.md).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from bifs.nodes import Node, Use
from bifs.scene import (
    AccessUnit,
    Descriptor,
    SceneDocument,
    SceneReplace,
    assign_node_ids,
)
from mp4fba.bits import bits_for
from mp4fba.errors import Mp4fbaError

from .commands import decode_command_buffers, decode_commands, encode_commands
from .config import BIFSConfig, decode_config, encode_config
from .nodes import NodeDecoder, NodeEncoder, NodeIds

__all__ = [
    "BIFSConfig",
    "EncodedScene",
    "config_descriptor",
    "decode_config",
    "decode_scene",
    "encode_config",
    "encode_scene",
    "gpac_version",
    "iter_items",
    "node_count",
    "required_version",
    "scene_config",
]

BIFS_STREAM_TYPE = 3


@dataclass
class EncodedScene:
    """A coded scene: BIFSConfig bytes and fields, timed BIFS AUs, and the document's OD AUs
    (OD commands as `bifs.scene` objects, for the systems layer to code)."""

    config: bytes
    bifs_config: BIFSConfig
    access_units: list[tuple[float, bytes]]
    od_access_units: list[AccessUnit] = field(default_factory=list)

    @property
    def object_type_indication(self) -> int:
        """0x01 (BIFS v1) or 0x02 (BIFS v2)."""
        return self.bifs_config.version


def iter_items(doc: SceneDocument) -> Iterator[Node | Use]:
    """Every Node and Use of the document's commands, in document order."""
    return doc.items()


def required_version(doc: SceneDocument) -> int:
    """2 if a PROTO or any node of BIFS version 2 or later is present, else 1."""
    if doc.protos():
        return 2
    return 2 if any(node.type.version >= 2 for node in doc.nodes()) else 1


def gpac_version(doc: SceneDocument) -> int:
    """The BIFSConfig version MP4Box writes: 2 only when the scene declares PROTOs (it
    writes v1 for v2 nodes too; README §5)."""
    return 2 if doc.protos() else 1


def _attr_int(element: Descriptor | None, name: str) -> int | None:
    if element is None or name not in element.attributes:
        return None
    try:
        return int(element.attributes[name])
    except ValueError:
        raise Mp4fbaError(
            f"{element.element} {name}={element.attributes[name]!r} is not an integer",
            line=element.line,
        ) from None


def _attr_bool(element: Descriptor | None, name: str) -> bool | None:
    if element is None or name not in element.attributes:
        return None
    return element.attributes[name].strip().lower() in ("true", "1")


def scene_config(doc: SceneDocument, *, version: int | None = None) -> BIFSConfig:
    """The BIFSConfig for `doc`: ID widths from the DEFs (GPAC's rule), pixel metric and size
    from the XMT BIFSConfig, version from the content unless `version` forces one."""
    if not doc.node_ids and any(n.def_name for n in doc.nodes()):
        assign_node_ids(doc)
    wanted = required_version(doc)
    chosen = wanted if version is None else version
    if chosen not in (1, 2):
        raise Mp4fbaError(f"BIFS version {chosen} has no BIFSConfig (only 1 and 2)")
    element = doc.bifs_config()
    command = element.find("commandStream") if element is not None else None
    size = command.find("size") if command is not None else None
    protos = doc.protos()
    node_ids = [*doc.node_ids.values(), *(i for p in protos for i in p.node_ids.values())]
    route_ids = [*doc.route_ids.values(), *(i for p in protos for i in p.route_ids.values())]
    node_bits = max(1, bits_for(max(node_ids, default=0)))
    route_bits = bits_for(max(route_ids, default=0))
    proto_bits = bits_for(max((p.proto_id or 0 for p in protos), default=0))
    node_bits = max(node_bits, _attr_int(element, "nodeIDbits") or 0)
    route_bits = max(route_bits, _attr_int(element, "routeIDbits") or 0)
    proto_bits = max(proto_bits, _attr_int(element, "protoIDbits") or 0)
    if protos and chosen < 2:
        raise Mp4fbaError("the scene declares PROTOs, which need a BIFSv2Config (version 2)")
    width = _attr_int(size, "pixelWidth")
    height = _attr_int(size, "pixelHeight")
    return BIFSConfig(
        version=chosen,
        nodeIDbits=node_bits,
        routeIDbits=route_bits,
        protoIDbits=proto_bits if chosen == 2 else 0,
        pixelMetric=bool(_attr_bool(command, "pixelMetric")),
        pixelWidth=width if height is not None else None,
        pixelHeight=height if width is not None else None,
    )


def config_descriptor(config: BIFSConfig) -> Descriptor:
    """The XMT-A element for a BIFSConfig (`BIFSConfig` or `BIFSv2Config`)."""
    attributes = {"nodeIDbits": str(config.nodeIDbits), "routeIDbits": str(config.routeIDbits)}
    if config.version == 2:
        attributes["protoIDbits"] = str(config.protoIDbits)
        attributes["use3DMeshCoding"] = str(config.use3DMeshCoding).lower()
        attributes["usePredictiveMFField"] = str(config.usePredictiveMFField).lower()
    children = []
    if config.isCommandStream:
        command = Descriptor("commandStream", {"pixelMetric": str(config.pixelMetric).lower()})
        if config.pixelWidth is not None:
            command.children.append(
                Descriptor(
                    "size",
                    {
                        "pixelWidth": str(config.pixelWidth),
                        "pixelHeight": str(config.pixelHeight),
                    },
                )
            )
        children.append(command)
    name = "BIFSv2Config" if config.version == 2 else "BIFSConfig"
    return Descriptor(name, attributes, children)


def _iod_for(config: BIFSConfig) -> Descriptor:
    """A minimal InitialObjectDescriptor holding the scene ES with this config."""
    dcd = Descriptor(
        "DecoderConfigDescriptor",
        {"objectTypeIndication": str(config.version), "streamType": str(BIFS_STREAM_TYPE)},
        [Descriptor("decSpecificInfo", {}, [config_descriptor(config)])],
    )
    esd = Descriptor(
        "ES_Descriptor",
        {"ES_ID": "es1", "binaryID": "1"},
        [Descriptor("decConfigDescr", {}, [dcd])],
    )
    return Descriptor(
        "InitialObjectDescriptor",
        {"objectDescriptorID": "od1", "binaryID": "1"},
        [Descriptor("Descr", {}, [Descriptor("esDescr", {}, [esd])])],
    )


def _ids_complete(doc: SceneDocument) -> bool:
    """True if every DEF'd node and route already has its binary ID in the document."""
    for node in doc.nodes():
        if node.def_name is not None and (
            node.def_name not in doc.node_ids or node.node_id != doc.node_ids[node.def_name]
        ):
            return False
    for item in iter_items(doc):
        if isinstance(item, Use) and item.node_id != doc.node_ids.get(item.name):
            return False
    return all(route.def_name is None or route.def_name in doc.route_ids for route in doc.routes())


def _node_table(doc: SceneDocument) -> NodeIds:
    ids = NodeIds(nodes=dict(doc.node_ids), routes=dict(doc.route_ids))
    for node in doc.nodes():
        if node.def_name is not None:
            ids.by_name.setdefault(node.def_name, node)
    return ids


def encode_scene(
    doc: SceneDocument,
    *,
    version: int | None = None,
    use_names: bool | None = None,
    traces: list[list[tuple[int, int, int]]] | None = None,
) -> EncodedScene:
    """Code every BIFS access unit of `doc` (times in seconds) and its BIFSConfig.

    `version=1` writes a v1 config as GPAC does even for v2 nodes (their codes escape the v1
    tables either way); `use_names` forces USENAMES (MP4Box -def) on or off; `traces`, when
    a list, receives one (bit offset, nbits, value) list per AU.
    """
    if not _ids_complete(doc):
        assign_node_ids(doc)  # GPAC's numbering; a decoded document keeps its own IDs
    config = scene_config(doc, version=version)
    if use_names is None:
        use_names = any(
            isinstance(c, SceneReplace) and c.use_names
            for au in doc.stream_units("bifs")
            for c in au.commands
        )
    encoder = NodeEncoder(config, _node_table(doc), use_names)
    encoder.proto_ids = {p.name: p.proto_id for p in doc.protos() if p.proto_id is not None}
    units: list[tuple[float, bytes]] = []
    for au in doc.stream_units("bifs"):
        try:
            trace: list[tuple[int, int, int]] | None = [] if traces is not None else None
            units.append((au.time, encode_commands(encoder, au.commands, trace)))
            encoder.quant.active, encoder.quant.stack = encoder.global_qp, []  # GPAC
            if traces is not None and trace is not None:
                traces.append(trace)
        except Mp4fbaError as error:
            raise error.located(file=doc.file, line=au.line) from None
        except RecursionError:
            raise Mp4fbaError(
                "the scene nests too deeply to encode", file=doc.file, line=au.line
            ) from None
    return EncodedScene(encode_config(config), config, units, doc.stream_units("od"))


def decode_scene(
    config: bytes, access_units: list[tuple[float, bytes]], *, object_type_indication: int = 1
) -> SceneDocument:
    """Read a BIFS stream (BIFSConfig bytes + timed AUs) back into a SceneDocument.

    DEF names come from the stream when it uses names, else GPAC's `N<ID-1>` / `R<ID-1>`.
    Every error is an Mp4fbaError whose `path` names the AU and `bit` the offset in it.
    """
    try:
        bifs_config = decode_config(config, object_type_indication)
    except Mp4fbaError as error:
        raise error.located(path="BIFSConfig") from None
    if not bifs_config.isCommandStream:
        raise Mp4fbaError(
            "BIFS-Anim streams are not supported; only command streams", path="BIFSConfig"
        )
    decoder = NodeDecoder(bifs_config)
    routes: dict[int, str] = {}
    doc = SceneDocument(iod=_iod_for(bifs_config))
    for index, (time, data) in enumerate(access_units):
        try:
            commands = decode_commands(decoder, data, routes)
            decode_command_buffers(decoder, routes)
            decoder.quant.active, decoder.quant.stack = decoder.global_qp, []  # as encoded
        except Mp4fbaError as error:
            raise error.located(path=f"BIFS access unit {index + 1} (t={time:g} s)") from None
        except RecursionError:
            raise Mp4fbaError(
                "the access unit nests too deeply to decode", path=f"BIFS access unit {index + 1}"
            ) from None
        doc.access_units.append(AccessUnit(float(time), commands, "bifs"))
    for node in doc.nodes():
        if node.def_name is not None and node.node_id is not None:
            doc.node_ids.setdefault(node.def_name, node.node_id)
    for route in doc.routes():
        if route.def_name is not None and route.route_id is not None:
            doc.route_ids.setdefault(route.def_name, route.route_id)
    return doc


def node_count(doc: SceneDocument) -> int:
    """Number of nodes (not USEs) in the document."""
    return sum(1 for _ in doc.nodes())
