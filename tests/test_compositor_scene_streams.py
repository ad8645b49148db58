"""The avatar scenes declare their streams: muxed with FBA and TTSI, both bind to the scene's ESs."""

from __future__ import annotations

from pathlib import Path

import pytest

from bifs.xmt import read_xmt
from mp4fba.animation import FaceTrack, Track
from mp4fba.compositor.avatar import write_avatar_scenes
from mp4fba.compositor.scene import find_nodes
from mp4fba.compositor.scene_document import FBA_ES_ID, OD_ES_ID, SCENE_ES_ID, TTS_ES_ID
from mp4fba.compositor.sources import object_descriptor_streams
from mp4fba.fba.encoder import encode
from mp4fba.systems.demux import open_mp4
from mp4fba.systems.sources import mux_files
from mp4fba.tts.ttsi_file import write_ttsi_file
from mp4fba.tts.ttsi_speech import text_stream


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("avatar_streams")
    paths = {p.name: p for p in write_avatar_scenes(folder)}
    face = FaceTrack.empty(6)
    face.mask[:, 2] = True  # open_jaw
    face.values[:, 2] = [0, 100, 200, 300, 200, 100]
    paths["fba"] = folder / "jaw.fba"
    paths["fba"].write_bytes(encode(Track(fps=25.0, face=face)))
    paths["tts"] = folder / "hello.ttsi"
    write_ttsi_file(paths["tts"], text_stream([(0.0, "Hello.")]))
    return paths


def test_the_avatar_scene_declares_its_streams_in_xmt(inputs) -> None:
    doc = read_xmt(inputs["avatar.xmt"].read_bytes(), "avatar.xmt")
    assert doc.iod is not None
    iod_streams = {
        int(e.attributes["binaryID"]): e.find("DecoderConfigDescriptor").attributes["streamType"]
        for e in doc.iod.iter("ES_Descriptor")
    }
    assert iod_streams == {SCENE_ES_ID: "3", OD_ES_ID: "1"}
    assert [au.stream for au in doc.access_units if au.time == 0] == ["od", "bifs"]
    declared = {
        int(o.attributes["binaryID"]): o.find("DecoderConfigDescriptor").attributes
        for o in doc.object_descriptors()
    }
    assert declared == {
        FBA_ES_ID: {"objectTypeIndication": "32", "streamType": "4"},
        TTS_ES_ID: {"objectTypeIndication": "64", "streamType": "5"},
    }
    [face] = find_nodes(doc.access_units[1].commands[0].root, "Face")
    assert face.get("ttsSource").name == "AudioSource"
    assert face.get("ttsSource").get("url") == [TTS_ES_ID]


def test_muxing_binds_the_fba_and_ttsi_streams_to_the_scenes_es_ids(inputs, tmp_path) -> None:
    mp4 = tmp_path / "avatar.mp4"
    notes, _ = mux_files(mp4, scene=inputs["avatar.xmt"], fba=inputs["fba"], tts=inputs["tts"])
    assert not [n for n in notes if "added" in n or "declares no" in n], notes
    assert f"FBA stream bound to ES_ID {FBA_ES_ID} declared by the scene" in notes
    assert f"TTSI stream bound to ES_ID {TTS_ES_ID} declared by the scene" in notes
    opened = open_mp4(mp4)
    kinds = {t.track_id: t.kind for t in opened.tracks}
    assert kinds == {SCENE_ES_ID: "bifs", OD_ES_ID: "od", FBA_ES_ID: "fba", TTS_ES_ID: "tts"}
    assert object_descriptor_streams(opened) == {FBA_ES_ID: [FBA_ES_ID], TTS_ES_ID: [TTS_ES_ID]}


def test_the_body_scene_declares_only_the_fba_stream(inputs, tmp_path) -> None:
    doc = read_xmt(inputs["avatar_body.xmt"].read_bytes(), "avatar_body.xmt")
    assert [int(o.attributes["binaryID"]) for o in doc.object_descriptors()] == [FBA_ES_ID]
    notes, _ = mux_files(tmp_path / "body.mp4", scene=inputs["avatar_body.xmt"], fba=inputs["fba"])
    assert not [n for n in notes if "added" in n or "declares no" in n], notes


@pytest.mark.usefixtures("needs_espeak")
def test_the_compositor_speaks_the_stream_the_faces_tts_source_names(inputs, tmp_path) -> None:
    from mp4fba.compositor.sources import load_mp4

    mp4 = tmp_path / "face.mp4"
    mux_files(mp4, scene=inputs["avatar_face.xmt"], fba=inputs["fba"], tts=inputs["tts"])
    presentation = load_mp4(mp4)
    assert presentation.speech is not None and presentation.speech.duration > 0.2
    assert any(
        f"object descriptor {TTS_ES_ID} (track {TTS_ES_ID}), which the Face's ttsSource names" in n
        for n in presentation.notes
    ), presentation.notes
