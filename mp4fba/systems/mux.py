"""The MP4 muxer: FBA, TTSI, BIFS and OD elementary streams into one ISO/IEC 14496-14 file.

One track per stream (handler, sample entry, stream type and OTI by kind: systems/kinds/),
the IOD in 'iods' with ES_ID_Inc, the OD stream's ES_Descriptors rewritten to ES_ID_Ref +
'mpod' as GPAC does, samples interleaved in chunks by decoding time, moov before mdat.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box, box_header, build_box, make
from mp4fba.systems.kinds import OD, REGISTERED, Kind, find
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind
from mp4fba.systems.tables import build_sample_table_boxes

MOVIE_TIMESCALE = 1000
MAX_SAMPLE_BYTES = 1 << 30  # an access unit larger than 1 GiB is refused


@dataclass(frozen=True)
class TrackCost:
    """What one track costs in the file: its samples, its 'trak' box, and for FBA the size of
    the elementary stream its samples give back (without plane start codes)."""

    track_id: int
    kind: StreamKind
    sample_bytes: int
    table_bytes: int  # the whole 'trak' box: headers, sample description and sample tables
    seconds: float
    stream_bytes: int | None = None

    @property
    def overhead(self) -> float | None:
        """How much more the track costs than its elementary stream (0.05 = 5 %)."""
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
        """One line per FBA track: its bytes and kbit/s against its elementary stream's."""
        lines = []
        for cost in self.costs:
            if cost.overhead is None or cost.stream_bytes is None:
                continue
            rate = 8 / 1000 / cost.seconds if cost.seconds else 0.0
            total = cost.sample_bytes + cost.table_bytes
            lines.append(
                f"FBA track {cost.track_id}: {cost.sample_bytes} bytes of samples + "
                f"{cost.table_bytes} bytes of 'trak' (sample tables and headers) = "
                f"{total * rate:.3f} kbit/s, {100 * cost.overhead:+.1f} % over the elementary "
                f"stream ({cost.stream_bytes} bytes, {cost.stream_bytes * rate:.3f} kbit/s)")
        return lines


@dataclass
class _Track:
    stream: ElementaryStream
    kind: Kind
    track_id: int
    samples: list[Sample]
    scene_esd: od.ESDescriptor | None = None
    references: dict[str, list[int]] = field(default_factory=dict)
    dts: np.ndarray[Any, Any] = field(default_factory=lambda: np.zeros(0, np.int64))
    cts: np.ndarray[Any, Any] = field(default_factory=lambda: np.zeros(0, np.int64))
    start: int = 0  # decoding time of the first sample, media ticks (an empty edit in MP4)
    last_duration: int = 0
    chunks: list[tuple[int, int]] = field(default_factory=list)  # (first sample, count)
    chunk_offsets: list[int] = field(default_factory=list)
    compact_sizes: bool = True  # 'stz2' where the sizes fit 8 or 16 bits


def _ticks(ms: float, timescale: int, what: str) -> int:
    if isinstance(ms, int):
        ticks, rest = divmod(ms * timescale, 1000)
    else:
        exact = ms * timescale / 1000
        ticks, rest = round(exact), abs(exact - round(exact)) > 1e-6
    if rest:
        raise Mp4fbaError(f"{what}: {ms} ms is not a whole number of ticks at {timescale}/s")
    return int(ticks)


def _check_stream(stream: ElementaryStream, index: int) -> Kind:
    kind = find(stream.kind)
    if kind is None:
        raise Mp4fbaError(f"stream {index + 1}: kind {stream.kind!r} is not one of "
                          f"{', '.join(k.kind for k in REGISTERED)}")
    if not 1 <= stream.timescale <= 0xFFFFFFFF:
        raise Mp4fbaError(f"stream {index + 1}: timescale {stream.timescale} is out of range")
    previous = None
    for number, sample in enumerate(stream.samples, 1):
        if len(sample.data) > MAX_SAMPLE_BYTES:
            raise Mp4fbaError(f"stream {index + 1}, access unit {number}: {len(sample.data)} "
                              "bytes is more than an access unit may have here")
        if sample.dts_ms < 0 or (previous is not None and sample.dts_ms < previous):
            raise Mp4fbaError(f"stream {index + 1}, access unit {number}: decoding time "
                              f"{sample.dts_ms} ms is negative or before the previous one")
        previous = sample.dts_ms
    return kind


