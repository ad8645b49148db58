"""BIFSConfig, the decoder specific info of a scene stream (ISO/IEC 14496-11 BIFSConfig()).

Version 1 (objectTypeIndication 1):  nodeIDbits(5) routeIDbits(5) isCommandStream(1) ...
Version 2 (objectTypeIndication 2):  use3DMeshCoding(1) usePredictiveMFField(1) nodeIDbits(5)
                                     routeIDbits(5) protoIDbits(5) isCommandStream(1) ...
Command stream: pixelMetric(1) hasSize(1) [pixelWidth(16) pixelHeight(16)].
Animation stream: randomAccess(1) then { nodeID(nodeIDbits) moreMasks(1) } (GPAC's subset:
elementary masks without field masks). The whole is zero-padded to a byte boundary.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from construct import (
    BitsInteger,
    Construct,
    ConstructError,
    Flag,
    If,
    IfThenElse,
    RepeatUntil,
    Struct,
    Tell,
    this,
)

from mp4fba.bitgrammar import check_padding, expand_bits, pack_bits
from mp4fba.errors import Mp4fbaError


@dataclass(frozen=True)
class BIFSConfig:
    """The fields of a BIFSConfig / BIFSv2Config."""

    version: int = 1
    node_id_bits: int = 1
    route_id_bits: int = 0
    proto_id_bits: int = 0
    use_3d_mesh_coding: bool = False
    use_predictive_mf_field: bool = False
    is_command_stream: bool = True
    pixel_metric: bool = False
    pixel_width: int | None = None
    pixel_height: int | None = None
    random_access: bool = False
    anim_node_ids: tuple[int, ...] = field(default_factory=tuple)

    @property
    def object_type_indication(self) -> int:
        """OTI of the stream: 0x01 for BIFS v1, 0x02 for BIFS v2."""
        return self.version


def _check(config: BIFSConfig) -> None:
    if config.version not in (1, 2):
        raise Mp4fbaError(f"BIFSConfig version {config.version} does not exist (only 1 and 2)")
    for name in ("node_id_bits", "route_id_bits", "proto_id_bits"):
        value = getattr(config, name)
        if not 0 <= value <= 31:
            raise Mp4fbaError(f"BIFSConfig {name} is {value}, but the field has 5 bits (0..31)")
    if config.version == 1 and (
        config.proto_id_bits or config.use_3d_mesh_coding or config.use_predictive_mf_field
    ):
        raise Mp4fbaError(
            "protoIDbits, use3DMeshCoding and usePredictiveMFField need a "
            "BIFSv2Config; a version 1 BIFSConfig has no room for them"
        )
    if (config.pixel_width is None) != (config.pixel_height is None):
        raise Mp4fbaError("BIFSConfig needs both pixelWidth and pixelHeight, or neither")
    for size in (config.pixel_width, config.pixel_height):
        if size is not None and not 0 <= size <= 0xFFFF:
            raise Mp4fbaError(f"BIFSConfig pixel size {size} does not fit in 16 bits")
    if not config.is_command_stream:
        if not config.anim_node_ids:
            raise Mp4fbaError("a BIFS-Anim BIFSConfig needs at least one animated node")
        for node_id in config.anim_node_ids:
            if not 1 <= node_id <= 1 << config.node_id_bits:
                raise Mp4fbaError(
                    f"animated node ID {node_id} does not fit nodeIDbits {config.node_id_bits}"
                )


# The grammars run over the bit-expanded config (one byte per bit, as numpy.unpackbits gives).
CommandStream = Struct(
    "pixelMetric" / Flag,
    "hasSize" / Flag,
    "pixelWidth" / If(this.hasSize, BitsInteger(16)),
    "pixelHeight" / If(this.hasSize, BitsInteger(16)),
)

ElementaryMask = Struct(
    "nodeID" / BitsInteger(this._._.nodeIDbits),  # nodeID - 1, as every node ID in BIFS
    "moreMasks" / Flag,
)

AnimationMask = Struct(
    "randomAccess" / Flag,
    "masks" / RepeatUntil(lambda mask, masks, ctx: not mask["moreMasks"], ElementaryMask),
)

_StreamPart = IfThenElse(this.isCommandStream, CommandStream, AnimationMask)

BIFSConfigV1 = Struct(
    "nodeIDbits" / BitsInteger(5),
    "routeIDbits" / BitsInteger(5),
    "isCommandStream" / Flag,
    "stream" / _StreamPart,
    "bits_used" / Tell,
)

BIFSv2Config = Struct(
    "use3DMeshCoding" / Flag,
    "usePredictiveMFField" / Flag,
    "nodeIDbits" / BitsInteger(5),
    "routeIDbits" / BitsInteger(5),
    "protoIDbits" / BitsInteger(5),
    "isCommandStream" / Flag,
    "stream" / _StreamPart,
    "bits_used" / Tell,
)

GRAMMARS: dict[int, Construct] = {1: BIFSConfigV1, 2: BIFSv2Config}


def _fields_of(config: BIFSConfig) -> dict[str, Any]:
    if config.is_command_stream:
        stream: dict[str, Any] = {
            "pixelMetric": config.pixel_metric,
            "hasSize": config.pixel_width is not None,
            "pixelWidth": config.pixel_width,
            "pixelHeight": config.pixel_height,
        }
    else:
        ids = config.anim_node_ids
        stream = {
            "randomAccess": config.random_access,
            "masks": [
                {"nodeID": node_id - 1, "moreMasks": index + 1 < len(ids)}
                for index, node_id in enumerate(ids)
            ],
        }
    return {
        "use3DMeshCoding": config.use_3d_mesh_coding,
        "usePredictiveMFField": config.use_predictive_mf_field,
        "nodeIDbits": config.node_id_bits,
        "routeIDbits": config.route_id_bits,
        "protoIDbits": config.proto_id_bits,
        "isCommandStream": config.is_command_stream,
        "stream": stream,
    }


def encode_config(config: BIFSConfig) -> bytes:
    """The BIFSConfig bytes (DecoderSpecificInfo payload) for `config`, zero-padded."""
    _check(config)
    bits = GRAMMARS[config.version].build(_fields_of(config))
    return pack_bits(bits)


def decode_config(data: bytes, version: int = 1) -> BIFSConfig:
    """Parse BIFSConfig bytes; `version` comes from the objectTypeIndication (1 or 2)."""
    if version not in (1, 2):
        raise Mp4fbaError(f"BIFS objectTypeIndication {version} is not a BIFS v1/v2 stream")
    bits = expand_bits(data)
    try:
        parsed = GRAMMARS[version].parse(bits)
    except ConstructError as error:
        raise Mp4fbaError(
            f"the BIFSConfig of {len(data)} bytes ends inside a field "
            f"({error.path or 'BIFSConfig'})",
            bit=8 * len(data),
        ) from None
    check_padding(bits, parsed.bits_used, "BIFSConfig")
    stream = parsed.stream
    command = bool(parsed.isCommandStream)
    return BIFSConfig(
        version=version,
        node_id_bits=parsed.nodeIDbits,
        route_id_bits=parsed.routeIDbits,
        proto_id_bits=parsed.get("protoIDbits") or 0,
        use_3d_mesh_coding=bool(parsed.get("use3DMeshCoding")),
        use_predictive_mf_field=bool(parsed.get("usePredictiveMFField")),
        is_command_stream=command,
        pixel_metric=bool(stream.pixelMetric) if command else False,
        pixel_width=stream.pixelWidth if command else None,
        pixel_height=stream.pixelHeight if command else None,
        random_access=False if command else bool(stream.randomAccess),
        anim_node_ids=() if command else tuple(m.nodeID + 1 for m in stream.masks),
    )
