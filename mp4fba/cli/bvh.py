"""`mp4fba bvh`: BVH motion capture to a .bap file (BAPs on the H-Anim skeleton)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mp4fba.mocap.retarget import Retargeted

from mp4fba.cli._common import add_command, report_stream
from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import check_outputs, write_outputs

RIG_NAMES = ("cmu", "mixamo", "mocapbank")  # = mocap.rigs.RIG_NAMES (a test says so)

DESCRIPTION = """\
Turn BVH motion capture into BAPs: each BVH joint's rotation, relative to the rig's rest
pose, becomes the rotations of the H-Anim joints it drives, split into their BAP degrees of
freedom (flexion, abduction, twisting; tilt, torsion, roll for the spine) in 1e-5 rad. A BVH
spine joint that spans several vertebrae spreads its rotation over them. The figure is scaled
to the H-Anim height and stood on the floor; HumanoidRoot moves in millimetres.

Rigs: cmu (the cgspeed, Daz-friendly and ASF bone namings of the CMU conversions), mixamo
and mocapbank are built in; auto (the default) picks the one that knows most of the file's
joints. A hand is aligned by its palm (knuckle line or thumb), so fingers curl about their
flexion axis; each angle is the equivalent nearest the frame before, within what a stream
codes. For any other rig give a map file (--map rig.tsv): one line per
BVH joint, `<bvh joint><TAB><H-Anim joints it drives, parent first>`, or `-` for a joint
that drives none. Joints the map does not know are listed; their rotation is folded into
their children.

With the standard BAP step table an I frame codes shoulder flexion/abduction and elbow
flexion only up to about +-68 degrees (1860 x step 64); real capture goes past that. This
command says which BAPs go beyond it; if `mp4fba encode` then refuses the track, encode with
`--bap-steps visage` (about +-181 degrees)."""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba bvh`."""

    parser = add_command(subparsers, "bvh", "turn BVH motion capture into a .bap file", DESCRIPTION)
    parser.add_argument("input", metavar="IN.bvh", help="the BVH file")
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT.bap",
        help="the .bap file to write (- for standard output)",
    )
    parser.add_argument(
        "--rig",
        choices=("auto", *RIG_NAMES),
        default="auto",
        help="the BVH's rig (default auto: detect it from the joint names)",
    )
    parser.add_argument(
        "--map", metavar="F", default=None, help="a rig map file (TSV) for any other rig"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        metavar="F",
        help="resample to this frame rate (default: the BVH's own)",
    )
    parser.add_argument(
        "--scale",
        default="height",
        metavar="M",
        help="metres per BVH unit, or 'height' (default) to scale to the H-Anim figure",
    )
    parser.add_argument(
        "--no-spread",
        action="store_true",
        help="give a spine joint's rotation to its first vertebra only, instead of "
        "spreading it over all the vertebrae it spans",
    )
    parser.set_defaults(func=run)


def _scale(text: str) -> str | float:
    import numpy as np

    if text == "height":
        return text
    try:
        value = float(text)
    except ValueError:
        raise Mp4fbaError(f"--scale takes 'height' or metres per BVH unit, not {text!r}") from None
    if not (value > 0 and np.isfinite(value)):
        raise Mp4fbaError(f"--scale must be a positive number, not {text}")
    return value


def report_lines(result: Retargeted, output: str | Path) -> list[str]:
    """What the conversion did, as lines for the terminal."""
    from mp4fba.mocap.tracks import std_table_overflows

    track = result.track
    per_frame = int(track.body.mask[0].sum()) if track.body is not None and track.n_frames else 0
    lines = [
        f"{output}: {track.n_frames} frames at {track.fps:g} fps, rig {result.rig}, "
        f"{per_frame} BAPs per frame"
    ]
    if result.unmapped:
        lines.append(
            "unmapped BVH joints (folded into their children): " + ", ".join(result.unmapped)
        )
    if result.ignored:
        lines.append("BVH joints that drive no H-Anim joint: " + ", ".join(result.ignored))
    if result.absent:
        lines.append(
            "rig map joints not in the BVH (check their spelling; names are compared "
            "without case and namespace): " + ", ".join(result.absent)
        )
    overflows = std_table_overflows(track)
    if overflows:
        lines.append(
            "beyond what an I frame codes with the standard BAP step table (if encoding fails, "
            f"use --bap-steps visage): {'; '.join(overflows)}"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    """Convert, write the .bap atomically, print what was done."""
    from mp4fba.formats.bapfile import format_bap
    from mp4fba.mocap.tracks import convert_bvh

    check_outputs([args.output], [args.input, args.map])
    result = convert_bvh(
        args.input,
        rig=args.rig,
        map_file=args.map,
        fps=args.fps,
        scale=_scale(args.scale),
        spread=not args.no_spread,
    )
    write_outputs([(args.output, format_bap(result.track))], inputs=[args.input, args.map])
    report = report_stream(args.output)
    for line in report_lines(result, args.output):
        print(line, file=report)
    return 0


def demo_step(examples: Path, out: Path) -> list[str]:
    """Convert every examples/*.bvh to a .bap file; report lines per file."""
    from mp4fba.formats.bapfile import write_bap
    from mp4fba.mocap.tracks import convert_bvh

    lines: list[str] = []
    for path in sorted(examples.glob("*.bvh")):
        result = convert_bvh(path)
        target = out / (path.stem + ".bap")
        write_bap(result.track, target)
        lines.extend(report_lines(result, target))
    if not lines:
        lines.append(f"no .bvh file in {examples}")
    return lines
