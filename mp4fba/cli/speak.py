"""`mp4fba speak`: text with bookmarks to speech (WAV), a TTSI stream and a FAP stream."""

from __future__ import annotations

import argparse
from pathlib import Path

from mp4fba.cli._common import add_command, add_policy_option, progress_bar, report_stream
from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import read_input
from mp4fba.outputs import check_outputs

MAX_TEXT_BYTES = 16 << 20  # 16 MiB of text is hours of speech

MOUTH_MODES = ("both", "visemes", "faps")  # = tts.speak.MOUTH_MODES (a test says so)

DEFAULT_VOICE = "en"  # = tts.espeak.DEFAULT_VOICE (a test says so)
DEFAULT_RATE_WPM = 175  # = tts.espeak.DEFAULT_RATE_WPM

DESCRIPTION = """\
Speak a text with espeak-ng and animate a face in sync with it (paper section 2.2).

The text may hold FAP bookmarks: <FAP n a T> moves FAP n (3..68) from its current value to
amplitude a (in FAPU) over T ms, starting when the next word is spoken; <FAP 2 s a T> fades
in expression s (0 neutral, 1 joy, 2 sadness, 3 anger, 4 fear, 5 disgust, 6 surprise) to
intensity a (0..63). The mouth follows the phonemes: visemes (FAP 1) blended from one into the
next, and the jaw and lip FAPs for faces without visemes.

Outputs (give at least one; - is standard output): -o the FBA stream (.fba), --fap the ASCII
.fap file, --wav the speech, --ttsi the TTSI stream (the text, in sentences, timed on the
audio). They are written all or none.

example:
  mp4fba speak "Hello <FAP 2 1 50 400>world." -o hello.fba --wav hello.wav --ttsi hello.ttsi"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba speak`."""

    parser = add_command(
        subparsers, "speak", "speak a text and animate a face in sync", DESCRIPTION
    )
    parser.add_argument("text", nargs="?", help="the text to speak (or use --text-file)")
    parser.add_argument("--text-file", metavar="F", help="read the text from a UTF-8 file")
    parser.add_argument("-o", "--output", metavar="OUT.fba", help="write the FBA stream")
    parser.add_argument("--wav", metavar="OUT.wav", help="write the speech as WAV")
    parser.add_argument("--ttsi", metavar="OUT.ttsi", help="write the TTSI stream")
    parser.add_argument("--fap", metavar="OUT.fap", help="write an ASCII .fap file")
    parser.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="frames per second (default 30); with -o, the nearest rate an FBA "
        "stream codes (29.97 = 30000/1001)",
    )
    parser.add_argument("--voice", default=DEFAULT_VOICE, help="espeak-ng voice (default en)")
    parser.add_argument(
        "--rate",
        type=int,
        default=DEFAULT_RATE_WPM,
        metavar="WPM",
        help=f"words per minute, 80..450 (default {DEFAULT_RATE_WPM})",
    )
    parser.add_argument(
        "--fap-quant",
        type=int,
        default=1,
        metavar="Q",
        help="fap_quant of the FBA stream, 0..31 (default 1)",
    )
    parser.add_argument(
        "--mouth",
        choices=MOUTH_MODES,
        default="both",
        help="drive the mouth by visemes (FAP 1), by jaw and lip FAPs, or both (default)",
    )
    add_policy_option(
        parser,
        "FBA stream policy: efficient (default; visemes alone where that is "
        "cheaper, within half a step of every value, an I frame every 2 s, "
        "no plane start codes) or reference (the reference encoder's "
        "choices, a plane start code before every frame)",
    )
    parser.set_defaults(func=run)


def _text_of(args: argparse.Namespace) -> str:
    if (args.text is None) == (args.text_file is None):
        raise Mp4fbaError("give the text either as an argument or with --text-file, not both")
    if args.text is not None:
        return str(args.text)
    data = read_input(args.text_file, MAX_TEXT_BYTES)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise Mp4fbaError(
            "the text file is not UTF-8", file=args.text_file, byte=error.start
        ) from None


def run(args: argparse.Namespace) -> int:
    """Speak the text and write the outputs."""
    from mp4fba.tts.speak import speak

    check_outputs((args.output, args.fap, args.wav, args.ttsi), [args.text_file])
    text = _text_of(args)
    update, close = progress_bar("char", "speaking")
    try:
        speech, track = speak(
            text,
            output=args.output,
            wav=args.wav,
            ttsi=args.ttsi,
            fap=args.fap,
            fps=args.fps,
            voice=args.voice,
            rate_wpm=args.rate,
            fap_quant=args.fap_quant,
            mouth=args.mouth,
            progress=update,
            policy=args.policy,
        )
    finally:
        close()
    report = report_stream(args.output, args.fap, args.wav, args.ttsi)
    print(
        f"spoke {len(speech.words)} words in {speech.duration:.2f} s: {len(speech.phonemes)} "
        f"phonemes, {len(speech.bookmarks)} bookmarks, {len(speech.sentences)} sentences, "
        f"{track.n_frames} frames at {track.fps:.6g} fps",
        file=report,
    )
    for path in (args.output, args.fap, args.wav, args.ttsi):
        if path:
            print(f"wrote {path}", file=report)
    return 0


def demo_step(examples: Path, out: Path, policy: str = "efficient") -> list[str]:
    """Speak examples/speech.txt to out/speech.{wav,ttsi,fap,fba} (the stream by `policy`);
    lines to print."""
    from mp4fba.tts.speak import speak

    text = (examples / "speech.txt").read_text(encoding="utf-8")
    names = {kind: out / f"speech.{kind}" for kind in ("wav", "ttsi", "fap", "fba")}
    speech, _track = speak(
        text,
        output=str(names["fba"]),
        wav=str(names["wav"]),
        ttsi=str(names["ttsi"]),
        fap=str(names["fap"]),
        policy=policy,
    )
    lines = [
        (
            f"spoke {len(speech.words)} words, {speech.duration:.2f} s, "
            f"{len(speech.bookmarks)} bookmarks, {policy} policy"
        )
    ]
    lines += [f"wrote {path}" for path in names.values()]
    return lines
