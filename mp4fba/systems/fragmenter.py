"""Writing fragmented MP4 (14496-12 §8.8): an init segment ('ftyp' + 'moov' with 'mvex') and
movie fragments ('moof' + 'mdat'), as one file (a 'sidx' over every fragment after the 'moov',
'mfra' at the end) or as CMAF-style segments (init.mp4, then one 'styp' + 'sidx' + 'moof' +
'mdat' file per fragment). A 'sidx' (§8.16.3) indexes the leading track (FBA): each fragment is
one subsegment, its size, its duration and whether it starts with a sync sample (SAP type 1).

The tracks are made by the muxer (`systems.mux`: same track IDs, sample entries, scene binding
and OD rewriting), so a fragmented file demuxes to the same streams as the unfragmented one.
Times are absolute in every fragment ('tfdt'), so no edit list is written. Fragments begin at
the sync samples (I planes) of the FBA track, the first that are at least `fragment_ms` after
the previous fragment's start; every other track's samples go with the fragment whose time
span holds their decoding time.

`build_fragment` is the one place a 'moof' is made; the live server calls it too.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output, write_bytes_atomic
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box, box_header, build_box, make, walk
from mp4fba.systems.boxes import fragment as frag
from mp4fba.systems.mux import MuxResult, timed_tracks
from mp4fba.systems.mux_track import MuxTrack
from mp4fba.systems.stream import ElementaryStream, StreamKind
from mp4fba.systems.tables import build_sample_table_boxes
from mp4fba.systems.track_boxes import movie_box

FRAGMENTED_FILE_TYPE = make(
    "ftyp",
    {"major_brand": "isom", "minor_version": 1, "compatible_brands": ["isom", "iso6", "mp41"]},
)
SEGMENT_TYPE = make(
    "styp", {"major_brand": "msdh", "minor_version": 0, "compatible_brands": ["msdh"]}
)
INDEXED_SEGMENT_TYPE = make(
    "styp", {"major_brand": "msdh", "minor_version": 0, "compatible_brands": ["msdh", "msix"]}
)  # with a 'sidx'
SAP_TYPE_1 = 1  # §8.16.3 / Annex I: a sync sample, presented in decoding order (an I plane)
INIT_NAME = "init.mp4"
SEGMENT_NAME = "seg-{:05d}.m4s"


@dataclass
class RunSample:
    """One sample of a track fragment: bytes, duration and composition offset in media ticks."""

    data: bytes
    duration: int
    sync: bool = True
    composition_offset: int = 0


@dataclass(frozen=True)
class TrackDefaults:
    """A track's 'trex' defaults: a 'traf' repeats none of them."""

    duration: int = 0
    size: int = 0
    flags: int = 0


NO_DEFAULTS = TrackDefaults()


@dataclass
class TrackRun:
    """The samples one track puts in one fragment, from `decode_time` (media ticks) on."""

    track_id: int
    decode_time: int
    samples: list[RunSample] = field(default_factory=list)


# --- one fragment ---------------------------------------------------------------------------------


def _same(values: Sequence[object]) -> bool:
    return len(set(values)) == 1


def _sample_flags(sync: bool) -> int:
    return frag.SYNC_SAMPLE_FLAGS if sync else frag.NON_SYNC_SAMPLE_FLAGS


