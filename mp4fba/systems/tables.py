"""Sample tables both ways: from samples to stts/ctts/stss/stsc/stsz/stco, and back (numpy).

Reading checks that the tables agree (same sample count everywhere, chunks that hold every
sample, chunk data inside the file) before anything is sized by an untrusted count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.boxes import Box, make
from mp4fba.systems.boxes.base import RULE

U32_MAX = 0xFFFFFFFF


@dataclass
class SampleLayout:
    """Where each sample is and when: one entry per sample, all numpy arrays."""

    offsets: np.ndarray[Any, Any]  # uint64, file offsets
    sizes: np.ndarray[Any, Any]  # uint64
    dts: np.ndarray[Any, Any]  # int64, media timescale
    cts: np.ndarray[Any, Any]  # int64
    sync: np.ndarray[Any, Any]  # bool
    chunk_count: int
    last_duration: int  # stts delta of the last sample


def _runs(values: np.ndarray[Any, Any]) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """Run-length coding: (counts, values) of consecutive equal values."""
    if len(values) == 0:
        return np.zeros(0, np.int64), np.zeros(0, values.dtype)
    starts = np.flatnonzero(np.concatenate(([True], values[1:] != values[:-1])))
    counts = np.diff(np.concatenate((starts, [len(values)])))
    return counts, values[starts]


def build_sample_table_boxes(
    dts: np.ndarray[Any, Any],
    cts: np.ndarray[Any, Any],
    sizes: np.ndarray[Any, Any],
    sync: np.ndarray[Any, Any],
    last_duration: int,
    chunk_first: np.ndarray[Any, Any],
    chunk_offsets: np.ndarray[Any, Any],
    *,
    large_offsets: bool,
    compact_sizes: bool = True,
) -> list[Box]:
    """stts, ctts (if any cts != dts), stss (if any sample is not sync), stsc, stsz or stz2
    (`_sample_sizes`), stco/co64."""
    count = len(dts)
    deltas = (
        np.append(np.diff(dts), last_duration).astype(np.int64) if count else np.zeros(0, np.int64)
    )
    if np.any(deltas < 0) or np.any(deltas > U32_MAX):
        raise Mp4fbaError("decoding times must not decrease, nor jump by 2^32 ticks or more")
    run_counts, run_deltas = _runs(deltas)
    stts_entries = np.zeros(len(run_counts), [("sample_count", ">u4"), ("sample_delta", ">u4")])
    stts_entries["sample_count"], stts_entries["sample_delta"] = run_counts, run_deltas
    boxes = [make("stts", {"entry_count": len(stts_entries), "entries": stts_entries})]
    offsets = (cts - dts).astype(np.int64)
    if np.any(offsets != 0):
        signed = bool(np.any(offsets < 0))
        run_counts, run_offsets = _runs(offsets)
        entries = np.zeros(
            len(run_counts),
            [("sample_count", ">u4"), ("sample_offset", ">i4" if signed else ">u4")],
        )
        entries["sample_count"], entries["sample_offset"] = run_counts, run_offsets
        boxes.append(
            make(
                "ctts",
                {"version": 1 if signed else 0, "entry_count": len(entries), "entries": entries},
            )
        )
    if not np.all(sync):
        numbers = (np.flatnonzero(sync) + 1).astype(">u4")
        boxes.append(make("stss", {"entry_count": len(numbers), "sample_number": numbers}))
    per_chunk = np.diff(np.append(chunk_first, count)).astype(np.int64)
    starts = (
        np.flatnonzero(np.concatenate(([True], per_chunk[1:] != per_chunk[:-1])))
        if len(per_chunk)
        else np.zeros(0, np.int64)
    )
    stsc = np.zeros(
        len(starts),
        [("first_chunk", ">u4"), ("samples_per_chunk", ">u4"), ("sample_description_index", ">u4")],
    )
    stsc["first_chunk"] = starts + 1
    stsc["samples_per_chunk"] = per_chunk[starts] if len(starts) else []
    stsc["sample_description_index"] = 1
    boxes.append(make("stsc", {"entry_count": len(stsc), "entries": stsc}))
    boxes.append(_sample_sizes(np.asarray(sizes, np.int64), compact_sizes))
    kind = "co64" if large_offsets else "stco"
    boxes.append(
        make(
            kind,
            {
                "entry_count": len(chunk_offsets),
                "chunk_offset": np.asarray(chunk_offsets, ">u8" if large_offsets else ">u4"),
            },
        )
    )
    return boxes


def _sample_sizes(sizes: np.ndarray[Any, Any], compact: bool) -> Box:
    """The smallest size table readers take (14496-12 §8.7.3): 'stsz' with one sample_size when
    every sample has the same size; else, when `compact`, 'stz2' with the smallest field that
    holds every size (4 bits only for an even count: mp4box.js 2.4 reads a phantom sample out
    of the last half byte of an odd one), else 'stsz' with 32-bit entries."""
    largest = int(sizes.max()) if len(sizes) else 0
    if largest and int(sizes.min()) == largest:  # (a sample_size of 0 says a table follows)
        return make(
            "stsz", {"sample_size": largest, "sample_count": len(sizes), "entry_size": None}
        )
    if compact and len(sizes) and largest < 1 << 16:
        field_size = 16 if largest >= 1 << 8 else 8 if largest >= 16 or len(sizes) % 2 else 4
        if field_size == 4:
            entries = (sizes[0::2] << 4 | sizes[1::2]).astype(">u1")  # two to a byte
        else:
            entries = sizes.astype(">u1" if field_size == 8 else ">u2")
        return make(
            "stz2",
            {"field_size": field_size, "sample_count": len(sizes), "entry_size": entries},
        )
    return make(
        "stsz",
        {"sample_size": 0, "sample_count": len(sizes), "entry_size": np.asarray(sizes, ">u4")},
    )


def _compact_sizes(stz2: Box) -> np.ndarray[Any, Any]:
    fields = stz2.fields
    assert fields is not None
    if fields["field_size"] not in (4, 8, 16):
        raise _disagree(stz2, f"'stz2' field_size is {fields['field_size']}, not 4, 8 or 16")
    packed = np.asarray(fields["entry_size"], np.uint64)
    if fields["field_size"] != 4:
        return packed
    nibbles = np.stack([packed >> np.uint64(4), packed & np.uint64(15)], axis=1).reshape(-1)
    return nibbles[: int(fields["sample_count"])]


def _need(stbl: Box, name: str) -> Box:
    box = stbl.first(name)
    if box is None or box.fields is None:
        raise Mp4fbaError(
            f"the sample table has no '{name}' box",
            path=stbl.path,
            byte=stbl.offset,
            rule="ISO/IEC 14496-12 §8.5.1",
        )
    return box


def _disagree(box: Box, message: str) -> Mp4fbaError:
    return Mp4fbaError(message, path=box.path, byte=box.offset, rule="ISO/IEC 14496-12 §8.6-8.7")


def read_sample_layout(stbl: Box, file_size: int) -> SampleLayout:
    """Resolve the sample tables of one track into per-sample offsets, sizes and times."""
    stsz = stbl.first("stsz")
    if stsz is None:
        stsz = _need(stbl, "stz2")
    fields = stsz.fields
    assert fields is not None
    count = int(fields["sample_count"])
    if stsz.name == "stz2":
        sizes = _compact_sizes(stsz)
    elif fields["sample_size"]:
        if count * int(fields["sample_size"]) > file_size:
            raise _disagree(
                stsz,
                f"{count} samples of {fields['sample_size']} bytes cannot fit "
                f"in a file of {file_size} bytes",
            )
        sizes = np.full(count, int(fields["sample_size"]), np.uint64)
    else:
        sizes = np.asarray(fields["entry_size"], np.uint64)

    stts = _need(stbl, "stts")
    entries = stts.fields["entries"]  # type: ignore[index]
    total = int(np.asarray(entries["sample_count"], np.uint64).sum()) if len(entries) else 0
    if total != count:
        raise _disagree(stts, f"'stts' counts {total} samples but 'stsz' has {count}")
    deltas = np.repeat(
        np.asarray(entries["sample_delta"], np.int64), np.asarray(entries["sample_count"], np.int64)
    )
    dts = (
        np.concatenate(([0], np.cumsum(deltas)[:-1])).astype(np.int64)
        if count
        else np.zeros(0, np.int64)
    )
    last_duration = int(deltas[-1]) if count else 0

    cts = dts.copy()
    ctts = stbl.first("ctts")
    if ctts is not None and ctts.fields is not None:
        entries = ctts.fields["entries"]
        total = int(np.asarray(entries["sample_count"], np.uint64).sum()) if len(entries) else 0
        if total != count:
            raise _disagree(ctts, f"'ctts' counts {total} samples but 'stsz' has {count}")
        cts = dts + np.repeat(
            np.asarray(entries["sample_offset"], np.int64),
            np.asarray(entries["sample_count"], np.int64),
        )

    sync = np.ones(count, bool)
    stss = stbl.first("stss")
    if stss is not None and stss.fields is not None:
        numbers = np.asarray(stss.fields["sample_number"], np.int64)
        if len(numbers) and (numbers.min() < 1 or numbers.max() > count):
            raise _disagree(
                stss, f"'stss' names sample {int(numbers.max())} of a track with {count} samples"
            )
        sync[:] = False
        sync[numbers - 1] = True

    offsets = _chunk_layout(stbl, sizes, count, file_size)
    return SampleLayout(offsets, sizes, dts, cts, sync, len(_chunk_offsets(stbl)[1]), last_duration)


def _chunk_offsets(stbl: Box) -> tuple[Box, np.ndarray[Any, Any]]:
    box = stbl.first("stco") or stbl.first("co64")
    if box is None or box.fields is None:
        raise Mp4fbaError(
            "the sample table has neither 'stco' nor 'co64'",
            path=stbl.path,
            byte=stbl.offset,
            rule="ISO/IEC 14496-12 §8.7.5",
        )
    return box, np.asarray(box.fields["chunk_offset"], np.uint64)


def _chunk_layout(
    stbl: Box, sizes: np.ndarray[Any, Any], count: int, file_size: int
) -> np.ndarray[Any, Any]:
    stco, chunk_offsets = _chunk_offsets(stbl)
    stsc = _need(stbl, "stsc")
    entries = stsc.fields["entries"]  # type: ignore[index]
    chunks = len(chunk_offsets)
    first = np.asarray(entries["first_chunk"], np.int64)
    per = np.asarray(entries["samples_per_chunk"], np.int64)
    if len(first) == 0:
        if count:
            raise _disagree(stsc, f"'stsc' is empty but the track has {count} samples")
        return np.zeros(0, np.uint64)
    if first[0] != 1 or np.any(np.diff(first) <= 0) or first[-1] > chunks:
        raise _disagree(
            stsc,
            "'stsc' first_chunk values must start at 1, increase, and name "
            f"chunks that 'stco' has ({chunks})",
        )
    runs = np.diff(np.append(first, chunks + 1))
    if int((runs * per).sum()) != count:
        raise _disagree(
            stsc,
            f"'stsc' puts {int((runs * per).sum())} samples in the chunks but 'stsz' has {count}",
        )
    per_chunk = np.repeat(per, runs)
    chunk_of_sample = np.repeat(np.arange(chunks), per_chunk)
    before = (
        np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.uint64)
        if count
        else np.zeros(0, np.uint64)
    )
    first_sample = np.concatenate(([0], np.cumsum(per_chunk)[:-1])).astype(np.int64)
    base = before[np.minimum(first_sample[chunk_of_sample], max(count - 1, 0))] if count else before
    offsets: np.ndarray = chunk_offsets[chunk_of_sample] + (before - base)
    ends = offsets + sizes
    if count and int(ends.max()) > file_size:
        bad = int(np.argmax(ends > file_size))
        raise Mp4fbaError(
            f"sample {bad + 1} lies at bytes {int(offsets[bad])}..{int(ends[bad])}, "
            f"past the end of the file ({file_size} bytes)",
            path=stco.path,
            byte=stco.offset,
            rule=RULE,
        )
    return offsets
