"""`mp4fba demo`: the main job on the bundled examples, step by step.

The steps are those of the other subcommands (each module's ``demo_step``), then the
combined one: the spoken face and the bundled body motion in one FBA stream, the default
avatar's scene, one MP4 holding scene, animation and speech, and its rendered video.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from mp4fba.cli._common import add_command, add_policy_option

if TYPE_CHECKING:
    from mp4fba.animation import BodyTrack

DemoStep = Callable[..., list[str]]  # (examples, output folder[, policy=...]) -> lines

# (title, "module:function"), in the order a frame travels through the project.
STEPS: list[tuple[str, str]] = [
    ("FBA streams from the bundled .fap/.bap files", "mp4fba.cli.encode:demo_step"),
    ("curves of the bundled animation", "mp4fba.cli.plot:demo_step"),
    ("XMT-A scenes: schema and semantic checks", "bifs.demo:demo_step"),
    ("XMT-A scenes to binary BIFS and back", "mp4fba.cli.scene:demo_step"),
    ("speech with bookmarks through espeak-ng", "mp4fba.cli.speak:demo_step"),
    (
        "the avatar: face and body animation, scene and speech in one MP4",
        "mp4fba.cli.demo:avatar_step",
    ),
    ("rendering the MP4 to video with sound", "mp4fba.cli.render:demo_step"),
    ("conformance of every stream, scene and file the demo made", "mp4fba.cli.demo:check_step"),
]

WAVE_STARTS_S = (0.5, 9.0)  # when the bundled body motion plays during the speech


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba demo`."""
    parser = add_command(
        subparsers,
        "demo",
        "run the main job on the bundled examples",
        "Encode the bundled animation, check and code the bundled scenes, speak the bundled\n"
        "text with its bookmarks, put the spoken face and the bundled body motion on the\n"
        "default avatar in one MP4 with the speech, and render it to a video with sound.\n"
        "Every output goes to the output folder; the last lines say where the video is.",
    )
    parser.add_argument("examples", nargs="?", default="examples", help="folder of inputs")
    parser.add_argument("-o", "--output", default="build/demo", help="folder for the outputs")
    add_policy_option(
        parser,
        "encoder policy of every FBA stream the demo codes: efficient "
        "(default; the cheapest stream within half a step) or reference "
        "(the reference encoder's choices)",
    )
    parser.set_defaults(func=run)


def load_step(target: str) -> DemoStep:
    """The demo step named `module:function`."""
    module, function = target.split(":")
    step: DemoStep = getattr(importlib.import_module(module), function)
    return step


def run(args: argparse.Namespace) -> int:
    """Run every demo step in order and print what each one made."""
    examples, output = Path(args.examples), Path(args.output)
    output.mkdir(parents=True, exist_ok=True)
    for number, (title, target) in enumerate(STEPS, 1):
        began = time.perf_counter()
        print(f"== {number}. {title}", flush=True)
        step = load_step(target)
        options = {"policy": args.policy} if "policy" in inspect.signature(step).parameters else {}
        for line in step(examples, output, **options):
            print(f"   {line}", flush=True)
        print(f"   ({time.perf_counter() - began:.1f} s)", flush=True)
    video = output / "demo_video.mp4"
    print(f"demo outputs are in {output}/" + (f"; the video is {video}" if video.exists() else ""))
    return 0


def body_motion_for(n_frames: int, fps: float, motion_file: Path) -> BodyTrack:
    """The bundled body motion played at WAVE_STARTS_S within `n_frames`; neutral elsewhere."""
    import numpy as np

    from mp4fba.animation import BodyTrack
    from mp4fba.formats import read_animation

    motion = read_animation(motion_file)
    assert motion.body is not None
    steps = motion.body
    mask = np.repeat(steps.mask.any(axis=0, keepdims=True), n_frames, axis=0)
    values = np.zeros((n_frames, steps.values.shape[1]), np.int64)
    for start_s in WAVE_STARTS_S:
        first = round(start_s * fps)
        count = min(steps.n_frames, n_frames - first)
        if count > 0:
            values[first : first + count] = np.where(steps.mask[:count], steps.values[:count], 0)
    return BodyTrack(mask=mask, values=values)


def avatar_step(examples: Path, out: Path, policy: str = "efficient") -> list[str]:
    """Speech face + bundled body motion -> demo.fba (coded by `policy`); avatar scene +
    demo.fba + speech.ttsi -> demo.mp4."""
    from mp4fba.animation import Track
    from mp4fba.compositor.avatar import write_avatar_scenes
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.formats import read_animation
    from mp4fba.outputs import write_bytes_atomic
    from mp4fba.systems.sources import mux_files

    speech = read_animation(out / "speech.fap")
    body = body_motion_for(speech.n_frames, speech.fps, examples / "wave.bap")
    track = Track(fps=speech.fps, face=speech.face, body=body, name="demo")
    if policy == "efficient":
        from mp4fba.fba.efficient import default_intra_period

        settings = EncoderSettings(
            fap_quant=4,
            bap_quant=4,
            start_codes=True,
            policy=policy,
            intra_period=default_intra_period(track.fps),
        )
    else:
        settings = EncoderSettings(fap_quant=4, bap_quant=4, start_codes=True, ranges="tight")
    stream = encode(track, settings)
    fba = out / "demo.fba"
    write_bytes_atomic(fba, stream)
    kbits = len(stream) * 8 / track.duration / 1000
    scenes = {path.name: path for path in write_avatar_scenes(out / "avatar")}
    scene = scenes["avatar.xmt"]
    target = out / "demo.mp4"
    notes, size = mux_files(target, scene=scene, fba=fba, tts=out / "speech.ttsi")
    return [
        f"{fba}: {track.n_frames} frames of face and body at {track.fps:g} fps, "
        f"{len(stream)} bytes, {kbits:.2f} kbit/s ({policy} policy, fap_quant 4, "
        "bap_quant 4)",
        f"{scene}: the default avatar (face with FDP and FaceDefTables, body with BDP)",
        f"{target}: {size} bytes holding the scene, the animation and the speech",
        *notes,
    ]


def check_step(examples: Path, out: Path) -> list[str]:
    """`mp4fba check` every .fba, .ttsi, .xmt and .mp4 the demo wrote (not the rendered video)."""
    from mp4fba.conformance import check_data
    from mp4fba.inputs import read_input, sniff_kind

    lines = []
    made = sorted(
        p
        for pattern in ("*.fba", "*.ttsi", "*.xmt", "demo.mp4")
        for p in out.rglob(pattern)
        if not p.name.endswith(".normalised.xmt")
    )
    for path in made:
        data = read_input(path)
        problems = check_data(data, str(path), sniff_kind(data)).errors
        lines.append(f"{path}: {'OK' if not problems else f'{len(problems)} problem(s)'}")
        lines.extend(f"  {problem}" for problem in problems[:5])
    return lines
