"""`mp4fba check` for MP4 files: box structure, sample tables, the 14496-1/-14 descriptors, and
the streams the tracks carry (FBA, BIFS, TTSI, OD), each problem placed in its track and sample.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from itertools import takewhile
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError, Mp4fbaWarning
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box, walk
from mp4fba.systems.configs import (
    VISUAL_OBJECT_TYPE_FBA,
    parse_audio_specific_config,
    parse_fba_decoder_specific_info,
)
from mp4fba.systems.demux import Mp4File, Mp4Track, read_mp4
from mp4fba.systems.fragments import IndexedTrack, fragment_problems, segment_index_problems

ISO14 = "ISO/IEC 14496-14"
HANDLER_OF_STREAM_TYPE = {1: "odsm", 2: "crsm", 3: "sdsm", 4: "vide", 5: "soun", 6: "m7sm",
                          7: "ipsm", 8: "ocsm", 9: "mjsm"}
FBA_PROFILES = {0x61, 0x62, 0x63, 0x64}  # Simple Face Animation / Simple FBA, L1/L2


def _problem(message: str, box: Box | None = None, rule: str = ISO14, **where: Any) -> Mp4fbaError:
    if box is not None:
        where.setdefault("path", box.path)
        where.setdefault("byte", box.offset)
    return Mp4fbaError(message, rule=rule, **where)


def _structure(mp4: Mp4File) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = []
    names = [b.name for b in mp4.boxes]
    if not names or names[0] != "ftyp":
        problems.append(_problem("the file does not start with an 'ftyp' box",
                                 rule="ISO/IEC 14496-12 §4.3", byte=0))
    if names.count("moov") != 1:
        problems.append(_problem(f"the file has {names.count('moov')} 'moov' boxes, not one",
                                 rule="ISO/IEC 14496-12 §8.2.1", byte=0))

    def leftover(box: Box, depth: int) -> None:
        if box.trailing:
            problems.append(_problem(f"'{box.name}' has {len(box.trailing)} byte(s) after its "
                                     "fields", box, rule="ISO/IEC 14496-12 §4.2"))
    walk(mp4.boxes, leftover)
    return problems


def _iod(mp4: Mp4File) -> list[Mp4fbaError]:
    moov = next(b for b in mp4.boxes if b.name == "moov")
    iods = moov.first("iods")
    if iods is None:
        systems = [t for t in mp4.tracks if t.handler in ("sdsm", "odsm")]
        if not systems:
            return []  # a plain audio/video file: nothing needs the IOD
        return [_problem("'moov' has no 'iods' box, so a player cannot find the scene and OD "
                         "tracks", moov, rule=f"{ISO14} §3.1.2")]
    iod = mp4.iod
    if iod is None or iod.tag != od.MP4_IOD_TAG:
        return [_problem("the 'iods' box must hold an MP4_IOD (tag 0x10)", iods,
                         rule=f"{ISO14} §3.1.2")]
    ids = {t.track_id for t in mp4.tracks}
    return [_problem(f"the IOD's ES_ID_Inc names track {inc.track_id}, which does not exist",
                     iods, rule=f"{ISO14} §3.1.2.1")
            for inc in iod.es_id_incs if inc.track_id not in ids]


def _esds(track: Mp4Track, trak: Box) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = []
    if track.handler == "vide" and track.sample_entry == "mp4s":
        problems.append(_problem(
            "a 'vide' track has the 'mp4s' sample entry: readers parse it as a "
            "VisualSampleEntry (MP4Box prints nonsense sizes, ffprobe overreads 'stsd'); an "
            "MPEG-4 visual stream takes 'mp4v'", trak, rule=f"{ISO14} §3.1.3"))
    esd = track.es_descriptor
    if esd is None:
        if track.sample_entry in ("mp4s", "mp4v", "mp4a"):
            problems.append(_problem(f"the '{track.sample_entry}' sample entry has no 'esds'",
                                     trak, rule=f"{ISO14} §3.1.2"))
        return problems
    if esd.sl_config is None or esd.sl_config.predefined != od.SL_PREDEFINED_MP4:
        problems.append(_problem("the esds SLConfigDescriptor must be predefined = 2 (MP4)",
                                 trak, rule=f"{ISO14} §3.1.2"))
    if esd.url is not None:
        problems.append(_problem("the esds ES_Descriptor has a URL: the stream is in the file",
                                 trak, rule=f"{ISO14} §3.1.2"))
    dcd = esd.decoder_config
    if dcd is None:
        problems.append(_problem("the ES_Descriptor has no DecoderConfigDescriptor", trak,
                                 rule="ISO/IEC 14496-1 §7.2.6.5"))
        return problems
    expected = HANDLER_OF_STREAM_TYPE.get(dcd.stream_type)
    if expected is not None and expected != track.handler:
        problems.append(_problem(f"streamType {dcd.stream_type} belongs in a '{expected}' track, "
                                 f"not '{track.handler}'", trak, rule=f"{ISO14} §3.1.3"))
    dsi = dcd.decoder_specific_info.data if dcd.decoder_specific_info else b""
    try:
        if dcd.stream_type == 4 and dcd.object_type_indication == 0x20 and dsi[:4] == \
                b"\x00\x00\x01\xb0":
            visual = parse_fba_decoder_specific_info(dsi)
            if visual.visual_object_type == VISUAL_OBJECT_TYPE_FBA and \
                    visual.profile_and_level_indication not in FBA_PROFILES:
                problems.append(_problem(
                    f"an FBA object with profile_and_level_indication "
                    f"0x{visual.profile_and_level_indication:02X}, not a face/FBA profile",
                    trak, rule="ISO/IEC 14496-2 Annex N"))
        if dcd.stream_type == 5 and dcd.object_type_indication == 0x40:
            parse_audio_specific_config(dsi)  # a TTSI config is read in full (tts.ttsi)
    except Mp4fbaError as error:
        problems.append(_problem(f"the DecoderSpecificInfo is malformed: {error.message}", trak,
                                 rule=error.rule or "ISO/IEC 14496-1 §7.2.6.7"))
    return problems


def _tables(track: Mp4Track, trak: Box) -> list[Mp4fbaError]:
    problems = []
    stss = trak.find("mdia/minf/stbl/stss")
    if stss is not None and stss.fields is not None:
        numbers = np.asarray(stss.fields["sample_number"], np.int64)
        if np.any(np.diff(numbers) <= 0):
            problems.append(_problem("'stss' sample numbers must increase", stss,
                                     rule="ISO/IEC 14496-12 §8.6.2"))
    layout = track.layout
    media = int(layout.dts[-1]) + layout.last_duration if len(layout.dts) else 0
    if track.duration and track.duration < media:
        mdhd = trak.find("mdia/mdhd")
        problems.append(_problem(f"'mdhd' duration {track.duration} is shorter than the samples "
                                 f"({media})", mdhd, rule="ISO/IEC 14496-12 §8.4.2"))
    return problems


def _od_stream(mp4: Mp4File, track: Mp4Track, trak: Box) -> list[Mp4fbaError]:
    problems = []
    mpod = track.references.get("mpod", [])
    ids = {t.track_id for t in mp4.tracks}
    for target in mpod:
        if target not in ids:
            problems.append(_problem(f"'mpod' names track {target}, which does not exist", trak,
                                     rule=f"{ISO14} §3.1.4"))
    found = _samples_of(mp4, track, trak)
    for number, data in enumerate(found.data, 1):
        where: dict[str, Any] = {"path": f"{trak.path} sample {number}"}
        try:
            commands = od.parse_od_commands(data)
        except Mp4fbaError as error:
            problems.append(found.at(number, _bit_of(error) or 0,
                                     f"OD access unit: {error.message}",
                                     "ISO/IEC 14496-1 §7.2.5"))
            continue
        for command in commands:
            items = command.object_descriptors if isinstance(command, od.ObjectDescriptorUpdate) \
                else []
            for item in items:
                if not isinstance(item, (od.ObjectDescriptor, od.InitialObjectDescriptor)):
                    continue
                if item.es_descriptors:
                    problems.append(_problem(
                        f"OD {item.object_descriptor_id} holds ES_Descriptors; in MP4 files "
                        "they are ES_ID_Refs into 'mpod'", rule=f"{ISO14} §3.1.4", **where))
                for ref in item.es_id_refs:
                    if not 1 <= ref.ref_index <= len(mpod):
                        problems.append(_problem(
                            f"OD {item.object_descriptor_id}: ES_ID_Ref {ref.ref_index} is "
                            f"outside 'mpod' ({len(mpod)} entries)", rule=f"{ISO14} §3.1.4",
                            **where))
    return problems


# -- the streams inside the tracks ---------------------------------------------------------------

class StreamProblem(Mp4fbaError):
    """A problem inside a track's stream: the track, the sample (numbered from 1 as in 'stss')
    and the bit inside that sample; `bit`/`byte` are the same place counted in the file."""

    def __init__(self, message: str, *, track_id: int, sample: int, sample_bit: int,
                 file_bit: int, trak_path: str, rule: str | None = None) -> None:
        self.track_id = track_id
        self.sample = sample
        self.sample_bit = sample_bit
        self.box_path = trak_path
        path = (f"{trak_path} (track {track_id}) sample {sample} at sample bit {sample_bit} "
                f"(sample byte {sample_bit // 8}, bit {sample_bit % 8}); in the file")
        super().__init__(message, byte=file_bit // 8, bit=file_bit, path=path, rule=rule)


@dataclass
class _Samples:
    """One track's samples as the checker sees them: bytes, file offsets, sync flags, times."""

    track: Mp4Track
    trak: Box
    data: list[bytes]
    offsets: list[int]
    sync: list[bool]
    cts: list[int]  # media ticks, edit shift included

    def at(self, number: int, sample_bit: int, message: str, rule: str | None) -> StreamProblem:
        """A problem at bit `sample_bit` of sample `number` (from 1)."""
        return StreamProblem(message, track_id=self.track.track_id, sample=number,
                             sample_bit=sample_bit,
                             file_bit=8 * self.offsets[number - 1] + sample_bit,
                             trak_path=self.trak.path, rule=rule)

    def in_track(self, message: str, rule: str | None) -> Mp4fbaError:
        """A problem of the track as a whole (no sample to point at)."""
        return _problem(message, self.trak, rule=rule or ISO14)


