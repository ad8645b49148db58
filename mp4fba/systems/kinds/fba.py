"""The FBA stream kind (ISO/IEC 14496-2 face and body animation): a visual track ('vide',
'mp4v', streamType 4, objectTypeIndication 0x20) whose DecoderSpecificInfo is the visual object
headers with visual_object_type FBA (`systems/configs.py`), whose samples hold whole planes
without start codes (`systems/fba_samples.py`), checked plane by plane and written back as `.fba`.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from mp4fba.errors import Mp4fbaError, Mp4fbaWarning
from mp4fba.fba.rate import media_timescale, ticks
from mp4fba.systems.boxes import Box
from mp4fba.systems.configs import (
    VISUAL_OBJECT_SEQUENCE_START_CODE,
    VISUAL_OBJECT_TYPE_FBA,
    fba_decoder_specific_info,
    parse_fba_decoder_specific_info,
)
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.problems import TrackSamples, bit_of, samples_of
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind


def _layout() -> Any:
    """`systems/fba_samples` (it needs numpy), imported when samples are framed or joined, so
    that describing an .fba file imports no numpy."""
    from mp4fba.systems import fba_samples

    return fba_samples


# An FBA object has no picture: the sample entry gives the size the reference compositor
# renders by default, since readers refuse a visual track of size 0 (docs/decisions.md).
FBA_PICTURE_SIZE = (640, 480)
FBA_PROFILES = {0x61, 0x62, 0x63, 0x64}  # Simple Face Animation / Simple FBA, L1/L2
RULE_FBA_SYNC = "ISO/IEC 14496-12 §8.6.2 (the sync samples of an FBA track are its I planes)"
RULE_FBA_TIME = "ISO/IEC 14496-12 §8.6.1 (a sample's time is its FBA frame's time)"


def _exact_ms(seconds: Fraction, scale: int) -> float | int:
    """An exact time as the muxer's milliseconds: an int when whole, else the float nearest to
    a whole number of ticks of `scale` (the muxer turns it back into exactly those ticks)."""
    ms = Fraction(ticks(seconds, scale) * 1000, scale)
    return ms.numerator if ms.denominator == 1 else float(ms)


def fba_stream(
    data: bytes, *, name: str = "", au_ms: float | None = None, notes: list[str] | None = None
) -> ElementaryStream:
    """An `.fba` stream as an FBA ES: whole planes, less than `au_ms` of them per sample (None:
    the stream's intra period), no start codes; a sample is a sync sample when it begins with
    an I plane (`fba_samples`).

    `notes` gets a line when the demuxer cannot give these exact bytes back.
    """
    layout = _layout()
    framing = layout.frame_samples(data, au_ms, name=name)
    scale = media_timescale([*framing.frame_times, framing.duration])  # exact: fba.rate
    samples = []
    for unit in framing.samples:
        time = _exact_ms(unit.time, scale)
        samples.append(Sample(unit.data, time, time, unit.is_sync))
    last = None
    if framing.samples:
        last = _exact_ms(max(framing.duration - framing.samples[-1].time, Fraction(0)), scale)
    if notes is not None and not framing.exact:
        layout = "--start-codes" if framing.had_start_codes else "plain"
        notes.append(
            f"{name or 'the FBA stream'} is not in the layout `mp4fba encode` writes "
            f"(its stuffing or the bytes after its end code differ): demux gives back "
            f"the same planes in the {layout} layout, not these exact bytes"
        )
    return ElementaryStream(
        StreamKind.FBA,
        fba_decoder_specific_info(),
        samples,
        timescale=scale,
        last_duration_ms=last,
        name="mp4fba FBA",
    )


def fba_stream_of(samples: Sequence[bytes]) -> bytes:
    """The FBA elementary stream an FBA track carries (either sample layout: systems/
    fba_samples.py), ending with the end code 0x000001B1 even where another muxer left it
    out."""
    return _layout().stream_of_samples(samples).data if samples else b""


# -- the checks of an FBA track ----------------------------------------------------------------


def _locate(track: TrackSamples, joined: Any, stream_bit: int, error: Mp4fbaError) -> Mp4fbaError:
    """`error`, found at bit `stream_bit` of the rebuilt stream, placed in its sample."""
    starts = joined.sample_bits
    number = max(1, bisect_right(starts, stream_bit))
    return track.at(number, max(stream_bit - int(starts[number - 1]), 0), error.message, error.rule)


def _frames_of_samples(joined: Any, decoded: Any) -> list[list[Any]]:
    """The frames that begin in each sample (a frame begins at its plane start code, if any)."""
    starts = joined.sample_bits
    per_sample: list[list[Any]] = [[] for _ in range(len(starts))]
    for frame in decoded.frames:
        first = frame.start_code_offset if frame.start_code_offset is not None else frame.bit_offset
        if joined.tiled:
            first = first // 8 * 8  # a start code's stuffing may begin in the sample before
        number = bisect_right(starts, first)
        per_sample[max(number, 1) - 1].append(frame)
    return per_sample


def _cuts(track: TrackSamples, joined: Any, decoded: Any) -> list[Mp4fbaError]:
    """Samples of planes without start codes must begin where a plane begins (whole planes)."""
    if joined.tiled:
        return []
    begins = {frame.bit_offset for frame in decoded.frames}
    return [
        track.at(
            number,
            0,
            "the sample does not begin where an FBA plane begins (an "
            "access unit must hold whole planes)",
            _layout().RULE,
        )
        for number, start in enumerate(joined.sample_bits.tolist(), 1)
        if int(start) not in begins
    ]


def _frames(track: TrackSamples, joined: Any, decoded: Any) -> list[Mp4fbaError]:
    problems: list[Mp4fbaError] = _cuts(track, joined, decoded)
    timescale = track.track.timescale
    for number, frames in enumerate(_frames_of_samples(joined, decoded), 1):
        sync = track.sync[number - 1]
        if not frames:
            if sync:
                problems.append(
                    track.at(number, 0, "a sync sample in which no FBA plane begins", RULE_FBA_SYNC)
                )
            continue
        first = frames[0]
        if sync != first.is_intra:
            said = (
                "is not marked as a sync sample though it begins with an I plane"
                if first.is_intra
                else "is marked as a sync sample but begins with a P plane"
            )
            problems.append(
                track.at(number, 0, f"the sample {said} (frame {first.index})", RULE_FBA_SYNC)
            )
        expected = first.pts_ms * timescale / 1000
        if abs(track.cts[number - 1] - expected) > 1:
            problems.append(
                track.at(
                    number,
                    0,
                    f"the sample's time is {track.cts[number - 1]} ticks of 1/{timescale} s"
                    f" but its first FBA frame ({first.index}) is at {first.pts_ms:g} ms "
                    f"({expected:g} ticks): more than one tick apart",
                    RULE_FBA_TIME,
                )
            )
    return problems


def check_fba_track(track: TrackSamples, bap_steps: str) -> list[Mp4fbaError]:
    """The problems of an FBA track's samples: their stuffing, the stream they give back, and
    whether each sample begins a plane at its time, sync exactly at the I planes."""
    from mp4fba.fba import decode
    from mp4fba.fba.check import decoded_problems

    if not track.data:
        return []
    problems: list[Mp4fbaError] = []
    if not _layout().is_tiled(track.data):
        for number, data in enumerate(track.data, 1):
            try:
                _layout().payload_bits(data, number)
            except Mp4fbaError as bad:
                problems.append(track.at(number, 8 * (bad.byte or 0), bad.message, _layout().RULE))
    if problems:
        return problems
    joined = _layout().stream_of_samples(track.data)
    stream = joined.data
    try:
        decoded = decode(stream, bap_steps=bap_steps)
    except Mp4fbaError as error:  # a syntax error: frames cannot be matched to samples
        return _stream_problems(track, joined, [error])
    return _stream_problems(track, joined, decoded_problems(decoded, "")) + _frames(
        track, joined, decoded
    )


def _stream_problems(
    track: TrackSamples, joined: Any, found: list[Mp4fbaError]
) -> list[Mp4fbaError]:
    """The FBA stream's problems, placed at their sample (its warnings are left out: they are
    about elementary-stream decoders, and an MP4 reader passes the decoder samples)."""
    problems = []
    for error in found:
        if isinstance(error, Mp4fbaWarning):
            continue
        bit = bit_of(error)
        problems.append(
            track.in_track(f"FBA stream: {error.message}", error.rule)
            if bit is None
            else _locate(track, joined, bit, error)
        )
    return problems


@dataclass(frozen=True)
class FbaKind(Kind):
    """An FBA stream in a visual track."""

    def claims(self, decoder_specific_info: bytes) -> bool:
        try:
            config = parse_fba_decoder_specific_info(decoder_specific_info)
        except Mp4fbaError:
            return False
        return config.visual_object_type == VISUAL_OBJECT_TYPE_FBA

    def sample_entry_fields(self, stream: ElementaryStream) -> dict[str, Any]:
        width, height = FBA_PICTURE_SIZE
        return {"width": width, "height": height}

    def picture_size(self) -> tuple[int, int] | None:
        return FBA_PICTURE_SIZE

    def stream_bytes(self, samples: Sequence[bytes]) -> int | None:
        if not samples:
            return None
        try:
            return len(_layout().stream_of_samples(samples).data)
        except Mp4fbaError:
            return None  # samples that are not FBA planes: no stream to compare with

    def decoder_specific_info_problems(self, data: bytes) -> list[tuple[str, str]]:
        if data[:4] != VISUAL_OBJECT_SEQUENCE_START_CODE:
            return []
        visual = parse_fba_decoder_specific_info(data)
        if (
            visual.visual_object_type == VISUAL_OBJECT_TYPE_FBA
            and visual.profile_and_level_indication not in FBA_PROFILES
        ):
            return [
                (
                    f"an FBA object with profile_and_level_indication "
                    f"0x{visual.profile_and_level_indication:02X}, not a face/FBA profile",
                    "ISO/IEC 14496-2 Annex N",
                )
            ]
        return []

    def check_track(self, mp4: Any, track: Any, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
        return check_fba_track(samples_of(mp4, track, trak), bap_steps)

    def stream_file(
        self,
        mp4: Any,
        track: Any,
        stream: ElementaryStream,
        demuxed: Sequence[tuple[Any, ElementaryStream]],
        *,
        start_codes: bool = False,
    ) -> bytes | str | None:
        samples = [s.data for s in stream.samples]
        joined: bytes = _layout().stream_of_samples(samples, start_codes=start_codes).data
        return joined


FBA = FbaKind(
    StreamKind.FBA,
    handler="vide",
    stream_type=0x04,
    object_type=0x20,
    # a 'vide' track takes a VisualSampleEntry, 'mp4v' for MPEG-4 visual (14496-14 §3.1.3)
    sample_entry="mp4v",
    media_header="vmhd",
    label="FBA",
    scene_media=True,
    profile_levels={"visualProfileLevelIndication": 0x63},  # Simple FBA L1
    file_suffix=".fba",
    file_kind="fba",
    file_checker="mp4fba.fba.check",
    file_reporter="mp4fba.fba.report",
)