def _traf(run: TrackRun, data_offset: int, trex: TrackDefaults) -> Box:
    """The 'traf' of one run: per-sample fields only where the samples differ, 'tfhd' fields
    only where the run differs from the track's 'trex'."""
    samples = run.samples
    durations = [s.duration for s in samples]
    sizes = [len(s.data) for s in samples]
    syncs = [s.sync for s in samples]
    offsets = [s.composition_offset for s in samples]
    tfhd: dict[str, Any] = {"flags": frag.DEFAULT_BASE_IS_MOOF, "track_ID": run.track_id}
    trun: dict[str, Any] = {
        "flags": frag.DATA_OFFSET,
        "sample_count": len(samples),
        "data_offset": data_offset,
    }
    columns: list[tuple[str, list[int]]] = []
    if not _same(durations):
        trun["flags"] |= frag.SAMPLE_DURATION
        columns.append(("sample_duration", durations))
    elif durations[0] != trex.duration:
        tfhd["flags"] |= frag.DEFAULT_SAMPLE_DURATION
        tfhd["default_sample_duration"] = durations[0]
    if _same(sizes) and len(sizes) > 1:
        if sizes[0] != trex.size:
            tfhd["flags"] |= frag.DEFAULT_SAMPLE_SIZE
            tfhd["default_sample_size"] = sizes[0]
    else:
        trun["flags"] |= frag.SAMPLE_SIZE
        columns.append(("sample_size", sizes))
    if _same(syncs[1:] or syncs[:1]):  # the first sample's flags may differ from the rest
        if _sample_flags(syncs[-1]) != trex.flags:
            tfhd["flags"] |= frag.DEFAULT_SAMPLE_FLAGS
            tfhd["default_sample_flags"] = _sample_flags(syncs[-1])
        if syncs[0] != syncs[-1]:
            trun["flags"] |= frag.FIRST_SAMPLE_FLAGS
            trun["first_sample_flags"] = _sample_flags(syncs[0])
    else:
        trun["flags"] |= frag.SAMPLE_FLAGS
        columns.append(("sample_flags", [_sample_flags(s) for s in syncs]))
    if any(offsets):
        trun["flags"] |= frag.SAMPLE_COMPOSITION_TIME_OFFSET
        trun["version"] = 1 if min(offsets) < 0 else 0
        columns.append(("sample_composition_time_offset", offsets))
    dtype = frag.trun_dtype(trun["flags"], trun.get("version", 0))
    records = np.zeros(len(samples), dtype) if dtype else None
    for name, values in columns:
        assert records is not None
        records[name] = values
    trun["samples"] = records
    return make(
        "traf",
        children=[
            make("tfhd", tfhd),
            make(
                "tfdt",
                {
                    "version": 1 if run.decode_time > 0xFFFFFFFF else 0,
                    "baseMediaDecodeTime": run.decode_time,
                },
            ),
            make("trun", trun),
        ],
    )


def _with_data_offset(traf: bytes, offset: int) -> bytes:
    """A built 'traf' (tfhd, tfdt, trun with DATA_OFFSET) with its trun's data_offset set."""
    tfhd_size = int.from_bytes(traf[8:12], "big")
    tfdt_size = int.from_bytes(traf[8 + tfhd_size : 12 + tfhd_size], "big")
    at = 8 + tfhd_size + tfdt_size + 16  # trun: size, type, version/flags, sample_count
    return traf[:at] + offset.to_bytes(4, "big", signed=True) + traf[at + 4 :]


def build_fragment(
    sequence: int,
    runs: list[TrackRun],
    *,
    segment_type: bool = False,
    defaults: dict[int, TrackDefaults] | None = None,
) -> bytes:
    """One movie fragment: ['styp' +] 'moof' + 'mdat' holding `runs` (tracks with no samples
    are left out). Data offsets count from the 'moof' (default-base-is-moof); `defaults` are
    the 'trex' values of the init segment (track ID -> TrackDefaults)."""
    defaults = defaults or {}
    runs = [run for run in runs if run.samples]
    if not runs:
        raise Mp4fbaError(f"fragment {sequence} would hold no samples")
    if not 1 <= sequence <= 0xFFFFFFFF:
        raise Mp4fbaError(f"fragment sequence number {sequence} is out of range")
    payload = b"".join(s.data for run in runs for s in run.samples)
    mdat_head = box_header(b"mdat", len(payload))
    header = build_box(make("mfhd", {"sequence_number": sequence}))
    trafs = [build_box(_traf(run, 0, defaults.get(run.track_id, NO_DEFAULTS))) for run in runs]
    moof_size = 8 + len(header) + sum(len(traf) for traf in trafs)  # the offsets keep the size
    position = moof_size + len(mdat_head)
    body = [header]
    for run, traf in zip(runs, trafs):
        body.append(_with_data_offset(traf, position))
        position += sum(len(s.data) for s in run.samples)
    head = build_box(SEGMENT_TYPE) if segment_type else b""
    return head + box_header(b"moof", moof_size - 8) + b"".join(body) + mdat_head + payload