def _samples_of(mp4: Mp4File, track: Mp4Track, trak: Box) -> _Samples:
    layout = track.layout
    offsets = [int(o) for o in layout.offsets.tolist()]
    sizes = [int(s) for s in layout.sizes.tolist()]
    return _Samples(track, trak, [bytes(mp4.data[o:o + n]) for o, n in zip(offsets, sizes)],
                    offsets, [bool(s) for s in layout.sync.tolist()],
                    [track.start + int(t) for t in layout.cts.tolist()])


def _bit_of(error: Mp4fbaError) -> int | None:
    if error.bit is not None:
        return error.bit
    return None if error.byte is None else 8 * error.byte


# FBA (visual, objectTypeIndication 0x20): samples of whole planes without start codes, or of
# the earlier layout that tiles the .fba file (systems/fba_samples.py, docs/decisions.md).

RULE_FBA_SYNC = "ISO/IEC 14496-12 §8.6.2 (the sync samples of an FBA track are its I planes)"
RULE_FBA_TIME = "ISO/IEC 14496-12 §8.6.1 (a sample's time is its FBA frame's time)"
RULE = "mp4fba FBA sample layout (docs/decisions.md)"


def _fba_locate(track: _Samples, joined: Any, stream_bit: int,
                error: Mp4fbaError) -> Mp4fbaError:
    """`error`, found at bit `stream_bit` of the rebuilt stream, placed in its sample."""
    starts = joined.sample_bits
    number = max(1, int(np.searchsorted(starts, stream_bit, side="right")))
    return track.at(number, max(stream_bit - int(starts[number - 1]), 0), error.message,
                    error.rule)


