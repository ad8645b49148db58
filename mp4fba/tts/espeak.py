"""espeak-ng through ctypes: audio, phonemes with their times, and the time of each bookmark.

The synthesizer of paper §2.2 with its second output. libespeak-ng.so.1 runs in synchronous
mode with phoneme events (espeak-ng's speak_lib.h API). The text goes in as SSML: every FAP bookmark
becomes ``<mark name="bN"/>`` and every sentence is wrapped in ``<s>`` so that a mark right
after a full stop is not dropped (espeak-ng issue #920). Times count from the first sample.
"""

from __future__ import annotations

import bisect
import ctypes
import ctypes.util
import io
import multiprocessing
import os
import re
import wave
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import write_bytes_atomic
from mp4fba.tts.bookmarks import Bookmark, ParsedText, Sentence, parse_text, split_sentences

LIBRARY = "libespeak-ng.so.1"
LIBRARY_ENV = "MP4FBA_ESPEAK_LIBRARY"  # another path or name for the library
DEFAULT_VOICE = "en"
DEFAULT_RATE_WPM = 175
ESPEAK_SAMPLE_RATE = 22050  # what espeak-ng gives; used for an empty text, which is not spoken

# espeak_ng.h / speak_lib.h constants.
_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_POS_CHARACTER = 1
_CHARS_UTF8 = 1
_SSML = 0x10
_EVENT_LIST_TERMINATED, _EVENT_WORD, _EVENT_MARK, _EVENT_PHONEME = 0, 1, 3, 7
_PARAMETERS = {
    "rate": 1,
    "volume": 2,
    "pitch": 3,
    "range": 4,
    "punctuation": 5,
    "capitals": 6,
    "wordgap": 7,
}
_DEFAULTS = {"volume": 100, "pitch": 50, "range": 50, "punctuation": 0, "capitals": 0, "wordgap": 0}
_VOICE_NAME = re.compile(r"[A-Za-z0-9_+\-]{1,40}\Z")
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_ESCAPES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    """espeak_EVENT of speak_lib.h (40 bytes on x86-64)."""

    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", _EventId),
    ]


_CALLBACK = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event)
)


@dataclass(frozen=True)
class Phoneme:
    """One phoneme as espeak-ng spoke it: its name (ASCII mnemonic), start and duration in s."""

    name: str
    start: float
    duration: float

    @property
    def centre(self) -> float:
        """The middle of the phoneme, in seconds."""
        return self.start + self.duration / 2


@dataclass(frozen=True)
class Word:
    """A word event: its start in seconds and where it is in the text (offset, length)."""

    start: float
    position: int
    length: int


@dataclass(frozen=True)
class TimedBookmark:
    """A bookmark and its spoken time; ``heard`` is False where espeak lost the mark and the
    time came from the next word instead."""

    bookmark: Bookmark
    time: float
    heard: bool = True


@dataclass(frozen=True)
class TimedSentence:
    """A sentence of the text and the time its first word is spoken."""

    sentence: Sentence
    time: float


@dataclass
class Speech:
    """What the synthesizer gives: audio samples (int16 mono) and the timing of the text."""

    text: ParsedText
    samples: np.ndarray
    sample_rate: int
    phonemes: list[Phoneme]
    words: list[Word]
    bookmarks: list[TimedBookmark]
    sentences: list[TimedSentence]
    voice: str = DEFAULT_VOICE
    rate_wpm: int = DEFAULT_RATE_WPM

    @property
    def duration(self) -> float:
        """Length of the audio in seconds."""
        return len(self.samples) / self.sample_rate


def load_library(name: str | None = None) -> ctypes.CDLL:
    """Load libespeak-ng (or `name`), with an error that says how to install it."""
    candidates = [name] if name else [os.environ.get(LIBRARY_ENV) or LIBRARY]
    if not name and not os.environ.get(LIBRARY_ENV):
        found = ctypes.util.find_library("espeak-ng")
        if found and found != LIBRARY:
            candidates.append(found)
    for candidate in candidates:
        try:
            return ctypes.CDLL(candidate)
        except OSError:
            continue
    raise Mp4fbaError(
        f"the espeak-ng library ({candidates[0]}) cannot be loaded: install "
        "espeak-ng and libespeak-ng1 (apt-get install espeak-ng libespeak-ng1)"
    )


