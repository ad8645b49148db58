"""The .fap reader and writer: every shared dialect, fbaref's reading, errors, round trips."""

from __future__ import annotations

import contextlib
import itertools
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, shared_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.animation import FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats import animation_kind, parse_animation, read_animation
from mp4fba.formats._ascii import VALUE_LIMIT, round_half_away
from mp4fba.formats.fapfile import format_fap, parse_fap, read_fap, write_fap

SHARED_FAPS = ["xface_joy", "greta_AU_Interpolation_2", "vreng_eyes"]
ZEROS_68 = " ".join(["0"] * 68)


def _mask_line(*set_faps: int, length: int = 68) -> str:
    bits = ["0"] * length
    for number in set_faps:
        bits[number - 1] = "1"
    return " ".join(bits)


def _decoded_frames(path: Path) -> list[tuple[list[int], list[int]]]:
    """(mask, values) per frame of a fbaref .dec.txt, FAP part."""
    frames: list[tuple[list[int], list[int]]] = []
    mask: list[int] = []
    for line in path.read_text().splitlines():
        if line.startswith("FAPMASK "):
            mask = [int(t) for t in line.split()[1:]]
        elif line.startswith("FAP "):
            frames.append((mask, [int(t) for t in line.split()[2:]]))
    return frames


def _file_values(face: FaceTrack, k: int) -> list[int]:
    values: list[int] = []
    if face.mask[k, 0]:
        values += face.viseme[k].tolist()
    if face.mask[k, 1]:
        values += face.expression[k].tolist()
    return values + face.values[k, 2:][face.mask[k, 2:]].tolist()


@pytest.mark.parametrize("stem", SHARED_FAPS)
def test_shared_file_reads_as_fbaref_reads_it(stem):
    parsed = parse_fap(shared_path("data", "fap", f"{stem}.fap"))
    face = parsed.track.face
    assert face is not None and parsed.warnings == []
    decoded = _decoded_frames(shared_path("refstreams", f"{stem}__fq00.dec.txt"))
    assert len(decoded) == face.n_frames == parsed.header_frames
    for k, (mask, values) in enumerate(decoded):
        assert face.mask[k].astype(int).tolist() == mask
        assert _file_values(face, k) == values


def test_shared_dialects_headers_and_frame_numbers():
    joy = parse_fap(shared_path("data", "fap", "xface_joy.fap"))
    assert joy.track.name == r"C:\Users\balci\Work\FACE\exml2fap\files\TempFile"
    assert (joy.version, joy.track.fps, joy.track.n_frames, joy.mask_length) == (
        "2.1",
        25.0,
        108,
        68,
    )
    assert joy.track.frame_numbers.tolist() == list(range(108))
    assert joy.track.face.mask[0].sum() == 42
    greta = parse_fap(shared_path("data", "fap", "greta_AU_Interpolation_2.fap"))
    assert (greta.track.name, greta.mask_length, greta.track.n_frames) == (
        "AU Interpolation_2.fap",
        69,
        1,
    )
    eyes = parse_fap(shared_path("data", "fap", "vreng_eyes.fap"))
    assert (eyes.version, eyes.track.fps, eyes.track.name) == ("2.0", 2.0, "eyes.fap")
    assert eyes.track.frame_numbers.tolist() == list(range(1, 53))
    assert np.flatnonzero(eyes.track.face.mask[0]).tolist() == list(range(18, 26))


@pytest.mark.parametrize("stem", SHARED_FAPS)
def test_shared_file_round_trips(stem, tmp_path):
    track = read_fap(shared_path("data", "fap", f"{stem}.fap"))
    write_fap(track, tmp_path / "out.fap")
    again = read_fap(tmp_path / "out.fap")
    assert again.equals(track) and again.name == track.name
    assert again.frame_numbers.tolist() == track.frame_numbers.tolist()
    assert format_fap(again) == (tmp_path / "out.fap").read_text()


def test_example_in_repository_matches_shared_copy():
    example = REPO / "examples" / "xface_joy.fap"
    assert read_fap(example).equals(read_fap(shared_path("data", "fap", "xface_joy.fap")))


