"""The long-run table of `tests/fuzz/run.py --long` and the seeds every target starts from."""

from __future__ import annotations

import pytest

from tests.fuzz.run import SHORT_RUNS, TARGET_DEFAULTS, run_summary
from tests.fuzz.targets import TARGETS, seed_files

CLEAN_LOG = """\
INFO: seed corpus: files: 40 min: 6b max: 29b total: 808b rss: 49Mb
#65536\tpulse  cov: 136 ft: 185 corp: 36/814b lim: 589 exec/s: 2427 rss: 49Mb
#1000000\tDONE   cov: 139 ft: 199 corp: 40/919b lim: 4096 exec/s: 3623 rss: 49Mb
Done 1000000 runs in 276 second(s)
stat::number_of_executed_units: 1000000
stat::average_exec_per_sec:     3623
stat::peak_rss_mb:              49
"""

CRASH_LOG = """\
#20000\tNEW    cov: 400 ft: 900 corp: 50/2Kb lim: 4096 exec/s: 500 rss: 60Mb L: 9/90 MS: 1 ChangeBit-
 === Uncaught Python exception: ===
IndexError: index out of range
==123== ERROR: libFuzzer: deadly signal
artifact_prefix='build/fuzz/mp4-'; Test unit written to build/fuzz/mp4-crash-0a1b2c3d4e
stat::number_of_executed_units: 20017
stat::peak_rss_mb:              61
"""


def test_a_clean_run_gives_its_executions_coverage_corpus_and_memory() -> None:
    row = run_summary("ttsi", 1_000_000, CLEAN_LOG, 0, 146.4)
    assert row == "| ttsi | 1000000 | 139 | 199 | 40 | 49 | 146 | clean |"


def test_a_crash_names_the_input_libfuzzer_kept() -> None:
    row = run_summary("mp4", 1_000_000, CRASH_LOG, 1, 40.0)
    assert row.startswith("| mp4 | 20017 | 400 | 900 | 50 | 61 | 40 |")
    assert row.endswith("| FAILED (crash-0a1b2c3d4e) |")


def test_a_run_stopped_by_its_time_limit_says_how_far_it_got() -> None:
    log = CLEAN_LOG.replace("1000000", "420000")
    row = run_summary("xmt", 1_000_000, log, 0, 3600.0)
    assert row.endswith("| stopped at 420000 of 1000000 |")


def test_every_target_has_seeds_and_its_flags_name_targets() -> None:
    assert all(seed_files(target) for target in TARGETS)
    assert set(SHORT_RUNS) | set(TARGET_DEFAULTS) <= set(TARGETS)


def test_an_interrupted_run_is_no_finding() -> None:
    log = CLEAN_LOG.replace("Done 1000000 runs", "==9== libFuzzer: run interrupted; exiting")
    row = run_summary("od", 1_000_000, log.replace("1000000", "640000"), 72, 500.0)
    assert row.endswith("| interrupted at 640000 of 1000000 |")


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_every_seed_is_read_cleanly_or_refused_with_a_place(target: str) -> None:
    from mp4fba.errors import Mp4fbaError

    for seed in seed_files(target):
        try:
            TARGETS[target](seed.read_bytes())
        except Mp4fbaError as error:  # an OD command list is no descriptor list, and so on
            assert error.where, f"{target}/{seed.name}: {error.message!r} has no place"
