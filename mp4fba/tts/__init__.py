"""Speech: TTSI streams (14496-3 subpart 6), FAP bookmarks, espeak-ng, and the converter
from phonemes and bookmarks to face animation (paper §2.2).

The data path: ``synthesize(text)`` -> ``Speech`` (audio, phonemes, bookmark times) ->
``speech_to_track(speech, fps)`` -> ``mp4fba.animation.Track``; ``ttsi_stream(speech)`` ->
``TtsiStream`` -> ``write_ttsi_file``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mp4fba.tts.bookmarks import Bookmark, ParsedText, Sentence, parse_text, split_sentences
    from mp4fba.tts.converter import speech_to_track
    from mp4fba.tts.espeak import Phoneme, Speech, TimedBookmark, synthesize, write_wav
    from mp4fba.tts.ttsi import (
        TtsSentence,
        TtsSequence,
        decode_config,
        decode_sentence,
        encode_sentence,
        encode_sequence,
    )
    from mp4fba.tts.ttsi_file import TtsiStream, read_ttsi_file, write_ttsi_file
    from mp4fba.tts.ttsi_speech import ttsi_stream

# name -> the module that defines it: imported when the name is first used, so that reading a
# TTSI stream (mp4fba info on an MP4) does not import espeak-ng's driver, the converter, numpy
_HOMES = {
    **dict.fromkeys(
        ("Bookmark", "ParsedText", "Sentence", "parse_text", "split_sentences"), "bookmarks"
    ),
    "speech_to_track": "converter",
    **dict.fromkeys(("Phoneme", "Speech", "TimedBookmark", "synthesize", "write_wav"), "espeak"),
    **dict.fromkeys(
        (
            "TtsSentence",
            "TtsSequence",
            "decode_config",
            "decode_sentence",
            "encode_sentence",
            "encode_sequence",
        ),
        "ttsi",
    ),
    **dict.fromkeys(("TtsiStream", "read_ttsi_file", "write_ttsi_file"), "ttsi_file"),
    "ttsi_stream": "ttsi_speech",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{home}"), name)


__all__ = [
    "Bookmark",
    "ParsedText",
    "Phoneme",
    "Sentence",
    "Speech",
    "TimedBookmark",
    "TtsSentence",
    "TtsSequence",
    "TtsiStream",
    "decode_config",
    "decode_sentence",
    "encode_sentence",
    "encode_sequence",
    "parse_text",
    "read_ttsi_file",
    "speech_to_track",
    "split_sentences",
    "synthesize",
    "ttsi_stream",
    "write_ttsi_file",
    "write_wav",
]
