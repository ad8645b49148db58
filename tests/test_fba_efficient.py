"""The efficient encoder policy: within its bound after the fill rules, inside the reference syntax."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.efficient import (
    Targets,
    encode_efficient,
    fap_bounds,
    held_body,
    oriented_visemes,
    tube_path,
)
from mp4fba.fba.fill import after_fill
from mp4fba.fba.layout import FAP_QP
from mp4fba.fba.skips import held_track
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap
from mp4fba.params import bap_steps


def efficient(**kw: object) -> EncoderSettings:
    return EncoderSettings(policy="efficient", **kw)  # type: ignore[arg-type]


def face_error_in_units(track: Track, data: bytes) -> np.ndarray:
    """|decoded - input| per frame and FAP, both after the fill rules (0 where not shown)."""
    assert track.face is not None
    decoded = held_track(decode(data)).face
    assert decoded is not None
    want, want_shown = after_fill(track.face)
    got, got_shown = after_fill(decoded)
    return np.abs(np.where(want_shown, want, 0) - np.where(got_shown, got, 0))


@pytest.mark.parametrize("name", ["xface_joy", "vreng_eyes", "greta_AU_Interpolation_2"])
@pytest.mark.parametrize("q", [1, 4, 31])
def test_real_faces_decode_within_half_a_step_and_cost_less(name: str, q: int) -> None:
    track = read_fap(shared_path("data", "fap", f"{name}.fap"))
    data = encode(track, efficient(fap_quant=q))
    err = face_error_in_units(track, data)
    assert np.all(err <= (FAP_QP * q) // 2)
    assert len(data) < len(encode(track, EncoderSettings(fap_quant=q)))


@pytest.mark.parametrize("q", [1, 16])
def test_real_bodies_decode_within_half_a_step(q: int) -> None:
    track = read_bap(shared_path("data", "bap", "vreng_hi.bap"))
    data = encode(track, efficient(bap_quant=q, intra_period=30))
    decoded = held_track(decode(data)).body
    assert decoded is not None and track.body is not None
    want, _ = held_body(track.body)
    got, _ = held_body(decoded)
    half = (
        bap_steps("std") * [0, 1, 2, 3, 5, 7, 9, 11, 14, 17, 20, 23, 27, 31, 35, 39, 43][q]
    ) // 2
    assert np.all(np.abs(want - got) <= half)
    assert len(data) < 0.5 * len(encode(track, EncoderSettings(bap_quant=q)))


def test_outer_lips_and_right_side_are_left_to_the_decoder() -> None:
    n = 40
    face = FaceTrack.empty(n)
    curve = np.rint(200 * np.sin(np.arange(n) / 5)).astype(np.int64)
    for fap in (6, 7, 53, 54):  # stretch corner lips, inner and outer, left and right
        face.mask[:, fap - 1] = True
        face.values[:, fap - 1] = curve
    face.mask[:, 2] = True  # open_jaw never moves
    track = Track(30.0, face=face)
    data = encode(track, efficient(fap_quant=1))
    decoded = held_track(decode(data)).face
    assert decoded is not None
    sent = np.nonzero(decoded.mask[0])[0] + 1
    assert list(sent) == [6]  # open_jaw stays 0, the decoder's neutral: nothing to send
    assert np.all(face_error_in_units(track, data) <= 1)


def test_fill_rules_current_partner_then_held_then_neutral() -> None:
    face = FaceTrack.empty(3)
    face.mask[0, [5, 18]] = True  # FAP 6 and FAP 19 in frame 0
    face.values[0, [5, 18]] = [100, 40]
    face.mask[1:, 6] = True  # FAP 7 from frame 1
    face.values[1:, 6] = [-30, -50]
    values, shown = after_fill(face)
    assert values[0, 6] == 100 and values[0, 52] == 100 and values[0, 53] == 100  # 7, 53, 54
    assert values[0, 19] == 40  # FAP 20 from its left partner 19
    assert values[1, 5] == -30  # FAP 6 follows FAP 7, now in the mask, rather than holding 100
    assert values[2, 18] == 40 and values[2, 19] == 0 and not shown[2, 19]  # 19 held; 20 not
    assert not shown[:, 2].any()


def test_efficient_streams_use_only_the_reference_syntax() -> None:
    track = read_fap(shared_path("data", "fap", "xface_joy.fap"))
    data = encode(track, efficient(fap_quant=4, intra_period=25))
    decoded = decode(data)
    assert not decoded.has_plane_start_codes
    for frame in decoded.frames:  # skip_frames is read by the reference decoder (its skip=K)
        assert frame.time_code is None and frame.start_code_offset is None
    starts = [f.number for f in decoded.frames if f.is_intra]
    assert starts[0] == 0 and all(0 < b - a <= 25 for a, b in itertools.pairwise(starts))
    assert 108 - starts[-1] <= 25


def test_a_p_level_beyond_the_widest_range_starts_an_i_frame() -> None:
    face = FaceTrack.empty(4)
    face.mask[:, 2] = True
    face.values[:, 2] = [-7400, -7400, 7400, 7400]  # open_jaw (QP 4): a jump of 3700 levels
    track = Track(25.0, face=face)
    data = encode(track, efficient(fap_quant=1, max_error=0.5))
    decoded = decode(data)
    # frames 1 and 3 change nothing: skipped (skip_frames), the decoder holds their values
    assert [(f.is_intra, f.skip) for f in decoded.frames] == [(True, 1), (True, 1)]
    held = held_track(decoded).face
    assert held is not None
    assert np.array_equal(held.values[:, 2], face.values[:, 2])


def test_visemes_keep_their_mix_with_fewer_changes() -> None:
    vis = np.array([[1, 2, 63], [1, 2, 30], [1, 2, 2], [2, 3, 63], [2, 3, 20], [4, 4, 63]])
    out = oriented_visemes(vis)
    assert out[3].tolist() == [3, 2, 0]  # the same mix as (2, 3, 63), select2 kept
    assert out[4].tolist() == [3, 2, 43]
    assert out[5, :2].tolist() == [4, 4] and out[5, 2] == 43  # one viseme: blend left as it was


def test_tube_path_keeps_values_and_changes_least() -> None:
    x = [0.0, 1, 2, 3, 4, 5, 6, 7]
    path = tube_path([v - 2 for v in x], [v + 2 for v in x], x, 1, None)
    assert all(abs(p - v) <= 2 for p, v in zip(path, x))
    assert len(set(path)) == 2


@settings(max_examples=25, deadline=None)
@given(
    st.integers(1, 31),
    st.floats(0, 20),
    st.integers(1, 12),
    st.integers(0, 2**32 - 1),
    st.booleans(),
)
def test_round_trip_stays_within_any_bound(
    q: int, e: float, period: int, seed: int, pairs: bool
) -> None:
    rng = np.random.default_rng(seed)
    n = 30
    face = FaceTrack.empty(n)
    faps = [3, 4, 6, 19, 31, 48] + ([7, 53, 20] if pairs else [])
    for fap in faps:
        face.mask[:, fap - 1] = rng.random(n) < 0.9
        face.values[:, fap - 1] = np.cumsum(rng.integers(-40, 41, n))
    if pairs:  # partners that move together (up to noise)
        face.values[:, 6] = face.values[:, 5] + rng.integers(-1, 2, n)
        face.values[:, 52] = face.values[:, 5]
    face.mask[:, 0] = True
    face.viseme[:, 0] = rng.integers(0, 15, n)
    face.viseme[:, 1] = rng.integers(0, 15, n)
    face.viseme[:, 2] = rng.integers(0, 64, n)
    body = BodyTrack.empty(n)
    body.mask[:, [0, 40, 180]] = True
    body.values[:, [0, 40, 180]] = np.cumsum(rng.integers(-60, 61, (n, 3)), axis=0)  # lossless fits
    track = Track(25.0, face=face, body=body)
    result = encode_efficient(track, efficient(fap_quant=q, max_error=e, intra_period=period))
    err = face_error_in_units(track, result.data)
    assert np.all(err <= fap_bounds(e))
    decoded = held_track(decode(result.data))
    assert decoded.body is not None
    want, _ = held_body(body)
    got, _ = held_body(decoded.body)
    assert np.all(np.abs(want - got) <= np.floor(e * bap_steps("std") + 1e-9))
    targets = Targets.of(track)
    assert decoded.face is not None
    blend = decoded.face.viseme[:, 2]
    assert np.all(np.abs(blend - oriented_visemes(targets.viseme)[:, 2]) <= np.floor(e + 1e-9))
    assert result.achieved_error <= e + 1e-9


def test_negative_error_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(Mp4fbaError, match="closest reachable"):
        efficient(max_error=-1).validate()
    fap = shared_path("data", "fap", "xface_joy.fap")
    out = tmp_path / "x.fba"
    assert main(["encode", str(fap), "-o", str(out), "--max-error", "-1"]) == 1
    assert "0 is lossless" in capsys.readouterr().err and not out.exists()


def test_encode_cli_defaults_to_efficient_and_says_what_it_achieved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fap = shared_path("data", "fap", "xface_joy.fap")
    out = tmp_path / "joy.fba"
    assert main(["encode", str(fap), "-o", str(out), "--fap-quant", "4"]) == 0
    text = capsys.readouterr().out
    assert "efficient: fap_quant" in text and "(bound 2)" in text and "I frames" in text
    ref = shared_path("refstreams", "xface_joy__fq04.fba").read_bytes()
    assert len(out.read_bytes()) < 0.4 * len(ref)


@pytest.mark.parametrize("kbps", [0.6, 1.5])
def test_kbps_lands_within_ten_percent(kbps: float) -> None:
    from mp4fba.fba.ratecontrol import encode_at_rate

    track = read_fap(shared_path("data", "fap", "xface_joy.fap"))
    result = encode_at_rate(track, efficient(intra_period=50), kbps)
    assert abs(result.kbit_s - kbps) <= 0.1 * kbps
    assert result.kbit_s == pytest.approx(len(result.data) * 8 / track.duration / 1000)
    err = face_error_in_units(track, result.data)
    assert np.all(err <= fap_bounds(result.max_error))


def test_unreachable_rates_name_the_closest_and_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bap = shared_path("data", "bap", "vreng_hi.bap")
    out = tmp_path / "x.fba"
    assert main(["encode", str(bap), "-o", str(out), "--kbps", "0.01"]) == 1
    err = capsys.readouterr().err
    assert "closest reachable setting is --kbps 0." in err and err.count(". ") <= 1
    assert main(["encode", str(bap), "-o", str(out), "--kbps", "500"]) == 1
    assert "closest reachable setting is --kbps 2." in capsys.readouterr().err
    assert main(["encode", str(bap), "-o", str(out), "--kbps", "1", "--policy", "reference"]) == 1
    assert list(tmp_path.iterdir()) == []
    assert main(["encode", str(bap), "-o", str(out), "--kbps", "1"]) == 0
    assert "kbit/s" in capsys.readouterr().out and out.exists()


@pytest.mark.parametrize("e", [0.5, 3.0, 12.5])
def test_max_error_is_never_exceeded_on_a_body(e: float) -> None:
    track = read_bap(shared_path("data", "bap", "vreng_hi.bap"))
    result = encode_efficient(track, efficient(max_error=e, intra_period=15))
    assert result.achieved_error <= e
    decoded = held_track(decode(result.data)).body
    assert decoded is not None and track.body is not None
    want, _ = held_body(track.body)
    got, _ = held_body(decoded)
    assert np.all(np.abs(want - got) <= np.floor(e * bap_steps("std") + 1e-9))


def test_an_i_frame_is_placed_where_a_smaller_mask_pays_for_it() -> None:
    n = 25 * 30
    face = FaceTrack.empty(n)
    rng = np.random.default_rng(3)
    faps = list(range(19, 31)) + list(range(31, 39)) + list(range(48, 51))
    for fap in faps:  # eyes, brows and head move for 2 s, then rest at neutral
        face.mask[:, fap - 1] = True
        face.values[:50, fap - 1] = rng.integers(-300, 300, 50)
    face.mask[:, 2] = True
    face.values[:, 2] = np.rint(100 * np.sin(np.arange(n) / 7))  # the jaw keeps moving
    track = Track(25.0, face=face)
    result = encode_efficient(track, efficient(fap_quant=2))
    decoded = decode(result.data)
    intra = [f.index for f in decoded.frames if f.is_intra]
    assert intra[0] == 0 and 2 <= len(intra) <= 3 and all(45 <= k <= 51 for k in intra[1:])
    from mp4fba.fba.efficient import _encode_at

    settings_ = efficient(fap_quant=2)
    only_first = _encode_at(track, Targets.of(track), settings_, result.fap_quant, None, 1.0, 1.0)
    assert len(result.data) < len(only_first)
    assert decoded.track.face is not None
    assert list(np.nonzero(decoded.track.face.mask[-1])[0] + 1) == [3]
    assert np.all(face_error_in_units(track, result.data) <= FAP_QP)  # half a step at quant 2


@pytest.mark.usefixtures("needs_espeak")
@pytest.mark.parametrize("q", [1, 16])
def test_speech_sends_visemes_alone_and_keeps_them_on_the_phonemes(q: int) -> None:
    from mp4fba.fba.speech import encode_speech_track
    from mp4fba.tts.converter import speech_to_track, viseme_keys
    from mp4fba.tts.espeak import synthesize

    speech = synthesize("Hello world, this is a short test of the lips.")
    track = speech_to_track(speech, 30.0)
    result = encode_speech_track(track, efficient(fap_quant=q, intra_period=60))
    assert len(result.data) < 0.5 * len(encode(track, EncoderSettings(fap_quant=q)))
    decoded = held_track(decode(result.data)).face
    assert decoded is not None and decoded.mask[:, 0].all()
    assert not decoded.mask[:, 2:].any()  # the mouth FAPs come from the viseme table
    keys = viseme_keys(speech.phonemes, speech.voice)
    vis = decoded.viseme
    for t, v in zip(keys.times, keys.visemes):  # the phoneme's viseme leads at its centre
        k = min(round(t * 30), len(vis) - 1)
        weight = {int(vis[k, 0]): 0.0, int(vis[k, 1]): 0.0}
        weight[int(vis[k, 0])] += vis[k, 2] / 63
        weight[int(vis[k, 1])] += 1 - vis[k, 2] / 63
        near = [max(weight, key=lambda s: weight[s])] + [
            int(vis[j, 0] if vis[j, 2] >= 32 else vis[j, 1])
            for j in (max(k - 1, 0), min(k + 1, len(vis) - 1))
        ]
        assert int(v) in near


def test_a_value_no_range_holds_names_the_quantiser_that_would(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bap = shared_path("data", "bap", "vreng_hi.bap")
    out = tmp_path / "x.fba"
    assert main(["encode", str(bap), "-o", str(out), "--bap-quant", "0"]) == 1
    err = capsys.readouterr().err
    assert "more than a 5-bit range can hold at bap_quant 0" in err
    assert "smallest bap_quant that holds every value of this track is 1" in err
    assert not out.exists()


def test_smoothing_is_off_unless_asked_and_says_how_far_it_moved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mp4fba.fba.smooth import smoothed, smoothing_change

    n = 120
    body = BodyTrack.empty(n)
    body.mask[:, 0] = True
    rng = np.random.default_rng(5)
    body.values[:, 0] = np.rint(20000 * np.sin(np.arange(n) / 15) + rng.normal(0, 400, n))
    track = Track(30.0, body=body)
    smooth = smoothed(track, 5)
    assert smooth.body is not None
    moved = smoothing_change(track, smooth)
    assert 0 < moved < 2000
    assert (
        np.abs(np.diff(smooth.body.values[:, 0], 2)).mean()
        < np.abs(np.diff(body.values[:, 0], 2)).mean() / 2
    )  # less jitter
    settings_ = efficient(bap_quant=1, intra_period=60)
    assert len(encode(smooth, settings_)) < len(encode(track, settings_))
    with pytest.raises(Mp4fbaError, match="odd number"):
        smoothed(track, 4)
    bap = shared_path("data", "bap", "vreng_hi.bap")
    out = tmp_path / "s.fba"
    assert main(["encode", str(bap), "-o", str(out)]) == 0
    assert "smoothed" not in capsys.readouterr().out
    assert main(["encode", str(bap), "-o", str(out), "--smooth", "3"]) == 0
    assert "smoothed over 3 frames: values moved by up to" in capsys.readouterr().out


def test_skipped_frames_hold_their_values_with_and_without_start_codes() -> None:
    face = FaceTrack.empty(40)
    face.mask[:, 2] = True
    face.values[:, 2] = np.repeat([0, 80, 120, -40, 0], 8)  # open_jaw: five steps of 8 frames
    track = Track(25.0, face=face)
    plain = decode(encode(track, efficient(fap_quant=1, max_error=0.5)))
    framed = decode(encode(track, replace(efficient(fap_quant=1, max_error=0.5), start_codes=True)))
    assert framed.has_plane_start_codes
    for decoded in (plain, framed):
        assert [f.number for f in decoded.frames] == [0, 8, 16, 24, 32]  # the changes only
        assert [f.skip for f in decoded.frames] == [7, 7, 7, 7, 7]
        assert [f.pts_ms for f in decoded.frames] == [0.0, 320.0, 640.0, 960.0, 1280.0]
        held = held_track(decoded).face
        assert held is not None and np.array_equal(held.values[:, 2], face.values[:, 2])


def test_i_frames_leave_out_default_ranges_and_the_default_frame_rate() -> None:
    face = FaceTrack.empty(90)
    face.mask[:, 0] = True
    face.viseme[:, :3] = np.repeat([[1, 2, 63], [3, 4, 0], [5, 6, 63]], 30, axis=0)
    data = encode(Track(30.0, face=face), efficient(fap_quant=4, intra_period=30))
    decoded = decode(data)
    intra = [f for f in decoded.frames if f.is_intra]
    assert len(intra) == 3
    # FAP 1 alone: no range list to send; the first I frame sends 30 frames/s, the others
    # leave it to the default a decoder starting there assumes (30)
    # (plane header, FAP quant, 10 group fields, FAP 1's group mask, gender and coding type,
    # the four flags 0, and 29 skipped frames as the parts 15 + 14)
    assert [f.header_bits for f in intra] == [
        19 + 5 + 30 + 2 + 2 + 4 + 8,
        6 + 5 + 30 + 2 + 2 + 4 + 8,
        6 + 5 + 30 + 2 + 2 + 4 + 8,
    ]
    assert decoded.track.fps == 30.0 and len(decoded.frames) == 3
    held = held_track(decoded).face
    assert held is not None
    from mp4fba.fba.speech import viseme_weights

    # the same mixes ((3, 4, 0) may come as (4, 3, 63)), blend within half a step at quant 4
    assert np.abs(viseme_weights(held.viseme) - viseme_weights(face.viseme)).max() <= 2 / 63