class _Engine:
    """The one espeak-ng instance of the process (the library keeps global state)."""

    def __init__(self, library: ctypes.CDLL) -> None:
        self.lib = library
        library.espeak_Initialize.argtypes = [
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_int,
        ]
        library.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        library.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        library.espeak_SetSynthCallback.argtypes = [_CALLBACK]
        library.espeak_SetSynthCallback.restype = None
        library.espeak_Synth.argtypes = [
            ctypes.c_void_p,
            ctypes.c_size_t,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_uint,
            ctypes.c_uint,
            ctypes.POINTER(ctypes.c_uint),
            ctypes.c_void_p,
        ]
        self.sample_rate = library.espeak_Initialize(
            _AUDIO_OUTPUT_SYNCHRONOUS, 0, None, _INITIALIZE_PHONEME_EVENTS
        )
        if self.sample_rate <= 0:
            raise Mp4fbaError("espeak-ng could not start (is espeak-ng-data installed?)")
        self._callback = _CALLBACK(self._on_synth)  # kept alive as long as the engine
        library.espeak_SetSynthCallback(self._callback)
        self._run: _Run | None = None

    def _on_synth(self, wav: Any, count: int, events: Any) -> int:
        run = self._run
        if run is None:
            return 0
        try:
            if wav and count > 0:
                run.chunks.append(ctypes.string_at(wav, count * 2))
            index = 0
            while events[index].type != _EVENT_LIST_TERMINATED:
                run.take(events[index])
                index += 1
        except BaseException as error:
            run.error = error
            return 1
        return 0

    def speak(self, ssml: str, voice: str, rate_wpm: int, run: _Run) -> None:
        if self.lib.espeak_SetVoiceByName(voice.encode("ascii")) != 0:
            raise Mp4fbaError(f"espeak-ng has no voice {voice!r} (see `espeak-ng --voices`)")
        for name, value in {**_DEFAULTS, "rate": rate_wpm}.items():
            self.lib.espeak_SetParameter(_PARAMETERS[name], value, 0)
        data = ssml.encode("utf-8")
        self._run = run
        try:
            status = self.lib.espeak_Synth(
                data, len(data) + 1, 0, _POS_CHARACTER, 0, _CHARS_UTF8 | _SSML, None, None
            )
            self.lib.espeak_Synchronize()
        finally:
            self._run = None
        if run.error is not None:
            raise run.error
        if status != 0:
            raise Mp4fbaError(f"espeak-ng failed to synthesize the text (error {status})")


class _Run:
    """Samples and events of one synthesis."""

    def __init__(self, progress: Callable[[int], None] | None) -> None:
        self.chunks: list[bytes] = []
        self.phonemes: list[tuple[int, str]] = []
        self.words: list[tuple[int, int, int]] = []
        self.marks: dict[str, int] = {}
        self.progress = progress
        self.error: BaseException | None = None

    def take(self, event: _Event) -> None:
        kind = event.type
        if kind == _EVENT_PHONEME:
            self.phonemes.append((event.sample, event.id.string.decode("ascii", "replace")))
        elif kind == _EVENT_WORD:
            self.words.append((event.sample, event.text_position, event.length))
        elif kind == _EVENT_MARK and event.id.name is not None:
            self.marks.setdefault(event.id.name.decode("ascii", "replace"), event.sample)
        if self.progress is not None and event.text_position > 0:
            self.progress(event.text_position)


# espeak-ng keeps state from one synthesis to the next (the same text comes out a few samples
# longer the second time), so every synthesis runs in a freshly forked process that starts
# the library anew: the same text then always gives the same samples, and a crash of the
# library cannot take the caller down. The parent only loads the library, never starts it.
_PROGRESS_STEPS = 100