def _fba_sample_of_frames(joined: Any, decoded: Any) -> list[list[Any]]:
    """The frames that begin in each sample (a frame begins at its plane start code, if any)."""
    starts = joined.sample_bits
    per_sample: list[list[Any]] = [[] for _ in range(len(starts))]
    for frame in decoded.frames:
        first = frame.start_code_offset if frame.start_code_offset is not None else \
            frame.bit_offset
        if joined.tiled:
            first = first // 8 * 8  # a start code's stuffing may begin in the sample before
        number = int(np.searchsorted(starts, first, side="right"))
        per_sample[max(number, 1) - 1].append(frame)
    return per_sample


def _fba_cuts(track: _Samples, joined: Any, decoded: Any) -> list[Mp4fbaError]:
    """Samples of planes without start codes must begin where a plane begins (whole planes)."""
    if joined.tiled:
        return []
    begins = {frame.bit_offset for frame in decoded.frames}
    return [track.at(number, 0, "the sample does not begin where an FBA plane begins (an "
                     "access unit must hold whole planes)", RULE)
            for number, start in enumerate(joined.sample_bits.tolist(), 1)
            if int(start) not in begins]


def _fba_frames(track: _Samples, joined: Any, decoded: Any) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = _fba_cuts(track, joined, decoded)
    timescale = track.track.timescale
    for number, frames in enumerate(_fba_sample_of_frames(joined, decoded), 1):
        sync = track.sync[number - 1]
        if not frames:
            if sync:
                problems.append(track.at(number, 0, "a sync sample in which no FBA plane "
                                         "begins", RULE_FBA_SYNC))
            continue
        first = frames[0]
        if sync != first.is_intra:
            said = "is not marked as a sync sample though it begins with an I plane" if \
                first.is_intra else "is marked as a sync sample but begins with a P plane"
            problems.append(track.at(number, 0, f"the sample {said} (frame {first.index})",
                                     RULE_FBA_SYNC))
        expected = first.pts_ms * timescale / 1000
        if abs(track.cts[number - 1] - expected) > 1:
            problems.append(track.at(
                number, 0, f"the sample's time is {track.cts[number - 1]} ticks of 1/{timescale} s"
                f" but its first FBA frame ({first.index}) is at {first.pts_ms:g} ms "
                f"({expected:g} ticks): more than one tick apart", RULE_FBA_TIME))
    return problems


