"""Malformed FBA streams end in Mp4fbaError with a bit offset: no other exception, no hang."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.check import check


def bits_of(data: bytes) -> str:
    return "".join(f"{b:08b}" for b in data)


def bytes_of(bits: str) -> bytes:
    bits += "0" * (-len(bits) % 8)
    return int(bits, 2).to_bytes(len(bits) // 8, "big")


def sample_stream() -> bytes:
    """FAP 1 and 2, low-level FAPs and BAPs, a mask change: every kind of field."""
    n = 6
    rng = np.random.default_rng(3)
    face = FaceTrack.empty(n)
    face.mask[:, [0, 1, 2, 5, 30, 67]] = True
    face.mask[3:, 40] = True
    face.values[:] = np.where(face.mask, rng.integers(-500, 500, (n, 68)), 0)
    face.values[:, :2] = 0
    face.viseme[:] = [[3, 7, 40, 1]] * n
    face.expression[:] = [[1, 30, 4, 10, 0, 1]] * n
    body = BodyTrack.empty(n)
    body.mask[:, [0, 50, 185, 200]] = True
    body.values[:] = np.where(body.mask, rng.integers(-1500, 1500, (n, 296)), 0)
    return encode(Track(25.0, face=face, body=body), EncoderSettings(fap_quant=2, bap_quant=3))


def expect_error(data: bytes) -> Mp4fbaError:
    with pytest.raises(Mp4fbaError) as error:
        decode(data)
    assert error.value.bit is not None, str(error.value)
    return error.value


def test_sample_stream_decodes():
    assert len(decode(sample_stream()).frames) == 6


def test_every_truncation_is_an_error():
    data = sample_stream()
    for size in range(len(data)):
        expect_error(data[:size])


def test_wrong_start_code():
    data = sample_stream()
    error = expect_error(b"\x00\x00\x01\xb6" + data[4:])
    assert error.bit == 0 and "0x000001BA" in error.message


def test_bad_marker_bit_names_its_offset():
    data = shared_path("refstreams", "vreng_eyes__fq04.fba").read_bytes()
    bits = bits_of(data)
    assert bits[56] == "1"  # marker bit of FAP group 1
    error = expect_error(bytes_of(bits[:56] + "0" + bits[57:]))
    assert error.bit == 56 and "marker_bit" in error.message
    # a marker bit inside the range lists
    assert bits[104] == "1"
    error = expect_error(bytes_of(bits[:104] + "0" + bits[105:]))
    assert error.bit == 104


def test_bad_stuffing_before_the_end_code():
    data = shared_path("refstreams", "vreng_yes__bq04.fba").read_bytes()
    bits = bits_of(data)
    last = decode(data).frames[-1]
    start, end = last.bit_offset + last.bit_length, len(bits) - 32
    assert (start, end) == (549, 552)  # README §3.14: the end code starts at bit 552
    assert bits[start:end] == "011" and bits[end:] == f"{0x1B1:032b}"
    for wrong in ("001", "111"):
        error = expect_error(bytes_of(bits[:start] + wrong + bits[end:]))
        assert error.bit == start and "stuffing" in error.message
    # '010' starts a BAP P plane that parses into the end code: the error comes later
    error = expect_error(bytes_of(bits[:start] + "010" + bits[end:]))
    assert error.bit is not None and error.bit > start


def test_missing_end_code():
    data = sample_stream()
    error = expect_error(data[:-4] + b"\xff\xff\xff\xff")
    assert error.bit is not None


def test_bap_mask_type_2_is_an_error_and_fap_type_2_is_accepted():
    face = FaceTrack.empty(2)
    face.mask[:, [18, 20]] = True  # group 3 (FAPs 19..30): type 1
    face.values[:, 18] = [10, 20]
    data = encode(Track(25.0, face=face))
    bits = bits_of(data)
    # header: 32 start + 19 + 5 fap_quant; groups 1, 2 = 3 bits each; group 3 marker at 62
    assert bits[62:65] == "101"
    as_type_2 = bytes_of(bits[:63] + "10" + bits[65:])
    decoded = decode(as_type_2)
    assert decoded.track.face is not None and decoded.track.face.equals(decode(data).track.face)
    body = BodyTrack.empty(1)
    body.mask[0, 1] = True
    bdata = encode(Track(10.0, body=body))
    bbits = bits_of(bdata)
    # 32 + 19 + 5 bap_quant: group 1 marker at 56, type at 57..58
    assert bbits[56:59] == "101"
    error = expect_error(bytes_of(bbits[:57] + "10" + bbits[59:]))
    assert error.bit == 57 and "bap_mask_type" in error.message


def test_dct_coding_type_is_a_clear_error():
    face = FaceTrack.empty(1)
    face.mask[0, 2] = True
    bits = bits_of(encode(Track(25.0, face=face)))
    # after 10 group fields (group 2 is type 1 with 16 mask bits): gender, coding_type
    at = 32 + 19 + 5 + 3 + (3 + 16) + 8 * 3
    assert bits[at : at + 2] == "00"
    error = expect_error(bytes_of(bits[: at + 1] + "1" + bits[at + 2 :]))
    assert error.bit == at + 1 and "DCT" in error.message and "not" in error.message


def test_stuffing_error_inside_a_segment():
    data = shared_path("refstreams", "xface_joy__fq31.fba").read_bytes()
    bits = bits_of(data)
    where = bits.find("0" * 22 + "1")
    # the one stuffed bit of this stream sits inside arithmetic-coded data
    error = expect_error(bytes_of(bits[: where + 22] + "0" + bits[where + 23 :]))
    assert error.bit is not None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=300), st.booleans())
def test_random_bytes(data, with_start_code):
    if with_start_code:
        data = b"\x00\x00\x01\xba" + data
    try:
        decode(data)
    except Mp4fbaError as error:
        assert error.bit is not None
    assert all(isinstance(p, Mp4fbaError) for p in check(data, "x.fba"))


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_random_bit_flips(data):
    stream = bytearray(sample_stream())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(stream) * 8 - 1))
        stream[i // 8] ^= 0x80 >> (i % 8)
    try:
        decode(bytes(stream))
    except Mp4fbaError as error:
        assert error.bit is not None


def test_check_reports_trailing_bytes_and_syntax_errors():
    data = sample_stream()
    assert check(data, "x.fba") == []
    problems = check(data + b"junk", "x.fba")
    assert len(problems) == 1 and "follow the end code" in problems[0].message
    problems = check(data[:-10], "x.fba")
    assert len(problems) == 1 and problems[0].bit is not None and problems[0].file == "x.fba"
