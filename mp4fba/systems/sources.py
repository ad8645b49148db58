"""Glue between the stream parts and the container: files in, `ElementaryStream`s out, and back.

`.fba` via `mp4fba.fba.access_units`, `.ttsi` via `mp4fba.tts.ttsi`, scenes (`.xmt` / `.bifs`)
via `mp4fba.systems.scene`; `mux_files` puts them in one MP4. The reverse direction
(`extract`) rebuilds those files from a demuxed MP4.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.fill import FitRule
from mp4fba.fba.rate import USUAL_TIMESCALES, media_timescale, ticks
from mp4fba.inputs import read_input, sniff_file
from mp4fba.outputs import check_outputs, write_outputs
from mp4fba.systems import demux, scene, xmt_od
from mp4fba.systems import descriptors as od
from mp4fba.systems.configs import fba_decoder_specific_info
from mp4fba.systems.descriptors import InitialObjectDescriptor
from mp4fba.systems.fba_samples import DEFAULT_AU_MS, frame_samples, stream_of_samples
from mp4fba.systems.mux import ElementaryStream, Sample, mux

EXACT = 1e-6  # ticks closer than this to a whole number count as whole


def pick_timescale(times_ms: Sequence[float]) -> int:
    """The first usual media timescale in which every time (float ms: TTSI sentences) is a
    whole number of ticks."""
    for scale in USUAL_TIMESCALES:
        if all(abs(t * scale / 1000 - round(t * scale / 1000)) < EXACT for t in times_ms):
            return scale
    return 1000  # the times are rounded to the millisecond (docs/decisions.md)


def _round_ms(value: float, scale: int) -> float | int:
    count = round(value * scale / 1000)
    ms = count * 1000 / scale
    return int(ms) if ms == int(ms) else ms


def _exact_ms(seconds: Fraction, scale: int) -> float | int:
    """An exact time as the muxer's milliseconds: an int when whole, else the float nearest to
    a whole number of ticks of `scale` (the muxer turns it back into exactly those ticks)."""
    ms = Fraction(ticks(seconds, scale) * 1000, scale)
    return ms.numerator if ms.denominator == 1 else float(ms)


# --- FBA ------------------------------------------------------------------------------------------

def fba_stream(data: bytes, *, name: str = "", au_ms: float = DEFAULT_AU_MS,
               notes: list[str] | None = None) -> ElementaryStream:
    """An `.fba` stream as an FBA ES: whole planes, at most `au_ms` of them per sample, no start
    codes; a sample is a sync sample when it begins with an I plane (`fba_samples`).

    `notes` gets a line when the demuxer cannot give these exact bytes back.
    """
    framing = frame_samples(data, au_ms, name=name)
    scale = media_timescale([*framing.frame_times, framing.duration])  # exact: fba.rate
    samples = []
    for unit in framing.samples:
        time = _exact_ms(unit.time, scale)
        samples.append(Sample(unit.data, time, time, unit.is_sync))
    last = None
    if framing.samples:
        last = _exact_ms(max(framing.duration - framing.samples[-1].time, Fraction(0)), scale)
    if notes is not None and not framing.exact:
        layout = "--start-codes" if framing.had_start_codes else "plain"
        notes.append(f"{name or 'the FBA stream'} is not in the layout `mp4fba encode` writes "
                     f"(its stuffing or the bytes after its end code differ): demux gives back "
                     f"the same planes in the {layout} layout, not these exact bytes")
    return ElementaryStream("fba", fba_decoder_specific_info(), samples, timescale=scale,
                            last_duration_ms=last, name="mp4fba FBA")


def fba_stream_of(samples: Sequence[bytes]) -> bytes:
    """The FBA elementary stream an FBA track carries (either sample layout: systems/
    fba_samples.py), ending with the end code 0x000001B1 even where another muxer left it
    out."""
    return stream_of_samples(samples).data if samples else b""


# --- TTSI -----------------------------------------------------------------------------------------

def tts_stream_of(ttsi: Any) -> ElementaryStream:
    """A `mp4fba.tts.ttsi.TtsiStream` as a TTSI ES (AudioSpecificConfig = its config)."""
    times = [t for t, _au in ttsi.sentences]
    extra = [ttsi.duration_ms] if ttsi.duration_ms is not None else []
    scale = pick_timescale(times + extra)
    samples = [Sample(au, _round_ms(t, scale), _round_ms(t, scale), True)
               for t, au in ttsi.sentences]
    last = None
    if ttsi.duration_ms is not None and times:
        last = _round_ms(ttsi.duration_ms - times[-1], scale)
    return ElementaryStream("tts", ttsi.config, samples, timescale=scale, last_duration_ms=last,
                            name="mp4fba TTSI")


def tts_stream(path: str | os.PathLike[str]) -> ElementaryStream:
    """A `.ttsi` file as a TTSI ES."""
    from mp4fba.tts.ttsi import read_ttsi_file

    return tts_stream_of(read_ttsi_file(path))


# --- scenes ---------------------------------------------------------------------------------------

@dataclass
class SceneInput:
    """What a scene gives the muxer."""

    bifs: ElementaryStream
    od: ElementaryStream | None
    iod: InitialObjectDescriptor | None


def _seconds_to_samples(units: Sequence[tuple[float, bytes]], rap_first: bool) -> list[Sample]:
    out = []
    for index, (seconds, data) in enumerate(units):
        ms = round(seconds * 1000)
        out.append(Sample(data, ms, ms, index == 0 or not rap_first))
    return out


# what a file given as the scene is instead, by its first bytes, and the option that takes it
_NOT_A_SCENE = ((b"\x00\x00\x01\xba", "an FBA stream", "--fba"),
                (b"\x00\x00\x01\x01", "an FBA stream", "--fba"),
                (b"TTSI", "a TTSI stream", "--tts"))


def _refuse_other_streams_as_scene(path: Path) -> None:
    """A sentence for an FBA or TTSI stream (or an MP4 file) given where a scene belongs."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(12)
    except OSError:
        return  # the scene reader says why it cannot be read
    for magic, what, option in _NOT_A_SCENE:
        if head.startswith(magic):
            raise Mp4fbaError(f"this is {what}, not a scene (XMT-A or .bifs): give it with "
                              f"{option}", file=str(path), byte=0)
    if head[4:8] in (b"ftyp", b"moov", b"mdat"):
        raise Mp4fbaError("this is an MP4 file, not a scene (XMT-A or .bifs)", file=str(path),
                          byte=0)


