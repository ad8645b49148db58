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
    Adapter,
    BitsInteger,
    Construct,
    ConstructError,
    Flag,
    If,
    Rebuild,
    RepeatUntil,
    Struct,
    Tell,
    this,
)

from mp4fba.bitgrammar import check_padding, expand_bits, fields_of, pack_bits, record_of
from mp4fba.errors import Mp4fbaError


@dataclass(frozen=True)
class BIFSConfig:
    """A BIFSConfig (version 1) or BIFSv2Config (version 2), its fields under the syntax's names.

    `version` is not coded: the stream's objectTypeIndication gives it. A command stream has
    pixelMetric and the optional pixelWidth/pixelHeight (hasSize is whether they are given); an
    animation stream randomAccess and the IDs of its animated nodes (`animNodeIDs`, the nodeID
    of each ElementaryMask plus 1, as every node ID in BIFS).
    """

    version: int = 1
    use3DMeshCoding: bool = False
    usePredictiveMFField: bool = False
    nodeIDbits: int = 1
    routeIDbits: int = 0
    protoIDbits: int = 0
    isCommandStream: bool = True
    pixelMetric: bool = False
    pixelWidth: int | None = None
    pixelHeight: int | None = None
    randomAccess: bool = False
    animNodeIDs: tuple[int, ...] = field(default_factory=tuple)

    @property
    def object_type_indication(self) -> int:
        """OTI of the stream: 0x01 for BIFS v1, 0x02 for BIFS v2."""
        return self.version


def _check(config: BIFSConfig) -> None:
    if config.version not in (1, 2):
        raise Mp4fbaError(f"BIFSConfig version {config.version} does not exist (only 1 and 2)")
    for name in ("nodeIDbits", "routeIDbits", "protoIDbits"):
        value = getattr(config, name)
        if not 0 <= value <= 31:
            raise Mp4fbaError(f"BIFSConfig {name} is {value}, but the field has 5 bits (0..31)")
    if config.version == 1 and (
        config.protoIDbits or config.use3DMeshCoding or config.usePredictiveMFField
    ):
        raise Mp4fbaError(
            "protoIDbits, use3DMeshCoding and usePredictiveMFField need a "
            "BIFSv2Config; a version 1 BIFSConfig has no room for them"
        )
    if (config.pixelWidth is None) != (config.pixelHeight is None):
        raise Mp4fbaError("BIFSConfig needs both pixelWidth and pixelHeight, or neither")
    for size in (config.pixelWidth, config.pixelHeight):
        if size is not None and not 0 <= size <= 0xFFFF:
            raise Mp4fbaError(f"BIFSConfig pixel size {size} does not fit in 16 bits")
    if not config.isCommandStream:
        if not config.animNodeIDs:
            raise Mp4fbaError("a BIFS-Anim BIFSConfig needs at least one animated node")
        for node_id in config.animNodeIDs:
            if not 1 <= node_id <= 1 << config.nodeIDbits:
                raise Mp4fbaError(
                    f"animated node ID {node_id} does not fit nodeIDbits {config.nodeIDbits}"
                )


# The grammars run over the bit-expanded config (one byte per bit, as numpy.unpackbits gives).
ElementaryMask = Struct(
    "nodeID" / BitsInteger(this._.nodeIDbits),  # nodeID - 1, as every node ID in BIFS
    "moreMasks" / Flag,
)


class _AnimatedNodes(Adapter):  # type: ignore[misc]
    """The ElementaryMasks of an AnimationMask as the node IDs they animate."""

    def _decode(self, obj: list[Any], context: Any, path: str) -> tuple[int, ...]:
        return tuple(mask.nodeID + 1 for mask in obj)

    def _encode(self, obj: tuple[int, ...], context: Any, path: str) -> list[dict[str, Any]]:
        return [
            {"nodeID": node_id - 1, "moreMasks": index + 1 < len(obj)}
            for index, node_id in enumerate(obj)
        ]


def _command(subcon: Construct) -> Construct:
    return If(this.isCommandStream, subcon)


def _animation(subcon: Construct) -> Construct:
    return If(lambda ctx: not ctx.isCommandStream, subcon)


# after isCommandStream: CommandStream (pixelMetric, hasSize, size) or AnimationMask
_STREAM_PART = (
    "pixelMetric" / _command(Flag),
    "hasSize" / _command(Rebuild(Flag, lambda ctx: ctx.pixelWidth is not None)),
    "pixelWidth" / If(lambda ctx: ctx.isCommandStream and ctx.hasSize, BitsInteger(16)),
    "pixelHeight" / If(lambda ctx: ctx.isCommandStream and ctx.hasSize, BitsInteger(16)),
    "randomAccess" / _animation(Flag),
    "animNodeIDs"
    / _animation(
        _AnimatedNodes(RepeatUntil(lambda mask, masks, ctx: not mask["moreMasks"], ElementaryMask))
    ),
    "bits_used" / Tell,
)

BIFSConfigV1 = Struct(
    "nodeIDbits" / BitsInteger(5),
    "routeIDbits" / BitsInteger(5),
    "isCommandStream" / Flag,
    *_STREAM_PART,
)

BIFSv2Config = Struct(
    "use3DMeshCoding" / Flag,
    "usePredictiveMFField" / Flag,
    "nodeIDbits" / BitsInteger(5),
    "routeIDbits" / BitsInteger(5),
    "protoIDbits" / BitsInteger(5),
    "isCommandStream" / Flag,
    *_STREAM_PART,
)

GRAMMARS: dict[int, Construct] = {1: BIFSConfigV1, 2: BIFSv2Config}


def encode_config(config: BIFSConfig) -> bytes:
    """The BIFSConfig bytes (DecoderSpecificInfo payload) for `config`, zero-padded."""
    _check(config)
    bits = GRAMMARS[config.version].build(fields_of(config))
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
    return record_of(BIFSConfig, parsed, version=version)
