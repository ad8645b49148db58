"""`mp4fba serve`: a live avatar server (WebSocket) and MP4 files on demand (HTTP ranges)."""

from __future__ import annotations

import argparse
import sys

from mp4fba.cli._common import add_command
from mp4fba.errors import Mp4fbaError

DESCRIPTION = """\
Serves a talking avatar live. A client opens a session (WebSocket /session), sends text with
FAP bookmarks ({"type": "say", "text": "Hello <FAP 2 1 40 400>there."}) and receives media
segments as they are made: moof + mdat pieces carrying the face animation (FBA, track
1), the TTSI text (track 2) and the speech as AAC (track 3) on one time base; they follow the
init segment GET /init.mp4. Between texts the avatar rests (blinks, small head motion).
docs/serve.md is the protocol.

  --files DIR   also serve the MP4 files in DIR (GET /files/NAME.mp4, with byte ranges, for
                on-demand playback; GET /files/ lists them); nothing outside DIR is served
  --workers N   worker processes that make the sessions' streams (synthesis, FBA and AAC
                coders); one a CPU core is right (default 2)
The server listens on 127.0.0.1 unless --host says otherwise, and stops cleanly on Ctrl-C or
SIGTERM: every session gets its last segment and is closed.
Needs the [serve] extra: pip install 'mp4fba[serve]'.

example:
  mp4fba serve --port 8080 --files build/"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba serve`."""
    parser = add_command(
        subparsers, "serve", "serve a live talking avatar over WebSocket", DESCRIPTION
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only)",
    )
    parser.add_argument("--port", type=int, default=8080, help="TCP port (default 8080; 0: any)")
    parser.add_argument("--files", metavar="DIR", help="serve the MP4 files in DIR")
    parser.add_argument("--voice", default="en", help="espeak-ng voice (default en)")
    parser.add_argument(
        "--rate",
        type=int,
        default=175,
        metavar="WPM",
        help="words per minute, 80..450 (default 175)",
    )
    parser.add_argument(
        "--fragment",
        type=int,
        default=500,
        metavar="MS",
        help="segment length in ms, a whole number of 30 fps frames (default 500)",
    )
    parser.add_argument(
        "--max-sessions",
        type=int,
        default=64,
        metavar="N",
        help="sessions open at once (default 64)",
    )
    parser.add_argument(
        "--max-text",
        type=int,
        default=2000,
        metavar="CHARS",
        help="characters in one text (default 2000)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="worker processes that make the streams (default 2)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check the options, warm the coders up, serve until stopped."""
    from pathlib import Path

    try:
        from mp4fba.server.app import ServerConfig, ServerLimits, warm_up
        from mp4fba.server.app import run as serve
        from mp4fba.server.idle import FPS
        from mp4fba.server.live import LiveSettings
    except ImportError as error:
        raise Mp4fbaError(
            f"mp4fba serve needs the [serve] extra ({error.name} is missing): "
            "pip install 'mp4fba[serve]'"
        ) from None
    frames = args.fragment * FPS / 1000
    if frames != int(frames) or not 1 <= frames <= 300:
        raise Mp4fbaError(
            f"--fragment {args.fragment}: a segment must be 1..300 frames of "
            "30 fps (a multiple of 100/3 ms, e.g. 500 or 1000)"
        )
    if not 0 <= args.port <= 65535:
        raise Mp4fbaError(f"--port {args.port} is not a TCP port")
    if args.max_sessions < 1 or args.max_text < 1 or not 1 <= args.workers <= 64:
        raise Mp4fbaError("--max-sessions and --max-text must be at least 1, --workers 1..64")
    files = Path(args.files) if args.files else None
    if files is not None and not files.is_dir():
        raise Mp4fbaError(f"--files {files}: not a folder")
    live = LiveSettings(voice=args.voice, rate_wpm=args.rate, fragment_frames=int(frames))
    config = ServerConfig(
        host=args.host,
        port=args.port,
        files=files,
        live=live,
        limits=ServerLimits(
            max_sessions=args.max_sessions, max_text_chars=args.max_text, processes=args.workers
        ),
    )
    import asyncio
    import logging

    logging.basicConfig(level=logging.INFO, format="mp4fba serve: %(message)s", stream=sys.stderr)
    print("mp4fba serve: warming up the coders and the synthesizer ...", file=sys.stderr)
    warm_up(live)

    def ready(url: str) -> None:
        print(
            f"mp4fba serve: listening on {url} (init segment {url}init.mp4, sessions "
            f"{url.replace('http', 'ws', 1)}session)",
            file=sys.stderr,
            flush=True,
        )

    asyncio.run(serve(config, ready))
    return 0
