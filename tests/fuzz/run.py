"""Coverage-guided fuzzing of one reader with atheris (libFuzzer), e.g.

    python tests/fuzz/run.py fba -max_total_time=60
    python tests/fuzz/run.py --list
    nice -n 19 python tests/fuzz/run.py --long [TARGET ...]

The working corpus is build/fuzz/TARGET/: the committed seeds of tests/fuzz/corpus/TARGET/, the
real files of ../shared/ for that reader (when beside the repository, up to MAX_SEED_BYTES each)
and whatever the fuzzer adds. An input that escapes with anything but Mp4fbaError is a crash:
libFuzzer writes it to build/fuzz/TARGET-crash-*; keep it in tests/fuzz/regressions/TARGET/
once fixed. Needs `pip install 'mp4fba[fuzz]'`. Every further argument goes to libFuzzer
(defaults: -rss_limit_mb=1024 -timeout=10).

`--long` runs the given targets (all by default) one after another for LONG_RUNS executions
each (fewer for the slow variants of SHORT_RUNS), with a 5 s timeout and a 1 GB memory limit,
logs each to build/fuzz/TARGET.long.log and prints a table: executions, coverage, corpus, peak
memory and CPU time per target. Further libFuzzer flags are passed on to every run.
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("MP4FBA_SHARED", REPO.parent / "shared"))
BUILD = REPO / "build" / "fuzz"
MAX_SEED_BYTES = 64 * 1024
# real files of other projects (../shared/) that seed each target
SHARED_SEEDS = {
    "fba": ["refstreams/*.fba"],
    "fap": ["data/fap/*.fap"],
    "bap": ["data/bap/*.bap"],
    "bvh": ["data/bvh/*.bvh"],
    "xmt": ["spec/bifs/**/*.xmt"],
    "bifs_au": ["spec/bifs/**/*.bifs.au*.bin"],
    "mp4": ["**/*.mp4"],
}
LIBFUZZER_DEFAULTS = ["-rss_limit_mb=1024", "-timeout=10"]
# per target: a BIFS access unit or MP4 of 4 KB holds every command, node or box kind (the
# longer GPAC seeds are cut there); the compiled FBA decoder takes a few seconds of stream
# (the refstreams' first frames), the pure-Python one a few frames to keep its rate up; the
# others take their longest seed
TARGET_DEFAULTS = {
    "fba": ["-max_len=2048"],
    "fba_python": ["-max_len=768"],
    "mp4": ["-max_len=4096"],
    "mp4_streams": ["-max_len=4096"],
    "bifs_au": ["-max_len=4096"],
    # the seeds' OD access units and descriptor lists are under 64 bytes; without a limit the
    # inputs grew to 2.8 KB in the long run (and each run slowed with them)
    "od": ["-max_len=1024"],
}
# run but not instrumented: the bit reader's few lines are called for every field, and their
# instrumentation made the BIFS decoder 1.5 to 2.5 times slower; its one outcome that matters
# (reading past the end) is seen by the fuzzer through the callers' error paths
UNINSTRUMENTED = ["mp4fba.bits"]
LONG_RUNS = 1_000_000
# variants that run the same reader and the slow work after it (the decoders of every
# stream, the pure-Python coder, retargeting)
SHORT_RUNS = {"fba_python": 100_000, "mp4_streams": 100_000, "bvh_retarget": 50_000}
LONG_FLAGS = ["-rss_limit_mb=1024", "-timeout=5", "-max_total_time=14400", "-print_final_stats=1"]


def prepare_corpus(target: str) -> Path:
    """build/fuzz/TARGET/ holding the committed and the shared seeds."""
    from tests.fuzz.targets import SEEDS_OF, seed_files

    work = BUILD / target
    work.mkdir(parents=True, exist_ok=True)
    seeds = seed_files(target)
    if SHARED.is_dir():
        for pattern in SHARED_SEEDS.get(SEEDS_OF.get(target, target), []):
            seeds += sorted(SHARED.glob(pattern))
    for seed in seeds:
        if seed.is_file() and seed.stat().st_size <= MAX_SEED_BYTES:
            shutil.copyfile(seed, work / f"seed-{seed.name}")
    return work


def long_runs(targets: list[str], flags: list[str]) -> int:
    """Fuzz each target for its long run in turn; print the table; 1 if any run failed."""
    rows = []
    for target in targets:
        runs = SHORT_RUNS.get(target, LONG_RUNS)
        log = BUILD / f"{target}.long.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        print(f"== {target}: {runs} executions, log in {log.relative_to(REPO)}", flush=True)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        with log.open("w") as out:
            command = [sys.executable, __file__, target, f"-runs={runs}", *LONG_FLAGS, *flags]
            code = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT).returncode
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        rows.append(run_summary(target, runs, log.read_text(errors="replace"), code, cpu))
        print(rows[-1], flush=True)
    print("| target | executions | cov | ft | corpus | peak RSS MB | CPU s | result |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    print("\n".join(rows))
    return 0 if all(row.endswith("| clean |") for row in rows) else 1


def run_summary(target: str, runs: int, log: str, code: int, cpu: float) -> str:
    """One table row from a libFuzzer log: its last status line and final statistics."""
    status = re.findall(r"^#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+) corp: (\d+)/", log, re.M)
    executed = re.search(r"^stat::number_of_executed_units: *(\d+)", log, re.M)
    peak = re.search(r"^stat::peak_rss_mb: *(\d+)", log, re.M)
    _, cov, ft, corpus = status[-1] if status else ("0", "-", "-", "-")
    count = int(executed.group(1)) if executed else int(status[-1][0]) if status else 0
    if "libFuzzer: run interrupted" in log:  # Ctrl-C (libFuzzer exits 72): not a finding
        result = f"interrupted at {count} of {runs}"
    elif code != 0:
        found = re.findall(r"(?:crash|timeout|oom|leak)-[0-9a-f]+", log)
        result = f"FAILED ({found[-1] if found else f'exit {code}'})"
    elif count < runs:
        result = f"stopped at {count} of {runs}"
    else:
        result = "clean"
    rss = peak.group(1) if peak else "-"
    return f"| {target} | {count} | {cov} | {ft} | {corpus} | {rss} | {cpu:.0f} | {result} |"


def main(argv: list[str]) -> int:
    """Fuzz the target named in argv[1]; the rest goes to libFuzzer."""
    sys.path.insert(0, str(REPO))
    from tests.fuzz.targets import TARGETS, run_target, seed_files

    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__)
        return 2
    if argv[1] == "--list":
        print("\n".join(TARGETS))
        return 0
    if argv[1] == "--long":
        names = [a for a in argv[2:] if not a.startswith("-")] or list(TARGETS)
        unknown = [name for name in names if name not in TARGETS]
        if unknown:
            print(f"unknown fuzz target {unknown[0]!r}", file=sys.stderr)
            return 2
        return long_runs(names, [a for a in argv[2:] if a.startswith("-")])
    target = argv[1]
    if target not in TARGETS:
        print(
            f"unknown fuzz target {target!r}; the targets are {', '.join(TARGETS)}", file=sys.stderr
        )
        return 2
    try:
        import atheris
    except ImportError:
        print("fuzzing needs atheris: pip install 'mp4fba[fuzz]'", file=sys.stderr)
        return 2
    corpus = prepare_corpus(target)
    with atheris.instrument_imports(include=["mp4fba", "bifs"], exclude=UNINSTRUMENTED):
        # the readers import lazily: running the committed seeds imports (and so instruments)
        # every module they reach
        run_target(target, b"")
        for seed in seed_files(target):
            run_target(target, seed.read_bytes())

    def one_input(data: bytes) -> None:
        run_target(target, data)

    flags = [f for f in argv[2:] if f.startswith("-")]
    args = [
        argv[0],
        *LIBFUZZER_DEFAULTS,
        *TARGET_DEFAULTS.get(target, []),
        f"-artifact_prefix={BUILD}/{target}-",
        *flags,
        str(corpus),
    ]
    atheris.Setup(args, one_input)
    atheris.Fuzz()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
