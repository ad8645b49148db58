"""FBA codec benchmark: bit rates, errors in steps, encode/decode frames per second.

Run: `.venv/bin/python benchmarks/fba_bench.py [--quick]` from the repository root (needs
../shared/data for the real files). Prints, per real file and quantiser, kbit/s (also
normalised to 30 fps), max/mean error in quantiser steps and encode/decode frames/s; then a
table shaped like Table 3 of the paper (seed); then the synthetic full-body (186 BAPs) and
face speed runs against the targets (decode >= 1,000 body / 10,000 face frames/s).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.layout import bap_step_array, fap_step_array
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
QUANTS = (1, 2, 4, 8, 16, 31)
PREDEFINED_BAPS = 186
T = TypeVar("T")


def timed(function: Callable[[], T], min_seconds: float) -> tuple[float, T]:
    """Best CPU time (process_time: fair on a shared machine) of one call, repeated until
    min_seconds have passed."""
    result = function()  # warm-up: loads the compiled kernels
    best = float("inf")
    spent = 0.0
    while spent < min_seconds or best == float("inf"):
        start = time.process_time()
        result = function()
        elapsed = time.process_time() - start
        best = min(best, elapsed)
        spent += elapsed
    return best, result


def errors_in_steps(track: Track, decoded: Track, settings: EncoderSettings) -> tuple[float, float]:
    errs: list[np.ndarray] = []
    if track.face is not None and decoded.face is not None:
        m = track.face.mask.copy()
        m[:, :2] = False
        steps = np.broadcast_to(fap_step_array(settings.fap_quant), m.shape)
        errs.append(np.abs(track.face.values - decoded.face.values)[m] / steps[m])
    if track.body is not None and decoded.body is not None:
        m = track.body.mask
        steps = np.broadcast_to(bap_step_array(settings.bap_quant, settings.bap_steps), m.shape)
        errs.append(np.abs(track.body.values - decoded.body.values)[m] / steps[m])
    values = np.concatenate(errs) if errs else np.zeros(1)
    return (float(values.max()), float(values.mean())) if len(values) else (0.0, 0.0)


def measure(track: Track, settings: EncoderSettings, min_seconds: float) -> dict[str, float]:
    t_enc, data = timed(lambda: encode(track, settings), min_seconds)
    t_dec, decoded = timed(lambda: decode(data, bap_steps=settings.bap_steps), min_seconds)
    max_err, mean_err = errors_in_steps(track, decoded.track, settings)
    n = track.n_frames
    return {
        "bytes": len(data),
        "kbit_s": len(data) * 8 / (n / track.fps) / 1000,
        "kbit_s_30": len(data) * 8 / n * 30 / 1000,
        "max_err": max_err,
        "mean_err": mean_err,
        "enc_fps": n / t_enc,
        "dec_fps": n / t_dec,
        "intra": sum(f.is_intra for f in decoded.frames),
    }


def all_predefined(track: Track) -> Track:
    """The body track with every predefined BAP sent (unsent ones as 0), as Table 3 cols 3-4."""
    assert track.body is not None
    mask = track.body.mask.copy()
    mask[:, :PREDEFINED_BAPS] = True
    values = np.where(track.body.mask, track.body.values, 0)
    return Track(track.fps, body=BodyTrack(mask, values), name=track.name)


def synthetic_body(n: int, seed: int = 1) -> Track:
    """Smooth full-body motion: all 186 predefined BAPs, sums of slow sinusoids plus noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / 30.0
    amp = rng.uniform(2000, 40000, PREDEFINED_BAPS)
    freq = rng.uniform(0.1, 1.5, PREDEFINED_BAPS)
    phase = rng.uniform(0, 2 * np.pi, PREDEFINED_BAPS)
    values = np.zeros((n, 296), np.int64)
    values[:, :PREDEFINED_BAPS] = np.rint(
        amp * np.sin(2 * np.pi * freq * t + phase) + rng.normal(0, 30, (n, PREDEFINED_BAPS))
    )
    values[:, 180:183] //= 20  # translations stay small
    mask = np.zeros((n, 296), bool)
    mask[:, :PREDEFINED_BAPS] = True
    return Track(30.0, body=BodyTrack(mask, values))


