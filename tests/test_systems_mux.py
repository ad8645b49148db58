"""Muxer and demuxer: lossless for every stream, interleaving, scene binding, GPAC's forms."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems.configs import (
    fba_decoder_specific_info,
    parse_audio_specific_config,
    parse_fba_decoder_specific_info,
    tts_audio_specific_config,
)
from mp4fba.systems.demux import open_mp4, read_mp4, samples, streams
from mp4fba.systems.kinds.od import restore_od_access_unit
from mp4fba.systems.mux import mux, mux_bytes
from mp4fba.systems.stream import ElementaryStream, Sample
from tests.conftest import shared_path

TTS_SEQUENCE = dict(
    TTS_Sequence_ID=3,
    Language_Code=0x1D5A3,
    Gender_Enable=True,
    Age_Enable=False,
    Speech_Rate_Enable=True,
    Prosody_Enable=False,
    Video_Enable=False,
    Lip_Shape_Enable=False,
    Trick_Mode_Enable=False,
)
R3 = ("spec", "bifs", "reference", "r3_fit_tts_od")


def fba(frames: int = 50, period: int = 40, start: int = 0) -> ElementaryStream:
    return ElementaryStream(
        "fba",
        fba_decoder_specific_info(),
        [
            Sample(
                bytes([i % 251]) * (5 + i % 17), start + i * period, start + i * period, i % 10 == 0
            )
            for i in range(frames)
        ],
    )


def tts(times: tuple[int, ...] = (0, 900, 2500)) -> ElementaryStream:
    return ElementaryStream(
        "tts",
        tts_audio_specific_config(TTS_SEQUENCE),
        [Sample(f"sentence {i}".encode(), t) for i, t in enumerate(times)],
    )


def assert_same_samples(given_stream: ElementaryStream, back: ElementaryStream) -> None:
    assert [(s.data, s.dts_ms, s.cts_ms, s.is_sync) for s in back.samples] == [
        (s.data, s.dts_ms, s.cts_ms, s.is_sync) for s in given_stream.samples
    ]
    assert back.decoder_specific_info == given_stream.decoder_specific_info


def test_fba_and_tts_configs_say_what_validators_accept() -> None:
    # validators.md §2.5: MP4Box reads this DSI as "Simple FBA Profile @ Level 1"
    assert fba_decoder_specific_info() == bytes.fromhex("000001B063000001B523")
    config = parse_fba_decoder_specific_info(fba_decoder_specific_info(0x64))
    assert (config.profile_and_level_indication, config.visual_object_type) == (0x64, 4)
    asc = tts_audio_specific_config(TTS_SEQUENCE)
    assert asc[0] >> 3 == 12  # audioObjectType TTSI
    assert parse_audio_specific_config(asc) == {
        "audioObjectType": 12,
        "samplingFrequencyIndex": 7,
        "channelConfiguration": 1,
        **TTS_SEQUENCE,
    }


def test_tts_config_matches_the_ttsi_module() -> None:
    from mp4fba.tts.ttsi import DEFAULT_SEQUENCE, encode_sequence

    sequence = dict(
        TTS_Sequence_ID=DEFAULT_SEQUENCE.TTS_Sequence_ID,
        Language_Code=DEFAULT_SEQUENCE.Language_Code,
        **DEFAULT_SEQUENCE.flags(),
    )
    assert tts_audio_specific_config(sequence) == encode_sequence(DEFAULT_SEQUENCE)


def test_mux_demux_gives_every_stream_back(tmp_path) -> None:
    given_streams = [fba(), tts()]
    result = mux(given_streams, tmp_path / "a.mp4")
    mp4 = open_mp4(tmp_path / "a.mp4")
    assert [t.kind for t in mp4.tracks] == ["fba", "tts"]
    assert [t.track_id for t in mp4.tracks] == result.track_ids == [1, 2]
    for original, back in zip(given_streams, streams(mp4)):
        assert_same_samples(original, back)
    fba_track, tts_track = mp4.tracks
    assert (
        fba_track.handler,
        fba_track.sample_entry,
        fba_track.stream_type,
        fba_track.object_type,
    ) == ("vide", "mp4v", 4, 0x20)
    assert (
        tts_track.handler,
        tts_track.sample_entry,
        tts_track.stream_type,
        tts_track.object_type,
    ) == ("soun", "mp4a", 5, 0x40)
    assert mp4.iod is not None and [i.Track_ID for i in mp4.iod.esIdIncDescr] == [1, 2]
    assert "no scene: the IOD lists the tracks directly" in result.notes


def test_sync_samples_are_the_fba_i_frames() -> None:
    data, _ = mux_bytes([fba(30)])
    mp4 = read_mp4(data)
    assert np.flatnonzero(mp4.tracks[0].layout.sync).tolist() == [0, 10, 20]
    stss = mp4.boxes[1].find("trak/mdia/minf/stbl/stss")
    assert stss is not None and stss.fields["sample_number"].tolist() == [1, 11, 21]


@pytest.mark.parametrize("interleave", [0, 100, 500, 2000])
def test_chunks_follow_decoding_time(interleave: int) -> None:
    data, _ = mux_bytes([fba(100, 40), tts(tuple(range(0, 4000, 300)))], interleave_ms=interleave)
    mp4 = read_mp4(data)
    placed = []
    for track in mp4.tracks:
        layout = track.layout
        order = np.argsort(layout.offsets, kind="stable")
        assert np.all(np.diff(layout.offsets[order].astype(np.int64)) >= 0)
        chunk_starts = np.flatnonzero(
            np.concatenate(([True], layout.offsets[1:] != layout.offsets[:-1] + layout.sizes[:-1]))
        )
        for start in chunk_starts:
            placed.append((int(layout.offsets[start]), int(layout.dts[start])))
        span = np.diff(layout.dts[chunk_starts]) if len(chunk_starts) > 1 else []
        assert all(s >= max(interleave, 1) for s in span)  # a chunk covers its whole window
    placed.sort()
    times = [dts for _offset, dts in placed]
    assert times == sorted(times)  # chunks lie in the file in decoding-time order


def test_moov_comes_first_unless_asked() -> None:
    first, _ = mux_bytes([fba()])
    assert [b.name for b in read_mp4(first).boxes] == ["ftyp", "moov", "mdat"]
    last, _ = mux_bytes([fba()], moov_first=False)
    mp4 = read_mp4(last)
    assert [b.name for b in mp4.boxes] == ["ftyp", "mdat", "moov"]
    assert_same_samples(fba(), streams(mp4)[0])


def test_late_start_and_composition_offsets_round_trip() -> None:
    stream = fba(20, 40, start=1200)
    for index, sample in enumerate(stream.samples):
        sample.cts_ms = sample.dts_ms + {0: 0, 1: 80, 2: -40}[index % 3]
    data, _ = mux_bytes([stream])
    mp4 = read_mp4(data)
    assert mp4.boxes[1].find("trak/edts/elst") is not None
    assert mp4.boxes[1].find("trak/mdia/minf/stbl/ctts").fields["version"] == 1
    assert_same_samples(stream, streams(mp4)[0])


def test_other_timescales_keep_exact_ticks() -> None:
    stream = ElementaryStream(
        "fba",
        fba_decoder_specific_info(),
        [Sample(b"x", i * 1001 / 30, i * 1001 / 30) for i in range(40)],
        timescale=30000,
    )
    mp4 = read_mp4(mux_bytes([stream])[0])
    assert mp4.tracks[0].timescale == 30000
    assert mp4.tracks[0].layout.dts.tolist() == [1001 * i for i in range(40)]
    assert [s.dts_ms for s in samples(mp4, mp4.tracks[0])] == [s.dts_ms for s in stream.samples]


def test_empty_and_multi_megabyte_access_units() -> None:
    big = bytes(range(256)) * (5 * 4096)  # 5 MiB
    stream = ElementaryStream(
        "fba",
        fba_decoder_specific_info(),
        [Sample(b"", 0), Sample(big, 40, is_sync=False), Sample(b"", 80), Sample(b"\x01", 120)],
    )
    mp4 = read_mp4(mux_bytes([stream, tts()])[0])
    assert_same_samples(stream, streams(mp4)[0])


def test_bad_streams_are_refused() -> None:
    with pytest.raises(Mp4fbaError, match="before the previous"):
        mux_bytes([ElementaryStream("fba", b"", [Sample(b"a", 40), Sample(b"b", 0)])])
    with pytest.raises(Mp4fbaError, match="kind"):
        mux_bytes([ElementaryStream("video", b"", [])])
    with pytest.raises(Mp4fbaError, match="whole number of ticks"):
        mux_bytes([ElementaryStream("fba", b"", [Sample(b"a", 0.5)])])
    with pytest.raises(Mp4fbaError, match="same ES_ID"):
        mux_bytes(
            [ElementaryStream("fba", b"", [], es_id=3), ElementaryStream("tts", b"", [], es_id=3)]
        )


sample_lists = st.lists(
    st.tuples(st.binary(max_size=300), st.integers(0, 1000), st.integers(-100, 100), st.booleans()),
    max_size=40,
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["fba", "tts", "bifs"]),
            sample_lists,
            st.sampled_from([1000, 600, 90000]),
        ),
        min_size=1,
        max_size=4,
    ),
    st.integers(0, 3000),
    st.booleans(),
)
def test_any_streams_round_trip(specs: list, interleave: int, moov_first: bool) -> None:
    given_streams = []
    for kind, raw, scale in specs:
        time = 0
        items = []
        for data, step, offset, sync in raw:
            time += 5 * step  # whole ticks at all three timescales
            items.append(Sample(data, time, max(time + 5 * offset, 0), sync))
        start = items[0].dts_ms if items else 0
        for item in items:  # composition must not precede the track's first decoding time
            item.cts_ms = max(item.cts_ms, start)
        given_streams.append(
            ElementaryStream(kind, bytes([len(items) % 256]), items, timescale=scale)
        )
    data, _ = mux_bytes(given_streams, interleave_ms=interleave, moov_first=moov_first)
    for original, back in zip(given_streams, streams(read_mp4(data))):
        assert_same_samples(original, back)


# --- binding to the scene ------------------------------------------------------------------------


def scene_od(*esds: od.ES_Descriptor) -> ElementaryStream:
    update = od.ObjectDescriptorUpdate(
        [od.ObjectDescriptor(20 + i, esDescr=[esd]) for i, esd in enumerate(esds)]
    )
    return ElementaryStream("od", b"", [Sample(od.build_od_commands([update]), 0, is_sync=False)])


def audio_esd(es_id: int, url: bytes | None = None) -> od.ES_Descriptor:
    return od.ES_Descriptor(
        es_id,
        URLstring=url,
        streamPriority=7,
        decConfigDescr=od.DecoderConfigDescriptor(0x40, 5),
        slConfigDescr=od.SLConfigDescriptor(),
    )


def bifs_stream() -> ElementaryStream:
    return ElementaryStream("bifs", bytes.fromhex("1830"), [Sample(b"\xc0\x10", 0)])


def test_the_track_takes_the_es_id_the_scene_declares() -> None:
    data, result = mux_bytes(
        [bifs_stream(), scene_od(audio_esd(20, b"http://x/tts")), tts(), fba()]
    )
    mp4 = read_mp4(data)
    assert result.track_ids[2] == 20
    assert any("bound to ES_ID 20" in n and "URL dropped" in n for n in result.notes)
    assert any("declares no FBA ES: added OD" in n for n in result.notes)
    od_track = next(t for t in mp4.tracks if t.kind == "od")
    fba_track = next(t for t in mp4.tracks if t.kind == "fba")
    assert od_track.references["mpod"] == [20, fba_track.track_id]
    ((update, added),) = [od.parse_od_commands(s.data) for s in samples(mp4, od_track)]
    assert update.OD[0].esIdRefDescr == [od.ES_ID_Ref(1)]
    assert update.OD[0].tag == od.MP4_OD_TAG
    assert added.OD[0].esIdRefDescr == [od.ES_ID_Ref(2)]
    esd = mp4.track(20).es_descriptor
    assert esd is not None and esd.URLstring is None and esd.ES_ID == 0 and esd.streamPriority == 7
    assert esd.decConfigDescr.decSpecificInfo.data == tts().decoder_specific_info
    restored = od.parse_od_commands(
        restore_od_access_unit(mp4, od_track, samples(mp4, od_track)[0].data)
    )
    (back,) = restored[0].OD[0].esDescr
    assert (back.ES_ID, back.URLstring, back.decConfigDescr.streamType) == (20, None, 5)


def test_od_stream_is_added_when_the_scene_has_none() -> None:
    data, result = mux_bytes([bifs_stream(), fba()])
    mp4 = read_mp4(data)
    assert [t.kind for t in mp4.tracks] == ["bifs", "fba", "od"]
    assert any("no OD stream" in n for n in result.notes)
    od_track = mp4.tracks[2]
    (_update,) = od.parse_od_commands(samples(mp4, od_track)[0].data)
    assert od_track.references["mpod"] == [mp4.tracks[1].track_id]
    assert [i.Track_ID for i in mp4.iod.esIdIncDescr] == [1, 3]


def test_od_access_units_without_es_descriptors_are_kept_byte_for_byte() -> None:
    stored = od.build_od_commands(
        [
            od.ObjectDescriptorUpdate([od.MP4_OD(5, esIdRefDescr=[od.ES_ID_Ref(1)])]),
            od.ObjectDescriptorRemove([9, 10]),
        ]
    )
    stream = ElementaryStream(
        "od", b"", [Sample(stored, 0, is_sync=False)], references={"mpod": [2]}
    )
    data, _ = mux_bytes([stream, ElementaryStream("tts", b"", [Sample(b"a", 0)], es_id=2)])
    mp4 = read_mp4(data)
    assert samples(mp4, mp4.tracks[0])[0].data == stored
    assert mp4.tracks[0].references == {"mpod": [2]}


@pytest.mark.shared
def test_gpac_stored_od_form_and_descriptors_are_reproduced() -> None:
    """r3 (MP4Box output): OD AU with an audio ESD for ES 20 -> GPAC's stored bytes and mpod."""
    raws = shared_path(*R3, "r3_fit_tts_od.od.au001.raws.bin").read_bytes()
    stored = shared_path(*R3, "r3_fit_tts_od.od.au001.stored.bin").read_bytes()
    config = json.loads(shared_path(*R3, "r3_fit_tts_od.config.json").read_text())
    gpac_tracks = {t["track_id"]: t for t in config["tracks"]}
    bifs = ElementaryStream(
        "bifs",
        bytes.fromhex(gpac_tracks[1]["decoder_specific_info_hex"]),
        [
            Sample(b"\x00" * 253, 0),
            Sample(b"\x00" * 8, 1000, is_sync=False),
            Sample(b"\x00" * 6, 1500, is_sync=False),
        ],
        es_id=1,
    )
    ods = ElementaryStream("od", b"", [Sample(raws, 0, is_sync=False)], es_id=2)
    iod = od.InitialObjectDescriptor(
        1,
        ODProfileLevelIndication=0x01,
        sceneProfileLevelIndication=0xFE,
        audioProfileLevelIndication=0,
        visualProfileLevelIndication=0,
        graphicsProfileLevelIndication=0xFE,
        esDescr=[od.ES_Descriptor(1), od.ES_Descriptor(2)],
    )
    data, _ = mux_bytes([bifs, ods, tts((0,))], iod=iod)
    mp4 = read_mp4(data)
    assert samples(mp4, mp4.track(2))[0].data == stored
    assert mp4.track(2).references == gpac_tracks[2]["tref"]
    iods = mp4.boxes[1].first("iods")
    assert od.build_descriptor(iods.fields["OD"]).hex() == config["iods_box_payload_hex"]
    esd = mp4.track(1).es_descriptor
    gpac = od.parse_descriptor(bytes.fromhex(gpac_tracks[1]["esds_ES_Descriptor_hex"]))
    esd.decConfigDescr.maxBitrate = gpac.decConfigDescr.maxBitrate  # GPAC's own rate window
    esd.decConfigDescr.avgBitrate = gpac.decConfigDescr.avgBitrate
    assert esd == gpac
