"""The compositor's inputs, as a `Presentation`: an MP4 file (`load_mp4`, compositor/
mp4_source.py) or separate files (`load_parts`: an XMT-A scene, an .fba stream, a WAV, a .ttsi
stream or a text). The parts live by responsibility: presentation.py (what is played),
scene_models.py (face and body models of a scene), scene_animation.py (the scene's own FAP/BAP
animation), streams.py (FBA and speech decoded); the names are gathered here for callers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mp4fba.compositor.mp4_source import load_mp4, object_descriptor_streams
from mp4fba.compositor.presentation import Presentation, Speech
from mp4fba.compositor.scene_animation import animate_from_scene, animated_parts, scene_track
from mp4fba.compositor.scene_models import (
    default_models,
    first_root,
    models_from_scene,
    scene_root_from_xmt,
)
from mp4fba.compositor.streams import (
    decode_fba,
    read_wav,
    speech_from_text,
    speech_from_ttsi,
    speech_from_ttsi_file,
    speech_track,
)

__all__ = [
    "Presentation",
    "Speech",
    "decode_fba",
    "first_root",
    "load_mp4",
    "load_parts",
    "models_from_scene",
    "object_descriptor_streams",
    "read_wav",
    "scene_root_from_xmt",
    "scene_track",
    "speech_from_text",
    "speech_from_ttsi",
    "speech_from_ttsi_file",
]


def load_parts(
    *,
    scene: str | Path | None = None,
    fba: str | Path | None = None,
    wav: str | Path | None = None,
    text: str | None = None,
    ttsi: str | Path | None = None,
    bap_steps: str = "std",
) -> Presentation:
    """A presentation from separate files: an XMT-A scene, an .fba stream (BAPs with the
    `bap_steps` table), and a WAV, a .ttsi stream (spoken on its own time base) or a text."""
    from mp4fba.inputs import read_input

    presentation = Presentation()
    if fba is not None:
        presentation.track, presentation.times = decode_fba(
            read_input(fba), str(fba), bap_steps=bap_steps
        )
    if wav is not None:
        presentation.speech = read_wav(wav)
    elif ttsi is not None:
        presentation.speech = speech_from_ttsi_file(ttsi, presentation.notes)
        if presentation.track is None:
            speech_track(presentation)
    elif text is not None:
        presentation.speech = speech_from_text(text)
        if presentation.track is None:
            from mp4fba.tts.converter import speech_to_track
            from mp4fba.tts.espeak import synthesize

            presentation.track = speech_to_track(synthesize(text), 30.0)
            presentation.times = np.arange(presentation.track.n_frames) / 30.0
    if scene is not None:
        from bifs.xmt import read_xmt

        doc = read_xmt(read_input(scene), str(scene))
        root = first_root(doc, str(scene))
        animate_from_scene(doc, root, presentation)
    has_faps, has_baps = animated_parts(presentation)
    if scene is not None:
        models_from_scene(
            root, presentation, want_face=has_faps, want_body=has_baps, base=Path(scene).parent
        )
    else:
        default_models(presentation, has_faps or presentation.speech is not None, has_baps)
    if presentation.speech is None:
        presentation.notes.append("no speech was given, so the video is silent")
    if presentation.track is None:
        presentation.notes.append("no animation was given: the avatar stands still")
    return presentation
