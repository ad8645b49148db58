"""The registry of stream kinds: each kind of elementary stream is one module of this package,
registered here once; the muxer, demuxer, checker, reporter, extractor, compositor and plotter
ask here instead of knowing the kinds themselves.

Order matters where two kinds share a streamType (TTSI before AAC): the first that claims a
track's DecoderSpecificInfo names its kind.
"""

from __future__ import annotations

from typing import Any

from mp4fba.systems.kinds.aac import AAC
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.kinds.bifs import BIFS
from mp4fba.systems.kinds.fba import FBA
from mp4fba.systems.kinds.od import OD
from mp4fba.systems.kinds.ttsi import TTSI
from mp4fba.systems.stream import StreamKind

REGISTERED: tuple[Kind, ...] = (FBA, TTSI, BIFS, OD, AAC)
_BY_KIND: dict[str, Kind] = {spec.kind: spec for spec in REGISTERED}

__all__ = [
    "AAC",
    "BIFS",
    "FBA",
    "OD",
    "REGISTERED",
    "TTSI",
    "Kind",
    "StreamKind",
    "find",
    "kind_of_es_descriptor",
    "of_config",
    "spec",
]


def find(kind: str) -> Kind | None:
    """The registered kind named `kind` (a `StreamKind` or its value), None when not one."""
    return _BY_KIND.get(kind)


def spec(kind: str) -> Kind:
    """The registered kind named `kind`; KeyError when it is not registered."""
    return _BY_KIND[kind]


def kind_of_es_descriptor(esd: Any) -> StreamKind:
    """The kind of a track from its ES_Descriptor: by streamType, then by which kind claims the
    DecoderSpecificInfo (OTHER when none does, or the descriptor says nothing)."""
    if esd is None or esd.decConfigDescr is None:
        return StreamKind.OTHER
    stream_type = esd.decConfigDescr.streamType
    dsi = esd.decConfigDescr.decSpecificInfo
    data = dsi.data if dsi is not None else b""
    for candidate in REGISTERED:
        if candidate.stream_type == stream_type and candidate.claims(data):
            return candidate.kind
    return StreamKind.OTHER


def of_config(stream_type: int, object_type: int) -> Kind | None:
    """The first registered kind stored with this streamType and objectTypeIndication."""
    return next(
        (k for k in REGISTERED if (k.stream_type, k.object_type) == (stream_type, object_type)),
        None,
    )
