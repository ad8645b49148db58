"""One live avatar stream: an init segment, then media segments of speech or of rest.

Every session has one time line counted in FBA frames (30 fps). A segment covers
`fragment_frames` frames (the last piece of an utterance may be shorter) and holds:

- track 1, FBA: ONE sample with the segment's frames, coded as a stream of its own that starts
  with an I plane (so each segment can be decoded from its start); the fba_object start code
  stays only in the session's first sample and no end code is written, so the samples join
  into one FBA stream;
- track 2, TTSI: a TTS_Sentence at each sentence's start, and a Silence TTS_Sentence over the
  time the avatar does not speak, so the track has no gap;
- track 3, AAC: the speech, and digital silence at rest; the encoder keeps running for the
  whole session (its output lags the frames by one or two 1024-sample units, which come in
  the next segment).

FBA and TTSI count time in 1/30000 s (1000 ticks a frame), AAC in samples (735 a frame at
22050 Hz). This module does the work (synthesis, coding, boxes) and knows nothing of the
network. A server's worker processes (`mp4fba.server.workers`) hold their sessions' streams
and run the `stream_*` functions for `mp4fba.server.app`: a text is synthesized sentence by
sentence (`spoken_parts`), each sentence when the one before has been sent, so the first
segment of a long text waits for its first sentence only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from mp4fba.animation import FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.fba import syntax as fba_syntax
from mp4fba.server.idle import CYCLE_FRAMES, FPS, idle_track, with_idle_motion
from mp4fba.systems.boxes import fragment as frag
from mp4fba.systems.configs import fba_decoder_specific_info
from mp4fba.systems.fragmenter import (
    RunSample,
    TrackDefaults,
    TrackRun,
    build_fragment,
    init_segment,
    prepare_tracks,
)
from mp4fba.systems.speech_audio import FRAME_SAMPLES, AacEncoder
from mp4fba.systems.stream import ElementaryStream, StreamKind
from mp4fba.tts import parse_text, speech_to_track, split_sentences, synthesize
from mp4fba.tts.espeak import DEFAULT_RATE_WPM, DEFAULT_VOICE, ResidentSynthesizer
from mp4fba.tts.ttsi import TtsSentence, TtsSequence, encode_sentence, encode_sequence
from mp4fba.tts.ttsi_speech import ttsi_stream

TIMESCALE = 30000
FRAME_TICKS = TIMESCALE // FPS
SAMPLE_RATE = 22050  # espeak-ng's rate
FRAME_AUDIO = SAMPLE_RATE // FPS  # 735 samples
FBA_TRACK, TTSI_TRACK, AAC_TRACK = 1, 2, 3
_OBJECT_START = fba_syntax.FBA_OBJECT_START_CODE.to_bytes(4, "big")
_PLANE_START = fba_syntax.FBA_OBJECT_PLANE_START_CODE.to_bytes(4, "big")
_END = fba_syntax.END_CODE.to_bytes(4, "big")
MAX_SILENCE_MS = 4095  # Silence_Duration is 12 bits
FIRST_PIECE_FRAMES = 5  # the first segment of a text: 167 ms, coded in half the time


@dataclass(frozen=True)
class LiveSettings:
    """What every session of a server shares."""

    voice: str = DEFAULT_VOICE
    rate_wpm: int = DEFAULT_RATE_WPM
    fragment_frames: int = 15  # 0.5 s
    fap_quant: int = 1

    @property
    def fragment_ms(self) -> float:
        """The length of a segment in ms."""
        return self.fragment_frames * 1000 / FPS


def _coded_planes(track: Track, fap_quant: int) -> tuple[bytes, bytes]:
    """The FBA stream of `track` cut as (object start code and its stuffing, planes):
    the planes run from the first plane start code to the stuffing before the end code."""
    data = encode(track, EncoderSettings(fap_quant=fap_quant, start_codes=True))
    first = data.find(_PLANE_START)
    if not data.startswith(_OBJECT_START) or first < 0 or not data.endswith(_END):
        raise Mp4fbaError("the FBA encoder gave a stream of an unexpected layout")
    return data[:first], data[first : -len(_END)]


@lru_cache(maxsize=CYCLE_FRAMES * 2)
def _idle_planes(phase: int, count: int, fap_quant: int) -> tuple[bytes, bytes]:
    """The coded idle frames from cycle frame `phase` (the same for every session)."""
    return _coded_planes(idle_track(phase, count), fap_quant)


def _slice(face: FaceTrack, start: int, stop: int) -> FaceTrack:
    return FaceTrack(
        face.mask[start:stop],
        face.values[start:stop],
        face.viseme[start:stop],
        face.expression[start:stop],
    )


def tts_sequence(settings: LiveSettings) -> TtsSequence:
    """The TTS_Sequence of every session (the language of the voice, speech rate on)."""
    from mp4fba.tts.ttsi import language_code
    from mp4fba.tts.ttsi_speech import voice_language

    return TtsSequence(
        Language_Code=language_code(voice_language(settings.voice)), Speech_Rate_Enable=True
    )


def track_defaults(settings: LiveSettings) -> dict[int, TrackDefaults]:
    """The 'trex' of each track: what most segments have (a full FBA segment, an AAC unit),
    so that their 'traf's repeat nothing."""
    sync = frag.SYNC_SAMPLE_FLAGS
    return {
        FBA_TRACK: TrackDefaults(settings.fragment_frames * FRAME_TICKS, 0, sync),
        TTSI_TRACK: TrackDefaults(0, 0, sync),
        AAC_TRACK: TrackDefaults(FRAME_SAMPLES, 0, sync),
    }


@lru_cache(maxsize=8)
def session_init_segment(settings: LiveSettings) -> bytes:
    """'ftyp' + 'moov' for the three tracks (the same for every session of a server)."""
    streams = [
        ElementaryStream(
            StreamKind.FBA,
            fba_decoder_specific_info(),
            [],
            es_id=FBA_TRACK,
            timescale=TIMESCALE,
            name="mp4fba live FBA",
        ),
        ElementaryStream(
            StreamKind.TTSI,
            encode_sequence(tts_sequence(settings), SAMPLE_RATE),
            [],
            es_id=TTSI_TRACK,
            timescale=TIMESCALE,
            name="mp4fba live TTSI",
        ),
        ElementaryStream(
            StreamKind.AAC,
            AacEncoder(SAMPLE_RATE).config,
            [],
            es_id=AAC_TRACK,
            timescale=SAMPLE_RATE,
            name="mp4fba live speech (AAC)",
        ),
    ]
    return init_segment(prepare_tracks(streams), defaults=track_defaults(settings))


@dataclass
class Utterance:
    """A text made ready to stream: the face frames, the audio and the TTSI sentences."""

    face: FaceTrack  # without the idle motion, which depends on where it is spoken
    audio: np.ndarray[Any, Any]  # int16, FRAME_AUDIO per frame
    sentences: list[tuple[int, bytes]]  # (ms from the start, TTS_Sentence AU)

    @property
    def frames(self) -> int:
        """Its length in frames."""
        return self.face.n_frames


def check_text(text: str) -> None:
    """Raise the parser's error for a text whose bookmarks do not parse."""
    parsed = parse_text(text)
    if not parsed.spoken.strip() and not parsed.bookmarks:
        raise Mp4fbaError("the text has nothing to speak")


