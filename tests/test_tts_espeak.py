"""The espeak-ng binding: audio, phoneme and word events, marks, WAV, and odd input."""

from __future__ import annotations

import time
import wave
from pathlib import Path

import numpy as np
import pytest

from mp4fba.errors import Mp4fbaError
from mp4fba.tts import espeak
from mp4fba.tts.bookmarks import parse_text, split_sentences
from mp4fba.tts.converter import speech_to_track
from mp4fba.tts.espeak import build_ssml, load_library, synthesize, write_wav
from mp4fba.tts.ttsi import decode_sentence
from mp4fba.tts.ttsi_speech import ttsi_stream

pytestmark = pytest.mark.usefixtures("needs_espeak")


def test_a_missing_library_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(Mp4fbaError, match="apt-get install espeak-ng libespeak-ng1"):
        load_library("libespeak-ng-does-not-exist.so.9")
    monkeypatch.setenv(espeak.LIBRARY_ENV, "/nowhere/libespeak-ng.so.1")
    with pytest.raises(Mp4fbaError, match=r"/nowhere/libespeak-ng.so.1. cannot be loaded"):
        synthesize("Hello.")


def test_ssml_wraps_sentences_escapes_text_and_maps_positions_back() -> None:
    with pytest.raises(Mp4fbaError, match="column 25"):  # a lone '<' opens a bookmark
        parse_text("A & b. <FAP 3 10 0>C<x> < d.")
    parsed = parse_text("A & b. <FAP 3 10 0>C<x> d > e.")
    ssml = build_ssml(parsed, split_sentences(parsed))
    assert ssml.markup == ('<speak><s>A &amp; b. </s><s><mark name="b0"/>C d &gt; e.</s></speak>')
    assert len(ssml.origin) == len(ssml.markup)
    for index, offset in enumerate(ssml.origin):
        if offset >= 0:
            char = parsed.text[offset]
            assert ssml.markup[index] == char or char in "&<>"


def test_synthesis_is_deterministic_and_timed() -> None:
    text = "Hello <FAP 31 300 200>world. <FAP 32 300 200>This is a test."
    first, second = synthesize(text), synthesize(text)
    assert first.sample_rate == 22050
    assert first.samples.dtype == np.int16 and len(first.samples) > 22050
    assert np.array_equal(first.samples, second.samples)
    assert first.phonemes == second.phonemes and first.words == second.words
    starts = [p.start for p in first.phonemes]
    assert starts == sorted(starts)
    for before, after in zip(first.phonemes, first.phonemes[1:], strict=False):
        assert before.start + before.duration == pytest.approx(after.start)
    last = first.phonemes[-1]
    assert last.start + last.duration == pytest.approx(first.duration)
    assert [text[w.position : w.position + w.length] for w in first.words] == [
        "Hello",
        "world",
        "This",
        "is",
        "a",
        "test",
    ]


def test_a_mark_after_a_full_stop_is_heard() -> None:
    speech = synthesize("Hello world. <FAP 3 100 100>This is a <FAP 4 100 100>test.")
    assert all(mark.heard for mark in speech.bookmarks)
    words = {speech.text.text[w.position : w.position + w.length]: w.start for w in speech.words}
    assert speech.bookmarks[0].time == pytest.approx(words["This"], abs=0.002)
    assert speech.bookmarks[1].time == pytest.approx(words["test"], abs=0.002)


def test_a_bookmark_at_the_end_is_timed_at_the_end() -> None:
    speech = synthesize("Hello world. <FAP 3 100 100>")
    (mark,) = speech.bookmarks
    assert speech.words[-1].start < mark.time <= speech.duration + 1e-9


def test_wav_file(tmp_path: Path) -> None:
    speech = synthesize("Short.")
    write_wav(tmp_path / "a.wav", speech)
    with wave.open(str(tmp_path / "a.wav"), "rb") as read:
        assert (read.getnchannels(), read.getsampwidth(), read.getframerate()) == (1, 2, 22050)
        data = np.frombuffer(read.readframes(read.getnframes()), "<i2")
    assert np.array_equal(data, speech.samples)