# --- binding streams to the scene's descriptors ---------------------------------------------------

def _od_commands(stream: ElementaryStream) -> list[list[od.ODCommand]]:
    commands = []
    for number, sample in enumerate(stream.samples, 1):
        try:
            commands.append(od.parse_od_commands(sample.data))
        except Mp4fbaError as error:
            raise error.located(path=f"OD access unit {number}") from None
    return commands


def _declared_esds(commands: list[list[od.ODCommand]]) -> list[od.ESDescriptor]:
    found: list[od.ESDescriptor] = []
    for au in commands:
        for command in au:
            items: list[Any] = []
            if isinstance(command, od.ObjectDescriptorUpdate):
                for item in command.object_descriptors:
                    items += getattr(item, "es_descriptors", [])
            elif isinstance(command, od.ESDescriptorUpdate):
                items = command.es_descriptors
            found += [item for item in items if isinstance(item, od.ESDescriptor)]
    return found


def _stream_type_of(esd: od.ESDescriptor) -> int | None:
    return esd.decoder_config.stream_type if esd.decoder_config is not None else None


def _assign_track_ids(tracks: list[_Track], iod: od.InitialObjectDescriptor | None,
                      declared: list[od.ESDescriptor], notes: list[str]) -> None:
    taken = {t.track_id for t in tracks if t.track_id}
    claimed: set[int] = set()
    sources: list[od.ESDescriptor] = list(iod.es_descriptors) if iod else []
    for track in tracks:
        if track.track_id:
            continue
        pool = sources if track.kind.in_scene_description else declared + sources
        for esd in pool:
            if _stream_type_of(esd) == track.kind.stream_type and esd.es_id not in claimed \
                    and esd.es_id not in taken and esd.es_id:
                track.track_id = esd.es_id
                track.scene_esd = esd
                claimed.add(esd.es_id)
                taken.add(esd.es_id)
                if track.kind.scene_media:
                    dropped = " (its URL dropped: the stream is now inside the file)" \
                        if esd.url is not None else ""
                    notes.append(f"{track.kind.label} stream bound to ES_ID {esd.es_id} declared "
                                 f"by the scene{dropped}")
                break
    next_id = 1
    for track in tracks:
        if not track.track_id:
            while next_id in taken:
                next_id += 1
            track.track_id = next_id
            taken.add(next_id)
    for track in tracks:
        if not 1 <= track.track_id <= 0xFFFF:
            raise Mp4fbaError(f"ES_ID {track.track_id} is not a 16-bit ES_ID of 1 or more")


def _to_mp4_od(item: Any, mpod: list[int], tracks_by_id: dict[int, _Track],
               notes: list[str]) -> Any:
    """An OD (or IOD) with ES_Descriptors -> the MP4 form with ES_ID_Refs into `mpod`."""
    if not isinstance(item, (od.ObjectDescriptor, od.InitialObjectDescriptor)):
        return item
    result = copy.copy(item)
    result.es_id_refs = list(item.es_id_refs)
    for esd in item.es_descriptors:
        if esd.es_id not in tracks_by_id:
            notes.append(f"OD {item.object_descriptor_id}: ES_ID {esd.es_id} has no track in "
                         "the file; its ES_Descriptor is dropped (as GPAC does)")
            continue
        if esd.es_id not in mpod:
            mpod.append(esd.es_id)
        result.es_id_refs.append(od.ESIDRefDescriptor(mpod.index(esd.es_id) + 1))
    result.es_descriptors = []
    if item.es_descriptors or item.tag in (od.OBJECT_DESCRIPTOR_TAG,
                                           od.INITIAL_OBJECT_DESCRIPTOR_TAG):
        result.tag = od.MP4_OD_TAG if isinstance(item, od.ObjectDescriptor) else od.MP4_IOD_TAG
    return result


