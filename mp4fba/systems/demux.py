"""The MP4 demuxer: tracks, their descriptors and access units (bytes, DTS, CTS, sync) back out.

Reads from bytes or an mmap without copying the media data; every size and table is checked
(`tables.read_sample_layout`). `streams()` gives back the `ElementaryStream`s the muxer took.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import SNIFF_BYTES, looks_like, map_file, sniff_kind
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box, read_boxes
from mp4fba.systems.fragments import TrackFragment, extend_layouts
from mp4fba.systems.kinds import kind_of_es_descriptor
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind, ms_of_ticks, track_samples
from mp4fba.systems.tables import SampleLayout, read_sample_layout


@dataclass
class Mp4Track:
    """One track: identity, descriptors and where its samples are."""

    track_id: int
    handler: str
    kind: StreamKind  # by streamType and DecoderSpecificInfo (systems/kinds/)
    sample_entry: str
    timescale: int
    es_descriptor: od.ES_Descriptor | None
    references: dict[str, list[int]]
    layout: SampleLayout
    start: int  # media ticks before the first sample (leading empty edits)
    duration: int  # mdhd duration, media ticks
    path: str
    name: str = ""

    @property
    def decoder_specific_info(self) -> bytes:
        """The DecoderSpecificInfo bytes (b"" when there is none)."""
        esd = self.es_descriptor
        dsi = esd.decConfigDescr.decSpecificInfo if esd and esd.decConfigDescr else None
        return dsi.data if dsi is not None else b""

    @property
    def object_type(self) -> int | None:
        """objectTypeIndication of the esds, if any."""
        esd = self.es_descriptor
        return esd.decConfigDescr.objectTypeIndication if esd and esd.decConfigDescr else None

    @property
    def stream_type(self) -> int | None:
        """streamType of the esds, if any."""
        esd = self.es_descriptor
        return esd.decConfigDescr.streamType if esd and esd.decConfigDescr else None


@dataclass
class Mp4File:
    """A parsed MP4 file: the box tree, the IOD and the tracks; `data` holds the bytes."""

    boxes: list[Box]
    data: Any
    iod: od.InitialObjectDescriptor | None
    tracks: list[Mp4Track] = field(default_factory=list)
    major_brand: str = ""
    compatible_brands: list[str] = field(default_factory=list)
    fragments: list[TrackFragment] = field(default_factory=list)  # 'traf's, in file order

    def track(self, track_id: int) -> Mp4Track:
        """The track with `track_id`."""
        for track in self.tracks:
            if track.track_id == track_id:
                return track
        raise Mp4fbaError(f"the file has no track {track_id}")


def _need(parent: Box, path: str) -> Box:
    box = parent.find(path)
    if box is None:
        raise Mp4fbaError(
            f"'{parent.name}' has no '{path}'",
            path=parent.path,
            byte=parent.offset,
            rule="ISO/IEC 14496-12 §8",
        )
    return box


def _leading_empty_edit(trak: Box, movie_timescale: int, media_timescale: int) -> int:
    elst = trak.find("edts/elst")
    if elst is None or elst.fields is None or not movie_timescale:
        return 0
    shift = 0
    for entry in elst.fields["entries"]:
        if int(entry["media_time"]) != -1:
            break
        shift += int(entry["segment_duration"])
    return shift * media_timescale // movie_timescale


def _read_track(trak: Box, movie_timescale: int, file_size: int) -> Mp4Track:
    tkhd = _need(trak, "tkhd")
    mdhd = _need(trak, "mdia/mdhd")
    hdlr = _need(trak, "mdia/hdlr")
    stbl = _need(trak, "mdia/minf/stbl")
    stsd = _need(stbl, "stsd")
    timescale = int(mdhd.fields["timescale"])  # type: ignore[index]
    if timescale == 0:
        raise Mp4fbaError(
            "the media timescale is 0",
            path=mdhd.path,
            byte=mdhd.offset,
            rule="ISO/IEC 14496-12 §8.4.2",
        )
    entry = stsd.children[0] if stsd.children else None
    esds = None
    if entry is not None:  # a QuickTime sound description keeps it in 'wave'
        esds = entry.first("esds") or entry.find("wave/esds")
    esd = esds.fields["ES"] if esds is not None and esds.fields is not None else None
    if esds is not None and esd is not None and not isinstance(esd, od.ES_Descriptor):
        raise Mp4fbaError(
            "the 'esds' box does not hold an ES_Descriptor",
            path=esds.path,
            byte=esds.offset,
            rule="ISO/IEC 14496-14 §3.1.2",
        )
    handler = hdlr.fields["handler_type"]  # type: ignore[index]
    references = {}
    tref = trak.first("tref")
    if tref is not None:
        references = {
            c.name: [int(i) for i in c.fields["track_IDs"]]
            for c in tref.children
            if c.fields is not None
        }
    name = bytes(hdlr.fields["name"]).split(b"\0")[0].decode("utf-8", "replace")  # type: ignore
    return Mp4Track(
        track_id=int(tkhd.fields["track_ID"]),  # type: ignore[index]
        handler=handler,
        kind=kind_of_es_descriptor(esd),
        sample_entry=entry.name if entry is not None else "",
        timescale=timescale,
        es_descriptor=esd,
        references=references,
        layout=read_sample_layout(stbl, file_size),
        start=_leading_empty_edit(trak, movie_timescale, timescale),
        duration=int(mdhd.fields["duration"]),  # type: ignore[index]
        path=trak.path,
        name=name,
    )


def read_mp4(data: Any) -> Mp4File:
    """Parse an MP4 file held in `data` (bytes, memoryview or mmap)."""
    reason = _plainly_not_mp4(data)
    if reason is not None:
        raise Mp4fbaError(reason, byte=0)
    boxes = read_boxes(data)
    top = {b.name for b in boxes}
    if "moov" not in top:
        raise Mp4fbaError("the file has no 'moov' box", byte=0, rule="ISO/IEC 14496-12 §8.2.1")
    moov = next(b for b in boxes if b.name == "moov")
    mvhd = _need(moov, "mvhd")
    movie_timescale = int(mvhd.fields["timescale"])  # type: ignore[index]
    iods = moov.first("iods")
    iod = iods.fields["OD"] if iods is not None and iods.fields is not None else None
    ftyp = next((b for b in boxes if b.name == "ftyp"), None)
    result = Mp4File(boxes, data, iod if isinstance(iod, od.InitialObjectDescriptor) else None)
    if ftyp is not None and ftyp.fields is not None:
        result.major_brand = ftyp.fields["major_brand"]
        result.compatible_brands = list(ftyp.fields["compatible_brands"])
    result.tracks = [_read_track(t, movie_timescale, len(data)) for t in moov.all("trak")]
    if moov.first("mvex") is not None:
        _add_fragments(result, moov)
    elif "moof" in top:
        moof = next(b for b in boxes if b.name == "moof")
        raise Mp4fbaError(
            "the file has movie fragments ('moof') but its 'moov' has no 'mvex' to say so",
            path=moof.path,
            byte=moof.offset,
            rule="ISO/IEC 14496-12 §8.8.1",
        )
    return result


def _plainly_not_mp4(data: Any) -> str | None:
    """Why `data` cannot be an MP4 file when it is plainly something else (None when it may
    be one: a known first box, or any box whose size fits the file and whose type is text)."""
    head = bytes(data[:SNIFF_BYTES])
    kind = sniff_kind(head)
    if kind == "mp4":
        return None
    size = int.from_bytes(head[:4], "big")
    named = len(head) >= 8 and all(0x20 <= b < 0x7F for b in head[4:8])
    if kind == "text" and named and (size in (0, 1) or 8 <= size <= len(data)):
        return None
    if not head:
        return "the file is empty"
    return f"this is not an MP4 file (which begins with a box such as ftyp): {looks_like(head)}"


def _add_fragments(mp4: Mp4File, moov: Box) -> None:
    """Append the samples of the movie fragments to the tracks (fragments.py)."""
    layouts, mp4.fragments = extend_layouts(
        {t.track_id: t.layout for t in mp4.tracks}, mp4.boxes, moov, len(mp4.data)
    )
    for track in mp4.tracks:
        track.layout = layouts[track.track_id]
        if len(track.layout.dts):
            end = int(track.layout.dts[-1]) + track.layout.last_duration
            track.duration = max(track.duration, end)  # 'mdhd' says 0 when fragments follow


def open_mp4(path: str | os.PathLike[str]) -> Mp4File:
    """Parse the MP4 file at `path` through an mmap (media data is read only when asked for)."""
    data = map_file(path)
    try:
        return read_mp4(data)
    except Mp4fbaError as error:
        raise error.located(file=str(path)) from None


def samples(mp4: Mp4File, track: Mp4Track) -> list[Sample]:
    """The access units of `track`: bytes, DTS and CTS in ms, sync flag."""
    return track_samples(mp4, track)


def streams(mp4: Mp4File) -> list[ElementaryStream]:
    """Every track as the `ElementaryStream` the muxer would take (OD AUs as stored)."""
    out = []
    for track in mp4.tracks:
        last = track.layout.last_duration
        out.append(
            ElementaryStream(
                kind=track.kind,
                decoder_specific_info=track.decoder_specific_info,
                samples=samples(mp4, track),
                es_id=track.track_id,
                object_type=track.object_type,
                stream_type=track.stream_type,
                timescale=track.timescale,
                last_duration_ms=ms_of_ticks(last, track.timescale),
                name=track.name,
                references=track.references,
            )
        )
    return out
