"""Each stream kind is known in one module, registered once (mp4fba.systems.kinds): what it is
stored as, how a track of it is recognised, which file it is written back to, and who asks."""

from __future__ import annotations

import pytest

from mp4fba import conformance
from mp4fba.systems import descriptors as od
from mp4fba.systems import files, kinds
from mp4fba.systems.check import HANDLER_OF_STREAM_TYPE
from mp4fba.systems.configs import (
    VISUAL_OBJECT_SEQUENCE_START_CODE,
    fba_decoder_specific_info,
    tts_audio_specific_config,
)
from mp4fba.systems.demux import read_mp4, streams
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import write_streams
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind
from tests.test_systems_mux import TTS_SEQUENCE, bifs_stream, fba, scene_od, tts

AAC_LC_22050_MONO = bytes([0x13, 0x88])  # audioObjectType 2, index 7, channelConfiguration 1


def esd(stream_type: int, dsi: bytes | None) -> od.ES_Descriptor:
    info = od.DecoderSpecificInfo(dsi) if dsi is not None else None
    config = od.DecoderConfigDescriptor(
        objectTypeIndication=0x40, streamType=stream_type, decSpecificInfo=info
    )
    return od.ES_Descriptor(
        ES_ID=1, decConfigDescr=config, slConfigDescr=od.SLConfigDescriptor(predefined=2)
    )


def test_every_kind_but_other_is_registered_once_in_the_handler_its_stream_type_takes() -> None:
    registered = [spec.kind for spec in kinds.REGISTERED]
    assert sorted(registered) == sorted(set(StreamKind) - {StreamKind.OTHER})
    for spec in kinds.REGISTERED:
        assert HANDLER_OF_STREAM_TYPE[spec.stream_type] == spec.handler
        assert kinds.spec(spec.kind) is spec and kinds.find(spec.kind.value) is spec
    assert kinds.find("other") is None and kinds.find("mpeg2") is None


@pytest.mark.parametrize(
    ("stream_type", "dsi", "kind"),
    [
        (4, fba_decoder_specific_info(), StreamKind.FBA),
        (4, VISUAL_OBJECT_SEQUENCE_START_CODE + b"\x01\x00\x00\x01\xb5\x09", StreamKind.OTHER),
        (4, b"\x01\x02", StreamKind.OTHER),
        (5, tts_audio_specific_config(TTS_SEQUENCE), StreamKind.TTSI),
        (5, AAC_LC_22050_MONO, StreamKind.AAC),
        (5, bytes([0x08, 0x10]), StreamKind.OTHER),  # audioObjectType 1 (AAC Main): not ours
        (5, b"", StreamKind.OTHER),
        (3, b"\xff", StreamKind.BIFS),
        (1, None, StreamKind.OD),
        (6, None, StreamKind.OTHER),
    ],
)
def test_a_track_is_the_first_kind_of_its_stream_type_that_claims_its_config(
    stream_type: int, dsi: bytes | None, kind: StreamKind
) -> None:
    assert kinds.kind_of_es_descriptor(esd(stream_type, dsi)) is kind


def test_a_descriptor_without_decoder_config_is_of_no_kind() -> None:
    assert kinds.kind_of_es_descriptor(None) is StreamKind.OTHER
    assert kinds.kind_of_es_descriptor(od.ES_Descriptor(ES_ID=1)) is StreamKind.OTHER


def test_a_kind_given_by_name_becomes_the_kind_and_prints_as_that_name() -> None:
    stream = ElementaryStream("tts", b"", [Sample(b"x", 0)])
    assert stream.kind is StreamKind.TTSI and f"{stream.kind}" == "tts"
    assert ElementaryStream("mpeg2", b"", []).kind == "mpeg2"


def test_each_kind_is_stored_as_its_module_says_and_read_back_as_that_kind() -> None:
    given = [bifs_stream(), scene_od(), fba(), tts()]
    data, _result = mux_bytes(given)
    mp4 = read_mp4(data)
    for stream, track in zip(given, mp4.tracks):
        spec = kinds.spec(stream.kind)
        assert track.kind is spec.kind
        assert (track.handler, track.sample_entry, track.stream_type) == (
            spec.handler,
            spec.sample_entry,
            spec.stream_type,
        )


def test_demux_writes_each_kind_to_the_file_its_module_names(tmp_path) -> None:
    data, _result = mux_bytes([bifs_stream(), scene_od(), fba(), tts()])
    mp4 = read_mp4(data)
    written = write_streams(mp4, streams(mp4), tmp_path)
    assert sorted(p.suffix for p in written) == [".bifs", ".fba", ".json", ".ttsi"]


def test_the_file_checkers_and_reporters_come_from_the_kinds() -> None:
    assert files.CHECKERS == {
        "xml": "bifs.check",
        "fba": "mp4fba.fba.check",
        "ttsi": "mp4fba.tts.report",
        "mp4": "mp4fba.systems.check",
    }
    assert files.REPORTERS == {
        "fba": "mp4fba.fba.report",
        "ttsi": "mp4fba.tts.report",
        "mp4": "mp4fba.systems.report",
    }
    assert conformance.CHECKERS is files.CHECKERS


def test_the_start_codes_the_sniffer_knows_are_the_fba_syntax_ones() -> None:
    from mp4fba.fba import syntax
    from mp4fba.inputs import FBA_START_CODES
    from mp4fba.systems import fba_samples

    assert tuple(c.to_bytes(4, "big") for c in syntax.OBJECT_START_CODES) == FBA_START_CODES
    assert fba_samples.END_CODE == b"\x00\x00\x01\xb1"
