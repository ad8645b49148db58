"""The decoder behaviours docs/decisions.md records for what the sources leave open."""

from __future__ import annotations

import random

import numpy as np
import pytest
from conftest import require_compiled_coder

from mp4fba.animation import FaceTrack, Track
from mp4fba.bits import BitWriter
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba import syntax as S
from mp4fba.fba.arith import AdaptiveModel, PartModels, decode_segment, encode_segment
from mp4fba.fba.dectxt import format_dec_txt
from mp4fba.fba.layout import DEFAULT_FAP_I_RANGE, DEFAULT_FAP_P_RANGE


def bits_of(data: bytes) -> str:
    return "".join(f"{b:08b}" for b in data)


def finish(bits: str) -> bytes:
    """Add next_start_code() stuffing and the end code, then pack."""
    n = 8 - len(bits) % 8
    bits += "0" + "1" * (n - 1) + f"{S.END_CODE:032b}"
    return int(bits, 2).to_bytes(len(bits) // 8, "big")


def face_stream(n: int = 4, settings: EncoderSettings | None = None) -> tuple[Track, bytes]:
    face = FaceTrack.empty(n)
    face.mask[:, [2, 18]] = True
    face.values[:, 2] = np.arange(n) * 40
    face.values[:, 18] = -np.arange(n) * 4
    track = Track(10.0, face=face)
    return track, encode(track, settings or EncoderSettings())


def frames_bits(data: bytes) -> tuple[str, list]:
    decoded = decode(data)
    bits = bits_of(data)
    return bits, decoded.frames


def test_time_code_and_skip():
    _, data = face_stream()
    bits, frames = frames_bits(data)
    header = bits[32:51]
    assert header[-2:] == "00"  # is_time_code 0, skip_frames 0
    time_code = f"{1:05b}{2:06b}1{3:06b}"  # 01:02:03
    new_header = header[:-2] + "1" + time_code + "1" + "1111" + "0010"  # skip 15 + 2 = 17
    end = frames[-1].bit_offset + frames[-1].bit_length
    stream = finish(bits[:32] + new_header + bits[51:end])
    decoded = decode(stream)
    f0, f1 = decoded.frames[0], decoded.frames[1]
    assert f0.time_code == (1, 2, 3) and f0.skip == 17
    assert f0.pts_ms == 3723000.0 and f0.ref_pts == 3723000
    # the skipped frames follow the plane that carries the skip
    assert f1.number == 18 and f1.pts_ms == pytest.approx(3723000.0 + 18 * 100)
    assert decoded.track.frame_numbers is not None and decoded.track.frame_numbers[:2].tolist() == [
        0,
        18,
    ]
    assert "FRAME 18 intra=0" in format_dec_txt(decoded, "x.fba")
    # a time code marker bit that is 0
    broken = finish(bits[:32] + header[:-2] + "1" + f"{1:05b}{2:06b}0{3:06b}" + "0" + bits[51:end])
    with pytest.raises(Mp4fbaError, match="marker_bit") as error:
        decode(broken)
    assert error.value.bit == 32 + 17 + 1 + 11


def test_no_frame_rate_sent_means_30_fps():
    _, data = face_stream()
    bits, frames = frames_bits(data)
    header = bits[32:51]
    assert header[3] == "1"
    end = frames[-1].bit_offset + frames[-1].bit_length
    stream = finish(bits[:32] + header[:3] + "0" + header[17:] + bits[51:end])
    decoded = decode(stream)
    assert decoded.track.fps == 30.0
    assert [f.pts_ms for f in decoded.frames[:3]] == pytest.approx([0, 1000 / 30, 2000 / 30])
    assert decoded.frames[0].frame_rate == 30


def test_ranges_not_sent_use_the_table_defaults():
    assert DEFAULT_FAP_I_RANGE[3] == 18 and DEFAULT_FAP_P_RANGE[3] == 6  # open_jaw 1080 / 360
    assert DEFAULT_FAP_I_RANGE[19] == -(-1860 // 60) or DEFAULT_FAP_I_RANGE[19] >= 1
    # write an I frame with the is_*_new_* flags 0 by hand: FAP 3 only, fap_quant 1
    sink = BitWriter()
    sink.write(S.FBA_OBJECT_START_CODE, 32)
    sink.write_bitbytes(
        S.fba_object_plane_header.build(
            {
                "is_intra": 1,
                "fba_paramset_mask": 1,
                "temporal": {
                    "is_frame_rate": 1,
                    "frame_rate": {"frame_rate": 25, "seconds": 0, "frequency_offset": 0},
                    "is_time_code": 0,
                    "time_code": None,
                },
                "skip_frames": 0,
                "number_of_frames_to_skip": None,
            }
        )
    )
    head = {
        "fap_quant": 1,
        "suggested_gender": 0,
        "coding_type": 0,
        "flags": {name: 0 for name in S.RANGE_LISTS},
    }
    mask = np.zeros(68, bool)
    mask[2] = True
    for g, group in enumerate(S.FAP_GROUPS):
        bits = S.group_mask_bits(mask, group)
        kind = S.mask_type_of(bits, len(group))
        head[f"group{g + 1}"] = {
            "marker_bit": 1,
            "fap_mask_type": kind,
            "fap_group_mask": bits if kind == 1 else None,
        }
    sink.write_bitbytes(S.fap_intra_header.build(head))
    # default I range of open_jaw: v = 18, so L = 1080 at fap_quant 1: value 400 = level 100
    # (step 4) is symbol 1180 of 2161
    encode_segment(sink, [1180], [2161], adapt=False)
    stream = finish("".join(f"{b:08b}" for b in sink.getvalue())[: sink.tell()])
    decoded = decode(stream)
    assert decoded.track.face is not None and decoded.track.face.values[0, 2] == 400


def find_segment_ending_in_zeros(min_zeros: int) -> list[int]:
    rng = random.Random(11)
    for _ in range(20000):
        symbols = [rng.randrange(3721) for _ in range(rng.randint(1, 3))]
        sink = BitWriter()
        encode_segment(sink, symbols, [3721] * len(symbols), adapt=False)
        bits = "".join(f"{b:08b}" for b in sink.getvalue())[: sink.tell()]
        if len(bits) - len(bits.rstrip("0")) >= min_zeros:
            return symbols
    raise AssertionError("no such segment found")


@pytest.mark.parametrize("fast", [False, True])
def test_stuffing_in_the_look_ahead_does_not_move_the_segment_end(fast):
    if fast:
        require_compiled_coder()
    symbols = find_segment_ending_in_zeros(8)
    sink = BitWriter()
    encode_segment(sink, symbols, [3721] * len(symbols), adapt=False)
    seg_bits = "".join(f"{b:08b}" for b in sink.getvalue())[: sink.tell()]
    # the fixed bits after it are zeros: the look-ahead sees 22 zeros and a '0' where a stuffed
    # '1' would be; the reference's raw rewind would still land right here, but only by luck
    bits = seg_bits + "0" * 16 + "1" * 8
    data = (
        int(bits, 2).to_bytes(len(bits) // 8, "big")
        if len(bits) % 8 == 0
        else int(bits + "0" * (-len(bits) % 8), 2).to_bytes((len(bits) + 7) // 8, "big")
    )
    padded = data + bytes(16)
    models = PartModels([[3721] * len(symbols)], [0], adaptive=False, fast=fast)
    got, _, end = models.decode(padded, len(bits), 0)
    assert [int(s) for s in got[0]] == symbols and end == len(seg_bits)
    got2, end2 = decode_segment(padded, len(bits), 0, [3721] * len(symbols), False)
    assert got2 == symbols and end2 == len(seg_bits)


def test_p_models_adapt_and_halve_in_long_streams():
    """A 3-symbol P model over 20000 frames passes the 16383 total: decode stays in step."""
    face = FaceTrack.empty(2)
    rng = np.random.default_rng(5)
    n = 20000
    face = FaceTrack.empty(n)
    face.mask[:, 10] = True
    face.values[:, 10] = np.cumsum(rng.integers(-1, 2, n)) * 2  # FAP 11, QP 2
    track = Track(25.0, face=face)
    s = EncoderSettings(fap_quant=1, ranges="tight")
    decoded = decode(encode(track, s)).track
    assert decoded.face is not None and np.array_equal(
        decoded.face.values[:, 10], face.values[:, 10]
    )
    model = AdaptiveModel(3)
    for _ in range(20000):
        model.update(1)
    assert model.total < 16383


def hand_written_viseme_stream(p_select_symbol: int, p_blend_symbol: int = 63) -> bytes:
    """I frame: FAP 1 only, viseme_select1 = 14; P frame: select1 symbol as given (offset 14)."""
    from mp4fba.fba.layout import viseme_models

    sink = BitWriter()
    sink.write(S.FBA_OBJECT_START_CODE, 32)
    sink.write_bitbytes(
        S.fba_object_plane_header.build(
            {
                "is_intra": 1,
                "fba_paramset_mask": 1,
                "temporal": {
                    "is_frame_rate": 1,
                    "frame_rate": {"frame_rate": 25, "seconds": 0, "frequency_offset": 0},
                    "is_time_code": 0,
                    "time_code": None,
                },
                "skip_frames": 0,
                "number_of_frames_to_skip": None,
            }
        )
    )
    mask = np.zeros(68, bool)
    mask[0] = True
    head = {
        "fap_quant": 1,
        "suggested_gender": 0,
        "coding_type": 0,
        "flags": {name: 1 for name in S.RANGE_LISTS},
    }
    for g, group in enumerate(S.FAP_GROUPS):
        bits = S.group_mask_bits(mask, group)
        kind = S.mask_type_of(bits, len(group))
        head[f"group{g + 1}"] = {
            "marker_bit": 1,
            "fap_mask_type": kind,
            "fap_group_mask": bits if kind == 1 else None,
        }
    sink.write_bitbytes(S.fap_intra_header.build(head))
    empty = {"i_new_max": {}, "i_new_min": {}, "p_new_max": {}, "p_new_min": {}}
    sink.write_bitbytes(S.fap_range_lists.build(empty, mask=mask, flags=head["flags"]))
    m = viseme_models(1)
    PartModels([list(m.i_sizes), []], [1, 0], adaptive=False, fast=False).encode(
        sink, [[14, 3, 63], []], [0]
    )
    sink.write_bitbytes(
        S.fba_object_plane_header.build(
            {
                "is_intra": 0,
                "fba_paramset_mask": 1,
                "temporal": None,
                "skip_frames": 0,
                "number_of_frames_to_skip": None,
            }
        )
    )
    PartModels([list(m.p_sizes), []], [1, 0], adaptive=True, fast=False).encode(
        sink, [[p_select_symbol, 14, p_blend_symbol], []], [1]
    )
    return finish("".join(f"{b:08b}" for b in sink.getvalue())[: sink.tell()])


def test_check_reports_visemes_outside_the_table():
    from mp4fba.fba.check import check

    good = hand_written_viseme_stream(14)  # select1 stays 14
    decoded = decode(good)
    assert decoded.track.face is not None
    assert decoded.track.face.viseme.tolist() == [[14, 3, 63, 0], [14, 3, 63, 1]]
    assert check(good, "v.fba") == []
    bad = hand_written_viseme_stream(20)  # 14 + 20 - 14 = 20: not a viseme
    problems = check(bad, "v.fba")
    assert len(problems) == 1 and "viseme_select1 decodes to 20" in problems[0].message
    assert problems[0].bit == decode(bad).frames[1].bit_offset


def test_check_reports_a_blend_the_reference_models_cannot_reach():
    from mp4fba.fba.check import check

    bad = hand_written_viseme_stream(14, p_blend_symbol=126)  # 63 + (126 - 63) = 126
    problems = check(bad, "v.fba")
    assert (
        len(problems) == 1 and "viseme_blend decodes to 126, outside 0..63" in problems[0].message
    )


def test_check_accepts_the_top_blend_level_of_a_coarse_fap_quant():
    from mp4fba.fba.check import check

    track, _ = face_stream()
    assert track.face is not None
    track.face.mask[:, 0] = True
    track.face.viseme[:] = [3, 7, 63, 0]
    data = encode(track, EncoderSettings(fap_quant=4))
    decoded = decode(data)
    assert decoded.track.face is not None
    assert set(decoded.track.face.viseme[:, 2].tolist()) == {64}  # level 16 x 4: nearest to 63
    assert check(data, "v.fba") == []


def test_legacy_start_codes_are_accepted():
    _, data = face_stream(settings=EncoderSettings(start_codes=True))
    legacy = b"\x00\x00\x01\x01" + data[4:].replace(b"\x00\x00\x01\xbb", b"\x00\x00\x01\x03")
    a, b = decode(data), decode(legacy)
    assert b.track.face is not None and b.track.face.equals(a.track.face)
    assert b.has_plane_start_codes and len(b.frames) == len(a.frames)


def test_paramset_0_and_parts_without_an_i_plane_are_errors():
    _, data = face_stream()
    bits, frames = frames_bits(data)
    at = frames[1].bit_offset
    assert bits[at : at + 4] == "0010"
    with pytest.raises(Mp4fbaError, match="fba_paramset_mask is 0") as error:
        decode(int(bits[:at] + "0000" + bits[at + 4 :], 2).to_bytes(len(data), "big"))
    assert error.value.bit == at + 1
    with pytest.raises(Mp4fbaError, match="BAPs before any I plane"):
        decode(int(bits[:at] + "0110" + bits[at + 4 :], 2).to_bytes(len(data), "big"))


def test_dec_txt_of_a_face_and_body_stream():
    from mp4fba.animation import BodyTrack

    face = FaceTrack.empty(2)
    face.mask[:, [0, 5]] = True
    face.viseme[:] = [[2, 9, 30, 1], [3, 9, 31, 0]]
    face.values[:, 5] = [100, 104]
    body = BodyTrack.empty(2)
    body.mask[:, [2, 0]] = True  # listed in coding order 1 2 3 anyway
    body.values[:, 0] = [640, 1280]
    body.values[:, 2] = [-64, 0]
    data = encode(Track(12.5, face=face, body=body), EncoderSettings(fap_quant=2, bap_quant=3))
    lines = format_dec_txt(decode(data), "fb.fba").splitlines()
    assert lines[4] == (
        "FRAME 0 intra=1 set=3 pts=0 fap_quant=2 bap_quant=3 frame_rate=12 "
        "seconds=8 freq_offset=0 skip=0"
    )
    assert lines[5].startswith("FAPMASK 1 0 0 0 0 1 0") and len(lines[5].split()) == 69
    assert lines[6] == "FAP 0 2 9 30 1 100"
    assert lines[7].startswith("BAPMASK 1 0 1 0") and len(lines[7].split()) == 297
    # BAP 1 step 64*3 = 192: 640 -> level 3 -> 576; BAP 3: -64 -> level 0 (64 <= 96)
    assert lines[8] == "BAP 0 576 0"
    assert lines[9].startswith("FRAME 1 intra=0 set=3 pts=80 ")
    assert lines[11].startswith("FAP 1 3 9 ") and lines[-1].startswith("BAP 1 ")
