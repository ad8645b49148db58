"""What an export reads: the avatar of a scene (.xmt, .bifs or an MP4 with a scene) and, when
asked, an animation sampled frame by frame exactly as the compositor plays it.

The animation is the MP4's FBA track (or, for a scene file, the scene's own FAP/BAP commands),
or a given .fba, .fap or .bap file. It is sampled at the stream's own frame rate through the
compositor's schedules (``compositor/timeline.py``): each parameter holds its last sent value,
unsent FAPs are filled, FAP 1/2 (visemes, expressions) are resolved to low-level FAPs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mp4fba.animation import Track
from mp4fba.compositor.sources import (
    Presentation,
    decode_fba,
    load_mp4,
    models_from_scene,
    scene_track,
)
from mp4fba.compositor.timeline import BodySchedule, FaceSchedule, frame_count
from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import print_warnings, read_input
from mp4fba.params import NUM_BAPS, NUM_FAPS

STREAM = "stream"  # --anim without a file: the input's own animation
SCENE_SUFFIXES = (".xmt", ".bifs", ".mp4", ".m4a", ".m4v")
ANIMATION_SUFFIXES = (".fba", ".fap", ".bap")


@dataclass
class Sampled:
    """An animation as the compositor plays it, one row per frame at `fps` from time 0.

    ``faps``: (frames, 68) FAP amplitudes (FAP 1/2 resolved, their columns 0); ``baps``:
    (frames, 296) BAP values (0 where never sent). Either is None when the track lacks it.
    """

    fps: float
    times: np.ndarray
    faps: np.ndarray | None
    baps: np.ndarray | None

    @property
    def n_frames(self) -> int:
        """Number of sampled frames."""
        return len(self.times)


def _scene_document(path: Path) -> object:
    """The scene document of an XMT-A or .bifs file."""
    data = read_input(path)
    if path.suffix.lower() == ".bifs":
        from bifs.codec import decode_scene
        from bifs.codec.container import parse_bifs_file

        content = parse_bifs_file(data, str(path))
        try:
            return decode_scene(
                content.config,
                content.access_units,
                object_type_indication=content.object_type_indication,
            )
        except Mp4fbaError as error:
            raise error.located(file=str(path)) from None
    from bifs.xmt import read_xmt

    return read_xmt(data, str(path))


def _first_scene_root(doc: object, name: str) -> object:
    from bifs.scene import SceneReplace

    for au in doc.stream_units("bifs"):  # type: ignore[attr-defined]
        for command in au.commands:
            if isinstance(command, SceneReplace):
                return command.root
    raise Mp4fbaError("the scene has no SceneReplace, so it holds no avatar to export", file=name)


def animation_file(path: Path) -> tuple[Track, np.ndarray]:
    """A .fba stream, or a .fap/.bap file: its track and each frame's time (s)."""
    suffix = path.suffix.lower()
    if suffix == ".fba":
        return decode_fba(read_input(path), str(path))
    if suffix in (".fap", ".bap"):
        from mp4fba.formats import parse_animation

        parsed = parse_animation(path)
        print_warnings(parsed.warnings)
        return parsed.track, np.arange(parsed.track.n_frames) / parsed.track.fps
    raise Mp4fbaError(
        f"--anim takes a .fba, .fap or .bap file, not {suffix or 'a file without suffix'}",
        file=str(path),
    )


def load_avatar(path: str | Path, anim: str | Path | None = None) -> Presentation:
    """The avatar of a scene or MP4 file; with `anim` (STREAM or a file) its animation too.

    Without `anim` the presentation has no track. A part the animation moves but the scene
    lacks (a body for BAPs) is the compositor's default one, as `mp4fba render` shows it."""
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix not in SCENE_SUFFIXES:
        raise Mp4fbaError(
            f"export reads an avatar scene (.xmt, .bifs) or an MP4 file, "
            f"not {suffix or 'a file without suffix'}",
            file=str(file),
        )
    given = animation_file(Path(anim)) if anim is not None and anim != STREAM else None
    if suffix in (".mp4", ".m4a", ".m4v"):
        read_input(file)  # missing or oversized files fail the same way as scenes
        presentation = load_mp4(file)
        if anim is None:
            presentation.track = presentation.times = None
    else:
        doc = _scene_document(file)
        root = _first_scene_root(doc, str(file))
        presentation = Presentation()
        if anim == STREAM:
            own = scene_track(doc, root)
            if own is None:
                raise Mp4fbaError(
                    "the scene animates nothing itself: give --anim FILE (.fba, .fap or .bap)",
                    file=str(file),
                )
            presentation.track, presentation.times = own
        models_from_scene(root, presentation, want_face=False, want_body=False, base=file.parent)
    if given is not None:
        presentation.track, presentation.times = given
    if anim == STREAM and presentation.track is None:
        raise Mp4fbaError("the file has no FBA stream to export: give --anim FILE", file=str(file))
    _add_moved_parts(presentation)
    if presentation.face is None and presentation.body is None:
        raise Mp4fbaError("the scene has neither a Face nor a Body to export", file=str(file))
    return presentation


def _add_moved_parts(presentation: Presentation) -> None:
    """The default face or body where the animation moves a part the scene lacks, and the
    default face on a body with no head of its own, as the compositor draws them."""
    from mp4fba.compositor.avatar import default_body, default_face
    from mp4fba.compositor.figure import has_head

    if (
        presentation.face is None
        and presentation.body is not None
        and not has_head(presentation.body)
    ):
        presentation.face = default_face()
        presentation.notes.append(
            "the body has no head of its own: the compositor's default face is exported on it"
        )
    track = presentation.track
    if track is None:
        return
    if track.face is not None and presentation.face is None:
        presentation.face = default_face()
        presentation.notes.append(
            "the scene has no face: the compositor's default face is exported for the FAPs"
        )
    if track.body is not None and presentation.body is None:
        presentation.body = default_body()
        presentation.notes.append(
            "the scene has no body: the compositor's default body is exported for the BAPs"
        )


def sample(presentation: Presentation, fps: float | None = None) -> Sampled | None:
    """The presentation's animation at `fps` (default: the stream's own rate), or None."""
    track, times = presentation.track, presentation.times
    if track is None or times is None:
        return None
    rate = float(fps if fps is not None else track.fps)
    if not (0 < rate <= 1000):
        raise Mp4fbaError(f"the frame rate {rate} is outside 0..1000 frames/s")
    count = frame_count(presentation.animation_duration, rate)
    out_times = np.arange(count) / rate
    faps = baps = None
    if track.face is not None and presentation.face is not None:
        face = FaceSchedule(track.face, times, presentation.fit)
        faps = np.stack([face.at(float(t)) for t in out_times]).reshape(count, NUM_FAPS)
    if track.body is not None and presentation.body is not None:
        body = BodySchedule(track.body, times)
        rows = [body.at(float(t)) for t in out_times]
        baps = np.stack([np.where(mask, values, 0.0) for values, mask in rows])
        baps = baps.reshape(count, NUM_BAPS)
    return Sampled(rate, out_times, faps, baps)
