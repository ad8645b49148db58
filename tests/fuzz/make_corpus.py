"""Write the committed seed inputs of every fuzz target into tests/fuzz/corpus/TARGET/.

Each seed is small (a few frames, one scene), made by the project's own writers from the
repository's examples, so that the committed corpus holds no copy of another project's file;
`run.py` adds the real files of ../shared/ as further seeds when it is beside the repository.

    python tests/fuzz/make_corpus.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CORPUS = Path(__file__).resolve().parent / "corpus"
FRAMES = 6  # frames kept of an example animation


def _write(target: str, name: str, data: bytes) -> None:
    folder = CORPUS / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


def _animation_seeds() -> None:
    from mp4fba.animation import BodyTrack, FaceTrack, Track
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.formats import format_bap, format_fap, read_animation

    face = read_animation(REPO / "examples" / "xface_joy.fap")
    body = read_animation(REPO / "examples" / "wave.bap")
    f, b = face.face, body.body
    assert f is not None and b is not None
    first = FaceTrack(f.mask[:FRAMES], f.values[:FRAMES], f.viseme[:FRAMES], f.expression[:FRAMES])
    face_cut = Track(fps=face.fps, face=first, name="joy")
    body_cut = Track(fps=body.fps, body=BodyTrack(b.mask[:FRAMES], b.values[:FRAMES]), name="wave")
    _write("fap", "joy.fap", format_fap(face_cut).encode())
    _write("bap", "wave.bap", format_bap(body_cut, "3.2").encode())
    _write("bap", "wave31.bap", format_bap(body_cut, "3.1").encode())
    both = Track(fps=face.fps, face=face_cut.face, body=body_cut.body, name="both")
    _write("fba", "joy.fba", encode(face_cut, EncoderSettings(fap_quant=4)))
    _write("fba", "wave.fba", encode(body_cut, EncoderSettings(bap_quant=4, ranges="tight")))
    _write("fba", "both_sc.fba", encode(both, EncoderSettings(start_codes=True, intra_period=3)))


def _bvh_seed() -> None:
    import numpy as np

    from mp4fba.formats.bvh import Bvh, BvhJoint, write_bvh

    rows = [
        ("Hips", None, (0, 90, 0)),
        ("Chest", 0, (0, 10, 0)),
        ("Neck", 1, (0, 30, 0)),
        ("Head", 2, (0, 10, 0)),
        ("LeftHip", 0, (9, -5, 0)),
        ("LeftKnee", 4, (0, -40, 0)),
        ("RightHip", 0, (-9, -5, 0)),
        ("RightKnee", 6, (0, -40, 0)),
    ]
    joints, start = [], 0
    for name, parent, offset in rows:
        channels = (("Xposition", "Yposition", "Zposition") if parent is None else ()) + (
            "Zrotation",
            "Xrotation",
            "Yrotation",
        )
        sites = [np.array([0.0, -8.0, 0.0])] if name.endswith("Knee") else []
        joints.append(BvhJoint(name, parent, np.array(offset, float), channels, start, sites))
        start += len(channels)
    motion = np.round(10 * np.sin(np.arange(4 * start).reshape(4, start) / 3.0), 2)
    _write("bvh", "small.bvh", write_bvh(Bvh(joints, 1 / 30, motion, "small.bvh"), 2).encode())


def _scene_seeds(folder: Path) -> None:
    from bifs.codec import encode_scene
    from bifs.codec.container import build_bifs_file, parse_bifs_file
    from bifs.xmt import read_xmt_file
    from mp4fba.systems.scene import bifs_file_of

    for stem in ("face_fdp", "body_bdp", "face_body_tts"):
        source = REPO / "examples" / f"{stem}.xmt"
        _write("xmt", f"{stem}.xmt", source.read_bytes())
        doc = read_xmt_file(str(source))
        data = build_bifs_file(bifs_file_of(encode_scene(doc), doc))
        _write("bifs_file", f"{stem}.bifs", data)
        content = parse_bifs_file(data, stem)
        _write("bifs_config", f"{stem}.cfg", content.config)
        for index, (_, au) in enumerate(content.access_units[:2], start=1):
            if len(au) <= 16384:
                _write("bifs_au", f"{stem}_{index}.bin", au)
        for index, (_, au) in enumerate(content.od_access_units[:2], start=1):
            _write("od", f"{stem}_od{index}.bin", au)
    del folder


def _ttsi_seeds() -> None:
    from mp4fba.tts.ttsi_file import format_ttsi
    from mp4fba.tts.ttsi_speech import text_stream

    stream = text_stream([(0.0, "Hello there."), (900.0, "Good <FAP 2 1 60 300>day.")])
    _write("ttsi_file", "hello.ttsi", format_ttsi(stream))
    _write("ttsi", "config.bin", stream.config)
    for index, (_, sentence) in enumerate(stream.sentences, start=1):
        _write("ttsi", f"sentence{index}.bin", sentence)


def _mp4_seeds(folder: Path) -> None:
    from mp4fba.systems.sources import mux_files

    target = folder / "small.mp4"
    mux_files(
        target,
        scene=REPO / "examples" / "face_body_tts.xmt",
        fba=CORPUS / "fba" / "both_sc.fba",
        tts=CORPUS / "ttsi_file" / "hello.ttsi",
    )
    _write("mp4", "small.mp4", target.read_bytes())
    for name, descriptor in _descriptors_of(target):
        _write("od", name, descriptor)
    _fragmented_seeds(folder)


def _fragmented_seeds(folder: Path) -> None:
    """A fragmented file (mvex, moof/traf/tfdt/trun, sidx, mfra) and an init segment followed
    by its first media segment (styp), each under the 4 KB the mp4 targets take."""
    from mp4fba.systems.sources import mux_files

    streams = {
        "scene": REPO / "examples" / "face_body_tts.xmt",
        "fba": CORPUS / "fba" / "both_sc.fba",
    }
    target = folder / "fragmented.mp4"
    mux_files(target, **streams, tts=CORPUS / "ttsi_file" / "hello.ttsi", fragment_ms=100)
    _write("mp4", "fragmented.mp4", target.read_bytes())
    segments = folder / "segments"
    mux_files(folder / "unused.mp4", **streams, segments=segments, fragment_ms=100)
    first = (segments / "init.mp4").read_bytes() + (segments / "seg-00001.m4s").read_bytes()
    _write("mp4", "init_segment.mp4", first)


def _descriptors_of(path: Path) -> list[tuple[str, bytes]]:
    from mp4fba.systems import descriptors
    from mp4fba.systems.demux import open_mp4

    mp4 = open_mp4(path)
    found = []
    if mp4.iod is not None:
        found.append(("iod.bin", descriptors.build_descriptor(mp4.iod)))
    for track in mp4.tracks[:2]:
        if track.es_descriptor is not None:
            found.append(
                (f"esd{track.track_id}.bin", descriptors.build_descriptor(track.es_descriptor))
            )
    return found


def main() -> int:
    """Write every seed; print how many there are per target."""
    sys.path.insert(0, str(REPO))
    _animation_seeds()
    _bvh_seed()
    _ttsi_seeds()
    with tempfile.TemporaryDirectory() as tmp:
        _scene_seeds(Path(tmp))
        _mp4_seeds(Path(tmp))
    for folder in sorted(CORPUS.iterdir()):
        files = list(folder.iterdir())
        print(f"{folder.name}: {len(files)} seeds, {sum(f.stat().st_size for f in files)} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
