"""Files over 4 GiB (sparse, 64-bit box sizes) go through info, check and demux with memory that
does not grow with the file; fragmented files are named as such, not silently empty."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.fapfile import read_fap
from mp4fba.systems.boxes import box_header, build_box, read_boxes
from mp4fba.systems.check import check
from mp4fba.systems.demux import open_mp4, samples
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import fba_stream
from tests.conftest import REPO

HOLE = 5 << 30  # 5 GiB of media data nobody reads (a sparse hole)
GROWTH_LIMIT_MB = 40  # over the same command on the same file without the hole

RUN = """
import resource, sys
from mp4fba.cli import main
code = main(sys.argv[1:])
print("MAXRSS", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024, file=sys.stderr)
sys.exit(code)
"""


def run_cli(*args: str) -> tuple[int, str, int]:
    """Exit code, stdout and peak resident memory (MB) of one `mp4fba` command."""
    done = subprocess.run(
        [sys.executable, "-c", RUN, *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin"},
    )
    peak = int(done.stderr.rsplit("MAXRSS", 1)[1]) if "MAXRSS" in done.stderr else -1
    return done.returncode, done.stdout + done.stderr, peak


@pytest.fixture(scope="module")
def big(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes, Path]:
    """ftyp, a 64-bit 'mdat' holding the FBA samples then 5 GiB of hole, 'moov' at the end."""
    fba = encode(read_fap(REPO / "examples" / "xface_joy.fap"), EncoderSettings(intra_period=25))
    small, _ = mux_bytes([fba_stream(fba)], moov_first=False)
    ftyp, mdat, moov = read_boxes(small)
    payload = bytes(mdat.payload or b"")
    shift = 8  # the 64-bit header is 8 bytes longer
    stco = moov.find("trak/mdia/minf/stbl/stco")
    assert stco is not None and stco.fields is not None
    stco.fields["chunk_offset"] = stco.fields["chunk_offset"] + shift
    folder = tmp_path_factory.mktemp("big")
    (folder / "small.mp4").write_bytes(small)
    path = folder / "big.mp4"
    with open(path, "wb") as handle:
        handle.write(build_box(ftyp) + box_header(b"mdat", len(payload) + HOLE, large=True))
        handle.write(payload)
        handle.seek(HOLE, 1)
        handle.write(build_box(moov))
    return path, fba, folder / "small.mp4"


def test_info_check_and_demux_of_a_5_gib_file_use_little_memory(
    big: tuple[Path, bytes, Path], tmp_path: Path
) -> None:
    path, fba, small = big
    assert path.stat().st_size > HOLE
    code, out, peak = run_cli("info", str(path), "--json")
    assert code == 0, out
    report = json.loads(out[: out.rindex("}") + 1])
    assert report["size"] == path.stat().st_size and report["boxes"][1]["type"] == "mdat"
    assert report["boxes"][1]["size"] > 1 << 32
    peaks = {"info": (peak, run_cli("info", str(small), "--json")[2])}
    code, out, peak = run_cli("check", str(path))
    assert code == 0 and "OK" in out, out
    peaks["check"] = (peak, run_cli("check", str(small))[2])
    code, out, peak = run_cli("demux", str(path), "-d", str(tmp_path / "out"))
    assert code == 0, out
    peaks["demux"] = (peak, run_cli("demux", str(small), "-d", str(tmp_path / "small"))[2])
    assert (tmp_path / "out" / "track1.fba").read_bytes() == fba
    for command, (on_big, on_small) in peaks.items():
        assert on_small > 0 and on_big - on_small < GROWTH_LIMIT_MB, (command, peaks)


def test_the_library_reads_it_through_a_map(big: tuple[Path, bytes, Path]) -> None:
    path, _fba, _small = big
    mp4 = open_mp4(path)
    assert b"".join(s.data for s in samples(mp4, mp4.tracks[0]))
    assert check(mp4.data, "big.mp4") == []
