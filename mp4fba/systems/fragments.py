"""Reading movie fragments (14496-12 §8.8): each 'moof' resolved into the samples it adds.

A fragmented file's tracks have (usually empty) sample tables in 'moov' and the rest of their
samples in 'moof' + 'mdat' pairs. `extend_layouts` appends the samples of every fragment to
the track's `SampleLayout`, so the demuxer, `info` and `check` see one list of samples whether
the file is fragmented or not. Defaults come from 'trex', then 'tfhd', then the 'trun' record;
the data base is the rule of §8.8.7.1 (base_data_offset, default-base-is-moof, or the moof for
the first 'traf' and the end of the previous track fragment's data after it). Every count and
offset is checked against the file before it is used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.boxes import Box
from mp4fba.systems.boxes import fragment as frag
from mp4fba.systems.stream import StreamKind
from mp4fba.systems.tables import SampleLayout

RULE = "ISO/IEC 14496-12 §8.8"


@dataclass
class TrackFragment:
    """One 'traf' as read: where it is, its track, its times and its first sample."""

    sequence_number: int
    moof: Box
    traf: Box
    track_id: int
    decode_time: int | None  # tfdt baseMediaDecodeTime, None without a 'tfdt'
    expected_time: int | None  # where the track's samples before end; None: none before
    sample_count: int
    first_sync: bool | None  # None: the track fragment has no samples


@dataclass
class _Samples:
    offsets: list[np.ndarray[Any, Any]]
    sizes: list[np.ndarray[Any, Any]]
    dts: list[np.ndarray[Any, Any]]
    cts: list[np.ndarray[Any, Any]]
    sync: list[np.ndarray[Any, Any]]
    end: int  # decode time after the last sample
    last_duration: int
    runs: int = 0


def _problem(message: str, box: Box) -> Mp4fbaError:
    return Mp4fbaError(message, path=box.path, byte=box.offset, rule=RULE)


def trex_defaults(moov: Box) -> dict[int, dict[str, int]]:
    """track_ID -> the 'trex' defaults of the track (empty for an unfragmented file)."""
    mvex = moov.first("mvex")
    found: dict[int, dict[str, int]] = {}
    for trex in mvex.all("trex") if mvex is not None else []:
        if trex.fields is not None:
            found[int(trex.fields["track_ID"])] = {
                key: int(trex.fields[f"default_sample_{key}"])
                for key in ("duration", "size", "flags")
            }
    return found


def _default(tfhd: Any, trex: dict[str, int], key: str) -> int:
    value = tfhd[f"default_sample_{key}"]
    return int(value) if value is not None else trex.get(key, 0)


def _column(records: Any, name: str, count: int, default: int) -> np.ndarray[Any, Any]:
    if records is not None and name in (records.dtype.names or ()):
        return np.asarray(records[name], np.int64)
    return np.full(count, default, np.int64)


def _read_trun(
    trun: Box, tfhd: Any, trex: dict[str, int], data_start: int, time: int, file_size: int
) -> tuple[np.ndarray[Any, Any], ...]:
    fields = trun.fields
    assert fields is not None
    count = int(fields["sample_count"])
    records = fields["samples"]
    if records is None and count > file_size:
        raise _problem(f"'trun' claims {count} samples, more than the file has bytes", trun)
    sizes = _column(records, "sample_size", count, _default(tfhd, trex, "size"))
    durations = _column(records, "sample_duration", count, _default(tfhd, trex, "duration"))
    flags = _column(records, "sample_flags", count, _default(tfhd, trex, "flags"))
    if count and fields["first_sample_flags"] is not None:
        flags[0] = int(fields["first_sample_flags"])
    offsets = (
        data_start + np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
        if count
        else np.zeros(0, np.int64)
    )
    if count and (offsets[0] < 0 or int(offsets[-1] + sizes[-1]) > file_size):
        raise _problem(
            f"the samples of this 'trun' lie at bytes {int(offsets[0])}.."
            f"{int(offsets[-1] + sizes[-1])}, outside the file ({file_size} bytes)",
            trun,
        )
    dts = (
        time + np.concatenate(([0], np.cumsum(durations)[:-1])).astype(np.int64)
        if count
        else np.zeros(0, np.int64)
    )
    cts = dts + _column(records, "sample_composition_time_offset", count, 0)
    sync = (flags & frag.NON_SYNC_BIT) == 0
    return offsets, sizes, dts, cts, sync, durations


def _read_traf(
    traf: Box, moof: Box, base: int, trex: dict[str, int], samples: _Samples, file_size: int
) -> int:
    """Append the samples of `traf` to `samples`; returns where its data ends."""
    tfhd = traf.first("tfhd")
    assert tfhd is not None and tfhd.fields is not None
    fields = tfhd.fields
    if fields["base_data_offset"] is not None:
        base = int(fields["base_data_offset"])
    elif fields["flags"] & frag.DEFAULT_BASE_IS_MOOF:
        base = moof.offset
    tfdt = traf.first("tfdt")
    time = (
        int(tfdt.fields["baseMediaDecodeTime"]) if tfdt is not None and tfdt.fields else samples.end
    )
    position = base
    for trun in traf.all("trun"):
        offset = trun.fields["data_offset"] if trun.fields is not None else None
        start = base + int(offset) if offset is not None else position
        offsets, sizes, dts, cts, sync, durations = _read_trun(
            trun, fields, trex, start, time, file_size
        )
        for target, values in zip(
            (samples.offsets, samples.sizes, samples.dts, samples.cts, samples.sync),
            (offsets, sizes, dts, cts, sync),
        ):
            target.append(values)
        samples.runs += 1
        if len(durations):
            time = int(dts[-1] + durations[-1])
            samples.last_duration = int(durations[-1])
            position = int(offsets[-1] + sizes[-1])
        else:
            position = start
    samples.end = time
    return position


def _fragment_boxes(moof: Box) -> tuple[int, list[tuple[Box, int]]]:
    mfhd = moof.first("mfhd")
    if mfhd is None or mfhd.fields is None:
        raise _problem("the 'moof' has no 'mfhd' box", moof)
    trafs = []
    for traf in moof.all("traf"):
        tfhd = traf.first("tfhd")
        if tfhd is None or tfhd.fields is None:
            raise _problem("the 'traf' has no 'tfhd' box", traf)
        trafs.append((traf, int(tfhd.fields["track_ID"])))
    return int(mfhd.fields["sequence_number"]), trafs


def extend_layouts(
    layouts: dict[int, SampleLayout], boxes: list[Box], moov: Box, file_size: int
) -> tuple[dict[int, SampleLayout], list[TrackFragment]]:
    """The layouts with the samples of every 'moof' in `boxes` appended, and the fragments."""
    defaults = trex_defaults(moov)
    found = {
        track_id: _Samples(
            [layout.offsets.astype(np.int64)],
            [layout.sizes.astype(np.int64)],
            [layout.dts],
            [layout.cts],
            [layout.sync],
            int(layout.dts[-1]) + layout.last_duration if len(layout.dts) else 0,
            layout.last_duration,
        )
        for track_id, layout in layouts.items()
    }
    fragments: list[TrackFragment] = []
    for moof in (b for b in boxes if b.name == "moof"):
        sequence, trafs = _fragment_boxes(moof)
        base = moof.offset
        for traf, track_id in trafs:
            if track_id not in found or track_id not in defaults:
                raise _problem(
                    f"a 'traf' for track {track_id}, which has no 'trak' and 'trex'", traf
                )
            samples = found[track_id]
            runs_before = len(samples.sync)
            expected = samples.end if any(len(s) for s in samples.sync) else None
            base = _read_traf(traf, moof, base, defaults[track_id], samples, file_size)
            added = [s for s in samples.sync[runs_before:] if len(s)]
            count = sum(len(s) for s in added)
            tfdt = traf.first("tfdt")
            fragments.append(
                TrackFragment(
                    sequence,
                    moof,
                    traf,
                    track_id,
                    int(tfdt.fields["baseMediaDecodeTime"])
                    if tfdt is not None and tfdt.fields
                    else None,
                    expected,
                    count,
                    bool(added[0][0]) if added else None,
                )
            )
    out = {}
    for track_id, layout in layouts.items():
        samples = found[track_id]
        out[track_id] = SampleLayout(
            np.concatenate(samples.offsets).astype(np.uint64),
            np.concatenate(samples.sizes).astype(np.uint64),
            np.concatenate(samples.dts).astype(np.int64),
            np.concatenate(samples.cts).astype(np.int64),
            np.concatenate(samples.sync).astype(bool),
            layout.chunk_count + samples.runs,
            samples.last_duration,
        )
    return out, fragments


# --- checking ------------------------------------------------------------------------------------

RULE_SEQUENCE = "ISO/IEC 14496-12 §8.8.5 (sequence_number increases fragment by fragment)"
RULE_DECODE_TIME = "ISO/IEC 14496-12 §8.8.12 (tfdt is the sum of the durations before it)"
RULE_DECODABLE = (
    "ISO/IEC 14496-12 §8.8 with CMAF's rule that a fragment starts with a sync "
    "sample (for FBA, an I plane)"
)


def fragment_problems(
    fragments: list[TrackFragment], kinds: dict[int, StreamKind]
) -> list[Mp4fbaError]:
    """Sequence numbers that do not increase, 'tfdt's that leave a gap or overlap, and FBA
    track fragments that do not begin with a sync sample (so cannot be decoded on their own)."""
    problems = []
    previous: int | None = None
    for fragment in fragments:
        moof = fragment.moof
        if fragment.traf is moof.first("traf"):  # once per 'moof'
            if previous is not None and fragment.sequence_number <= previous:
                problems.append(
                    Mp4fbaError(
                        f"fragment sequence_number {fragment.sequence_number} does not follow "
                        f"{previous}",
                        path=moof.path,
                        byte=moof.offset,
                        rule=RULE_SEQUENCE,
                    )
                )
            previous = fragment.sequence_number
        traf = fragment.traf
        if (
            fragment.expected_time is not None
            and fragment.decode_time is not None
            and fragment.decode_time != fragment.expected_time
        ):
            gap = "a gap" if fragment.decode_time > fragment.expected_time else "an overlap"
            problems.append(
                Mp4fbaError(
                    f"track {fragment.track_id}: 'tfdt' says {fragment.decode_time} ticks but the "
                    f"samples before end at {fragment.expected_time}: {gap} in decoding time",
                    path=traf.path,
                    byte=traf.offset,
                    rule=RULE_DECODE_TIME,
                )
            )
        if kinds.get(fragment.track_id) == StreamKind.FBA and fragment.first_sync is False:
            problems.append(
                Mp4fbaError(
                    f"track {fragment.track_id}: fragment {fragment.sequence_number} begins with a "
                    "sample that is not a sync sample, so it cannot be decoded on its own",
                    path=traf.path,
                    byte=traf.offset,
                    rule=RULE_DECODABLE,
                )
            )
    return problems


# --- the segment index ---------------------------------------------------------------------------

RULE_INDEX = (
    "ISO/IEC 14496-12 §8.16.3 (a 'sidx' reference is one subsegment: where its "
    "'moof' starts, its size, its earliest presentation time and duration, its SAP)"
)


@dataclass
class IndexedTrack:
    """What a 'sidx' is checked against: a track's timescale and samples."""

    timescale: int
    layout: SampleLayout


