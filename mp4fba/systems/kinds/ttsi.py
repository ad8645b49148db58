"""The TTSI stream kind (ISO/IEC 14496-3 text-to-speech interface): an audio track ('soun',
'mp4a', streamType 5, objectTypeIndication 0x40) whose DecoderSpecificInfo is the
AudioSpecificConfig with audioObjectType 12 and the TTS_Sequence, one TTS_Sentence per sample
(`mp4fba.tts.ttsi`), written back as `.ttsi`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import takewhile
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.rate import USUAL_TIMESCALES
from mp4fba.systems.boxes import Box
from mp4fba.systems.configs import audio_object_type, parse_audio_specific_config
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.problems import TrackSamples, samples_of
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind
from mp4fba.tts.ttsi import AUDIO_OBJECT_TYPE_TTSI

EXACT = 1e-6  # ticks closer than this to a whole number count as whole
RULE_TTSI = "ISO/IEC 14496-3 TTS_Sentence()"


def pick_timescale(times_ms: Sequence[float]) -> int:
    """The first usual media timescale in which every time (float ms: TTSI sentences) is a
    whole number of ticks."""
    for scale in USUAL_TIMESCALES:
        if all(abs(t * scale / 1000 - round(t * scale / 1000)) < EXACT for t in times_ms):
            return scale
    return 1000  # the times are rounded to the millisecond (docs/decisions.md)


def _round_ms(value: float, scale: int) -> float | int:
    count = round(value * scale / 1000)
    ms = count * 1000 / scale
    return int(ms) if ms == int(ms) else ms


def tts_stream_of(ttsi: Any) -> ElementaryStream:
    """A `mp4fba.tts.ttsi_file.TtsiStream` as a TTSI ES (AudioSpecificConfig = its config)."""
    times = [t for t, _au in ttsi.sentences]
    extra = [ttsi.duration_ms] if ttsi.duration_ms is not None else []
    scale = pick_timescale(times + extra)
    samples = [
        Sample(au, _round_ms(t, scale), _round_ms(t, scale), True) for t, au in ttsi.sentences
    ]
    last = None
    if ttsi.duration_ms is not None and times:
        last = _round_ms(ttsi.duration_ms - times[-1], scale)
    return ElementaryStream(
        StreamKind.TTSI,
        ttsi.config,
        samples,
        timescale=scale,
        last_duration_ms=last,
        name="mp4fba TTSI",
    )


def tts_stream(path: str | os.PathLike[str]) -> ElementaryStream:
    """A `.ttsi` file as a TTSI ES."""
    from mp4fba.tts.ttsi_file import read_ttsi_file

    return tts_stream_of(read_ttsi_file(path))


# -- the checks of a TTSI track ----------------------------------------------------------------


def _text_start(au: bytes, config: bytes) -> int:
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


def _sample_problem(track: TrackSamples, number: int, error: Mp4fbaError) -> Mp4fbaError:
    au, config = track.data[number - 1], track.track.decoder_specific_info
    message = f"TTS_Sentence: {error.message}"
    if error.bit is not None:
        bit = error.bit
    elif error.byte is not None:  # a byte of TTS_Text
        bit = _text_start(au, config) + 8 * error.byte
    else:
        bit = _text_start(au, config)
        if error.line is not None:
            message += f" (line {error.line}, column {error.column} of TTS_Text)"
    return track.at(number, bit, message, error.rule or RULE_TTSI)


def check_ttsi_track(track: TrackSamples) -> list[Mp4fbaError]:
    """Every TTS_Sentence of a TTSI track decoded with the stream's config."""
    from mp4fba.tts.ttsi import decode_config, decode_sentence

    config = track.track.decoder_specific_info
    try:
        decode_config(config)
    except Mp4fbaError:
        return []  # the DecoderSpecificInfo problem is reported with the descriptors
    problems = []
    for number, au in enumerate(track.data, 1):
        try:
            decode_sentence(au, config)
        except Mp4fbaError as error:
            problems.append(_sample_problem(track, number, error))
    return problems


@dataclass(frozen=True)
class TtsiKind(Kind):
    """A TTSI stream in an audio track."""

    def claims(self, decoder_specific_info: bytes) -> bool:
        return audio_object_type(decoder_specific_info) == AUDIO_OBJECT_TYPE_TTSI

    def sample_entry_fields(self, stream: ElementaryStream) -> dict[str, Any]:
        return {"channelcount": 1, "samplesize": 16, "samplerate": 22050 << 16}

    def decoder_specific_info_problems(self, data: bytes) -> list[tuple[str, str]]:
        parse_audio_specific_config(data)  # a TTSI config is read in full (tts.ttsi)
        return []

    def check_track(self, mp4: Any, track: Any, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
        return check_ttsi_track(samples_of(mp4, track, trak))

    def stream_file(
        self,
        mp4: Any,
        track: Any,
        stream: ElementaryStream,
        demuxed: Sequence[tuple[Any, ElementaryStream]],
        *,
        start_codes: bool = False,
    ) -> bytes | str | None:
        from mp4fba.tts.ttsi_file import TtsiStream, format_ttsi

        duration = None
        if stream.samples and stream.last_duration_ms is not None:
            duration = float(stream.samples[-1].dts_ms) + float(stream.last_duration_ms)
        return format_ttsi(
            TtsiStream(
                stream.decoder_specific_info,
                [(float(s.dts_ms), s.data) for s in stream.samples],
                duration,
            )
        )


TTSI = TtsiKind(
    StreamKind.TTSI,
    handler="soun",
    stream_type=0x05,
    object_type=0x40,
    sample_entry="mp4a",
    media_header="smhd",
    label="TTSI",
    scene_media=True,
    profile_levels={"audioProfileLevelIndication": 0xFE},
    file_suffix=".ttsi",
    file_kind="ttsi",
    file_checker="mp4fba.tts.report",
    file_reporter="mp4fba.tts.report",
)
