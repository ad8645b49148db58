"""The Phoneme/Bookmark-to-FAP converter of paper §2.2: speech timing in, a FAP track out.

Frame k shows time k / fps on the audio's time base (sample 0 is time 0); the track has
ceil(duration x fps) frames (at least one), so it lasts as long as the audio within one frame
and its last frame is less than a frame before the end of the audio.

Visemes (FAP 1) with coarticulation: each phoneme's viseme peaks at the phoneme's centre, and
between two centres the mouth blends from one viseme into the next on a smoothstep curve
(viseme_select1 = the earlier, viseme_select2 = the later, viseme_blend 63 -> 0). The same
weights mix the visemes' low-level poses (jaw, inner and outer lips) for face models without
visemes.

Bookmarks (option 2 of the paper): ``<FAP n a T>`` moves FAP n from the amplitude it has at
the bookmark's spoken time to a, over T ms on a smoothstep curve, then holds a. Overlapping
transitions of one FAP compose by "the latest start wins": a new transition starts from the
value the FAP has at that moment (mid-way through an earlier one, if it is still running) and
replaces it, so the curve never jumps. Transitions of different FAPs are independent. On a
mouth FAP the bookmark's amplitude is added to the viseme pose, and the sum is clipped to the
FAP's range. ``<FAP 2 s a T>`` fades expression s in (expression_select1/intensity1, from its
current intensity to a) while the expression it replaces fades out in select2/intensity2 over
the same T; at most two expressions mix, so a third one still fading out is dropped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mp4fba.animation import EXPRESSION_FIELDS, FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.params import NUM_FAPS
from mp4fba.tts.bookmarks import amplitude_limits
from mp4fba.tts.espeak import Phoneme, Speech, TimedBookmark
from mp4fba.tts.visemes import MOUTH_FAPS, VISEME_POSES, viseme_of

BLEND_MAX = 63


def smoothstep(x: np.ndarray) -> np.ndarray:
    """3x^2 - 2x^3 on [0, 1] (0 below, 1 above): starts and ends with zero slope."""
    clipped: np.ndarray = np.clip(x, 0.0, 1.0)
    result: np.ndarray = clipped * clipped * (3.0 - 2.0 * clipped)
    return result


def frame_count(duration: float, fps: float) -> int:
    """Frames of a track lasting `duration` seconds at `fps`: ceil(duration x fps), at least 1."""
    if not (fps > 0 and math.isfinite(fps)):
        raise Mp4fbaError(f"the frame rate must be a positive number, not {fps}")
    return max(1, math.ceil(duration * fps - 1e-9))


def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """The time in seconds of each frame: k / fps."""
    return np.arange(n_frames, dtype=np.float64) / fps


def first_frame_at(time: float, fps: float) -> int:
    """The first frame whose time is at or after `time`."""
    return max(0, math.ceil(time * fps - 1e-9))


@dataclass(frozen=True)
class VisemeKeys:
    """Viseme key points: each phoneme's viseme at the phoneme's centre (seconds)."""

    times: np.ndarray
    visemes: np.ndarray


def viseme_keys(phonemes: Sequence[Phoneme], voice: str = "en") -> VisemeKeys:
    """One key per phoneme of nonzero duration, at its centre."""
    times = np.array([p.centre for p in phonemes if p.duration > 0], np.float64)
    visemes = np.array([viseme_of(p.name, voice) for p in phonemes if p.duration > 0], np.int64)
    return VisemeKeys(times, visemes)


def viseme_frames(keys: VisemeKeys, times: np.ndarray) -> np.ndarray:
    """FAP 1 per frame as (n, 3): viseme_select1, viseme_select2, viseme_blend."""
    n = len(times)
    out = np.zeros((n, 3), np.int64)
    if len(keys.times) == 0:
        out[:, 2] = BLEND_MAX  # silence: viseme 0 shown fully
        return out
    index = np.searchsorted(keys.times, times, side="right") - 1
    before, after = index < 0, index >= len(keys.times) - 1
    inner = ~(before | after)
    i = np.clip(index, 0, len(keys.times) - 1)
    out[:, 0] = keys.visemes[i]
    out[:, 1] = keys.visemes[np.minimum(i + 1, len(keys.times) - 1)]
    out[before, 0] = out[before, 1] = keys.visemes[0]
    out[after, 1] = out[after, 0]
    blend = np.full(n, float(BLEND_MAX))
    if inner.any():
        start, stop = keys.times[i[inner]], keys.times[i[inner] + 1]
        weight = smoothstep((times[inner] - start) / (stop - start))
        blend[inner] = BLEND_MAX * (1.0 - weight)
    out[:, 2] = np.rint(blend).astype(np.int64)
    out[out[:, 0] == out[:, 1], 2] = BLEND_MAX  # one viseme: no blend to send
    return out


def viseme_weights(fap1: np.ndarray) -> np.ndarray:
    """How much of each viseme every frame shows, (n, 15), from select1/select2/blend."""
    weights = np.zeros((len(fap1), len(VISEME_POSES)), np.float64)
    rows = np.arange(len(fap1))
    first = fap1[:, 2] / BLEND_MAX
    np.add.at(weights, (rows, fap1[:, 0]), first)
    np.add.at(weights, (rows, fap1[:, 1]), 1.0 - first)
    return weights


def mouth_pose(fap1: np.ndarray) -> np.ndarray:
    """Low-level FAP values (n, 68) of the viseme mix of each frame (zero outside the mouth)."""
    return viseme_weights(fap1) @ VISEME_POSES.astype(np.float64)


@dataclass(frozen=True)
class Transition:
    """One bookmark transition: start time (s), duration (s) and target amplitude."""

    start: float
    duration: float
    target: float


def _transition_value(transition: Transition, origin: float, time: np.ndarray) -> np.ndarray:
    if transition.duration <= 1e-9:  # a step (T = 0)
        return np.where(time >= transition.start, transition.target, origin)
    progress = smoothstep((time - transition.start) / transition.duration)
    return origin + (transition.target - origin) * progress


def transition_curve(
    transitions: Sequence[Transition], times: np.ndarray, initial: float = 0.0
) -> np.ndarray:
    """The value at `times` of one FAP driven by `transitions` (latest start wins)."""
    ordered = sorted(transitions, key=lambda t: t.start)  # stable: text order breaks ties
    values = np.full(len(times), float(initial))
    origin = float(initial)
    for index, transition in enumerate(ordered):
        end = ordered[index + 1].start if index + 1 < len(ordered) else math.inf
        inside = (times >= transition.start) & (times < end)
        values[inside] = _transition_value(transition, origin, times[inside])
        if index + 1 < len(ordered):
            origin = float(_transition_value(transition, origin, np.array([end]))[0])
    return values


def expression_frames(marks: Sequence[TimedBookmark], times: np.ndarray) -> np.ndarray:
    """FAP 2 per frame as (n, 4): select1, intensity1, select2, intensity2."""
    out = np.zeros((len(times), 4), np.float64)
    ordered = sorted((m for m in marks if m.bookmark.fap == 2), key=lambda m: m.time)
    state = (0, 0.0, 0, 0.0)  # select1, intensity1, select2, intensity2 at the current start
    for index, mark in enumerate(ordered):
        start, duration = mark.time, mark.bookmark.transition_ms / 1000.0
        expression, target = int(mark.bookmark.expression or 0), float(mark.bookmark.amplitude)
        select1, intensity1, select2, intensity2 = state
        if expression == select1:
            fade_in, fade_out, outgoing = intensity1, intensity2, select2
        elif expression == select2:
            fade_in, fade_out, outgoing = intensity2, intensity1, select1
        else:
            fade_in, fade_out, outgoing = 0.0, intensity1, select1
        rising, falling = Transition(start, duration, target), Transition(start, duration, 0.0)
        end = ordered[index + 1].time if index + 1 < len(ordered) else math.inf
        inside = (times >= start) & (times < end)
        out[inside, 0], out[inside, 2] = expression, outgoing
        out[inside, 1] = _transition_value(rising, fade_in, times[inside])
        out[inside, 3] = _transition_value(falling, fade_out, times[inside])
        if math.isfinite(end):
            at = np.array([end])
            state = (
                expression,
                float(_transition_value(rising, fade_in, at)[0]),
                outgoing,
                float(_transition_value(falling, fade_out, at)[0]),
            )
    return np.rint(out).astype(np.int64)


def speech_to_track(
    speech: Speech,
    fps: float = 30.0,
    *,
    visemes: bool = True,
    mouth_faps: bool = True,
    name: str = "speech",
) -> Track:
    """A FAP track for `speech`: visemes (FAP 1), low-level mouth FAPs and the bookmarks."""
    n = frame_count(speech.duration, fps)
    times = frame_times(n, fps)
    face = FaceTrack.empty(n)
    fap1 = viseme_frames(viseme_keys(speech.phonemes, speech.voice), times)
    if visemes:
        face.mask[:, 0] = True
        face.viseme[:, :3] = fap1
    values = np.zeros((n, NUM_FAPS), np.float64)
    if mouth_faps:
        values += mouth_pose(fap1)
        face.mask[:, [fap - 1 for fap in MOUTH_FAPS]] = True
    _apply_bookmarks(face, values, speech.bookmarks, times, fps)
    for column in range(2, NUM_FAPS):
        if face.mask[:, column].any():
            low, high = amplitude_limits(column + 1)
            face.values[:, column] = np.clip(np.rint(values[:, column]), low, high)
    face.values[~face.mask] = 0
    return Track(fps=fps, face=face, name=name)


def _apply_bookmarks(
    face: FaceTrack,
    values: np.ndarray,
    marks: Sequence[TimedBookmark],
    times: np.ndarray,
    fps: float,
) -> None:
    by_fap: dict[int, list[TimedBookmark]] = {}
    for mark in marks:
        by_fap.setdefault(mark.bookmark.fap, []).append(mark)
    for fap, group in sorted(by_fap.items()):
        onset = first_frame_at(min(m.time for m in group), fps)
        if fap == 2:
            face.mask[onset:, 1] = True
            face.expression[:, :4] = expression_frames(group, times)
            face.expression[:, len(EXPRESSION_FIELDS) - 2 :] = 0  # init_face, expression_def
            continue
        transitions = [
            Transition(m.time, m.bookmark.transition_ms / 1000.0, float(m.bookmark.amplitude))
            for m in group
        ]
        values[:, fap - 1] += transition_curve(transitions, times)
        face.mask[onset:, fap - 1] = True
