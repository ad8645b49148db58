"""A stream on its way into the MP4 file: the track the muxer makes of it (kind, track ID,
samples, their times in media ticks, chunks), checked and timed. Shared by the muxer
(`systems/mux.py`), the scene binding (`systems/scene_binding.py`), the box builders
(`systems/track_boxes.py`) and the fragmented writer (`systems/fragmenter.py`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems.kinds import REGISTERED, Kind, find
from mp4fba.systems.stream import ElementaryStream, Sample

MAX_SAMPLE_BYTES = 1 << 30  # an access unit larger than 1 GiB is refused


@dataclass
class MuxTrack:
    """One stream as a track of the file being written."""

    stream: ElementaryStream
    kind: Kind
    track_id: int
    samples: list[Sample]
    scene_esd: od.ES_Descriptor | None = None
    references: dict[str, list[int]] = field(default_factory=dict)
    dts: np.ndarray[Any, Any] = field(default_factory=lambda: np.zeros(0, np.int64))
    cts: np.ndarray[Any, Any] = field(default_factory=lambda: np.zeros(0, np.int64))
    start: int = 0  # decoding time of the first sample, media ticks (an empty edit in MP4)
    last_duration: int = 0
    chunks: list[tuple[int, int]] = field(default_factory=list)  # (first sample, count)
    chunk_offsets: list[int] = field(default_factory=list)
    compact_sizes: bool = True  # 'stz2' where the sizes fit 8 or 16 bits


def ticks_of_ms(ms: float, timescale: int, what: str) -> int:
    """`ms` milliseconds as whole ticks of `timescale`; refused when not whole."""
    if isinstance(ms, int):
        ticks, rest = divmod(ms * timescale, 1000)
    else:
        exact = ms * timescale / 1000
        ticks, rest = round(exact), abs(exact - round(exact)) > 1e-6
    if rest:
        raise Mp4fbaError(f"{what}: {ms} ms is not a whole number of ticks at {timescale}/s")
    return int(ticks)


def check_stream(stream: ElementaryStream, index: int) -> Kind:
    """The registered kind of stream `index`, after checking its timescale, sizes and times."""
    kind = find(stream.kind)
    if kind is None:
        raise Mp4fbaError(
            f"stream {index + 1}: kind {stream.kind!r} is not one of "
            f"{', '.join(k.kind for k in REGISTERED)}"
        )
    if not 1 <= stream.timescale <= 0xFFFFFFFF:
        raise Mp4fbaError(f"stream {index + 1}: timescale {stream.timescale} is out of range")
    previous = None
    for number, sample in enumerate(stream.samples, 1):
        if len(sample.data) > MAX_SAMPLE_BYTES:
            raise Mp4fbaError(
                f"stream {index + 1}, access unit {number}: {len(sample.data)} "
                "bytes is more than an access unit may have here"
            )
        if sample.dts_ms < 0 or (previous is not None and sample.dts_ms < previous):
            raise Mp4fbaError(
                f"stream {index + 1}, access unit {number}: decoding time "
                f"{sample.dts_ms} ms is negative or before the previous one"
            )
        previous = sample.dts_ms
    return kind


def time_track(track: MuxTrack) -> None:
    """The track's decoding and composition times in media ticks from its first sample, the
    first sample's time (an empty edit) and the last sample's duration."""
    stream, scale = track.stream, track.stream.timescale
    dts = np.array(
        [ticks_of_ms(s.dts_ms, scale, "a decoding time") for s in track.samples], np.int64
    )
    cts = np.array(
        [
            ticks_of_ms(s.cts_ms, scale, "a composition time")  # type: ignore[arg-type]
            for s in track.samples
        ],
        np.int64,
    )
    track.start = int(dts[0]) if len(dts) else 0
    track.dts, track.cts = dts - track.start, cts - track.start
    if stream.last_duration_ms is not None:
        track.last_duration = ticks_of_ms(stream.last_duration_ms, scale, "the last duration")
    elif len(dts) > 1:
        track.last_duration = int(dts[-1] - dts[-2])
