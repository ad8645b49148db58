"""The synthesized speech as an AAC-LC audio track (14496-3), for players without a TTSI decoder.

Encoding runs in-process through PyAV (FFmpeg's native AAC encoder, `aac_coder=fast`), one
`AacEncoder` per continuous audio stream: a file's speech, or a live session's speech and
silences. Each access unit is 1024 samples; sample times are the encoder's pts in samples of
the input rate (the media timescale). The encoder's priming frame (pts -1024) is dropped, so the
first access unit starts at 0 and the speech stays on the face's time base (docs/decisions.md).
"""

from __future__ import annotations

import io
import wave
from pathlib import Path
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind

FRAME_SAMPLES = 1024  # AAC-LC access unit (14496-3 §4.5.2.1, frameLengthFlag 0)
DEFAULT_BITRATE = 32000
MAX_WAV_BYTES = 1 << 30


def _av() -> Any:
    try:
        import av
    except ImportError:
        raise Mp4fbaError("the AAC speech track needs PyAV: pip install 'mp4fba[aac]'") from None
    return av


class AacEncoder:
    """A running AAC-LC encoder for int16 mono audio; `encode` returns the finished AUs."""

    def __init__(self, sample_rate: int, bitrate: int = DEFAULT_BITRATE) -> None:
        av = _av()
        if not 8000 <= sample_rate <= 96000:
            raise Mp4fbaError(f"an AAC track at {sample_rate} Hz is not supported (8..96 kHz)")
        self.sample_rate = sample_rate
        self._av = av
        codec = av.CodecContext.create("aac", "w")
        codec.sample_rate = sample_rate
        codec.layout = "mono"
        codec.format = "fltp"
        codec.bit_rate = bitrate
        codec.options = {"aac_coder": "fast"}
        codec.open()
        self._codec = codec
        self._pending = np.zeros(0, np.int16)
        self._fed = 0  # samples given to the encoder

    @property
    def config(self) -> bytes:
        """The AudioSpecificConfig (DecoderSpecificInfo of the track)."""
        return bytes(self._codec.extradata or b"")

    def _frame(self, samples: np.ndarray[Any, Any]) -> Any:
        frame = self._av.AudioFrame.from_ndarray(
            (samples.astype(np.float32) / 32768.0)[None, :], format="fltp", layout="mono"
        )
        frame.sample_rate = self.sample_rate
        frame.pts = self._fed
        self._fed += len(samples)
        return frame

    def _units(self, packets: Any) -> list[tuple[int, bytes]]:
        return [(int(p.pts), bytes(p)) for p in packets if p.pts is not None and p.pts >= 0]

    def encode(self, pcm: np.ndarray[Any, Any]) -> list[tuple[int, bytes]]:
        """Feed int16 samples; the AUs now complete, as (pts in samples, bytes)."""
        data = np.concatenate((self._pending, np.asarray(pcm, np.int16)))
        whole = len(data) - len(data) % FRAME_SAMPLES
        self._pending = data[whole:]
        out: list[tuple[int, bytes]] = []
        for start in range(0, whole, FRAME_SAMPLES):
            out += self._units(self._codec.encode(self._frame(data[start : start + FRAME_SAMPLES])))
        return out

    def flush(self) -> list[tuple[int, bytes]]:
        """The last AUs (the partial frame padded with silence)."""
        out: list[tuple[int, bytes]] = []
        if len(self._pending):
            padded = np.zeros(FRAME_SAMPLES, np.int16)
            padded[: len(self._pending)] = self._pending
            self._pending = np.zeros(0, np.int16)
            out += self._units(self._codec.encode(self._frame(padded)))
        return out + self._units(self._codec.encode(None))


def aac_samples(units: list[tuple[int, bytes]], sample_rate: int) -> list[Sample]:
    """AUs (pts in samples) as muxer samples, times in ms."""
    out = []
    for pts, data in units:
        ms: float = pts * 1000 / sample_rate
        out.append(Sample(data, int(ms) if ms == int(ms) else ms))
    return out


def aac_stream(
    pcm: np.ndarray[Any, Any],
    sample_rate: int,
    *,
    bitrate: int = DEFAULT_BITRATE,
    name: str = "mp4fba speech (AAC)",
) -> ElementaryStream:
    """The audio `pcm` (int16 mono) as an AAC track starting at 0."""
    encoder = AacEncoder(sample_rate, bitrate)
    units = encoder.encode(pcm) + encoder.flush()
    return ElementaryStream(
        StreamKind.AAC,
        encoder.config,
        aac_samples(units, sample_rate),
        timescale=sample_rate,
        last_duration_ms=FRAME_SAMPLES * 1000 / sample_rate,
        name=name,
    )


def read_wav(path: str | Path) -> tuple[np.ndarray[Any, Any], int]:
    """The samples (int16 mono) and rate of a 16-bit PCM WAV file."""
    try:
        data = Path(path).read_bytes()
        if len(data) > MAX_WAV_BYTES:
            raise Mp4fbaError(
                f"the WAV file is larger than {MAX_WAV_BYTES >> 20} MiB", file=str(path)
            )
        with wave.open(io.BytesIO(data)) as handle:
            if handle.getsampwidth() != 2 or handle.getnchannels() != 1:
                raise Mp4fbaError(
                    "the speech WAV must be 16-bit mono (as `mp4fba speak --wav` writes it)",
                    file=str(path),
                )
            rate = handle.getframerate()
            pcm = np.frombuffer(handle.readframes(handle.getnframes()), "<i2").astype(np.int16)
    except OSError as error:
        raise Mp4fbaError(f"cannot read the WAV file: {error.strerror}", file=str(path)) from None
    except (wave.Error, EOFError) as error:
        raise Mp4fbaError(f"not a readable WAV file: {error}", file=str(path)) from None
    return pcm, rate


def wav_stream(path: str | Path) -> ElementaryStream:
    """A speech WAV file as an AAC track."""
    pcm, rate = read_wav(path)
    try:
        return aac_stream(pcm, rate, name=f"speech from {Path(path).name} (AAC)")
    except Mp4fbaError as error:
        raise error.located(file=str(path)) from None