def _fba_track(track: _Samples, bap_steps: str) -> list[Mp4fbaError]:
    from mp4fba.fba import decode
    from mp4fba.fba.check import decoded_problems
    from mp4fba.systems.fba_samples import is_tiled, payload_bits, stream_of_samples

    if not track.data:
        return []
    problems: list[Mp4fbaError] = []
    if not is_tiled(track.data):
        for number, data in enumerate(track.data, 1):
            try:
                payload_bits(data, number)
            except Mp4fbaError as bad:
                problems.append(track.at(number, 8 * (bad.byte or 0), bad.message, RULE))
    if problems:
        return problems
    joined = stream_of_samples(track.data)
    stream = joined.data
    try:
        decoded = decode(stream, bap_steps=bap_steps)
    except Mp4fbaError as error:  # a syntax error: frames cannot be matched to samples
        return _fba_stream_problems(track, joined, [error])
    return (_fba_stream_problems(track, joined, decoded_problems(decoded, ""))
            + _fba_frames(track, joined, decoded))


def _fba_stream_problems(track: _Samples, joined: Any, found: list[Mp4fbaError]
                         ) -> list[Mp4fbaError]:
    """The FBA stream's problems, placed at their sample (its warnings are left out: they are
    about elementary-stream decoders, and an MP4 reader passes the decoder samples)."""
    problems = []
    for error in found:
        if isinstance(error, Mp4fbaWarning):
            continue
        bit = _bit_of(error)
        problems.append(track.in_track(f"FBA stream: {error.message}", error.rule) if bit is None
                        else _fba_locate(track, joined, bit, error))
    return problems


# BIFS (streamType 3): every access unit decoded with the config's objectTypeIndication.

RULE_BIFS_VERSION = "ISO/IEC 14496-1 objectTypeIndication (0x01 BIFS v1, 0x02 BIFS v2)"
_BIFS_AU = re.compile(r"BIFS access unit (\d+)")


def _bifs_track(track: _Samples) -> list[Mp4fbaError]:
    from bifs.codec import decode_scene, required_version

    oti = track.track.object_type or 1
    times = [cts / track.track.timescale for cts in track.cts]
    try:
        doc = decode_scene(track.track.decoder_config, list(zip(times, track.data)),
                           object_type_indication=oti)
    except Mp4fbaError as error:
        found = _BIFS_AU.search(error.path or "")
        number = int(found.group(1)) if found else 0
        if not 1 <= number <= len(track.data):
            where = f" ({error.path})" if error.path else ""
            return [track.in_track(f"the BIFS stream cannot be decoded{where}: {error.message}",
                                   error.rule or "ISO/IEC 14496-11 BIFS")]
        return [track.at(number, _bit_of(error) or 0, f"BIFS access unit: {error.message}",
                         error.rule or "ISO/IEC 14496-11 BIFS")]
    needed = required_version(doc)
    if needed > oti:
        return [track.in_track(f"the scene uses BIFS version {needed} nodes but the "
                               f"objectTypeIndication is {oti}", RULE_BIFS_VERSION)]
    return []


