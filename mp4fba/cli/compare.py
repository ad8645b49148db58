"""`mp4fba compare REF OUT`: how far a coded animation is from its source."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from mp4fba.cli._common import add_bap_steps_option, add_command

if TYPE_CHECKING:
    from mp4fba.compare import Comparison

DESCRIPTION = """\
Compare a coded animation with its source, parameter by parameter, after the decoder's fill
rules (a FAP not sent takes its left/right or inner/outer lip partner's value, else keeps its
last value; a BAP keeps its last value; see docs/decisions.md).

REF is a .fap or .bap file, a .bvh capture (retargeted as mp4fba bvh does), or an FBA stream;
OUT is an FBA stream (.fba) or an MP4 file (its first FBA track is decoded). Both must have
the same number of frames. For every parameter either shows, the table gives the largest and
the RMS difference in the parameter's units and in steps at quant 1 (QP for FAPs, BQP for
BAPs), and the frame where the difference is largest; then the worst parameter and frame and
OUT's bit rate (the whole stream, start and end codes included, over frames / fps).

example:
  mp4fba encode joy.fap -o joy.fba --fap-quant 16 && mp4fba compare joy.fap joy.fba"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba compare`."""
    parser = add_command(
        subparsers, "compare", "errors of a coded animation against its source", DESCRIPTION
    )
    parser.add_argument("reference", metavar="REF", help=".fap/.bap/.bvh file or FBA stream")
    parser.add_argument("output", metavar="OUT", help="FBA stream or MP4 file")
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON")
    parser.add_argument(
        "--fit",
        metavar="SCENE.xmt",
        default=None,
        help="an XMT-A scene whose FIT node OUT's decoder is given (as written "
        "by mp4fba encode --fit)",
    )
    add_bap_steps_option(parser, "decoding BAPs and their steps")
    parser.add_argument(
        "--bap-units",
        choices=("rad1e5", "vreng_deg"),
        default="rad1e5",
        help="unit of a .bap file's values (default: rad1e5, as written)",
    )
    parser.set_defaults(func=run)


def table(result: Comparison) -> str:
    """The comparison as a text table."""
    lines = [f"{'parameter':32} {'max':>9} {'rms':>9} {'max st':>8} {'rms st':>8} {'frame':>6}"]
    for p in result.parameters:
        label = f"{p.kind} {p.number} {p.name}"
        lines.append(
            f"{label[:32]:32} {p.max_units:>9.4g} {p.rms_units:>9.4g} "
            f"{p.max_steps:>8.4g} {p.rms_steps:>8.4g} {p.worst_frame:>6}"
        )
    rate = f"{result.kbit_s:.3f} kbit/s ({result.stream_bytes} bytes)" if result.kbit_s else "-"
    lines.append(
        f"{result.frames} frames at {result.fps:g} fps; max error {result.max_steps:.4g} "
        f"steps at quant 1 ({result.worst or 'none'}), RMS {result.rms_steps:.4g} steps; "
        f"OUT {rate}"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Compare and print."""
    from mp4fba.compare import compare

    result = compare(
        args.reference,
        args.output,
        bap_steps_table=args.bap_steps,
        bap_units=args.bap_units,
        fit_path=args.fit,
    )
    print(json.dumps(result.as_json(), indent=2) if args.json else table(result))
    return 0
