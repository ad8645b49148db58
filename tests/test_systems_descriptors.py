"""14496-1 descriptors and OD commands: real GPAC bytes, lossless round trips, bad input."""

from __future__ import annotations

import contextlib
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.descriptors import (
    MP4_OD_TAG,
    DecoderConfigDescriptor,
    DecoderSpecificInfo,
    ESDescriptor,
    ESDescriptorRemove,
    ESDescriptorUpdate,
    ESIDIncDescriptor,
    ESIDRefDescriptor,
    InitialObjectDescriptor,
    ObjectDescriptor,
    ObjectDescriptorRemove,
    ObjectDescriptorUpdate,
    RawCommand,
    RawDescriptor,
    SLConfigDescriptor,
    build_descriptor,
    build_od_commands,
    encode_size,
    parse_descriptor,
    parse_od_commands,
    read_header,
)
from tests.conftest import shared_path

R3 = ("spec", "bifs", "reference", "r3_fit_tts_od")


def test_size_field_is_minimal_and_continuation_coded() -> None:
    assert encode_size(0) == b"\x00"
    assert encode_size(127) == b"\x7f"
    assert encode_size(128) == b"\x81\x00"
    assert encode_size(5, 4) == b"\x80\x80\x80\x05"
    with pytest.raises(Mp4fbaError):
        encode_size(1 << 28)


@pytest.mark.shared
def test_gpac_esds_iods_and_od_au_parse_and_rebuild_byte_for_byte() -> None:
    config = json.loads(shared_path(*R3, "r3_fit_tts_od.config.json").read_text())
    bifs, od, audio = (bytes.fromhex(t["esds_ES_Descriptor_hex"]) for t in config["tracks"])
    esd = parse_descriptor(bifs)
    assert isinstance(esd, ESDescriptor) and esd.decoder_config is not None
    assert (esd.decoder_config.object_type_indication, esd.decoder_config.stream_type) == (1, 3)
    assert esd.decoder_config.decoder_specific_info == DecoderSpecificInfo(
        bytes.fromhex(config["tracks"][0]["decoder_specific_info_hex"])
    )
    assert esd.sl_config == SLConfigDescriptor(predefined=2)
    tts = parse_descriptor(audio)
    assert isinstance(tts, ESDescriptor) and tts.url == b"http://example.invalid/tts_es20"
    assert tts.sl_config is not None and tts.sl_config.predefined == 0
    assert tts.sl_config.use_time_stamps_flag
    for raw in (bifs, od, audio):
        assert build_descriptor(parse_descriptor(raw)) == raw
    iods = bytes.fromhex(config["iods_box_payload_hex"])
    iod = parse_descriptor(iods)
    assert isinstance(iod, InitialObjectDescriptor) and iod.tag == 0x10
    assert [inc.track_id for inc in iod.es_id_incs] == [1, 2]
    assert build_descriptor(iod) == iods


@pytest.mark.shared
def test_gpac_od_access_unit_stored_and_rewritten_forms() -> None:
    stored = shared_path(*R3, "r3_fit_tts_od.od.au001.stored.bin").read_bytes()
    commands = parse_od_commands(stored)
    assert commands == [
        ObjectDescriptorUpdate(
            [ObjectDescriptor(20, es_id_refs=[ESIDRefDescriptor(1)], tag=MP4_OD_TAG)]
        )
    ]
    assert build_od_commands(commands) == stored
    raws = shared_path(*R3, "r3_fit_tts_od.od.au001.raws.bin").read_bytes()
    (update,) = parse_od_commands(raws)
    assert isinstance(update, ObjectDescriptorUpdate)
    (od,) = update.object_descriptors
    assert isinstance(od, ObjectDescriptor) and od.es_descriptors[0].es_id == 20
    assert od.es_descriptors[0].ocr_es_id == 2
    assert build_od_commands([update]) == raws


# --- hypothesis: object -> bytes -> object, and bytes -> object -> bytes --------------------------

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
urls = st.none() | st.binary(max_size=40)
widths = st.integers(0, 4)


