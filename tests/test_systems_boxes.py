"""ISO BMFF boxes: byte-exact round trips, unknown boxes kept, and malformed files refused."""

from __future__ import annotations

import struct
import subprocess
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.boxes import Box, build_box, make, read_boxes
from mp4fba.systems.check import check
from mp4fba.systems.configs import fba_decoder_specific_info, tts_audio_specific_config
from mp4fba.systems.demux import read_mp4
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.stream import ElementaryStream, Sample
from tests.conftest import need_tool

SEQUENCE = dict(
    TTS_Sequence_ID=0,
    Language_Code=0,
    Gender_Enable=False,
    Age_Enable=False,
    Speech_Rate_Enable=False,
    Prosody_Enable=False,
    Video_Enable=False,
    Lip_Shape_Enable=False,
    Trick_Mode_Enable=False,
)


def small_file() -> bytes:
    return mux_bytes(
        [
            ElementaryStream(
                "fba",
                fba_decoder_specific_info(),
                [Sample(bytes([i]) * (7 + i % 2), 40 * i, is_sync=i % 4 == 0) for i in range(12)],
            ),
            ElementaryStream("tts", tts_audio_specific_config(SEQUENCE), [Sample(b"hi", 100)]),
        ],
        compact_sizes=False,
    )[0]


def rebuilt(data: bytes) -> bytes:
    return b"".join(build_box(box) for box in read_boxes(data))


def test_our_file_rebuilds_byte_for_byte() -> None:
    data = small_file()
    assert rebuilt(data) == data
    assert check(data, "x.mp4", streams=False) == []  # the samples are not real FBA/TTSI


def test_a_file_written_by_ffmpeg_rebuilds_byte_for_byte(tmp_path) -> None:
    ffmpeg = need_tool("ffmpeg")
    target = tmp_path / "ff.mp4"
    subprocess.run(
        [
            ffmpeg,
            "-v",
            "error",
            "-f",
            "lavfi",
            "-i",
            "testsrc=size=32x32:rate=5",
            "-f",
            "lavfi",
            "-i",
            "sine=d=1",
            "-t",
            "1",
            "-c:v",
            "mpeg4",
            "-c:a",
            "aac",
            str(target),
        ],
        check=True,
        timeout=60,
    )
    data = target.read_bytes()
    boxes = read_boxes(data)
    assert b"".join(build_box(box) for box in boxes) == data
    moov = next(b for b in boxes if b.name == "moov")
    audio = moov.all("trak")[1]
    assert audio.find("mdia/minf/stbl/stsd/mp4a/esds").fields["ES"].ES_ID == 2
    assert moov.find("udta").first("meta").payload is not None  # unknown: kept as bytes
    mp4 = read_mp4(data)
    assert [t.handler for t in mp4.tracks] == ["vide", "soun"]


def test_unknown_boxes_64_bit_sizes_and_uuid_are_kept() -> None:
    custom = Box(b"uuid", payload=b"payload", usertype=bytes(range(16)))
    large = Box(b"free", payload=b"\0" * 5, large_size=True)
    unknown = make("abcd", payload=b"\x01\x02\x03")
    data = b"".join(build_box(b) for b in (custom, large, unknown))
    boxes = read_boxes(data)
    assert [(b.name, bytes(b.payload)) for b in boxes] == [
        ("uuid", b"payload"),
        ("free", b"\0" * 5),
        ("abcd", b"\x01\x02\x03"),
    ]
    assert boxes[0].usertype == bytes(range(16)) and boxes[1].large_size
    assert boxes[1].size == 16 + 5
    assert rebuilt(data) == data


def test_size_zero_runs_to_the_end() -> None:
    data = b"\0\0\0\x08free" + b"\0\0\0\0mdat" + b"xyz"
    boxes = read_boxes(data)
    assert boxes[1].name == "mdat" and bytes(boxes[1].payload) == b"xyz"


def errors_of(data: bytes) -> Mp4fbaError:
    with pytest.raises(Mp4fbaError) as caught:
        read_mp4(data)
    return caught.value


def test_truncated_file() -> None:
    data = small_file()
    error = errors_of(data[: len(data) - 3])
    assert error.path == "mdat" and error.byte is not None and "claims" in error.message


def replace_box(data: bytes, path: str, change) -> bytes:  # type: ignore[no-untyped-def]
    boxes = read_boxes(data)
    moov = next(b for b in boxes if b.name == "moov")
    change(moov.find(path))
    return b"".join(build_box(b) for b in boxes)


def test_box_size_beyond_its_parent() -> None:
    data = bytearray(small_file())
    at = data.find(b"stsd") - 4
    struct.pack_into(">I", data, at, 100000)
    error = errors_of(bytes(data))
    assert error.path == "moov/trak[1]/mdia/minf/stbl/stsd" and error.byte == at
    assert "parent" in error.message


def test_ten_thousand_deep_nesting() -> None:
    depth = 10_000
    data = b"".join(struct.pack(">I4s", 8 * (depth - k), b"moov") for k in range(depth))
    error = errors_of(data)
    assert "nest more than" in error.message and error.path.startswith("moov/moov/moov")
    unknown = b"".join(struct.pack(">I4s", 8 * (depth - k), b"zzzz") for k in range(depth))
    assert read_boxes(unknown)[0].size == len(unknown)  # unknown payloads are not recursed