def _rewrite_commands(au: list[od.ODCommand], mpod: list[int], tracks_by_id: dict[int, _Track],
                      notes: list[str]) -> list[od.ODCommand]:
    out: list[od.ODCommand] = []
    for command in au:
        if isinstance(command, od.ObjectDescriptorUpdate):
            command = od.ObjectDescriptorUpdate(
                [_to_mp4_od(i, mpod, tracks_by_id, notes) for i in command.object_descriptors],
                size_field_bytes=command.size_field_bytes)
        elif isinstance(command, od.ESDescriptorUpdate):
            refs: list[od.Descriptor] = []
            for item in command.es_descriptors:
                if isinstance(item, od.ESDescriptor):
                    if item.es_id not in tracks_by_id:
                        notes.append(f"ES_DescriptorUpdate of OD {command.object_descriptor_id}: "
                                     f"ES_ID {item.es_id} has no track; dropped")
                        continue
                    if item.es_id not in mpod:
                        mpod.append(item.es_id)
                    refs.append(od.ESIDRefDescriptor(mpod.index(item.es_id) + 1))
                else:
                    refs.append(item)
            command = od.ESDescriptorUpdate(command.object_descriptor_id, refs, command.reserved)
        out.append(command)
    return out


def _bind_scene(tracks: list[_Track], iod: od.InitialObjectDescriptor | None,
                notes: list[str]) -> od.InitialObjectDescriptor:
    od_tracks = [t for t in tracks if t.kind is OD]
    commands = [_od_commands(t.stream) for t in od_tracks]
    declared = [esd for c in commands for esd in _declared_esds(c)]
    _assign_track_ids(tracks, iod, declared, notes)
    tracks_by_id = {t.track_id: t for t in tracks}
    bound = {t.scene_esd.es_id for t in tracks if t.scene_esd is not None}
    has_scene = any(t.kind.in_scene_description for t in tracks)

    for track, track_commands in zip(od_tracks, commands):
        mpod = track.references.setdefault("mpod", [])
        for number, (sample, au) in enumerate(zip(track.samples, track_commands)):
            if not _declared_esds([au]):
                continue  # nothing to rewrite: the bytes stay exactly as given
            rewritten = _rewrite_commands(au, mpod, tracks_by_id, notes)
            track.samples[number] = Sample(od.build_od_commands(rewritten), sample.dts_ms,
                                           sample.cts_ms, sample.is_sync)
        if not mpod:
            del track.references["mpod"]

    media = [t for t in tracks if t.kind.scene_media]
    referenced = {i for t in od_tracks for i in t.references.get("mpod", [])}
    unbound = [t for t in media if t.track_id not in bound | referenced and t.scene_esd is None]
    if has_scene and unbound:
        _add_object_descriptors(tracks, od_tracks, commands, unbound, notes)
    return _root_descriptor(tracks, iod, has_scene, notes)


def _add_object_descriptors(tracks: list[_Track], od_tracks: list[_Track],
                            commands: list[list[list[od.ODCommand]]], unbound: list[_Track],
                            notes: list[str]) -> None:
    used = {getattr(item, "object_descriptor_id", 0) for c in commands for au in c
            for command in au if isinstance(command, od.ObjectDescriptorUpdate)
            for item in command.object_descriptors}
    if not od_tracks:
        stream = ElementaryStream(StreamKind.OD, b"", [], name="OD stream added by mp4fba mux")
        track = _Track(stream, OD, 0, [])
        taken = {t.track_id for t in tracks}
        track.track_id = next(i for i in range(1, 0x10000) if i not in taken)
        tracks.append(track)
        od_tracks = [track]
        notes.append(f"the scene has no OD stream: added one as track {track.track_id}")
    target = od_tracks[0]
    mpod = target.references.setdefault("mpod", [])
    added: list[od.Descriptor] = []
    next_od = 2  # OD 1 is the IOD by convention
    for track in unbound:
        while next_od in used:
            next_od += 1
        used.add(next_od)
        mpod.append(track.track_id)
        added.append(od.ObjectDescriptor(next_od, es_id_refs=[od.ESIDRefDescriptor(len(mpod))],
                                         tag=od.MP4_OD_TAG))
        notes.append(f"the scene declares no {track.kind.label} ES: added OD {next_od} for "
                     f"track {track.track_id} (ES_ID {track.track_id})")
    update = od.build_od_commands([od.ObjectDescriptorUpdate(added)])
    if target.samples and target.samples[0].dts_ms == 0:
        first = target.samples[0]
        target.samples[0] = Sample(first.data + update, 0, first.cts_ms, first.is_sync)
    else:
        target.samples.insert(0, Sample(update, 0, 0, True))


