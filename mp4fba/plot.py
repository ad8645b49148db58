"""Curves of FAP and BAP values over time, drawn to a PNG with matplotlib (Agg, no display).

x is seconds, y the value in the parameter's own unit (FAPU or AU for FAPs, 1e-5 rad for BAP
rotations, with degrees on the right-hand axis), one panel per unit and one line per parameter,
labelled with its number and 14496-2 name. For an FBA stream the I frames are marked.
Only transmitted values are drawn: a frame whose mask bit is clear leaves a gap in the samples.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mp4fba.animation import EXPRESSION_FIELDS, VISEME_FIELDS, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import atomic_output, check_outputs
from mp4fba.params import BAP_GROUPS, FAP_GROUPS, NUM_BAPS, NUM_FAPS, bap, fap

DEFAULT_WIDTH = 1400  # pixels
PANEL_HEIGHT = 340
HEADER_HEIGHT = 70
MIN_HEIGHT = 520
DPI = 100
MAX_SIDE = 8000  # pixels; larger figures are refused
MAX_LEGEND_ENTRIES = 48  # a panel with more curves gets a note instead of a legend
LEGEND_ROWS = 17
KINDS = ("FAP", "BAP")

# Panel key -> y-axis label. FAP units are fractions of the neutral face (FAPU = distance/1024).
PANEL_LABELS = {
    ("FAP", "MNS"): "MNS units\n(mouth-nose sep. / 1024)",
    ("FAP", "MW"): "MW units\n(mouth width / 1024)",
    ("FAP", "ENS"): "ENS units\n(eye-nose sep. / 1024)",
    ("FAP", "ES"): "ES units\n(eye separation / 1024)",
    ("FAP", "IRISD"): "IRISD units\n(iris diameter / 1024)",
    ("FAP", "AU"): "AU (1e-5 rad)",
    ("FAP", ""): "viseme blend /\nexpression intensity (0-63)",
    ("BAP", "1e-5 rad"): "rotation (1e-5 rad)",
    ("BAP", "translation"): "translation\n(BAP units, mm here)",
    ("BAP", ""): "extension BAP value\n(unit not defined)",
}
PANEL_ORDER = tuple(PANEL_LABELS)
LINE_STYLES = ("-", "--", ":", "-.")
FEW_SAMPLES = 40


@dataclass(frozen=True)
class Parameter:
    """One FAP or BAP chosen for plotting."""

    kind: str  # "FAP" or "BAP"
    number: int

    @property
    def name(self) -> str:
        """Its 14496-2 name."""
        return fap(self.number).name if self.kind == "FAP" else bap(self.number).name

    @property
    def unit(self) -> str:
        """Its unit as the parameter table gives it ("MNS", "1e-5 rad", ... or "")."""
        return fap(self.number).unit if self.kind == "FAP" else bap(self.number).unit

    @property
    def label(self) -> str:
        """How a legend names it: "FAP 3 open_jaw"."""
        return f"{self.kind} {self.number} {self.name}"


@dataclass
class Animation:
    """What is plotted: the track, the time of each frame, and which frames are I frames."""

    track: Track
    times: np.ndarray  # seconds, one per frame
    is_intra: np.ndarray | None  # bool per frame for an FBA stream; None for a .fap/.bap file
    source: str
    warnings: tuple[Mp4fbaError, ...] = ()  # what a lenient file reader noted


@dataclass(frozen=True)
class Curve:
    """One line: its label, panel and the transmitted samples (seconds, values)."""

    label: str
    panel: tuple[str, str]
    times: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class PlotSummary:
    """What a plot shows: parameters, lines drawn, panels, the time span and the image size."""

    parameters: int
    curves: int  # lines drawn: curves with the same values are drawn once
    panels: tuple[str, ...]
    start: float
    end: float
    width: int
    height: int
    intra_frames: int
    warnings: tuple[Mp4fbaError, ...] = ()  # what a lenient file reader noted


# -- reading ---------------------------------------------------------------------------------


def load_animation(
    path: str | os.PathLike[str], *, bap_steps: str = "std", bap_units: str = "rad1e5"
) -> Animation:
    """Read a .fap/.bap file, or decode an .fba stream or the first FBA track of an MP4 file."""
    from mp4fba.formats import parse_animation
    from mp4fba.inputs import KIND_NAMES, kind_or_suffix, read_input, sniff_file

    name = str(path)
    kind = kind_or_suffix(path, sniff_file(path))
    if kind == "fba":
        return _decoded_animation(read_input(Path(path)), name, bap_steps)
    if kind == "mp4":
        return _decoded_animation(fba_stream_of_mp4(path), name, bap_steps)
    if kind != "text":
        raise Mp4fbaError(
            "mp4fba plot reads .fap and .bap files, FBA streams (.fba) and MP4 "
            f"files with an FBA track; this looks like {_KIND_NAMES.get(kind, KIND_NAMES[kind])}",
            file=name,
            byte=0,
        )
    with open(path, "rb") as handle:  # sniff_file could read it
        head = handle.read(512)
    if Path(path).suffix.lower() == ".bvh" or head.lstrip().upper().startswith(b"HIERARCHY"):
        raise Mp4fbaError(
            "this is a BVH motion capture, which has no BAPs yet: retarget it "
            "first with `mp4fba bvh IN.bvh -o OUT.bap`, then plot the .bap",
            file=name,
            line=1,
        )
    parsed = parse_animation(path, bap_units=bap_units)
    track = parsed.track
    return Animation(
        track, np.arange(track.n_frames) / track.fps, None, name, tuple(parsed.warnings)
    )


_KIND_NAMES = {
    "xml": "an XML document",
    "ttsi": "a .ttsi speech file (text to speech, no FAP "
    "values: make a .fap from it with `mp4fba speak`)",
}


def fba_stream_of_mp4(path: str | os.PathLike[str]) -> bytes:
    """The FBA elementary stream of the first FBA track of an MP4 file (either sample layout)."""
    from mp4fba.inputs import sniff_file
    from mp4fba.systems.demux import open_mp4, samples
    from mp4fba.systems.kinds.fba import fba_stream_of
    from mp4fba.systems.stream import StreamKind

    try:
        mp4 = open_mp4(path)
    except Mp4fbaError as error:
        if sniff_file(path) == "mp4":  # else its sentence says what it looks like instead
            error.message = f"this looks like an MP4 file but it cannot be read: {error.message}"
        raise
    track = next((t for t in mp4.tracks if t.kind == StreamKind.FBA), None)
    if track is None:
        kinds = ", ".join(f"{t.track_id} ({t.kind})" for t in mp4.tracks) or "none"
        raise Mp4fbaError(
            "this MP4 file has no FBA track (visual stream, objectTypeIndication "
            f"0x20, FBA object) to plot; its tracks: {kinds}",
            file=str(path),
        )
    return fba_stream_of([sample.data for sample in samples(mp4, track)])


def _decoded_animation(data: bytes, name: str, bap_steps: str) -> Animation:
    from mp4fba.fba import decode

    try:
        decoded = decode(data, bap_steps=bap_steps, name=name)
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    frames = decoded.frames
    times = np.array([frame.pts_ms / 1000.0 for frame in frames], np.float64)
    intra = np.array([frame.is_intra for frame in frames], bool)
    if len(frames) != decoded.track.n_frames:
        raise Mp4fbaError(
            f"the decoder gave {len(frames)} frame records for {decoded.track.n_frames} frames",
            file=name,
        )
    return Animation(decoded.track, times, intra, name)


# -- choosing parameters ---------------------------------------------------------------------


def transmitted(track: Track) -> list[Parameter]:
    """Every parameter transmitted in at least one frame, FAPs first, in number order."""
    chosen: list[Parameter] = []
    if track.face is not None:
        chosen += [Parameter("FAP", int(i) + 1) for i in np.flatnonzero(track.face.mask.any(0))]
    if track.body is not None:
        chosen += [Parameter("BAP", int(i) + 1) for i in np.flatnonzero(track.body.mask.any(0))]
    return chosen


def moving(track: Track) -> list[Parameter]:
    """The transmitted parameters whose value is not 0 in at least one frame (--active)."""
    chosen: list[Parameter] = []
    if track.face is not None:
        face = track.face
        nonzero = (face.mask & (face.values != 0)).any(0)
        nonzero[0] = bool((face.mask[:, :1] & (face.viseme != 0)).any())
        nonzero[1] = bool((face.mask[:, 1:2] & (face.expression != 0)).any())
        chosen += [Parameter("FAP", int(i) + 1) for i in np.flatnonzero(nonzero)]
    if track.body is not None:
        nonzero = (track.body.mask & (track.body.values != 0)).any(0)
        chosen += [Parameter("BAP", int(i) + 1) for i in np.flatnonzero(nonzero)]
    return chosen


def _kinds_of(track: Track) -> list[str]:
    return [kind for kind, part in zip(KINDS, (track.face, track.body)) if part is not None]


def _split_kind(token: str, track: Track, what: str) -> tuple[str | None, str]:
    """("FAP"/"BAP"/None, rest) from "fap:3", "bap:48" or "3"; None when the track decides."""
    head, sep, rest = token.partition(":")
    if sep:
        kind = head.strip().upper()
        if kind not in KINDS:
            raise Mp4fbaError(f"{token!r}: a {what} prefix is fap: or bap:, not {head!r}:")
        return kind, rest.strip()
    kinds = _kinds_of(track)
    return (kinds[0] if len(kinds) == 1 else None), token


def _resolve_name(name: str, kind: str | None) -> Parameter:
    candidates = [kind] if kind else list(KINDS)
    for option in candidates:
        try:
            info = fap(name) if option == "FAP" else bap(name)
        except Mp4fbaError:
            continue
        return Parameter(option, info.number)
    what = f"no {kind}" if kind else "neither a FAP nor a BAP"
    raise Mp4fbaError(f"{what} is called {name!r} (use a number or a 14496-2 name)")


def _resolve_numbers(text: str, kind: str | None, token: str) -> list[Parameter]:
    first, dash, last = text.partition("-")
    if not first.strip().isdigit() or (dash and not last.strip().isdigit()):
        raise Mp4fbaError(f"{token!r} is not a parameter number, range (3-10) or name")
    if kind is None:
        raise Mp4fbaError(
            f"{token!r}: this input has both FAPs and BAPs, so write fap:{text} or bap:{text}"
        )
    low, high = int(first), int(last) if dash else int(first)
    count = NUM_FAPS if kind == "FAP" else NUM_BAPS
    for number in (low, high):
        if not 1 <= number <= count:
            raise Mp4fbaError(f"there is no {kind} {number}: {kind}s are numbered 1 to {count}")
    if high < low:
        raise Mp4fbaError(f"{token!r}: the range runs backwards")
    return [Parameter(kind, n) for n in range(low, high + 1)]


def parse_params(text: str, track: Track) -> list[Parameter]:
    """Parameters from "3,4,48", "3-10", "open_jaw" or, with both FAPs and BAPs, "fap:3,bap:48"."""
    chosen: list[Parameter] = []
    for token in (t.strip() for t in text.split(",")):
        if not token:
            continue
        kind, rest = _split_kind(token, track, "parameter")
        if rest[:1].isdigit():
            chosen += _resolve_numbers(rest, kind, token)
        else:
            chosen.append(_resolve_name(rest, kind))
    if not chosen:
        raise Mp4fbaError("--params names no parameter: give numbers or names, comma-separated")
    _check_present(chosen, track)
    return list(dict.fromkeys(chosen))


def _check_present(chosen: Sequence[Parameter], track: Track) -> None:
    present = set(transmitted(track))
    missing = [p for p in chosen if p not in present]
    if not missing:
        return
    kinds = _kinds_of(track)
    if any(p.kind not in kinds for p in missing):
        sent_kinds = " and ".join(kinds)
        raise Mp4fbaError(f"this input has no {missing[0].kind}s at all (only {sent_kinds}s)")
    sent = ", ".join(
        str(p.number) if len(kinds) == 1 else f"{p.kind.lower()}:{p.number}"
        for p in sorted(present, key=lambda p: (p.kind, p.number))
    )
    names = ", ".join(p.label for p in missing[:5]) + (" ..." if len(missing) > 5 else "")
    raise Mp4fbaError(
        f"not transmitted in any frame: {names}; this input sends {sent or 'nothing'}"
    )


def parse_group(text: str, track: Track) -> list[Parameter]:
    """The transmitted parameters of FAP group or BAP group `text` ("2", "fap:2", "bap:7")."""
    kind, rest = _split_kind(text.strip(), track, "group")
    if kind is None:
        raise Mp4fbaError(
            f"group {text!r}: this input has both FAPs and BAPs, so write fap:{text} or bap:{text}"
        )
    groups = FAP_GROUPS if kind == "FAP" else BAP_GROUPS
    if not rest.isdigit() or not 1 <= int(rest) <= len(groups):
        raise Mp4fbaError(
            f"there is no {kind} group {rest!r}: {kind} groups are numbered 1 to {len(groups)}"
        )
    present = set(transmitted(track))
    members = [Parameter(kind, n) for n in groups[int(rest) - 1]]
    chosen = [p for p in members if p in present]
    if not chosen:
        raise Mp4fbaError(
            f"no parameter of {kind} group {rest} ({kind}s "
            f"{', '.join(str(p.number) for p in members)}) is transmitted"
        )
    return chosen


def select_parameters(
    track: Track, *, params: str | None = None, group: str | None = None
) -> list[Parameter]:
    """The parameters to plot: by --params, by --group, or else every one that moves.

    Without a choice these are the transmitted parameters that are not 0 in every frame (all
    transmitted ones when every value is 0).
    """
    if params is not None and group is not None:
        raise Mp4fbaError("choose parameters with --params or with --group, not both")
    if params is not None:
        return parse_params(params, track)
    if group is not None:
        return parse_group(group, track)
    chosen = moving(track) or transmitted(track)
    if not chosen:
        raise Mp4fbaError("no parameter is transmitted in any frame: there is nothing to plot")
    return chosen


# -- curves ----------------------------------------------------------------------------------


def curves_of(animation: Animation, parameter: Parameter) -> list[Curve]:
    """The line(s) of one parameter: FAP 1 gives its viseme blend, FAP 2 its two intensities."""
    track, times = animation.track, animation.times
    panel = (parameter.kind, parameter.unit)
    if parameter.kind == "BAP":
        assert track.body is not None
        column = parameter.number - 1
        sent = track.body.mask[:, column]
        return [Curve(parameter.label, panel, times[sent], track.body.values[sent, column])]
    assert track.face is not None
    sent = track.face.mask[:, parameter.number - 1]
    if parameter.number == 1:
        blend = VISEME_FIELDS.index("viseme_blend")
        return [Curve("FAP 1 viseme_blend", panel, times[sent], track.face.viseme[sent, blend])]
    if parameter.number == 2:
        return [
            Curve(
                f"FAP 2 {field}",
                panel,
                times[sent],
                track.face.expression[sent, EXPRESSION_FIELDS.index(field)],
            )
            for field in ("expression_intensity1", "expression_intensity2")
        ]
    values = track.face.values[sent, parameter.number - 1]
    return [Curve(parameter.label, panel, times[sent], values)]


def merge_identical(curves: Sequence[Curve]) -> list[Curve]:
    """Curves of one panel with the same samples drawn once, their labels joined by " = "."""
    merged: list[Curve] = []
    for curve in curves:
        for index, kept in enumerate(merged):
            if (
                kept.panel == curve.panel
                and np.array_equal(kept.times, curve.times)
                and np.array_equal(kept.values, curve.values)
            ):
                merged[index] = Curve(
                    f"{kept.label}\n= {curve.label}", kept.panel, kept.times, kept.values
                )
                break
        else:
            merged.append(curve)
    return merged


def _in_window(curve: Curve, start: float, end: float) -> Curve:
    keep = (curve.times >= start) & (curve.times <= end)
    return Curve(curve.label, curve.panel, curve.times[keep], curve.values[keep])


def time_window(
    animation: Animation, start: float | None, end: float | None
) -> tuple[float, float]:
    """The [start, end] seconds to show, checked against the frames there are."""
    times = animation.times
    first, last = float(times[0]), float(times[-1])
    lo = first if start is None else start
    hi = last if end is None else end
    if start is None and end is None and hi == lo:  # one frame: show it amid one frame interval
        lo, hi = lo - 0.5 / animation.track.fps, hi + 0.5 / animation.track.fps
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise Mp4fbaError("--from and --to must be finite numbers of seconds")
    if start is not None and end is None and start >= last:
        raise Mp4fbaError(f"--from {start:g} s is not before the last frame ({last:g} s)")
    if end is not None and start is None and end <= first:
        raise Mp4fbaError(f"--to {end:g} s is not after the first frame ({first:g} s)")
    if hi <= lo:
        raise Mp4fbaError(f"--to ({hi:g} s) must come after --from ({lo:g} s)")
    if not np.any((times >= lo) & (times <= hi)):
        raise Mp4fbaError(
            f"no frame lies between {lo:g} s and {hi:g} s: the frames span "
            f"{first:g} s to {last:g} s"
        )
    return lo, hi


# -- drawing ---------------------------------------------------------------------------------


def _matplotlib() -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise Mp4fbaError(
            "mp4fba plot needs matplotlib: install it with "
            "pip install 'mp4fba[plot]' (or pip install matplotlib)"
        ) from None
    return Figure, FigureCanvasAgg


def figure_size(panels: int, size: tuple[int, int] | None = None) -> tuple[int, int]:
    """Width and height in pixels: `size` if given, else DEFAULT_WIDTH and a height per panel."""
    width, height = (
        size
        if size is not None
        else (DEFAULT_WIDTH, max(MIN_HEIGHT, HEADER_HEIGHT + PANEL_HEIGHT * panels))
    )
    if not (200 <= width <= MAX_SIDE and 150 <= height <= MAX_SIDE):
        raise Mp4fbaError(
            f"a plot of {width}x{height} pixels is out of range: each side must be "
            f"200 (150 high) to {MAX_SIDE} pixels"
        )
    return width, height


def _title(animation: Animation, start: float, end: float) -> str:
    track = animation.track
    frames = f"{track.n_frames} frame{'s' if track.n_frames != 1 else ''}"
    parts = [f"{Path(animation.source).name}: {frames} at {track.fps:g} fps"]
    if start > animation.times[0] or end < animation.times[-1]:
        parts.append(f"showing {start:.2f} s to {end:.2f} s")
    if animation.is_intra is not None:
        count = int(animation.is_intra.sum())
        parts.append(
            "every frame is an I frame"
            if count == len(animation.is_intra)
            else f"{count} I frames (dashed lines)"
        )
    return ", ".join(parts)


def _draw_panel(ax: Any, panel: tuple[str, str], curves: Sequence[Curve], n_frames: int) -> None:
    colors = [f"C{i}" for i in range(10)]
    for index, curve in enumerate(curves):
        # mark the samples when frames are missing or there are few of them
        sparse = len(curve.times) < 0.9 * n_frames or len(curve.times) <= FEW_SAMPLES
        ax.plot(
            curve.times,
            curve.values,
            color=colors[index % 10],
            linestyle=LINE_STYLES[(index // 10) % len(LINE_STYLES)],
            linewidth=1.4,
            marker="o" if sparse else None,
            markersize=6 if len(curve.times) <= 3 else 2.5,
            label=curve.label,
        )
    ax.set_ylabel(PANEL_LABELS.get(panel, f"{panel[0]} ({panel[1]})"), fontsize=9)
    ax.grid(True, color="0.88", linewidth=0.6)
    ax.tick_params(labelsize=8)
    if panel == ("BAP", "1e-5 rad") or panel == ("FAP", "AU"):
        degrees = ax.secondary_yaxis(
            "right", functions=(lambda v: v * 18e-4 / math.pi, lambda d: d * math.pi / 18e-4)
        )
        degrees.set_ylabel("degrees", fontsize=9)
        degrees.tick_params(labelsize=8)
    if len(curves) > MAX_LEGEND_ENTRIES:
        ax.text(
            1.09,
            0.5,
            f"{len(curves)} curves:\nno legend;\nchoose fewer\nwith --params",
            transform=ax.transAxes,
            fontsize=8,
            va="center",
        )
        return
    columns = max(1, math.ceil(len(curves) / LEGEND_ROWS))
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.07, 1.0),
        fontsize=7.5,
        ncol=columns,
        frameon=False,
        handlelength=2.4,
        borderaxespad=0.0,
    )


def _mark_intra(ax: Any, animation: Animation, start: float, end: float) -> None:
    if animation.is_intra is None or animation.is_intra.all():
        return
    for time in animation.times[animation.is_intra]:
        if start <= time <= end:
            ax.axvline(time, color="0.35", linestyle=(0, (4, 3)), linewidth=0.8, zorder=0)


def draw_figure(
    animation: Animation,
    parameters: Sequence[Parameter],
    *,
    start: float | None = None,
    end: float | None = None,
    size: tuple[int, int] | None = None,
    note: str = "",
) -> tuple[Any, PlotSummary]:
    """The matplotlib Figure (Agg canvas) of the curves of `parameters`, and what it shows."""
    if not parameters:
        raise Mp4fbaError("no parameter is chosen: there is nothing to plot")
    Figure, FigureCanvasAgg = _matplotlib()
    lo, hi = time_window(animation, start, end)
    curves = merge_identical(
        [_in_window(c, lo, hi) for p in parameters for c in curves_of(animation, p)]
    )
    panels = sorted(
        {c.panel for c in curves},
        key=lambda k: PANEL_ORDER.index(k) if k in PANEL_ORDER else len(PANEL_ORDER),
    )
    width, height = figure_size(len(panels), size)
    figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    n_frames = int(np.count_nonzero((animation.times >= lo) & (animation.times <= hi)))
    for ax, panel in zip(axes, panels):
        _draw_panel(ax, panel, [c for c in curves if c.panel == panel], n_frames)
        _mark_intra(ax, animation, lo, hi)
        ax.set_xlim(lo, hi)
    axes[-1].set_xlabel("time (s)", fontsize=9)
    figure.suptitle(", ".join(filter(None, (_title(animation, lo, hi), note))), fontsize=11)
    intra = 0 if animation.is_intra is None else int(animation.is_intra.sum())
    names = tuple(PANEL_LABELS.get(k, str(k)).split("\n")[0] for k in panels)
    return figure, PlotSummary(len(parameters), len(curves), names, lo, hi, width, height, intra)


def plot_animation(
    animation: Animation,
    parameters: Sequence[Parameter],
    out: str | os.PathLike[str],
    *,
    start: float | None = None,
    end: float | None = None,
    size: tuple[int, int] | None = None,
    note: str = "",
) -> PlotSummary:
    """Draw the curves of `parameters` to the PNG `out` (written atomically); `note` ends the
    title."""
    image_format = image_format_of(out)
    figure, summary = draw_figure(animation, parameters, start=start, end=end, size=size, note=note)
    with atomic_output(out, "wb") as handle:
        figure.savefig(handle, format=image_format, dpi=DPI)
    return summary


IMAGE_FORMATS = ("png", "svg", "pdf")  # what matplotlib's Agg backend writes


def image_format_of(out: str | os.PathLike[str]) -> str:
    """The picture format the output's extension asks for (png, svg or pdf; none: png)."""
    suffix = Path(out).suffix.lower().lstrip(".")
    if not suffix:
        return "png"
    if suffix not in IMAGE_FORMATS:
        raise Mp4fbaError(
            f"a plot is written as {', '.join(IMAGE_FORMATS)} (by the extension), not .{suffix}",
            file=str(out),
        )
    return suffix


def plot_file(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    params: str | None = None,
    group: str | None = None,
    start: float | None = None,
    end: float | None = None,
    size: tuple[int, int] | None = None,
    bap_steps: str = "std",
    bap_units: str = "rad1e5",
) -> PlotSummary:
    """Read `path` (.fap, .bap or .fba) and plot the chosen parameters to `out` (PNG, SVG or
    PDF by its extension)."""
    image_format_of(out)
    check_outputs([out], [path])
    animation = load_animation(path, bap_steps=bap_steps, bap_units=bap_units)
    try:
        chosen = select_parameters(animation.track, params=params, group=group)
        note = ""
        if params is None and group is None:
            still = len(transmitted(animation.track)) - len(chosen)
            plural = "s" if still != 1 else ""
            note = f"{still} transmitted parameter{plural} always 0 not drawn" if still else ""
        summary = plot_animation(animation, chosen, out, start=start, end=end, size=size, note=note)
        return dataclasses.replace(summary, warnings=animation.warnings)
    except Mp4fbaError as error:
        raise error.located(file=str(path)) from None
