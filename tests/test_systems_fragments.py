"""Fragmented MP4 (14496-12 §8.8): the box grammars, reading ffmpeg's fragments, writing ours
(one file or CMAF-style segments), `check`'s fragment rules and malformed fragments."""

from __future__ import annotations

import contextlib
import io
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.fapfile import read_fap
from mp4fba.systems import sources
from mp4fba.systems.boxes import build_box, make, read_boxes
from mp4fba.systems.check import check
from mp4fba.systems.demux import read_mp4, streams
from mp4fba.systems.fragmenter import (
    RunSample,
    TrackRun,
    build_fragment,
    init_segment,
    prepare_tracks,
    write_fragmented,
    write_segments,
)
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.stream import ElementaryStream
from tests.conftest import REPO
from tests.test_systems_mux import fba, tts

FFMPEG = shutil.which("ffmpeg")
FFPROBE = shutil.which("ffprobe")


def same_streams(a: list[ElementaryStream], b: list[ElementaryStream]) -> None:
    assert [s.kind for s in a] == [s.kind for s in b]
    for x, y in zip(a, b):
        assert (
            x.decoder_specific_info,
            x.es_id,
            x.object_type,
            x.stream_type,
            x.last_duration_ms,
        ) == (y.decoder_specific_info, y.es_id, y.object_type, y.stream_type, y.last_duration_ms)
        assert [(s.data, s.dts_ms, s.cts_ms, s.is_sync) for s in x.samples] == [
            (s.data, s.dts_ms, s.cts_ms, s.is_sync) for s in y.samples
        ]


def fragmented(given: list[ElementaryStream], fragment_ms: int = 500, **options: object) -> bytes:
    buffer = io.BytesIO()
    write_fragmented(given, buffer, fragment_ms=fragment_ms, **options)  # type: ignore[arg-type]
    return buffer.getvalue()


@pytest.fixture(scope="module")
def scene_streams() -> tuple[list[ElementaryStream], object]:
    """The example scene (BIFS + OD), a real FBA stream with I planes every 10 frames, TTSI."""
    from mp4fba.tts.ttsi_file import format_ttsi
    from mp4fba.tts.ttsi_speech import text_stream

    track = read_fap(REPO / "examples" / "xface_joy.fap")
    data = encode(track, EncoderSettings(start_codes=True, intra_period=10))
    found = sources.scene_input(REPO / "examples" / "face_body_tts.xmt")
    assert found.od is not None
    tts_stream = text_stream([(0.0, "Hello there."), (1500.0, "I am happy.")], duration_ms=3000.0)
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".ttsi") as handle:
        handle.write(format_ttsi(tts_stream))
        handle.flush()
        speech = sources.tts_stream(handle.name)
    return [found.bifs, found.od, sources.fba_stream(data), speech], found.iod


def test_fragmented_and_plain_files_demux_to_the_same_streams(scene_streams) -> None:
    given, iod = scene_streams
    plain = read_mp4(mux_bytes([s for s in given], iod=iod)[0])
    data = fragmented(given, 400, iod=iod)
    frag = read_mp4(data)
    same_streams(streams(plain), streams(frag))
    assert len({f.sequence_number for f in frag.fragments}) > 3
    assert check(data, "frag.mp4") == []
    names = [b.name for b in frag.boxes]
    assert names[:3] == ["ftyp", "moov", "sidx"] and names[-1] == "mfra"
    assert set(names[3:-1]) == {"moof", "mdat"}
    fba_id = frag.tracks[2].track_id
    assert all(f.first_sync for f in frag.fragments if f.track_id == fba_id)  # I planes lead


def test_segments_are_an_init_segment_and_styp_sidx_moof_mdat(
    scene_streams, tmp_path: Path
) -> None:
    given, iod = scene_streams
    _result, paths = write_segments(given, tmp_path / "seg", fragment_ms=500, iod=iod)
    assert paths[0].name == "init.mp4" and paths[1].name == "seg-00001.m4s"
    assert [b.name for b in read_boxes(paths[0].read_bytes())] == ["ftyp", "moov"]
    for path in paths[1:]:
        assert [b.name for b in read_boxes(path.read_bytes())] == ["styp", "sidx", "moof", "mdat"]
    joined = b"".join(p.read_bytes() for p in paths)
    same_streams(streams(read_mp4(mux_bytes(given, iod=iod)[0])), streams(read_mp4(joined)))
    assert check(joined, "joined.mp4") == []


