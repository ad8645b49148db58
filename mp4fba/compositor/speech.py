"""The TTSI stream on the presentation time line: each TTS_Sentence spoken at its own time.

Every TTS_Sentence is synthesized by itself (espeak-ng, its bookmarks stripped from the spoken
text) and its samples start at the sentence's time (the AU's time in the MP4, or in a .ttsi
file); a silent sentence is Silence_Duration ms of zeros. Between sentences there is silence.
A sentence whose time falls while the one before still sounds starts right after its last
sounding sample (espeak-ng's closing pause, exact zeros, may lie under it); a silent sentence
sounds for all its length. The speech lasts to the end of the last sentence's samples, or to
the stream's own end when the file states a later one.

Of the sentence fields, Speech_Rate sets espeak-ng's rate (the inverse of
``mp4fba.tts.ttsi_speech.speech_rate_level``); Gender, Age, the prosody, video and lip-shape parts
are not used, since the binding chooses the voice by language only and makes its own prosody.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.tts import espeak
from mp4fba.tts.bookmarks import Bookmark, ParsedText, Sentence
from mp4fba.tts.ttsi import TtsSentence
from mp4fba.tts.ttsi_speech import NORMAL_RATE_WPM, WPM_PER_RATE_STEP

VOICES = {"eng": "en", "fra": "fr", "deu": "de", "spa": "es", "ita": "it"}
MIN_RATE_WPM, MAX_RATE_WPM = 80, 450  # what `espeak.synthesize` accepts


@dataclass(frozen=True)
class Placed:
    """One sentence on the time line: its index, asked time and where it plays (s)."""

    index: int
    asked: float
    start: float
    end: float
    silent: bool


@dataclass
class TimedSpeech:
    """The laid-out speech: samples, the merged espeak timing, each sentence's place, notes."""

    samples: np.ndarray
    rate: int
    spoken: espeak.Speech
    placed: list[Placed]
    notes: list[str]


def voice_for(language: str | None) -> str:
    """The espeak-ng voice of a TTS_Sequence language (ISO 639-2), else the default voice."""
    return VOICES.get(language or "", espeak.DEFAULT_VOICE)


def rate_wpm_for(speech_rate: int | None) -> int:
    """espeak-ng's rate in words per minute for Speech_Rate 0..15 (8 = normal, None = normal)."""
    if speech_rate is None:
        return espeak.DEFAULT_RATE_WPM
    wpm = NORMAL_RATE_WPM + (speech_rate - 8) * WPM_PER_RATE_STEP
    return min(MAX_RATE_WPM, max(MIN_RATE_WPM, wpm))


def sounding_length(samples: np.ndarray) -> int:
    """Samples up to and including the last nonzero one (0 for silence)."""
    nonzero = np.flatnonzero(samples)
    return int(nonzero[-1]) + 1 if len(nonzero) else 0


def place(
    times: Sequence[float], pieces: Sequence[np.ndarray], sounding: Sequence[int], rate: int
) -> list[int]:
    """First sample of each piece: its time, or after the previous piece's sounding part."""
    starts: list[int] = []
    free_from = 0
    for time, piece, length in zip(times, pieces, sounding, strict=True):
        start = max(round(time * rate), free_from)
        starts.append(start)
        free_from = start + min(length, len(piece))
    return starts


def mix(pieces: Sequence[np.ndarray], starts: Sequence[int], total: int) -> np.ndarray:
    """The pieces added into one int16 track of at least `total` samples."""
    end = max([total, *(s + len(p) for s, p in zip(starts, pieces, strict=True))])
    track = np.zeros(end, np.int32)
    for start, piece in zip(starts, pieces, strict=True):
        track[start : start + len(piece)] += piece
    return np.clip(track, -32768, 32767).astype(np.int16)


