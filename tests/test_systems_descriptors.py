"""14496-1 descriptors and OD commands: real GPAC bytes, lossless round trips, bad input."""

from __future__ import annotations

import contextlib
import dataclasses
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.descriptors import (
    COMMANDS,
    DESCRIPTORS,
    MP4_IOD,
    MP4_OD,
    MP4_OD_TAG,
    BaseDescriptor,
    DecoderConfigDescriptor,
    DecoderSpecificInfo,
    ES_Descriptor,
    ES_DescriptorRemove,
    ES_DescriptorUpdate,
    ES_ID_Inc,
    ES_ID_Ref,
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
    mp4_form,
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
    assert isinstance(esd, ES_Descriptor) and esd.decConfigDescr is not None
    assert (esd.decConfigDescr.objectTypeIndication, esd.decConfigDescr.streamType) == (1, 3)
    assert esd.decConfigDescr.decSpecificInfo == DecoderSpecificInfo(
        bytes.fromhex(config["tracks"][0]["decoder_specific_info_hex"])
    )
    assert esd.slConfigDescr == SLConfigDescriptor(predefined=2)
    tts = parse_descriptor(audio)
    assert isinstance(tts, ES_Descriptor) and tts.URLstring == b"http://example.invalid/tts_es20"
    assert tts.slConfigDescr is not None and tts.slConfigDescr.predefined == 0
    assert tts.slConfigDescr.useTimeStampsFlag
    for raw in (bifs, od, audio):
        assert build_descriptor(parse_descriptor(raw)) == raw
    iods = bytes.fromhex(config["iods_box_payload_hex"])
    iod = parse_descriptor(iods)
    assert isinstance(iod, InitialObjectDescriptor) and iod.tag == 0x10
    assert [inc.Track_ID for inc in iod.esIdIncDescr] == [1, 2]
    assert build_descriptor(iod) == iods


@pytest.mark.shared
def test_gpac_od_access_unit_stored_and_rewritten_forms() -> None:
    stored = shared_path(*R3, "r3_fit_tts_od.od.au001.stored.bin").read_bytes()
    commands = parse_od_commands(stored)
    assert commands == [ObjectDescriptorUpdate([MP4_OD(20, esIdRefDescr=[ES_ID_Ref(1)])])]
    assert build_od_commands(commands) == stored
    raws = shared_path(*R3, "r3_fit_tts_od.od.au001.raws.bin").read_bytes()
    (update,) = parse_od_commands(raws)
    assert isinstance(update, ObjectDescriptorUpdate)
    (od,) = update.OD
    assert isinstance(od, ObjectDescriptor) and od.esDescr[0].ES_ID == 20
    assert od.esDescr[0].OCR_ES_ID == 2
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
            useAccessUnitStartFlag=st.booleans(),
            useRandomAccessPointFlag=st.booleans(),
            useTimeStampsFlag=st.booleans(),
            durationFlag=st.booleans(),
            timeStampResolution=u32,
            OCRResolution=u32,
            timeStampLength=st.integers(0, 64),
            AU_Length=st.integers(0, 32),
            degradationPriorityLength=st.integers(0, 15),
            AU_seqNumLength=st.integers(0, 16),
            packetSeqNumLength=st.integers(0, 16),
            timeScale=u32,
            accessUnitDuration=u16,
            compositionUnitDuration=u16,
            extension=st.binary(max_size=4),
        ),
    )
)


@st.composite
def sl_with_start_stamps(draw: st.DrawFn) -> SLConfigDescriptor:
    slc = draw(sl_configs)
    if not slc.durationFlag:  # the duration fields are coded only under durationFlag
        slc.timeScale = slc.accessUnitDuration = slc.compositionUnitDuration = 0
    if slc.predefined == 0 and not slc.useTimeStampsFlag:
        top = (1 << slc.timeStampLength) - 1
        slc.startDecodingTimeStamp = draw(st.integers(0, top))
        slc.startCompositionTimeStamp = draw(st.integers(0, top))
    return slc


