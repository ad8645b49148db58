"""Small helpers shared by the subcommand modules."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TextIO

# input reading moved to the library (mp4fba.inputs); these names stay for code written
# against the old place while branches merge
from mp4fba.inputs import MAX_INPUT_BYTES, print_warnings, read_input, sniff_kind
from mp4fba.outputs import is_stdout

__all__ = [
    "BAP_STEP_CHOICES",
    "MAX_INPUT_BYTES",
    "add_bap_steps_option",
    "add_command",
    "print_warnings",
    "read_input",
    "sniff_kind",
]

# = mp4fba.params.BAP_STEP_TABLES (a test says so), not imported to keep `mp4fba --help` quick
BAP_STEP_CHOICES = ("std", "visage")


def add_command(
    subparsers: argparse._SubParsersAction,  # type: ignore[type-arg]
    name: str,
    summary: str,
    description: str,
) -> argparse.ArgumentParser:
    """Add a subcommand whose --help shows `description` as written."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name,
        help=summary,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return parser


def add_bap_steps_option(parser: argparse.ArgumentParser, purpose: str) -> None:
    """Add --bap-steps: the BAP step table used for `purpose` (a stream does not say which)."""
    parser.add_argument(
        "--bap-steps",
        choices=BAP_STEP_CHOICES,
        default="std",
        help=f"BAP step table for {purpose} (default: std)",
    )


def add_policy_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    """Add --policy: the FBA encoder's policy, efficient (the default) or reference."""
    parser.add_argument(
        "--policy", choices=("efficient", "reference"), default="efficient", help=help_text
    )


def progress_bar(
    unit: str,
    desc: str,
    *,
    quiet: bool = False,
) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A progress bar on stderr (only on a terminal): `update(done, total)` and `close()`."""
    from tqdm import tqdm

    bar = tqdm(
        total=0,
        unit=unit,
        desc=desc,
        disable=quiet or not sys.stderr.isatty(),
        leave=False,
        file=sys.stderr,
    )

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    return update, bar.close


def report_stream(*outputs: str | None) -> TextIO:
    """Where a command prints what it did: stderr when one of its outputs is `-` (standard
    output carries that output), else stdout."""
    return sys.stderr if any(o is not None and is_stdout(o) for o in outputs) else sys.stdout