def _subsegment_times(
    track: IndexedTrack, start: int, stop: int
) -> tuple[int | None, bool | None, int | None]:
    """(earliest presentation time, first sample in decoding order is sync, the earliest
    presentation time of the samples stored after `stop`, or the track's end) in media ticks."""
    layout = track.layout
    offsets = layout.offsets.astype(np.int64)
    inside = (offsets >= start) & (offsets < stop)
    later = offsets >= stop
    following = (
        int(layout.cts[later].min())
        if later.any()
        else int(layout.cts.max()) + layout.last_duration
        if len(layout.cts)
        else None
    )
    if not inside.any():
        return None, None, following
    first = int(np.flatnonzero(inside)[np.argmin(layout.dts[inside])])
    return int(layout.cts[inside].min()), bool(layout.sync[first]), following


def _in_index_ticks(ticks: int, media: int, index: int) -> float:
    return ticks * index / media


def _check_reference(
    sidx: Box,
    number: int,
    position: int,
    size: int,
    declared: tuple[int, int],
    sap: int,
    track: IndexedTrack,
    index_scale: int,
    tops: dict[int, Box],
    ends: set[int],
) -> list[Mp4fbaError]:
    """The problems of reference `number` of `sidx` (a media reference: reference_type 0)."""

    def problem(message: str) -> Mp4fbaError:
        return Mp4fbaError(
            f"'sidx' reference {number}: {message}",
            path=sidx.path,
            byte=sidx.offset,
            rule=RULE_INDEX,
        )

    target = tops.get(position)
    if target is None or target.name != "moof":
        return [problem(f"points at byte {position}, where no 'moof' starts")]
    if position + size not in ends:
        return [problem(f"its {size} bytes from byte {position} do not end where a box ends")]
    earliest, sync, following = _subsegment_times(track, position, position + size)
    if earliest is None:
        return [problem("its subsegment holds no sample of the indexed track")]
    problems = []
    expected = _in_index_ticks(earliest, track.timescale, index_scale)
    if abs(declared[0] - expected) >= 1:
        problems.append(
            problem(
                f"its earliest presentation time is {declared[0]} ticks by the "
                f"'sidx' but {expected:g} by the samples"
            )
        )
    if following is not None:
        length = _in_index_ticks(following - earliest, track.timescale, index_scale)
        if abs(declared[1] - length) >= 1:
            problems.append(
                problem(
                    f"subsegment_duration is {declared[1]} ticks but the samples last {length:g}"
                )
            )
    starts_with_sap = bool(sap >> 31)
    if starts_with_sap != sync:
        problems.append(
            problem(
                f"starts_with_SAP is {int(starts_with_sap)} but the "
                f"subsegment's first sample is {'' if sync else 'not '}a sync "
                "sample"
            )
        )
    return problems


