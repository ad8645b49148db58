"""Mux and demux of a one-hour FBA + TTSI session: access units per second and MB/s; and
what the FBA track of an animation-only MP4 costs over its elementary stream.

Run: .venv/bin/python benchmarks/mux_bench.py [--minutes 60] [--fps 30] [--au-ms 500]
The FBA access units are random bytes of the sizes a predictive FBA stream has (I frame every
second: ~120 bytes, P frames ~8-40 bytes); one TTS_Sentence every 4 s. Times are wall clock.

Overhead (issue 10, target <= 5 % with the default --au-ms): a 60-second text spoken by
espeak-ng and animated as `mp4fba speak` does (lips and head, 30 frames/s, an I plane every
2 s), encoded at fap_quant 1, 4, 16 and 31; each stream is muxed alone and the table gives the
elementary stream's kbit/s (no start codes), the FBA track's (samples plus its whole 'trak'
box: headers, sample description and tables) and the difference in per cent.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mp4fba.systems.configs import fba_decoder_specific_info, tts_audio_specific_config
from mp4fba.systems.demux import open_mp4, samples
from mp4fba.systems.mux import mux, mux_bytes
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind

TEXT = (
    "The quick brown fox jumps over the lazy dog while the five boxing wizards jump "
    "quickly. A talking head needs very few bits when the encoder sends only what moves. "
    "This sentence is here to make the speech last about one minute at the usual rate, "
    "so that the sample tables of the track can be measured against the stream itself. "
    "Each sample holds half a second of planes, and the sample table frames them without "
    "any start code. Sync samples begin with an intra plane every two seconds, which is "
    "what a player needs to start in the middle. The end of the text comes after this "
    "last sentence, spoken slowly and clearly for everybody listening to it today. "
    "Or rather, after a few more words about the weather, which was cold and grey this "
    "morning, with a little rain over the hills and a wind from the north that kept the "
    "birds in the trees; by noon the sun came out, and the children went down to the river "
    "to watch the boats go by until it was time to walk home for dinner."
)

SEQUENCE = dict(
    TTS_Sequence_ID=0,
    Language_Code=0,
    Gender_Enable=False,
    Age_Enable=False,
    Speech_Rate_Enable=True,
    Prosody_Enable=False,
    Video_Enable=False,
    Lip_Shape_Enable=False,
    Trick_Mode_Enable=False,
)


def session(minutes: float, fps: int) -> list[ElementaryStream]:
    """Synthetic streams of the given length."""
    rng = np.random.default_rng(1)
    frames = int(minutes * 60 * fps)
    blob = rng.bytes(1 << 20)
    fba, position = [], 0
    for index in range(frames):
        intra = index % fps == 0
        size = 120 if intra else int(rng.integers(8, 40))
        position = (position + size) % ((1 << 20) - 200)
        dts = index * 1000 // fps
        fba.append(Sample(blob[position : position + size], dts, dts, intra))
    sentences = [Sample(blob[i : i + 80], i * 4000) for i in range(int(minutes * 15))]
    return [
        ElementaryStream(StreamKind.FBA, fba_decoder_specific_info(), fba),
        ElementaryStream(StreamKind.TTSI, tts_audio_specific_config(SEQUENCE), sentences),
    ]


def overhead(au_ms: float) -> None:
    """Print the FBA track's cost over its elementary stream, per fap_quant."""
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.systems.sources import fba_stream
    from mp4fba.tts.converter import speech_to_track
    from mp4fba.tts.espeak import synthesize

    speech = synthesize(TEXT)
    track = speech_to_track(speech, 30.0, visemes=True, mouth_faps=True)
    print(
        f"animation-only MP4, --au-ms {au_ms:g}: {track.n_frames / 30:.1f} s of speech, "
        "30 frames/s, I plane every 2 s"
    )
    print(f"{'fap_quant':>9} {'stream kbit/s':>14} {'track kbit/s':>13} {'overhead':>9}")
    for quant in (1, 4, 16, 31):
        data = encode(track, EncoderSettings(fap_quant=quant, intra_period=60))
        _file, result = mux_bytes([fba_stream(data, au_ms=au_ms)])
        (cost,) = result.costs
        rate = 8 / 1000 / cost.seconds
        total = cost.sample_bytes + cost.table_bytes
        print(
            f"{quant:>9} {len(data) * rate:>14.3f} {total * rate:>13.3f} "
            f"{100 * (cost.overhead or 0):>8.1f}%"
        )


def main() -> None:
    """Print mux and demux throughput, then the FBA track's overhead."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--au-ms", type=float, default=500)
    args = parser.parse_args()
    streams = session(args.minutes, args.fps)
    units = sum(len(s.samples) for s in streams)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "session.mp4"
        start = time.perf_counter()
        result = mux(streams, target)
        mux_seconds = time.perf_counter() - start
        start = time.perf_counter()
        mp4 = open_mp4(target)
        back = [samples(mp4, track) for track in mp4.tracks]
        demux_seconds = time.perf_counter() - start
    assert sum(len(b) for b in back) == units
    megabytes = result.size / 1e6
    print(f"session: {args.minutes:g} min, {units} access units, {megabytes:.2f} MB file")
    print(
        f"mux:   {mux_seconds:.2f} s  {units / mux_seconds:,.0f} AU/s  "
        f"{megabytes / mux_seconds:.2f} MB/s"
    )
    print(
        f"demux: {demux_seconds:.2f} s  {units / demux_seconds:,.0f} AU/s  "
        f"{megabytes / demux_seconds:.2f} MB/s"
    )
    overhead(args.au_ms)


if __name__ == "__main__":
    main()
