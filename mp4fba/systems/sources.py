"""Glue between the stream parts and the container: files in, `ElementaryStream`s out, and back.

Each kind of stream reads and writes its own file (`systems/kinds/`: `.fba`, `.ttsi`, scenes as
`.xmt` / `.bifs`); `mux_files` puts them in one MP4, `extract` rebuilds those files from a
demuxed MP4.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.fill import FitRule
from mp4fba.inputs import read_input
from mp4fba.outputs import check_outputs, write_outputs
from mp4fba.systems import demux, kinds
from mp4fba.systems import descriptors as od
from mp4fba.systems.kinds.bifs import SceneInput, scene_input
from mp4fba.systems.kinds.fba import fba_stream, fba_stream_of
from mp4fba.systems.kinds.ttsi import pick_timescale, tts_stream, tts_stream_of
from mp4fba.systems.mux import mux
from mp4fba.systems.stream import ElementaryStream

# the readers of each kind's file, kept importable from here
__all__ = [
    "SceneInput",
    "extract",
    "fba_stream",
    "fba_stream_of",
    "mux_files",
    "pick_timescale",
    "scene_input",
    "track_summary",
    "tts_stream",
    "tts_stream_of",
    "write_streams",
]


# --- files into one MP4 ----------------------------------------------------------------------


def mux_files(
    output: str | os.PathLike[str],
    *,
    scene: str | os.PathLike[str] | None = None,
    fba: str | os.PathLike[str] | None = None,
    tts: str | os.PathLike[str] | None = None,
    interleave_ms: int = 500,
    moov_first: bool = True,
    progress: Callable[[int, int], object] | None = None,
    fragment_ms: int | None = None,
    segments: str | os.PathLike[str] | None = None,
    audio: str | os.PathLike[str] | None = None,
    au_ms: float | None = None,
    fit: str | os.PathLike[str] | None = None,
) -> tuple[list[str], int]:
    """Mux a scene (.xmt or .bifs), an .fba, a .ttsi file and the speech as WAV (an AAC track)
    into `output`, fragmented every `fragment_ms` when given, or as CMAF-style segments into
    the folder `segments`; returns the notes (with the FBA track's overhead) and the bytes
    written. FBA samples hold less than `au_ms` of whole planes (None: the stream's intra
    period). `progress(done, total)` counts the samples written. `fit`: an XMT-A file with a
    FIT node (`encode --fit`) put into every Face of the scene, so that the decoder computes
    the FAPs the stream leaves out."""
    if scene is None and fba is None and tts is None and audio is None:
        raise Mp4fbaError("nothing to mux: give --scene, --fba, --tts and/or --audio")
    if segments is None:
        check_outputs([output], [scene, fba, tts, audio])
    streams: list[ElementaryStream] = []
    notes: list[str] = []
    iod = None
    rules: tuple[FitRule, ...] = ()
    if fit is not None:
        from mp4fba.fba.fit import read_fit_rules

        if scene is None:
            raise Mp4fbaError("--fit puts a FIT into the scene: give the scene with --scene")
        rules = read_fit_rules(Path(fit))
        notes.append(
            f"the scene's Face holds the FIT of {fit} ({len(rules)} FAPs computed from others)"
        )
    if scene is not None:
        found = scene_input(scene, rules)
        streams.append(found.bifs)
        if found.od is not None:
            streams.append(found.od)
        iod = found.iod
    if fba is not None:
        streams.append(fba_stream(read_input(fba), name=str(fba), au_ms=au_ms, notes=notes))
    if tts is not None:
        streams.append(tts_stream(tts))
    if audio is not None:
        from mp4fba.systems.speech_audio import wav_stream

        streams.append(wav_stream(Path(audio)))
    total = sum(len(s.samples) for s in streams)
    done = 0

    def count(written: int) -> None:
        nonlocal done
        done += written
        if progress is not None:
            progress(done, total)

    if segments is not None:
        from mp4fba.systems import fragmenter

        result, _paths = fragmenter.write_segments(
            streams, segments, fragment_ms=fragment_ms or 2000, iod=iod, progress=count
        )
    elif fragment_ms is not None:
        from mp4fba.systems import fragmenter

        result = fragmenter.mux_fragmented(
            streams, output, fragment_ms=fragment_ms, iod=iod, progress=count
        )
    else:
        result = mux(
            streams,
            output,
            interleave_ms=interleave_ms,
            iod=iod,
            moov_first=moov_first,
            progress=count,
        )
        return notes + result.notes + result.overhead_lines(), result.size
    return notes + result.notes, result.size


# --- writing streams back out ---------------------------------------------------------------------


def extract(
    mp4: demux.Mp4File, out_dir: str | os.PathLike[str], *, start_codes: bool = False
) -> list[Path]:
    """Write each track's stream into `out_dir` (.fba, .ttsi, .bifs) and `tracks.json`;
    returns the paths. `.fba` files come in the plain layout, with `start_codes` in the
    `--start-codes` layout."""
    return write_streams(mp4, demux.streams(mp4), Path(out_dir), start_codes=start_codes)


def write_streams(
    mp4: Any, streams: list[ElementaryStream], out_dir: Path, *, start_codes: bool = False
) -> list[Path]:
    """Rebuild `.fba`, `.ttsi` and `.bifs` files of a demuxed MP4 in `out_dir`, plus
    `tracks.json` (descriptors and sample times of every track), all of them or none; returns
    the paths written.

    `.fba` files come in the plain layout (planes bit-contiguous), with `start_codes` in the
    `--start-codes` layout; MP4s of the earlier layout give their samples back joined."""
    files: list[tuple[Path, bytes | str]] = []
    summary = []
    demuxed = list(zip(mp4.tracks, streams))
    for track, stream in demuxed:
        target: Path | None = None
        kind = kinds.find(track.kind)
        content = (
            kind.stream_file(mp4, track, stream, demuxed, start_codes=start_codes)
            if kind is not None and kind.file_suffix
            else None
        )
        if kind is not None and content is not None:
            target = out_dir / f"track{track.track_id}{kind.file_suffix}"
            files.append((target, content))
        summary.append(track_summary(track, stream, target))
    files.append((out_dir / "tracks.json", json.dumps({"tracks": summary}, indent=1) + "\n"))
    write_outputs(files)
    return [path for path, _ in files]


def track_summary(track: Any, stream: ElementaryStream, target: Path | None) -> dict[str, Any]:
    """A track as JSON: identity, descriptors and every sample's time, size and sync flag."""
    esd = track.es_descriptor
    return {
        "track_id": track.track_id,
        "kind": track.kind,
        "handler": track.handler,
        "sample_entry": track.sample_entry,
        "timescale": track.timescale,
        "object_type_indication": track.object_type,
        "stream_type": track.stream_type,
        "decoder_specific_info_hex": track.decoder_specific_info.hex(),
        "es_descriptor_hex": od.build_descriptor(esd).hex() if esd is not None else None,
        "references": track.references,
        "file": target.name if target else None,
        "samples": [
            {"dts_ms": s.dts_ms, "cts_ms": s.cts_ms, "size": len(s.data), "sync": s.is_sync}
            for s in stream.samples
        ],
    }
