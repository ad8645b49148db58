"""Rendered frames per second of the reference compositor at 640x480 (target: 30 or more) and
1280x720.

Times the whole per-frame path (FAP/BAP values at the frame's time, face deformation, the
skeleton's pose and the skinning palette, normals, the skinned body and face drawn by the
vertex shader, reading the pixels back) on a talking avatar with a body and fingers: each
stage's wall and CPU time (user+sys, the rasterizer threads included) one after the other,
then frames/s of ``Player.frames``, which poses the next frame while the rasterizer threads
fill this one, with its CPU time and the load average (the machine may be shared), then once
with the H.264 encoding. llvmpipe reads LP_NUM_THREADS (rasterizer threads, default one per
CPU); the figures here are with the defaults.
Run: .venv/bin/python benchmarks/render_bench.py [--frames N] [--sizes WxH,...]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.compositor.avatar import default_body, default_face
from mp4fba.compositor.player import Player, render_to_files
from mp4fba.compositor.sources import Presentation
from mp4fba.params import bap_by_name, fap_by_name


def talking_presentation(frames: int, fps: float) -> Presentation:
    """A face opening and closing its jaw, blinking and turning; an arm waving."""
    t = np.arange(frames) / fps
    face = FaceTrack.empty(frames)
    body = BodyTrack.empty(frames)
    for name, values in (
        ("open_jaw", 300 + 300 * np.sin(t * 9)),
        ("head_yaw", 15000 * np.sin(t)),
        ("close_t_l_eyelid", 400 * (np.sin(t * 3) > 0.9)),
        ("stretch_l_cornerlip", 100 * np.sin(t * 5)),
        ("raise_l_i_eyebrow", 150 * np.sin(t * 2)),
    ):
        column = fap_by_name(name).number - 1
        face.mask[:, column] = True
        face.values[:, column] = np.rint(values).astype(int)
    for name, values in (
        ("r_shoulder_abduct", -100000 - 30000 * np.sin(t * 4)),
        ("r_elbow_flexion", 80000 + 40000 * np.sin(t * 4)),
        ("vl5_tilt", 5000 * np.sin(t)),
    ):
        column = bap_by_name(name).number - 1
        body.mask[:, column] = True
        body.values[:, column] = np.rint(values).astype(int)
    track = Track(fps=fps, face=face, body=body)
    return Presentation(face=default_face(), body=default_body(), track=track, times=t)


def stage_times(player: Player, frames: int, fps: float) -> dict[str, tuple[float, float]]:
    """Each stage of a frame one after the other: (wall, CPU of the process) seconds a frame.

    CPU counts llvmpipe's rasterizer threads too: ``draw`` is the vertex work and binning on
    the calling thread, ``raster+read`` waits for the threads and copies the pixels."""
    renderer = player.renderer
    totals = {name: [0.0, 0.0] for name in ("values", "deform+pose", "draw", "raster+read")}
    for k in range(frames):
        t = k / fps
        marks = [(time.perf_counter(), time.process_time())]
        faps, baps, mask = player.parameters(t)
        high_level = player.face_schedule.high_level_at(t) if player.face_schedule else []
        marks.append((time.perf_counter(), time.process_time()))
        pose = player.figure.pose(faps, baps, mask, high_level)
        marks.append((time.perf_counter(), time.process_time()))
        renderer.draw(pose.points, pose.normals, pose.palette)
        marks.append((time.perf_counter(), time.process_time()))
        renderer.read()
        marks.append((time.perf_counter(), time.process_time()))
        for name, before, after in zip(totals, marks, marks[1:]):
            totals[name][0] += after[0] - before[0]
            totals[name][1] += after[1] - before[1]
    return {name: (wall / frames, cpu / frames) for name, (wall, cpu) in totals.items()}


def render_figures(
    presentation: Presentation, size: tuple[int, int], frames: int, fps: float
) -> None:
    """Print the stages' ms/frame, then frames/s and CPU ms/frame of ``Player.frames`` (the
    renderer's own path: the next frame is posed while this one is rasterized)."""
    width, height = size
    player = Player(presentation, (width, height), fps)
    player.frame(0.0)  # compile shaders, warm the caches
    load = os.getloadavg()[0]
    stages = stage_times(player, frames, fps)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in player.frames(0.0, frames / fps):
        pass
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(
        f"figure: {player.figure.n_points} points, {len(player.figure.triangles)} triangles, "
        f"{player.figure.palette_size} skinning matrices, {width}x{height}, "
        f"load average {load:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    )
    print("  stage, one after the other   wall ms/frame   CPU ms/frame (user+sys, all threads)")
    for name, (stage_wall, stage_cpu) in stages.items():
        print(f"  {name:28s} {stage_wall * 1000:10.2f} {stage_cpu * 1000:14.2f}")
    serial = sum(stage_wall for stage_wall, _ in stages.values())
    print(f"  frames/s one after the other: {1 / serial:.1f}")
    print(
        f"  CPU time of Player.frames (user+sys, all threads): {cpu / frames * 1000:.2f} ms/frame"
    )
    print(f"frames/s without encoding at {width}x{height} (Player.frames): {frames / wall:.1f}")
    player.close()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument(
        "--sizes",
        default="640x480,1280x720",
        help="frame sizes, comma-separated (the first is also encoded)",
    )
    parser.add_argument("--no-encoding", action="store_true", help="skip the H.264 run")
    args = parser.parse_args()
    sizes = [tuple(int(v) for v in size.split("x")) for size in args.sizes.split(",")]
    fps = 30.0
    presentation = talking_presentation(args.frames, fps)
    for width, height in sizes:
        render_figures(presentation, (width, height), args.frames, fps)
    if args.no_encoding:
        return
    with tempfile.TemporaryDirectory() as folder:
        result = render_to_files(
            presentation,
            os.path.join(folder, "bench.mp4"),
            size=sizes[0],  # type: ignore[arg-type]
            fps=fps,
        )
    print(
        f"frames/s with H.264 encoding (render_to_files) at {sizes[0][0]}x{sizes[0][1]}: "
        f"{result.fps:.1f}"
    )


if __name__ == "__main__":
    main()