def test_sample_tables_that_disagree() -> None:
    def more_in_stts(stts: Box) -> None:
        stts.fields["entries"]["sample_count"][0] += 1

    error = errors_of(replace_box(small_file(), "trak/mdia/minf/stbl/stts", more_in_stts))
    assert error.path == "moov/trak[1]/mdia/minf/stbl/stts" and "stsz" in error.message

    def fewer_in_stsc(stsc: Box) -> None:
        stsc.fields["entries"]["samples_per_chunk"][0] -= 1

    error = errors_of(replace_box(small_file(), "trak/mdia/minf/stbl/stsc", fewer_in_stsc))
    assert error.path.endswith("stbl/stsc")

    def sync_past_the_end(stss: Box) -> None:
        stss.fields["sample_number"][-1] = 99

    error = errors_of(replace_box(small_file(), "trak/mdia/minf/stbl/stss", sync_past_the_end))
    assert error.path.endswith("stbl/stss")


def test_chunk_offsets_past_the_end() -> None:
    def far(stco: Box) -> None:
        stco.fields["chunk_offset"][-1] = 10_000_000

    error = errors_of(replace_box(small_file(), "trak/mdia/minf/stbl/stco", far))
    assert error.path == "moov/trak[1]/mdia/minf/stbl/stco" and "past the end" in error.message


def test_four_gigabyte_claims_use_no_memory() -> None:
    tracemalloc.start()
    try:
        with pytest.raises(Mp4fbaError, match="claims 4294967296 bytes"):
            read_boxes(b"\0\0\0\x01mdat" + (1 << 32).to_bytes(8, "big") + b"abc")
        with pytest.raises(Mp4fbaError, match="claims"):
            read_boxes(b"\xff\xff\xff\xffmoov" + b"\0" * 16)
        raw = bytearray(small_file())
        at = raw.find(b"stsz") + 12  # FullBox, sample_size, then sample_count
        struct.pack_into(">I", raw, at, 0xFFFFFFFF)
        error = errors_of(bytes(raw))
        assert error.path.endswith("stbl/stsz") and "4294967295 entries" in error.message

        struct.pack_into(">II", raw, at - 4, 1, 0xFFFFFFFF)  # fixed 1-byte samples, 4 G of them
        error = errors_of(bytes(raw))
        assert "cannot fit" in error.message
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_damaged_files_raise_only_the_project_error(data: st.DataObject) -> None:
    raw = bytearray(small_file())
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    try:
        read_mp4(bytes(raw[:cut]))
    except Mp4fbaError as error:
        assert error.where
    problems = check(bytes(raw[:cut]), "damaged.mp4")
    assert all(isinstance(p, Mp4fbaError) for p in problems)


def test_co64_chunk_offsets_and_64_bit_mdat_header_are_read() -> None:
    from mp4fba.systems.boxes import box_header
    from mp4fba.systems.demux import samples

    data = small_file()
    boxes = read_boxes(data)
    moov = next(b for b in boxes if b.name == "moov")
    for trak in moov.all("trak"):
        stco = trak.find("mdia/minf/stbl/stco")
        stco.type = b"co64"
        stco.fields = {
            "entry_count": stco.fields["entry_count"],
            "chunk_offset": stco.fields["chunk_offset"].astype(">u8"),
        }
    shift = len(build_box(moov)) - moov.size + 8  # moov grows; the mdat header takes 16 bytes
    for trak in moov.all("trak"):
        trak.find("mdia/minf/stbl/co64").fields["chunk_offset"] += shift
    mdat = next(b for b in boxes if b.name == "mdat")
    head = box_header(b"mdat", len(mdat.payload), large=True)
    assert len(head) == 16 and head[:4] == b"\0\0\0\x01"
    rewritten = build_box(boxes[0]) + build_box(moov) + head + bytes(mdat.payload)
    before, after = read_mp4(data), read_mp4(rewritten)
    for old, new in zip(before.tracks, after.tracks):
        assert [s.data for s in samples(after, new)] == [s.data for s in samples(before, old)]
    assert box_header(b"mdat", 1 << 32)[:4] == b"\0\0\0\x01"  # over 4 GiB: largesize


def test_check_names_a_missing_iods_and_bad_mpod() -> None:
    data = mux_bytes(
        [
            ElementaryStream("bifs", b"\x18\x30", [Sample(b"\xc0", 0)]),
            ElementaryStream("fba", fba_decoder_specific_info(), [Sample(b"f", 0)]),
        ]
    )[0]
    raw = bytearray(data.replace(b"iods", b"free", 1))  # same size: offsets stay right
    at = raw.find(b"mpod") + 4
    raw[at : at + 4] = (7).to_bytes(4, "big")
    problems = check(bytes(raw), "x.mp4")
    messages = [p.message for p in problems]
    assert any("no 'iods'" in m for m in messages)
    assert any("'mpod' names track 7" in m for m in messages)
    assert all(p.path and p.path.startswith("moov") for p in problems)