def test_init_segment_has_empty_tables_and_one_trex_per_track(scene_streams) -> None:
    given, iod = scene_streams
    moov = read_boxes(init_segment(prepare_tracks(given, iod), duration_ms=3000))[1]
    mvex = moov.first("mvex")
    assert mvex is not None and mvex.first("mehd").fields["fragment_duration"] == 3000
    assert [t.fields["track_ID"] for t in mvex.all("trex")] == [
        t.find("tkhd").fields["track_ID"] for t in moov.all("trak")
    ]
    for trak in moov.all("trak"):
        assert trak.find("mdia/minf/stbl/stsz").fields["sample_count"] == 0
        assert trak.first("edts") is None  # times are absolute in 'tfdt'


def test_trex_holds_the_common_duration_and_flags_so_trun_carries_only_sizes() -> None:
    from mp4fba.systems.boxes import fragment as frag

    given = [fba(50, 40), tts((0, 900, 2500))]  # an I plane every 10 samples, 40 ms apart
    data = fragmented(given, 400)
    mp4 = read_mp4(data)
    fba_id = mp4.tracks[0].track_id
    moov = next(b for b in mp4.boxes if b.name == "moov")
    trex = next(t for t in moov.first("mvex").all("trex") if t.fields["track_ID"] == fba_id)
    assert trex.fields["default_sample_duration"] > 0
    assert trex.fields["default_sample_flags"] == frag.NON_SYNC_SAMPLE_FLAGS  # after the I plane
    trafs = [f.traf for f in mp4.fragments if f.track_id == fba_id]
    for traf in trafs[:-1]:  # the last may hold a shorter last frame
        assert traf.first("tfhd").fields["flags"] == frag.DEFAULT_BASE_IS_MOOF
        assert (
            traf.first("trun").fields["flags"]
            == frag.DATA_OFFSET | frag.FIRST_SAMPLE_FLAGS | frag.SAMPLE_SIZE
        )
    assert len(trafs) == 5
    same_streams(streams(read_mp4(mux_bytes(given)[0])), streams(mp4))


def test_a_late_start_and_uneven_durations_survive_fragmenting() -> None:
    given = [fba(60, 40, 120), tts((0, 900, 2500))]
    same_streams(streams(read_mp4(mux_bytes(given)[0])), streams(read_mp4(fragmented(given))))


@pytest.mark.skipif(FFMPEG is None, reason="ffmpeg is not installed")
def test_a_file_ffmpeg_fragments_reads_as_its_plain_twin(tmp_path: Path) -> None:
    plain, frag = tmp_path / "plain.mp4", tmp_path / "frag.mp4"
    subprocess.run(
        [
            FFMPEG,
            "-v",
            "error",
            "-f",
            "lavfi",
            "-i",
            "testsrc=size=32x32:rate=10",
            "-f",
            "lavfi",
            "-i",
            "sine=d=2",
            "-t",
            "2",
            "-c:v",
            "mpeg4",
            "-g",
            "5",
            "-c:a",
            "aac",
            str(plain),
        ],
        check=True,
        timeout=60,
    )
    subprocess.run(
        [
            FFMPEG,
            "-v",
            "error",
            "-i",
            str(plain),
            "-c",
            "copy",
            "-movflags",
            "frag_keyframe+empty_moov",
            str(frag),
        ],
        check=True,
        timeout=60,
    )
    data = frag.read_bytes()
    assert b"".join(build_box(b) for b in read_boxes(data)) == data  # byte for byte
    a, b = read_mp4(plain.read_bytes()), read_mp4(data)
    for x, y in zip(a.tracks, b.tracks):
        assert x.layout.sizes.tolist() == y.layout.sizes.tolist()
        assert x.layout.sync.tolist() == y.layout.sync.tolist()
        assert [bytes(s.data) for s in streams(a)[0].samples] == [
            bytes(s.data) for s in streams(b)[0].samples
        ]
    assert int(b.tracks[0].layout.sync.sum()) == 4 and len(b.fragments) >= 8
    assert check(data, "ff.mp4") == []
    assert main(["info", str(frag)]) == 0


