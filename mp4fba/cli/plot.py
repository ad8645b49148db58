"""`mp4fba plot IN -o OUT.png`: the curves of FAP/BAP values over time, as a picture."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from mp4fba.cli._common import add_bap_steps_option, add_command, print_warnings, report_stream
from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:
    from mp4fba.plot import PlotSummary

DESCRIPTION = """\
Draw the values of FAPs and BAPs over time into a PNG: x is seconds, y the value in the
parameter's unit (FAPU kinds and AU for FAPs; 1e-5 rad for BAP rotations, with degrees on the
right), one panel per unit and one line per parameter, labelled with its number and 14496-2 name.
Only transmitted values are drawn. For an FBA stream (.fba or in an MP4) the I frames are
dashed lines.

Inputs: .fap and .bap files, FBA elementary streams (.fba), and MP4 files: the first FBA
track (visual, objectTypeIndication 0x20) is decoded, its samples joined into the stream.
Which parameters (default, as --active: every transmitted one that is not 0 in every frame):
  --params 3,4,48      numbers, ranges (3-10) or names (open_jaw); with both FAPs and BAPs
                       in the input, prefix them: fap:3,bap:48
  --group 2            the transmitted members of FAP group 2 (or BAP group 2 for a body
                       input; fap:2 / bap:7 when the input has both)
With --rd the input (a .fap, .bap or .bvh source) is coded instead with both encoder
policies at quants 1, 2, 4, 8, 16 and 31, and the picture is a rate-distortion plot: kbit/s
against the largest error after the fill rules (steps at quant 1), one curve per policy, with
the columns of Table 3 of the paper (30 frames/s) drawn at half a step of each quantiser.
Needs matplotlib: pip install 'mp4fba[plot]'."""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba plot`."""
    parser = add_command(
        subparsers, "plot", "draw FAP/BAP curves over time into a PNG", DESCRIPTION
    )
    parser.add_argument("input", help="a .fap or .bap file, an .fba stream or an MP4 file")
    parser.add_argument(
        "-o", "--output", required=True, help="the PNG to write (- for standard output)"
    )
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--params", help="parameters to draw: 3,4,48 or 3-10 or open_jaw")
    choice.add_argument("--group", help="draw the transmitted parameters of this group")
    choice.add_argument(
        "--active",
        action="store_true",
        help="draw every transmitted parameter that moves (the default)",
    )
    parser.add_argument(
        "--from",
        dest="start",
        type=float,
        metavar="S",
        help="first second to show (default: the first frame)",
    )
    parser.add_argument(
        "--to",
        dest="end",
        type=float,
        metavar="S",
        help="last second to show (default: the last frame)",
    )
    parser.add_argument(
        "--size",
        metavar="WxH",
        help="image size in pixels, e.g. 1600x900 (default: 1400 wide, 340 per panel)",
    )
    add_bap_steps_option(parser, "decoding an FBA stream")
    parser.add_argument(
        "--bap-units",
        choices=("rad1e5", "vreng_deg"),
        default="rad1e5",
        help="unit of a .bap file's values (default: rad1e5, as written)",
    )
    parser.add_argument(
        "--rd",
        action="store_true",
        help="a rate-distortion plot of both encoder policies instead of curves",
    )
    parser.set_defaults(func=run)


def parse_size(text: str | None) -> tuple[int, int] | None:
    """(width, height) from "1600x900"; None when not given."""
    if text is None:
        return None
    width, sep, height = text.lower().partition("x")
    if not (sep and width.strip().isdigit() and height.strip().isdigit()):
        raise Mp4fbaError(f"--size {text!r} is not WIDTHxHEIGHT in pixels, e.g. 1600x900")
    return int(width), int(height)


def describe(summary: PlotSummary, output: str | Path) -> str:
    """One line saying what a plot shows."""
    panels = ", ".join(summary.panels)
    return (
        f"{output}: {summary.parameters} parameter{'s' if summary.parameters != 1 else ''} "
        f"({summary.curves} distinct curve{'s' if summary.curves != 1 else ''}) "
        f"from {summary.start:.2f} s to {summary.end:.2f} s in {len(summary.panels)} "
        f"panel{'s' if len(summary.panels) != 1 else ''} ({panels}), "
        f"{summary.width}x{summary.height} px"
    )


def run_rd(args: argparse.Namespace) -> int:
    """Code the input with both policies and draw the rate-distortion plot."""
    from mp4fba.compare import load
    from mp4fba.rdplot import draw_rd, rd_curves

    track, stream = load(args.input, bap_steps_table=args.bap_steps, bap_units=args.bap_units)
    if stream is not None:
        raise Mp4fbaError(
            "--rd codes a source animation: give the .fap, .bap or .bvh file, not a coded stream",
            file=args.input,
        )
    curves = rd_curves(track, bap_steps=args.bap_steps)
    draw_rd(
        curves,
        args.output,
        title=f"{Path(args.input).name}: rate-distortion",
        size=parse_size(args.size) or (1000, 700),
    )
    for policy, points in curves.items():
        figures = ", ".join(
            f"q{p.quant} {p.kbit_s:.3f} kbit/s err {p.max_error:.3g}" for p in points
        )
        print(f"{policy}: {figures}")
    print(f"wrote {args.output}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Plot one input file."""
    if args.rd:
        return run_rd(args)
    from mp4fba.plot import plot_file

    summary = plot_file(
        args.input,
        args.output,
        params=args.params,
        group=args.group,
        start=args.start,
        end=args.end,
        size=parse_size(args.size),
        bap_steps=args.bap_steps,
        bap_units=args.bap_units,
    )
    print_warnings(summary.warnings)
    print(describe(summary, args.output), file=report_stream(args.output))
    return 0


def demo_step(examples: Path, out: Path) -> list[str]:
    """Plot the bundled face animation (and the body wave, if present) to PNGs in `out`."""
    from mp4fba.plot import plot_file

    lines = []
    for source, target in (
        ("xface_joy.fap", "xface_joy_curves.png"),
        ("wave.bap", "wave_curves.png"),
    ):
        if (examples / source).exists() or source == "xface_joy.fap":
            summary = plot_file(examples / source, out / target)
            lines.append(describe(summary, out / target))
    return lines
