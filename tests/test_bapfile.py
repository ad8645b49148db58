"""The .bap reader and writer: 186/296-value masks, the VREng unit choice, errors, round trips."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from conftest import shared_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.formats import animation_kind, parse_animation, read_animation
from mp4fba.formats._ascii import VALUE_LIMIT
from mp4fba.formats.bapfile import (
    format_bap,
    parse_bap,
    read_bap,
    vreng_degrees_to_rad1e5,
    write_bap,
)
from mp4fba.params import bap_steps

SHARED_BAPS = ["vreng_hi", "vreng_yes"]


def _mask_line(*set_baps: int, length: int = 186) -> str:
    bits = ["0"] * length
    for number in set_baps:
        bits[number - 1] = "1"
    return " ".join(bits)


def _decoded_frames(name: str) -> list[tuple[list[int], list[int]]]:
    frames: list[tuple[list[int], list[int]]] = []
    mask: list[int] = []
    for line in shared_path("refstreams", name).read_text().splitlines():
        if line.startswith("BAPMASK "):
            mask = [int(t) for t in line.split()[1:]]
        elif line.startswith("BAP "):
            frames.append((mask, [int(t) for t in line.split()[2:]]))
    return frames


@pytest.mark.parametrize("stem", SHARED_BAPS)
def test_shared_file_reads_as_fbaref_reads_it(stem):
    """Masks equal fbaref's decode, values are within half a step of it (bap_quant 1)."""
    body = read_bap(shared_path("data", "bap", f"{stem}.bap")).body
    assert body is not None
    steps = bap_steps("visage")
    decoded = _decoded_frames(f"{stem}__bq01.dec.txt")
    assert len(decoded) == body.n_frames
    for k, (mask, values) in enumerate(decoded):
        assert body.mask[k].astype(int).tolist() == mask
        masked = np.flatnonzero(body.mask[k])
        error = np.abs(np.array(values) - body.values[k, masked])
        assert np.all(2 * error <= steps[masked])


def test_shared_dialects():
    hi = parse_bap(shared_path("data", "bap", "vreng_hi.bap"))
    assert (hi.version, hi.mask_length, hi.track.fps, hi.track.n_frames) == ("3.2", 186, 15.0, 49)
    assert hi.track.name == "hello.bap" and hi.track.face is None
    assert [w.line for w in hi.warnings] == [1] and "vreng_deg" in hi.warnings[0].message
    assert hi.track.body.values[0, 31] == 4167  # unchanged by default, as fbaref reads it
    assert not hi.track.body.mask[:, 186:].any()
    yes = parse_bap(shared_path("data", "bap", "vreng_yes.bap"))
    assert (yes.version, yes.warnings, yes.track.fps) == ("3.1", [], 10.0)
    assert np.flatnonzero(yes.track.body.mask[0]).tolist() == [50]
    assert yes.track.body.values[:, 50].tolist()[0] == -63000


def test_vreng_degree_unit_is_the_callers_choice():
    path = shared_path("data", "bap", "vreng_hi.bap")
    plain = read_bap(path).body
    converted = parse_bap(path, units="vreng_deg")
    assert converted.warnings == []
    body = converted.track.body
    assert np.array_equal(body.mask, plain.mask)
    # degrees x 1e5/180 -> 1e-5 rad is a factor of pi, rounded half away from zero.
    assert body.values[0, 31] == round(4167 * np.pi)
    assert np.all(np.abs(body.values - plain.values * np.pi) <= 0.5)
    assert parse_animation(path, bap_units="vreng_deg").track.body.values[0, 31] == 13091


def test_vreng_conversion_leaves_translations_alone():
    values = np.zeros((1, 296), np.int64)
    values[0, [0, 180, 183]] = [1000, 1000, -1000]
    converted = vreng_degrees_to_rad1e5(values)
    assert converted[0, [0, 180, 183]].tolist() == [3142, 1000, -3142]


def test_vreng_unit_refused_for_296_value_masks_and_noted_for_31():
    text_296 = "3.2 v 25 1\n" + _mask_line(1, length=296) + "\n0 5\n"
    with pytest.raises(Mp4fbaError, match="186-value masks"):
        read_bap(text_296, units="vreng_deg")
    assert read_bap(text_296).body.values[0, 0] == 5
    parsed = parse_bap("3.1 v 25 1\n" + _mask_line(1) + "\n0 5\n", units="vreng_deg")
    assert "3.1" in parsed.warnings[0].message and parsed.track.body.values[0, 0] == 16
    with pytest.raises(Mp4fbaError, match="rad1e5"):
        read_bap(text_296, units="degrees")


@pytest.mark.parametrize("stem", SHARED_BAPS)
@pytest.mark.parametrize("version", ["3.1", "3.2"])
def test_shared_file_round_trips(stem, version, tmp_path):
    track = read_bap(shared_path("data", "bap", f"{stem}.bap"))
    write_bap(track, tmp_path / "out.bap", version=version)
    parsed = parse_bap(tmp_path / "out.bap")
    assert parsed.version == version
    assert parsed.mask_length == {"3.1": 186, "3.2": 296}[version]
    assert parsed.track.equals(track) and parsed.track.name == track.name
    assert parsed.track.frame_numbers.tolist() == track.frame_numbers.tolist()