# --- the init segment -----------------------------------------------------------------------------


@dataclass
class FragmentedTracks:
    """Tracks ready to fragment: made, bound to the scene and timed by the muxer."""

    tracks: list[MuxTrack]
    root: od.InitialObjectDescriptor
    notes: list[str]
    stream_count: int

    @property
    def track_ids(self) -> list[int]:
        """The track of each input stream."""
        return [t.track_id for t in self.tracks[: self.stream_count]]


def prepare_tracks(
    streams: list[ElementaryStream], iod: od.InitialObjectDescriptor | None = None
) -> FragmentedTracks:
    """The muxer's tracks for `streams`, with absolute decoding times (no edit list)."""
    tracks, root, notes = timed_tracks(streams, iod)
    for track in tracks:
        track.dts, track.cts, track.start = track.dts + track.start, track.cts + track.start, 0
    return FragmentedTracks(tracks, root, notes, len(streams))


def _without_samples(moov: Box) -> None:
    """Empty sample tables and zero durations: the samples are in the fragments."""
    empty = np.zeros(0, np.int64)

    def visit(box: Box, depth: int) -> None:
        if box.name in ("mvhd", "tkhd", "mdhd") and isinstance(box.fields, dict):
            box.fields["duration"] = 0
            box.fields["version"] = 0
        if box.name == "stbl":
            box.children = box.children[:1] + build_sample_table_boxes(
                empty,
                empty,
                empty,
                np.zeros(0, bool),
                0,
                empty,
                np.zeros(0, np.uint64),
                large_offsets=False,
            )

    walk([moov], visit)


def init_segment(
    prepared: FragmentedTracks,
    *,
    duration_ms: int | None = None,
    file_type: Box = FRAGMENTED_FILE_TYPE,
    defaults: dict[int, TrackDefaults] | None = None,
) -> bytes:
    """'ftyp' + 'moov' with empty sample tables and 'mvex' ('mehd' when the duration is
    known, one 'trex' per track, with `defaults` where given)."""
    defaults = defaults or {}
    tracks = [copy.copy(t) for t in prepared.tracks]
    moov = movie_box(tracks, prepared.root, False)
    _without_samples(moov)
    mvex = make("mvex")
    if duration_ms is not None:
        mvex.children.append(
            make(
                "mehd",
                {"version": 1 if duration_ms > 0xFFFFFFFF else 0, "fragment_duration": duration_ms},
            )
        )
    for track in tracks:
        trex = defaults.get(track.track_id, NO_DEFAULTS)
        mvex.children.append(
            make(
                "trex",
                {
                    "track_ID": track.track_id,
                    "default_sample_duration": trex.duration,
                    "default_sample_size": trex.size,
                    "default_sample_flags": trex.flags,
                },
            )
        )
    moov.children.append(mvex)
    return build_box(file_type) + build_box(moov)


# --- a whole stream cut into fragments ------------------------------------------------------------


def _leading(tracks: list[MuxTrack]) -> MuxTrack | None:
    with_samples = [t for t in tracks if t.samples]
    return next(
        (t for t in with_samples if t.stream.kind == StreamKind.FBA),
        with_samples[0] if with_samples else None,
    )


