"""Seconds of speech with face animation produced per second of compute.

Run: .venv/bin/python benchmarks/tts_bench.py [--words N] [--repeat R] [--fps F]

For texts of several lengths (with a FAP bookmark every few sentences) it times each step of
`mp4fba speak`: espeak-ng synthesis (in its worker process), the phoneme/bookmark-to-FAP
converter, the TTSI stream, and the FBA encoder when it is there; it prints the speech seconds
made per second of wall-clock time for each step and for the whole chain.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from mp4fba.tts.converter import speech_to_track
from mp4fba.tts.espeak import Speech, synthesize
from mp4fba.tts.ttsi_file import format_ttsi
from mp4fba.tts.ttsi_speech import ttsi_stream

SENTENCES = [
    "The talking head follows every word that the synthesizer speaks.",
    "<FAP 2 1 40 500>It smiles when the story is happy,",
    "and <FAP 31 250 300><FAP 32 250 300>raises its eyebrows in surprise.",
    "Numbers such as 1999 and 2024 are read out in full.",
    "<FAP 31 0 400><FAP 32 0 400>Then it looks calm again, <FAP 48 -1500 600>down and up.",
]


def make_text(words: int) -> str:
    """A text of about `words` words built from SENTENCES."""
    pieces, count, index = [], 0, 0
    while count < words:
        sentence = SENTENCES[index % len(SENTENCES)]
        pieces.append(sentence)
        count += sum(1 for w in sentence.split() if not w.startswith("<") or ">" in w[:-1])
        index += 1
    return " ".join(pieces)


def timed(step: Callable[[], object], repeat: int) -> tuple[float, object]:
    """The best wall-clock time of `repeat` runs, and the last result."""
    best, result = float("inf"), None
    for _ in range(repeat):
        began = time.perf_counter()
        result = step()
        best = min(best, time.perf_counter() - began)
    return best, result


def encoder() -> Callable[..., bytes] | None:
    """mp4fba.fba.encode with start codes, if the FBA encoder is in this build."""
    try:
        from mp4fba.fba import EncoderSettings, encode
    except ImportError:
        return None
    return lambda track: encode(track, EncoderSettings(fap_quant=1, start_codes=True))


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--words", type=int, nargs="*", default=[50, 500, 3000])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--fps", type=float, default=30.0)
    args = parser.parse_args()
    encode = encoder()
    print(
        f"{'words':>6} {'speech s':>9} {'synth':>9} {'convert':>9} {'ttsi':>9} "
        f"{'fba':>9} {'chain':>9}   (speech seconds per compute second)"
    )
    for words in args.words:
        text = make_text(words)
        synth_s, speech = timed(lambda: synthesize(text), args.repeat)  # noqa: B023
        assert isinstance(speech, Speech)
        convert_s, track = timed(lambda: speech_to_track(speech, args.fps), args.repeat)  # noqa: B023
        ttsi_s, _ = timed(lambda: format_ttsi(ttsi_stream(speech)), args.repeat)  # noqa: B023
        fba_s = timed(lambda: encode(track), args.repeat)[0] if encode else 0.0  # noqa: B023
        total = synth_s + convert_s + ttsi_s + fba_s
        rates = [
            speech.duration / s if s > 0 else float("inf")
            for s in (synth_s, convert_s, ttsi_s, fba_s, total)
        ]
        fba_text = f"{rates[3]:9.0f}" if encode else f"{'-':>9}"
        print(
            f"{len(speech.words):6d} {speech.duration:9.1f} {rates[0]:9.0f} {rates[1]:9.0f} "
            f"{rates[2]:9.0f} {fba_text} {rates[4]:9.1f}"
        )


if __name__ == "__main__":
    main()