def _root_descriptor(tracks: list[_Track], iod: od.InitialObjectDescriptor | None,
                     has_scene: bool, notes: list[str]) -> od.InitialObjectDescriptor:
    if iod is None:
        # every profile-level indication 0xFF ("no capability required", 14496-1 §7.2.6.4)
        # but those the kinds present set
        root = od.InitialObjectDescriptor(object_descriptor_id=1)
        for kind in REGISTERED:
            if any(t.kind is kind for t in tracks):
                for name, level in kind.profile_levels.items():
                    setattr(root, name, level)
        listed = [t for t in tracks if t.kind.in_scene_description] if has_scene else tracks
        if not has_scene:
            notes.append("no scene: the IOD lists the tracks directly")
    else:
        root = copy.copy(iod)
        ids = {esd.es_id for esd in iod.es_descriptors}
        listed = [t for t in tracks if t.track_id in ids]
        for esd in iod.es_descriptors:
            if esd.es_id not in {t.track_id for t in tracks}:
                notes.append(f"IOD: ES_ID {esd.es_id} has no track in the file; dropped")
        root.es_descriptors = []
    root.tag = od.MP4_IOD_TAG
    root.es_id_incs = list(root.es_id_incs) + [od.ESIDIncDescriptor(t.track_id) for t in listed]
    return root


# --- building the boxes ---------------------------------------------------------------------------

def _timing(track: _Track) -> None:
    stream, scale = track.stream, track.stream.timescale
    dts = np.array([_ticks(s.dts_ms, scale, "a decoding time") for s in track.samples], np.int64)
    cts = np.array([_ticks(s.cts_ms, scale, "a composition time")  # type: ignore[arg-type]
                    for s in track.samples], np.int64)
    track.start = int(dts[0]) if len(dts) else 0
    track.dts, track.cts = dts - track.start, cts - track.start
    if stream.last_duration_ms is not None:
        track.last_duration = _ticks(stream.last_duration_ms, scale, "the last duration")
    elif len(dts) > 1:
        track.last_duration = int(dts[-1] - dts[-2])


