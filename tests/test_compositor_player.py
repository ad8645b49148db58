"""The pipeline: sync with the speech, files lacking parts, broken streams, the XMT-A avatar."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mp4fba.animation import FaceTrack, Track
from mp4fba.compositor.avatar import default_face, feature_point_bindings
from mp4fba.compositor.face import FaceDeformer
from mp4fba.compositor.player import Player, render_to_files
from mp4fba.compositor.sources import Presentation, Speech, load_mp4, load_parts
from mp4fba.compositor.timeline import FaceSchedule
from mp4fba.errors import Mp4fbaError
from tests.conftest import missing, need_tool

pytestmark = pytest.mark.usefixtures("needs_moderngl")

REPO = Path(__file__).resolve().parents[1]
FPS = 30.0


@pytest.fixture(scope="module")
def spoken():
    from mp4fba.tts import espeak

    try:
        return espeak.synthesize("Hello there <FAP 2 1 60 300>everybody, good day.")
    except Mp4fbaError as error:
        missing("espeak-ng", str(error))


def speech_presentation(spoken) -> Presentation:
    from mp4fba.tts.converter import speech_to_track

    track = speech_to_track(spoken, FPS)
    return Presentation(
        face=default_face(),
        track=track,
        times=np.arange(track.n_frames) / FPS,
        speech=Speech(np.asarray(spoken.samples, np.int16), spoken.sample_rate, "test"),
    )


def test_the_video_lasts_as_long_as_the_speech(spoken) -> None:
    player = Player(speech_presentation(spoken), (160, 120), FPS)
    frames = len(player.frame_times())
    assert abs(frames / FPS - spoken.duration) <= 1 / FPS


def test_a_viseme_at_time_t_shows_in_frame_round_t_fps(spoken) -> None:
    from mp4fba.tts.converter import viseme_keys

    presentation = speech_presentation(spoken)
    player = Player(presentation, (160, 120), FPS)
    keys = viseme_keys(spoken.phonemes, spoken.voice)
    face = presentation.track.face
    checked = 0
    for i in range(1, len(keys.times) - 1):
        viseme, t = int(keys.visemes[i]), float(keys.times[i])
        if viseme == 0 or viseme in (keys.visemes[i - 1], keys.visemes[i + 1]):
            continue
        k = round(t * FPS)
        assert player.face_schedule.index(k / FPS) == k

        def weight(frame: int, viseme: int = viseme) -> float:
            select1, select2, blend = face.viseme[frame, :3]
            return (blend / 63 if select1 == viseme else 0.0) + (
                1 - blend / 63 if select2 == viseme else 0.0
            )

        # the viseme is on show in frame k, at or near its peak (a short phoneme shares it)
        assert weight(k) > 0.3 and weight(k) >= max(weight(k - 2), weight(k + 2))
        shown = player.parameters(k / FPS)[0]
        sent = face.mask[k].copy()
        sent[:2] = False
        expected = face.values[k] + player.face_schedule.expression_part(k / FPS)
        assert np.allclose(shown[sent], expected[sent])
        checked += 1
    assert checked >= 3


def test_a_bookmarked_expression_starts_in_the_frame_of_its_word(spoken) -> None:
    player = Player(speech_presentation(spoken), (160, 120), FPS)
    mark = spoken.bookmarks[0]
    words = [w.start for w in spoken.words]
    assert min(abs(w - mark.time) for w in words) < 1e-6  # the mark sits on a word start
    parts = [
        np.abs(player.face_schedule.expression_part(k / FPS)).sum()
        for k in range(len(player.frame_times()))
    ]
    first = next(k for k, v in enumerate(parts) if v > 0)
    assert first == int(np.floor(mark.time * FPS)) + 1


def test_values_hold_between_decoded_frames() -> None:
    face = FaceTrack.empty(3)
    face.mask[0, 2] = face.mask[2, 2] = True
    face.values[0, 2], face.values[2, 2] = 100, 300
    face.mask[1, 48] = True
    face.values[1, 48] = 5000
    schedule = FaceSchedule(face, np.array([0.0, 0.5, 1.0]))
    assert schedule.at(-0.1)[2] == 0
    assert schedule.at(0.49)[2] == 100 and schedule.at(0.49)[48] == 0
    assert schedule.at(0.5)[2] == 100 and schedule.at(0.7)[48] == 5000
    assert schedule.at(1.0)[2] == 300 and schedule.at(9.0)[48] == 5000


def test_unsent_faps_follow_their_symmetric_and_inner_lip_partners() -> None:
    face = FaceTrack.empty(1)
    face.mask[0, [11, 30]] = True  # raise_l_cornerlip (12), raise_l_i_eyebrow (31)
    face.values[0, 11], face.values[0, 30] = 120, 200
    values = FaceSchedule(face, np.array([0.0])).at(0.0)
    assert values[12] == 120  # raise_r_cornerlip from its left partner
    assert values[58] == 120 and values[59] == 120  # the outer lip corners follow the inner ones
    assert values[31] == 200 and values[2] == 0


def test_render_writes_a_video_with_sound_and_a_sheet(spoken, tmp_path: Path) -> None:
    need_tool("ffprobe")
    out = tmp_path / "talk.mp4"
    result = render_to_files(
        speech_presentation(spoken),
        out,
        size=(160, 120),
        fps=FPS,
        sheet=tmp_path / "sheet.png",
        gif=tmp_path / "talk.gif",
        duration=1.0,
    )
    assert result.frames == 30
    probe = json.loads(
        subprocess.run(
            ["ffprobe", "-v", "error", "-show_streams", "-of", "json", str(out)],
            capture_output=True,
            check=True,
        ).stdout
    )
    kinds = {s["codec_type"]: s for s in probe["streams"]}
    assert kinds["video"]["codec_name"] == "h264" and int(kinds["video"]["nb_frames"]) == 30
    assert kinds["audio"]["codec_name"] == "aac"
    assert (tmp_path / "sheet.png").stat().st_size > 0 and (
        tmp_path / "talk.gif"
    ).stat().st_size > 0
    assert not list(tmp_path.glob(".*part*"))


def test_a_failure_mid_render_leaves_no_file(
    spoken, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = {"n": 0}
    original = Player.pose  # each frame is posed once, in frames() as in frame()

    def failing(self, t):
        calls["n"] += 1
        if calls["n"] == 4:
            raise Mp4fbaError("stop here")
        return original(self, t)

    monkeypatch.setattr(Player, "pose", failing)
    with pytest.raises(Mp4fbaError, match="stop here"):
        render_to_files(
            speech_presentation(spoken),
            tmp_path / "x.mp4",
            size=(160, 120),
            frames_dir=tmp_path / "frames",
            duration=1.0,
        )
    assert not (tmp_path / "x.mp4").exists()
    assert not list(tmp_path.glob(".*")) and not list((tmp_path / "frames").glob("*.png"))


@pytest.fixture(scope="module")
def fba_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mp4fba.fba.encoder import encode

    face = FaceTrack.empty(20)
    face.mask[:, 2] = True
    face.values[:, 2] = np.linspace(0, 600, 20).astype(int)
    path = tmp_path_factory.mktemp("fba") / "jaw.fba"
    path.write_bytes(encode(Track(fps=FPS, face=face)))
    return path


def test_an_fba_only_file_renders_and_says_what_is_missing(fba_file: Path, tmp_path: Path) -> None:
    from mp4fba.systems.sources import mux_files

    mp4 = tmp_path / "fba.mp4"
    mux_files(mp4, fba=fba_file)
    presentation = load_mp4(mp4)
    notes = " ".join(presentation.notes)
    assert "no TTSI" in notes and "no scene" in notes
    assert presentation.face is not None and presentation.speech is None
    result = render_to_files(presentation, None, size=(160, 120), sheet=tmp_path / "s.png")
    assert result.frames == 20


def test_a_scene_without_fdp_or_bdp_shows_the_default_models(fba_file: Path) -> None:
    presentation = load_parts(scene=REPO / "examples" / "face_body_tts.xmt", fba=fba_file)
    notes = " ".join(presentation.notes)
    assert "default face" in notes and "default body" in notes and "silent" in notes
    assert presentation.face is not None and presentation.body is not None


def test_a_broken_fba_stream_stops_before_any_output(fba_file: Path, tmp_path: Path) -> None:
    data = bytearray(fba_file.read_bytes())
    bad = tmp_path / "bad.fba"
    bad.write_bytes(bytes(data[: len(data) // 2]))
    from mp4fba.compositor.player import render_file

    with pytest.raises(Mp4fbaError):
        render_file(None, str(tmp_path / "out.mp4"), fba=str(bad))
    assert not (tmp_path / "out.mp4").exists()


def test_the_avatar_scene_reads_back_through_the_xmt_reader(tmp_path: Path) -> None:
    from bifs.xmt import read_xmt
    from mp4fba.compositor.avatar import write_avatar_scenes
    from mp4fba.compositor.scene import face_model_from_node, find_nodes
    from mp4fba.compositor.sources import first_root

    [path] = write_avatar_scenes(tmp_path, only=("avatar_face.xmt",))
    root = first_root(read_xmt(path.read_bytes(), str(path)), str(path))
    model, notes = face_model_from_node(find_nodes(root, "Face")[0])
    assert notes == [] and sorted(model.tables) == list(range(3, 69))
    faps = np.zeros(68)
    faps[2], faps[48] = 512, 30000
    read = FaceDeformer(model)
    made = FaceDeformer(default_face())
    for name in ("2.1", "9.3", "3.5"):
        a = read.feature_point(read.deform(faps), name, feature_point_bindings())
        b = made.feature_point(made.deform(faps), name, feature_point_bindings())
        assert np.allclose(a, b, atol=2e-5)


def test_a_fit_fills_a_fap_from_the_faps_it_depends_on() -> None:
    from mp4fba.compositor.fill import Fit

    face = FaceTrack.empty(1)
    face.mask[0, 2] = True  # open_jaw sent
    face.values[0, 2] = 400
    fit = Fit(faps=[3, 18], graph=[0, 1], coefs=[0.25])  # depress_chin = 0.25 x open_jaw
    values = FaceSchedule(face, np.array([0.0]), fit).at(0.0)
    assert values[17] == 100
    assert FaceSchedule(face, np.array([0.0])).at(0.0)[17] == 0


def test_the_scenes_own_fap_and_bap_commands_animate_it() -> None:
    presentation = load_parts(scene=REPO / "examples" / "face_body_tts.xmt")
    assert any("commands animate" in note for note in presentation.notes)
    player = Player(presentation, (160, 120), FPS)
    faps, baps, _ = player.parameters(0.2)
    assert faps[2] == 0 and baps[33] == 0
    faps, baps, _ = player.parameters(0.5)
    assert faps[2] == 300 and baps[33] == 30000  # open_jaw, l_shoulder_abduct at 0.4 s
    faps, baps, _ = player.parameters(0.9)
    assert faps[2] == 50 and faps[48] == 5000 and baps[34] == 30000


def test_a_truncated_mp4_stops_with_the_project_error_and_writes_nothing(
    fba_file: Path, tmp_path: Path
) -> None:
    from mp4fba.compositor.player import render_file
    from mp4fba.systems.sources import mux_files

    mp4 = tmp_path / "whole.mp4"
    mux_files(mp4, fba=fba_file)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(mp4.read_bytes()[:-40])
    with pytest.raises(Mp4fbaError):
        render_file(str(cut), str(tmp_path / "out.mp4"), sheet=str(tmp_path / "s.png"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mp4", "whole.mp4"]


def test_two_renders_of_the_same_file_are_identical(fba_file: Path, tmp_path: Path) -> None:
    from mp4fba.compositor.player import render_file
    from mp4fba.systems.sources import mux_files

    mp4 = tmp_path / "in.mp4"
    mux_files(mp4, fba=fba_file)
    for run in ("a", "b"):
        render_file(
            str(mp4),
            str(tmp_path / f"{run}.mp4"),
            size=(160, 120),
            frames=str(tmp_path / run),
        )
    first = sorted((tmp_path / "a").glob("*.png"))
    assert len(first) == 20
    for path in first:
        assert path.read_bytes() == (tmp_path / "b" / path.name).read_bytes()
    assert (tmp_path / "a.mp4").read_bytes() == (tmp_path / "b.mp4").read_bytes()


def test_the_avatar_body_survives_bifs_coding_in_an_mp4(tmp_path: Path) -> None:
    from mp4fba.animation import BodyTrack
    from mp4fba.compositor.avatar import default_body, write_avatar_scenes
    from mp4fba.fba.encoder import encode
    from mp4fba.systems.sources import mux_files

    [scene] = write_avatar_scenes(tmp_path, only=("avatar_body.xmt",))
    body = BodyTrack.empty(10)
    body.mask[:, 37] = True  # l_elbow_flexion
    body.values[:, 37] = 60000
    fba = tmp_path / "arm.fba"
    fba.write_bytes(encode(Track(fps=FPS, body=body)))
    mp4 = tmp_path / "body.mp4"
    mux_files(mp4, scene=scene, fba=fba)
    presentation = load_mp4(mp4)
    assert presentation.face is None and presentation.body is not None
    read = {s.mesh.name: s for s in presentation.body.segments}
    made = {s.mesh.name: s for s in default_body().segments}
    assert sorted(read) == sorted(made)
    # positions are quantised in POSITION_BITS over the scene's box: within one step
    from mp4fba.compositor.scene_nodes import POSITION_BITS

    every = np.concatenate([s.mesh.points for s in made.values()])
    step = 1.01 * float(np.ptp(every, axis=0).max()) / (2**POSITION_BITS - 1)
    for name, segment in made.items():
        assert read[name].joint == segment.joint
        assert np.allclose(read[name].mesh.points, segment.mesh.points, atol=step, rtol=0)
    player = Player(presentation, (160, 120), FPS)
    assert (
        player.parameters(0.1)[1][37]
        == presentation.track.body.values[3, 37]
        == pytest.approx(60000, abs=128)
    )
    result = render_to_files(presentation, None, size=(160, 120), sheet=tmp_path / "s.png")
    assert result.frames == 10


def test_start_and_duration_pick_a_part(spoken) -> None:
    player = Player(speech_presentation(spoken), (160, 120), FPS)
    times = player.frame_times(start=0.5, duration=0.5)
    assert len(times) == 15 and times[0] == 0.5
    assert np.array_equal(player.points(times[0]), player.points(0.5))
    with pytest.raises(Mp4fbaError):
        player.frame_times(start=-1.0)
    with pytest.raises(Mp4fbaError):
        Player(speech_presentation(spoken), (160, 120), 0.0)


def test_the_faces_tts_source_picks_its_stream_through_the_object_descriptor(
    spoken, fba_file: Path, tmp_path: Path
) -> None:
    from mp4fba.systems.sources import mux_files
    from mp4fba.tts.ttsi_file import write_ttsi_file
    from mp4fba.tts.ttsi_speech import ttsi_stream

    ttsi = tmp_path / "speech.ttsi"
    write_ttsi_file(ttsi, ttsi_stream(spoken))
    mp4 = tmp_path / "scene.mp4"
    mux_files(mp4, scene=REPO / "examples" / "face_body_tts.xmt", fba=fba_file, tts=ttsi)
    presentation = load_mp4(mp4)
    assert any("object descriptor 10" in note for note in presentation.notes)
    assert presentation.speech is not None
    assert abs(presentation.speech.duration - spoken.duration) < 0.05


def test_a_tts_only_file_shows_the_default_face_speaking(spoken, tmp_path: Path) -> None:
    from mp4fba.systems.sources import mux_files
    from mp4fba.tts.ttsi_file import write_ttsi_file
    from mp4fba.tts.ttsi_speech import ttsi_stream

    ttsi = tmp_path / "speech.ttsi"
    write_ttsi_file(ttsi, ttsi_stream(spoken))
    mp4 = tmp_path / "tts.mp4"
    mux_files(mp4, tts=ttsi)
    presentation = load_mp4(mp4)
    notes = " ".join(presentation.notes)
    assert "no FBA stream" in notes and "follows the speech" in notes
    assert presentation.face is not None and presentation.body is None
    player = Player(presentation, (160, 120), FPS)
    assert abs(len(player.frame_times()) / FPS - spoken.duration) <= 1 / FPS
    jaw = [player.parameters(t)[0][2] for t in player.frame_times()]
    assert max(jaw) > 0  # the mouth moves with the speech


def test_render_refuses_what_it_cannot_do_before_rendering(
    fba_file: Path, tmp_path: Path, capsys
) -> None:
    from mp4fba.cli import main

    for size in ("0x0", "2x2", "640x0"):
        with pytest.raises(SystemExit):
            main(["render", "--fba", str(fba_file), "-o", str(tmp_path / "a.mp4"), "--size", size])
        assert "width and height must be" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["render", "--fba", str(fba_file), "-o", str(tmp_path / "a.mp4"), "--msaa", "8"])
    assert main(["render", "--fba", str(fba_file), "-o", str(tmp_path / "a.avi")]) == 1
    assert "name it .mp4" in capsys.readouterr().err
    presentation = load_parts(fba=fba_file)
    with pytest.raises(Mp4fbaError, match="past the end"):
        render_to_files(
            presentation,
            None,
            size=(160, 120),
            sheet=tmp_path / "s.png",
            start=presentation.duration + 1,
        )
    assert not list(tmp_path.iterdir())


def test_render_decodes_bap_with_the_step_table_asked_for() -> None:
    from mp4fba.fba import decode
    from tests.conftest import shared_path

    stream = shared_path("refstreams", "vreng_hi__bq04.fba")
    std = load_parts(fba=stream).track.body
    visage = load_parts(fba=stream, bap_steps="visage").track.body
    expected = decode(stream.read_bytes(), bap_steps="visage").track.body
    assert np.array_equal(visage.values, expected.values)
    assert not np.array_equal(std.values, visage.values)
