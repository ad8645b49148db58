"""QuickTime .mov files from ffmpeg: sound sample descriptions of version 1 and 2 are read."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from mp4fba.cli import main
from mp4fba.systems.boxes import build_box, read_boxes
from mp4fba.systems.check import check
from mp4fba.systems.demux import open_mp4, samples
from tests.test_systems_judges import tool

MADE = {1: ["-ar", "44100"], 2: ["-ar", "96000"]}  # ffmpeg's mov muxer: v2 above 65535 Hz


@pytest.fixture(scope="module", params=sorted(MADE))
def mov(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[int, Path]:
    version = request.param
    target = tmp_path_factory.mktemp("mov") / f"v{version}.mov"
    rate = MADE[version][1]
    made = subprocess.run(
        [
            tool("ffmpeg"),
            "-v",
            "error",
            "-f",
            "lavfi",
            "-i",
            f"sine=frequency=300:duration=1:sample_rate={rate}",
            "-c:a",
            "aac",
            *MADE[version],
            str(target),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert made.returncode == 0, made.stderr
    return version, target


def test_the_sound_description_and_its_esds_are_read(mov: tuple[int, Path]) -> None:
    version, path = mov
    mp4 = open_mp4(path)
    (track,) = mp4.tracks
    moov = next(b for b in mp4.boxes if b.name == "moov")
    entry = moov.find("trak/mdia/minf/stbl/stsd/mp4a")
    assert entry is not None and entry.fields is not None
    assert entry.fields["version"] == version and entry.fields["quicktime"] is not None
    if version == 2:
        assert entry.fields["quicktime"]["audio_sample_rate"] == 96000.0
    else:
        assert entry.fields["quicktime"]["samples_per_packet"] == 1024
    assert (track.handler, track.sample_entry, track.object_type) == ("soun", "mp4a", 0x40)
    assert track.es_descriptor is not None  # found in mp4a/wave/esds
    assert len(samples(mp4, track)) > 40
    data = path.read_bytes()
    assert b"".join(build_box(b) for b in read_boxes(data)) == data  # every byte kept
    assert check(data, path.name) == []


def test_info_check_and_demux_take_the_mov(
    mov: tuple[int, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _version, path = mov
    assert main(["info", str(path)]) == 0
    assert "soun/mp4a" in capsys.readouterr().out
    assert main(["check", str(path)]) == 0
    assert main(["demux", str(path), "-d", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "tracks.json").exists()


def test_an_iso_audio_entry_v1_has_no_quicktime_fields() -> None:
    """14496-12 AudioSampleEntryV1 says version 1 too, but a box follows at once."""
    from mp4fba.systems.boxes import make

    entry = make(
        "mp4a",
        {"version": 1, "channelcount": 1, "samplerate": 8000 << 16},
        [make("btrt", payload=bytes(12))],
    )
    (back,) = read_boxes(build_box(entry))
    assert back.fields is not None and back.fields["quicktime"] is None
    assert [c.name for c in back.children] == ["btrt"]