def test_read_animation_by_extension_and_content(tmp_path):
    text = "2.1 x 25 1\n" + _mask_line(3) + "\n0 5\n"
    (tmp_path / "a.txt").write_text(text)
    assert animation_kind(tmp_path / "a.txt") == "fap"
    assert read_animation(tmp_path / "a.txt").face.values[0, 2] == 5
    (tmp_path / "b.fap").write_text(text.replace("2.1", "9.9"))
    assert read_animation(tmp_path / "b.fap").face is not None
    (tmp_path / "c.dat").write_text("9.9 x 25 1\n" + _mask_line(3) + "\n0 5\n")
    assert animation_kind(tmp_path / "c.dat") == "fap"
    (tmp_path / "d.dat").write_text("9.9 x 25 0\n")
    with pytest.raises(Mp4fbaError, match=r"\.fap or \.bap"):
        read_animation(tmp_path / "d.dat")
    assert parse_animation(tmp_path / "c.dat").warnings[0].line == 1


def test_fap1_takes_four_values_and_fap2_six():
    text = "2.1 high level 25 1\n" + _mask_line(1, 2, 3, 68) + "\n7 3 5 40 1 2 30 4 20 1 0 -11 12\n"
    track = read_fap(text)
    face = track.face
    assert face.viseme[0].tolist() == [3, 5, 40, 1]
    assert face.expression[0].tolist() == [2, 30, 4, 20, 1, 0]
    assert face.values[0, 2] == -11 and face.values[0, 67] == 12
    assert face.values[0, :2].tolist() == [0, 0]
    assert track.frame_numbers.tolist() == [7] and track.name == "high level"
    assert read_fap(format_fap(track)).equals(track)


@pytest.mark.parametrize(
    "fap, greta_line, full_line",
    [
        (1, "7", "7 0 0 0"),
        (2, "4", "4 0 0 0 0 0"),
    ],
)
def test_greta_single_value_for_fap1_or_fap2_codes_as_the_reference_encoder(
    fap, greta_line, full_line
):
    header = "2.1 greta 25 2\n"
    greta = parse_fap(header + "".join(f"{_mask_line(fap)}\n{n} {greta_line}\n" for n in (0, 1)))
    assert len(greta.warnings) == 1 and greta.warnings[0].line == 3
    assert "one value for FAP" in greta.warnings[0].message
    assert "2 data lines" in greta.warnings[0].message
    full = parse_fap(header + "".join(f"{_mask_line(fap)}\n{n} {full_line}\n" for n in (0, 1)))
    assert greta.track.equals(full.track)
    # fbaref fills missing values with 0: the same track, so the same bytes
    assert encode(greta.track, EncoderSettings()) == encode(full.track, EncoderSettings())
    fields = greta.track.face.viseme if fap == 1 else greta.track.face.expression
    assert fields[0, 0] == int(greta_line) and not fields[0, 1:].any()


def test_greta_single_values_keep_the_low_level_faps_in_place():
    parsed = parse_fap("2.1 g 25 1\n" + _mask_line(1, 2, 3, 5) + "\n0 7 4 -10 20\n")
    face = parsed.track.face
    assert face.viseme[0].tolist() == [7, 0, 0, 0]
    assert face.expression[0].tolist() == [4, 0, 0, 0, 0, 0]
    assert face.values[0, [2, 4]].tolist() == [-10, 20]
    assert "FAP 1 (viseme_select1) and FAP 2" in parsed.warnings[0].message


def test_gaps_in_frame_numbers_give_one_warning():
    frame = _mask_line(3) + "\n{} 1\n"
    parsed = parse_fap("2.1 g 25 4\n" + "".join(frame.format(n) for n in (0, 1, 5, 9)))
    (warning,) = parsed.warnings
    assert "from 1 to 5 (2 such places)" in warning.message and warning.line == 7


def test_comments_blank_lines_crlf_and_spacing():
    text = (
        "# made by hand\r\n\r\n   \t\r\n2.1   two  spaced   names 12.5 2\r\n"
        "# a comment between frames\r\n" + _mask_line(3).replace(" ", "\t") + " \r\n"
        "1   -4\r\n  # indented comment\r\n" + _mask_line(3) + "\r\n2 +4\r\n"
    )
    parsed = parse_fap(text)
    assert parsed.track.name == "two  spaced   names"
    assert parsed.track.fps == 12.5 and parsed.warnings == []
    assert parsed.track.face.values[:, 2].tolist() == [-4, 4]
    assert parsed.track.frame_numbers.tolist() == [1, 2]


def test_header_without_name_and_bytes_input():
    track = read_fap(("2.1 30 1\n" + _mask_line(4) + "\n0 9\n").encode())
    assert (track.name, track.fps) == ("", 30.0)
    assert read_fap(format_fap(track)).name == ""


