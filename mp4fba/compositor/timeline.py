"""The timeline: which decoded FBA frame each output frame shows, with values held in between.

Output frame k shows time ``start + k / fps``; a decoded frame applies from its own time until the
next one, and each FAP/BAP keeps its last transmitted value (14496-2: a parameter not sent in a
frame keeps its value). FAPs a frame does not carry are filled (``fill.py``); visemes and
expressions add their low-level sets where no low-level value was sent (``highlevel.py``).
"""

from __future__ import annotations

import math

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack
from mp4fba.compositor.fill import Fit, after_fill
from mp4fba.compositor.highlevel import (
    BLEND_MAX,
    expression_faps,
    expression_weights,
    viseme_faps,
    viseme_weights,
)
from mp4fba.errors import Mp4fbaError


def frame_count(duration: float, fps: float) -> int:
    """Number of output frames for `duration` seconds: round(duration x fps), at least 1."""
    if not (fps > 0 and math.isfinite(fps)) or not math.isfinite(duration) or duration < 0:
        raise Mp4fbaError(f"cannot make frames for {duration} s at {fps} frames/s")
    return max(1, round(duration * fps))


def frame_of_time(t: float, fps: float) -> int:
    """The output frame that first shows an event at time t: round(t x fps)."""
    return round(t * fps)


def _last_set(mask: np.ndarray) -> np.ndarray:
    """For each row and column, the row of the last True at or before it (-1 if none)."""
    rows = np.where(mask, np.arange(len(mask))[:, None], -1)
    return np.maximum.accumulate(rows, axis=0) if len(mask) else rows


def _held(values: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    last = _last_set(mask)
    cols = np.arange(mask.shape[1])[None, :]
    held = np.where(last >= 0, values[np.maximum(last, 0), cols], 0)
    return held, last >= 0


class _Schedule:
    def __init__(self, times: np.ndarray, step: float | None = None) -> None:
        self.times = np.asarray(times, np.float64)
        if self.times.ndim != 1 or np.any(np.diff(self.times) < 0):
            raise Mp4fbaError("decoded frame times must be one increasing list")
        self.step = step  # one stream frame (s): interpolate between adjacent frames; None: hold

    def index(self, t: float) -> int:
        """The decoded frame on show at time t (-1 before the first)."""
        return int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1

    def toward_next(self, i: int, t: float) -> float:
        """How far time t lies from decoded frame i toward frame i + 1 (0..1): 0 when holding
        (no step given, the last frame, or frames skipped in between, which the decoder holds)."""
        if self.step is None or i < 0 or i + 1 >= len(self.times):
            return 0.0
        gap = self.times[i + 1] - self.times[i]
        if gap <= 0 or gap > 1.5 * self.step:
            return 0.0
        return float(min(max((t - self.times[i]) / gap, 0.0), 1.0))


class FaceSchedule(_Schedule):
    """FAP amplitudes (68, low-level, high-level resolved) at any time."""

    def __init__(
        self,
        track: FaceTrack,
        times: np.ndarray,
        fit: Fit | None = None,
        own_tables: frozenset[tuple[int, int]] = frozenset(),
        step: float | None = None,
    ) -> None:
        super().__init__(times, step)
        # (FAP 1 or 2, select) the face has its own FaceDefTable for: not through highlevel.tsv
        self.own_visemes = frozenset(s for f, s in own_tables if f == 1)
        self.own_expressions = frozenset(s for f, s in own_tables if f == 2)
        if len(self.times) != track.n_frames:
            raise Mp4fbaError("there must be one time per decoded face frame")
        # the decoder's fill rules, the FIT's among them, frame by frame
        self.values, self.known = after_fill(track, fit.rules if fit is not None else ())
        self.viseme, self.has_viseme = _held(
            track.viseme.astype(np.float64), np.repeat(track.mask[:, :1], track.viseme.shape[1], 1)
        )
        self.expression, self.has_expression = _held(
            track.expression.astype(np.float64),
            np.repeat(track.mask[:, 1:2], track.expression.shape[1], 1),
        )
        self.fit = fit

    def at(self, t: float) -> np.ndarray:
        """The 68 amplitudes at time t (entries 0 and 1, FAP 1/2, are 0: they are resolved);
        with a step, between two adjacent decoded frames the line between their faces."""
        i = self.index(t)
        if i < 0:
            return np.zeros(68)
        w = self.toward_next(i, t)
        if w == 0.0:
            return self.frame_faps(i)
        return np.asarray((1 - w) * self.frame_faps(i) + w * self.frame_faps(i + 1))

    def frame_faps(self, i: int) -> np.ndarray:
        """The 68 amplitudes decoded frame i shows."""
        values, known = self.values[i], self.known[i]
        mouth = np.zeros(68)
        if self.has_viseme[i, 0]:
            v = self.viseme[i]
            mouth = viseme_faps(int(v[0]), int(v[1]), int(v[2]), self.own_visemes)
        result = np.where(known, values, mouth) + self.expression_of(i)
        result[:2] = 0.0
        return np.asarray(result)

    def expression_part(self, t: float) -> np.ndarray:
        """What FAP 2 adds at time t (68 amplitudes; 0 before any expression is sent)."""
        return self.expression_of(self.index(t))

    def expression_of(self, i: int) -> np.ndarray:
        """What FAP 2 adds in decoded frame i."""
        if i < 0 or not self.has_expression[i, 0]:
            return np.zeros(68)
        e = self.expression[i]
        return expression_faps(int(e[0]), int(e[1]), int(e[2]), int(e[3]), self.own_expressions)

    def high_level_at(self, t: float) -> list[tuple[int, int, float]]:
        """(FAP 1 or 2, select, intensity 0..63) of the visemes and expressions at time t that
        the face shows through its own FaceDefTables."""
        i = self.index(t)
        result: list[tuple[int, int, float]] = []
        if i < 0:
            return result
        if self.has_viseme[i, 0] and self.own_visemes:
            v = self.viseme[i]
            for select, weight in viseme_weights(int(v[0]), int(v[1]), int(v[2])):
                if select in self.own_visemes and weight > 0:
                    result.append((1, select, weight * BLEND_MAX))
        if self.has_expression[i, 0] and self.own_expressions:
            e = self.expression[i]
            for select, weight in expression_weights(int(e[0]), int(e[1]), int(e[2]), int(e[3])):
                if select in self.own_expressions and weight > 0:
                    result.append((2, select, weight * BLEND_MAX))
        return result


class BodySchedule(_Schedule):
    """BAP values (296) and which are set, at any time."""

    def __init__(self, track: BodyTrack, times: np.ndarray, step: float | None = None) -> None:
        super().__init__(times, step)
        if len(self.times) != track.n_frames:
            raise Mp4fbaError("there must be one time per decoded body frame")
        self.values, self.known = _held(track.values.astype(np.float64), track.mask)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The 296 values (0 where never sent) and the mask of sent ones."""
        i = self.index(t)
        if i < 0:
            return np.zeros(296), np.zeros(296, bool)
        w = self.toward_next(i, t)
        if w == 0.0:
            return self.values[i], self.known[i]
        both = self.known[i] & self.known[i + 1]
        mixed = np.where(both, (1 - w) * self.values[i] + w * self.values[i + 1], self.values[i])
        return mixed, self.known[i]
