"""`mp4fba render`: play an MP4 (scene, FBA, TTSI) as a video of the talking, moving avatar."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mp4fba.cli._common import add_bap_steps_option, add_command, progress_bar
from mp4fba.errors import Mp4fbaError

CAMERA_MODES = ("face", "upper", "full")  # = compositor.framing (a test says so)
DEFAULT_CAMERA = "upper"

DESCRIPTION = """\
Render what a terminal shows for an MP4 file with a Face/Body scene, an FBA stream and a TTSI
stream: the face deformed by its FaceDefTables, the body posed by the BAPs, the speech
synthesized from the TTSI stream and laid under the video as its sound track. Each
TTS_Sentence is spoken at its own time in the stream (a Silence sentence is that many ms of
silence; a sentence due while the one before still speaks follows it), so the speech keeps to
the stream's time base whatever the spacing of its sentences.

Outputs: OUT.mp4 (H.264 + AAC, through ffmpeg), --frames DIR (one PNG per frame), --gif (an
animated GIF at about 12 frames/s), --sheet (a contact sheet of 12 frames). The video lasts as
long as the speech (or the animation when the file has no speech); --start/--duration pick a
part. What the file lacks (no speech, no body, no FDP) is said on stderr, and the compositor's
default face or body stands in where the scene gives none.

The stream does not say which BAP step table its encoder used: give the same --bap-steps
(std, the default, or visage, as `mp4fba bvh` recommends for real capture). The video is
MP4 (name it .mp4); --start must lie inside the presentation.

The camera is fixed; --camera says what it frames, computed from the avatar's geometry and the
whole body motion before the first frame: face (the head), upper (from the waist to the top of
the head, grown to hold every hand raised above the waist; the default), full (all of it).

Instead of an MP4, the parts can be given separately: --scene X.xmt --fba X.fba --wav X.wav
(or --ttsi X.ttsi to speak a TTSI stream at its sentences' times, or --text "..." to speak a
text; without --fba the face is driven by the speech).

examples:
  mp4fba render build/demo.mp4 -o build/demo_video.mp4 --sheet build/demo_sheet.png
  mp4fba render build/demo.mp4 -o face.mp4 --camera face
  mp4fba render --scene avatar.xmt --fba hello.fba --wav hello.wav -o hello.mp4"""


MIN_SIDE = 16  # pixels: smaller frames show nothing of the avatar
MAX_SIDE = 8192  # pixels: what H.264 levels and the GPU layer's framebuffers hold
MSAA_CHOICES = (0, 2, 4)  # sample counts the GPU layer (moderngl, also on llvmpipe) accepts


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size like 640x480") from None
    if width < MIN_SIDE or height < MIN_SIDE or width > MAX_SIDE or height > MAX_SIDE:
        raise argparse.ArgumentTypeError(
            f"width and height must be {MIN_SIDE} to {MAX_SIDE} pixels, not {width}x{height}"
        )
    if width % 2 or height % 2:
        raise argparse.ArgumentTypeError("width and height must be even (H.264 4:2:0)")
    return width, height


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba render`."""

    parser = add_command(
        subparsers, "render", "render an MP4 as a video of the avatar", DESCRIPTION
    )
    parser.add_argument("input", nargs="?", help="the MP4 file to play")
    parser.add_argument("-o", "--output", metavar="OUT.mp4", help="the video to write")
    parser.add_argument(
        "--size", type=_size, default=(640, 480), metavar="WxH", help="frame size (default 640x480)"
    )
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    parser.add_argument("--frames", metavar="DIR", help="also write every frame as PNG")
    parser.add_argument("--gif", metavar="OUT.gif", help="also write an animated GIF")
    parser.add_argument("--sheet", metavar="OUT.png", help="also write a contact sheet")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="start at S seconds")
    parser.add_argument("--duration", type=float, metavar="D", help="render D seconds")
    parser.add_argument(
        "--msaa",
        type=int,
        default=0,
        choices=MSAA_CHOICES,
        help="multisampling anti-aliasing samples (default 0; 4 is smoother and "
        "about half as fast on a CPU rasterizer)",
    )
    parser.add_argument(
        "--camera",
        choices=CAMERA_MODES,
        default=DEFAULT_CAMERA,
        help="what the fixed camera frames: face (the head), upper (waist up, with room for "
        "raised hands; the default) or full (the whole figure); each box follows where the "
        "BAPs move the figure",
    )
    parser.add_argument("--scene", metavar="X.xmt", help="(without an MP4) an XMT-A scene")
    parser.add_argument("--fba", metavar="X.fba", help="(without an MP4) an FBA stream")
    parser.add_argument("--wav", metavar="X.wav", help="(without an MP4) the sound")
    parser.add_argument("--ttsi", metavar="X.ttsi", help="(without an MP4) a TTSI stream")
    parser.add_argument("--text", metavar="TEXT", help="(without an MP4) a text to speak")
    add_bap_steps_option(parser, "dequantising the BAPs of the FBA stream (as it was encoded)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Render and report."""
    from mp4fba.compositor.player import render_file

    update, close = progress_bar("frame", "render")
    try:
        result = render_file(
            args.input,
            args.output,
            size=args.size,
            fps=args.fps,
            frames=args.frames,
            gif=args.gif,
            sheet=args.sheet,
            start=args.start,
            duration=args.duration,
            scene=args.scene,
            fba=args.fba,
            wav=args.wav,
            text=args.text,
            ttsi=args.ttsi,
            msaa=args.msaa,
            camera=args.camera,
            bap_steps=args.bap_steps,
            progress=update,
        )
    finally:
        close()
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"rendered {result.frames} frames in {result.seconds:.1f} s ({result.fps:.1f} frames/s)")
    for path in result.outputs:
        print(path)
    return 0


def demo_step(examples: Path, out: Path) -> list[str]:
    """Render out/demo.mp4 (made by the earlier demo steps) to demo_video.mp4 and demo_sheet.png."""
    source = out / "demo.mp4"
    if not source.exists():
        candidates = sorted(p for p in out.glob("*.mp4") if p.name != "demo_video.mp4")
        if not candidates:
            raise Mp4fbaError(f"no MP4 in {out} to render: the mux step makes one")
        source = candidates[0]
    from mp4fba.compositor.player import render_file

    result = render_file(
        str(source),
        str(out / "demo_video.mp4"),
        sheet=str(out / "demo_sheet.png"),
        gif=str(out / "demo.gif"),
    )
    summary = (
        f"render: {source.name} -> demo_video.mp4, demo_sheet.png, demo.gif "
        f"({result.frames} frames at 640x480, {result.fps:.1f} frames/s)"
    )
    lines = [summary, *(f"  note: {n}" for n in result.notes)]
    return lines
