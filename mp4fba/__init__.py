"""mp4fba: MPEG-4 Face and Body Animation at the systems level.

The functions of `mp4fba.api` and the project's data types are top-level names, imported
when first used so that ``import mp4fba`` stays quick::

    import mp4fba
    track = mp4fba.read_animation("examples/xface_joy.fap")
    stream = mp4fba.encode(track, fap_quant=4)
    decoded = mp4fba.decode(stream)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:
    from bifs.scene import SceneDocument
    from mp4fba.animation import BodyTrack, FaceTrack, Track
    from mp4fba.api import (
        check,
        decode,
        demux,
        encode,
        mux,
        open_mp4,
        read_animation,
        read_scene,
        render,
        speak,
        write_animation,
        write_scene,
    )
    from mp4fba.compositor.player import RenderResult
    from mp4fba.fba import DecodedStream, EncoderSettings, FrameInfo
    from mp4fba.systems.demux import Mp4File, Mp4Track
    from mp4fba.tts.espeak import Speech

__version__ = "0.1.0"

# top-level name -> the module it comes from (imported on first use)
_LAZY = {
    **{
        name: "mp4fba.api"
        for name in (
            "check",
            "decode",
            "demux",
            "encode",
            "mux",
            "open_mp4",
            "read_animation",
            "read_scene",
            "render",
            "speak",
            "write_animation",
            "write_scene",
        )
    },
    "Track": "mp4fba.animation",
    "FaceTrack": "mp4fba.animation",
    "BodyTrack": "mp4fba.animation",
    "DecodedStream": "mp4fba.fba",
    "EncoderSettings": "mp4fba.fba",
    "FrameInfo": "mp4fba.fba",
    "SceneDocument": "bifs.scene",
    "Mp4File": "mp4fba.systems.demux",
    "Mp4Track": "mp4fba.systems.demux",
    "Speech": "mp4fba.tts.espeak",
    "RenderResult": "mp4fba.compositor.player",
}

__all__ = [
    "BodyTrack",
    "DecodedStream",
    "EncoderSettings",
    "FaceTrack",
    "FrameInfo",
    "Mp4File",
    "Mp4Track",
    "Mp4fbaError",
    "RenderResult",
    "SceneDocument",
    "Speech",
    "Track",
    "__version__",
    "check",
    "decode",
    "demux",
    "encode",
    "mux",
    "open_mp4",
    "read_animation",
    "read_scene",
    "render",
    "speak",
    "write_animation",
    "write_scene",
]


def __getattr__(name: str) -> Any:
    """Import a top-level name's module the first time the name is used."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mp4fba' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