def sized(strategy: st.SearchStrategy) -> st.SearchStrategy:
    """Give some descriptors a non-minimal (4-byte, as ffmpeg writes) size field."""

    def widen(item: object, wide: bool) -> object:
        if wide:
            item.size_field_bytes = 4  # type: ignore[attr-defined]
        return item

    return st.builds(widen, strategy, st.booleans())


raw_descriptors = sized(
    st.builds(
        RawDescriptor, st.sampled_from([0x07, 0x0C, 0x13, 0x43, 0xC0]), st.binary(max_size=30)
    )
)
sl_configs = sized(
    st.one_of(
        st.builds(SLConfigDescriptor, predefined=st.sampled_from([1, 2])),
        st.builds(
            SLConfigDescriptor,
            predefined=st.just(0),
            use_access_unit_start_flag=st.booleans(),
            use_random_access_point_flag=st.booleans(),
            use_time_stamps_flag=st.booleans(),
            duration_flag=st.booleans(),
            time_stamp_resolution=u32,
            ocr_resolution=u32,
            time_stamp_length=st.integers(0, 64),
            au_length=st.integers(0, 32),
            degradation_priority_length=st.integers(0, 15),
            au_seq_num_length=st.integers(0, 16),
            packet_seq_num_length=st.integers(0, 16),
            time_scale=u32,
            access_unit_duration=u16,
            composition_unit_duration=u16,
            extension=st.binary(max_size=4),
        ),
    )
)


@st.composite
def sl_with_start_stamps(draw: st.DrawFn) -> SLConfigDescriptor:
    slc = draw(sl_configs)
    if not slc.duration_flag:  # the duration fields are coded only under durationFlag
        slc.time_scale = slc.access_unit_duration = slc.composition_unit_duration = 0
    if slc.predefined == 0 and not slc.use_time_stamps_flag:
        top = (1 << slc.time_stamp_length) - 1
        slc.start_decoding_time_stamp = draw(st.integers(0, top))
        slc.start_composition_time_stamp = draw(st.integers(0, top))
    return slc


decoder_configs = sized(
    st.builds(
        DecoderConfigDescriptor,
        object_type_indication=u8,
        stream_type=st.integers(0, 63),
        up_stream=st.booleans(),
        buffer_size_db=st.integers(0, (1 << 24) - 1),
        max_bitrate=u32,
        avg_bitrate=u32,
        decoder_specific_info=st.none()
        | sized(st.builds(DecoderSpecificInfo, st.binary(max_size=64))),
        extra=st.lists(raw_descriptors, max_size=2),
    )
)
es_descriptors = sized(
    st.builds(
        ESDescriptor,
        es_id=u16,
        depends_on_es_id=st.none() | u16,
        url=urls,
        ocr_es_id=st.none() | u16,
        stream_priority=st.integers(0, 31),
        decoder_config=st.none() | decoder_configs,
        sl_config=st.none() | sl_with_start_stamps(),
        extra=st.lists(raw_descriptors, max_size=2),
    )
)
incs = st.lists(sized(st.builds(ESIDIncDescriptor, u32)), max_size=3)
refs = st.lists(sized(st.builds(ESIDRefDescriptor, u16)), max_size=3)
object_descriptors = sized(
    st.builds(
        ObjectDescriptor,
        object_descriptor_id=st.integers(0, 1023),
        url=urls,
        es_descriptors=st.lists(es_descriptors, max_size=2),
        es_id_incs=incs,
        es_id_refs=refs,
        extra=st.lists(raw_descriptors, max_size=2),
        tag=st.sampled_from([0x01, 0x11]),
    )
)
initial_object_descriptors = sized(
    st.builds(
        InitialObjectDescriptor,
        object_descriptor_id=st.integers(0, 1023),
        url=urls,
        include_inline_profile_level_flag=st.booleans(),
        od_profile_level_indication=u8,
        scene_profile_level_indication=u8,
        audio_profile_level_indication=u8,
        visual_profile_level_indication=u8,
        graphics_profile_level_indication=u8,
        es_descriptors=st.lists(es_descriptors, max_size=2),
        es_id_incs=incs,
        es_id_refs=refs,
        extra=st.lists(raw_descriptors, max_size=2),
        tag=st.sampled_from([0x02, 0x10]),
    )
)
any_descriptor = st.one_of(
    raw_descriptors,
    sl_with_start_stamps(),
    decoder_configs,
    es_descriptors,
    object_descriptors,
    initial_object_descriptors,
)


