"""`mp4fba info FILE`: what an FBA stream or an MP4 file holds."""

from __future__ import annotations

import argparse
import json

from mp4fba.cli._common import add_bap_steps_option, add_command
from mp4fba.inputs import read_input_or_map


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba info`."""
    parser = add_command(
        subparsers,
        "info",
        "describe an FBA stream or an MP4 file",
        "For an FBA elementary stream (.fba): frames, fps, duration, I/P frame counts, bytes and\n"
        "kbit/s overall and per parameter group, and the parameters that are active.\n"
        "For a .ttsi file: the TTS_Sequence and each TTS_Sentence with its time and text.\n"
        "For an MP4 file: the box tree, the tracks with their descriptors, a summary of each\n"
        "sample table and the kbit/s of each track.",
    )
    parser.add_argument("input", help="an .fba stream, a .ttsi file or an .mp4 file")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    add_bap_steps_option(parser, "decoding an .fba stream")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the report of one input file."""
    from mp4fba.systems.files import describe_file

    report, text = describe_file(
        read_input_or_map(args.input), args.input, bap_steps=args.bap_steps
    )
    print(json.dumps(report, indent=2) if args.json else text)
    return 0
