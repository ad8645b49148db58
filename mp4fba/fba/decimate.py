"""Temporal decimation (`encode --fps`) and its inverse for comparison.

`decimate` keeps, for each frame of the lower rate, the input frame nearest its time; the stream
header then carries the lower rate. A compositor that draws more frames a second than the
stream has interpolates between adjacent decoded frames (`compositor.timeline`), and so does
`interpolate_to`, which `compare` uses to set a decimated stream beside its input.
"""

from __future__ import annotations

import math

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.errors import Mp4fbaError


def decimate(track: Track, fps: float) -> Track:
    """The track at `fps` frames/s (lower than its own): the input frame nearest each time."""
    if not (math.isfinite(fps) and fps > 0):
        raise Mp4fbaError(f"--fps must be a positive number of frames/s, not {fps}")
    if fps > track.fps + 1e-9:
        raise Mp4fbaError(
            f"--fps {fps:g} is above the input's {track.fps:g} frames/s: "
            "decimation only lowers the frame rate"
        )
    n = max(1, math.floor((track.n_frames - 1) * fps / track.fps + 1e-9) + 1)
    rows = np.minimum(np.rint(np.arange(n) * track.fps / fps).astype(np.int64), track.n_frames - 1)
    return _rows(track, rows, fps)


def interpolate_to(track: Track, fps: float, n_frames: int) -> Track:
    """The track at `fps` over `n_frames` frames: values on the line between the two adjacent
    frames (where both send them, else held); masks, visemes and expressions held."""
    times = np.arange(n_frames) * track.fps / fps  # in frames of the track
    below = np.minimum(np.floor(times + 1e-9).astype(np.int64), track.n_frames - 1)
    above = np.minimum(below + 1, track.n_frames - 1)
    w = np.clip(times - below, 0.0, 1.0)[:, None]
    out = _rows(track, below, fps)
    for part, source in ((out.face, track.face), (out.body, track.body)):
        if part is None or source is None:
            continue
        both = source.mask[below] & source.mask[above]
        mixed = (1 - w) * source.values[below] + w * source.values[above]
        part.values[:] = np.where(both, np.rint(mixed), source.values[below]).astype(
            part.values.dtype
        )
    return out


def _rows(track: Track, rows: np.ndarray, fps: float) -> Track:
    face = body = None
    if track.face is not None:
        f = track.face
        face = FaceTrack(
            f.mask[rows].copy(),
            f.values[rows].copy(),
            f.viseme[rows].copy(),
            f.expression[rows].copy(),
        )
    if track.body is not None:
        body = BodyTrack(track.body.mask[rows].copy(), track.body.values[rows].copy())
    return Track(fps, face=face, body=body, name=track.name)