def _boundaries(leader: MuxTrack, fragment_ms: int) -> np.ndarray[Any, Any]:
    """Start times (leader's ticks) of the fragments: sync samples `fragment_ms` apart."""
    scale = leader.stream.timescale
    step = fragment_ms * scale / 1000
    starts = [0]
    for time, sync in zip(leader.dts.tolist(), (s.is_sync for s in leader.samples)):
        if sync and time >= starts[-1] + step and time > 0:
            starts.append(int(time))
    return np.array(starts, np.int64)


def _durations(track: MuxTrack) -> np.ndarray[Any, Any]:
    return (
        np.append(np.diff(track.dts), track.last_duration).astype(np.int64)
        if len(track.dts)
        else np.zeros(0, np.int64)
    )


def plan_fragments(prepared: FragmentedTracks, fragment_ms: int) -> list[list[TrackRun]]:
    """The runs of each fragment, in order."""
    if fragment_ms <= 0:
        raise Mp4fbaError(f"--fragment {fragment_ms}: a fragment must last at least 1 ms")
    leader = _leading(prepared.tracks)
    if leader is None:
        return []
    starts = _boundaries(leader, fragment_ms)
    fragments: list[list[TrackRun]] = [[] for _ in starts]
    for track in prepared.tracks:
        if not track.samples:
            continue
        scale = track.stream.timescale
        index = (
            np.searchsorted(starts * scale, track.dts * leader.stream.timescale, side="right") - 1
        )
        durations = _durations(track)
        for number in np.unique(index).tolist():
            chosen = np.flatnonzero(index == number)
            fragments[number].append(
                TrackRun(
                    track.track_id,
                    int(track.dts[chosen[0]]),
                    [
                        RunSample(
                            track.samples[i].data,
                            int(durations[i]),
                            track.samples[i].is_sync,
                            int(track.cts[i] - track.dts[i]),
                        )
                        for i in chosen.tolist()
                    ],
                )
            )
    return [runs for runs in fragments if runs]


def _most_common(values: list[int]) -> int:
    counts: dict[int, int] = {}
    for value in values:
        counts[value] = counts.get(value, 0) + 1
    return max(counts, key=lambda value: (counts[value], -value)) if counts else 0


def fragment_defaults(fragments: list[list[TrackRun]]) -> dict[int, TrackDefaults]:
    """The 'trex' of each track: its most common sample duration and the flags of most samples
    after a run's first (a run's first sample has its own field), so that most 'traf's repeat
    no default and most 'trun's carry only the sample sizes."""
    durations: dict[int, list[int]] = {}
    flags: dict[int, list[int]] = {}
    for runs in fragments:
        for run in runs:
            durations.setdefault(run.track_id, []).extend(s.duration for s in run.samples)
            rest = run.samples[1:] or run.samples
            flags.setdefault(run.track_id, []).extend(_sample_flags(s.sync) for s in rest)
    return {
        track_id: TrackDefaults(_most_common(values), 0, _most_common(flags[track_id]))
        for track_id, values in durations.items()
    }


def _presentation_span(run: TrackRun) -> tuple[int, int]:
    """The earliest presentation time of a run's samples and the end of the latest."""
    durations = np.array([s.duration for s in run.samples], np.int64)
    decode = run.decode_time + np.concatenate(([0], np.cumsum(durations)[:-1]))
    present = decode + np.array([s.composition_offset for s in run.samples], np.int64)
    return int(present.min()), int((present + durations).max())