def segment_index_problems(boxes: list[Box], tracks: dict[int, IndexedTrack]) -> list[Mp4fbaError]:
    """Every top-level 'sidx' checked against the file: each media reference starts at a
    'moof', spans whole boxes, and its times and SAP flag are those of the indexed track's
    samples in it (a reference to another 'sidx' must land on one)."""
    tops = {box.offset: box for box in boxes}
    ends = {box.offset + box.size for box in boxes}
    problems: list[Mp4fbaError] = []
    for sidx in (box for box in boxes if box.name == "sidx"):
        fields: Any = sidx.fields
        if fields is None:
            continue
        track = tracks.get(int(fields["reference_ID"]))
        scale = int(fields["timescale"])
        if track is None or scale == 0 or track.timescale == 0:
            problems.append(
                Mp4fbaError(
                    f"the 'sidx' indexes track {fields['reference_ID']}, which the file does not "
                    "have"
                    if track is None
                    else "the 'sidx' or the track it indexes has timescale 0",
                    path=sidx.path,
                    byte=sidx.offset,
                    rule=RULE_INDEX,
                )
            )
            continue
        position = sidx.offset + sidx.size + int(fields["first_offset"])
        time = int(fields["earliest_presentation_time"])
        for number, record in enumerate(fields["references"].tolist(), 1):
            reference, duration, sap = (int(value) for value in record)
            size = reference & 0x7FFFFFFF
            if reference >> 31:
                if getattr(tops.get(position), "name", None) != "sidx":
                    problems.append(
                        Mp4fbaError(
                            f"'sidx' reference {number} points at byte {position}, where no 'sidx' "
                            "starts",
                            path=sidx.path,
                            byte=sidx.offset,
                            rule=RULE_INDEX,
                        )
                    )
            else:
                problems += _check_reference(
                    sidx, number, position, size, (time, duration), sap, track, scale, tops, ends
                )
            position += size
            time += duration
    return problems