@pytest.mark.skipif(FFPROBE is None, reason="ffprobe is not installed")
def test_ffprobe_reads_our_fragments_as_the_plain_file(tmp_path: Path) -> None:
    given = [fba(60, 40, 120)]
    packets = []
    for name, data in (("plain", mux_bytes(given)[0]), ("frag", fragmented(given))):
        path = tmp_path / f"{name}.mp4"
        path.write_bytes(data)
        packets.append(
            subprocess.run(
                [
                    FFPROBE,
                    "-v",
                    "error",
                    "-show_entries",
                    "packet=dts_time,size,flags",
                    "-of",
                    "csv",
                    str(path),
                ],
                check=True,
                capture_output=True,
                text=True,
                timeout=60,
            ).stdout
        )
    assert packets[0] == packets[1] and packets[0].count("packet") == 60


def test_build_fragment_puts_defaults_in_tfhd_and_offsets_from_the_moof() -> None:
    run = TrackRun(
        7,
        3000,
        [RunSample(b"abc", 40, True), RunSample(b"xyz", 40, False), RunSample(b"uvw", 40, False)],
    )
    data = build_fragment(5, [run], segment_type=True)
    styp, moof, _mdat = read_boxes(data)
    tfhd = moof.find("traf/tfhd").fields
    trun = moof.find("traf/trun").fields
    assert styp.name == "styp" and moof.find("mfhd").fields["sequence_number"] == 5
    assert (tfhd["default_sample_duration"], tfhd["default_sample_size"]) == (40, 3)
    assert trun["samples"] is None and trun["first_sample_flags"] == 0x02000000
    assert moof.find("traf/tfdt").fields["baseMediaDecodeTime"] == 3000
    assert data[moof.offset + trun["data_offset"] :][:9] == b"abcxyzuvw"
    with pytest.raises(Mp4fbaError, match="no samples"):
        build_fragment(1, [TrackRun(1, 0)])


def _tamper(data: bytes, box_path: str, field: str, value: int) -> bytes:
    """`data` with one field of the first box at `box_path` in every 'moof' changed."""
    boxes = read_boxes(data)
    for box in boxes:
        if box.name == "moof":
            target = box.find(box_path)
            assert target is not None
            target.fields[field] = value
    return b"".join(build_box(b) for b in boxes)


def test_check_names_bad_sequence_numbers_gaps_and_undecodable_fragments() -> None:
    given = [fba(60, 40, 0)]  # sync every 10 frames (400 ms)
    data = fragmented(given, 400)
    assert check(data, "ok.mp4", streams=False) == []  # the samples are not real FBA
    problems = [
        str(p) for p in check(_tamper(data, "mfhd", "sequence_number", 3), "seq.mp4", streams=False)
    ]
    assert any("sequence_number 3 does not follow 3" in p for p in problems)
    problems = [
        str(p)
        for p in check(
            _tamper(data, "traf/tfdt", "baseMediaDecodeTime", 5), "gap.mp4", streams=False
        )
    ]
    assert any("a gap in decoding time" in p or "an overlap" in p for p in problems)
    moof_first = fragmented([fba(60, 40, 0)], 400)
    boxes = read_boxes(moof_first)
    trun = next(b for b in boxes if b.name == "moof").find("traf/trun")
    trun.fields["first_sample_flags"] = 0x01010000  # the I plane marked as not sync
    tfhd = next(b for b in boxes if b.name == "moof").find("traf/tfhd")
    problems = [
        str(p) for p in check(b"".join(build_box(b) for b in boxes), "nosync.mp4", streams=False)
    ]
    assert tfhd is not None
    assert any("cannot be decoded on its own" in p for p in problems)


def test_malformed_fragments_raise_the_project_error() -> None:
    data = fragmented([fba(30, 40, 0)], 400)
    with pytest.raises(Mp4fbaError, match="outside the file"):
        read_mp4(_tamper(data, "traf/trun", "data_offset", 1 << 30))
    boxes = read_boxes(data)
    moof = next(b for b in boxes if b.name == "moof")
    trun = moof.find("traf/trun")
    trun.fields.update({"flags": 0x000001, "samples": None, "sample_count": 0xFFFFFFFF})
    with pytest.raises(Mp4fbaError, match="more than the file has bytes"):
        read_mp4(b"".join(build_box(b) for b in boxes))
    moof.find("traf/tfhd").fields["track_ID"] = 99
    with pytest.raises(Mp4fbaError, match="track 99"):
        read_mp4(b"".join(build_box(b) for b in boxes))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_damaged_fragments_raise_only_the_project_error(data: st.DataObject) -> None:
    original = bytearray(fragmented([fba(20, 40, 0)], 200))
    moof = original.index(b"moof") - 4
    for _ in range(data.draw(st.integers(1, 4))):
        where = data.draw(st.integers(moof, len(original) - 1))
        original[where] = data.draw(st.integers(0, 255))
    with contextlib.suppress(Mp4fbaError):
        read_mp4(bytes(original))
    check(bytes(original), "damaged.mp4", streams=False)  # problems, never an exception


