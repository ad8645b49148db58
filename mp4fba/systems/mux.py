"""The MP4 muxer: FBA, TTSI, BIFS and OD elementary streams into one ISO/IEC 14496-14 file.

One track per stream (handler, sample entry, stream type and OTI by kind: systems/kinds/),
bound to the scene (systems/scene_binding.py: the IOD in 'iods' with ES_ID_Inc, the OD stream's
ES_Descriptors rewritten to ES_ID_Ref + 'mpod' as GPAC does), its boxes built by
systems/track_boxes.py; here the samples are interleaved in chunks by decoding time and
written, moov before mdat.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import box_header, build_box
from mp4fba.systems.mux_track import MuxTrack, check_stream, time_track
from mp4fba.systems.scene_binding import bind_scene
from mp4fba.systems.stream import ElementaryStream, StreamKind
from mp4fba.systems.track_boxes import FILE_TYPE, movie_box, track_box

# The boxes that time, size and place the samples (14496-12 §8.6-8.7): "its sample tables" in
# the FBA track's overhead (docs/decisions.md); 'stsd' and the track's headers are not.
SAMPLE_TABLES = ("stts", "ctts", "stss", "stsc", "stsz", "stz2", "stco", "co64")


@dataclass(frozen=True)
class TrackCost:
    """What one track costs in the file: its samples, its 'trak' box, the bytes of each of its
    sample tables, and for FBA the size of the elementary stream its samples give back (without
    plane start codes)."""

    track_id: int
    kind: StreamKind
    sample_bytes: int
    table_bytes: int  # the whole 'trak' box: headers, sample description and sample tables
    seconds: float
    stream_bytes: int | None = None
    tables: dict[str, int] = field(default_factory=dict)  # bytes of each box of SAMPLE_TABLES

    @property
    def sample_table_bytes(self) -> int:
        """The sample tables' bytes (stts, ctts, stss, stsc, stsz/stz2, stco/co64)."""
        return sum(self.tables.values())

    @property
    def overhead(self) -> float | None:
        """How much more the track's samples plus its sample tables cost than its elementary
        stream (0.05 = 5 %): issue 10's measure of the framing."""
        if not self.stream_bytes:
            return None
        return (self.sample_bytes + self.sample_table_bytes) / self.stream_bytes - 1

    @property
    def trak_overhead(self) -> float | None:
        """The same with the whole 'trak' box (its headers and sample description too)."""
        if not self.stream_bytes:
            return None
        return (self.sample_bytes + self.table_bytes) / self.stream_bytes - 1


@dataclass
class MuxResult:
    """What the muxer did: the track of each input stream and the notes for the user."""

    track_ids: list[int]
    notes: list[str]
    size: int
    costs: list[TrackCost] = field(default_factory=list)

    def overhead_lines(self) -> list[str]:
        """One line per FBA track: its bytes and kbit/s against its elementary stream's, box by
        box."""
        lines = []
        for cost in self.costs:
            if cost.overhead is None or cost.trak_overhead is None or cost.stream_bytes is None:
                continue
            rate = 8 / 1000 / cost.seconds if cost.seconds else 0.0
            total = cost.sample_bytes + cost.sample_table_bytes
            boxes = ", ".join(f"{name} {size}" for name, size in cost.tables.items())
            lines.append(
                f"FBA track {cost.track_id}: {cost.sample_bytes} bytes of samples + "
                f"{cost.sample_table_bytes} bytes of sample tables ({boxes}) = "
                f"{total * rate:.3f} kbit/s, {100 * cost.overhead:+.1f} % over the elementary "
                f"stream ({cost.stream_bytes} bytes, {cost.stream_bytes * rate:.3f} kbit/s); "
                f"with the rest of its 'trak' box ({cost.table_bytes} bytes in all) "
                f"{100 * cost.trak_overhead:+.1f} %"
            )
        return lines


