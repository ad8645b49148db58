"""The key weights of BodyDefTables that the web player's node test checks its port against
(mp4fba/web/test/fixtures/key_weights.json), computed by the compositor's ``key_weights``.

Run ``python -m tests.web_key_weights`` from the repository to write the fixture again;
``tests/test_web_body_tables.py`` fails when the committed one is not what this gives.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mp4fba.compositor.body import key_weights
from mp4fba.compositor.model import BodyDefTable

FIXTURE = (
    Path(__file__).resolve().parents[1]
    / "mp4fba"
    / "web"
    / "test"
    / "fixtures"
    / "key_weights.json"
)
NUM_BAPS = 296


def _table(bap_ids: list[int], keys: np.ndarray) -> BodyDefTable:
    return BodyDefTable(
        mesh="segment",
        bap_ids=np.array(bap_ids),
        vertex_ids=np.array([0]),
        combinations=keys,
        displacements=np.zeros((len(keys), 1, 3)),
    )


def _tables() -> list[tuple[str, list[int], np.ndarray, list[dict[int, float]]]]:
    """(what, BAP ids, keys, frames as {BAP: value}) of every case."""
    rng = np.random.default_rng(18)
    cases = [
        (
            "examples/body_def_tables.xmt: the breath",
            [188],
            np.array([[0.0], [1000.0]]),
            [{188: v} for v in (-500, 0, 1, 250, 999, 1000, 4000)],
        ),
        (
            "examples/body_def_tables.xmt: the elbow's bulge",
            [38],
            np.array([[0.0], [80000.0], [160000.0]]),
            [{38: v} for v in (-1, 0, 40000, 79999, 80000, 80001, 120000, 160000, 300000)],
        ),
        (
            "a key repeated: a piece of length 0",
            [5],
            np.array([[0.0], [0.0], [10.0]]),
            [{5: v} for v in (-3, 0, 5, 12)],
        ),
        (
            "a polyline back and forth: equally near pieces, the first wins",
            [7],
            np.array([[0.0], [100.0], [0.0]]),
            [{7: v} for v in (50, 100, 150)],
        ),
    ]
    for k in range(8):
        count = int(rng.integers(1, 4))
        bap_ids = sorted(int(b) for b in rng.choice(NUM_BAPS, count, replace=False) + 1)
        keys = np.round(rng.normal(0, 1000, (int(rng.integers(2, 6)), count)))
        frames = [{b: float(np.round(rng.normal(0, 1200))) for b in bap_ids} for _ in range(6)]
        cases.append((f"random table {k}: {count} BAPs, {len(keys)} keys", bap_ids, keys, frames))
    return cases


def fixture() -> dict[str, Any]:
    """Every case with the weights key_weights gives for each of its frames."""
    out = []
    for what, bap_ids, keys, frames in _tables():
        table = _table(bap_ids, keys)
        rows = []
        for frame in frames:
            values = np.zeros(NUM_BAPS)
            for number, value in frame.items():
                values[number - 1] = value
            rows.append(
                {
                    "frame": {str(n): v for n, v in frame.items()},
                    "weights": [float(w) for w in key_weights(table, values)],
                }
            )
        out.append({"what": what, "baps": bap_ids, "keys": keys.tolist(), "frames": rows})
    return {
        "made by": "python -m tests.web_key_weights (compositor/body.py key_weights)",
        "cases": out,
    }


def text() -> str:
    return json.dumps(fixture(), indent=1) + "\n"


if __name__ == "__main__":
    FIXTURE.write_text(text())