def _chunk(track: _Track, interleave_ms: int) -> None:
    first = 0
    window = max(1, -(-interleave_ms * track.stream.timescale // 1000))
    dts = track.dts
    while first < len(dts):
        end = int(np.searchsorted(dts, dts[first] + window, side="left"))
        end = max(end, first + 1)
        track.chunks.append((first, end - first))
        first = end


def _bitrates(track: _Track) -> tuple[int, int, int]:
    sizes = np.array([len(s.data) for s in track.samples], np.int64)
    if not len(sizes):
        return 0, 0, 0
    scale = track.stream.timescale
    duration = int(track.dts[-1]) + track.last_duration
    avg = int(sizes.sum() * 8 * scale // duration) if duration else 0
    second = track.dts // scale
    peak = int(np.bincount(second, weights=sizes).max() * 8)
    return int(sizes.max()), max(peak, avg), avg


def _esds(track: _Track) -> Box:
    buffer_size, max_bitrate, avg_bitrate = _bitrates(track)
    stream = track.stream
    config = od.DecoderConfigDescriptor(
        object_type_indication=stream.object_type if stream.object_type is not None
        else track.kind.object_type,
        stream_type=stream.stream_type if stream.stream_type is not None
        else track.kind.stream_type,
        buffer_size_db=min(buffer_size, 0xFFFFFF), max_bitrate=min(max_bitrate, 0xFFFFFFFF),
        avg_bitrate=min(avg_bitrate, 0xFFFFFFFF),
        decoder_specific_info=od.DecoderSpecificInfo(stream.decoder_specific_info)
        if stream.decoder_specific_info else None)
    scene = track.scene_esd
    # GPAC writes ES_ID 0 and no OCR_ES_ID in esds: the track ID names the stream (§4.7).
    esd = od.ESDescriptor(es_id=0, stream_priority=scene.stream_priority if scene else 0,
                          decoder_config=config, sl_config=od.SLConfigDescriptor(predefined=2),
                          extra=list(scene.extra) if scene else [])
    return make("esds", {"ES": esd})


def _sample_entry(track: _Track) -> Box:
    return make(track.kind.sample_entry, track.kind.sample_entry_fields(track.stream),
                [_esds(track)])


def _presentation_size(track: _Track) -> dict[str, int]:
    """tkhd width and height (16.16) of a visual track: the sample entry's size."""
    size = track.kind.picture_size()
    if size is None:
        return {}
    width, height = size
    return {"width": width << 16, "height": height << 16}


def _media_header(track: _Track) -> Box:
    header = track.kind.media_header
    return make(header, {"flags": 1} if header == "vmhd" else {})


def _movie_duration(track: _Track) -> int:
    """The track's duration in movie ticks, empty edit included, rounded up; 'mvhd' takes the
    longest, so the two always agree (14496-12 §8.2.2, §8.3.2)."""
    media = int(track.dts[-1]) + track.last_duration if len(track.dts) else 0
    return -(-(track.start + media) * MOVIE_TIMESCALE // track.stream.timescale)


def _track_box(track: _Track, movie_duration: int, large_offsets: bool) -> Box:
    stream, scale = track.stream, track.stream.timescale
    media_duration = int(track.dts[-1]) + track.last_duration if len(track.dts) else 0
    stbl = make("stbl", children=[make("stsd", {"entry_count": 1}, [_sample_entry(track)])])
    sizes = np.array([len(s.data) for s in track.samples], np.int64)
    sync = np.array([s.is_sync for s in track.samples], bool)
    stbl.children += build_sample_table_boxes(
        track.dts, track.cts, sizes, sync, track.last_duration,
        np.array([c[0] for c in track.chunks], np.int64),
        np.array(track.chunk_offsets, np.uint64), large_offsets=large_offsets,
        compact_sizes=track.compact_sizes)
    label = stream.name or f"mp4fba {track.kind.label}"
    mdia = make("mdia", children=[
        make("mdhd", {"version": 1 if media_duration > 0xFFFFFFFF else 0, "timescale": scale,
                      "duration": media_duration}),
        make("hdlr", {"handler_type": track.kind.handler,
                      "name": label.encode("utf-8") + b"\0"}),
        make("minf", children=[
            _media_header(track),
            make("dinf", children=[make("dref", {"entry_count": 1},
                                        [make("url ", {"flags": 1})])]),
            stbl]),
    ])
    start_movie = track.start * MOVIE_TIMESCALE // scale
    track_duration = _movie_duration(track)
    children = [make("tkhd", {
        "version": 1 if track_duration > 0xFFFFFFFF else 0, "flags": 0x3,
        "track_ID": track.track_id, "duration": track_duration,
        "volume": 0x0100 if track.kind.handler == "soun" else 0,
        **_presentation_size(track)})]
    if track.start:
        if start_movie * scale != track.start * MOVIE_TIMESCALE:
            raise Mp4fbaError(f"track {track.track_id}: its first decoding time is not a whole "
                              "number of milliseconds")
        entries = np.zeros(2, [("segment_duration", ">u4"), ("media_time", ">i4"),
                               ("media_rate_integer", ">i2"), ("media_rate_fraction", ">i2")])
        entries[0] = (start_movie, -1, 1, 0)  # an empty edit: the track starts later
        entries[1] = (track_duration - start_movie, 0, 1, 0)
        children.append(make("edts", children=[make("elst", {"entry_count": 2,
                                                             "entries": entries})]))
    references = {**track.stream.references, **track.references}
    if references:
        children.append(make("tref", children=[
            make(kind, {"track_IDs": ids}) for kind, ids in references.items()]))
    children.append(mdia)
    return make("trak", children=children)


def _movie_box(tracks: list[_Track], root: od.InitialObjectDescriptor,
               large_offsets: bool) -> Box:
    duration = max((_movie_duration(t) for t in tracks), default=0)
    return make("moov", children=[
        make("mvhd", {"version": 1 if duration > 0xFFFFFFFF else 0, "timescale": MOVIE_TIMESCALE,
                      "duration": duration,
                      "next_track_ID": max(t.track_id for t in tracks) + 1 if tracks else 1}),
        make("iods", {"OD": root}),
        *[_track_box(t, duration, large_offsets) for t in tracks],
    ])


FILE_TYPE = make("ftyp", {"major_brand": "isom", "minor_version": 1,
                          "compatible_brands": ["isom", "mp41"]})


def _layout(tracks: list[_Track], interleave_ms: int) -> list[tuple[int, _Track, int]]:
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


def timed_tracks(streams: list[ElementaryStream], iod: od.InitialObjectDescriptor | None
                 ) -> tuple[list[_Track], od.InitialObjectDescriptor, list[str]]:
    """One checked track per stream, bound to the scene and timed; the root IOD; the notes.
    (Shared with the fragmented writer, systems/fragmenter.py.)"""
    notes: list[str] = []
    tracks = []
    for index, stream in enumerate(streams):
        kind = _check_stream(stream, index)
        tracks.append(_Track(stream, kind, stream.es_id or 0, list(stream.samples),
                             references={k: list(v) for k, v in stream.references.items()}))
    if len({t.track_id for t in tracks if t.track_id}) != len([t for t in tracks if t.track_id]):
        raise Mp4fbaError("two streams were given the same ES_ID")
    root = _bind_scene(tracks, iod, notes)
    for track in tracks:
        _timing(track)
    return tracks, root, notes


def write_mp4(streams: list[ElementaryStream], handle: IO[bytes], *, interleave_ms: int = 500,
              iod: od.InitialObjectDescriptor | None = None, moov_first: bool = True,
              progress: Callable[[int], object] | None = None,
              compact_sizes: bool = True) -> MuxResult:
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
            position += sum(len(s.data) for s in track.samples[first:first + count])

    large_offsets = False
    if moov_first:
        place(0)
        moov_size = len(build_box(_movie_box(tracks, root, False)))
        large_offsets = len(ftyp) + moov_size + len(mdat_head) + payload > 0xFFFFFFFF
        moov_size = len(build_box(_movie_box(tracks, root, large_offsets)))
        place(len(ftyp) + moov_size + len(mdat_head))
        moov = build_box(_movie_box(tracks, root, large_offsets))
        handle.write(ftyp + moov + mdat_head)
    else:
        large_offsets = len(ftyp) + len(mdat_head) + payload > 0xFFFFFFFF
        place(len(ftyp) + len(mdat_head))
        handle.write(ftyp + mdat_head)
    for _start, track, index in order:
        first, count = track.chunks[index]
        chunk = b"".join(s.data for s in track.samples[first:first + count])
        handle.write(chunk)
        if progress is not None:
            progress(count)
    size = len(ftyp) + len(mdat_head) + payload
    if not moov_first:
        moov = build_box(_movie_box(tracks, root, large_offsets))
        handle.write(moov)
    size += len(moov)
    return MuxResult([t.track_id for t in tracks[:len(streams)]], notes, size,
                     [_cost(t, large_offsets) for t in tracks])


def _cost(track: _Track, large_offsets: bool) -> TrackCost:
    table = len(build_box(_track_box(track, 0, large_offsets)))
    data = [s.data for s in track.samples]
    scale = track.stream.timescale
    seconds = (int(track.dts[-1]) + track.last_duration) / scale if len(track.dts) else 0.0
    return TrackCost(track.track_id, track.stream.kind, sum(len(d) for d in data), table,
                     seconds, track.kind.stream_bytes(data))


def mux(streams: list[ElementaryStream], out_path: str | os.PathLike[str], *,
        interleave_ms: int = 500, iod: od.InitialObjectDescriptor | None = None,
        moov_first: bool = True, progress: Callable[[int], object] | None = None,
        compact_sizes: bool = True) -> MuxResult:
    """Mux `streams` into the MP4 file `out_path` (written atomically)."""
    with atomic_output(Path(out_path), "wb") as handle:
        return write_mp4(streams, handle, interleave_ms=interleave_ms, iod=iod,
                         moov_first=moov_first, progress=progress, compact_sizes=compact_sizes)


def mux_bytes(streams: Iterable[ElementaryStream], **options: Any) -> tuple[bytes, MuxResult]:
    """Mux into memory: the file's bytes and the result (for tests and small files)."""
    import io

    buffer = io.BytesIO()
    result = write_mp4(list(streams), buffer, **options)
    return buffer.getvalue(), result