def prepare_utterance(
    text: str, settings: LiveSettings, synthesizer: ResidentSynthesizer | None = None
) -> Utterance:
    """Synthesize `text` (with `synthesizer`, or in a fresh espeak-ng process) and make its
    face track and TTSI sentences."""
    check_text(text)
    if synthesizer is not None:
        speech = synthesizer.speak(text, voice=settings.voice, rate_wpm=settings.rate_wpm)
    else:
        speech = synthesize(text, voice=settings.voice, rate_wpm=settings.rate_wpm)
    if speech.sample_rate != SAMPLE_RATE:
        raise Mp4fbaError(f"espeak-ng spoke at {speech.sample_rate} Hz, not {SAMPLE_RATE}")
    track = speech_to_track(speech, FPS)
    assert track.face is not None
    audio = np.zeros(track.n_frames * FRAME_AUDIO, np.int16)
    audio[: min(len(audio), len(speech.samples))] = speech.samples[: len(audio)]
    stream = ttsi_stream(speech)
    return Utterance(track.face, audio, [(round(ms), au) for ms, au in stream.sentences])


def speech_pieces(frames: int, fragment_frames: int) -> list[tuple[int, int]]:
    """The (first, stop) frames of each segment of an utterance: a short first one
    (FIRST_PIECE_FRAMES: sooner to the client), then one fragment each."""
    lead_in = min(fragment_frames, FIRST_PIECE_FRAMES)
    starts = [0, *range(lead_in, frames, fragment_frames)] if frames else []
    return [
        (first, min(first + (lead_in if first == 0 else fragment_frames), frames))
        for first in starts
        if first < frames
    ]


def piece_of(utterance: Utterance, first: int, stop: int) -> FaceTrack:
    """The frames `first`..`stop` of the utterance's face."""
    return _slice(utterance.face, first, stop)


def code_face(face: FaceTrack, start_frame: int, fap_quant: int) -> tuple[bytes, bytes]:
    """A piece of speech coded as it is sent: with the idle motion of session frames
    `start_frame`... laid under it; (object start code and its stuffing, planes)."""
    return _coded_planes(Track(fps=FPS, face=with_idle_motion(face, start_frame)), fap_quant)