# TTSI (audio 0x40, audioObjectType 12): every TTS_Sentence decoded with the stream's config.

RULE_TTSI = "ISO/IEC 14496-3 TTS_Sentence()"


def _tts_text_start(au: bytes, config: bytes) -> int:
    """The bit of TTS_Text in `au` (0 if the fields before it cannot be read)."""
    from construct import ConstructError, Struct, Tell

    from mp4fba.bitgrammar import expand_bits
    from mp4fba.tts.ttsi import TTS_Sentence, decode_config

    before = takewhile(lambda field: field.name != "TTS_Text", TTS_Sentence.subcons)
    head = Struct(*before, "here" / Tell)
    try:
        flags = decode_config(config).sequence.flags()
        return int(head.parse(expand_bits(au), **flags).here)
    except (ConstructError, Mp4fbaError):
        return 0


def _tts_sample_problem(track: _Samples, number: int, error: Mp4fbaError) -> Mp4fbaError:
    au, config = track.data[number - 1], track.track.decoder_config
    message = f"TTS_Sentence: {error.message}"
    if error.bit is not None:
        bit = error.bit
    elif error.byte is not None:  # a byte of TTS_Text
        bit = _tts_text_start(au, config) + 8 * error.byte
    else:
        bit = _tts_text_start(au, config)
        if error.line is not None:
            message += f" (line {error.line}, column {error.column} of TTS_Text)"
    return track.at(number, bit, message, error.rule or RULE_TTSI)


def _tts_track(track: _Samples) -> list[Mp4fbaError]:
    from mp4fba.tts.ttsi import decode_config, decode_sentence

    config = track.track.decoder_config
    try:
        decode_config(config)
    except Mp4fbaError:
        return []  # the DecoderSpecificInfo problem is reported with the descriptors
    problems = []
    for number, au in enumerate(track.data, 1):
        try:
            decode_sentence(au, config)
        except Mp4fbaError as error:
            problems.append(_tts_sample_problem(track, number, error))
    return problems


def _stream(mp4: Mp4File, track: Mp4Track, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
    """The problems of the stream `track` carries (nothing for kinds not known here)."""
    if track.kind == "od":
        return _od_stream(mp4, track, trak)
    if track.kind not in ("fba", "bifs", "tts"):
        return []
    found = _samples_of(mp4, track, trak)
    if track.kind == "fba":
        return _fba_track(found, bap_steps)
    if track.kind == "bifs":
        return _bifs_track(found)
    return _tts_track(found)


# a reader failing with anything but Mp4fbaError: reported as a problem, and a bug to fix
READER_FAILURE = "mp4fba reader failure"


def _guarded(what: str, trak: Box | None, run: Callable[[], list[Mp4fbaError]]) \
        -> list[Mp4fbaError]:
    """`run()`, with a failure of a reader turned into a problem instead of a crash."""
    try:
        return run()
    except Mp4fbaError as error:
        return [error.located(path=trak.path if trak is not None else None)]
    except (RecursionError, MemoryError, ValueError, TypeError, IndexError, KeyError,
            OverflowError, AttributeError, ZeroDivisionError) as error:
        return [_problem(f"{what} could not be read ({type(error).__name__}: {error}); "
                         "mp4fba treats this as malformed input", trak,
                         rule=READER_FAILURE, byte=None if trak else 0)]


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
    problems += _guarded("the movie fragments", None, lambda: fragment_problems(
        mp4.fragments, {t.track_id: t.kind for t in mp4.tracks}))
    problems += _guarded("the segment index", None, lambda: segment_index_problems(
        mp4.boxes, {t.track_id: IndexedTrack(t.timescale, t.layout) for t in mp4.tracks}))
    moov = next(b for b in mp4.boxes if b.name == "moov")
    for track, trak in zip(mp4.tracks, moov.all("trak")):
        problems += _guarded(f"track {track.track_id}", trak,
                             _track_checks(mp4, track, trak, bap_steps, inside))
    return [p.located(file=name) for p in problems]


def _track_checks(mp4: Mp4File, track: Mp4Track, trak: Box, bap_steps: str,
                  inside: bool) -> Callable[[], list[Mp4fbaError]]:
    def run() -> list[Mp4fbaError]:
        problems = _esds(track, trak) + _tables(track, trak)
        if inside or track.kind == "od":
            problems += _stream(mp4, track, trak, bap_steps)
        return problems
    return run
