"""The Python API of mp4fba: what the command line does, as functions returning the project's types.

Every function here is also a top-level name of the package (``mp4fba.decode`` is
``mp4fba.api.decode``). Each imports its library when it is called, so ``import mp4fba`` stays
quick. Bad input raises `mp4fba.Mp4fbaError`, whose message says what is wrong and where.

This module is the one place that knows where each function of the library lives.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bifs.scene import SceneDocument
    from mp4fba.animation import Track
    from mp4fba.compositor.player import RenderResult
    from mp4fba.errors import Mp4fbaError
    from mp4fba.fba import DecodedStream, EncoderSettings
    from mp4fba.systems.demux import Mp4File
    from mp4fba.tts.espeak import Speech

PathLike = str | os.PathLike[str]

__all__ = [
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


# -- animation files ---------------------------------------------------------------------------


def read_animation(path: PathLike, *, bap_units: str = "rad1e5") -> Track:
    """Read a .fap (face) or .bap (body) file, or a .bvh motion capture retargeted to BAPs.

    The kind is told by the extension (else by the content for .fap/.bap). ``bap_units`` is
    the unit of a .bap file's values: ``"rad1e5"`` (1e-5 rad, as written) or ``"vreng_deg"``.
    """
    if Path(path).suffix.lower() == ".bvh":
        from mp4fba.mocap.tracks import convert_bvh

        return convert_bvh(Path(path)).track
    from mp4fba.formats import read_animation as read

    return read(path, bap_units=bap_units)


def write_animation(track: Track, path: PathLike) -> None:
    """Write the face of `track` as a .fap file or its body as a .bap file (version 3.2), by
    the extension of `path`; the file is written whole or not at all."""
    from mp4fba.errors import Mp4fbaError
    from mp4fba.formats import write_bap, write_fap

    suffix = Path(path).suffix.lower()
    if suffix == ".fap":
        write_fap(track, path)
    elif suffix == ".bap":
        write_bap(track, path)
    else:
        raise Mp4fbaError(
            f"cannot write animation as {suffix or 'a file without suffix'}: name it .fap or .bap",
            file=str(path),
        )


# -- FBA streams -------------------------------------------------------------------------------


def encode(track: Track, settings: EncoderSettings | None = None, **options: Any) -> bytes:
    """Code a track as an MPEG-4 FBA elementary stream (14496-2, predictive mode).

    Give an `mp4fba.EncoderSettings`, or its fields as keywords (``fap_quant=4,
    start_codes=True``); the defaults make the reference encoder's choices.
    """
    from mp4fba.fba import EncoderSettings as Settings
    from mp4fba.fba import encode as encode_track

    if settings is None:
        settings = Settings(**options)
    elif options:
        raise TypeError("give either settings or keyword options, not both")
    return encode_track(track, settings)


def decode(stream: bytes | PathLike, *, bap_steps: str = "std") -> DecodedStream:
    """Decode an FBA elementary stream (its bytes, or the path of a .fba file).

    Returns a `mp4fba.DecodedStream`: ``.track`` holds the FAPs and BAPs, ``.frames``
    each plane's facts. The stream does not say which BAP step table its encoder used: give
    the same ``bap_steps`` (``"std"`` or ``"visage"``).
    """
    from mp4fba.errors import Mp4fbaError
    from mp4fba.fba import decode as decode_stream

    if isinstance(stream, bytes | bytearray | memoryview):
        return decode_stream(bytes(stream), bap_steps=bap_steps)
    from mp4fba.inputs import read_input

    data = read_input(Path(stream))
    try:
        return decode_stream(data, bap_steps=bap_steps, name=Path(stream).stem)
    except Mp4fbaError as error:
        raise error.located(file=str(stream)) from None


# -- scenes ------------------------------------------------------------------------------------


def read_scene(path: PathLike) -> SceneDocument:
    """Read an XMT-A scene (14496-11), checked against the node tables as it is read."""
    from bifs.xmt import read_xmt_file

    return read_xmt_file(str(path))


def write_scene(document: SceneDocument, path: PathLike) -> None:
    """Write a scene as XMT-A (whole or not at all)."""
    from bifs.xmt import write_xmt
    from mp4fba.outputs import write_bytes_atomic

    write_bytes_atomic(path, write_xmt(document))


# -- MP4 files ---------------------------------------------------------------------------------


def mux(
    output: PathLike,
    *,
    scene: PathLike | None = None,
    fba: PathLike | None = None,
    tts: PathLike | None = None,
    interleave_ms: int = 500,
    moov_first: bool = True,
) -> tuple[list[str], int]:
    """Put a scene (.xmt or .bifs), an FBA stream (.fba) and a TTSI stream (.ttsi) into one MP4
    file (14496-14); returns the notes for the user and the size of the file in bytes."""
    from mp4fba.systems.sources import mux_files

    def path_of(name: PathLike | None) -> Path | None:
        return None if name is None else Path(name)

    return mux_files(
        Path(output),
        scene=path_of(scene),
        fba=path_of(fba),
        tts=path_of(tts),
        interleave_ms=interleave_ms,
        moov_first=moov_first,
    )


def open_mp4(path: PathLike) -> Mp4File:
    """Read the structure of an MP4 file: its tracks, their descriptors and sample tables."""
    from mp4fba.systems.demux import open_mp4 as open_file

    return open_file(path)


def demux(path: PathLike, folder: PathLike) -> list[Path]:
    """Write every stream of an MP4 file into `folder` (.fba, .ttsi, .bifs and tracks.json);
    returns the files written."""
    from mp4fba.systems.demux import open_mp4 as open_file
    from mp4fba.systems.sources import extract

    return extract(open_file(path), folder)


# -- conformance -------------------------------------------------------------------------------


def check(path: PathLike, *, bap_steps: str = "std") -> list[Mp4fbaError]:
    """Every conformance problem of an XMT-A scene, an FBA stream, a .ttsi file or an MP4 file,
    each an `mp4fba.Mp4fbaError` with its place (``.line``, ``.byte``, ``.bit``,
    ``.path``) and the rule it breaks (``.rule``); an empty list when the file conforms."""
    from mp4fba.conformance import check_data
    from mp4fba.errors import Mp4fbaError
    from mp4fba.inputs import read_input, sniff_kind

    data = read_input(Path(path))
    result = check_data(data, str(path), sniff_kind(data), bap_steps=bap_steps)
    if result.unreadable is not None:
        raise Mp4fbaError(result.unreadable, file=str(path), byte=0)
    return result.problems


# -- speech and video --------------------------------------------------------------------------


def speak(
    text: str,
    *,
    output: PathLike | None = None,
    wav: PathLike | None = None,
    ttsi: PathLike | None = None,
    fap: PathLike | None = None,
    fps: float = 30.0,
    voice: str | None = None,
    rate_wpm: int | None = None,
    fap_quant: int = 1,
    mouth: str = "both",
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Speech, Track]:
    """Speak `text` with espeak-ng and animate a face in sync (FAP bookmarks such as
    ``<FAP 2 1 50 400>`` in the text move the face); writes the outputs asked for (``output``
    an FBA stream, ``wav``, ``ttsi``, ``fap``) and returns the speech and the face track.
    ``voice`` and ``rate_wpm`` default to espeak-ng's English at 175 words per minute."""
    from mp4fba.tts.espeak import DEFAULT_RATE_WPM, DEFAULT_VOICE
    from mp4fba.tts.speak import speak as speak_text

    def name(path: PathLike | None) -> str | None:
        return None if path is None else os.fspath(path)

    return speak_text(
        text,
        output=name(output),
        wav=name(wav),
        ttsi=name(ttsi),
        fap=name(fap),
        fps=fps,
        voice=DEFAULT_VOICE if voice is None else voice,
        rate_wpm=DEFAULT_RATE_WPM if rate_wpm is None else rate_wpm,
        fap_quant=fap_quant,
        mouth=mouth,
        progress=progress,
    )


def render(mp4: PathLike, output: PathLike | None = None, **options: Any) -> RenderResult:
    """Render an MP4 file with a Face/Body scene, an FBA and a TTSI stream as a video with its
    speech (needs the ``render`` extra and ffmpeg); ``options`` are those of ``mp4fba render``
    (``size=(640, 480)``, ``fps``, ``sheet``, ``gif``, ``frames``, ``start``, ``duration``,
    ``camera``, ...)."""
    from mp4fba.compositor.player import render_file

    return render_file(os.fspath(mp4), None if output is None else os.fspath(output), **options)
