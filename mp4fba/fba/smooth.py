"""Optional smoothing of noisy capture before coding (`encode --smooth N`, off by default).

Each low-level FAP and each BAP is replaced, frame by frame, by the mean of its values in a
window of N frames centred on the frame (N odd; the first and last values repeated at the ends),
rounded to whole units; only frames where it is sent are smoothed and FAP 1/2 are left alone.
The efficient policy's bound then holds against the smoothed values; `smoothing_change` says how
far smoothing moved them, so that the whole error against the capture is known.
"""

from __future__ import annotations

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.errors import Mp4fbaError


def _smooth_columns(
    values: np.ndarray, mask: np.ndarray, window: int, first_column: int
) -> np.ndarray:
    out = values.copy()
    half = window // 2
    kernel = np.full(window, 1.0 / window)
    for column in range(first_column, values.shape[1]):
        rows = np.nonzero(mask[:, column])[0]
        if len(rows) < 2:
            continue
        series = values[rows, column].astype(np.float64)
        padded = np.concatenate([np.full(half, series[0]), series, np.full(half, series[-1])])
        out[rows, column] = np.rint(np.convolve(padded, kernel, mode="valid")).astype(np.int64)
    return out


def smoothed(track: Track, window: int) -> Track:
    """The track with every sent low-level FAP and BAP averaged over `window` frames."""
    if window < 3 or window % 2 == 0:
        raise Mp4fbaError(f"--smooth takes an odd number of frames of at least 3, not {window}")
    face = body = None
    if track.face is not None:
        f = track.face
        face = FaceTrack(
            f.mask.copy(),
            _smooth_columns(f.values, f.mask, window, 2),
            f.viseme.copy(),
            f.expression.copy(),
        )
    if track.body is not None:
        b = track.body
        body = BodyTrack(b.mask.copy(), _smooth_columns(b.values, b.mask, window, 0))
    return Track(
        track.fps, face=face, body=body, name=track.name, frame_numbers=track.frame_numbers
    )


def smoothing_change(track: Track, smooth: Track) -> int:
    """The largest change smoothing made to any sent value, in the parameter's units."""
    change = 0
    for a, b in ((track.face, smooth.face), (track.body, smooth.body)):
        if a is not None and b is not None:
            diff = np.abs(np.where(a.mask, a.values - b.values, 0))
            change = max(change, int(diff.max(initial=0)))
    return change
