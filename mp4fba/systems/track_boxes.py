"""The boxes of the muxed file's 'moov': per track 'trak' (tkhd, edts, tref, mdia with the sample
entry and its 'esds', sample tables) and the 'moov' with 'mvhd' and 'iods' (14496-12 §8,
14496-14 §3)."""

from __future__ import annotations

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box, make
from mp4fba.systems.mux_track import MuxTrack
from mp4fba.systems.tables import build_sample_table_boxes

MOVIE_TIMESCALE = 1000


def _bitrates(track: MuxTrack) -> tuple[int, int, int]:
    sizes = np.array([len(s.data) for s in track.samples], np.int64)
    if not len(sizes):
        return 0, 0, 0
    scale = track.stream.timescale
    duration = int(track.dts[-1]) + track.last_duration
    avg = int(sizes.sum() * 8 * scale // duration) if duration else 0
    second = track.dts // scale
    peak = int(np.bincount(second, weights=sizes).max() * 8)
    return int(sizes.max()), max(peak, avg), avg


def _esds(track: MuxTrack) -> Box:
    buffer_size, max_bitrate, avg_bitrate = _bitrates(track)
    stream = track.stream
    config = od.DecoderConfigDescriptor(
        objectTypeIndication=stream.object_type
        if stream.object_type is not None
        else track.kind.object_type,
        streamType=stream.stream_type if stream.stream_type is not None else track.kind.stream_type,
        bufferSizeDB=min(buffer_size, 0xFFFFFF),
        maxBitrate=min(max_bitrate, 0xFFFFFFFF),
        avgBitrate=min(avg_bitrate, 0xFFFFFFFF),
        decSpecificInfo=od.DecoderSpecificInfo(stream.decoder_specific_info)
        if stream.decoder_specific_info
        else None,
    )
    scene = track.scene_esd
    # GPAC writes ES_ID 0 and no OCR_ES_ID in esds: the track ID names the stream (14496-14).
    esd = od.ES_Descriptor(
        ES_ID=0,
        streamPriority=scene.streamPriority if scene else 0,
        decConfigDescr=config,
        slConfigDescr=od.SLConfigDescriptor(predefined=2),
        extra=list(scene.extra) if scene else [],
    )
    return make("esds", {"ES": esd})


def _sample_entry(track: MuxTrack) -> Box:
    return make(
        track.kind.sample_entry, track.kind.sample_entry_fields(track.stream), [_esds(track)]
    )


def _presentation_size(track: MuxTrack) -> dict[str, int]:
    """tkhd width and height (16.16) of a visual track: the sample entry's size."""
    size = track.kind.picture_size()
    if size is None:
        return {}
    width, height = size
    return {"width": width << 16, "height": height << 16}


def _media_header(track: MuxTrack) -> Box:
    header = track.kind.media_header
    return make(header, {"flags": 1} if header == "vmhd" else {})


def duration_in_movie(track: MuxTrack) -> int:
    """The track's duration in movie ticks, empty edit included, rounded up; 'mvhd' takes the
    longest, so the two always agree (14496-12 §8.2.2, §8.3.2)."""
    media = int(track.dts[-1]) + track.last_duration if len(track.dts) else 0
    return -(-(track.start + media) * MOVIE_TIMESCALE // track.stream.timescale)


def track_box(track: MuxTrack, movie_duration: int, large_offsets: bool) -> Box:
    stream, scale = track.stream, track.stream.timescale
    media_duration = int(track.dts[-1]) + track.last_duration if len(track.dts) else 0
    stbl = make("stbl", children=[make("stsd", {"entry_count": 1}, [_sample_entry(track)])])
    sizes = np.array([len(s.data) for s in track.samples], np.int64)
    sync = np.array([s.is_sync for s in track.samples], bool)
    stbl.children += build_sample_table_boxes(
        track.dts,
        track.cts,
        sizes,
        sync,
        track.last_duration,
        np.array([c[0] for c in track.chunks], np.int64),
        np.array(track.chunk_offsets, np.uint64),
        large_offsets=large_offsets,
        compact_sizes=track.compact_sizes,
    )
    label = stream.name or f"mp4fba {track.kind.label}"
    mdia = make(
        "mdia",
        children=[
            make(
                "mdhd",
                {
                    "version": 1 if media_duration > 0xFFFFFFFF else 0,
                    "timescale": scale,
                    "duration": media_duration,
                },
            ),
            make(
                "hdlr", {"handler_type": track.kind.handler, "name": label.encode("utf-8") + b"\0"}
            ),
            make(
                "minf",
                children=[
                    _media_header(track),
                    make(
                        "dinf",
                        children=[make("dref", {"entry_count": 1}, [make("url ", {"flags": 1})])],
                    ),
                    stbl,
                ],
            ),
        ],
    )
    start_movie = track.start * MOVIE_TIMESCALE // scale
    track_duration = duration_in_movie(track)
    children = [
        make(
            "tkhd",
            {
                "version": 1 if track_duration > 0xFFFFFFFF else 0,
                "flags": 0x3,
                "track_ID": track.track_id,
                "duration": track_duration,
                "volume": 0x0100 if track.kind.handler == "soun" else 0,
                **_presentation_size(track),
            },
        )
    ]
    if track.start:
        if start_movie * scale != track.start * MOVIE_TIMESCALE:
            raise Mp4fbaError(
                f"track {track.track_id}: its first decoding time is not a whole "
                "number of milliseconds"
            )
        entries = np.zeros(
            2,
            [
                ("segment_duration", ">u4"),
                ("media_time", ">i4"),
                ("media_rate_integer", ">i2"),
                ("media_rate_fraction", ">i2"),
            ],
        )
        entries[0] = (start_movie, -1, 1, 0)  # an empty edit: the track starts later
        entries[1] = (track_duration - start_movie, 0, 1, 0)
        children.append(
            make("edts", children=[make("elst", {"entry_count": 2, "entries": entries})])
        )
    references = {**track.stream.references, **track.references}
    if references:
        children.append(
            make(
                "tref",
                children=[make(kind, {"track_IDs": ids}) for kind, ids in references.items()],
            )
        )
    children.append(mdia)
    return make("trak", children=children)


def movie_box(tracks: list[MuxTrack], root: od.InitialObjectDescriptor, large_offsets: bool) -> Box:
    duration = max((duration_in_movie(t) for t in tracks), default=0)
    return make(
        "moov",
        children=[
            make(
                "mvhd",
                {
                    "version": 1 if duration > 0xFFFFFFFF else 0,
                    "timescale": MOVIE_TIMESCALE,
                    "duration": duration,
                    "next_track_ID": max(t.track_id for t in tracks) + 1 if tracks else 1,
                },
            ),
            make("iods", {"OD": root}),
            *[track_box(t, duration, large_offsets) for t in tracks],
        ],
    )


FILE_TYPE = make(
    "ftyp", {"major_brand": "isom", "minor_version": 1, "compatible_brands": ["isom", "mp41"]}
)
