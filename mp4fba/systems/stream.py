"""What the muxer takes and the demuxer gives back: elementary streams of access units, each
stream of one kind (`StreamKind`). How each kind is stored and read is in `systems/kinds/`."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class StreamKind(StrEnum):
    """The kinds of elementary stream mp4fba carries (the value is the name the reports and
    `tracks.json` print)."""

    FBA = "fba"  # 14496-2 face and body animation (visual, objectTypeIndication 0x20)
    TTSI = "tts"  # 14496-3 text-to-speech interface (audio, audioObjectType 12)
    BIFS = "bifs"  # 14496-11 scene description
    OD = "od"  # 14496-1 object descriptor stream
    AAC = "aac"  # the speech as AAC-LC (systems/speech_audio.py), for players without TTSI
    OTHER = "other"  # a track of a kind mp4fba does not read


KIND_NAMES = frozenset(kind.value for kind in StreamKind)


@dataclass
class Sample:
    """One access unit: its bytes, decoding and composition time (ms) and whether it is a RAP."""

    data: bytes
    dts_ms: float  # an int where the time is a whole number of ms
    cts_ms: float | None = None  # None: same as dts_ms
    is_sync: bool = True

    def __post_init__(self) -> None:
        if self.cts_ms is None:
            self.cts_ms = self.dts_ms


@dataclass
class ElementaryStream:
    """An elementary stream to mux: kind, DecoderSpecificInfo bytes and access units."""

    kind: StreamKind
    decoder_specific_info: bytes  # the DecoderSpecificInfo bytes (14496-1 §7.2.6.7)
    samples: list[Sample]
    es_id: int | None = None  # the ES_ID = track_ID; None: from the scene, or the next free one
    object_type: int | None = None  # objectTypeIndication; None: by kind (BIFS: 0x01)
    stream_type: int | None = None  # None: by kind
    timescale: int = 1000  # media timescale; sample times are converted exactly from ms
    last_duration_ms: float | None = None  # duration of the last sample; None: the previous delta
    name: str = ""
    references: dict[str, list[int]] = field(default_factory=dict)  # tref, e.g. {"mpod": [..]}

    def __post_init__(self) -> None:
        if self.kind in KIND_NAMES:  # a kind given by its name ("fba") becomes the kind itself
            self.kind = StreamKind(self.kind)


def ms_of_ticks(ticks: int, timescale: int) -> int | float:
    """Media ticks as the muxer's milliseconds: an int when whole."""
    whole, rest = divmod(ticks * 1000, timescale)
    return whole if not rest else ticks * 1000 / timescale


def track_samples(mp4: Any, track: Any) -> list[Sample]:
    """The access units of a demuxed `track` of `mp4` (systems.demux): bytes, DTS and CTS in
    ms, sync flag."""
    layout = track.layout
    out = []
    for offset, size, dts, cts, sync in zip(
        layout.offsets.tolist(),
        layout.sizes.tolist(),
        layout.dts.tolist(),
        layout.cts.tolist(),
        layout.sync.tolist(),
    ):
        out.append(
            Sample(
                bytes(mp4.data[offset : offset + size]),
                ms_of_ticks(track.start + dts, track.timescale),
                ms_of_ticks(track.start + cts, track.timescale),
                bool(sync),
            )
        )
    return out
