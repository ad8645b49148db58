"""The web player in a real headless browser: the page's picture is `mp4fba render`'s frame
for chosen times of a face and a body animation, of the textured avatar and of a body with
BodyDefTables, bad files show a message and leave the page
working, and a live session's avatar opens its mouth while it speaks."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from mp4fba.compositor.render import BACKGROUND
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap
from mp4fba.systems.sources import mux_files
from tests.browser import Server, browser, canvas_at, message, open_page, run_in_page  # noqa: F401
from tests.test_web_player_pose import breathing

pytest.importorskip("aiohttp", reason="the page is served by mp4fba serve ([serve] extra)")
pytest.importorskip("pygltflib", reason="the page loads the avatar as glTF ([export] extra)")
pytest.importorskip("moderngl", reason="the reference frames are rendered ([render] extra)")

from mp4fba.compositor.player import render_to_files
from mp4fba.compositor.sources import load_mp4

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# the page and the compositor rasterise with different software GL stacks: a few edge pixels
MEAN_DIFFERENCE = 2.0  # of 255, over the whole 640x480 picture
SILHOUETTE_MISMATCH = 0.002  # fraction of pixels inside one outline and outside the other


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("files")
    joy = encode(read_fap(EXAMPLES / "xface_joy.fap"), EncoderSettings(fap_quant=2))
    wave = encode(read_bap(EXAMPLES / "wave.bap"), EncoderSettings(bap_quant=2))
    (folder / "joy.fba").write_bytes(joy)
    (folder / "wave.fba").write_bytes(wave)
    mux_files(folder / "joy.mp4", fba=folder / "joy.fba")
    mux_files(folder / "wave.mp4", scene=EXAMPLES / "face_body_tts.xmt", fba=folder / "wave.fba")
    # the textured avatar with its images next to the MP4, smiling from the stream (its scene's
    # own commands start at 1 s: the frames asked come before them)
    for image in ("textured_face.png", "textured_chest.png"):
        shutil.copy(EXAMPLES / image, folder / image)
    mux_files(
        folder / "textured.mp4", scene=EXAMPLES / "textured_avatar.xmt", fba=folder / "joy.fba"
    )
    # BodyDefTables: the chest breathes and the upper arm bulges from the stream's BAPs
    (folder / "breathing.fba").write_bytes(encode(breathing(), EncoderSettings(bap_quant=2)))
    mux_files(
        folder / "tables.mp4", scene=EXAMPLES / "body_def_tables.xmt", fba=folder / "breathing.fba"
    )
    (folder / "not_an.mp4").write_text("this is a text file, not an MP4\n")
    mux_files(folder / "no_fba.mp4", scene=EXAMPLES / "face_body_tts.xmt")
    broken = bytearray((folder / "joy.mp4").read_bytes())
    at = broken.index(joy[4:40])  # inside the FBA sample: its first plane header and masks
    broken[at : at + 8] = b"\xff" * 8
    (folder / "corrupt.mp4").write_bytes(bytes(broken))
    return folder


@pytest.fixture(scope="module")
def server(files):
    running = Server(files)
    try:
        yield running
    finally:
        running.stop()


def reference_frame(mp4: Path, t: float, folder: Path) -> np.ndarray:
    """`mp4fba render`'s frame at time t (640x480, the default camera)."""
    from PIL import Image

    render_to_files(
        load_mp4(mp4),
        str(folder / "video.mp4"),
        fps=30.0,
        start=t,
        duration=1 / 30,
        frames_dir=str(folder / "frames"),
    )
    first = sorted((folder / "frames").glob("*.png"))[0]
    return np.asarray(Image.open(first).convert("RGB"), np.int16)


def silhouette(image: np.ndarray) -> np.ndarray:
    return np.abs(image - np.array(BACKGROUND) * 255).max(axis=2) > 6


@pytest.mark.parametrize(
    "name, times",
    [
        ("joy", (0.4, 1.0, 2.5)),
        ("wave", (0.5, 2.0, 3.5)),
        ("textured", (0.3, 0.8)),
        ("tables", (0.4, 0.75)),
    ],
)
def test_the_page_draws_the_compositors_frames(browser, server, files, tmp_path, name, times):  # noqa: F811
    open_page(browser, f"{server.url}/player/?file={name}.mp4")
    assert message(browser) == ""
    for t in times:
        page = canvas_at(browser, t)
        reference = reference_frame(files / f"{name}.mp4", t, tmp_path / f"{name}{t}")
        assert page.shape == reference.shape == (480, 640, 3)
        difference = float(np.abs(page - reference).mean())
        mismatch = float((silhouette(page) ^ silhouette(reference)).mean())
        assert difference <= MEAN_DIFFERENCE, (name, t, difference)
        assert mismatch <= SILHOUETTE_MISMATCH, (name, t, mismatch)
        assert silhouette(page).mean() > 0.05  # the avatar is there at all