def test_random_access_and_segment_index_grammars_round_trip() -> None:
    tfra = make(
        "tfra",
        {
            "version": 1,
            "track_ID": 3,
            "lengths": 0b010110,
            "number_of_entry": 2,
            "entries": [
                dict(time=0, moof_offset=1000, traf_number=1, trun_number=2, sample_number=70000),
                dict(time=500, moof_offset=2000, traf_number=2, trun_number=1, sample_number=1),
            ],
        },
    )
    references = np.zeros(2, [("reference", ">u4"), ("subsegment_duration", ">u4"), ("sap", ">u4")])
    references[0] = (1200, 500, 0x90000000)
    sidx = make(
        "sidx",
        {
            "version": 0,
            "reference_ID": 1,
            "timescale": 1000,
            "earliest_presentation_time": 0,
            "first_offset": 0,
            "reference_count": 2,
            "references": references,
        },
    )
    for box in (tfra, sidx, make("mfro", {"size": 42}), make("mehd", {"fragment_duration": 9})):
        data = build_box(box)
        assert build_box(read_boxes(data)[0]) == data
    back = read_boxes(build_box(tfra))[0].fields["entries"][0]
    assert (back.trun_number, back.sample_number) == (2, 70000)
    assert struct.unpack(">I", build_box(sidx)[-24:-20])[0] == 1200


def test_our_file_carries_an_mfra_that_points_at_each_moof() -> None:
    data = fragmented([fba(60, 40, 0)], 400)
    boxes = read_boxes(data)
    mfra = boxes[-1]
    assert mfra.name == "mfra"
    assert mfra.first("mfro").fields["size"] == mfra.size
    moofs = [b.offset for b in boxes if b.name == "moof"]
    assert [int(e.moof_offset) for e in mfra.first("tfra").fields["entries"]] == moofs


def _sidx_tampered(data: bytes, change) -> bytes:  # type: ignore[no-untyped-def]
    boxes = read_boxes(data)
    sidx = next(b for b in boxes if b.name == "sidx")
    change(sidx.fields["references"])
    return b"".join(build_box(b) for b in boxes)


def test_one_sidx_indexes_every_fragment_of_the_leading_track(scene_streams) -> None:
    given, iod = scene_streams
    data = fragmented(given, 400, iod=iod)
    mp4 = read_mp4(data)
    boxes = mp4.boxes
    sidx = next(b for b in boxes if b.name == "sidx")
    fba_track = mp4.tracks[2]
    fields = sidx.fields
    assert (fields["reference_ID"], fields["timescale"]) == (
        fba_track.track_id,
        fba_track.timescale,
    )
    moofs = [b for b in boxes if b.name == "moof"]
    records = fields["references"]
    assert len(records) == len(moofs) and fields["first_offset"] == 0
    assert sidx.offset + sidx.size == moofs[0].offset
    sizes = (records["reference"] & 0x7FFFFFFF).tolist()
    assert sizes == [
        moof.size + mdat.size for moof, mdat in zip(moofs, [b for b in boxes if b.name == "mdat"])
    ]
    assert (
        sum(records["subsegment_duration"].tolist())
        == int(fba_track.layout.cts[-1]) + fba_track.layout.last_duration
    )
    assert all(sap == 0x90000000 for sap in records["sap"].tolist())  # I planes: SAP type 1
    assert check(data, "indexed.mp4") == []


def test_check_finds_a_sidx_that_does_not_match_the_fragments() -> None:
    data = fragmented([fba(60, 40, 0)], 400)
    assert check(data, "ok.mp4", streams=False) == []

    def grow(records) -> None:  # type: ignore[no-untyped-def]
        records["reference"][0] += 4

    def longer(records) -> None:  # type: ignore[no-untyped-def]
        records["subsegment_duration"][1] += 40

    def no_sap(records) -> None:  # type: ignore[no-untyped-def]
        records["sap"][2] = 0

    for change, words in (
        (grow, "no 'moof' starts"),
        (longer, "subsegment_duration is"),
        (no_sap, "starts_with_SAP is 0"),
    ):
        found = [str(p) for p in check(_sidx_tampered(data, change), "bad.mp4", streams=False)]
        assert any(words in p and "§8.16.3" in p for p in found), (words, found)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_a_damaged_sidx_is_a_problem_never_an_exception(data: st.DataObject) -> None:
    original = bytearray(fragmented([fba(30, 40, 0)], 400))
    sidx = original.index(b"sidx") - 4
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.integers(sidx + 8, sidx + 8 + 32 + 12 * 3))
        original[where] = data.draw(st.integers(0, 255))
    check(bytes(original), "damaged.mp4", streams=False)