@pytest.mark.parametrize(
    "token, value",
    [
        ("2.5", 3),
        ("-2.5", -3),
        ("2.4999", 2),
        ("0.5", 1),
        ("-0.5", -1),
        ("1e2", 100),
        ("-.5", -1),
        ("7.", 7),
        ("+3", 3),
        ("0.49999999999999994", 0),
        ("-0", 0),
    ],
)
def test_values_round_half_away_from_zero(token, value):
    track = read_fap("2.1 r 25 1\n" + _mask_line(5) + f"\n0 {token}\n")
    assert track.face.values[0, 4] == value


def test_round_half_away_function():
    assert [round_half_away(x) for x in (1.5, -1.5, 2.5, -2.5, 0.4, -0.6)] == [2, -2, 3, -3, 0, -1]


def test_lenient_rules_give_warnings():
    parsed = parse_fap("2.7 w 25 5\n" + _mask_line(3, 69, length=69) + "\n0 1\n")
    messages = [w.message for w in parsed.warnings]
    assert any("version 2.7" in m for m in messages)
    assert any("announces 5 frames" in m for m in messages)
    assert any("69th" in m for m in messages)
    assert all(w.line is not None for w in parsed.warnings)
    assert parsed.track.face.mask[0].sum() == 1


def test_latin1_file_is_read_with_a_warning():
    parsed = parse_fap(b"2.1 caf\xe9 25 1\n" + _mask_line(3).encode() + b"\n0 1\n")
    assert parsed.track.name == "café" and "Latin-1" in parsed.warnings[0].message


BAD_FILES = {
    "empty": ("", None, "empty"),
    "comments only": ("# x\n\n", None, "empty"),
    "short header": ("2.1 25\n", 1, "version name fps nframes"),
    "version": ("v2 x 25 1\n", 1, "version"),
    "fps": ("2.1 x fast 1\n", 1, "frame rate"),
    "zero fps": ("2.1 x 0 1\n", 1, "frame rate"),
    "nan fps": ("2.1 x nan 1\n", 1, "frame rate"),
    "count": ("2.1 x 25 1.5\n", 1, "number of frames"),
    "negative count": ("2.1 x 25 -1\n", 1, "number of frames"),
    "mask token": ("2.1 x 25 1\n" + _mask_line(3).replace("1", "2", 1) + "\n0 1\n", 2, "0 or 1"),
    "mask word": ("2.1 x 25 1\n" + "yes " + ZEROS_68[2:] + "\n0\n", 2, "0 or 1"),
    "mask length": ("2.1 x 25 1\n" + ZEROS_68[2:] + "\n0\n", 2, "68 or 69"),
    "bap mask": ("2.1 x 25 1\n" + " ".join(["0"] * 186) + "\n0\n", 2, "68 or 69"),
    "mixed lengths": ("2.1 x 25 2\n" + ZEROS_68 + "\n0\n" + ZEROS_68 + " 0\n1\n", 4, "first one"),
    "odd line": ("2.1 x 25 1\n" + ZEROS_68 + "\n0\n" + ZEROS_68 + "\n", 4, "data line"),
    "too few": ("2.1 x 25 1\n" + _mask_line(3, 4) + "\n0 1\n", 3, "asks for 2"),
    "too many": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 1 2\n", 3, "asks for 1"),
    "fap1 as two values": ("2.1 x 25 1\n" + _mask_line(1) + "\n0 3 4\n", 3, "4 for FAP 1"),
    "word value": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 ten\n", 3, "must be a number"),
    "hex value": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 0x10\n", 3, "must be a number"),
    "underscore": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 1_0\n", 3, "must be a number"),
    "inf value": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 1e999\n", 3, "outside the range"),
    "big value": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 2147483648\n", 3, "outside the range"),
    "huge digits": ("2.1 x 25 1\n" + _mask_line(3) + "\n0 " + "9" * 5000 + "\n", 3, "outside"),
    "frame number": ("2.1 x 25 1\n" + _mask_line(3) + "\n0.5 1\n", 3, "frame number"),
    "frame digits": ("2.1 x 25 1\n" + _mask_line(3) + "\n" + "1" * 5000 + " 1\n", 3, "frame"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_file_is_a_located_error(case):
    text, line, words = BAD_FILES[case]
    with pytest.raises(Mp4fbaError, match=words) as caught:
        parse_fap(text, name="bad.fap")
    assert caught.value.file == "bad.fap" and caught.value.line == line
    assert str(caught.value).startswith("bad.fap")


def test_error_column_points_at_the_token():
    with pytest.raises(Mp4fbaError) as caught:
        parse_fap("2.1 x 25 1\n" + _mask_line(3, 4) + "\n0  7 oops\n")
    assert (caught.value.line, caught.value.column) == (3, 6)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(Mp4fbaError, match="cannot read") as caught:
        read_fap(tmp_path / "none.fap")
    assert caught.value.file.endswith("none.fap")
    with pytest.raises(Mp4fbaError, match="cannot read"):
        read_fap(tmp_path)
    with pytest.raises(Mp4fbaError):
        read_fap(12)  # type: ignore[arg-type]


def test_writer_refusals(tmp_path):
    body_only = Track(fps=25, body=None, face=FaceTrack.empty(1))
    body_only.face = None
    with pytest.raises(Mp4fbaError, match="no face part"):
        format_fap(body_only)
    face = FaceTrack.empty(1)
    face.mask[0, 2] = True
    face.values[0, 2] = VALUE_LIMIT + 1
    with pytest.raises(Mp4fbaError, match="FAP 3"):
        write_fap(Track(fps=25, face=face), tmp_path / "x.fap")
    assert not list(tmp_path.iterdir()), "no partial output"
    with pytest.raises(Mp4fbaError, match="line break"):
        format_fap(Track(fps=25, face=FaceTrack.empty(1), name="a\nb"))


def test_writer_output_layout():
    face = FaceTrack.empty(2)
    face.mask[:, 2] = True
    face.values[:, 2] = [5, -6]
    text = format_fap(Track(fps=29.97, face=face, name=" padded "))
    lines = text.split("\n")
    assert lines[0] == "2.1 padded 29.97 2" and lines[-1] == ""
    assert lines[1] == _mask_line(3) and lines[2] == "0 5" and lines[4] == "1 -6"


names = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="\n\r"), max_size=12
)
values = st.integers(-VALUE_LIMIT, VALUE_LIMIT)