def _worker(connection: Connection, ssml: str, voice: str, rate_wpm: int) -> None:
    """The forked process: synthesize and send back progress, then samples and events."""
    try:
        step = max(1, len(ssml) // _PROGRESS_STEPS)
        last = [0]

        def report(position: int) -> None:
            if position - last[0] >= step:
                last[0] = position
                connection.send(("progress", position))

        run = _Run(report)
        engine = _Engine(load_library())
        engine.speak(ssml, voice, rate_wpm, run)
        connection.send(
            ("done", engine.sample_rate, b"".join(run.chunks), run.phonemes, run.words, run.marks)
        )
    except BaseException as error:
        connection.send(("error", type(error).__name__, str(getattr(error, "message", error))))
    finally:
        connection.close()


def _speak_in_worker(
    ssml: str, voice: str, rate_wpm: int, progress: Callable[[int], None] | None
) -> tuple[int, _Run]:
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_worker, args=(sender, ssml, voice, rate_wpm), daemon=True)
    process.start()
    sender.close()
    try:
        while True:
            try:
                message = receiver.recv()
            except EOFError:
                process.join()
                raise Mp4fbaError(
                    f"espeak-ng stopped (exit code {process.exitcode}) while speaking the text"
                ) from None
            if message[0] == "progress":
                if progress is not None:
                    progress(message[1])
                continue
            break
    finally:
        receiver.close()
        process.join()
    if message[0] == "error":
        _kind, name, text = message
        if name == "Mp4fbaError":
            raise Mp4fbaError(text)
        raise RuntimeError(f"espeak-ng synthesis failed: {name}: {text}")
    _kind, rate, samples, phonemes, words, marks = message
    run = _Run(None)
    run.chunks, run.phonemes, run.words, run.marks = [samples], phonemes, words, marks
    return rate, run


@dataclass(frozen=True)
class Ssml:
    """The SSML given to espeak-ng and, per SSML character, the text offset it came from."""

    markup: str
    origin: np.ndarray  # origin[i] = offset in the text of markup[i], or -1 for markup


def build_ssml(parsed: ParsedText, sentences: list[Sentence]) -> Ssml:
    """SSML for the text: sentences in ``<s>``, FAP bookmarks as marks ``b0``, ``b1``, ..."""
    marks = {mark.position: index for index, mark in enumerate(parsed.bookmarks)}
    spans = dict(parsed.spans)
    pieces: list[str] = []
    origin: list[int] = []

    def markup(piece: str) -> None:
        pieces.append(piece)
        origin.extend([-1] * len(piece))

    markup("<speak>")
    text = _NOT_XML.sub(" ", parsed.text)
    for sentence in sentences:
        markup("<s>")
        offset = sentence.start
        while offset < sentence.end:
            if offset in spans:
                if offset in marks:
                    markup(f'<mark name="b{marks[offset]}"/>')
                offset = spans[offset]
                continue
            piece = _ESCAPES.get(text[offset], text[offset])
            pieces.append(piece)
            origin.extend([offset] * len(piece))
            offset += 1
        markup("</s>")
    markup("</speak>")
    return Ssml("".join(pieces), np.array(origin, np.int64))


def _text_offsets(ssml: Ssml, positions: np.ndarray, length: int) -> np.ndarray:
    """Text offsets of 1-based SSML positions; a position on markup moves to the next text."""
    origin = ssml.origin
    following = origin.copy()
    following[following < 0] = np.iinfo(np.int64).max
    following = np.minimum.accumulate(following[::-1])[::-1]  # next text offset at or after
    index = np.clip(positions - 1, 0, len(origin) - 1)
    found = following[index]
    return np.where(found == np.iinfo(np.int64).max, length, found)


def synthesize(
    text: str | ParsedText,
    *,
    voice: str = DEFAULT_VOICE,
    rate_wpm: int = DEFAULT_RATE_WPM,
    progress: Callable[[int, int], None] | None = None,
) -> Speech:
    """Speak `text` (bookmarks allowed) with espeak-ng; `progress(done, total)` is called as it
    goes. Deterministic: the same text, voice and rate give the same samples."""
    parsed, sentences, ssml = _markup(text, voice, rate_wpm)
    total = len(ssml.markup)
    report = (lambda done: progress(min(done, total), total)) if progress else None
    if parsed.spoken.strip() or parsed.bookmarks:
        load_library()  # a missing library is reported here, before anything starts
        rate, run = _speak_in_worker(ssml.markup, voice, rate_wpm, report)
    else:
        rate, run = ESPEAK_SAMPLE_RATE, _Run(None)
    if progress is not None:
        progress(total, total)
    return _assemble(parsed, sentences, ssml, run, rate, voice, rate_wpm)


def _markup(
    text: str | ParsedText, voice: str, rate_wpm: int
) -> tuple[ParsedText, list[Sentence], Ssml]:
    """The parsed text, its sentences and its SSML, once the voice and rate are checked."""
    parsed = text if isinstance(text, ParsedText) else parse_text(text)
    if not _VOICE_NAME.match(voice):
        raise Mp4fbaError(f"{voice!r} is not an espeak-ng voice name")
    if not 80 <= rate_wpm <= 450:
        raise Mp4fbaError(f"the speech rate {rate_wpm} words per minute is outside 80..450")
    sentences = split_sentences(parsed)
    return parsed, sentences, build_ssml(parsed, sentences)


