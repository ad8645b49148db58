"""Batch throughput on this machine: `encode` over a synthetic corpus with 1 and 2 Dask
workers (the scaling ratio), and the scheduling overhead of one task.

    .venv/bin/python benchmarks/batch_bench.py [--inputs N] [--frames F]

Each run starts its own LocalCluster; the workers are warmed up (the first encode in a process
compiles the arithmetic coder) before the clock starts, so the figures are the steady state.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mp4fba import batch
from mp4fba.animation import FaceTrack, Track
from mp4fba.cli.batch import plan_tasks, run_task
from mp4fba.formats.fapfile import write_fap


def make_corpus(folder: Path, count: int, frames: int) -> list[batch.Input]:
    """`count` talking faces of `frames` frames at 30 frames/s."""
    t = np.arange(frames)
    for i in range(count):
        face = FaceTrack.empty(frames)
        for fap in range(3, 20):
            face.mask[:, fap - 1] = True
            face.values[:, fap - 1] = (300 * np.sin(t / (5 + fap) + i)).astype(np.int64)
        write_fap(Track(fps=30.0, face=face, name=f"take{i}"), folder / f"take{i:04d}.fap")
    return batch.collect_inputs([str(folder)], (".fap",))


def nothing(task: batch.Task) -> batch.Outcome:
    """A task that does no work: what is left is the scheduling."""
    return batch.Outcome(task.input, batch.DONE)


def timed_run(tasks: list[batch.Task], work: object, workers: int) -> float:
    """Seconds for the tasks on a fresh cluster of `workers`, after one warm-up task each."""
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=40,
        ) as cluster,
        Client(cluster) as client,
    ):
        warm = [
            client.submit(
                work,
                tasks[i % len(tasks)],
                pure=False,
                workers=[address],
                allow_other_workers=False,
            )
            for i, address in enumerate(client.scheduler_info()["workers"])
        ]
        client.gather(warm)
        started = time.perf_counter()
        client.gather(client.map(work, tasks, pure=False))
        return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=120, help="corpus size (default 120)")
    parser.add_argument(
        "--frames",
        type=int,
        default=900,
        help="frames per input (default 900, 30 s at 30 frames/s)",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        inputs = make_corpus(Path(tmp) / "in", args.inputs, args.frames)
        tasks = plan_tasks("encode", inputs, Path(tmp) / "out", ["--fap-quant", "4"])
        seconds = {n: timed_run(tasks, run_task, n) for n in (1, 2)}
        noop = [batch.Task(f"noop{i}", (), ()) for i in range(1000)]
        overhead = timed_run(noop, nothing, 2) / len(noop)
    print(
        f"batch encode, {args.inputs} inputs of {args.frames} frames (30 s each), "
        "steady state after warm-up"
    )
    print("| workers | seconds | inputs/s | frames/s |")
    print("|---|---|---|---|")
    for workers, wall in seconds.items():
        print(
            f"| {workers} | {wall:.2f} | {args.inputs / wall:.1f} | "
            f"{args.inputs * args.frames / wall:,.0f} |"
        )
    print(f"scaling 1 -> 2 workers: {seconds[1] / seconds[2]:.2f}x")
    print(f"scheduling overhead: {overhead * 1e3:.2f} ms per task (1000 empty tasks, 2 workers)")


if __name__ == "__main__":
    main()
