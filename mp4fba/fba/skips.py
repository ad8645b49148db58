"""Skipped frames (skip_frames, number_of_frames_to_skip): what a decoder shows in them.

A plane whose header says "K frames skipped" stands for itself and the K frames after it: the
decoder advances its clock by K + 1 frames (the reference decoder's pts) and, sending nothing
new, holds every value meanwhile (14496-2: a parameter that is not sent keeps its value). The
efficient policy writes no plane for a frame that would change nothing; `held_track` gives the
decoded animation back at one row per frame, as the compositor's timeline shows it.
"""

from __future__ import annotations

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.fba.decoder import DecodedStream


def held_track(decoded: DecodedStream) -> Track:
    """The decoded track with every skipped frame filled in by the plane before it."""
    track = decoded.track
    repeats = np.array([info.skip + 1 for info in decoded.frames], np.int64)
    if len(repeats) == 0 or np.all(repeats == 1):
        return track
    rows = np.repeat(np.arange(track.n_frames), repeats)
    face = body = None
    if track.face is not None:
        f = track.face
        face = FaceTrack(f.mask[rows], f.values[rows], f.viseme[rows], f.expression[rows])
    if track.body is not None:
        body = BodyTrack(track.body.mask[rows], track.body.values[rows])
    numbers = np.arange(len(rows), dtype=np.int64)
    if track.frame_numbers is not None and len(track.frame_numbers):
        numbers += int(track.frame_numbers[0])
    return Track(track.fps, face=face, body=body, name=track.name, frame_numbers=numbers)
