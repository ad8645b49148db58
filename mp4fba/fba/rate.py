"""The frame rate an FBA stream carries: its plane header fields <-> frames per second, and
the exact times that follow from it.

An I plane codes frame_rate (8 bits) + seconds/16 (4 bits), times 1000/1001 when
frequency_offset is set (ISO/IEC 14496-2, fba_object_plane_header). So one frame lasts
16/(16*frame_rate + seconds) s, or 16*1001/((16*frame_rate + seconds)*1000) s: at a timescale
of (16*frame_rate + seconds)*1000 ticks per second every FBA timestamp is a whole number of
ticks. Times are exact fractions of a second here (`fractions.Fraction`); floats appear only
where something is shown or rendered.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction

from mp4fba.errors import Mp4fbaError

NTSC = Fraction(1000, 1001)  # the frequency_offset factor
# media timescales tried first, in this order (an MP4 reader expects these); a stream whose
# times none of them holds exactly gets the timescale its own rates need
# 22050 and 16000: espeak-ng's sample rates, which time spoken TTSI sentences exactly
USUAL_TIMESCALES = (1000, 30000, 90000, 24000, 25000, 48000, 22050, 16000, 44100, 600000)
MAX_TIMESCALE = (1 << 32) - 1  # mdhd timescale is 32 bits


@dataclass(frozen=True)
class FrameRate:
    """The three rate fields of an FBA I plane header."""

    frame_rate: int  # 0..255
    seconds: int  # 0..15 sixteenths of a frame per second
    frequency_offset: int  # 1: the rate times 1000/1001

    def __post_init__(self) -> None:
        if not 0 <= self.frame_rate <= 255:
            raise Mp4fbaError(f"frame_rate must be 0..255 (8 bits), not {self.frame_rate}")
        if not 0 <= self.seconds <= 15:
            raise Mp4fbaError(f"the seconds field must be 0..15 (4 bits), not {self.seconds}")
        if self.frequency_offset not in (0, 1):
            raise Mp4fbaError("frequency_offset is one bit: 0 or 1")

    @property
    def sixteenths(self) -> int:
        """16 * frame_rate + seconds: the rate in sixteenths of a frame per second."""
        return 16 * self.frame_rate + self.seconds

    @property
    def exact(self) -> Fraction:
        """Frames per second, exactly (0 when both fields are 0)."""
        rate = Fraction(self.sixteenths, 16)
        return rate * NTSC if self.frequency_offset else rate

    @property
    def fps(self) -> float:
        """Frames per second as a float, for display and rendering."""
        return float(self.exact)

    @property
    def frame_duration(self) -> Fraction:
        """Seconds per frame, exactly."""
        if not self.sixteenths:
            raise Mp4fbaError("frame_rate and seconds are both 0: a frame rate of 0")
        return 1 / self.exact

    @property
    def timescale(self) -> int:
        """(16*frame_rate + seconds)*1000: ticks per second in which every frame time is whole."""
        return self.sixteenths * 1000


def frame_rate_of(fps: float | Fraction) -> FrameRate:
    """The header fields of the codable rate nearest to `fps`.

    A rate within 1e-3 of N x 1000/1001 (29.97, 23.976, 59.94) but not of a whole number
    becomes frame_rate N with frequency_offset 1; any other rounds to sixteenths (12.5 stays
    12.5, 33.3 becomes 33 + 5/16), halves up.
    """
    value = float(fps)
    if not (value > 0 and math.isfinite(value)):
        raise Mp4fbaError(f"the frame rate must be a positive number, not {fps}")
    ntsc = value * 1001 / 1000
    if abs(ntsc - round(ntsc)) < 1e-3 and abs(value - round(value)) > 1e-3 and round(ntsc) <= 255:
        return FrameRate(round(ntsc), 0, 1)
    return sixteenths_rate(value)


def sixteenths_rate(fps: float) -> FrameRate:
    """`fps` rounded to sixteenths of a frame per second (halves up), frequency_offset 0."""
    if not (fps > 0 and math.isfinite(fps)):
        raise Mp4fbaError(f"the frame rate must be a positive number, not {fps}")
    sixteenths = math.floor(float(fps) * 16 + 0.5)
    if sixteenths > 16 * 255 + 15:
        raise Mp4fbaError(f"{fps} frames/s does not fit the 8-bit frame_rate field (at most 255)")
    if sixteenths == 0:
        raise Mp4fbaError(
            f"{fps} frames/s codes as frame_rate 0 and seconds 0, a rate of 0: "
            "give a frame rate of at least 1/16 frame/s"
        )
    return FrameRate(sixteenths // 16, sixteenths % 16, 0)


def fba_frame_rate(fps: float) -> tuple[float, int]:
    """The rate an FBA stream can carry nearest to `fps` (as a float), and its
    frequency_offset bit: 29.97 -> (30 x 1000/1001, 1), 33.3 -> (33 + 5/16, 0)."""
    rate = frame_rate_of(fps)
    return rate.fps, rate.frequency_offset


def media_timescale(times: Iterable[Fraction]) -> int:
    """A timescale in which every time (in seconds) is a whole number of ticks: the first of
    USUAL_TIMESCALES that does, else the least one that holds them and 1 ms."""
    needed = 1
    for time in times:
        needed = math.lcm(needed, Fraction(time).denominator)
    for scale in USUAL_TIMESCALES:
        if scale % needed == 0:
            return scale
    scale = math.lcm(needed, 1000)
    if scale > MAX_TIMESCALE:
        raise Mp4fbaError(
            f"the stream's frame rates need a timescale of {scale} ticks per "
            "second, more than an MP4 track holds (32 bits)"
        )
    return scale


def ticks(time: Fraction, timescale: int) -> int:
    """`time` (seconds) in ticks of `timescale`; it must be a whole number of them."""
    exact = Fraction(time) * timescale
    if exact.denominator != 1:
        raise Mp4fbaError(f"{float(time)} s is not a whole number of ticks at {timescale}/s")
    return exact.numerator
