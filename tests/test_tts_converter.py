"""The phoneme/bookmark-to-FAP converter, checked against espeak-ng's own events."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba import params
from mp4fba.errors import Mp4fbaError
from mp4fba.tts.bookmarks import Bookmark, parse_text
from mp4fba.tts.converter import (
    BLEND_MAX,
    Transition,
    expression_frames,
    frame_count,
    frame_times,
    speech_to_track,
    transition_curve,
    viseme_frames,
    viseme_keys,
    viseme_weights,
)
from mp4fba.tts.espeak import Phoneme, Speech, TimedBookmark, synthesize
from mp4fba.tts.visemes import (
    CLASS_VISEMES,
    ENGLISH_VISEMES,
    MOUTH_FAPS,
    VISEME_POSES,
    viseme_of,
)

SENTENCES = [
    "Hello <FAP 31 400 300>world. <FAP 32 400 200>This is a test.",
    "<FAP 2 1 50 300>I am happy today. <FAP 48 -2000 400>Look down, <FAP 48 0 300>and up.",
    "The quick brown fox <FAP 37 300 250>jumps over the lazy dog!",
    "Is it raining? <FAP 19 500 300>Yes, it is raining in Zürich. <FAP 2 2 40 400>Sad.",
    "Numbers like 42, <FAP 64 400 200>punctuation; semicolons: and colons.",
]
FPS_VALUES = (25.0, 30.0, 60.0)


@pytest.fixture(scope="module")
def spoken(needs_espeak: None) -> list[Speech]:
    return [synthesize(text) for text in SENTENCES]


def test_tables_cover_every_viseme_and_stay_in_range() -> None:
    assert set(ENGLISH_VISEMES.values()) == set(range(params.NUM_VISEMES))
    assert set(CLASS_VISEMES.values()) == set(range(params.NUM_VISEMES))
    for viseme in params.VISEMES:  # the standard's example phonemes land on their viseme
        for phoneme in viseme.phonemes:
            if phoneme in ENGLISH_VISEMES:
                assert ENGLISH_VISEMES[phoneme] == viseme.number
    assert not VISEME_POSES[0].any()  # sil is the neutral face
    for fap in MOUTH_FAPS:
        info = params.fap(fap)
        limit = info.i_range * info.step
        column = VISEME_POSES[:, fap - 1]
        assert column.max() <= limit and column.min() >= (-limit if info.bidirectional else 0)
    assert viseme_of("_:") == 0 and viseme_of("tS") == 6 and viseme_of("aU") == 10
    assert viseme_of("y", "fr") == 14 and viseme_of("x", "de") == 5
    assert viseme_of("%%", "en") == 11  # unknown: a half-open mouth
    assert viseme_of("(fr)", "en") == 0  # a language switch is no sound


def test_every_phoneme_espeak_speaks_in_english_is_in_the_table(spoken: list[Speech]) -> None:
    names = {p.name for speech in spoken for p in speech.phonemes}
    missing = names - set(ENGLISH_VISEMES)
    # another espeak-ng release may add a phoneme: it must at least have a known class
    assert len(missing) <= 2 and all(name[0] in CLASS_VISEMES for name in missing), missing


@pytest.mark.parametrize("fps", FPS_VALUES)
def test_each_viseme_peaks_within_a_frame_of_its_phoneme_centre(
    spoken: list[Speech], fps: float
) -> None:
    for speech in spoken:
        track = speech_to_track(speech, fps)
        assert track.face is not None
        weights = viseme_weights(track.face.viseme[:, :3])
        times = frame_times(track.n_frames, fps)
        phonemes = [p for p in speech.phonemes if p.duration > 0]
        for index, phoneme in enumerate(phonemes):
            viseme = viseme_of(phoneme.name)
            previous = phonemes[index - 1].centre if index else 0.0
            following = phonemes[index + 1].centre if index + 1 < len(phonemes) else np.inf
            window = (times >= previous - 1 / fps) & (times <= following + 1 / fps)
            peak = weights[window, viseme].max()
            at_peak = times[window][weights[window, viseme] >= peak - 1e-9]
            assert np.min(np.abs(at_peak - phoneme.centre)) <= 1 / fps + 1e-9, phoneme


def _inverse_smoothstep(progress: np.ndarray) -> np.ndarray:
    return 0.5 - np.sin(np.arcsin(1.0 - 2.0 * progress) / 3.0)


def _estimated_start(
    values: np.ndarray, times: np.ndarray, old: int, target: int, duration: float, after: float
) -> float:
    """Where the smoothstep through the frames between 20% and 80% of the way must start."""
    progress = (values - old) / (target - old)
    middle = (times >= after) & (progress >= 0.2) & (progress <= 0.8)
    assert middle.any(), "no frame on the way from the old value to the target"
    starts = times[middle] - duration * _inverse_smoothstep(progress[middle])
    return float(np.median(starts))


@pytest.mark.parametrize("fps", FPS_VALUES)
def test_each_transition_starts_within_a_frame_of_its_word(
    spoken: list[Speech], fps: float
) -> None:
    for speech in spoken:
        track = speech_to_track(speech, fps)
        face = track.face
        assert face is not None
        times = frame_times(track.n_frames, fps)
        level: dict[int, int] = {}
        for timed in speech.bookmarks:
            mark = timed.bookmark
            word = next(w for w in speech.words if w.position >= mark.position)
            assert timed.heard and abs(timed.time - word.start) <= 1 / fps  # espeak's own events
            column = 1 if mark.fap == 2 else mark.fap - 1
            values = np.where(
                face.mask[:, column],
                face.expression[:, 1] if mark.fap == 2 else face.values[:, column],
                0,
            )
            old = level.get(mark.fap, 0)
            duration = mark.transition_ms / 1000
            early = (times < word.start - 1 / fps) & (times >= word.start - 0.3)
            assert np.all(values[early] == old), mark  # nothing moves before the word
            start = _estimated_start(values, times, old, mark.amplitude, duration, word.start)
            assert abs(start - word.start) <= 1 / fps, (mark, start, word)
            assert np.all(values[times >= word.start + duration + 1 / fps][:3] == mark.amplitude)
            if mark.fap not in level:  # first sent at the first frame of its first transition
                onset = int(np.argmax(face.mask[:, column]))
                assert abs(times[onset] - word.start) <= 1 / fps
            level[mark.fap] = mark.amplitude


@pytest.mark.parametrize("fps", FPS_VALUES + (12.5, 29.97))
def test_the_track_lasts_as_long_as_the_audio(spoken: list[Speech], fps: float) -> None:
    for speech in spoken:
        track = speech_to_track(speech, fps)
        assert abs(track.n_frames / fps - len(speech.samples) / speech.sample_rate) <= 1 / fps
        assert track.fps == fps


def test_the_mouth_moves_with_the_visemes_and_faces_without_visemes(spoken: list[Speech]) -> None:
    speech = spoken[2]
    both = speech_to_track(speech, 30.0)
    visemes_only = speech_to_track(speech, 30.0, mouth_faps=False)
    faps_only = speech_to_track(speech, 30.0, visemes=False)
    assert both.face is not None and visemes_only.face is not None and faps_only.face is not None
    assert both.face.mask[:, 0].all() and not faps_only.face.mask[:, 0].any()
    assert not visemes_only.face.mask[:, 2].any()
    jaw = both.face.values[:, 2]
    assert jaw.max() > 200 and jaw.min() >= 0
    expected = viseme_weights(both.face.viseme[:, :3]) @ VISEME_POSES[:, 2]
    assert np.all(np.abs(jaw - expected) <= 0.5)
    assert np.array_equal(faps_only.face.values[:, 2], jaw)


def test_bookmarks_on_mouth_faps_add_to_the_pose() -> None:
    phonemes = [Phoneme("_", 0.0, 0.2), Phoneme("A:", 0.2, 0.4), Phoneme("_", 0.6, 0.4)]
    marks = [TimedBookmark(Bookmark(3, 4320, 0), 0.3)]
    speech = Speech(parse_text(""), np.zeros(22050, np.int16), 22050, phonemes, [], marks, [])
    jaw = speech_to_track(speech, 100.0).face.values[:, 2]  # type: ignore[union-attr]
    assert jaw[:30].max() < 450 and np.all(jaw[30:] <= 4320) and jaw[40] == 4320  # clipped


def test_visemes_blend_without_steps() -> None:
    phonemes = [Phoneme(n, 0.02 * i, 0.02) for i, n in enumerate(["p", "A:", "s", "u:", "m"])]
    keys = viseme_keys(phonemes)
    times = frame_times(120, 1000.0)
    fap1 = viseme_frames(keys, times)
    weights = viseme_weights(fap1)
    assert np.allclose(weights.sum(axis=1), 1.0)
    step = np.abs(np.diff(weights, axis=0)).sum(axis=1)
    # smoothstep's slope is at most 1.5 per key interval (20 ms here), + rounding of the blend
    assert step.max() <= 2 * 1.5 / 20 + 2 / BLEND_MAX
    for time, viseme in zip(keys.times, keys.visemes, strict=True):
        assert weights[round(time * 1000), viseme] == 1.0
    assert np.all(fap1[fap1[:, 0] == fap1[:, 1], 2] == BLEND_MAX)


def test_no_phonemes_is_a_neutral_mouth() -> None:
    speech = Speech(parse_text(""), np.zeros(0, np.int16), 22050, [], [], [], [])
    track = speech_to_track(speech, 30.0)
    assert track.n_frames == 1 and track.face is not None
    assert track.face.viseme[0, :3].tolist() == [0, 0, BLEND_MAX]
    assert frame_count(0.0, 30.0) == 1
    with pytest.raises(Mp4fbaError):
        frame_count(1.0, 0.0)


def test_overlapping_transitions_continue_from_the_current_value() -> None:
    times = frame_times(3000, 1000.0)
    first = Transition(0.5, 1.0, 600.0)
    second = Transition(1.0, 0.5, -200.0)  # starts halfway through the first
    curve = transition_curve([second, first], times)
    assert curve[499] == 0.0 and curve[1000] == pytest.approx(300.0)
    assert np.all(curve[1500:] == -200.0)
    assert np.abs(np.diff(curve)).max() < 3.0  # never a jump
    alone = transition_curve([first], times)
    assert np.array_equal(curve[:1000], alone[:1000])
    tie = transition_curve([Transition(0.2, 0.0, 5.0), Transition(0.2, 0.0, 9.0)], times)
    assert tie[200] == 9.0 and tie[199] == 0.0  # equal starts: the later in the text wins


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 2.5), st.floats(0, 1.0), st.floats(-500, 500)), max_size=6))
def test_any_overlap_stays_between_the_values_it_moves_through(
    raw: list[tuple[float, float, float]],
) -> None:
    transitions = [Transition(*t) for t in raw]
    times = frame_times(300, 100.0)
    curve = transition_curve(transitions, times)
    reachable = [0.0] + [t.target for t in transitions]
    assert np.all(curve >= min(reachable) - 1e-6) and np.all(curve <= max(reachable) + 1e-6)
    for transition in sorted(transitions, key=lambda t: t.start)[-1:]:
        after = times >= transition.start + transition.duration
        assert np.allclose(curve[after], transition.target)


def test_expressions_cross_fade() -> None:
    times = frame_times(3000, 1000.0)
    marks = [
        TimedBookmark(Bookmark(2, 50, 300, 1), 0.2),
        TimedBookmark(Bookmark(2, 40, 400, 2), 1.0),
        TimedBookmark(Bookmark(2, 60, 200, 2), 2.0),
    ]
    fields = expression_frames(marks, times)
    assert fields[100].tolist() == [0, 0, 0, 0]
    assert fields[600].tolist() == [1, 50, 0, 0]
    assert fields[1200, 0] == 2 and fields[1200, 2] == 1
    assert 0 < fields[1200, 1] < 40 and 0 < fields[1200, 3] < 50
    assert fields[1500].tolist() == [2, 40, 1, 0]
    assert fields[2500].tolist() == [2, 60, 1, 0]
    for expression in (1, 2):  # what the face shows of each expression never jumps
        shown = np.where(fields[:, 0] == expression, fields[:, 1], 0) + np.where(
            fields[:, 2] == expression, fields[:, 3], 0
        )
        assert np.abs(np.diff(shown)).max() <= 1
