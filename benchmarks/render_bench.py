"""Rendered frames per second of the reference compositor at 640x480 (target: 30 or more) and
1280x720.

Times the whole per-frame path (FAP/BAP values at the frame's time, face deformation, the
skeleton's pose and the skinning palette, normals, the skinned body and face drawn by the
vertex shader, reading the pixels back) on a talking avatar with a body and fingers, with the
CPU time per frame and the load average (the machine may be shared), then once with the H.264
encoding. Run: .venv/bin/python benchmarks/render_bench.py [--frames N] [--sizes WxH,...]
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


def render_figures(
    presentation: Presentation, size: tuple[int, int], frames: int, fps: float
) -> None:
    """Time each stage of the frames at one size and print ms/frame, CPU and frames/s."""
    width, height = size
    player = Player(presentation, (width, height), fps)
    player.frame(0.0)  # compile shaders, warm the caches
    stages = {"values": 0.0, "deform+pose": 0.0, "raster+readback": 0.0}
    cpu = time.process_time()
    for k in range(frames):
        t = k / fps
        t0 = time.perf_counter()
        faps, baps, mask = player.parameters(t)
        high_level = player.face_schedule.high_level_at(t) if player.face_schedule else []
        t1 = time.perf_counter()
        pose = player.figure.pose(faps, baps, mask, high_level)
        t2 = time.perf_counter()
        player.renderer.render(pose.points, pose.normals, pose.palette)
        t3 = time.perf_counter()
        stages["values"] += t1 - t0
        stages["deform+pose"] += t2 - t1
        stages["raster+readback"] += t3 - t2
    cpu = time.process_time() - cpu
    total = sum(stages.values())
    print(
        f"figure: {player.figure.n_points} points, {len(player.figure.triangles)} triangles, "
        f"{player.figure.palette_size} skinning matrices, {width}x{height}, "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    )
    for name, seconds in stages.items():
        print(f"  {name:16s} {seconds / frames * 1000:7.2f} ms/frame")
    print(f"  CPU time (user+sys, all threads) {cpu / frames * 1000:7.2f} ms/frame")
    print(f"frames/s without encoding at {width}x{height}: {frames / total:.1f}")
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