def scene_input(path: str | os.PathLike[str], fit_rules: Sequence[FitRule] = ()) -> SceneInput:
    """An XMT-A scene (coded here, its Faces given a FIT with `fit_rules`) or a `.bifs` file
    as BIFS + OD streams and the IOD."""
    path = Path(path)
    _refuse_other_streams_as_scene(path)
    kind = sniff_file(path)
    if kind not in ("bifs", "xml"):
        raise Mp4fbaError("this is not a scene: give an XMT-A document (.xmt) or a .bifs file "
                          "from `mp4fba scene encode`", file=str(path), byte=0)
    if kind == "bifs":
        if fit_rules:
            raise Mp4fbaError("a FIT can be put into an XMT-A scene only: give the scene as "
                              ".xmt, not as coded BIFS", file=str(path))
        content = scene.read_bifs_file(path)
        bifs = ElementaryStream("bifs", content.config,
                                _seconds_to_samples(content.access_units, True),
                                object_type=content.object_type_indication, name="mp4fba BIFS")
        ods = ElementaryStream("od", b"", _seconds_to_samples(content.od_access_units, False),
                               name="mp4fba OD") if content.od_access_units else None
        return SceneInput(bifs, ods, None)
    coded = scene.scene_streams(path, fit_rules=fit_rules)
    names = xmt_od.Names()
    iod = xmt_od.initial_object_descriptor(coded.iod, names) if coded.iod is not None else None
    bifs = ElementaryStream("bifs", coded.config, _seconds_to_samples(coded.access_units, True),
                            object_type=coded.object_type_indication, name="mp4fba BIFS")
    od_samples = []
    for unit in coded.od_access_units:
        ms = round(unit.time * 1000)
        try:
            data = od.build_od_commands(xmt_od.od_commands(unit.commands, names))
        except Mp4fbaError as error:
            raise error.located(file=str(path)) from None
        od_samples.append(Sample(data, ms, ms, False))
    ods = ElementaryStream("od", b"", od_samples, name="mp4fba OD") if od_samples else None
    if iod is not None:
        _bind_iod_to_streams(iod, bifs, ods)
    return SceneInput(bifs, ods, iod)


def _bind_iod_to_streams(iod: od.InitialObjectDescriptor, bifs: ElementaryStream,
                         ods: ElementaryStream | None) -> None:
    """The scene and OD streams take the ES_IDs the IOD gives them."""
    for esd in iod.es_descriptors:
        stream_type = esd.decoder_config.stream_type if esd.decoder_config else None
        if stream_type == 3 and bifs.es_id is None:
            bifs.es_id = esd.es_id
        elif stream_type == 1 and ods is not None and ods.es_id is None:
            ods.es_id = esd.es_id


# --- files into one MP4 ----------------------------------------------------------------------