@pytest.mark.parametrize(
    "name, sentence",
    [
        ("not_an.mp4", "not an MP4 file"),
        ("no_fba.mp4", "has no FBA (face and body animation) track"),
        ("corrupt.mp4", "bit "),
    ],
)
def test_a_bad_file_shows_a_message_and_the_page_goes_on(browser, server, name, sentence):  # noqa: F811
    open_page(browser, f"{server.url}/player/?file=joy.mp4")
    run_in_page(
        browser,
        f"await window.mp4fbaPlayer.guard(() => window.mp4fbaPlayer.openServerFile('{name}'))",
    )
    assert sentence in message(browser)
    # the animation that was loaded still plays, and a good file loads after the bad one
    assert browser.execute_script("return window.mp4fbaPlayer.draw(1.0)") >= 0
    run_in_page(
        browser,
        "await window.mp4fbaPlayer.guard(() => window.mp4fbaPlayer.openServerFile('wave.mp4'))",
    )
    assert message(browser) == ""
    assert browser.execute_script("return window.mp4fbaPlayer.animation.frames") == 120


def test_a_live_session_opens_the_mouth_while_it_speaks(browser, server):  # noqa: F811
    open_page(browser, f"{server.url}/player/")
    run_in_page(
        browser,
        "await window.mp4fbaPlayer.guard(() => window.mp4fbaPlayer.say("
        "'Hello, how are you doing today? I am the avatar.'))",
    )
    assert message(browser) == ""
    jaw = []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        shown = browser.execute_script("return window.mp4fbaPlayer.lastShown")
        if shown and shown["faps"]:
            jaw.append(max(abs(v) for v in shown["faps"][2:18]))  # jaw and inner lips
        if len(jaw) > 20 and max(jaw) > 100:
            break
        time.sleep(0.1)
    assert jaw and max(jaw) > 100, f"the mouth never opened (largest {max(jaw, default=0)})"
    status = browser.execute_script("return document.getElementById('live').textContent")
    assert status.startswith("live:")


def test_a_server_that_goes_away_shows_a_message(browser, files):  # noqa: F811
    own = Server(files)
    try:
        open_page(browser, f"{own.url}/player/")
        run_in_page(
            browser, "await window.mp4fbaPlayer.guard(() => window.mp4fbaPlayer.say('Hi.'))"
        )
    finally:
        own.stop()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and "went away" not in message(browser):
        time.sleep(0.2)
    assert "the live server went away" in message(browser)


def test_playing_prints_the_frame_rate_and_times_each_stage(browser, server):  # noqa: F811
    open_page(browser, f"{server.url}/player/?file=joy.mp4")
    browser.execute_script("const p = window.mp4fbaPlayer; p.stats.reset(); p.play()")
    deadline = time.monotonic() + 30
    rate = ""
    while time.monotonic() < deadline and not rate.endswith("frames/s"):
        time.sleep(0.3)
        rate = browser.execute_script("return document.getElementById('fps').textContent")
    assert rate.endswith("frames/s") and int(rate.split()[0]) >= 1, rate
    frames, stages = browser.execute_script(
        "const p = window.mp4fbaPlayer; p.pause(); return [p.stats.frames, p.stats.perFrame()]"
    )
    assert frames >= 1
    times = dict(stages)
    assert list(times) == ["timeline", "face weights", "morph", "skeleton", "render", "page text"]
    assert all(ms >= 0 for ms in times.values())
    assert times["morph"] > 0 and times["render"] > 0  # the face moves and is drawn


def test_the_body_def_tables_move_the_page_as_they_move_the_compositor(
    browser,  # noqa: F811
    server,
    files,
    tmp_path,
):
    # where the compositor's outline moves between rest (t = 0: the tables' first keys) and a
    # frame with the chest breathed out and the upper arm bulged, the page's moves the same
    open_page(browser, f"{server.url}/player/?file=tables.mp4")
    rest = silhouette(reference_frame(files / "tables.mp4", 0.0, tmp_path / "rest"))
    for t in (0.4, 0.75):
        moved = silhouette(reference_frame(files / "tables.mp4", t, tmp_path / f"at{t}"))
        page = silhouette(canvas_at(browser, t))
        changed = moved ^ rest
        assert changed.sum() > 200, t  # the outline moves by hundreds of pixels
        assert (changed & (page ^ moved)).sum() <= 0.05 * changed.sum(), t