@st.composite
def face_tracks(draw: st.DrawFn) -> Track:
    n = draw(st.integers(0, 5))
    face = FaceTrack.empty(n)
    face.mask[:] = np.array(
        draw(st.lists(st.lists(st.booleans(), min_size=68, max_size=68), min_size=n, max_size=n)),
        bool,
    ).reshape(n, 68)
    face.values[:, 2:] = np.array(
        draw(st.lists(values, min_size=66 * n, max_size=66 * n)), np.int64
    ).reshape(n, 66)
    face.viseme[:] = np.array(
        draw(st.lists(values, min_size=4 * n, max_size=4 * n)), np.int64
    ).reshape(n, 4)
    face.expression[:] = np.array(
        draw(st.lists(values, min_size=6 * n, max_size=6 * n)), np.int64
    ).reshape(n, 6)
    fps = draw(st.floats(1e-6, 1e6, allow_nan=False, allow_infinity=False).filter(lambda f: f > 0))
    numbers = draw(st.lists(st.integers(-(2**63) + 1, 2**63 - 1), min_size=n, max_size=n))
    return Track(fps=fps, face=face, name=draw(names).strip(), frame_numbers=numbers)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(face_tracks())
def test_what_the_writer_writes_the_reader_reads_back(track):
    parsed = parse_fap(format_fap(track) + "")
    again = parsed.track
    assert again.equals(track)
    assert again.name == track.name
    numbers = track.frame_numbers.tolist()
    assert again.frame_numbers.tolist() == numbers
    consecutive = all(b == a + 1 for a, b in itertools.pairwise(numbers))
    assert [w.message.split(" go ")[0] for w in parsed.warnings] == (
        [] if consecutive else ["the frame numbers"]
    )


valid = "2.1 x 25 2\n" + _mask_line(1, 3) + "\n0 1 2 3 4 5\n" + _mask_line(3) + "\n1 6\n"


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=300))
def test_garbage_text_only_raises_the_project_error(text):
    with contextlib.suppress(Mp4fbaError):
        parse_fap(text + "\n")


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300))
def test_garbage_bytes_only_raise_the_project_error(data):
    with contextlib.suppress(Mp4fbaError):
        parse_fap(data)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(valid)), st.integers(0, 8), st.text(max_size=6))
def test_damaged_valid_file_only_raises_the_project_error(position, cut, insert):
    damaged = valid[:position] + insert + valid[position + cut :]
    try:
        track = read_fap(damaged + "\n")
    except Mp4fbaError:
        return
    assert track.face is not None and track.face.n_frames <= 3
