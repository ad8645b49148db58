"""The TTSI stream plays on its own time base: each sentence at its time, Silence honoured."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.compositor.player import Player, audio_samples
from mp4fba.compositor.sources import Presentation, load_mp4
from mp4fba.compositor.speech import place, rate_wpm_for, sounding_length
from mp4fba.errors import Mp4fbaError
from mp4fba.systems.sources import mux_files
from mp4fba.tts.ttsi import DEFAULT_SEQUENCE, TtsSentence, encode_sentence, encode_sequence
from mp4fba.tts.ttsi_file import TtsiStream, write_ttsi_file
from mp4fba.tts.ttsi_speech import speech_rate_level, ttsi_stream
from tests.conftest import missing

pytestmark = pytest.mark.usefixtures("needs_moderngl")

FPS = 30.0
FRAME = 1 / FPS


@pytest.fixture(scope="module")
def espeak():
    from mp4fba.tts import espeak as module

    try:
        module.synthesize("Hi.")
    except Mp4fbaError as error:
        missing("espeak-ng", str(error))
    return module


def mp4_of(
    tmp_path: Path, sentences: list[tuple[float, TtsSentence]], duration_ms: float | None = None
) -> Presentation:
    """Mux the TTSI stream of these (time in ms, sentence) into an MP4 and load it back."""
    config = encode_sequence(DEFAULT_SEQUENCE, 22050)
    units = [(time, encode_sentence(s, DEFAULT_SEQUENCE)) for time, s in sentences]
    write_ttsi_file(tmp_path / "speech.ttsi", TtsiStream(config, units, duration_ms))
    mux_files(tmp_path / "speech.mp4", tts=tmp_path / "speech.ttsi")
    return load_mp4(tmp_path / "speech.mp4")


def sound_onsets(samples: np.ndarray, rate: int, pause: float = 0.15) -> list[float]:
    """Times (s) where sound starts after at least `pause` s of exact silence (or at the start)."""
    loud = np.flatnonzero(samples)
    if not len(loud):
        return []
    breaks = np.flatnonzero(np.diff(loud) > pause * rate)
    return [loud[0] / rate] + [loud[b + 1] / rate for b in breaks]


def said(text: str, index: int = 0, rate: int = 8) -> TtsSentence:
    return TtsSentence(TTS_Sentence_ID=index, Speech_Rate=rate, TTS_Text=text)


def test_sentences_sound_at_their_times_with_a_silence_between(espeak, tmp_path) -> None:
    presentation = mp4_of(
        tmp_path,
        [
            (0.0, said("Hello there.")),
            (1500.0, TtsSentence(TTS_Sentence_ID=1, Silence=True, Silence_Duration=800)),
            (3000.0, said("Good morning.", 2)),
        ],
    )
    speech = presentation.speech
    assert speech is not None
    samples = audio_samples(presentation, 0.0, presentation.duration)
    onsets = sound_onsets(samples, speech.rate)
    assert len(onsets) == 2
    assert abs(onsets[0] - 0.0) <= FRAME and abs(onsets[1] - 3.0) <= FRAME
    assert not np.any(samples[round(1.5 * speech.rate) : round(2.3 * speech.rate)])
    alone = espeak.synthesize("Good morning.")
    assert presentation.duration >= 3.0 + alone.duration - FRAME


def test_a_silent_sentence_holds_back_the_next_one(espeak, tmp_path) -> None:
    presentation = mp4_of(
        tmp_path,
        [
            (0.0, TtsSentence(Silence=True, Silence_Duration=1000)),
            (500.0, said("Good morning.", 1)),
        ],
    )
    speech = presentation.speech
    assert speech is not None
    onsets = sound_onsets(audio_samples(presentation, 0.0, presentation.duration), speech.rate)
    assert 1.0 <= onsets[0] <= 1.0 + FRAME
    assert any("TTS_Sentence 2" in note and "1.000 s" in note for note in presentation.notes)


def test_a_sentence_due_while_the_one_before_speaks_follows_its_last_sound(
    espeak, tmp_path
) -> None:
    first = espeak.synthesize("Hello there, my friend.")
    end_of_first = sounding_length(first.samples) / first.sample_rate
    presentation = mp4_of(
        tmp_path, [(0.0, said("Hello there, my friend.")), (200.0, said("Good morning.", 1))]
    )
    speech = presentation.speech
    assert speech is not None
    words = speech.synthesized.words  # type: ignore[attr-defined]
    second = [w for w in words if w.position >= len("Hello there, my friend.")]
    assert abs(second[0].start - end_of_first) < 1e-3
    samples = audio_samples(presentation, 0.0, presentation.duration)
    head = round(end_of_first * speech.rate)
    assert np.array_equal(samples[:head], first.samples[:head])


def test_speech_rate_sets_the_espeak_rate(espeak, tmp_path) -> None:
    assert rate_wpm_for(None) == espeak.DEFAULT_RATE_WPM
    for level in range(16):
        wpm = rate_wpm_for(level)
        assert 80 <= wpm <= 450
        if 80 < wpm < 450:
            assert speech_rate_level(wpm) == level
    slow = mp4_of(tmp_path, [(0.0, said("Counting one two three four.", rate=8))])
    fast = mp4_of(tmp_path, [(0.0, said("Counting one two three four.", rate=14))])
    assert fast.duration < 0.8 * slow.duration


def envelope(samples: np.ndarray, hop: int) -> np.ndarray:
    """RMS of each `hop` samples."""
    usable = len(samples) // hop * hop
    blocks = samples[:usable].astype(np.float64).reshape(-1, hop)
    return np.sqrt((blocks**2).mean(axis=1))


def word_lags(
    continuous: np.ndarray, placed: np.ndarray, starts: list[float], rate: int, hop: int, reach: int
) -> list[float]:
    """For each word, the shift (s) of `placed` against `continuous` that best matches their
    loudness envelopes over the word (searched within +-reach hops)."""
    a, b = envelope(continuous, hop), envelope(placed, hop)
    bounds = [round(s * rate / hop) for s in starts] + [len(a)]
    lags = []
    for first, last in itertools.pairwise(bounds):
        word = a[first:last]
        if last - first < 2 or not np.any(word):
            continue
        scores = {}
        for lag in range(-reach, reach + 1):
            if first + lag < 0 or last + lag > len(b):
                continue
            scores[lag] = float(np.abs(b[first + lag : last + lag] - word).sum())
        lags.append(min(scores, key=lambda k: scores[k]) * hop / rate)
    return lags


def test_the_demo_speech_keeps_each_word_where_the_continuous_synthesis_put_it(
    espeak, tmp_path
) -> None:
    text = (
        "Hello there, <FAP 2 1 40 300>my friend. This is the second sentence! "
        "<FAP 31 200 400>And here is the third one?"
    )
    whole = espeak.synthesize(text)
    assert len(whole.sentences) == 3
    write_ttsi_file(tmp_path / "speech.ttsi", ttsi_stream(whole))
    mux_files(tmp_path / "demo.mp4", tts=tmp_path / "speech.ttsi")
    presentation = load_mp4(tmp_path / "demo.mp4")
    speech = presentation.speech
    assert speech is not None and speech.rate == whole.sample_rate
    assert len(Player(presentation, (64, 48), FPS).frame_times()) == round(whole.duration * FPS)
    placed = spoken_words(speech.synthesized)
    continuous = spoken_words(whole)
    assert [w for _t, w in placed] == [w for _t, w in continuous]
    assert len(continuous) == len(whole.text.spoken.split())
    for (mine, _word), (theirs, _same) in zip(placed, continuous, strict=True):
        assert abs(mine - theirs) <= FRAME
    samples = audio_samples(presentation, 0.0, presentation.duration)
    hop = whole.sample_rate // 200  # 5 ms
    lags = word_lags(
        whole.samples,
        samples,
        [t for t, _w in continuous],
        whole.sample_rate,
        hop,
        reach=2 * round(FRAME * 200),
    )
    assert len(lags) == len(continuous)
    assert max(abs(lag) for lag in lags) <= FRAME


def spoken_words(speech: object) -> list[tuple[float, str]]:
    """(start, word) of every word event that covers some written text."""
    text = speech.text.text  # type: ignore[attr-defined]
    found = []
    for word in speech.words:  # type: ignore[attr-defined]
        written = text[word.position : word.position + word.length].strip()
        if written:
            found.append((word.start, written))
    return found


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 400), st.integers(0, 300), st.integers(0, 300)),
        min_size=1,
        max_size=6,
    )
)
def test_placing_keeps_times_order_and_never_overlaps_sound(items) -> None:
    times, pieces, sounding = [], [], []
    clock = 0
    for step, length, loud in items:
        clock += step
        times.append(clock / 100)
        pieces.append(np.ones(length, np.int16))
        sounding.append(min(loud, length))
    starts = place(times, pieces, sounding, 100)
    for index, start in enumerate(starts):
        assert start >= round(times[index] * 100)
        if index:
            free = starts[index - 1] + sounding[index - 1]
            assert start == max(round(times[index] * 100), free)


def test_a_ttsi_file_plays_on_its_time_base_and_drives_the_face(espeak, tmp_path) -> None:
    from mp4fba.compositor.player import render_file
    from mp4fba.compositor.sources import load_parts

    config = encode_sequence(DEFAULT_SEQUENCE, 22050)
    units = [
        (0.0, encode_sentence(said("Hello there."), DEFAULT_SEQUENCE)),
        (3000.0, encode_sentence(said("Good morning.", 1), DEFAULT_SEQUENCE)),
    ]
    path = tmp_path / "speech.ttsi"
    write_ttsi_file(path, TtsiStream(config, units, 5000.0))
    presentation = load_parts(ttsi=path)
    assert presentation.speech is not None and abs(presentation.duration - 5.0) < 1e-3
    player = Player(presentation, (64, 48), FPS)
    times = player.frame_times()
    assert len(times) == round(5.0 * FPS)
    onsets = sound_onsets(audio_samples(presentation, 0.0, 5.0), presentation.speech.rate)
    jaw = np.array([player.parameters(float(t))[0][2] for t in times])
    quiet = (times > onsets[0] + 1.2) & (times < onsets[1] - FRAME)
    assert np.any(jaw[times < 1.0] != jaw[0]) and np.all(jaw[quiet] == jaw[quiet][0])
    assert np.any(jaw[(times >= onsets[1]) & (times < onsets[1] + 0.5)] != jaw[quiet][0])
    with pytest.raises(Mp4fbaError, match="one sound"):
        render_file(None, str(tmp_path / "x.mp4"), ttsi=str(path), text="Hi.")


def test_a_stream_starting_late_keeps_its_first_time(espeak, tmp_path) -> None:
    presentation = mp4_of(
        tmp_path, [(1000.0, said("Hello there.")), (2500.0, said("Good morning.", 1))], 4000.0
    )
    speech = presentation.speech
    assert speech is not None and abs(presentation.duration - 4.0) < 1e-3
    onsets = sound_onsets(audio_samples(presentation, 0.0, presentation.duration), speech.rate)
    assert abs(onsets[0] - 1.0) <= FRAME and abs(onsets[1] - 2.5) <= FRAME


def test_gender_and_age_are_said_to_be_unused(espeak) -> None:
    from mp4fba.compositor.sources import speech_from_ttsi
    from mp4fba.tts.ttsi import TtsSequence, language_code

    sequence = TtsSequence(Language_Code=language_code("eng"), Gender_Enable=True, Age_Enable=True)
    config = encode_sequence(sequence, 22050)
    unit = encode_sentence(TtsSentence(Gender=True, Age=3, TTS_Text="Hello."), sequence)
    notes: list[str] = []
    speech = speech_from_ttsi(config, [(0.0, unit)], "x.mp4", None, notes)
    assert speech.duration > 0.2
    assert any("Age, Gender fields are not used" in note for note in notes)
