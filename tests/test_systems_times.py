"""Times through the container: 'mvhd' and 'tkhd' agree, .ttsi times come back exactly,
29.97 frames/s is 30000/1001."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.compositor.video import Mp4Writer, ffmpeg_rate
from mp4fba.systems.configs import fba_decoder_specific_info, tts_audio_specific_config
from mp4fba.systems.demux import open_mp4, read_mp4, streams
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import tts_stream_of, write_streams
from mp4fba.systems.stream import ElementaryStream, Sample
from mp4fba.tts.espeak import synthesize
from mp4fba.tts.ttsi_file import format_ttsi, read_ttsi_file
from mp4fba.tts.ttsi_speech import ttsi_stream
from tests.test_systems_judges import tool

SEQUENCE = dict(Speech_Rate_Enable=True)  # the other TTS_Sequence fields at their defaults


@settings(max_examples=60, deadline=None)
@given(
    frames=st.integers(1, 2000),
    scale=st.sampled_from([30000, 25000, 22050, 1000]),
    delta=st.integers(1, 1001),
    last=st.integers(1, 3000),
    start=st.integers(0, 5),
)
def test_movie_and_track_durations_agree(
    frames: int, scale: int, delta: int, last: int, start: int
) -> None:
    ms = 1000 / scale
    fba = ElementaryStream(
        "fba",
        fba_decoder_specific_info(),
        [Sample(b"\xb0\x7f", start * 1000 + k * delta * ms) for k in range(frames)],
        timescale=scale,
        last_duration_ms=last * ms,
    )
    tts = ElementaryStream(
        "tts", tts_audio_specific_config(SEQUENCE), [Sample(b"x", 0)], last_duration_ms=7
    )
    mp4 = read_mp4(mux_bytes([fba, tts])[0])
    moov = mp4.boxes[1]
    tkhd = [int(t.find("tkhd").fields["duration"]) for t in moov.all("trak")]  # type: ignore
    assert int(moov.find("mvhd").fields["duration"]) == max(tkhd)  # type: ignore[union-attr]
    media_ms = start * 1000 + ((frames - 1) * delta + last) * 1000 / scale
    assert tkhd[0] == -(-round(media_ms * 1000) // 1000)  # rounded up, never short


def test_spoken_ttsi_times_and_duration_come_back_exactly(tmp_path: Path) -> None:
    speech = synthesize("Hello there. This is the second sentence, and a third one follows. Bye.")
    stream = ttsi_stream(speech)
    assert len(stream.sentences) == 3
    assert any(t != round(t) for t, _ in stream.sentences[1:])  # not whole milliseconds
    original = format_ttsi(stream)
    mp4 = read_mp4(mux_bytes([tts_stream_of(stream)])[0])
    assert mp4.tracks[0].timescale == speech.sample_rate
    (path,) = [p for p in write_streams(mp4, streams(mp4), tmp_path) if p.suffix == ".ttsi"]
    back = read_ttsi_file(path)
    assert back.sentences == stream.sentences and back.duration_ms == stream.duration_ms
    assert path.read_bytes() == original


def test_ntsc_rates_are_exact_fractions() -> None:
    assert ffmpeg_rate(29.97) == "30000/1001" and ffmpeg_rate(30000 / 1001) == "30000/1001"
    assert ffmpeg_rate(59.94) == "60000/1001" and ffmpeg_rate(23.976) == "24000/1001"
    assert ffmpeg_rate(30) == "30/1" and ffmpeg_rate(12.5) == "25/2"


def test_a_29_97_video_says_30000_over_1001(tmp_path: Path) -> None:
    target = tmp_path / "v.mp4"
    writer = Mp4Writer(target, (32, 24), 29.97)
    for shade in range(4):
        writer.write(np.full((24, 32, 3), 60 * shade, np.uint8))
    writer.close()
    run = subprocess.run(
        [
            tool("ffprobe"),
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=r_frame_rate",
            "-of",
            "csv=p=0",
            str(target),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.stdout.strip() == "30000/1001"
    assert open_mp4(target).tracks  # our reader takes ffmpeg's file too
