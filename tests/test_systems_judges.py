"""Other tools judge the MP4s we write, for every track kind: ffprobe and GPAC's JavaScript
MP4Box (mp4box.js, tests/judges) read each sample entry as what its handler says (no "overread
end of atom 'stsd'", no visual track taken for metadata), and our own check agrees. GPAC's
MP4Box itself is not packaged for Debian 12 (the CI system)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.fapfile import read_fap
from mp4fba.systems.check import check
from mp4fba.systems.demux import open_mp4
from mp4fba.systems.sources import mux_files
from mp4fba.tts.ttsi_file import write_ttsi_file
from mp4fba.tts.ttsi_speech import text_stream
from tests.conftest import REPO

MISREADINGS = ("overread", "stsd", "Invalid data", "invalid", "width=7")


def tool(name: str) -> str:
    """The tool's path; in CI (or with MP4FBA_REQUIRE_SHARED) a missing tool fails the test."""
    path = shutil.which(name)
    if path is None:
        if os.environ.get("CI") or os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail(f"{name} is missing; .ci/system-deps installs it")
        pytest.skip(f"{name} is not installed")
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("judges")
    fba = folder / "joy.fba"
    fba.write_bytes(
        encode(read_fap(REPO / "examples" / "xface_joy.fap"), EncoderSettings(intra_period=25))
    )
    ttsi = folder / "s.ttsi"
    write_ttsi_file(ttsi, text_stream([(0.0, "Hello there."), (900.0, "Bye.")], duration_ms=2000.0))
    scene = REPO / "examples" / "face_body_tts.xmt"
    made = {
        "fba": {"fba": fba},
        "scene_fba": {"scene": scene, "fba": fba},
        "tts": {"tts": ttsi},
        "all": {"scene": scene, "fba": fba, "tts": ttsi},
    }
    out = {}
    for name, inputs in made.items():
        out[name] = folder / f"{name}.mp4"
        mux_files(out[name], **inputs)  # type: ignore[arg-type]
    return out


def ffprobe(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [tool("ffprobe"), "-v", "warning", "-show_streams", "-of", "json", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize("name", ["fba", "scene_fba"])
def test_ffprobe_reads_every_track_we_write_without_a_misreading(
    files: dict[str, Path], name: str
) -> None:
    run = ffprobe(files[name])
    assert run.returncode == 0, run.stderr
    assert not [word for word in MISREADINGS if word in run.stderr], run.stderr
    streams = json.loads(run.stdout)["streams"]
    kinds = [t.kind for t in open_mp4(files[name]).tracks]
    assert len(streams) == len(kinds)
    fba = streams[kinds.index("fba")]
    assert (fba["codec_type"], fba["codec_tag_string"]) == ("video", "mp4v")
    assert fba["profile"] == "Simple Face Animation Profile"  # ffmpeg labels 0x63 so
    assert check(files[name].read_bytes(), name) == []


@pytest.mark.parametrize("name", ["tts", "all"])
def test_ffprobe_refuses_ttsi_only_for_its_audio_object_type(
    files: dict[str, Path], name: str
) -> None:
    """ffprobe 5.1 implements no TTSI decoder (validators.md §2.5) and stops; it must not
    stumble on our boxes before that."""
    run = ffprobe(files[name])
    assert not [word for word in MISREADINGS if word in run.stderr], run.stderr
    if run.returncode != 0:
        assert "Audio object type 12" in run.stderr
    assert check(files[name].read_bytes(), name) == []


JUDGES = REPO / "tests" / "judges"
EXPECTED = {
    "fba": ("video", "mp4v"),
    "tts": ("audio", "mp4a"),
    "bifs": (None, "mp4s"),
    "od": (None, "mp4s"),
}


def mp4box_js(path: Path) -> dict[str, object]:
    node = tool("node")
    if not (JUDGES / "node_modules" / "mp4box").exists():
        if os.environ.get("CI") or os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail("tests/judges/node_modules is missing: `make test` runs npm ci there")
        pytest.skip("mp4box.js is not installed (npm ci --prefix tests/judges)")
    run = subprocess.run(
        [node, str(JUDGES / "mp4box_info.mjs"), str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert "Invalid box" not in run.stderr and "rror" not in run.stderr, run.stderr
    found: dict[str, object] = json.loads(run.stdout)
    return found


@pytest.mark.parametrize("name", ["fba", "scene_fba", "tts", "all"])
def test_mp4box_js_reads_each_track_as_its_handler_says(files: dict[str, Path], name: str) -> None:
    found = mp4box_js(files[name])
    assert found["error"] is None
    ours = open_mp4(files[name]).tracks
    tracks = found["tracks"]
    assert isinstance(tracks, list) and len(tracks) == len(ours)
    assert found["entries"] == [EXPECTED[t.kind][1] for t in ours]
    for track, theirs in zip(ours, tracks):
        assert theirs["samples"] == len(track.layout.sizes)
        wanted = EXPECTED[track.kind][0]
        if wanted is not None:
            assert theirs["type"] == wanted, (track.kind, theirs)
        if track.kind == "fba":
            assert theirs["video"] == {"width": 640, "height": 480}


def test_check_says_a_vide_track_with_mp4s_is_misread(files: dict[str, Path]) -> None:
    data = bytearray(files["fba"].read_bytes())
    at = data.find(b"mp4v")
    data[at : at + 4] = b"mp4s"  # the earlier layout: fields a VisualSampleEntry reader overreads
    problems = check(bytes(data), "old.mp4")
    assert any("'mp4s' sample entry" in p.message for p in problems)


@pytest.fixture(scope="module")
def fragmented(files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The "all" inputs as a fragmented MP4 (`mux --fragment 500`) and as init + media segments joined in order (what
    a player appends to its buffer)."""
    folder = tmp_path_factory.mktemp("fragmented")
    inputs = {
        "scene": REPO / "examples" / "face_body_tts.xmt",
        "fba": files["fba"].parent / "joy.fba",
        "tts": files["fba"].parent / "s.ttsi",
    }
    whole = folder / "fragmented.mp4"
    mux_files(whole, fragment_ms=500, **inputs)  # type: ignore[arg-type]
    pieces = folder / "segments"
    mux_files(folder / "not-written.mp4", segments=pieces, fragment_ms=500, **inputs)  # type: ignore[arg-type]
    joined = folder / "joined.mp4"
    names = ["init.mp4", *sorted(p.name for p in pieces.glob("seg-*.m4s"))]
    assert len(names) > 2
    joined.write_bytes(b"".join((pieces / name).read_bytes() for name in names))
    return {"fragmented": whole, "segments": joined}


@pytest.mark.parametrize("name", ["fragmented", "segments"])
def test_mp4box_js_reads_our_fragments_sample_for_sample(
    fragmented: dict[str, Path], name: str
) -> None:
    found = mp4box_js(fragmented[name])
    assert found["error"] is None
    ours = open_mp4(fragmented[name]).tracks
    tracks = found["tracks"]
    assert isinstance(tracks, list) and len(tracks) == len(ours)
    assert found["entries"] == [EXPECTED[t.kind][1] for t in ours]
    for track, theirs in zip(ours, tracks):
        assert len(track.layout.sizes) > 0
        assert theirs["samples"] == len(track.layout.sizes), (track.kind, theirs)