def lay_out(
    sentences: Sequence[tuple[float, TtsSentence]],
    *,
    language: str | None,
    sample_rate: int,
    end_ms: float | None = None,
    name: str = "",
) -> TimedSpeech:
    """Speak each (time in ms, TTS_Sentence) at its time; `end_ms` is the stream's own end."""
    voice = voice_for(language)
    spoken: list[espeak.Speech | None] = []
    pieces: list[np.ndarray] = []
    rate = sample_rate
    for index, (_time, sentence) in enumerate(sentences):
        if sentence.Silence:
            spoken.append(None)
            continue
        try:
            speech = espeak.synthesize(
                sentence.TTS_Text, voice=voice, rate_wpm=rate_wpm_for(sentence.Speech_Rate)
            )
        except Mp4fbaError as error:
            raise error.located(file=name, path=f"TTS_Sentence {index + 1}") from None
        spoken.append(speech)
        rate = speech.sample_rate
    for (_time, sentence), said in zip(sentences, spoken, strict=True):
        if said is None:
            pieces.append(np.zeros(round((sentence.Silence_Duration or 0) * rate / 1000), np.int16))
        else:
            pieces.append(np.asarray(said.samples, np.int16))
    sounding = [
        len(p) if s is None else sounding_length(p) for p, s in zip(pieces, spoken, strict=True)
    ]
    times = [time / 1000.0 for time, _sentence in sentences]
    starts = place(times, pieces, sounding, rate)
    total = round(end_ms * rate / 1000) if end_ms is not None and np.isfinite(end_ms) else 0
    samples = mix(pieces, starts, total)
    placed = [
        Placed(
            i, times[i], starts[i] / rate, (starts[i] + len(pieces[i])) / rate, spoken[i] is None
        )
        for i in range(len(pieces))
    ]
    merged = merge_timing(spoken, starts, samples, rate, voice)
    return TimedSpeech(samples, rate, merged, placed, _notes(sentences, placed))


def merge_timing(
    spoken: Sequence[espeak.Speech | None],
    starts: Sequence[int],
    samples: np.ndarray,
    rate: int,
    voice: str,
) -> espeak.Speech:
    """One espeak Speech for the whole stream: each sentence's phonemes, words, bookmarks and
    text moved to where it plays (texts joined in stream order)."""
    texts: list[str] = []
    spoken_texts: list[str] = []
    phonemes: list[espeak.Phoneme] = []
    words: list[espeak.Word] = []
    marks: list[espeak.TimedBookmark] = []
    timed: list[espeak.TimedSentence] = []
    bookmarks: list[Bookmark] = []
    spans: list[tuple[int, int]] = []
    offsets: list[int] = []
    text_at = spoken_at = 0
    for speech, start in zip(spoken, starts, strict=True):
        if speech is None:
            continue
        shift = start / rate
        parsed = speech.text
        phonemes += [dataclasses.replace(p, start=p.start + shift) for p in speech.phonemes]
        words += [
            espeak.Word(w.start + shift, w.position + text_at, w.length) for w in speech.words
        ]
        moved = {id(b): _moved(b, text_at, spoken_at) for b in parsed.bookmarks}
        bookmarks += [moved[id(b)] for b in parsed.bookmarks]
        marks += [
            espeak.TimedBookmark(moved.get(id(m.bookmark), m.bookmark), m.time + shift, m.heard)
            for m in speech.bookmarks
        ]
        spans += [(a + text_at, b + text_at) for a, b in parsed.spans]
        offsets += [o + text_at for o in parsed.spoken_offsets]
        timed += [
            espeak.TimedSentence(
                Sentence(s.sentence.start + text_at, s.sentence.end + text_at, s.sentence.text),
                s.time + shift,
            )
            for s in speech.sentences
        ]
        texts.append(parsed.text)
        spoken_texts.append(parsed.spoken)
        text_at += len(parsed.text)
        spoken_at += len(parsed.spoken)
    parsed_all = ParsedText(
        "".join(texts), "".join(spoken_texts), tuple(bookmarks), tuple(spans), tuple(offsets)
    )
    rate_wpm = next((s.rate_wpm for s in spoken if s is not None), espeak.DEFAULT_RATE_WPM)
    return espeak.Speech(parsed_all, samples, rate, phonemes, words, marks, timed, voice, rate_wpm)


def _moved(bookmark: Bookmark, text_at: int, spoken_at: int) -> Bookmark:
    return dataclasses.replace(
        bookmark,
        position=bookmark.position + text_at,
        spoken_position=bookmark.spoken_position + spoken_at,
    )


def _notes(sentences: Sequence[tuple[float, TtsSentence]], placed: Sequence[Placed]) -> list[str]:
    notes = []
    for item in placed:
        if item.start > item.asked + 0.0005:
            notes.append(
                f"TTS_Sentence {item.index + 1} (time {item.asked:.3f} s) starts at "
                f"{item.start:.3f} s, when the sentence before it has ended"
            )
    unused = sorted(
        {
            field
            for _time, s in sentences
            for field, value in (
                ("Gender", s.Gender),
                ("Age", s.Age),
                ("prosody", s.prosody),
                ("Video", s.video),
                ("lip shapes", s.lip_shape),
            )
            if value is not None
        }
    )
    if unused:
        notes.append(
            f"the TTS_Sentences' {', '.join(unused)} fields are not used: espeak-ng "
            "speaks with the language's voice and its own prosody (only Speech_Rate "
            "is used)"
        )
    return notes
