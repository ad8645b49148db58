"""Coverage-guided fuzzing of one reader with atheris (libFuzzer), e.g.

    python tests/fuzz/run.py fba -max_total_time=60
    python tests/fuzz/run.py --list

The working corpus is build/fuzz/TARGET/: the committed seeds of tests/fuzz/corpus/TARGET/, the
real files of ../shared/ for that reader (when beside the repository, up to MAX_SEED_BYTES each)
and whatever the fuzzer adds. An input that escapes with anything but Mp4fbaError is a crash:
libFuzzer writes it to build/fuzz/TARGET-crash-*; keep it in tests/fuzz/regressions/TARGET/
once fixed. Needs `pip install 'mp4fba[fuzz]'`. Every further argument goes to libFuzzer
(defaults: -rss_limit_mb=1024 -timeout=10).
"""

from __future__ import annotations

import os
import shutil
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
# per target: the pure-Python FBA decoder takes milliseconds per frame, so its inputs are kept
# short (a few frames) to keep the rate up; a BIFS access unit or MP4 of 4 KB holds every
# command, node or box kind (the longer GPAC seeds are cut there); the others take their
# longest seed
TARGET_DEFAULTS = {
    "fba": ["-max_len=768"],
    "mp4": ["-max_len=4096"],
    "bifs_au": ["-max_len=4096"],
}


def prepare_corpus(target: str) -> Path:
    """build/fuzz/TARGET/ holding the committed and the shared seeds."""
    work = BUILD / target
    work.mkdir(parents=True, exist_ok=True)
    seeds = sorted((REPO / "tests" / "fuzz" / "corpus" / target).glob("*"))
    if SHARED.is_dir():
        for pattern in SHARED_SEEDS.get(target, []):
            seeds += sorted(SHARED.glob(pattern))
    for seed in seeds:
        if seed.is_file() and seed.stat().st_size <= MAX_SEED_BYTES:
            shutil.copyfile(seed, work / f"seed-{seed.name}")
    return work


def main(argv: list[str]) -> int:
    """Fuzz the target named in argv[1]; the rest goes to libFuzzer."""
    sys.path.insert(0, str(REPO))
    if argv[1:2] == ["fba"]:
        # the FBA decoder's own target runs the pure-Python arithmetic decoder, so that its
        # branches are instrumented and guide the fuzzer; the other targets reach FBA payloads
        # only on their way (MP4 samples) and run the compiled coder, several times faster
        os.environ.setdefault("MP4FBA_PURE_PYTHON", "1")
    from tests.fuzz.targets import TARGETS, run_target

    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__)
        return 2
    if argv[1] == "--list":
        print("\n".join(TARGETS))
        return 0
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
    with atheris.instrument_imports(include=["mp4fba", "bifs"]):
        # the readers import lazily: running the committed seeds imports (and so instruments)
        # every module they reach
        run_target(target, b"")
        for seed in sorted((REPO / "tests" / "fuzz" / "corpus" / target).glob("*")):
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