decoder_configs = sized(
    st.builds(
        DecoderConfigDescriptor,
        objectTypeIndication=u8,
        streamType=st.integers(0, 63),
        upStream=st.booleans(),
        bufferSizeDB=st.integers(0, (1 << 24) - 1),
        maxBitrate=u32,
        avgBitrate=u32,
        decSpecificInfo=st.none() | sized(st.builds(DecoderSpecificInfo, st.binary(max_size=64))),
        extra=st.lists(raw_descriptors, max_size=2),
    )
)
es_descriptors = sized(
    st.builds(
        ES_Descriptor,
        ES_ID=u16,
        dependsOn_ES_ID=st.none() | u16,
        URLstring=urls,
        OCR_ES_ID=st.none() | u16,
        streamPriority=st.integers(0, 31),
        decConfigDescr=st.none() | decoder_configs,
        slConfigDescr=st.none() | sl_with_start_stamps(),
        extra=st.lists(raw_descriptors, max_size=2),
    )
)
incs = st.lists(sized(st.builds(ES_ID_Inc, u32)), max_size=3)
refs = st.lists(sized(st.builds(ES_ID_Ref, u16)), max_size=3)
object_descriptors = sized(
    st.builds(
        ObjectDescriptor,
        ObjectDescriptorID=st.integers(0, 1023),
        URLstring=urls,
        esDescr=st.lists(es_descriptors, max_size=2),
        esIdIncDescr=incs,
        esIdRefDescr=refs,
        extra=st.lists(raw_descriptors, max_size=2),
    ).flatmap(lambda item: st.sampled_from([item, mp4_form(item)]))
)
initial_object_descriptors = sized(
    st.builds(
        InitialObjectDescriptor,
        ObjectDescriptorID=st.integers(0, 1023),
        URLstring=urls,
        includeInlineProfileLevelFlag=st.booleans(),
        ODProfileLevelIndication=u8,
        sceneProfileLevelIndication=u8,
        audioProfileLevelIndication=u8,
        visualProfileLevelIndication=u8,
        graphicsProfileLevelIndication=u8,
        esDescr=st.lists(es_descriptors, max_size=2),
        esIdIncDescr=incs,
        esIdRefDescr=refs,
        extra=st.lists(raw_descriptors, max_size=2),
    ).flatmap(lambda item: st.sampled_from([item, mp4_form(item)]))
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
    if isinstance(item, InitialObjectDescriptor) and item.URLstring is not None:
        for name in ("OD", "scene", "audio", "visual", "graphics"):
            setattr(item, f"{name}ProfileLevelIndication", 0xFF)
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
                ES_DescriptorUpdate,
                st.integers(0, 1023),
                st.lists(es_descriptors, max_size=2),
                st.integers(0, 63),
            )
        ),
        sized(st.builds(ES_DescriptorRemove, st.integers(0, 1023), st.lists(u16, max_size=4))),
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


def _syntax_names(grammar: object) -> tuple[set[str], set[str]]:
    """The named fields of a construct grammar: (plain, rebuilt from other fields)."""
    from construct import Rebuild

    struct = getattr(grammar, "subcon", grammar)  # Bitwise(Struct(...)) or Struct(...)
    named = [sc for sc in getattr(struct, "subcons", []) if sc.name]
    rebuilt = {sc.name for sc in named if isinstance(sc.subcon, Rebuild)}
    return {sc.name for sc in named} - rebuilt, rebuilt


@pytest.mark.parametrize(
    "registry, cls", [(r, c) for r in (DESCRIPTORS, COMMANDS) for c in r.values()]
)
def test_one_class_per_tag_whose_fields_are_the_syntax_names(
    registry: dict[int, type[BaseDescriptor]], cls: type[BaseDescriptor]
) -> None:
    assert registry[cls.tag] is cls
    plain, rebuilt = _syntax_names(cls.syntax)
    fields = {f.name for f in dataclasses.fields(cls)} - {"size_field_bytes", "extra"}
    slots = {slot.name for slot in cls.slots}
    # every field is coded by the grammar, is a slot of nested descriptors or takes the rest
    assert fields == plain | slots | ({cls.rest} if cls.rest else set())
    # presence flags (URL_Flag, streamDependenceFlag, ...) are not fields: their optional
    # field being None or not decides them
    assert not rebuilt & fields


def test_the_mp4_forms_are_their_own_classes_under_their_own_tags() -> None:
    plain = ObjectDescriptor(5, esIdRefDescr=[ES_ID_Ref(1)])
    mp4 = mp4_form(plain)
    assert type(mp4) is MP4_OD and mp4.tag == MP4_OD_TAG and mp4.esIdRefDescr == plain.esIdRefDescr
    assert build_descriptor(mp4)[0] == MP4_OD_TAG and parse_descriptor(build_descriptor(mp4)) == mp4
    assert mp4_form(mp4, mp4=False) == plain
    iod = mp4_form(InitialObjectDescriptor(esIdIncDescr=[ES_ID_Inc(3)]))
    assert type(iod) is MP4_IOD and parse_descriptor(build_descriptor(iod)) == iod


@pytest.mark.parametrize(
    "data, where",
    [
        (b"\x04\x03\x00\x05\xff", 4),  # ES_DescriptorRemove: an ES_ID cut in half
        (b"\x03\x01\x00", 2),  # ES_DescriptorUpdate: its objectDescriptorId cut off
        (b"\x01\x02\x0e\x00", 4),  # ObjectDescriptorUpdate holding an empty ES_ID_Inc
    ],
)
def test_bad_od_commands_raise_the_projects_error_with_the_byte(data: bytes, where: int) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        parse_od_commands(data)
    assert caught.value.byte == where and caught.value.path is not None
