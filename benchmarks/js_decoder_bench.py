"""Speed of the JavaScript FBA decoder (mp4fba/web/fba/) in node, beside ours in Python.

    .venv/bin/python benchmarks/js_decoder_bench.py

The streams are the ones benchmarks/fba_bench.py times: a 3,000-frame talking face (66 FAPs,
viseme and expression) and a 3,000-frame full body (186 BAPs), coded by our encoder at quant 1.
Target for the face: at least 20,000 frames/s in node.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fba_bench import synthetic_body, synthetic_face

from mp4fba.fba import EncoderSettings, decode, encode

BENCH = Path(__file__).resolve().parents[1] / "mp4fba" / "web" / "fba" / "bench.js"
TARGET_FACE = 20_000


def python_frames_per_second(data: bytes, frames: int) -> float:
    """Best of three decodes with our (compiled) Python decoder."""
    decode(data)
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        decode(data)
        best = max(best, frames / (time.perf_counter() - start))
    return best


def main() -> int:
    node = shutil.which("node")
    if node is None:
        print("node is not installed", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        streams = {}
        for name, track in (("face", synthetic_face(3000)), ("full body", synthetic_body(3000))):
            path = Path(tmp) / f"{name.replace(' ', '_')}.fba"
            path.write_bytes(encode(track, EncoderSettings()))
            streams[name] = path
        run = subprocess.run(
            [node, str(BENCH), *map(str, streams.values())],
            check=True,
            capture_output=True,
            text=True,
        )
        figures = json.loads(run.stdout)
        print("| stream | frames | node frames/s | Python frames/s | target |")
        print("|---|---|---|---|---|")
        for name, path in streams.items():
            js = figures[str(path)]
            py = python_frames_per_second(path.read_bytes(), js["frames"])
            target = f"{TARGET_FACE:,}" if name == "face" else "-"
            print(
                f"| {name} | {js['frames']} | {js['frames_per_second']:,} | {py:,.0f} | {target} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
