"""A TTSI stream of synthesized speech (espeak-ng, `mp4fba.tts.espeak`) or of timed texts: one
text-only TTS_Sentence per sentence, with the TTS_Sequence's language and speech rate."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from mp4fba.tts.ttsi import (
    DEFAULT_SEQUENCE,
    TtsSentence,
    TtsSequence,
    encode_sentence,
    encode_sequence,
    language_code,
)
from mp4fba.tts.ttsi_file import TtsiStream

if TYPE_CHECKING:
    from mp4fba.tts.espeak import Speech


NORMAL_RATE_WPM = 175  # espeak-ng's default rate, Speech_Rate 8 ("normal")
WPM_PER_RATE_STEP = 25
_ISO639_2 = {
    "af": "afr",
    "ar": "ara",
    "bg": "bul",
    "ca": "cat",
    "cs": "ces",
    "cy": "cym",
    "da": "dan",
    "de": "deu",
    "el": "ell",
    "en": "eng",
    "eo": "epo",
    "es": "spa",
    "et": "est",
    "eu": "eus",
    "fa": "fas",
    "fi": "fin",
    "fr": "fra",
    "ga": "gle",
    "hi": "hin",
    "hr": "hrv",
    "hu": "hun",
    "id": "ind",
    "is": "isl",
    "it": "ita",
    "ja": "jpn",
    "ko": "kor",
    "la": "lat",
    "lt": "lit",
    "lv": "lav",
    "nl": "nld",
    "no": "nor",
    "nb": "nob",
    "pl": "pol",
    "pt": "por",
    "ro": "ron",
    "ru": "rus",
    "sk": "slk",
    "sl": "slv",
    "sq": "sqi",
    "sr": "srp",
    "sv": "swe",
    "sw": "swa",
    "ta": "tam",
    "tr": "tur",
    "uk": "ukr",
    "vi": "vie",
    "zh": "zho",
    "cmn": "zho",
}


def voice_language(voice: str) -> str:
    """ISO 639-2 letters for an espeak-ng voice name ("en-us" -> "eng"); "und" if unknown."""
    head = voice.lower().split("+")[0].split("-")[0]
    if head in _ISO639_2:
        return _ISO639_2[head]
    return head if len(head) == 3 and head.isalpha() and head.isascii() else "und"


def speech_rate_level(rate_wpm: int) -> int:
    """Speech_Rate (0..15, 8 = normal) for a rate in words per minute."""
    return min(15, max(0, 8 + round((rate_wpm - NORMAL_RATE_WPM) / WPM_PER_RATE_STEP)))


def text_stream(
    texts: Sequence[tuple[float, str]],
    *,
    sequence: TtsSequence = DEFAULT_SEQUENCE,
    sample_rate: int = 22050,
    speech_rate: int = 8,
    first_id: int = 0,
    duration_ms: float | None = None,
) -> TtsiStream:
    """A TTSI stream of text-only TTS_Sentences, one per (time in ms, text), bookmarks kept
    in the text; sentence ids count from `first_id` (modulo 1024, the field's 10 bits)."""
    config = encode_sequence(sequence, sample_rate)
    sentences = [
        (
            float(time_ms),
            encode_sentence(
                TtsSentence(
                    TTS_Sentence_ID=(first_id + index) % 1024,
                    Speech_Rate=speech_rate,
                    TTS_Text=text,
                ),
                sequence,
            ),
        )
        for index, (time_ms, text) in enumerate(texts)
    ]
    return TtsiStream(config, sentences, duration_ms)


def ttsi_stream(speech: Speech) -> TtsiStream:
    """The TTSI stream of synthesized speech: one TTS_Sentence per sentence, timed by espeak.

    The sentences' texts, bookmarks included, join up to the whole input text.
    """
    sequence = TtsSequence(
        Language_Code=language_code(voice_language(speech.voice)), Speech_Rate_Enable=True
    )
    rate = speech.sample_rate

    def ms(seconds: float) -> float:  # whole audio samples, as an MP4 track at `rate` keeps them
        return round(seconds * rate) * 1000 / rate

    return text_stream(
        [(ms(timed.time), timed.sentence.text) for timed in speech.sentences],
        sequence=sequence,
        sample_rate=rate,
        speech_rate=speech_rate_level(speech.rate_wpm),
        duration_ms=len(speech.samples) * 1000 / rate,
    )
