"""The FBA elementary stream (14496-2 face and body animation), predictive mode: encode, decode,
access units for MP4 and the stream facts a muxer needs."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.decoder import DEFAULT_FRAME_RATE, DecodedStream, FrameInfo, decode
from mp4fba.fba.rate import FrameRate

if TYPE_CHECKING:  # the encoder (and numpy with it) is imported when first used
    from mp4fba.animation import Track
    from mp4fba.fba.encoder import EncoderSettings


def __getattr__(name: str) -> Any:
    if name == "EncoderSettings":
        from mp4fba.fba.encoder import EncoderSettings

        return EncoderSettings
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def encode(track: Track, settings: EncoderSettings | None = None) -> bytes:
    """Code a track as an FBA elementary stream (bytes, start code to end code): with the
    reference encoder's choices, or (``settings.policy == "efficient"``) the cheapest stream
    within the error bound (`mp4fba.fba.efficient`)."""
    from mp4fba.fba.encoder import encode as encode_reference

    if settings is not None and settings.policy == "efficient":
        from mp4fba.fba.efficient import encode_efficient

        settings.validate()
        return encode_efficient(track, settings).data
    return encode_reference(track, settings)


__all__ = [
    "AccessUnit",
    "DecodedStream",
    "EncoderSettings",
    "FrameInfo",
    "StreamHeader",
    "access_units",
    "decode",
    "encode",
    "stream_header",
]


@dataclass(frozen=True)
class AccessUnit:
    """One MP4 sample of an FBA stream: bytes [offset, offset + size) of the stream."""

    offset: int
    size: int
    frame_index: int  # index of its first plane
    is_intra: bool
    time_ms: float
    time: Fraction = Fraction(0)  # time_ms exactly, in seconds


@dataclass(frozen=True)
class StreamHeader:
    """What a muxer needs to know about a stream without its frames."""

    fps: float  # true rate of the first I plane (frame_rate + seconds/16, x 1000/1001 if offset)
    paramset: int  # fba_paramset_mask of the first plane: 1 FAPs, 2 BAPs, 3 both
    frame_rate: int
    seconds: int
    frequency_offset: int
    frames: int
    duration_ms: float
    has_plane_start_codes: bool
    end_code_byte: int  # byte offset of the end code 0x000001B1
    duration: Fraction = Fraction(0)  # duration_ms exactly, in seconds


def access_units(data: bytes) -> list[AccessUnit]:
    """Split a stream into access units at its plane start codes (0x000001BB, byte aligned).

    The units tile bytes [0, end code): the first also holds the fba_object_start_code, each
    holds its plane start code, plane and the stuffing after it; the end code belongs to none.
    A stream without plane start codes (the reference layout, frames bit-contiguous) cannot be
    cut between frames: it gives ONE access unit spanning all its frames.
    """
    decoded = decode(data)
    end_byte = decoded.end_bit // 8
    frames = decoded.frames
    if not decoded.has_plane_start_codes:
        return [AccessUnit(0, end_byte, 0, frames[0].is_intra, frames[0].pts_ms, frames[0].pts)]
    starts = []
    for info in frames:
        if info.start_code_offset is None:
            raise Mp4fbaError(
                f"plane {info.index} has no plane start code while others have: the "
                "stream cannot be cut into access units",
                bit=info.bit_offset,
            )
        starts.append(info.start_code_offset // 8)
    starts[0] = 0
    bounds = starts + [end_byte]
    return [
        AccessUnit(
            bounds[i], bounds[i + 1] - bounds[i], info.index, info.is_intra, info.pts_ms, info.pts
        )
        for i, info in enumerate(frames)
    ]


def stream_header(data: bytes) -> StreamHeader:
    """Frame rate, paramset, frame count and layout of a stream (decodes it)."""
    decoded = decode(data)
    first = decoded.frames[0]
    last = decoded.frames[-1]
    fps = decoded.track.fps
    rate = FrameRate(last.frame_rate, last.seconds, last.frequency_offset)  # as last sent
    frame = rate.frame_duration if rate.sixteenths else 1 / Fraction(DEFAULT_FRAME_RATE)
    duration = last.pts + (last.skip + 1) * frame
    return StreamHeader(
        fps=fps,
        paramset=first.paramset,
        frame_rate=first.frame_rate,
        seconds=first.seconds,
        frequency_offset=first.frequency_offset,
        frames=len(decoded.frames),
        duration_ms=float(duration * 1000),
        has_plane_start_codes=decoded.has_plane_start_codes,
        end_code_byte=decoded.end_bit // 8,
        duration=duration,
    )
