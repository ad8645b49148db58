"""Readers we did not write accept our files: pymp4 (own venv), ffmpeg framemd5, ffprobe."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import walk
from mp4fba.systems.configs import fba_decoder_specific_info, tts_audio_specific_config
from mp4fba.systems.demux import open_mp4, samples
from mp4fba.systems.mux import mux
from mp4fba.systems.stream import ElementaryStream, Sample
from tests.conftest import REPO, missing, need_tool

PYMP4 = REPO / ".venv-pymp4" / "bin" / "python"
SEQUENCE = dict(TTS_Sequence_ID=1, Language_Code=5, Speech_Rate_Enable=True)


def session(with_tts: bool) -> list[ElementaryStream]:
    """A scene, its OD stream, an FBA stream and (optionally) a TTSI stream."""
    audio = od.ES_Descriptor(
        10,
        decConfigDescr=od.DecoderConfigDescriptor(0x40, 5),
        slConfigDescr=od.SLConfigDescriptor(),
    )
    update = od.ObjectDescriptorUpdate([od.ObjectDescriptor(10, esDescr=[audio])])
    streams = [
        ElementaryStream(
            "bifs",
            bytes.fromhex("1830"),
            [Sample(b"\xc0" * 40, 0), Sample(b"\x81\x02", 1500, is_sync=False)],
        ),
        ElementaryStream("od", b"", [Sample(od.build_od_commands([update]), 0, is_sync=False)]),
        ElementaryStream(
            "fba",
            fba_decoder_specific_info(),
            [Sample(bytes([i]) * (3 + i), 40 * i, 40 * i, i % 5 == 0) for i in range(60)],
        ),
    ]
    if with_tts:
        streams.append(
            ElementaryStream(
                "tts",
                tts_audio_specific_config(SEQUENCE),
                [Sample(b"hello", 0), Sample(b"world", 1200)],
            )
        )
    return streams


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("readers")
    out = {}
    for name, with_tts in (("full", True), ("no_tts", False)):
        out[name] = folder / f"{name}.mp4"
        mux(session(with_tts), out[name], compact_sizes=False)  # pymp4 1.4 knows no 'stz2'
    for name, with_tts in (("compact", True), ("compact_no_tts", False)):
        out[name] = folder / f"{name}.mp4"
        mux(session(with_tts), out[name])
    return out


def framemd5(path: Path, index: int) -> list[tuple[int, int, int, str]]:
    run = subprocess.run(
        [
            need_tool("ffmpeg"),
            "-v",
            "error",
            "-i",
            str(path),
            "-map",
            f"0:{index}",
            "-c",
            "copy",
            "-f",
            "framemd5",
            "-",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    rows = []
    for line in run.stdout.splitlines():
        if line.startswith("#") or not line.strip():
            continue
        _stream, dts, pts, _duration, size, md5 = (part.strip() for part in line.split(","))
        rows.append((int(dts), int(pts), int(size), md5))
    return rows


def probe_packets(path: Path, index: int) -> tuple[list[tuple[int, int, int, str]], str]:
    """ffprobe's packets of stream `index` (dts, pts, size, md5) and what it printed on stderr."""
    run = subprocess.run(
        [
            need_tool("ffprobe"),
            "-v",
            "warning",
            "-select_streams",
            str(index),
            "-show_data_hash",
            "MD5",
            "-show_entries",
            "packet=dts,pts,size,data_hash",
            "-of",
            "csv=p=0",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    rows = []
    for line in run.stdout.splitlines():
        dts, pts, size, md5 = line.split(",")
        rows.append((int(dts), int(pts), int(size), md5.removeprefix("MD5:")))
    return rows, run.stderr


def ours(track_samples: list[Sample], scale: int) -> list[tuple[int, int, int, str]]:
    return [
        (
            round(s.dts_ms * scale / 1000),
            round(float(s.cts_ms or 0) * scale / 1000),
            len(s.data),
            hashlib.md5(s.data).hexdigest(),
        )
        for s in track_samples
    ]


@pytest.mark.parametrize("name", ["full", "compact"])  # 'stsz', and 'stz2' 8-bit sizes
def test_ffmpeg_lists_every_sample_of_each_non_ttsi_track(
    files: dict[str, Path], name: str
) -> None:
    """framemd5 for the systems tracks; the FBA track ('mp4v', OTI 0x20) is taken by ffmpeg
    for MPEG-4 video it cannot decode, so its samples are listed with ffprobe's packets."""
    mp4 = open_mp4(files[name])
    assert any(t.find("mdia/minf/stbl/stz2") for t in mp4.boxes[1].all("trak")) == (
        name == "compact"
    )
    for index, track in enumerate(mp4.tracks):
        if track.kind in ("tts", "fba"):
            continue
        assert framemd5(files[name], index) == ours(samples(mp4, track), 1000), track.kind
    alone = files["no_tts" if name == "full" else "compact_no_tts"]
    mp4 = open_mp4(alone)
    for index, track in enumerate(mp4.tracks):
        packets, printed = probe_packets(alone, index)
        assert packets == ours(samples(mp4, track), track.timescale), track.kind
        assert "overread" not in printed and "stsd" not in printed


def test_ffprobe_opens_the_file_only_without_the_ttsi_track(files: dict[str, Path]) -> None:
    """Documents ffprobe 5.1: "Audio object type 12 is not implemented" and no output at all."""
    ffprobe = need_tool("ffprobe")
    command = [ffprobe, "-v", "error", "-show_entries", "stream=index,codec_type", "-of", "json"]
    without = subprocess.run(
        [*command, str(files["no_tts"])], capture_output=True, text=True, timeout=60
    )
    assert without.returncode == 0, without.stderr
    assert len(json.loads(without.stdout)["streams"]) == 3
    full = subprocess.run(
        [*command, str(files["full"])], capture_output=True, text=True, timeout=60
    )
    assert full.returncode != 0
    assert '"streams"' not in full.stdout


PYMP4_SCRIPT = r"""
import io, json, sys
from pymp4.parser import Box
data = open(sys.argv[1], "rb").read()
stream = io.BytesIO(data)
paths, esds = [], []
def walk(node, path):
    if isinstance(node, dict):
        kind = node.get("type") or node.get("format")
        if kind is not None:
            path = path + [kind.decode("latin-1")]
            paths.append("/".join(path))
            if kind == b"esds":
                esds.append(node["data"].hex())
            if kind == b"mp4s" or kind == b"mp4v":
                esds.append(node["data"].hex())
        for value in node.values():
            if isinstance(value, (list, dict)):
                walk(value, path)
    elif isinstance(node, list):
        for value in node:
            walk(value, path)
while stream.tell() < len(data):
    walk(Box.parse_stream(stream), [])
print(json.dumps({"paths": paths, "esds": esds}))
"""


def test_pymp4_parses_the_box_tree_and_the_esds(files: dict[str, Path]) -> None:
    if not PYMP4.exists():
        missing("pymp4", "it lives in .venv-pymp4, which `make test` builds")
    run = subprocess.run(
        [str(PYMP4), "-c", PYMP4_SCRIPT, str(files["full"])],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    seen = json.loads(run.stdout)
    ours: set[str] = set()
    mp4 = open_mp4(files["full"])
    walk(mp4.boxes, lambda box, depth: ours.add(box.path))
    our_types = {path.rsplit("/", 1)[-1].split("[")[0] for path in ours}
    their_types = {path.rsplit("/", 1)[-1] for path in seen["paths"]}
    assert their_types <= our_types
    assert {"iods", "tref", "stsz", "stco", "mp4a", "mp4s", "esds"} <= their_types
    assert seen["paths"].count("moov/trak") == len(mp4.tracks)
    # pymp4 keeps esds (and the whole mp4s entry) as bytes: they must be our ES_Descriptors
    found = []
    for hexed in seen["esds"]:
        raw = bytes.fromhex(hexed)
        at = raw.find(b"esds")
        body = raw[at + 8 :] if at >= 0 else raw[4:]  # skip the FullBox header
        found.append(od.parse_descriptor(body))
    ours_esds = [t.es_descriptor for t in mp4.tracks]
    assert sorted(map(repr, found)) == sorted(map(repr, ours_esds))
