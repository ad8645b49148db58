"""Valid files, damaged in many small ways: each reader either reads the result or refuses it
with the project's error, and that error says where (file, line, byte, bit or box).

Unlike random bytes, which stop at the first check, a mutated valid file reaches every later
check of a reader. The mutations are deterministic (a seeded generator), so a failure repeats.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from mp4fba.errors import Mp4fbaError
from tests.fuzz.targets import TARGETS, seed_files

MUTATIONS_PER_SEED = 40


def mutations(data: bytes, rng: random.Random) -> list[bytes]:
    """Bit flips, byte changes, cuts, insertions, duplicated and deleted runs of `data`."""
    found = []
    for _ in range(MUTATIONS_PER_SEED):
        damaged = bytearray(data)
        kind = rng.randrange(6)
        at = rng.randrange(len(damaged)) if damaged else 0
        if kind == 0 and damaged:
            damaged[at] ^= 1 << rng.randrange(8)
        elif kind == 1 and damaged:
            damaged[at] = rng.choice((0x00, 0xFF, 0x7F, 0x80, ord("1"), ord(" "), ord("\n")))
        elif kind == 2:
            del damaged[at:]
        elif kind == 3:
            damaged[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
        elif kind == 4:
            run = damaged[at : at + rng.randrange(1, 64)]
            damaged[at:at] = run
        else:
            del damaged[at : at + rng.randrange(1, 64)]
        found.append(bytes(damaged))
    return found


def _seeds() -> list[tuple[str, Path]]:
    return [(target, path) for target in TARGETS for path in seed_files(target)]


@pytest.mark.parametrize("target, seed", _seeds(), ids=lambda v: getattr(v, "name", v))
def test_a_damaged_valid_file_is_read_or_refused_with_a_place(target: str, seed: Path) -> None:
    rng = random.Random(f"{target}/{seed.name}")
    reader = TARGETS[target]
    refused = 0
    for data in mutations(seed.read_bytes(), rng):
        try:
            reader(data)
        except Mp4fbaError as error:
            refused += 1
            assert error.where, f"{target}: {error.message!r} has no place"
    assert refused, "no mutation was refused: the mutations do not reach the reader's checks"
