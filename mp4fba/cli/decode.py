"""`mp4fba decode`: an FBA elementary stream back to .fap/.bap files (and a .dec.txt listing)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from mp4fba.cli._common import add_bap_steps_option, add_command, report_stream

if TYPE_CHECKING:
    from mp4fba.fba.decoder import DecodedStream

DESCRIPTION = """\
Decode an MPEG-4 FBA elementary stream (predictive mode) into a .fap file (FAPs, version
2.1) and/or a .bap file (BAPs, version 3.2, 296-value masks). --dec-txt writes the listing
the reference decoder (fbaref) prints: frames, masks and values, with that decoder's
timestamps. Nothing is written unless the whole stream decodes.

The stream does not say which BAP step table its encoder used: give the same --bap-steps
(std, the default, or visage)."""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba decode`."""
    parser = add_command(
        subparsers, "decode", "decode an FBA stream to .fap/.bap files", DESCRIPTION
    )
    parser.add_argument("input", metavar="IN.fba", help="the stream")
    parser.add_argument("--fap", metavar="OUT.fap", help="write the FAPs here (- for stdout)")
    parser.add_argument("--bap", metavar="OUT.bap", help="write the BAPs here (- for stdout)")
    parser.add_argument(
        "--dec-txt", metavar="OUT", help="write the fbaref-style listing here (- for stdout)"
    )
    add_bap_steps_option(parser, "dequantising the BAPs")
    parser.epilog = "Without --fap, --bap or --dec-txt the stream is decoded (checked) only."
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Decode, write every output or none, print a summary."""
    from mp4fba.fba.files import decode_to_files

    decoded, written = decode_to_files(
        args.input, fap=args.fap, bap=args.bap, dec_txt=args.dec_txt, bap_steps=args.bap_steps
    )
    intra = sum(f.is_intra for f in decoded.frames)
    print(
        f"{args.input}: {len(decoded.frames)} frames at {decoded.fps:g} fps ({intra} I, "
        f"{len(decoded.frames) - intra} P)" + "".join(f"; wrote {p}" for p in written),
        file=report_stream(args.fap, args.bap, args.dec_txt),
    )
    if not written:
        print(nothing_written(decoded), file=sys.stderr)
    return 0


def nothing_written(decoded: DecodedStream) -> str:
    """What a decode without output options would have written."""
    options = []
    if decoded.face_rows is not None:
        options.append("--fap OUT.fap (the FAPs)")
    if decoded.body_rows is not None:
        options.append("--bap OUT.bap (the BAPs)")
    options.append("--dec-txt OUT.txt (the fbaref-style listing)")
    return "nothing written: give " + ", ".join(options)