def test_info_names_the_segment_index(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "f.mp4"
    path.write_bytes(fragmented([fba(60, 40, 0)], 400))
    assert main(["info", str(path)]) == 0
    assert (
        "segment index: 1 'sidx' box(es), 6 references, indexing track 1" in capsys.readouterr().out
    )


def test_mux_cli_writes_fragments_and_segments(
    scene_streams, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    track = read_fap(REPO / "examples" / "xface_joy.fap")
    fba_file = tmp_path / "joy.fba"
    fba_file.write_bytes(encode(track, EncoderSettings(start_codes=True, intra_period=10)))
    scene = str(REPO / "examples" / "face_body_tts.xmt")
    out = tmp_path / "f.mp4"
    assert (
        main(["mux", "--scene", scene, "--fba", str(fba_file), "-o", str(out), "--fragment", "500"])
        == 0
    )
    assert "fragments of about 500 ms" in capsys.readouterr().err
    assert main(["check", str(out)]) == 0
    assert main(["mux", "--fba", str(fba_file), "--segments", str(tmp_path / "seg")]) == 0
    assert (tmp_path / "seg" / "init.mp4").exists()
    assert (
        main(["mux", "--fba", str(fba_file), "--segments", str(tmp_path / "s2"), "-o", str(out)])
        != 0
    )
    assert "either -o OUT.mp4 or --segments DIR" in capsys.readouterr().err
    assert (
        main(["mux", "--fba", str(fba_file), "-o", str(tmp_path / "z.mp4"), "--fragment", "0"]) != 0
    )
    assert not (tmp_path / "z.mp4").exists()


def test_demux_and_info_cli_read_a_fragmented_file_as_the_plain_one(
    scene_streams, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    given, iod = scene_streams
    plain, frag = tmp_path / "plain.mp4", tmp_path / "frag.mp4"
    plain.write_bytes(mux_bytes(given, iod=iod)[0])
    frag.write_bytes(fragmented(given, 500, iod=iod))
    assert main(["demux", str(plain), "-d", str(tmp_path / "a")]) == 0
    assert main(["demux", str(frag), "-d", str(tmp_path / "b")]) == 0
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names and names == sorted(p.name for p in (tmp_path / "b").iterdir())
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    capsys.readouterr()
    assert main(["info", str(frag)]) == 0
    out = capsys.readouterr().out
    assert "movie fragments ('moof')" in out and "moof" in out


@pytest.mark.skipif(FFMPEG is None, reason="ffmpeg is not installed")
def test_ffmpeg_reads_every_sample_of_our_fragmented_tracks(scene_streams, tmp_path: Path) -> None:
    # ffprobe lists the packets: ffmpeg's copy to framemd5 refuses the FBA track's 'mp4v'
    # entry (it takes it for MPEG-4 video it cannot decode; tests/test_systems_readers.py)
    import hashlib

    from tests.test_systems_readers import probe_packets

    given, iod = scene_streams
    # ffmpeg has no TTSI decoder, and with a TTSI track it opens nothing (test_systems_readers)
    given = [s for s in given if s.kind != "tts"]
    path = tmp_path / "frag.mp4"
    path.write_bytes(fragmented(given, 500, iod=iod))
    mp4 = read_mp4(path.read_bytes())
    for index, track in enumerate(mp4.tracks):
        theirs, _ = probe_packets(path, index)
        ours = [
            (
                round(s.dts_ms * track.timescale / 1000),
                round(s.cts_ms * track.timescale / 1000),
                len(s.data),
                hashlib.md5(s.data).hexdigest(),
            )
            for s in streams(mp4)[index].samples
        ]
        assert theirs == ours, track.kind


def test_fragments_without_mvex_are_refused() -> None:
    boxes = read_boxes(fragmented([fba(20, 40, 0)], 200))
    moov = boxes[1]
    moov.children = [c for c in moov.children if c.name != "mvex"]
    with pytest.raises(Mp4fbaError, match="no 'mvex'"):
        read_mp4(b"".join(build_box(b) for b in boxes))