# --- the streams a worker process holds (`mp4fba.server.workers`) ----------------------------

_RESIDENT: list[ResidentSynthesizer] = []
_STREAMS: dict[str, LiveStream] = {}


@dataclass
class _Speaking:
    """A text being spoken: its sentences still to synthesize, the one being sent."""

    rest: list[str]
    utterance: Utterance
    pieces: list[tuple[int, int]]
    next_piece: int = 0


_SPEAKING: dict[str, _Speaking] = {}


def start_worker(settings: LiveSettings) -> None:
    """In a new worker process: start espeak-ng and the coders once (a first text warms
    them up)."""
    _RESIDENT[:] = [ResidentSynthesizer()]
    stream = LiveStream(settings)
    stream.idle_segment()
    for _segment in stream.speech_segments(prepare_utterance("Hello.", settings, _RESIDENT[0])):
        pass


def stream_open(session: str, settings: LiveSettings) -> None:
    """A new stream for `session`."""
    _STREAMS[session] = LiveStream(settings)


def stream_close(session: str) -> None:
    """Forget the stream of `session`."""
    _STREAMS.pop(session, None)
    _SPEAKING.pop(session, None)


def stream_idle(session: str) -> tuple[bytes, float]:
    """The next segment at rest, and the stream's media time (ms) after it."""
    stream = _STREAMS[session]
    return stream.idle_segment(), stream.time_ms


def stream_final(session: str) -> tuple[bytes, float]:
    """The stream's last segment (`LiveStream.final_segment`), and its end (ms)."""
    stream = _STREAMS[session]
    return stream.final_segment(), stream.time_ms


def spoken_parts(text: str) -> list[str]:
    """`text` cut into its sentences (bookmarks stay where they are), each with a word to
    speak: a part without one goes with the next (at the end: with the one before)."""
    parts: list[str] = []
    waiting = ""
    for sentence in split_sentences(parse_text(text)):
        waiting += sentence.text
        if any(character.isalnum() for character in parse_text(waiting).spoken):
            parts.append(waiting)
            waiting = ""
    if waiting and parts:
        parts[-1] += waiting
    return parts or [waiting]


def _begin_part(stream: LiveStream, part: str) -> tuple[Utterance, list[tuple[int, int]]]:
    """Synthesize one part of a text and begin it where the stream is."""
    utterance = prepare_utterance(part, stream.settings, _RESIDENT[0] if _RESIDENT else None)
    stream.start_speech(utterance)
    return utterance, speech_pieces(utterance.frames, stream.settings.fragment_frames)


def stream_text(session: str, text: str) -> tuple[float, tuple[bytes, float, bool]]:
    """Begin `text` where the stream is: its start (ms) and its first segment as
    `stream_speech` gives it. The first sentence is synthesized now, each next one when the
    one before has been sent."""
    check_text(text)
    stream = _STREAMS[session]
    start = stream.time_ms
    rest = spoken_parts(text)
    _SPEAKING[session] = _Speaking(rest, *_begin_part(stream, rest.pop(0)))
    return start, stream_speech(session)


def stream_speech(session: str) -> tuple[bytes, float, bool]:
    """The next segment of the text begun last, the media time after it, and whether the
    text is over."""
    stream = _STREAMS[session]
    speaking = _SPEAKING[session]
    utterance = speaking.utterance
    first, stop = speaking.pieces[speaking.next_piece]
    coded = code_face(piece_of(utterance, first, stop), stream.frame, stream.settings.fap_quant)
    segment = stream.speech_segment(utterance, first, stop, coded)
    speaking.next_piece += 1
    while speaking.next_piece == len(speaking.pieces) and speaking.rest:
        speaking.utterance, speaking.pieces = _begin_part(stream, speaking.rest.pop(0))
        speaking.next_piece = 0
    over = speaking.next_piece == len(speaking.pieces)
    if over:
        del _SPEAKING[session]
    return segment, stream.time_ms, over