def _chunk(track: MuxTrack, interleave_ms: int) -> None:
    first = 0
    window = max(1, -(-interleave_ms * track.stream.timescale // 1000))
    dts = track.dts
    while first < len(dts):
        end = int(np.searchsorted(dts, dts[first] + window, side="left"))
        end = max(end, first + 1)
        track.chunks.append((first, end - first))
        first = end


def _layout(tracks: list[MuxTrack], interleave_ms: int) -> list[tuple[int, MuxTrack, int]]:
    """Chunks of all tracks in decoding-time order: (start in ms * timescale, track, index)."""
    order = []
    alone = sum(1 for track in tracks if track.samples) <= 1
    for position, track in enumerate(tracks):
        if alone and track.samples:  # nothing to interleave with: one chunk, one 'stco' entry
            track.chunks = [(0, len(track.samples))]
        else:
            _chunk(track, interleave_ms)
        for index, (first, _count) in enumerate(track.chunks):
            start_ms = (track.start + int(track.dts[first])) * 1000 / track.stream.timescale
            order.append((start_ms, position, index))
    order.sort()
    return [(int(start), tracks[position], index) for start, position, index in order]


def timed_tracks(
    streams: list[ElementaryStream], iod: od.InitialObjectDescriptor | None
) -> tuple[list[MuxTrack], od.InitialObjectDescriptor, list[str]]:
    """One checked track per stream, bound to the scene and timed; the root IOD; the notes.
    (Shared with the fragmented writer, systems/fragmenter.py.)"""
    notes: list[str] = []
    tracks = []
    for index, stream in enumerate(streams):
        kind = check_stream(stream, index)
        tracks.append(
            MuxTrack(
                stream,
                kind,
                stream.es_id or 0,
                list(stream.samples),
                references={k: list(v) for k, v in stream.references.items()},
            )
        )
    if len({t.track_id for t in tracks if t.track_id}) != len([t for t in tracks if t.track_id]):
        raise Mp4fbaError("two streams were given the same ES_ID")
    root = bind_scene(tracks, iod, notes)
    for track in tracks:
        time_track(track)
    return tracks, root, notes


def write_mp4(
    streams: list[ElementaryStream],
    handle: IO[bytes],
    *,
    interleave_ms: int = 500,
    iod: od.InitialObjectDescriptor | None = None,
    moov_first: bool = True,
    progress: Callable[[int], object] | None = None,
    compact_sizes: bool = True,
) -> MuxResult:
    """Write the MP4 file holding `streams` to `handle`; returns track IDs and notes.

    `compact_sizes=False` writes 'stsz' even where 'stz2' would be smaller (readers such as
    pymp4 1.4 know only 'stsz')."""
    if interleave_ms < 0:
        raise Mp4fbaError(f"--interleave {interleave_ms}: the chunk duration cannot be negative")
    tracks, root, notes = timed_tracks(streams, iod)
    for track in tracks:
        track.compact_sizes = compact_sizes
    order = _layout(tracks, interleave_ms)
    payload = sum(len(s.data) for t in tracks for s in t.samples)
    ftyp = build_box(FILE_TYPE)
    large_mdat = payload + 8 > 0xFFFFFFFF
    mdat_head = box_header(b"mdat", payload, large=large_mdat)

    def place(base: int) -> None:
        position = base
        for track in tracks:
            track.chunk_offsets = [0] * len(track.chunks)
        for _start, track, index in order:
            first, count = track.chunks[index]
            track.chunk_offsets[index] = position
            position += sum(len(s.data) for s in track.samples[first : first + count])

    large_offsets = False
    if moov_first:
        place(0)
        moov_size = len(build_box(movie_box(tracks, root, False)))
        large_offsets = len(ftyp) + moov_size + len(mdat_head) + payload > 0xFFFFFFFF
        moov_size = len(build_box(movie_box(tracks, root, large_offsets)))
        place(len(ftyp) + moov_size + len(mdat_head))
        moov = build_box(movie_box(tracks, root, large_offsets))
        handle.write(ftyp + moov + mdat_head)
    else:
        large_offsets = len(ftyp) + len(mdat_head) + payload > 0xFFFFFFFF
        place(len(ftyp) + len(mdat_head))
        handle.write(ftyp + mdat_head)
    for _start, track, index in order:
        first, count = track.chunks[index]
        chunk = b"".join(s.data for s in track.samples[first : first + count])
        handle.write(chunk)
        if progress is not None:
            progress(count)
    size = len(ftyp) + len(mdat_head) + payload
    if not moov_first:
        moov = build_box(movie_box(tracks, root, large_offsets))
        handle.write(moov)
    size += len(moov)
    return MuxResult(
        [t.track_id for t in tracks[: len(streams)]],
        notes,
        size,
        [_cost(t, large_offsets) for t in tracks],
    )


def _cost(track: MuxTrack, large_offsets: bool) -> TrackCost:
    trak = track_box(track, 0, large_offsets)
    stbl = trak.find("mdia/minf/stbl")
    tables = {
        box.name: len(build_box(box))
        for box in (stbl.children if stbl is not None else [])
        if box.name in SAMPLE_TABLES
    }
    data = [s.data for s in track.samples]
    scale = track.stream.timescale
    seconds = (int(track.dts[-1]) + track.last_duration) / scale if len(track.dts) else 0.0
    return TrackCost(
        track.track_id,
        track.stream.kind,
        sum(len(d) for d in data),
        len(build_box(trak)),
        seconds,
        track.kind.stream_bytes(data),
        tables,
    )


def mux(
    streams: list[ElementaryStream],
    out_path: str | os.PathLike[str],
    *,
    interleave_ms: int = 500,
    iod: od.InitialObjectDescriptor | None = None,
    moov_first: bool = True,
    progress: Callable[[int], object] | None = None,
    compact_sizes: bool = True,
) -> MuxResult:
    """Mux `streams` into the MP4 file `out_path` (written atomically)."""
    with atomic_output(Path(out_path), "wb") as handle:
        return write_mp4(
            streams,
            handle,
            interleave_ms=interleave_ms,
            iod=iod,
            moov_first=moov_first,
            progress=progress,
            compact_sizes=compact_sizes,
        )


def mux_bytes(streams: Iterable[ElementaryStream], **options: Any) -> tuple[bytes, MuxResult]:
    """Mux into memory: the file's bytes and the result (for tests and small files)."""
    import io

    buffer = io.BytesIO()
    result = write_mp4(list(streams), buffer, **options)
    return buffer.getvalue(), result
