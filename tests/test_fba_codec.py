"""Round trips through encode and decode, and the encoder's choices and errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, access_units, decode, encode, stream_header
from mp4fba.fba.layout import bap_step_array, fap_step_array
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap

FAP_FILES = ["xface_joy.fap", "greta_AU_Interpolation_2.fap", "vreng_eyes.fap"]
BAP_FILES = ["vreng_hi.bap", "vreng_yes.bap"]


def max_error_in_steps(track: Track, decoded: Track, s: EncoderSettings) -> float:
    worst = 0.0
    if track.face is not None:
        assert decoded.face is not None
        assert np.array_equal(track.face.mask, decoded.face.mask)
        steps = fap_step_array(s.fap_quant)
        err = np.abs(track.face.values - decoded.face.values)[:, 2:][track.face.mask[:, 2:]]
        step = np.broadcast_to(steps[2:], track.face.mask[:, 2:].shape)[track.face.mask[:, 2:]]
        if len(err):
            worst = max(worst, float((err / step).max()))
    if track.body is not None:
        assert decoded.body is not None
        assert np.array_equal(track.body.mask, decoded.body.mask)
        steps = bap_step_array(s.bap_quant, s.bap_steps)
        m = track.body.mask
        err = np.abs(track.body.values - decoded.body.values)[m]
        step = np.broadcast_to(steps, m.shape)[m]
        if len(err):
            worst = max(worst, float((err / step).max()))
    return worst


@pytest.mark.shared
@pytest.mark.parametrize("name", FAP_FILES)
def test_quant_zero_is_lossless_for_the_shared_fap_files(name):
    track = read_fap(shared_path("data", "fap", name))
    decoded = decode(encode(track, EncoderSettings(fap_quant=0))).track
    assert decoded.face is not None and decoded.face.equals(track.face)
    assert decoded.fps == track.fps


@pytest.mark.shared
@pytest.mark.parametrize("name", BAP_FILES)
@pytest.mark.parametrize("table", ["std", "visage"])
def test_real_bap_values_need_a_quantiser(name, table):
    track = read_bap(shared_path("data", "bap", name))
    with pytest.raises(Mp4fbaError, match=r"bap_quant 0:.*is 1") as error:
        encode(track, EncoderSettings(bap_quant=0, bap_steps=table))
    assert error.value.rule


@pytest.mark.shared
@pytest.mark.parametrize("quant", [1, 2, 4, 8, 16, 31])
@pytest.mark.parametrize("name", FAP_FILES + BAP_FILES)
@pytest.mark.parametrize("ranges", ["reference", "tight"])
def test_every_value_within_half_a_step(name, quant, ranges):
    kind = name.rsplit(".", 1)[1]
    track = (read_fap if kind == "fap" else read_bap)(shared_path("data", kind, name))
    s = EncoderSettings(fap_quant=quant, bap_quant=quant, ranges=ranges, bap_steps="visage")
    decoded = decode(encode(track, s), bap_steps="visage").track
    assert max_error_in_steps(track, decoded, s) <= 0.5


@pytest.mark.shared
def test_tight_ranges_make_smaller_streams():
    track = read_fap(shared_path("data", "fap", "xface_joy.fap"))
    for quant in (1, 4, 16):
        reference = encode(track, EncoderSettings(fap_quant=quant))
        tight = encode(track, EncoderSettings(fap_quant=quant, ranges="tight"))
        assert len(tight) < len(reference)


def test_value_out_of_every_range_names_parameter_frame_and_quantiser():
    face = FaceTrack.empty(3)
    face.mask[:, 2] = True  # FAP 3 open_jaw, QP 4: at most about 1860 * 4 at any fap_quant >= 1
    face.values[:, 2] = [0, 100, 7000]
    track = Track(25.0, face=face)
    with pytest.raises(Mp4fbaError) as error:
        encode(track, EncoderSettings(fap_quant=0))
    text = str(error.value)
    assert "FAP 3 (open_jaw) is 7000 in frame 2" in text and "fap_quant 0" in text
    assert "smallest fap_quant that holds every value of this track is 1" in text
    decoded = decode(encode(track, EncoderSettings(fap_quant=1))).track
    assert decoded.face is not None and abs(int(decoded.face.values[2, 2]) - 7000) <= 2
    face.values[2, 2] = 9000
    with pytest.raises(Mp4fbaError, match=r"no fap_quant 0..31 can hold it"):
        encode(track, EncoderSettings(fap_quant=1))


def test_std_table_overflow_suggests_the_visage_table():
    body = BodyTrack.empty(1)
    body.mask[0, 0] = True  # BAP 1: BQP 64 std, 170 visage
    body.values[0, 0] = 200000
    with pytest.raises(Mp4fbaError, match="--bap-steps visage"):
        encode(Track(10.0, body=body), EncoderSettings(bap_quant=1))
    decode(
        encode(Track(10.0, body=body), EncoderSettings(bap_quant=1, bap_steps="visage")),
        bap_steps="visage",
    )


def test_a_jump_too_large_for_p_ranges_starts_an_i_frame():
    face = FaceTrack.empty(4)
    face.mask[:, 4] = True  # FAP 5, QP 2: cap 1860 levels at quant 1
    face.values[:, 4] = [-3000, 3000, 3000, -3000]
    track = Track(25.0, face=face)
    decoded = decode(encode(track, EncoderSettings(fap_quant=1)))
    assert [f.is_intra for f in decoded.frames] == [True, True, False, True]
    assert decoded.track.face is not None
    assert np.array_equal(decoded.track.face.values[:, 4], face.values[:, 4])


def test_intra_period_and_start_codes_give_access_units():
    track = read_fap(shared_path("data", "fap", "xface_joy.fap"))
    data = encode(track, EncoderSettings(intra_period=10, start_codes=True))
    decoded = decode(data)
    assert [i for i, f in enumerate(decoded.frames) if f.is_intra] == list(range(0, 108, 10))
    units = access_units(data)
    assert len(units) == 108
    assert units[0].offset == 0 and data[:4] == b"\x00\x00\x01\xba"
    for unit in units[1:]:
        assert data[unit.offset : unit.offset + 4] == b"\x00\x00\x01\xbb"
    assert b"".join(data[u.offset : u.offset + u.size] for u in units) + b"\x00\x00\x01\xb1" == data
    assert [u.is_intra for u in units] == [f.is_intra for f in decoded.frames]
    assert units[25].time_ms == pytest.approx(1000.0)
    assert max_error_in_steps(track, decoded.track, EncoderSettings()) <= 0.5
    header = stream_header(data)
    assert header.fps == 25.0 and header.paramset == 1 and header.frames == 108
    assert header.duration_ms == pytest.approx(108 * 40)
    plain = encode(track)
    assert access_units(plain) == [access_units(plain)[0]] and access_units(plain)[0].offset == 0
    assert access_units(plain)[0].size == len(plain) - 4


def test_frequency_offset_timestamps():
    face = FaceTrack.empty(3)
    face.mask[:, 3] = True
    track = Track(30.0, face=face)
    decoded = decode(encode(track, EncoderSettings(frequency_offset=1)))
    assert [f.pts_ms for f in decoded.frames] == pytest.approx([0, 1001 / 30, 2002 / 30])
    # the reference decoder computes the rate as 30 * (1000/1001 in integers) = 0
    assert [f.ref_pts for f in decoded.frames] == [0, -2147483648, -2147483648]
    assert decoded.track.fps == pytest.approx(30000 / 1001)


@pytest.mark.parametrize(
    "fps,fields",
    [
        (25, (25, 0, 0)),
        (12.5, (12, 8, 0)),
        (7.3, (7, 5, 0)),
        (29.97, (30, 0, 1)),
        (30000 / 1001, (30, 0, 1)),
        (23.976, (24, 0, 1)),
    ],
)
def test_frame_rate_fields(fps, fields):
    face = FaceTrack.empty(1)
    frame = decode(encode(Track(fps, face=face))).frames[0]
    assert (frame.frame_rate, frame.seconds, frame.frequency_offset) == fields


# -- hypothesis round trips --------------------------------------------------------------------


@st.composite
def tracks(draw):
    n = draw(st.integers(1, 12))
    paramset = draw(st.sampled_from([1, 2, 3]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    changes = draw(st.integers(0, 3))
    face = body = None

    def masks(width: int, density: float) -> np.ndarray:
        mask = np.zeros((n, width), bool)
        cuts = sorted(rng.integers(0, n, changes).tolist())
        start = 0
        for end in cuts + [n]:
            mask[start:end] = rng.random(width) < density
            start = end
        return mask

    if paramset & 1:
        face = FaceTrack.empty(n)
        face.mask[:] = masks(68, draw(st.sampled_from([0.05, 0.3, 1.0])))
        face.values[:] = (
            rng.integers(-1800, 1801, (n, 68))
            if draw(st.booleans())
            else np.cumsum(rng.integers(-40, 41, (n, 68)), axis=0)
        )
        face.values[~face.mask] = 0
        face.values[:, :2] = 0
        face.viseme[:] = np.stack(
            [
                rng.integers(0, 15, n),
                rng.integers(0, 15, n),
                rng.integers(0, 64, n),
                rng.integers(0, 2, n),
            ],
            axis=1,
        )
        face.expression[:] = np.stack(
            [
                rng.integers(0, 7, n),
                rng.integers(0, 64, n),
                rng.integers(0, 7, n),
                rng.integers(0, 64, n),
                rng.integers(0, 2, n),
                rng.integers(0, 2, n),
            ],
            axis=1,
        )
    if paramset & 2:
        body = BodyTrack.empty(n)
        body.mask[:] = masks(296, draw(st.sampled_from([0.02, 0.3, 1.0])))
        body.values[:] = rng.integers(-1800, 1801, (n, 296))
        body.values[~body.mask] = 0
    fps = draw(st.sampled_from([25.0, 30.0, 12.5, 2.0, 15.0, 7.3]))
    return Track(fps, face=face, body=body)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tracks(),
    st.integers(0, 31),
    st.integers(0, 31),
    st.sampled_from(["reference", "tight"]),
    st.integers(0, 4),
    st.booleans(),
    st.sampled_from(["std", "visage"]),
)
def test_round_trip(track, fap_quant, bap_quant, ranges, period, start_codes, table):
    s = EncoderSettings(
        fap_quant=fap_quant,
        bap_quant=bap_quant,
        ranges=ranges,
        intra_period=period,
        start_codes=start_codes,
        bap_steps=table,
    )
    data = encode(track, s)
    decoded = decode(data, bap_steps=table)
    out = decoded.track
    assert len(decoded.frames) == track.n_frames
    assert decoded.frames[0].is_intra
    assert max_error_in_steps(track, out, s) <= 0.5
    if track.face is not None:
        assert out.face is not None
        m0, m1 = track.face.mask[:, 0], track.face.mask[:, 1]
        assert np.array_equal(out.face.viseme[m0][:, :2], track.face.viseme[m0][:, :2])
        assert np.array_equal(out.face.viseme[m0][:, 3], track.face.viseme[m0][:, 3] & 1)
        blend_err = np.abs(out.face.viseme[m0][:, 2] - track.face.viseme[m0][:, 2])
        assert np.all(blend_err <= max(fap_quant, 1) / 2)
        assert np.array_equal(
            out.face.expression[m1][:, [0, 2, 4, 5]], track.face.expression[m1][:, [0, 2, 4, 5]]
        )
        assert np.all(
            np.abs(out.face.expression[m1][:, [1, 3]] - track.face.expression[m1][:, [1, 3]])
            <= max(fap_quant, 1) / 2
        )
        if fap_quant == 0:
            assert out.face.equals(track.face)
    if track.body is not None and bap_quant == 0:
        assert out.body is not None and out.body.equals(track.body)
    # masks that change start I frames
    for part in (track.face, track.body):
        if part is not None:
            for k in range(1, track.n_frames):
                if not np.array_equal(part.mask[k], part.mask[k - 1]):
                    assert decoded.frames[k].is_intra
    if period:
        assert all(decoded.frames[k].is_intra for k in range(0, track.n_frames, period))
    if start_codes:
        assert len(access_units(data)) == track.n_frames


@settings(max_examples=200, deadline=None)
@given(st.integers(-200000, 200000), st.integers(0, 30000))
def test_quantiser_tie_rule(x, step):
    from mp4fba.fba.encoder import quantise, quantise_int

    level = quantise_int(x, step)
    assert level == int(quantise(np.array([x]), np.array([step]))[0])
    if step:
        assert abs(x - level * step) <= step / 2
        half = step // 2
        if abs(x) <= half:
            assert level == 0
    else:
        assert level == x
    assert quantise_int(2, 4) == 0 and quantise_int(6, 4) == 2 and quantise_int(-6, 4) == -2


def test_settings_and_empty_tracks_are_checked():
    with pytest.raises(Mp4fbaError, match="no frames"):
        encode(Track(25.0, face=FaceTrack.empty(0)))
    for bad in (
        EncoderSettings(fap_quant=32),
        EncoderSettings(bap_quant=-1),
        EncoderSettings(intra_period=-2),
        EncoderSettings(ranges="loose"),
        EncoderSettings(bap_steps="mine"),
        EncoderSettings(frame_rate=256),
        EncoderSettings(seconds=16),
        EncoderSettings(frequency_offset=2),
    ):
        with pytest.raises(Mp4fbaError):
            encode(Track(25.0, face=FaceTrack.empty(1)), bad)
    with pytest.raises(Mp4fbaError, match="8-bit frame_rate"):
        encode(Track(300.0, face=FaceTrack.empty(1)))
    face = FaceTrack.empty(1)
    face.mask[0, 0] = True
    face.viseme[0] = [15, 0, 0, 0]
    with pytest.raises(Mp4fbaError, match=r"FAP 1 \(viseme_select1\) is 15 in frame 0"):
        encode(Track(25.0, face=face))