def _normalise_iod_with_url(item: object) -> object:
    # With URL_Flag set the IOD carries no profile levels (14496-1 §7.2.6.4): they read as 0xFF.
    if isinstance(item, InitialObjectDescriptor) and item.url is not None:
        for name in ("od", "scene", "audio", "visual", "graphics"):
            setattr(item, f"{name}_profile_level_indication", 0xFF)
    return item


@settings(max_examples=150, deadline=None)
@given(any_descriptor)
def test_descriptor_round_trip(item: object) -> None:
    item = _normalise_iod_with_url(item)
    data = build_descriptor(item)  # type: ignore[arg-type]
    back = parse_descriptor(data)
    assert back == item
    assert build_descriptor(back) == data


commands = st.lists(
    st.one_of(
        sized(st.builds(ObjectDescriptorUpdate, st.lists(object_descriptors, max_size=2))),
        sized(st.builds(ObjectDescriptorRemove, st.lists(st.integers(0, 1023), max_size=9))),
        sized(
            st.builds(
                ESDescriptorUpdate,
                st.integers(0, 1023),
                st.lists(es_descriptors, max_size=2),
                st.integers(0, 63),
            )
        ),
        sized(st.builds(ESDescriptorRemove, st.integers(0, 1023), st.lists(u16, max_size=4))),
        sized(st.builds(RawCommand, st.sampled_from([0x05, 0x06, 0x80]), st.binary(max_size=8))),
    ),
    max_size=4,
)


@settings(max_examples=100, deadline=None)
@given(commands)
def test_od_command_round_trip(items: list) -> None:
    data = build_od_commands(items)
    assert parse_od_commands(data) == items
    assert build_od_commands(parse_od_commands(data)) == data


@settings(max_examples=200, deadline=None)
@given(any_descriptor, st.data())
def test_damaged_descriptors_raise_the_project_error(item: object, data: st.DataObject) -> None:
    raw = bytearray(build_descriptor(_normalise_iod_with_url(item)))  # type: ignore[arg-type]
    cut = data.draw(st.integers(0, len(raw) - 1))
    try:
        parse_descriptor(bytes(raw[:cut]))
    except Mp4fbaError as error:
        assert error.byte is not None
    else:
        pytest.fail("a truncated descriptor was accepted")
    flip = data.draw(st.integers(0, len(raw) - 1))
    raw[flip] ^= data.draw(st.integers(1, 255))
    with contextlib.suppress(Mp4fbaError):
        build_descriptor(parse_descriptor(bytes(raw)))


def test_size_claim_is_checked_before_allocation() -> None:
    huge = b"\x05\xff\xff\xff\x7f"  # a DecoderSpecificInfo claiming 256 MiB in 5 bytes
    with pytest.raises(Mp4fbaError, match="claims 268435455 bytes"):
        parse_descriptor(huge)
    with pytest.raises(Mp4fbaError, match="longer than 4 bytes"):
        read_header(b"\x05\x80\x80\x80\x80\x01", 0, 6)
    with pytest.raises(Mp4fbaError, match="cut off"):
        parse_od_commands(b"\x01\x80")


def test_deep_nesting_is_refused() -> None:
    data = b""
    for _ in range(200):  # ES_Descriptor extras nested inside unknown... use ODs in ODUpdate
        data = bytes([0x03]) + encode_size(len(data) + 3) + b"\x00\x00\x00" + data
    with pytest.raises(Mp4fbaError, match="nest more than"):
        parse_descriptor(data)