def mux_files(output: str | os.PathLike[str], *, scene: str | os.PathLike[str] | None = None,
              fba: str | os.PathLike[str] | None = None,
              tts: str | os.PathLike[str] | None = None, interleave_ms: int = 500,
              moov_first: bool = True,
              progress: Callable[[int, int], object] | None = None,
              fragment_ms: int | None = None, segments: str | os.PathLike[str] | None = None,
              audio: str | os.PathLike[str] | None = None,
              au_ms: float = DEFAULT_AU_MS,
              fit: str | os.PathLike[str] | None = None) -> tuple[list[str], int]:
    """Mux a scene (.xmt or .bifs), an .fba, a .ttsi file and the speech as WAV (an AAC track)
    into `output`, fragmented every `fragment_ms` when given, or as CMAF-style segments into
    the folder `segments`; returns the notes (with the FBA track's overhead) and the bytes
    written. FBA samples hold up to `au_ms` of whole planes. `progress(done, total)` counts the
    samples written. `fit`: an XMT-A file with a FIT node (`encode --fit`) put into every Face
    of the scene, so that the decoder computes the FAPs the stream leaves out."""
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
        notes.append(f"the scene's Face holds the FIT of {fit} ({len(rules)} FAPs computed "
                     "from others)")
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

        result, _paths = fragmenter.write_segments(streams, segments,
                                                   fragment_ms=fragment_ms or 2000, iod=iod,
                                                   progress=count)
    elif fragment_ms is not None:
        from mp4fba.systems import fragmenter

        result = fragmenter.mux_fragmented(streams, output, fragment_ms=fragment_ms, iod=iod,
                                           progress=count)
    else:
        result = mux(streams, output, interleave_ms=interleave_ms, iod=iod,
                     moov_first=moov_first, progress=count)
        return notes + result.notes + result.overhead_lines(), result.size
    return notes + result.notes, result.size


# --- writing streams back out ---------------------------------------------------------------------

def _seconds(ms: float) -> float:
    return ms / 1000


def extract(mp4: demux.Mp4File, out_dir: str | os.PathLike[str], *,
            start_codes: bool = False) -> list[Path]:
    """Write each track's stream into `out_dir` (.fba, .ttsi, .bifs) and `tracks.json`;
    returns the paths. `.fba` files come in the plain layout, with `start_codes` in the
    `--start-codes` layout."""
    return write_streams(mp4, demux.streams(mp4), Path(out_dir), start_codes=start_codes)


def write_streams(mp4: Any, streams: list[ElementaryStream], out_dir: Path, *,
                  start_codes: bool = False) -> list[Path]:
    """Rebuild `.fba`, `.ttsi` and `.bifs` files of a demuxed MP4 in `out_dir`, plus
    `tracks.json` (descriptors and sample times of every track), all of them or none; returns
    the paths written.

    `.fba` files come in the plain layout (planes bit-contiguous), with `start_codes` in the
    `--start-codes` layout; MP4s of the earlier layout give their samples back joined."""
    files: list[tuple[Path, bytes | str]] = []
    summary = []
    od_tracks = [(t, s) for t, s in zip(mp4.tracks, streams) if t.kind == "od"]
    for track, stream in zip(mp4.tracks, streams):
        target: Path | None = None
        if track.kind == "fba":
            target = out_dir / f"track{track.track_id}.fba"
            files.append((target, stream_of_samples([s.data for s in stream.samples],
                                                    start_codes=start_codes).data))
        elif track.kind == "tts":
            from mp4fba.tts.ttsi import TtsiStream, format_ttsi

            target = out_dir / f"track{track.track_id}.ttsi"
            duration = None
            if stream.samples and stream.last_duration_ms is not None:
                duration = float(stream.samples[-1].dts_ms) + float(stream.last_duration_ms)
            files.append((target, format_ttsi(TtsiStream(
                stream.decoder_config, [(float(s.dts_ms), s.data) for s in stream.samples],
                duration))))
        elif track.kind == "bifs":
            from bifs.codec.container import BifsFile, build_bifs_file

            target = out_dir / f"track{track.track_id}.bifs"
            od_units = [(_seconds(float(s.dts_ms)), demux.restore_od_access_unit(mp4, t, s.data))
                        for t, st in od_tracks for s in st.samples]
            od_units.sort(key=lambda unit: unit[0])
            files.append((target, build_bifs_file(BifsFile(
                track.object_type or 1, stream.decoder_config,
                [(_seconds(float(s.dts_ms)), s.data) for s in stream.samples], od_units))))
        summary.append(track_summary(track, stream, target))
    files.append((out_dir / "tracks.json", json.dumps({"tracks": summary}, indent=1) + "\n"))
    write_outputs(files)
    return [path for path, _ in files]


def track_summary(track: Any, stream: ElementaryStream, target: Path | None) -> dict[str, Any]:
    """A track as JSON: identity, descriptors and every sample's time, size and sync flag."""
    esd = track.es_descriptor
    return {
        "track_id": track.track_id, "kind": track.kind, "handler": track.handler,
        "sample_entry": track.sample_entry, "timescale": track.timescale,
        "object_type_indication": track.object_type, "stream_type": track.stream_type,
        "decoder_specific_info_hex": track.decoder_config.hex(),
        "es_descriptor_hex": od.build_descriptor(esd).hex() if esd is not None else None,
        "references": track.references, "file": target.name if target else None,
        "samples": [{"dts_ms": s.dts_ms, "cts_ms": s.cts_ms, "size": len(s.data),
                     "sync": s.is_sync} for s in stream.samples],
    }
