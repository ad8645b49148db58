"""One rule turns an FBA track's samples back into a stream (systems.sources.fba_stream_of,
systems/fba_samples.py): our samples (whole planes, no start codes) joined bit by bit, or
samples that tile a .fba file (as other muxers and our earlier files write them) in order,
with the end code after them when the last one lacks it. demux, check, plot and the
compositor all use it."""

from __future__ import annotations

import json
from pathlib import Path

from mp4fba.animation import FaceTrack, Track
from mp4fba.compositor.sources import load_mp4
from mp4fba.fba import EncoderSettings, access_units, decode, encode
from mp4fba.plot import fba_stream_of_mp4
from mp4fba.systems.check import check
from mp4fba.systems.demux import read_mp4
from mp4fba.systems.fba_samples import stream_of_samples
from mp4fba.systems.mux import mux, mux_bytes
from mp4fba.systems.sources import extract, fba_stream, fba_stream_of
from mp4fba.systems.stream import Sample

END = b"\x00\x00\x01\xb1"
START = b"\x00\x00\x01\xba"


def _track() -> Track:
    face = FaceTrack.empty(12)
    face.mask[:, 3] = True
    face.values[:, 3] = range(0, 120, 10)
    return Track(25.0, face=face)


def _stream() -> bytes:
    return encode(_track(), EncoderSettings(start_codes=True))


def test_the_rule() -> None:
    assert fba_stream_of([START + b"ab", b"c" + END]) == START + b"abc" + END
    assert fba_stream_of([START + b"ab", b"c"]) == START + b"abc" + END
    assert fba_stream_of([]) == b""


def test_a_track_without_the_end_code_reads_the_same_everywhere(tmp_path: Path) -> None:
    data = _stream()
    stream = fba_stream(data)
    # as another muxer writes it: the .fba cut at its plane start codes, without the end code
    units = access_units(data)
    stream.samples = [
        Sample(
            data[u.offset : u.offset + u.size],
            float(u.time * 1000),
            float(u.time * 1000),
            u.is_intra,
        )
        for u in units
    ]
    assert not stream.samples[-1].data.endswith(END)
    mp4 = tmp_path / "no_end_code.mp4"
    mux([stream], mp4)
    assert fba_stream_of_mp4(mp4) == data
    assert check(mp4.read_bytes(), str(mp4)) == []
    written = extract(read_mp4(mp4.read_bytes()), tmp_path / "out")
    [fba] = [p for p in written if p.suffix == ".fba"]
    assert fba.read_bytes() == data
    assert (
        json.loads((tmp_path / "out" / "tracks.json").read_text())["tracks"][0]["file"] == fba.name
    )
    assert load_mp4(mp4).track.n_frames == decode(data).track.n_frames


def test_our_own_track_comes_back_byte_for_byte() -> None:
    data = _stream()
    mp4, _ = mux_bytes([fba_stream(data)])
    [track] = read_mp4(mp4).tracks
    assert track.kind == "fba"
    samples = [s.data for s in fba_stream(data).samples]
    assert not samples[-1].endswith(END)  # the sample table frames them: no codes inside
    assert stream_of_samples(samples, start_codes=True).data == data
    assert fba_stream_of(samples) == encode(_track(), EncoderSettings())
