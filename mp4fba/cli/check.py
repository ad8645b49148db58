"""`mp4fba check FILE...`: syntax conformance of scenes, FBA streams and MP4 files."""

from __future__ import annotations

import argparse
import json

from mp4fba.cli._common import add_bap_steps_option, add_command, sniff_kind
from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import read_input_or_map

# the exit statuses are mp4fba.conformance's EXIT_* (a test says so)
DESCRIPTION = """\
Checks each file against the rules of its layer and prints every problem with its
place (XML line and column, byte and bit offset, box path) and the rule broken.
XMT-A scenes: our XML Schema, then semantic rules (DEF/USE, node data types, bounds,
FAP/BAP ids, ROUTE types). FBA streams: the syntax of ISO/IEC 14496-2 as decoded.
.ttsi files: the TTS_Sequence and every TTS_Sentence (ISO/IEC 14496-3).
MP4 files: box structure, sample tables, descriptors, and the FBA, BIFS, TTSI and OD
streams inside the tracks (track, sample, bit in the sample and in the file).

--json prints one JSON document instead: "files", one entry per input with its "kind",
"status" (clean, problems, unreadable), "problems" and a "summary"; each problem has its
"message", "place" (line, column, byte, bit, bit_in_byte, path, box_path, track_id,
sample, sample_bit: those that apply), "rule", "standard", "clause", "severity" and
"text" (the line printed without --json); then a "summary" of the run and "exit_status".

Exit status: 0 when every file conforms, 1 when any problem was found, 2 when an input
cannot be read or is of no kind checked (and for a wrong command line).

example:
  mp4fba check build/demo.mp4 examples/face_fdp.xmt --json > report.json"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba check`."""
    parser = add_command(
        subparsers, "check", "check scenes, FBA streams and MP4 files for conformance", DESCRIPTION
    )
    parser.add_argument("inputs", nargs="+", help="files to check (.xmt, .fba, .ttsi, .mp4)")
    parser.add_argument(
        "--json", action="store_true", help="print every problem and a summary per file as JSON"
    )
    add_bap_steps_option(parser, "FBA streams")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check every input; print problems (as text or JSON); exit 0, 1 or 2."""
    from mp4fba import conformance

    results = []
    for name in args.inputs:
        try:
            data = read_input_or_map(name)
        except Mp4fbaError as error:
            results.append(conformance.FileResult(name, None, unreadable=error.message))
            continue
        results.append(
            conformance.check_data(data, name, sniff_kind(data), bap_steps=args.bap_steps)
        )
    if args.json:
        print(json.dumps(conformance.report(results), indent=2))
        return conformance.exit_status(results)
    for result in results:
        if result.unreadable is not None:
            print(f"{result.file}: cannot be checked: {result.unreadable}")
            continue
        for problem in result.problems:
            warning = getattr(problem, "severity", "error") == "warning"
            print(f"warning: {problem}" if warning else problem)
        count = len(result.errors)
        warnings = len(result.problems) - count
        verdict = "OK" if not count else f"{count} problem(s)"
        if warnings:
            verdict += f", {warnings} warning(s)"
        print(f"{result.file}: {verdict}")
    return conformance.exit_status(results)
