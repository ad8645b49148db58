"""FBA samples in MP4: whole planes, several per sample, no start codes; the stream comes back."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.animation import FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, access_units, decode, encode
from mp4fba.systems.check import check
from mp4fba.systems.demux import read_mp4, samples
from mp4fba.systems.fba_samples import frame_samples, payload_bits, stream_of_samples
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import fba_stream
from mp4fba.systems.stream import ElementaryStream, Sample


def face(frames: int, seed: int, fps: float = 30.0) -> Track:
    rng = np.random.default_rng(seed)
    track = FaceTrack.empty(frames)
    track.mask[:, [3, 18, 47]] = True
    track.values[:, 3] = np.cumsum(rng.integers(-30, 31, frames))
    track.values[:, 18] = rng.integers(-100, 100, frames)
    track.values[:, 47] = 7 * np.arange(frames)
    return Track(fps, face=track)


def stream(frames: int = 90, seed: int = 0, **settings: object) -> bytes:
    return encode(face(frames, seed), EncoderSettings(**settings))  # type: ignore[arg-type]


@settings(max_examples=25, deadline=None)
@given(
    frames=st.integers(1, 80),
    seed=st.integers(0, 99),
    au_ms=st.sampled_from([0, 40, 500, 2000, 5000]),
    start_codes=st.booleans(),
    intra_period=st.sampled_from([0, 7, 30]),
)
def test_the_exact_stream_comes_back(
    frames: int, seed: int, au_ms: int, start_codes: bool, intra_period: int
) -> None:
    data = stream(frames, seed, start_codes=start_codes, intra_period=intra_period)
    es = fba_stream(data, au_ms=au_ms)
    mp4 = read_mp4(mux_bytes([es])[0])
    back = [s.data for s in samples(mp4, mp4.tracks[0])]
    assert stream_of_samples(back, start_codes=start_codes).data == data
    other = stream(frames, seed, start_codes=not start_codes, intra_period=intra_period)
    assert stream_of_samples(back, start_codes=not start_codes).data == other
    assert check(mux_bytes([es])[0], "x.mp4") == []


def test_samples_hold_whole_planes_of_at_most_au_ms_and_begin_at_i_planes() -> None:
    data = stream(300, intra_period=60)  # 10 s at 30 fps, an I plane every 2 s
    framing = frame_samples(data, 500)
    frames = decode(data).frames
    assert [s.frames for s in framing.samples] == [15] * 20
    assert [s.is_sync for s in framing.samples] == [True, False, False, False] * 5
    assert all(b"\x00\x00\x01" not in s.data for s in framing.samples)
    times = [s.time_ms for s in framing.samples]
    assert times == [frames[15 * i].pts_ms for i in range(20)]
    es = fba_stream(data, au_ms=500)
    assert es.timescale == 30000 and es.samples[1].dts_ms == 500
    assert [s.is_sync for s in es.samples] == [s.is_sync for s in framing.samples]


def test_an_i_plane_starts_a_new_sample_early() -> None:
    data = stream(40, intra_period=25)
    assert [s.frames for s in frame_samples(data, 500).samples] == [15, 10, 15]
    assert [s.frames for s in frame_samples(data, 0).samples] == [1] * 40


def test_the_stuffing_ends_at_the_last_zero_bit() -> None:
    assert payload_bits(b"\x80\x7f") == 8  # aligned: a whole byte of stuffing
    assert payload_bits(b"\xa3") == 5  # 10100 | 011
    assert payload_bits(b"\xa7") == 4  # 1010 | 0111
    assert payload_bits(b"\xfe") == 7  # 1111111 | 0
    with pytest.raises(Mp4fbaError, match="0xFF"):
        payload_bits(b"\x12\xff", 3)
    with pytest.raises(Mp4fbaError, match="empty"):
        payload_bits(b"")


def test_files_with_one_plane_per_sample_and_start_codes_still_read() -> None:
    """The earlier layout: samples tile the .fba file, start codes inside."""
    data = stream(45, intra_period=15, start_codes=True)
    units = access_units(data)
    tiled = [
        Sample(
            data[u.offset : u.offset + u.size] if i + 1 < len(units) else data[u.offset :],
            round(u.time_ms * 0.03) * 100 / 3,
            None,
            u.is_intra,
        )
        for i, u in enumerate(units)
    ]
    config = fba_stream(data).decoder_specific_info
    file = mux_bytes([ElementaryStream("fba", config, tiled, timescale=30000)])[0]
    mp4 = read_mp4(file)
    joined = stream_of_samples([s.data for s in samples(mp4, mp4.tracks[0])])
    assert joined.tiled and joined.data == data
    assert check(file, "x.mp4") == []


def test_a_stream_in_neither_layout_gets_a_note() -> None:
    data = stream(10) + b"\x00"  # a byte after the end code
    notes: list[str] = []
    es = fba_stream(data, notes=notes)
    assert len(notes) == 1 and "not these exact bytes" in notes[0]
    back = stream_of_samples([s.data for s in es.samples]).data
    assert back == data[:-1]


def test_the_fba_track_costs_little_over_the_stream() -> None:
    """One minute at 30 fps and about the paper's 2.3 kbit/s face rate, I planes every 2 s."""
    rng = np.random.default_rng(0)
    track = FaceTrack.empty(1800)
    track.mask[:, 3:9] = True
    track.values[:, 3:9] = np.cumsum(rng.integers(-30, 31, (1800, 6)), axis=0)
    data = encode(Track(30.0, face=track), EncoderSettings(intra_period=60))
    file, result = mux_bytes([fba_stream(data)])
    (cost,) = result.costs
    assert cost.stream_bytes == len(data) and cost.seconds == pytest.approx(60, abs=0.1)
    assert 2.2 < 8 * len(data) / 60_000 < 2.5
    assert 0 < cost.overhead < 0.05  # type: ignore[operator]
    assert "over the elementary stream" in result.overhead_lines()[0]
    assert read_mp4(file).tracks[0].layout.chunk_count == 1  # nothing to interleave with


def test_a_negative_au_ms_is_refused() -> None:
    with pytest.raises(Mp4fbaError, match="negative"):
        frame_samples(stream(5), -1)
