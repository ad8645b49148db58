"""Animation files to tracks: .fap and .bap files as read, .bvh captures retargeted to BAPs.

What `mp4fba encode` and `mp4fba bvh` read, as library calls.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.formats.bapfile import parse_bap
from mp4fba.formats.bvh import read_bvh
from mp4fba.formats.fapfile import parse_fap
from mp4fba.inputs import print_warnings, read_input
from mp4fba.mocap.retarget import Retargeted, bvh_to_track
from mp4fba.params import BAPS


def convert_bvh(
    path: str | Path,
    *,
    rig: str = "auto",
    map_file: str | Path | None = None,
    fps: float | None = None,
    scale: str | float = "height",
    spread: bool = True,
) -> Retargeted:
    """Read a BVH file and retarget it onto the H-Anim skeleton."""
    bvh = read_bvh(read_input(path), str(path))
    return bvh_to_track(bvh, rig, map_file, fps, scale, spread)


def std_table_overflows(track: Track) -> list[str]:
    """BAPs whose values pass what an I frame codes with the std step table (~1860 x step)."""
    if track.body is None:
        return []
    peak = np.where(track.body.mask, np.abs(track.body.values), 0).max(axis=0, initial=0)
    names = []
    for bap in BAPS:
        limit = 1860 * int(bap.step_std)
        if peak[bap.number - 1] > limit:
            names.append(f"{bap.name} (up to {peak[bap.number - 1]}, std limit about {limit})")
    return names


def _read_fap(path: Path, bap_units: str, fps: float | None) -> Track:
    parsed = parse_fap(path)
    print_warnings(parsed.warnings)
    return parsed.track


def _read_bap(path: Path, bap_units: str, fps: float | None) -> Track:
    parsed = parse_bap(path, units=bap_units)
    print_warnings(parsed.warnings)
    return parsed.track


def _read_bvh(path: Path, bap_units: str, fps: float | None) -> Track:
    return convert_bvh(path, fps=fps).track  # retargeted (and resampled) to BAPs


def _read_livelink_csv(path: Path, bap_units: str, fps: float | None) -> Track:
    import sys

    from mp4fba.formats.livelink import read_livelink  # Live Link Face capture -> FAPs

    track, notes = read_livelink(path, fps)
    for note in notes:
        print(f"note: {path}: {note}", file=sys.stderr)
    return track


# input suffix -> reader(path, bap_units, fps) -> Track. A capture is resampled to `fps`;
# .fap/.bap frames are kept and only coded at `fps`.
READERS: dict[str, Callable[[Path, str, float | None], Track]] = {
    ".fap": _read_fap,
    ".bap": _read_bap,
    ".bvh": _read_bvh,
    ".csv": _read_livelink_csv,
}


def read_animation_files(
    paths: Sequence[str | Path], *, bap_units: str = "rad1e5", fps: float | None = None
) -> Track:
    """One track from animation files, by suffix (.fap face, .bap body): at most one of each."""
    if not paths:
        raise Mp4fbaError("give a .fap file, a .bap file, or one of each")
    face_track = body_track = None
    for raw in paths:
        path = Path(raw)
        reader = READERS.get(path.suffix.lower())
        if reader is None:
            raise Mp4fbaError(
                f"cannot read {path.suffix or 'a file without suffix'} as animation: "
                f"give {' or '.join(sorted(READERS))} files",
                file=str(path),
            )
        track = reader(path, bap_units, fps)
        if track.face is not None:
            if face_track is not None:
                raise Mp4fbaError("two face inputs: give at most one .fap file", file=str(path))
            face_track = track
        if track.body is not None:
            if body_track is not None:
                raise Mp4fbaError("two body inputs: give at most one .bap file", file=str(path))
            body_track = track
    first = face_track or body_track
    assert first is not None
    if (
        face_track is not None
        and body_track is not None
        and face_track.n_frames != body_track.n_frames
    ):
        raise Mp4fbaError(
            f"the .fap file has {face_track.n_frames} frames and the .bap file "
            f"{body_track.n_frames}: one stream needs the same number of frames"
        )
    return Track(
        fps=fps if fps is not None else first.fps,
        face=face_track.face if face_track is not None else None,
        body=body_track.body if body_track is not None else None,
        name=first.name,
        frame_numbers=first.frame_numbers,
    )
