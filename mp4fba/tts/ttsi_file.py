"""The ``.ttsi`` file: a TTSI elementary stream (`mp4fba.tts.ttsi`) with its sentence times, in
this project's container (all integers big-endian)::

    "TTSI" | version u8 = 1 | config_size u16 | config (AudioSpecificConfig)
    | duration_ms f64 | sentence_count u32
    | sentence_count x ( time_ms f64 | au_size u32 | au (one TTS_Sentence) )

``time_ms`` is the composition time of the sentence from the start of the stream;
``duration_ms`` is the length of the whole stream (the end of the last sentence).
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import write_bytes_atomic
from mp4fba.tts.ttsi import TtsSentence, TtsSequence, decode_config, decode_sentence

FILE_MAGIC = b"TTSI"
FILE_VERSION = 1
MAX_AU_BYTES = 1 << 20  # far above the largest TTS_Sentence the widths allow (about 120 kB)
MAX_FILE_BYTES = 1 << 31


@dataclass
class TtsiStream:
    """A TTSI stream: AudioSpecificConfig bytes and (time in ms, TTS_Sentence AU) pairs."""

    config: bytes
    sentences: list[tuple[float, bytes]]
    duration_ms: float | None = None

    @property
    def sequence(self) -> TtsSequence:
        """The TTS_Sequence inside `config`."""
        return decode_config(self.config).sequence

    def decoded(self) -> list[tuple[float, TtsSentence]]:
        """Every sentence decoded, with its time."""
        return [(time, decode_sentence(au, self.config)) for time, au in self.sentences]


def _check_times(stream: TtsiStream) -> None:
    previous = 0.0
    for index, (time, _au) in enumerate(stream.sentences):
        if not (math.isfinite(time) and time >= previous):
            raise Mp4fbaError(
                f"sentence {index} has time {time} ms: times must be finite, "
                "at least 0 and never decrease"
            )
        previous = time
    if stream.duration_ms is not None and not (
        math.isfinite(stream.duration_ms) and stream.duration_ms >= previous
    ):
        raise Mp4fbaError(
            f"the stream duration {stream.duration_ms} ms ends before its last sentence"
        )


def format_ttsi(stream: TtsiStream) -> bytes:
    """The bytes of a .ttsi file holding `stream`."""
    _check_times(stream)
    if len(stream.config) > 0xFFFF:
        raise Mp4fbaError("the decoder config is longer than 65535 bytes")
    parts = [
        FILE_MAGIC,
        struct.pack(">BH", FILE_VERSION, len(stream.config)),
        stream.config,
        struct.pack(
            ">dI",
            math.nan if stream.duration_ms is None else stream.duration_ms,
            len(stream.sentences),
        ),
    ]
    for time, au in stream.sentences:
        if len(au) > MAX_AU_BYTES:
            raise Mp4fbaError(f"an access unit of {len(au)} bytes is larger than {MAX_AU_BYTES}")
        parts += [struct.pack(">dI", time, len(au)), au]
    return b"".join(parts)


def write_ttsi_file(path: str | os.PathLike[str], stream: TtsiStream) -> None:
    """Write `stream` as a .ttsi file (atomically)."""
    write_bytes_atomic(path, format_ttsi(stream))


class _Reader:
    def __init__(self, data: bytes) -> None:
        self.data, self.offset = data, 0

    def take(self, size: int, what: str) -> bytes:
        if size > len(self.data) - self.offset:
            raise Mp4fbaError(
                f"the file ends inside {what} ({size} bytes needed, "
                f"{len(self.data) - self.offset} left)",
                byte=self.offset,
            )
        chunk = self.data[self.offset : self.offset + size]
        self.offset += size
        return chunk

    def unpack(self, layout: str, what: str) -> tuple[Any, ...]:
        return struct.unpack(layout, self.take(struct.calcsize(layout), what))


def parse_ttsi(data: bytes) -> TtsiStream:
    """A TtsiStream from the bytes of a .ttsi file; its config and every AU are checked."""
    reader = _Reader(data)
    if reader.take(4, "the magic number") != FILE_MAGIC:
        raise Mp4fbaError("not a .ttsi file: it does not start with 'TTSI'", byte=0)
    version, config_size = reader.unpack(">BH", "the header")
    if version != FILE_VERSION:
        raise Mp4fbaError(
            f".ttsi version {version} is not known (this reads {FILE_VERSION})", byte=4
        )
    config_at = reader.offset
    config = reader.take(config_size, "the decoder config")
    try:
        decode_config(config)
    except Mp4fbaError as error:
        raise error.located(byte=config_at) from None
    duration, count = reader.unpack(">dI", "the header")
    if count * 12 > len(data) - reader.offset:
        raise Mp4fbaError(
            f"the file says it holds {count} sentences, more than its size allows",
            byte=reader.offset - 4,
        )
    sentences: list[tuple[float, bytes]] = []
    for index in range(count):
        time, size = reader.unpack(">dI", f"the header of sentence {index}")
        if size > MAX_AU_BYTES:
            raise Mp4fbaError(
                f"sentence {index} claims {size} bytes, more than {MAX_AU_BYTES}",
                byte=reader.offset - 4,
            )
        au_at = reader.offset
        au = reader.take(size, f"sentence {index}")
        try:
            decode_sentence(au, config)
        except Mp4fbaError as error:
            error.message = f"sentence {index}: {error.message}"
            if error.bit is not None:
                error.bit += 8 * au_at
            raise error.located(byte=au_at) from None
        sentences.append((time, au))
    if reader.offset != len(data):
        raise Mp4fbaError(
            f"{len(data) - reader.offset} bytes follow the last sentence", byte=reader.offset
        )
    stream = TtsiStream(config, sentences, None if math.isnan(duration) else duration)
    _check_times(stream)
    return stream


def read_ttsi_file(path: str | os.PathLike[str]) -> TtsiStream:
    """Read and check a .ttsi file."""
    try:
        size = os.stat(path).st_size
    except OSError as error:
        raise Mp4fbaError(f"cannot open the .ttsi file: {error.strerror}", file=str(path)) from None
    if size > MAX_FILE_BYTES:
        raise Mp4fbaError(f"the file is {size} bytes, more than {MAX_FILE_BYTES}", file=str(path))
    with open(path, "rb") as handle:
        data = handle.read()
    try:
        return parse_ttsi(data)
    except Mp4fbaError as error:
        raise error.located(file=str(path)) from None