class ResidentSynthesizer:
    """espeak-ng started once in this process and kept for every text after: about 5 ms of
    CPU a sentence instead of about 25 ms for `synthesize`'s fresh process, but not
    deterministic (the same text can come out some hundred samples longer or shorter from one
    call to the next). Make one only in a process of its own, such as a server's worker: the
    library's state is the process's."""

    def __init__(self) -> None:
        self._engine = _Engine(load_library())

    def speak(
        self,
        text: str | ParsedText,
        *,
        voice: str = DEFAULT_VOICE,
        rate_wpm: int = DEFAULT_RATE_WPM,
    ) -> Speech:
        """Speak `text` (bookmarks allowed), as `synthesize` does."""
        parsed, sentences, ssml = _markup(text, voice, rate_wpm)
        run = _Run(None)
        if parsed.spoken.strip() or parsed.bookmarks:
            self._engine.speak(ssml.markup, voice, rate_wpm, run)
            rate = self._engine.sample_rate
        else:
            rate = ESPEAK_SAMPLE_RATE
        return _assemble(parsed, sentences, ssml, run, rate, voice, rate_wpm)


def _assemble(
    parsed: ParsedText,
    sentences: list[Sentence],
    ssml: Ssml,
    run: _Run,
    rate: int,
    voice: str,
    rate_wpm: int,
) -> Speech:
    samples = np.frombuffer(b"".join(run.chunks), np.int16).copy()
    end = len(samples)
    phonemes = _phonemes(run.phonemes, end, rate)
    word_at = _text_offsets(ssml, np.array([w[1] for w in run.words], np.int64), len(parsed.text))
    words = [
        Word(sample / rate, int(at), length)
        for (sample, _pos, length), at in zip(run.words, word_at, strict=True)
    ]
    bookmarks = []
    for index, mark in enumerate(parsed.bookmarks):
        sample = run.marks.get(f"b{index}")
        if sample is not None:
            bookmarks.append(TimedBookmark(mark, sample / rate))
        else:
            later = [w.start for w in words if w.position >= mark.position]
            bookmarks.append(TimedBookmark(mark, later[0] if later else end / rate, heard=False))
    return Speech(
        parsed,
        samples,
        rate,
        phonemes,
        words,
        bookmarks,
        _sentence_times(sentences, words, bookmarks, end / rate),
        voice,
        rate_wpm,
    )


def _phonemes(events: list[tuple[int, str]], end: int, rate: int) -> list[Phoneme]:
    """Phonemes from their start events: each lasts until the next starts (the last until the
    end of the audio); phonemes of no duration are left out."""
    ordered = sorted(events, key=lambda e: e[0])
    result = []
    for index, (sample, name) in enumerate(ordered):
        stop = ordered[index + 1][0] if index + 1 < len(ordered) else end
        stop = min(max(stop, sample), end)
        if stop > sample:
            result.append(Phoneme(name, sample / rate, (stop - sample) / rate))
    return result


def _sentence_times(
    sentences: list[Sentence], words: list[Word], bookmarks: list[TimedBookmark], duration: float
) -> list[TimedSentence]:
    events = sorted(
        [(w.position, w.start) for w in words] + [(b.bookmark.position, b.time) for b in bookmarks]
    )
    positions = [position for position, _time in events]
    timed: list[TimedSentence] = []
    previous = 0.0
    for index, sentence in enumerate(sentences):
        first = bisect.bisect_left(positions, sentence.start)
        last = bisect.bisect_left(positions, sentence.end)
        inside = [time for _position, time in events[first:last]]
        time = 0.0 if index == 0 else (min(inside) if inside else duration)
        previous = max(previous, time)
        timed.append(TimedSentence(sentence, previous))
    return timed


def wav_bytes(speech: Speech) -> bytes:
    """The audio as a mono 16-bit WAV file."""
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(speech.sample_rate)
        out.writeframes(speech.samples.astype("<i2").tobytes())
    return buffer.getvalue()


def write_wav(path: str | os.PathLike[str], speech: Speech) -> None:
    """Write the audio as a WAV file (atomically)."""
    write_bytes_atomic(path, wav_bytes(speech))
