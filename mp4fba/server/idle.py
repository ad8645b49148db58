"""The avatar at rest: blinks and a small head motion, a function of the session's frame number.

The motion repeats every `CYCLE_FRAMES` frames (8 s at 30 fps), so the coded idle pieces can be
cached; the same motion is laid under speech (on FAPs the speech does not set), so the face
never freezes when a sentence starts or ends. Amplitudes are in FAPU: eyelids in IRISD
(1024 = a closed eye, 14496-2 Table C.1), head angles in AU (1e-5 rad).
"""

from __future__ import annotations

import numpy as np

from mp4fba.animation import FaceTrack, Track

FPS = 30
CYCLE_FRAMES = 8 * FPS
BLINK_STARTS = (40, 131, 203)  # frames of the cycle where a blink begins (uneven, as people do)
BLINK_SHAPE = (0.45, 0.9, 1.0, 0.8, 0.45, 0.15)  # eyelid closure over 200 ms
EYELID_CLOSED = 1024  # IRISD units
TOP_EYELIDS = (19, 20)  # close_t_l_eyelid, close_t_r_eyelid
HEAD = {48: (1200, 2, 0.5), 49: (2500, 1, 0.0), 50: (600, 1, 2.0)}  # FAP: (AU, cycles, phase)
IDLE_FAPS = TOP_EYELIDS + tuple(HEAD)


def idle_values(frames: np.ndarray) -> dict[int, np.ndarray]:
    """FAP number -> the idle value at each (absolute) frame number."""
    phase = (np.asarray(frames, np.int64) % CYCLE_FRAMES).astype(np.float64)
    closure = np.zeros(len(phase))
    for start in BLINK_STARTS:
        offset = (phase - start).astype(np.int64)
        inside = (offset >= 0) & (offset < len(BLINK_SHAPE))
        closure[inside] = np.asarray(BLINK_SHAPE)[offset[inside]]
    values = {fap: np.rint(closure * EYELID_CLOSED) for fap in TOP_EYELIDS}
    for fap, (amplitude, cycles, shift) in HEAD.items():
        angle = 2 * np.pi * cycles * phase / CYCLE_FRAMES + shift
        values[fap] = np.rint(amplitude * np.sin(angle) + 0.3 * amplitude * np.sin(3 * angle))
    return values


def with_idle_motion(face: FaceTrack, first_frame: int) -> FaceTrack:
    """`face` with the idle motion on every idle FAP it does not transmit itself."""
    frames = first_frame + np.arange(face.n_frames)
    mask, values = face.mask.copy(), face.values.copy()
    for fap, curve in idle_values(frames).items():
        column = fap - 1
        free = ~mask[:, column]
        values[free, column] = curve[free].astype(np.int64)
        mask[free, column] = True
    return FaceTrack(mask, values, face.viseme, face.expression)


def idle_track(first_frame: int, count: int) -> Track:
    """`count` frames of the avatar at rest from session frame `first_frame`."""
    return Track(fps=FPS, face=with_idle_motion(FaceTrack.empty(count), first_frame), name="idle")