class LiveStream:
    """The media of one session, segment by segment (not thread-safe: one caller at a time)."""

    def __init__(self, settings: LiveSettings) -> None:
        self.settings = settings
        self.sequence = 0
        self.frame = 0  # frames made so far
        self.tts_end = 0  # TTSI ticks covered so far
        self.sentence_id = 0
        self.audio = AacEncoder(SAMPLE_RATE)
        self._tts_config = tts_sequence(settings)
        self._defaults = track_defaults(settings)
        self._speech_begin = 0
        self._pending: list[tuple[int, bytes]] = []

    @property
    def init_segment(self) -> bytes:
        """The init segment every segment of this stream follows."""
        return session_init_segment(self.settings)

    @property
    def time_ms(self) -> float:
        """The media time made so far."""
        return self.frame * 1000 / FPS

    def _fba_sample(self, head: bytes, planes: bytes) -> bytes:
        return (head if self.frame == 0 else b"") + planes

    def _silence(self, until: int) -> list[RunSample]:
        """Silence TTS_Sentences from the end of the TTSI track to tick `until`."""
        out = []
        while self.tts_end < until:
            ticks = min(until - self.tts_end, MAX_SILENCE_MS * 30)
            out.append(
                self._tts_sample(
                    TtsSentence(
                        TTS_Sentence_ID=self._next_id(),
                        Silence=True,
                        Silence_Duration=round(ticks / 30),
                    ),
                    ticks,
                )
            )
        return out

    def _next_id(self) -> int:
        self.sentence_id = (self.sentence_id + 1) % 1024
        return self.sentence_id

    def _tts_sample(self, sentence: TtsSentence, ticks: int) -> RunSample:
        self.tts_end += ticks
        return RunSample(encode_sentence(sentence, self._tts_config), ticks)

    def _segment(
        self,
        fba: bytes,
        frames: int,
        audio: np.ndarray[Any, Any],
        tts: list[RunSample],
        tts_start: int,
        *,
        last: bool = False,
    ) -> bytes:
        start = self.frame * FRAME_TICKS
        units = self.audio.encode(audio) + (self.audio.flush() if last else [])
        runs = [
            TrackRun(FBA_TRACK, start, [RunSample(fba, frames * FRAME_TICKS)]),
            TrackRun(TTSI_TRACK, tts_start, tts),
            TrackRun(
                AAC_TRACK,
                units[0][0] if units else 0,
                [RunSample(data, FRAME_SAMPLES) for _pts, data in units],
            ),
        ]
        self.sequence += 1
        self.frame += frames
        return build_fragment(self.sequence, runs, defaults=self._defaults)

    def idle_segment(self, frames: int | None = None) -> bytes:
        """The next `frames` frames (default: one fragment) of the avatar at rest."""
        count = frames or self.settings.fragment_frames
        head, planes = _idle_planes(self.frame % CYCLE_FRAMES, count, self.settings.fap_quant)
        fba = self._fba_sample(head, planes)
        tts_start = self.tts_end
        tts = self._silence((self.frame + count) * FRAME_TICKS)
        return self._segment(fba, count, np.zeros(count * FRAME_AUDIO, np.int16), tts, tts_start)

    def final_segment(self) -> bytes:
        """One frame at rest whose sample ends with the FBA end code, and the rest of the AAC
        units: the stream is complete (nothing may follow)."""
        head, planes = _coded_planes(idle_track(self.frame, 1), self.settings.fap_quant)
        tts_start = self.tts_end
        tts = self._silence((self.frame + 1) * FRAME_TICKS)
        return self._segment(
            self._fba_sample(head, planes) + _END,
            1,
            np.zeros(FRAME_AUDIO, np.int16),
            tts,
            tts_start,
            last=True,
        )

    def start_speech(self, utterance: Utterance) -> int:
        """Begin `utterance` at the current frame (returned); its segments follow with
        `speech_segment`, piece by piece (`speech_pieces`)."""
        begin = self.frame
        self._speech_begin = begin
        self._pending = [(begin * FRAME_TICKS + ms * 30, au) for ms, au in utterance.sentences]
        return begin

    def speech_segment(
        self, utterance: Utterance, first: int, stop: int, coded: tuple[bytes, bytes]
    ) -> bytes:
        """The segment of frames `first`..`stop` of the utterance begun last, with its FBA
        piece `coded` (`code_face`); the pieces must come in order."""
        begin = self._speech_begin
        if self.frame != begin + first:
            raise Mp4fbaError(
                f"speech piece at frame {first} out of order (the stream is at "
                f"frame {self.frame - begin} of the text)"
            )
        pending = self._pending
        end_tick = (begin + stop) * FRAME_TICKS
        tts_start = self.tts_end
        tts: list[RunSample] = []
        while pending and pending[0][0] < end_tick:
            at, au = pending.pop(0)
            tts += self._silence(at)
            until = pending[0][0] if pending else (begin + utterance.frames) * FRAME_TICKS
            tts.append(RunSample(au, max(1, until - max(at, self.tts_end))))
            self.tts_end = max(until, self.tts_end + 1)
        audio = utterance.audio[first * FRAME_AUDIO : stop * FRAME_AUDIO]
        return self._segment(self._fba_sample(*coded), stop - first, audio, tts, tts_start)

    def speech_segments(self, utterance: Utterance) -> Iterator[bytes]:
        """The segments of `utterance`, from the current frame on, made (and coded) one at a
        time."""
        begin = self.start_speech(utterance)
        for first, stop in speech_pieces(utterance.frames, self.settings.fragment_frames):
            coded = code_face(
                piece_of(utterance, first, stop), begin + first, self.settings.fap_quant
            )
            yield self.speech_segment(utterance, first, stop, coded)
