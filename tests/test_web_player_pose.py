"""The web player's pose of the avatar (mp4fba/web/player/: timeline, fill rules, visemes and
expressions, the glTF map) is the compositor's: node decodes each stream with the JavaScript
decoder and poses the exported avatar; the export samples the same stream through the
compositor's schedules. Amplitudes, BAP values, morph weights and rotations must agree."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap
from tests.test_web_fba_decoder import node  # noqa: F401 (fixture)

pytest.importorskip("pygltflib", reason="the glTF export needs the [export] extra")

from mp4fba.export.glb import read_glb
from mp4fba.export.gltf import export_glb
from mp4fba.export.source import load_avatar, sample

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SCENE = EXAMPLES / "face_body_tts.xmt"
TABLES_SCENE = EXAMPLES / "body_def_tables.xmt"
POSE = REPO / "mp4fba" / "web" / "player" / "pose_cli.js"


def talking(frames: int = 60) -> Track:
    """Visemes and expressions with a few low-level FAPs sent on one side only: the fill rules
    (left/right, inner/outer lip) and the high-level sets all take part."""
    face = FaceTrack.empty(frames)
    t = np.arange(frames)
    face.mask[:, 0] = True  # FAP 1
    face.viseme[:, 0] = t % 15
    face.viseme[:, 1] = (t // 3) % 15
    face.viseme[:, 2] = (t * 5) % 64
    face.mask[20:, 1] = True  # FAP 2 from frame 20
    face.expression[:, 0] = 1 + t % 6
    face.expression[:, 1] = 40
    face.expression[:, 2] = 3
    face.expression[:, 3] = (t * 3) % 64
    for fap in (4, 6, 19, 31, 48):  # lower lip, left corner, left eyelid, left brow, head pitch
        face.mask[10:, fap - 1] = True
        face.values[10:, fap - 1] = (150 * np.sin(t[10:] / 4 + fap)).astype(np.int64)
    return Track(30.0, face=face, name="talking")


def breathing(frames: int = 24) -> Track:
    """The BodyDefTables' BAPs swept past their keys (188 over 0..1000 and beyond, the elbow
    over 0..160000), for 0.8 s: the scene's own commands start at 1 s."""
    body = BodyTrack.empty(frames)
    t = np.arange(frames) / (frames - 1)
    body.mask[:, [37, 187]] = True
    body.values[:, 187] = np.round(1300 * t - 150).astype(np.int64)
    body.values[:, 37] = np.round(170000 * np.sin(np.pi * t / 2)).astype(np.int64)
    return Track(30.0, body=body, name="breathing")


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pose")
    tracks = {
        "joy": read_fap(EXAMPLES / "xface_joy.fap"),
        "wave": read_bap(EXAMPLES / "wave.bap"),
        "talking": talking(),
        "breathing": breathing(),
    }
    made = {}
    for name, track in tracks.items():
        fba = folder / f"{name}.fba"
        fba.write_bytes(encode(track, EncoderSettings(fap_quant=2, bap_quant=2)))
        presentation = load_avatar(TABLES_SCENE if name == "breathing" else SCENE, fba)
        sampled = sample(presentation)
        glb = folder / f"{name}.glb"
        glb.write_bytes(export_glb(presentation, sampled))
        made[name] = (fba, glb, sampled)
    return made


def page_poses(node_exe: str, glb: Path, fba: Path, frames: list[int]) -> dict:
    run = subprocess.run(
        [node_exe, str(POSE), str(glb), str(fba), *map(str, frames)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(run.stdout)


@pytest.mark.parametrize("name", ["joy", "wave", "talking", "breathing"])
def test_the_page_shows_what_the_compositor_shows(node, cases, name):  # noqa: F811
    fba, glb_path, sampled = cases[name]
    frames = [0, sampled.n_frames // 3, sampled.n_frames // 2, sampled.n_frames - 1]
    page = page_poses(node, glb_path, fba, frames)
    if sampled.faps is not None:
        assert np.allclose(np.array(page["amplitudes"]), sampled.faps, atol=1e-9)
    else:
        assert page["amplitudes"] is None
    if sampled.baps is not None:
        assert np.allclose(np.array(page["baps"]), sampled.baps, atol=1e-9)
    glb = read_glb(glb_path.read_bytes(), str(glb_path))
    gltf_nodes = glb.gltf.nodes
    tables = (glb.gltf.extras["mp4fba"].get("body") or {}).get("bodyDefTables", [])
    checked = 0
    for k in frames:
        animated = glb._animated(float(sampled.times[k]))
        pose = page["poses"][str(k)]
        for table in tables:  # the Body's BodyDefTable weights are the animation's
            assert animated.get((table["node"], "weights")) is not None
            assert str(table["node"]) in pose["weights"], k
        for node_index, weights in pose["weights"].items():
            expected = animated.get((int(node_index), "weights"))
            if expected is None:
                expected = np.zeros(len(weights))
            assert np.allclose(weights, expected, atol=1e-6), (k, node_index)
            checked += 1
        for node_index, rotation in pose["rotations"].items():
            expected = animated.get((int(node_index), "rotation"))
            if expected is None:
                expected = gltf_nodes[int(node_index)].rotation or [0, 0, 0, 1]
            # q and -q are the same rotation
            q, e = np.array(rotation), np.array(expected)
            assert min(np.abs(q - e).max(), np.abs(q + e).max()) < 1e-6, (k, node_index)
            checked += 1
    assert checked > 10