def _index_references(
    leader: MuxTrack, fragments: list[list[TrackRun]], sizes: list[int]
) -> tuple[int, list[tuple[int, int, int]]]:
    """The earliest presentation time of the leading track and, per fragment, its 'sidx'
    reference: (reference_type 0 | size, subsegment_duration, starts_with_SAP | SAP_type)."""
    spans: list[tuple[int, int] | None] = []
    firsts: list[bool] = []
    for runs in fragments:
        run = next((r for r in runs if r.track_id == leader.track_id), None)
        spans.append(_presentation_span(run) if run is not None else None)
        firsts.append(run is not None and run.samples[0].sync)
    known = [span for span in spans if span is not None]
    if not known:
        raise Mp4fbaError("no fragment holds a sample of the track to index")
    end = max(stop for _start, stop in known)
    starts: list[int] = []
    for span in reversed(spans):  # a fragment without the track: no time of its own
        starts.insert(0, span[0] if span is not None else (starts[0] if starts else end))
    references = []
    for number, (size, start, sync) in enumerate(zip(sizes, starts, firsts)):
        if size >= 1 << 31:
            raise Mp4fbaError(
                f"fragment {number + 1} is {size} bytes, more than a 'sidx' "
                "reference can hold (2 GiB)"
            )
        after = starts[number + 1] if number + 1 < len(starts) else end
        references.append((size, after - start, (1 << 31 | SAP_TYPE_1 << 28) if sync else 0))
    return starts[0], references


def segment_index(
    leader: MuxTrack, earliest: int, references: list[tuple[int, int, int]], first_offset: int = 0
) -> bytes:
    """A 'sidx' box for `leader` with `references` (`_index_references`)."""
    records = np.array(
        references, dtype=[("reference", ">u4"), ("subsegment_duration", ">u4"), ("sap", ">u4")]
    )
    return build_box(
        make(
            "sidx",
            {
                "version": 1 if max(earliest, first_offset) > 0xFFFFFFFF else 0,
                "reference_ID": leader.track_id,
                "timescale": leader.stream.timescale,
                "earliest_presentation_time": earliest,
                "first_offset": first_offset,
                "reference_count": len(references),
                "references": records,
            },
        )
    )


def _random_access(
    prepared: FragmentedTracks, fragments: list[list[TrackRun]], moof_offsets: list[int]
) -> bytes:
    """'mfra': for each track, the fragments that begin with one of its sync samples."""
    tfras = []
    for track in prepared.tracks:
        entries = []
        for runs, offset in zip(fragments, moof_offsets):
            for number, run in enumerate(runs, 1):
                if run.track_id == track.track_id and run.samples[0].sync:
                    entries.append(
                        {
                            "time": run.decode_time,
                            "moof_offset": offset,
                            "traf_number": number,
                            "trun_number": 1,
                            "sample_number": 1,
                        }
                    )
        tfras.append(
            make(
                "tfra",
                {
                    "version": 1,
                    "track_ID": track.track_id,
                    "lengths": 0,
                    "number_of_entry": len(entries),
                    "entries": entries,
                },
            )
        )
    body = b"".join(build_box(box) for box in tfras)
    mfro_size = 16
    mfra_size = 8 + len(body) + mfro_size
    mfro = build_box(make("mfro", {"size": mfra_size}))
    return box_header(b"mfra", len(body) + len(mfro)) + body + mfro


def _duration_ms(prepared: FragmentedTracks) -> int:
    ends = [
        (int(t.dts[-1]) + t.last_duration) * 1000 // t.stream.timescale
        for t in prepared.tracks
        if len(t.dts)
    ]
    return max(ends, default=0)


@dataclass
class _Fragments:
    """The tracks, their fragments, the 'trex' defaults and each fragment's bytes."""

    prepared: FragmentedTracks
    runs: list[list[TrackRun]]
    defaults: dict[int, TrackDefaults]
    pieces: list[bytes]


def _build_fragments(
    streams: list[ElementaryStream],
    iod: od.InitialObjectDescriptor | None,
    fragment_ms: int,
    progress: Callable[[int], object] | None,
) -> _Fragments:
    """Every fragment ('moof' + 'mdat') of `streams`, `progress` told the samples of each."""
    prepared = prepare_tracks(streams, iod)
    fragments = plan_fragments(prepared, fragment_ms)
    defaults = fragment_defaults(fragments)
    pieces = []
    for sequence, runs in enumerate(fragments, 1):
        pieces.append(build_fragment(sequence, runs, defaults=defaults))
        if progress is not None:
            progress(sum(len(run.samples) for run in runs))
    return _Fragments(prepared, fragments, defaults, pieces)


