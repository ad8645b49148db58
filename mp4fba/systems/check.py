"""`mp4fba check` for MP4 files: box structure, sample tables, the 14496-1/-14 descriptors, and
the streams the tracks carry (FBA, BIFS, TTSI, OD), each problem placed in its track and sample.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems import kinds
from mp4fba.systems.boxes import Box, walk
from mp4fba.systems.demux import Mp4File, Mp4Track, read_mp4
from mp4fba.systems.fragments import IndexedTrack, fragment_problems, segment_index_problems
from mp4fba.systems.problems import ISO14, StreamProblem
from mp4fba.systems.problems import problem as _problem

__all__ = ["StreamProblem", "check"]

# the handler each streamType's track takes (14496-14 §3.1.3, after 14496-1 Table 6)
HANDLER_OF_STREAM_TYPE = {
    1: "odsm",
    2: "crsm",
    3: "sdsm",
    4: "vide",
    5: "soun",
    6: "m7sm",
    7: "ipsm",
    8: "ocsm",
    9: "mjsm",
}


def _structure(mp4: Mp4File) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = []
    names = [b.name for b in mp4.boxes]
    if not names or names[0] != "ftyp":
        problems.append(
            _problem(
                "the file does not start with an 'ftyp' box", rule="ISO/IEC 14496-12 §4.3", byte=0
            )
        )
    if names.count("moov") != 1:
        problems.append(
            _problem(
                f"the file has {names.count('moov')} 'moov' boxes, not one",
                rule="ISO/IEC 14496-12 §8.2.1",
                byte=0,
            )
        )

    def leftover(box: Box, depth: int) -> None:
        if box.trailing:
            problems.append(
                _problem(
                    f"'{box.name}' has {len(box.trailing)} byte(s) after its fields",
                    box,
                    rule="ISO/IEC 14496-12 §4.2",
                )
            )

    walk(mp4.boxes, leftover)
    return problems


def _iod(mp4: Mp4File) -> list[Mp4fbaError]:
    moov = next(b for b in mp4.boxes if b.name == "moov")
    iods = moov.first("iods")
    if iods is None:
        systems = [t for t in mp4.tracks if t.handler in ("sdsm", "odsm")]
        if not systems:
            return []  # a plain audio/video file: nothing needs the IOD
        return [
            _problem(
                "'moov' has no 'iods' box, so a player cannot find the scene and OD tracks",
                moov,
                rule=f"{ISO14} §3.1.2",
            )
        ]
    iod = mp4.iod
    if iod is None or iod.tag != od.MP4_IOD_TAG:
        return [
            _problem("the 'iods' box must hold an MP4_IOD (tag 0x10)", iods, rule=f"{ISO14} §3.1.2")
        ]
    ids = {t.track_id for t in mp4.tracks}
    return [
        _problem(
            f"the IOD's ES_ID_Inc names track {inc.Track_ID}, which does not exist",
            iods,
            rule=f"{ISO14} §3.1.2.1",
        )
        for inc in iod.esIdIncDescr
        if inc.Track_ID not in ids
    ]


def _esds(track: Mp4Track, trak: Box) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = []
    if track.handler == "vide" and track.sample_entry == "mp4s":
        problems.append(
            _problem(
                "a 'vide' track has the 'mp4s' sample entry: readers parse it as a "
                "VisualSampleEntry (MP4Box prints nonsense sizes, ffprobe overreads 'stsd'); an "
                "MPEG-4 visual stream takes 'mp4v'",
                trak,
                rule=f"{ISO14} §3.1.3",
            )
        )
    esd = track.es_descriptor
    if esd is None:
        if track.sample_entry in ("mp4s", "mp4v", "mp4a"):
            problems.append(
                _problem(
                    f"the '{track.sample_entry}' sample entry has no 'esds'",
                    trak,
                    rule=f"{ISO14} §3.1.2",
                )
            )
        return problems
    if esd.slConfigDescr is None or esd.slConfigDescr.predefined != od.SL_PREDEFINED_MP4:
        problems.append(
            _problem(
                "the esds SLConfigDescriptor must be predefined = 2 (MP4)",
                trak,
                rule=f"{ISO14} §3.1.2",
            )
        )
    if esd.URLstring is not None:
        problems.append(
            _problem(
                "the esds ES_Descriptor has a URL: the stream is in the file",
                trak,
                rule=f"{ISO14} §3.1.2",
            )
        )
    dcd = esd.decConfigDescr
    if dcd is None:
        problems.append(
            _problem(
                "the ES_Descriptor has no DecoderConfigDescriptor",
                trak,
                rule="ISO/IEC 14496-1 §7.2.6.5",
            )
        )
        return problems
    expected = HANDLER_OF_STREAM_TYPE.get(dcd.streamType)
    if expected is not None and expected != track.handler:
        problems.append(
            _problem(
                f"streamType {dcd.streamType} belongs in a '{expected}' track, "
                f"not '{track.handler}'",
                trak,
                rule=f"{ISO14} §3.1.3",
            )
        )
    dsi = dcd.decSpecificInfo.data if dcd.decSpecificInfo else b""
    kind = kinds.of_config(dcd.streamType, dcd.objectTypeIndication)
    try:
        found = kind.decoder_specific_info_problems(dsi) if kind is not None else []
    except Mp4fbaError as error:
        problems.append(
            _problem(
                f"the DecoderSpecificInfo is malformed: {error.message}",
                trak,
                rule=error.rule or "ISO/IEC 14496-1 §7.2.6.7",
            )
        )
    else:
        problems += [_problem(message, trak, rule=rule) for message, rule in found]
    return problems


def _tables(track: Mp4Track, trak: Box) -> list[Mp4fbaError]:
    problems = []
    stss = trak.find("mdia/minf/stbl/stss")
    if stss is not None and stss.fields is not None:
        numbers = np.asarray(stss.fields["sample_number"], np.int64)
        if np.any(np.diff(numbers) <= 0):
            problems.append(
                _problem(
                    "'stss' sample numbers must increase", stss, rule="ISO/IEC 14496-12 §8.6.2"
                )
            )
    layout = track.layout
    media = int(layout.dts[-1]) + layout.last_duration if len(layout.dts) else 0
    if track.duration and track.duration < media:
        mdhd = trak.find("mdia/mdhd")
        problems.append(
            _problem(
                f"'mdhd' duration {track.duration} is shorter than the samples ({media})",
                mdhd,
                rule="ISO/IEC 14496-12 §8.4.2",
            )
        )
    return problems


def _stream(mp4: Mp4File, track: Mp4Track, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
    """The problems of the stream `track` carries (nothing for kinds not known here)."""
    kind = kinds.find(track.kind)
    return kind.check_track(mp4, track, trak, bap_steps) if kind is not None else []


# a reader failing with anything but Mp4fbaError: reported as a problem, and a bug to fix
READER_FAILURE = "mp4fba reader failure"


def _guarded(
    what: str, trak: Box | None, run: Callable[[], list[Mp4fbaError]]
) -> list[Mp4fbaError]:
    """`run()`, with a failure of a reader turned into a problem instead of a crash."""
    try:
        return run()
    except Mp4fbaError as error:
        return [error.located(path=trak.path if trak is not None else None)]
    except (
        RecursionError,
        MemoryError,
        ValueError,
        TypeError,
        IndexError,
        KeyError,
        OverflowError,
        AttributeError,
        ZeroDivisionError,
    ) as error:
        return [
            _problem(
                f"{what} could not be read ({type(error).__name__}: {error}); "
                "mp4fba treats this as malformed input",
                trak,
                rule=READER_FAILURE,
                byte=None if trak else 0,
            )
        ]


def check(data: bytes, name: str, **options: Any) -> list[Mp4fbaError]:
    """Every problem found in an MP4 file: boxes, tables and descriptors with box path and byte
    offset; stream problems as `StreamProblem`s (track, sample, bit in sample and in file).

    Options: `bap_steps` ("std"/"visage") for FBA tracks; `streams=False` checks the container
    only (boxes, tables, descriptors and the OD stream), not the FBA/BIFS/TTSI samples.
    """
    files: list[Mp4File] = []

    def read() -> list[Mp4fbaError]:
        files.append(read_mp4(data))
        return []

    problems = _guarded("the file", None, read)
    if files:
        problems += check_file(files[0], name, **options)
    return [p.located(file=name) for p in problems]


def check_file(mp4: Mp4File, name: str, **options: Any) -> list[Mp4fbaError]:
    """`check` of an MP4 file already read (`read_mp4`), with the same options."""
    bap_steps = str(options.get("bap_steps") or "std")
    inside = bool(options.get("streams", True))
    problems = _guarded("the box tree", None, lambda: _structure(mp4) + _iod(mp4))
    problems += _guarded(
        "the movie fragments",
        None,
        lambda: fragment_problems(mp4.fragments, {t.track_id: t.kind for t in mp4.tracks}),
    )
    problems += _guarded(
        "the segment index",
        None,
        lambda: segment_index_problems(
            mp4.boxes, {t.track_id: IndexedTrack(t.timescale, t.layout) for t in mp4.tracks}
        ),
    )
    moov = next(b for b in mp4.boxes if b.name == "moov")
    for track, trak in zip(mp4.tracks, moov.all("trak")):
        problems += _guarded(
            f"track {track.track_id}", trak, _track_checks(mp4, track, trak, bap_steps, inside)
        )
    return [p.located(file=name) for p in problems]


def _track_checks(
    mp4: Mp4File, track: Mp4Track, trak: Box, bap_steps: str, inside: bool
) -> Callable[[], list[Mp4fbaError]]:
    def run() -> list[Mp4fbaError]:
        problems = _esds(track, trak) + _tables(track, trak)
        kind = kinds.find(track.kind)
        if inside or (kind is not None and kind.checked_with_container):
            problems += _stream(mp4, track, trak, bap_steps)
        return problems

    return run