def synthetic_face(n: int, seed: int = 2) -> Track:
    """Talking-head motion: all 66 low-level FAPs plus visemes, at 30 fps."""
    rng = np.random.default_rng(seed)
    face = FaceTrack.empty(n)
    face.mask[:, :] = True
    t = np.arange(n)[:, None] / 30.0
    amp = rng.uniform(20, 300, 66)
    face.values[:, 2:] = np.rint(
        amp * np.sin(2 * np.pi * rng.uniform(0.2, 3, 66) * t) + rng.normal(0, 3, (n, 66))
    )
    face.viseme[:, 0] = rng.integers(0, 15, n)
    face.viseme[:, 1] = rng.integers(0, 15, n)
    face.viseme[:, 2] = rng.integers(0, 64, n)
    face.expression[:, 0] = 1
    face.expression[:, 1] = 40
    return Track(30.0, face=face)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    min_seconds = 0.05 if args.quick else 0.3
    results: dict[tuple[str, int], dict[str, float]] = {}
    print(
        f"{'file':32} {'q':>2} {'bytes':>7} {'I':>3} {'kbit/s':>8} {'@30fps':>8} {'maxerr':>6} "
        f"{'meanerr':>7} {'enc f/s':>8} {'dec f/s':>8}"
    )
    files = sorted((SHARED / "fap").glob("*.fap")) + sorted((SHARED / "bap").glob("*.bap"))
    if not files:
        print(f"no shared data in {SHARED}: only the synthetic runs follow")
    for path in files:
        is_fap = path.suffix == ".fap"
        track = read_fap(path) if is_fap else read_bap(path)
        for q in QUANTS:
            s = EncoderSettings(fap_quant=q, bap_quant=q)
            r = measure(track, s, min_seconds)
            results[(path.stem, q)] = r
            print(
                f"{path.name:32} {q:>2} {r['bytes']:>7} {r['intra']:>3} {r['kbit_s']:>8.3f} "
                f"{r['kbit_s_30']:>8.3f} {r['max_err']:>6.3f} {r['mean_err']:>7.3f} "
                f"{r['enc_fps']:>8.0f} {r['dec_fps']:>8.0f}"
            )
    if any(k[0] == "xface_joy" for k in results) and any(k[0] == "vreng_hi" for k in results):
        body = read_bap(SHARED / "bap" / "vreng_hi.bap")
        full = all_predefined(body)
        print("\nTable 3 shape: kbit/s normalised to 30 fps (std BAP steps; reference ranges)")
        print(
            "  face = xface_joy.fap (42 FAPs); body = vreng_hi.bap (20 BAPs sent; 'all' = all 186"
        )
        print("  predefined BAPs sent, unsent ones as 0); both = face + body")
        print(
            f"{'Quant':>5} | {'Face only':>9} | {'Body all, I only':>16} | "
            f"{'Body all, 1st I + P':>19} | {'Body, sent BAPs':>15} | {'Face and body':>13}"
        )
        for q in QUANTS:
            face_rate = results[("xface_joy", q)]["kbit_s_30"]
            all_i = measure(full, EncoderSettings(bap_quant=q, intra_period=1), 0.0)["kbit_s_30"]
            all_p = measure(full, EncoderSettings(bap_quant=q), 0.0)["kbit_s_30"]
            sent = results[("vreng_hi", q)]["kbit_s_30"]
            print(
                f"{q:>5} | {face_rate:>9.3f} | {all_i:>16.3f} | {all_p:>19.3f} | {sent:>15.3f} | "
                f"{face_rate + sent:>13.3f}"
            )
    print("\nSpeed on synthetic 30 fps tracks (one core, CPU time, best of repeated runs):")
    for label, track, target in (
        ("full body, 186 BAPs", synthetic_body(600), 1000),
        ("face, 66 FAPs + viseme + expression", synthetic_face(600), 10000),
    ):
        for q in (1, 8):
            r = measure(track, EncoderSettings(fap_quant=q, bap_quant=q), min_seconds)
            print(
                f"  {label}, quant {q}: {r['kbit_s']:.2f} kbit/s, max err "
                f"{r['max_err']:.3f} steps; encode {r['enc_fps']:.0f} frames/s (target "
                f"{target // 2}), decode {r['dec_fps']:.0f} frames/s (target {target})"
            )
    for label, track in (
        ("full body, 186 BAPs, every frame I", synthetic_body(200)),
        ("face, 66 FAPs, every frame I", synthetic_face(200)),
    ):
        r = measure(track, EncoderSettings(intra_period=1), min_seconds)
        print(
            f"  {label}, quant 1: {r['kbit_s']:.2f} kbit/s; encode {r['enc_fps']:.0f} frames/s, "
            f"decode {r['dec_fps']:.0f} frames/s"
        )
    if ("xface_joy", 1) in results:
        r = results[("xface_joy", 1)]
        print(
            f"  real face (xface_joy, 42 FAPs), quant 1: encode {r['enc_fps']:.0f}, decode "
            f"{r['dec_fps']:.0f} frames/s (targets 5000 / 10000)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