def test_empty_text_is_silence_without_calling_espeak() -> None:
    for text in ("", "   \n", "<not a fap bookmark>"):
        speech = synthesize(text)
        assert len(speech.samples) == 0 and speech.phonemes == [] and speech.words == []


def test_non_ascii_text_and_other_voices() -> None:
    text = "Grüße aus Zürich, <FAP 2 1 30 200>schön! Ça va? 東京"
    speech = synthesize(text, voice="de")
    assert speech.duration > 1.0 and speech.bookmarks[0].heard
    stream = ttsi_stream(speech)
    assert (
        "".join(decode_sentence(au, stream.config).TTS_Text for _t, au in stream.sentences) == text
    )
    assert stream.sequence.language == "deu"
    english = synthesize(text)  # English voice, foreign text: spoken somehow, never a crash
    assert english.duration > 1.0


def test_bad_voice_and_rate_are_errors() -> None:
    with pytest.raises(Mp4fbaError, match="no voice"):
        synthesize("hi", voice="qq-nonexistent")
    with pytest.raises(Mp4fbaError, match="not an espeak-ng voice name"):
        synthesize("hi", voice="en; rm -rf")
    with pytest.raises(Mp4fbaError, match=r"outside 80..450"):
        synthesize("hi", rate_wpm=1000)


def test_an_error_inside_the_callback_stops_synthesis(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(self: object, event: object) -> None:
        raise RuntimeError("callback failed")

    monkeypatch.setattr(espeak._Run, "take", broken)
    with pytest.raises(RuntimeError, match="callback failed"):
        synthesize("This will not finish.")


def test_ten_thousand_words() -> None:
    words = [
        "the",
        "quick",
        "brown",
        "fox",
        "jumps",
        "over",
        "the",
        "lazy",
        "dog",
        "and",
        "runs",
        "away",
    ]
    text = " ".join(words[i % len(words)] + ("." if i % 17 == 16 else "") for i in range(10000))
    cut = text.index(" ", 600)
    text = text[:cut] + " <FAP 31 200 300>" + text[cut:]
    began = time.perf_counter()
    speech = synthesize(text, rate_wpm=350)  # a fast rate keeps the test short (450 is slower)
    seconds = time.perf_counter() - began
    assert len(speech.words) == 10000
    assert speech.duration > 1000  # over a quarter of an hour of speech
    assert speech.bookmarks[0].heard
    stream = ttsi_stream(speech)
    assert (
        "".join(decode_sentence(au, stream.config).TTS_Text for _t, au in stream.sentences) == text
    )
    track = speech_to_track(speech, 30.0)
    assert abs(track.duration - speech.duration) <= 1 / 30
    assert track.face is not None and track.face.mask[:, 30].any()
    print(
        f"10,000 words: {speech.duration:.0f} s of speech synthesized in {seconds:.1f} s, "
        f"{time.perf_counter() - began:.1f} s with the TTSI stream and the FAP track"
    )


def test_a_lost_mark_takes_the_time_of_the_next_word() -> None:
    parsed = parse_text("One <FAP 3 100 0>two <FAP 4 100 0>")
    sentences = split_sentences(parsed)
    ssml = build_ssml(parsed, sentences)
    run = espeak._Run(None)
    run.chunks = [b"\0\0" * 22050]
    run.words = [(0, ssml.markup.index("One") + 1, 3), (11025, ssml.markup.index("two") + 1, 3)]
    run.marks = {}  # espeak-ng reported neither mark
    speech = espeak._assemble(parsed, sentences, ssml, run, 22050, "en", 175)
    assert [w.position for w in speech.words] == [0, 17]
    first, last = speech.bookmarks
    assert (first.time, first.heard) == (0.5, False)
    assert (last.time, last.heard) == (1.0, False)  # no word after it: the end of the audio