def test_296_value_file_with_extension_baps():
    text = (
        "3.2 ext 30 1\n# visage layout\n" + _mask_line(2, 187, 296, length=296) + "\n4 1 -2 3.5\n"
    )
    track = read_bap(text)
    assert track.body.values[0, [1, 186, 295]].tolist() == [1, -2, 4]
    assert track.frame_numbers.tolist() == [4]
    with pytest.raises(Mp4fbaError, match="BAP 187 is set"):
        format_bap(track, version="3.1")
    assert read_bap(format_bap(track)).equals(track)


def test_read_animation_tells_bap_files(tmp_path):
    (tmp_path / "a.txt").write_text("3.1 x 25 1\n" + _mask_line(5) + "\n0 5\n")
    assert animation_kind(tmp_path / "a.txt") == "bap"
    assert read_animation(tmp_path / "a.txt").body.values[0, 4] == 5
    (tmp_path / "b.dat").write_text("7 x 25 1\n" + _mask_line(5, length=296) + "\n0 5\n")
    assert animation_kind(tmp_path / "b.dat") == "bap"
    assert read_animation(tmp_path / "b.dat").body is not None


def test_lenient_rules_give_warnings():
    parsed = parse_bap("3.0 w 25 3\n" + _mask_line(1, length=296) + "\n0 1\n")
    messages = " / ".join(w.message for w in parsed.warnings)
    assert "version 3.0" in messages and "announces 3 frames" in messages
    parsed = parse_bap("3.1 w 25 1\n" + _mask_line(1, length=296) + "\n0 1\n")
    assert "296" in parsed.warnings[0].message


BAD_FILES = {
    "fap mask": ("3.1 x 25 1\n" + " ".join(["0"] * 68) + "\n0\n", 2, "186 or 296"),
    "mask token": ("3.1 x 25 1\n" + _mask_line(3).replace("1", "-1") + "\n0 1\n", 2, "0 or 1"),
    "mixed lengths": (
        "3.1 x 25 2\n" + _mask_line() + "\n0\n" + _mask_line(length=296) + "\n1\n",
        4,
        "first one",
    ),
    "too few": ("3.1 x 25 1\n" + _mask_line(3, 4, 5) + "\n0 1 2\n", 3, "asks for 3"),
    "too many": ("3.1 x 25 1\n" + _mask_line() + "\n0 1\n", 3, "asks for 0"),
    "word": ("3.1 x 25 1\n" + _mask_line(3) + "\n0 1,5\n", 3, "must be a number"),
    "odd line": ("3.1 x 25 1\n" + _mask_line(3), 2, "data line"),
    "no header fps": ("3.1 hello.bap\n", 1, "version name fps nframes"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_file_is_a_located_error(case):
    text, line, words = BAD_FILES[case]
    with pytest.raises(Mp4fbaError, match=words) as caught:
        parse_bap(text, name="bad.bap")
    assert (caught.value.file, caught.value.line) == ("bad.bap", line)


def test_writer_refusals(tmp_path):
    face_only = Track(fps=25, body=BodyTrack.empty(1))
    face_only.body = None
    with pytest.raises(Mp4fbaError, match="no body part"):
        format_bap(face_only)
    body = BodyTrack.empty(1)
    body.mask[0, 9] = True
    body.values[0, 9] = -VALUE_LIMIT - 1
    with pytest.raises(Mp4fbaError, match="BAP 10"):
        write_bap(Track(fps=25, body=body), tmp_path / "x.bap")
    with pytest.raises(Mp4fbaError, match=r"3.1 or 3.2"):
        format_bap(Track(fps=25, body=BodyTrack.empty(1)), version="2.1")
    assert not list(tmp_path.iterdir()), "no partial output"


values = st.integers(-VALUE_LIMIT, VALUE_LIMIT)


@st.composite
def body_tracks(draw: st.DrawFn) -> Track:
    n = draw(st.integers(0, 4))
    body = BodyTrack.empty(n)
    masked = (
        draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, 295), values), max_size=40))
        if n
        else []
    )
    for frame, column, value in masked:
        body.mask[frame, column] = True
        body.values[frame, column] = value
    fps = draw(st.floats(1e-3, 1e4, allow_nan=False).filter(lambda f: f > 0))
    numbers = draw(st.lists(st.integers(-(10**12), 10**12), min_size=n, max_size=n))
    name = draw(
        st.text(
            st.characters(blacklist_categories=("Cs",), blacklist_characters="\n\r"), max_size=10
        )
    ).strip()
    return Track(fps=fps, body=body, name=name, frame_numbers=numbers)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(body_tracks())
def test_what_the_writer_writes_the_reader_reads_back(track):
    version = "3.2" if track.body.mask[:, 186:].any() else "3.1"
    for write_version in {version, "3.2"}:
        again = read_bap(format_bap(track, version=write_version))
        assert again.equals(track) and again.name == track.name
        assert again.frame_numbers.tolist() == track.frame_numbers.tolist()


valid = "3.1 x 25 2\n" + _mask_line(1, 186) + "\n0 1 2\n" + _mask_line(3) + "\n1 6\n"


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(valid)), st.integers(0, 8), st.text(max_size=6))
def test_damaged_valid_file_only_raises_the_project_error(position, cut, insert):
    with contextlib.suppress(Mp4fbaError):
        read_bap(valid[:position] + insert + valid[position + cut :] + "\n")


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=400), st.sampled_from(["rad1e5", "vreng_deg"]))
def test_garbage_bytes_only_raise_the_project_error(data, units):
    with contextlib.suppress(Mp4fbaError):
        read_bap(data, units=units)
