"""How far a coded animation is from its source: errors per parameter after the fill rules.

`compare(ref, out)` reads the reference (a .fap/.bap file, a .bvh capture retargeted as
`mp4fba bvh` does, or an FBA stream) and the coded animation (an FBA stream or the FBA track of
an MP4 file), applies the decoder's fill rules to both (`mp4fba.fba.fill`; BAPs hold their last
value) and reports, per parameter, the largest and the RMS difference in the parameter's units
and in steps at quant 1, the frame where it is largest, and the coded stream's bit rate.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba.efficient import held_body
from mp4fba.fba.fill import FitRule, after_fill
from mp4fba.fba.layout import FAP_QP
from mp4fba.fba.skips import held_track
from mp4fba.inputs import kind_or_suffix, looks_like, print_warnings, read_input, sniff_kind
from mp4fba.params import NUM_BAPS, NUM_FAPS, bap, bap_steps, fap


@dataclass
class ParameterError:
    """The error of one FAP or BAP over all frames."""

    kind: str  # "FAP" or "BAP"
    number: int
    name: str
    max_units: float
    rms_units: float
    max_steps: float  # in steps at quant 1 (QP / BQP units)
    rms_steps: float
    worst_frame: int


@dataclass
class Comparison:
    """What `compare` found."""

    reference: str
    output: str
    frames: int
    fps: float
    kbit_s: float | None  # of the coded stream (None when OUT is not a stream)
    stream_bytes: int | None
    parameters: list[ParameterError] = field(default_factory=list)
    max_steps: float = 0.0
    rms_steps: float = 0.0
    worst: str = ""  # "FAP 3 in frame 12"
    worst_frame: int = -1

    def as_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


def load(
    path: str | os.PathLike[str], *, bap_steps_table: str = "std", bap_units: str = "rad1e5"
) -> tuple[Track, bytes | None]:
    """A track from a .fap/.bap/.bvh file, an FBA stream or an MP4 file's FBA track; the
    stream's bytes too when it is one."""
    from mp4fba.fba import decode

    data = read_input(path)
    name = str(path)
    kind = kind_or_suffix(path, sniff_kind(data))
    if kind in ("fba", "mp4"):
        from mp4fba.plot import fba_stream_of_mp4

        stream = data if kind == "fba" else fba_stream_of_mp4(path)
        try:
            return held_track(decode(stream, bap_steps=bap_steps_table, name=name)), stream
        except Mp4fbaError as error:
            raise error.located(file=name) from None
    if kind != "text":
        raise Mp4fbaError(
            "compare reads .fap, .bap and .bvh files, FBA streams (.fba) and MP4 files with an "
            f"FBA track; {looks_like(data)}",
            file=name,
            byte=0,
        )
    if Path(path).suffix.lower() == ".bvh":
        from mp4fba.formats.bvh import read_bvh
        from mp4fba.mocap.retarget import bvh_to_track

        return bvh_to_track(read_bvh(data)).track, None
    from mp4fba.formats import parse_animation

    parsed = parse_animation(path, bap_units=bap_units)
    print_warnings(parsed.warnings)
    return parsed.track, None


def compare_tracks(
    ref: Track, out: Track, table: str = "std", fit: Sequence[FitRule] = ()
) -> list[ParameterError]:
    """Per-parameter errors of `out` against `ref` (same frame count), after the fill rules
    (`fit`: the FIT rules the scene gives the decoder of `out`)."""
    if ref.n_frames != out.n_frames:
        raise Mp4fbaError(
            f"the reference has {ref.n_frames} frames and the coded animation "
            f"{out.n_frames}: they cannot be compared frame by frame"
        )
    result: list[ParameterError] = []
    if ref.face is not None or out.face is not None:
        a, a_shown = _face(ref)
        b, b_shown = _face(out, fit)
        used = (a_shown | b_shown).any(axis=0)
        used[:2] = False
        result += _errors("FAP", a, b, used, FAP_QP.astype(np.float64))
    if ref.body is not None or out.body is not None:
        a, a_shown = _body(ref)
        b, b_shown = _body(out)
        used = (a_shown | b_shown).any(axis=0)
        result += _errors("BAP", a, b, used, bap_steps(table).astype(np.float64))
    return result


def _face(track: Track, fit: Sequence[FitRule] = ()) -> tuple[np.ndarray, np.ndarray]:
    if track.face is None:
        return np.zeros((track.n_frames, NUM_FAPS)), np.zeros((track.n_frames, NUM_FAPS), bool)
    values, shown = after_fill(track.face, fit)
    return np.where(shown, values, 0.0), shown


def _body(track: Track) -> tuple[np.ndarray, np.ndarray]:
    if track.body is None:
        return np.zeros((track.n_frames, NUM_BAPS)), np.zeros((track.n_frames, NUM_BAPS), bool)
    return held_body(track.body)


def _errors(
    kind: str, a: np.ndarray, b: np.ndarray, used: np.ndarray, steps: np.ndarray
) -> list[ParameterError]:
    out = []
    diff = np.abs(a - b)
    for column in np.nonzero(used)[0]:
        d = diff[:, column]
        step = steps[column] or 1.0
        rms = float(np.sqrt(np.mean(d * d))) if len(d) else 0.0
        info = fap(int(column) + 1) if kind == "FAP" else bap(int(column) + 1)
        out.append(
            ParameterError(
                kind,
                int(column) + 1,
                info.name,
                float(d.max(initial=0)),
                rms,
                float(d.max(initial=0)) / step,
                rms / step,
                int(np.argmax(d)) if len(d) else -1,
            )
        )
    return out


def compare(
    ref_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    bap_steps_table: str = "std",
    bap_units: str = "rad1e5",
    fit_path: str | os.PathLike[str] | None = None,
) -> Comparison:
    """Compare a coded animation (stream or MP4) with its reference file; `fit_path`: an XMT-A
    scene whose FIT node the decoder of OUT is given."""
    ref, _ = load(ref_path, bap_steps_table=bap_steps_table, bap_units=bap_units)
    out, stream = load(out_path, bap_steps_table=bap_steps_table, bap_units=bap_units)
    coded = out
    if out.fps < ref.fps - 1e-6 and abs(out.duration - ref.duration) <= 1 / out.fps + 1e-6:
        # decimated (encode --fps, the same length of time): on the reference's frames
        from mp4fba.fba.decimate import interpolate_to

        out = interpolate_to(out, ref.fps, ref.n_frames)
    fit: tuple[FitRule, ...] = ()
    if fit_path is not None:
        from mp4fba.fba.fit import read_fit_rules

        fit = read_fit_rules(Path(fit_path))
    parameters = compare_tracks(ref, out, bap_steps_table, fit)
    kbit_s = len(stream) * 8 / coded.duration / 1000 if stream is not None else None
    result = Comparison(
        str(ref_path),
        str(out_path),
        coded.n_frames,
        coded.fps,
        kbit_s,
        len(stream) if stream is not None else None,
        parameters,
    )
    if parameters:
        worst = max(parameters, key=lambda p: p.max_steps)
        result.max_steps = worst.max_steps
        squares = [p.rms_steps**2 for p in parameters]
        result.rms_steps = float(np.sqrt(np.mean(squares)))
        result.worst = f"{worst.kind} {worst.number} ({worst.name}) in frame {worst.worst_frame}"
        result.worst_frame = worst.worst_frame
    return result
