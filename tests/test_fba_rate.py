"""Time as exact ticks: the FBA header fields <-> rate (mp4fba.fba.rate), and 29.97 frames/s
streams that stay exact from the encoder to the MP4 over long runs."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mp4fba.animation import FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, access_units, decode, encode, stream_header
from mp4fba.fba.rate import (
    FrameRate,
    fba_frame_rate,
    frame_rate_of,
    media_timescale,
    ticks,
)
from mp4fba.systems.demux import read_mp4
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import fba_stream

NTSC_FPS = Fraction(30000, 1001)


def _face_track(frames: int, fps: float) -> Track:
    face = FaceTrack.empty(frames)
    face.mask[:, 3] = True  # open_jaw, moving
    face.values[:, 3] = np.arange(frames) % 50
    return Track(fps, face=face)


@pytest.fixture(scope="module")
def long_ntsc_stream() -> bytes:
    """10,000 frames at 30000/1001 frames/s, one access unit per frame."""
    return encode(_face_track(10_000, 30000 / 1001), EncoderSettings(start_codes=True))


def test_the_header_fields_and_their_rates() -> None:
    assert frame_rate_of(29.97) == FrameRate(30, 0, 1)
    assert frame_rate_of(30000 / 1001) == FrameRate(30, 0, 1)
    assert frame_rate_of(23.976) == FrameRate(24, 0, 1)
    assert frame_rate_of(25) == FrameRate(25, 0, 0)
    assert frame_rate_of(12.5) == FrameRate(12, 8, 0)
    assert frame_rate_of(33.3) == FrameRate(33, 5, 0)
    assert FrameRate(30, 0, 1).exact == NTSC_FPS
    assert FrameRate(30, 0, 1).frame_duration == Fraction(1001, 30000)
    assert FrameRate(33, 5, 0).timescale == 533_000
    assert fba_frame_rate(29.97) == (30000 / 1001, 1)
    assert fba_frame_rate(33.3) == (33 + 5 / 16, 0)
    for bad in (0, -1, float("nan"), float("inf"), 1 / 64):
        with pytest.raises(Mp4fbaError):
            frame_rate_of(bad)


@given(st.integers(0, 255), st.integers(0, 15), st.integers(0, 1), st.integers(0, 1 << 20))
def test_every_frame_time_is_whole_at_the_fields_timescale(
    rate: int, sixteenths: int, offset: int, frame: int
) -> None:
    fields = FrameRate(rate, sixteenths, offset)
    if not fields.sixteenths:
        return
    time = frame * fields.frame_duration
    assert ticks(time, fields.timescale) >= 0  # raises if not a whole number of ticks
    assert ticks(time, media_timescale([fields.frame_duration])) >= 0


def test_media_timescale_prefers_the_usual_ones() -> None:
    assert media_timescale([Fraction(k, 25) for k in range(100)]) == 1000
    assert media_timescale([Fraction(1001 * k, 30000) for k in range(100)]) == 30000
    assert media_timescale([Fraction(16 * k, 533) for k in range(10)]) == 533_000
    with pytest.raises(Mp4fbaError, match="whole number of ticks"):
        ticks(Fraction(1, 3), 1000)


def test_encode_of_a_29_97_track_decodes_at_29_97() -> None:
    data = encode(_face_track(30, 30000 / 1001))
    decoded = decode(data)
    first = decoded.frames[0]
    assert (first.frame_rate, first.seconds, first.frequency_offset) == (30, 0, 1)
    assert decoded.track.fps == pytest.approx(30000 / 1001, rel=1e-12)


def test_a_long_29_97_stream_keeps_exact_times(long_ntsc_stream: bytes) -> None:
    units = access_units(long_ntsc_stream)
    assert len(units) == 10_000
    assert [u.time for u in units[-2:]] == [
        Fraction(1001 * 9998, 30000),
        Fraction(1001 * 9999, 30000),
    ]
    assert stream_header(long_ntsc_stream).duration == Fraction(1001 * 10_000, 30000)


def test_a_long_29_97_stream_muxes_exactly_at_30000(long_ntsc_stream: bytes) -> None:
    stream = fba_stream(long_ntsc_stream)
    assert stream.timescale == 30000
    data, _result = mux_bytes([stream])
    [track] = read_mp4(data).tracks
    assert track.timescale == 30000
    # samples of whole frames (--au-ms): each starts on a frame, exactly
    deltas = np.diff(track.layout.dts)
    assert len(deltas) > 100 and {int(d) % 1001 for d in deltas} == {0}
    assert int(track.layout.dts[-1]) + track.layout.last_duration == 10_000 * 1001
