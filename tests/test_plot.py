"""`mp4fba plot`: PNG curves of FAP/BAP values, parameter selection, I-frame marks and errors."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats import write_bap, write_fap
from mp4fba.params import BAP_GROUPS, FAP_GROUPS, bap, fap
from mp4fba.plot import (
    Animation,
    Parameter,
    curves_of,
    draw_figure,
    figure_size,
    load_animation,
    plot_file,
    select_parameters,
)
from tests.conftest import need_module

matplotlib = need_module("matplotlib")
from matplotlib.image import imread  # noqa: E402 (after importorskip on purpose)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FPS = 25.0
N = 50


def face_track() -> Track:
    """FAPs 3 (a sine), 48 (a ramp) and 19 (sent as 0 only) over N frames; FAP 5 every other frame."""
    face = FaceTrack.empty(N)
    k = np.arange(N)
    face.mask[:, [2, 18, 47]] = True
    face.values[:, 2] = np.round(300 * np.sin(k / 5)).astype(np.int64)
    face.values[:, 47] = 40 * k
    face.mask[::2, 4] = True
    face.values[::2, 4] = -100
    return Track(FPS, face=face, name="test face")


def body_track() -> Track:
    body = BodyTrack.empty(N)
    body.mask[:, [32, 38, 180]] = True  # BAPs 33, 39 and the translation 181
    body.values[:, 32] = np.linspace(0, 50000, N).astype(np.int64)
    body.values[:, 38] = 20000
    body.values[:, 180] = 30
    return Track(FPS, body=body, name="test body")


def both_track() -> Track:
    return Track(FPS, face=face_track().face, body=body_track().body, name="both")


def animation_of(track: Track, intra: np.ndarray | None = None) -> Animation:
    return Animation(track, np.arange(track.n_frames) / track.fps, intra, "test.fap")


@pytest.fixture
def fap_file(tmp_path: Path) -> Path:
    path = tmp_path / "face.fap"
    write_fap(face_track(), path)
    return path


@pytest.fixture
def bap_file(tmp_path: Path) -> Path:
    path = tmp_path / "body.bap"
    write_bap(body_track(), path)
    return path


def numbers(chosen: list[Parameter]) -> list[tuple[str, int]]:
    return [(p.kind, p.number) for p in chosen]


# -- the picture ------------------------------------------------------------------------------


def test_png_has_the_size_asked_for_and_shows_curves(fap_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "curves.png"
    summary = plot_file(fap_file, out, params="3,48", size=(900, 600))
    image = imread(out)
    assert image.shape[:2] == (600, 900)
    assert (summary.width, summary.height) == (900, 600)
    rgb = image[..., :3]
    assert np.mean(np.any(rgb < 0.9, axis=-1)) > 0.02  # far from blank
    first_colour = np.array([31, 119, 180]) / 255  # matplotlib's C0, the first curve
    assert np.sum(np.all(np.abs(rgb - first_colour) < 0.03, axis=-1)) > 300


def test_default_size_grows_with_the_panels(fap_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "all.png"
    summary = plot_file(fap_file, out)  # FAP 3/5 (MNS) and 48 (AU): two panels
    assert len(summary.panels) == 2
    assert imread(out).shape[:2] == (summary.height, summary.width) == figure_size(2)[::-1]


def test_bap_rotations_and_translations_get_their_own_panels(
    bap_file: Path, tmp_path: Path
) -> None:
    summary = plot_file(bap_file, tmp_path / "body.png")
    assert summary.parameters == 3
    assert summary.panels == ("rotation (1e-5 rad)", "translation")


def test_lines_carry_number_and_name_and_only_transmitted_samples() -> None:
    animation = animation_of(face_track())
    figure, _ = draw_figure(animation, [Parameter("FAP", 5), Parameter("FAP", 48)])
    lines = {line.get_label(): line for ax in figure.axes for line in ax.get_lines()}
    five = lines[f"FAP 5 {fap(5).name}"]
    assert np.allclose(five.get_xdata(), np.arange(0, N, 2) / FPS)  # every other frame only
    assert np.all(five.get_ydata() == -100)
    assert np.allclose(lines["FAP 48 head_pitch"].get_ydata(), 40 * np.arange(N))


def test_curves_with_the_same_values_are_drawn_once() -> None:
    face = FaceTrack.empty(10)
    face.mask[:, [5, 6]] = True
    face.values[:, 5] = face.values[:, 6] = np.arange(10) * 7
    figure, summary = draw_figure(
        animation_of(Track(10.0, face=face)), [Parameter("FAP", 6), Parameter("FAP", 7)]
    )
    (line,) = figure.axes[0].get_lines()
    assert line.get_label() == f"FAP 6 {fap(6).name}\n= FAP 7 {fap(7).name}"
    assert (summary.parameters, summary.curves) == (2, 1)


def test_time_window_keeps_the_frames_inside_it() -> None:
    figure, _ = draw_figure(animation_of(face_track()), [Parameter("FAP", 3)], start=0.4, end=1.0)
    (line,) = figure.axes[0].get_lines()
    times = line.get_xdata()
    assert times.min() >= 0.4 and times.max() <= 1.0 and len(times) == 16
    assert figure.axes[0].get_xlim() == (0.4, 1.0)


def test_i_frames_are_marked_as_vertical_lines() -> None:
    intra = np.zeros(N, bool)
    intra[[0, 20, 40]] = True
    figure, summary = draw_figure(animation_of(face_track(), intra), [Parameter("FAP", 3)])
    verticals = [
        line
        for line in figure.axes[0].get_lines()
        if len(set(line.get_xdata())) == 1 and line.get_label().startswith("_")
    ]
    assert sorted(float(v.get_xdata()[0]) for v in verticals) == [0.0, 0.8, 1.6]
    assert summary.intra_frames == 3


def test_an_intra_only_stream_says_so_instead_of_drawing_every_frame() -> None:
    figure, _ = draw_figure(animation_of(face_track(), np.ones(N, bool)), [Parameter("FAP", 3)])
    assert len(figure.axes[0].get_lines()) == 1
    assert "every frame is an I frame" in figure.get_suptitle()


def test_fba_input_is_decoded_and_its_i_frames_found(tmp_path: Path) -> None:
    face = face_track().face
    face.mask[:, 4] = False  # a mask that never changes: I frames only where asked for
    stream = tmp_path / "face.fba"
    stream.write_bytes(encode(Track(FPS, face=face), EncoderSettings(intra_period=20)))
    animation = load_animation(stream)
    assert np.flatnonzero(animation.is_intra).tolist() == [0, 20, 40]
    summary = plot_file(stream, tmp_path / "fba.png", params="3")
    assert summary.intra_frames == 3 and imread(tmp_path / "fba.png").shape[1] == summary.width


def test_mp4_input_plots_its_first_fba_track(tmp_path: Path, capsys) -> None:
    from mp4fba.systems.sources import mux_files

    face = face_track().face
    face.mask[:, 4] = False
    stream = tmp_path / "face.fba"
    stream.write_bytes(
        encode(Track(FPS, face=face), EncoderSettings(intra_period=20, start_codes=True))
    )
    movie = tmp_path / "face.mp4"
    mux_files(movie, fba=stream)
    from_mp4, from_fba = load_animation(movie), load_animation(stream)
    assert np.flatnonzero(from_mp4.is_intra).tolist() == [0, 20, 40]
    assert np.array_equal(from_mp4.times, from_fba.times)
    assert np.array_equal(from_mp4.track.face.values, from_fba.track.face.values)
    out = tmp_path / "mp4.png"
    assert main(["plot", str(movie), "-o", str(out), "--params", "3,48"]) == 0
    assert imread(out).shape[:2] == figure_size(2)[::-1]
    assert "2 parameters" in capsys.readouterr().out


def test_an_mp4_without_an_fba_track_is_a_clear_error(tmp_path: Path, capsys) -> None:
    from mp4fba.systems.sources import mux_files
    from mp4fba.tts.ttsi_file import write_ttsi_file
    from mp4fba.tts.ttsi_speech import text_stream

    speech = tmp_path / "speech.ttsi"
    write_ttsi_file(speech, text_stream([(0.0, "hello")], duration_ms=800.0))
    movie = tmp_path / "speech.mp4"
    mux_files(movie, tts=speech)
    with pytest.raises(Mp4fbaError, match=r"has no FBA track .* its tracks: 1 \(tts\)"):
        load_animation(movie)
    assert main(["plot", str(movie), "-o", str(tmp_path / "x.png")]) == 1
    assert "has no FBA track" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.shared
def test_a_reference_body_stream_plots() -> None:
    path = shared_path("refstreams", "vreng_hi__bq04__std.fba")
    animation = load_animation(path)
    assert animation.is_intra is not None and animation.is_intra.sum() == 8
    figure, summary = draw_figure(animation, select_parameters(animation.track, group="7"))
    labels = {line.get_label() for line in figure.axes[0].get_lines()}
    assert f"BAP 35 {bap(35).name}" in labels
    assert summary.intra_frames == 8


# -- choosing parameters ----------------------------------------------------------------------


def test_params_by_number_range_and_name() -> None:
    track = face_track()
    assert numbers(select_parameters(track, params="3, 48")) == [("FAP", 3), ("FAP", 48)]
    assert numbers(select_parameters(track, params="head_pitch,open_jaw")) == [
        ("FAP", 48),
        ("FAP", 3),
    ]
    sent = FaceTrack.empty(3)
    sent.mask[:, 2:5] = True
    assert numbers(select_parameters(Track(5.0, face=sent), params="3-5")) == [
        ("FAP", 3),
        ("FAP", 4),
        ("FAP", 5),
    ]
    body = body_track()
    assert numbers(select_parameters(body, params="33,39")) == [("BAP", 33), ("BAP", 39)]


def test_a_range_must_be_transmitted_whole() -> None:
    with pytest.raises(Mp4fbaError, match="not transmitted in any frame: FAP 4 lower_t_midlip"):
        select_parameters(face_track(), params="3-5")


def test_both_kinds_need_a_prefix_for_numbers_but_not_for_names() -> None:
    track = both_track()
    with pytest.raises(Mp4fbaError, match="fap:3 or bap:3"):
        select_parameters(track, params="3")
    assert numbers(select_parameters(track, params="fap:3,bap:33")) == [("FAP", 3), ("BAP", 33)]
    assert numbers(select_parameters(track, params="open_jaw,r_elbow_flexion")) == [
        ("FAP", 3),
        ("BAP", 39),
    ]


def test_group_gives_its_transmitted_members() -> None:
    face = face_track()
    assert numbers(select_parameters(face, group="2")) == [("FAP", 3), ("FAP", 5)]
    assert set(FAP_GROUPS[1]) >= {3, 5}
    assert numbers(select_parameters(body_track(), group="7")) == [("BAP", 33), ("BAP", 39)]
    assert set(BAP_GROUPS[6]) >= {33, 39}
    assert numbers(select_parameters(both_track(), group="bap:19")) == [("BAP", 181)]


def test_default_and_active_leave_out_parameters_that_stay_zero(
    fap_file: Path, tmp_path: Path
) -> None:
    chosen = numbers(select_parameters(face_track()))
    assert chosen == [("FAP", 3), ("FAP", 5), ("FAP", 48)]  # FAP 19 is sent, always 0
    assert main(["plot", str(fap_file), "-o", str(tmp_path / "a.png"), "--active"]) == 0
    zero = FaceTrack.empty(5)
    zero.mask[:, 19] = True
    assert numbers(select_parameters(Track(5.0, face=zero))) == [("FAP", 20)]


def test_fap_1_and_2_plot_their_blend_and_intensities() -> None:
    face = FaceTrack.empty(4)
    face.mask[:, :2] = True
    face.viseme[:, 2] = [0, 20, 40, 63]
    face.expression[:, 1] = [5, 6, 7, 8]
    face.expression[:, 3] = 9
    animation = animation_of(Track(10.0, face=face))
    (blend,) = curves_of(animation, Parameter("FAP", 1))
    assert blend.label == "FAP 1 viseme_blend" and blend.values.tolist() == [0, 20, 40, 63]
    one, two = curves_of(animation, Parameter("FAP", 2))
    assert one.values.tolist() == [5, 6, 7, 8] and two.values.tolist() == [9] * 4


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("69", "there is no FAP 69: FAPs are numbered 1 to 68"),
        ("0", "there is no FAP 0"),
        ("no_such_fap", "no FAP is called 'no_such_fap'"),
        ("19x", "not a parameter number"),
        ("5-3", "runs backwards"),
        ("bap:33", "this input has no BAPs at all"),
        ("xyz:3", "prefix is fap: or bap:"),
        (",", "names no parameter"),
        ("4", "not transmitted in any frame: FAP 4"),
    ],
)
def test_unknown_or_absent_parameters_are_refused(params: str, message: str) -> None:
    with pytest.raises(Mp4fbaError, match=message):
        select_parameters(face_track(), params=params)


@pytest.mark.parametrize(
    ("group", "message"),
    [
        ("11", "there is no FAP group '11': FAP groups are numbered 1 to 10"),
        ("x", "there is no FAP group"),
        ("9", "no parameter of FAP group 9"),
    ],
)
def test_bad_groups_are_refused(group: str, message: str) -> None:
    with pytest.raises(Mp4fbaError, match=message):
        select_parameters(face_track(), group=group)


def test_bap_numbers_stop_at_296() -> None:
    with pytest.raises(Mp4fbaError, match="there is no BAP 297"):
        select_parameters(body_track(), params="297")


@given(st.text(alphabet="0123456789,:-abfpx _", max_size=12))
@settings(max_examples=150, deadline=None)
def test_any_params_text_selects_or_raises_mp4fba_error(text: str) -> None:
    try:
        chosen = select_parameters(both_track(), params=text)
    except Mp4fbaError:
        return
    assert chosen and all(1 <= p.number <= (68 if p.kind == "FAP" else 296) for p in chosen)


# -- the command line -------------------------------------------------------------------------


def test_cli_writes_the_png_and_says_what_it_shows(fap_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "sub" / "cli.png"
    assert (
        main(
            [
                "plot",
                str(fap_file),
                "-o",
                str(out),
                "--params",
                "3",
                "--from",
                "0.2",
                "--to",
                "1.5",
                "--size",
                "800x500",
            ]
        )
        == 0
    )
    assert imread(out).shape[:2] == (500, 800)
    said = capsys.readouterr().out
    assert "1 parameter" in said and "0.20 s to 1.50 s" in said and "800x500 px" in said


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--params", "70"], "there is no FAP 70"),
        (["--group", "12"], "there is no FAP group"),
        (["--from", "3"], "--from 3 s is not before the last frame"),
        (["--from", "1", "--to", "0.5"], "--to .0.5 s. must come after --from"),
        (["--from", "0.01", "--to", "0.02"], "no frame lies between"),
        (["--size", "big"], "not WIDTHxHEIGHT"),
        (["--size", "50x50"], "out of range"),
    ],
)
def test_cli_errors_leave_no_file(fap_file: Path, tmp_path: Path, capsys, extra, message) -> None:
    out = tmp_path / "bad.png"
    assert main(["plot", str(fap_file), "-o", str(out), *extra]) == 1
    assert not out.exists() and not list(tmp_path.glob("*.part"))
    assert __import__("re").search(message, capsys.readouterr().err)


def test_cli_refuses_inputs_it_cannot_plot(tmp_path: Path, capsys) -> None:
    mp4 = tmp_path / "movie.mp4"
    mp4.write_bytes(b"\x00\x00\x00\x18ftypisom" + bytes(12))
    assert main(["plot", str(mp4), "-o", str(tmp_path / "x.png")]) == 1
    assert "looks like an MP4 file" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "missing.fap"), "-o", str(tmp_path / "x.png")]) == 1
    assert "cannot open the input" in capsys.readouterr().err


def test_missing_matplotlib_is_a_clear_error(fap_file: Path, tmp_path: Path, monkeypatch) -> None:
    for name in list(sys.modules):
        if name == "matplotlib" or name.startswith("matplotlib."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(
        Mp4fbaError, match=r"needs matplotlib: install it with pip install 'mp4fba\[plot\]'"
    ):
        plot_file(fap_file, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_demo_step_plots_the_bundled_face(tmp_path: Path) -> None:
    from mp4fba.cli.plot import demo_step

    lines = demo_step(EXAMPLES, tmp_path)
    image = imread(tmp_path / "xface_joy_curves.png")
    assert image.shape[1] == 1400 and "xface_joy_curves.png" in lines[0]
    assert any("wave_curves.png" in line for line in lines) == (EXAMPLES / "wave.bap").exists()


def test_plot_names_what_a_wrong_input_is(tmp_path: Path, capsys):
    (tmp_path / "s.ttsi").write_bytes(b"TTSI" + bytes(20))
    (tmp_path / "x.bvh").write_text("HIERARCHY\nROOT Hips\n{\n}\n")
    assert main(["plot", str(tmp_path / "s.ttsi"), "-o", str(tmp_path / "a.png")]) == 1
    assert ".ttsi speech file" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "x.bvh"), "-o", str(tmp_path / "b.png")]) == 1
    err = capsys.readouterr().err
    assert "BVH motion capture" in err and "mp4fba bvh" in err
    assert not list(tmp_path.glob("*.png"))


def test_plot_prints_reader_warnings(tmp_path: Path, capsys):
    pytest.importorskip("matplotlib")
    source = tmp_path / "w.fap"
    source.write_text("2.1 w 25 9\n" + " ".join(["0", "0", "1"] + ["0"] * 65) + "\n0 5\n")
    assert main(["plot", str(source), "-o", str(tmp_path / "w.png")]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "announces 9 frames" in err


def test_plot_follows_the_output_extension_or_refuses_it(tmp_path: Path, capsys):
    pytest.importorskip("matplotlib")
    source = shared_path("data", "fap", "xface_joy.fap")
    assert main(["plot", str(source), "-o", str(tmp_path / "c.svg")]) == 0
    assert (tmp_path / "c.svg").read_bytes().lstrip().startswith(b"<?xml")
    assert main(["plot", str(source), "-o", str(tmp_path / "c.pdf")]) == 0
    assert (tmp_path / "c.pdf").read_bytes().startswith(b"%PDF")
    assert main(["plot", str(source), "-o", str(tmp_path / "c.jpg")]) == 1
    assert "not .jpg" in capsys.readouterr().err and not (tmp_path / "c.jpg").exists()