def write_fragmented(
    streams: list[ElementaryStream],
    handle: IO[bytes],
    *,
    fragment_ms: int,
    iod: od.InitialObjectDescriptor | None = None,
    progress: Callable[[int], object] | None = None,
) -> MuxResult:
    """One fragmented MP4 file: init segment, a 'sidx' over the fragments, the fragments,
    then 'mfra'."""
    built = _build_fragments(streams, iod, fragment_ms, progress)
    prepared, fragments, pieces = built.prepared, built.runs, built.pieces
    head = init_segment(prepared, duration_ms=_duration_ms(prepared), defaults=built.defaults)
    leader = _leading(prepared.tracks)
    if leader is not None and pieces:
        head += segment_index(
            leader, *_index_references(leader, fragments, [len(p) for p in pieces])
        )
    handle.write(head)
    size, offsets = len(head), []
    for data in pieces:
        offsets.append(size)
        handle.write(data)
        size += len(data)
    tail = _random_access(prepared, fragments, offsets)
    handle.write(tail)
    notes = prepared.notes + [f"{len(fragments)} fragments of about {fragment_ms} ms"]
    return MuxResult(prepared.track_ids, notes, size + len(tail))


def mux_fragmented(
    streams: list[ElementaryStream],
    out_path: str | os.PathLike[str],
    *,
    fragment_ms: int,
    iod: od.InitialObjectDescriptor | None = None,
    progress: Callable[[int], object] | None = None,
) -> MuxResult:
    """`write_fragmented` into the file `out_path` (written atomically)."""
    with atomic_output(Path(out_path), "wb") as handle:
        return write_fragmented(
            streams, handle, fragment_ms=fragment_ms, iod=iod, progress=progress
        )


def write_segments(
    streams: list[ElementaryStream],
    out_dir: str | os.PathLike[str],
    *,
    fragment_ms: int,
    iod: od.InitialObjectDescriptor | None = None,
    progress: Callable[[int], object] | None = None,
) -> tuple[MuxResult, list[Path]]:
    """CMAF-style segments in `out_dir`: init.mp4 ('ftyp' + 'moov'), then seg-00001.m4s ...
    ('styp' + 'sidx' + 'moof' + 'mdat', the 'sidx' with the segment's one subsegment).
    Everything is made before the first file is written."""
    built = _build_fragments(streams, iod, fragment_ms, progress)
    prepared, fragments, pieces = built.prepared, built.runs, built.pieces
    folder = Path(out_dir)
    files = [
        (
            folder / INIT_NAME,
            init_segment(prepared, duration_ms=_duration_ms(prepared), defaults=built.defaults),
        )
    ]
    leader = _leading(prepared.tracks)
    if leader is not None and pieces:
        _earliest, references = _index_references(leader, fragments, [len(p) for p in pieces])
        starts = np.cumsum([0] + [duration for _size, duration, _sap in references])
        for sequence, (data, reference, start) in enumerate(
            zip(pieces, references, starts.tolist()), 1
        ):
            index = segment_index(leader, int(start) + _earliest, [reference])
            files.append(
                (
                    folder / SEGMENT_NAME.format(sequence),
                    build_box(INDEXED_SEGMENT_TYPE) + index + data,
                )
            )
    if folder.exists() and not folder.is_dir():
        raise Mp4fbaError(f"--segments {folder}: this is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path, data in files:
            write_bytes_atomic(path, data)
    except OSError as error:
        raise Mp4fbaError(
            f"cannot write the segments: {error.strerror}", file=str(folder)
        ) from None
    notes = prepared.notes + [f"{len(fragments)} media segments of about {fragment_ms} ms"]
    return MuxResult(prepared.track_ids, notes, sum(len(d) for _p, d in files)), [
        path for path, _data in files
    ]
