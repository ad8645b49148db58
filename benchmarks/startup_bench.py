"""Whole-process timings of the command line: from start to exit, as a shell user waits.

Run: `.venv/bin/python benchmarks/startup_bench.py [--runs N]` from the repository root. Makes
its inputs in a temporary folder (a 100-frame face stream and the same in an MP4, a 3,000-frame
full-body stream of all 186 predefined BAPs), runs each command N times (default 5) as a fresh
process and prints the median wall-clock and CPU (user + system) seconds against the targets
of issue 13: `mp4fba --help` and `mp4fba COMMAND --help` under 0.15 s, `info` on a small .fba
(and .mp4) under 0.3 s, `decode` of the full-body stream faster than the C reference decoder
(0.71 s on the machine of issue 13; give --reference-s for another figure). The C decoder
(fbaref, shared/refstreams) writes its text listing of every frame, so the like-for-like line
is `decode --dec-txt OUT` (the listing, ~5 MB here); `--bap OUT` writes a file of the same size.
The floor lines are what any Python process (and one that imports numpy) costs on this
machine, for the ratios.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fba_bench import synthetic_body, synthetic_face

from mp4fba.api import mux
from mp4fba.fba import EncoderSettings, encode

REPO = Path(__file__).resolve().parents[1]
C_REFERENCE_DECODE_S = 0.71  # issue 13: the C reference decoder on the 3,000-frame body stream


@dataclass(frozen=True)
class Timing:
    """Medians over the runs of one command."""

    wall: float
    cpu: float


def run_once(argv: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one fresh process running argv, its output discarded."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        argv,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        cwd=REPO,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(argv: list[str], runs: int) -> Timing:
    """Median wall and CPU seconds of `runs` runs, after one run that warms the file cache."""
    run_once(argv)
    samples = [run_once(argv) for _ in range(runs)]
    return Timing(
        statistics.median(s[0] for s in samples), statistics.median(s[1] for s in samples)
    )


def make_inputs(folder: Path) -> tuple[Path, Path, Path]:
    """A small face stream, it in an MP4, and the 3,000-frame full-body stream, in `folder`."""
    small = folder / "face100.fba"
    small.write_bytes(encode(synthetic_face(100), EncoderSettings()))
    small_mp4 = folder / "face100.mp4"
    mux(small_mp4, fba=small)
    body = folder / "body3000.fba"
    body.write_bytes(encode(synthetic_body(3000), EncoderSettings()))
    return small, small_mp4, body


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=5, help="runs per command (default 5)")
    parser.add_argument(
        "--reference-s",
        type=float,
        default=C_REFERENCE_DECODE_S,
        help="the C reference decoder's whole-process seconds on the body "
        f"stream (default {C_REFERENCE_DECODE_S}, issue 13)",
    )
    args = parser.parse_args()
    py = sys.executable
    cli = [py, "-m", "mp4fba"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        small, small_mp4, body = make_inputs(folder)
        cases: list[tuple[str, list[str], float | None]] = [
            ("python -c pass (floor)", [py, "-c", "pass"], None),
            ("python -c 'import numpy' (floor)", [py, "-c", "import numpy"], None),
            ("mp4fba --help", [*cli, "--help"], 0.15),
            ("mp4fba decode --help", [*cli, "decode", "--help"], 0.15),
            ("mp4fba render --help", [*cli, "render", "--help"], 0.15),
            ("mp4fba info face100.fba", [*cli, "info", str(small)], 0.3),
            ("mp4fba info face100.mp4", [*cli, "info", str(small_mp4)], 0.3),
            ("mp4fba decode body3000.fba", [*cli, "decode", str(body)], args.reference_s),
            (
                "mp4fba decode body3000.fba --dec-txt OUT",
                [*cli, "decode", str(body), "--dec-txt", str(folder / "out.txt")],
                args.reference_s,
            ),
            (
                "mp4fba decode body3000.fba --bap OUT",
                [*cli, "decode", str(body), "--bap", str(folder / "out.bap")],
                args.reference_s,
            ),
        ]
        load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
        print(
            f"whole processes, medians of {args.runs} runs (wall = what the user waits; "
            f"CPU = user + system, steadier on a busy machine); load average {load} on "
            f"{os.cpu_count()} cores"
        )
        print(
            f"{'command':40} {'wall s':>7} {'CPU s':>7} {'target':>7} {'wall/target':>11} "
            f"{'CPU/target':>10}"
        )
        for label, argv, target in cases:
            t = measure(argv, args.runs)
            if target is None:
                print(f"{label:40} {t.wall:>7.3f} {t.cpu:>7.3f}")
            else:
                print(
                    f"{label:40} {t.wall:>7.3f} {t.cpu:>7.3f} {target:>7.2f} "
                    f"{t.wall / target:>11.2f} {t.cpu / target:>10.2f}"
                )
    print(
        f"decode target: the C reference decoder, {args.reference_s} s for the same stream "
        "with its text listing written (ratios below 1 are faster than it)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
