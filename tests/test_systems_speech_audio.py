"""The speech as an AAC track: encoded in-process, on the face's time base, read by ffmpeg."""

from __future__ import annotations

import io
import shutil
import subprocess
import wave
from pathlib import Path

import numpy as np
import pytest

from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.systems.demux import read_mp4, streams
from mp4fba.systems.fragmenter import write_fragmented
from mp4fba.systems.mux import mux_bytes
from tests.test_systems_mux import fba, tts

pytest.importorskip("av")
from mp4fba.systems.speech_audio import FRAME_SAMPLES, AacEncoder, aac_stream

RATE = 22050
FFMPEG = shutil.which("ffmpeg")


def chirp(seconds: float = 1.5) -> np.ndarray:
    t = np.arange(int(seconds * RATE)) / RATE
    signal = np.sin(2 * np.pi * (200 + 300 * t) * t) * (t > 0.3) * 12000
    return signal.astype(np.int16)


def test_the_track_starts_at_zero_in_frames_of_1024_samples() -> None:
    stream = aac_stream(chirp(), RATE)
    assert stream.kind == "aac" and stream.timescale == RATE
    assert stream.decoder_specific_info[0] >> 3 == 2  # AudioSpecificConfig: AAC LC
    times = [round(s.dts_ms * RATE / 1000) for s in stream.samples]
    assert times[0] == 0 and set(np.diff(times)) == {FRAME_SAMPLES}
    assert len(times) * FRAME_SAMPLES >= len(chirp())


def test_feeding_in_pieces_gives_the_same_units_as_at_once() -> None:
    pcm = chirp()
    whole = AacEncoder(RATE)
    at_once = whole.encode(pcm) + whole.flush()
    pieces = AacEncoder(RATE)
    parts = []
    for start in range(0, len(pcm), 777):
        parts += pieces.encode(pcm[start : start + 777])
    assert parts + pieces.flush() == at_once


def test_plain_and_fragmented_files_keep_the_aac_track() -> None:
    given = [fba(40, 40, 0), tts(), aac_stream(chirp(), RATE)]
    plain = read_mp4(mux_bytes(given)[0])
    buffer = io.BytesIO()
    write_fragmented(given, buffer, fragment_ms=500)
    frag = read_mp4(buffer.getvalue())
    assert [t.kind for t in plain.tracks] == [t.kind for t in frag.tracks] == ["fba", "tts", "aac"]
    a, b = streams(plain)[2], streams(frag)[2]
    assert [(s.data, s.dts_ms) for s in a.samples] == [(s.data, s.dts_ms) for s in b.samples]
    entry = plain.tracks[2]
    assert (entry.handler, entry.sample_entry, entry.timescale) == ("soun", "mp4a", RATE)


@pytest.mark.skipif(FFMPEG is None, reason="ffmpeg is not installed")
def test_ffmpeg_decodes_the_speech_in_time_with_the_input(tmp_path: Path) -> None:
    pcm = chirp()
    wav = tmp_path / "speech.wav"
    with wave.open(str(wav), "wb") as handle:
        handle.setnchannels(1)
        handle.setsampwidth(2)
        handle.setframerate(RATE)
        handle.writeframes(pcm.tobytes())
    out = tmp_path / "speech.mp4"
    assert (
        main(
            [
                "mux",
                "--fba",
                _fba_file(tmp_path),
                "--audio",
                str(wav),
                "-o",
                str(out),
                "--fragment",
                "500",
            ]
        )
        == 0
    )
    decoded = np.frombuffer(
        subprocess.run(
            [
                FFMPEG,
                "-v",
                "error",
                "-i",
                str(out),
                "-map",
                "0:a:0",
                "-f",
                "s16le",
                "-ac",
                "1",
                "-",
            ],
            check=True,
            capture_output=True,
            timeout=60,
        ).stdout,
        "<i2",
    ).astype(np.float64)
    assert abs(len(decoded) - len(pcm)) < 2 * FRAME_SAMPLES
    window = slice(RATE // 2, RATE)  # inside the chirp
    lags = range(-FRAME_SAMPLES, FRAME_SAMPLES + 1, 8)
    scores = [
        float(
            np.dot(decoded[window.start + lag : window.stop + lag], pcm[window].astype(np.float64))
        )
        for lag in lags
    ]
    best = list(lags)[int(np.argmax(scores))]
    assert abs(best) <= 8  # no encoder delay left: the audio is on the face's time base


def _fba_file(folder: Path) -> str:
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.formats.fapfile import read_fap
    from tests.conftest import REPO

    path = folder / "joy.fba"
    track = read_fap(REPO / "examples" / "xface_joy.fap")
    path.write_bytes(encode(track, EncoderSettings(start_codes=True, intra_period=10)))
    return str(path)


def test_a_wav_that_is_not_16_bit_mono_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    wav = tmp_path / "stereo.wav"
    with wave.open(str(wav), "wb") as handle:
        handle.setnchannels(2)
        handle.setsampwidth(2)
        handle.setframerate(RATE)
        handle.writeframes(bytes(400))
    assert main(["mux", "--audio", str(wav), "-o", str(tmp_path / "x.mp4")]) != 0
    assert "16-bit mono" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()
    (tmp_path / "junk.wav").write_bytes(b"RIFF1234")
    with pytest.raises(Mp4fbaError, match="WAV"):
        from mp4fba.systems.speech_audio import wav_stream

        wav_stream(tmp_path / "junk.wav")
