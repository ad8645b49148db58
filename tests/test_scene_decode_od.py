"""`mp4fba scene decode` keeps the OD stream: OD access unit bytes <-> XMT-A OD commands."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bifs.codec import encode_scene, node_count
from bifs.codec.container import BifsFile, build_bifs_file, parse_bifs_file
from bifs.scene import ObjectDescriptorUpdate, canonical
from bifs.xmt import read_xmt, read_xmt_file, write_xmt
from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems import xmt_od
from mp4fba.systems.files import check_file
from mp4fba.systems.scene import bifs_file_of, decoded_document, od_units_bytes
from tests.conftest import REPO, shared_path


def _scene_paths() -> list[Path]:
    return [
        REPO / "examples" / "face_body_tts.xmt",
        REPO / "mp4fba" / "compositor" / "data" / "avatar.xmt",
    ]


def _round_trip(source: Path, tmp_path: Path) -> tuple[Path, Path]:
    """XMT-A -> .bifs -> XMT-A with library calls (what `scene encode|decode` do)."""
    coded, decoded = tmp_path / f"{source.stem}.bifs", tmp_path / f"{source.stem}.back.xmt"
    doc = read_xmt_file(str(source))
    coded.write_bytes(build_bifs_file(bifs_file_of(encode_scene(doc), doc)))
    back = decoded_document(parse_bifs_file(coded.read_bytes(), str(coded)))
    decoded.write_bytes(write_xmt(back))
    return coded, decoded


def _assert_same_scene_and_od_bytes(source: Path, tmp_path: Path) -> None:
    coded, decoded = _round_trip(source, tmp_path)
    original = read_xmt_file(str(source))
    back = read_xmt_file(str(decoded))
    assert back.stream_units("od"), "the decoded XMT-A has no OD access unit"
    content = parse_bifs_file(coded.read_bytes(), str(coded))
    if b"<QuantizationParameter" in source.read_bytes():
        # a quantised scene comes back with its quantised values (test_avatar_scene_size
        # renders them): the same nodes, and a coding of the same size within a few bytes
        assert node_count(back) == node_count(original)
        again = tmp_path / f"{source.stem}.again.bifs"
        assert main(["scene", "encode", str(decoded), "-o", str(again)]) == 0
        sizes = [
            sum(len(au) for _t, au in parse_bifs_file(path.read_bytes(), str(path)).access_units)
            for path in (coded, again)
        ]
        assert abs(sizes[0] - sizes[1]) < 1e-3 * sizes[0]
    else:
        assert canonical(back, header=False) == canonical(original, header=False)
    assert od_units_bytes(back, back.stream_units("od")) == content.od_access_units
    assert check_file(decoded.read_bytes(), str(decoded)) == []


@pytest.mark.parametrize("source", _scene_paths(), ids=lambda p: p.name)
def test_scene_decode_gives_back_the_od_stream(source: Path, tmp_path: Path) -> None:
    _assert_same_scene_and_od_bytes(source, tmp_path)


@pytest.mark.shared
def test_reference_scene_r3_round_trips_with_its_od_stream(tmp_path: Path) -> None:
    source = shared_path("spec", "bifs", "reference", "r3_fit_tts_od", "r3_fit_tts_od.xmt")
    _assert_same_scene_and_od_bytes(source, tmp_path)


def test_decoded_od_update_names_read_back_to_the_same_numbers(tmp_path: Path) -> None:
    _, decoded = _round_trip(_scene_paths()[0], tmp_path)
    back = read_xmt_file(str(decoded))
    update = back.stream_units("od")[0].commands[0]
    assert isinstance(update, ObjectDescriptorUpdate)
    descriptor = update.descriptors[0]
    assert (descriptor.attributes["objectDescriptorID"], descriptor.attributes["binaryID"]) == (
        "od10",
        "10",
    )
    commands = xmt_od.od_commands([update], xmt_od.Names())
    assert isinstance(commands[0], od.ObjectDescriptorUpdate)
    first = commands[0].OD[0]
    assert isinstance(first, od.ObjectDescriptor)
    assert first.ObjectDescriptorID == 10 and first.esDescr[0].ES_ID == 10


# --- generated OD commands ------------------------------------------------------------------------


def _u(bits: int) -> st.SearchStrategy[int]:
    return st.integers(0, (1 << bits) - 1)


_URL = st.text(
    st.characters(min_codepoint=0x20, max_codepoint=0x7E) | st.sampled_from("éø€"), max_size=20
).map(lambda t: t.encode("utf-8"))


@st.composite
def sl_configs(draw: st.DrawFn) -> od.SLConfigDescriptor:
    predefined = draw(st.sampled_from([0, 0, 1, 2, 7]))
    if predefined:
        return od.SLConfigDescriptor(predefined=predefined)
    slc = od.SLConfigDescriptor(predefined=0)
    for flag in dataclasses.fields(slc):
        if flag.type == "bool":
            setattr(slc, flag.name, draw(st.booleans()))
    for attr, bits in (
        ("timeStampResolution", 32),
        ("OCRResolution", 32),
        ("timeStampLength", 6),
        ("OCRLength", 8),
        ("AU_Length", 8),
        ("instantBitrateLength", 8),
        ("degradationPriorityLength", 4),
        ("AU_seqNumLength", 5),
        ("packetSeqNumLength", 5),
    ):
        setattr(slc, attr, draw(_u(bits)))
    if slc.durationFlag:
        slc.timeScale = draw(_u(32))
        slc.accessUnitDuration = draw(_u(16))
        slc.compositionUnitDuration = draw(_u(16))
    if not slc.useTimeStampsFlag:
        slc.startDecodingTimeStamp = draw(_u(slc.timeStampLength))
        slc.startCompositionTimeStamp = draw(_u(slc.timeStampLength))
    return slc


@st.composite
def es_descriptors(draw: st.DrawFn) -> od.ES_Descriptor:
    dcd = draw(
        st.none()
        | st.builds(
            od.DecoderConfigDescriptor,
            objectTypeIndication=_u(8),
            streamType=_u(6),
            upStream=st.booleans(),
            bufferSizeDB=_u(24),
            maxBitrate=_u(32),
            avgBitrate=_u(32),
            decSpecificInfo=st.none() | st.builds(od.DecoderSpecificInfo, st.binary(max_size=12)),
        )
    )
    return od.ES_Descriptor(
        ES_ID=draw(_u(16)),
        dependsOn_ES_ID=draw(st.none() | _u(16)),
        URLstring=draw(st.none() | _URL),
        OCR_ES_ID=draw(st.none() | _u(16)),
        streamPriority=draw(_u(5)),
        decConfigDescr=dcd,
        slConfigDescr=draw(sl_configs()),
    )


object_descriptors = st.builds(
    od.ObjectDescriptor,
    ObjectDescriptorID=_u(10),
    URLstring=st.none() | _URL,
    esDescr=st.lists(es_descriptors(), max_size=2),
)

od_command_lists = st.lists(
    st.one_of(
        st.builds(od.ObjectDescriptorUpdate, st.lists(object_descriptors, max_size=2)),
        st.builds(od.ObjectDescriptorRemove, st.lists(_u(10), max_size=4)),
        st.builds(od.ES_DescriptorUpdate, _u(10), st.lists(es_descriptors(), max_size=2)),
        st.builds(od.ES_DescriptorRemove, _u(10), st.lists(_u(16), max_size=4)),
    ),
    max_size=3,
)


@settings(max_examples=120, deadline=None)
@given(od_command_lists)
def test_generated_od_commands_survive_xmt_trees(commands: list[od.ODCommand]) -> None:
    trees = [xmt_od.xmt_od_command(c) for c in commands]
    assert xmt_od.od_commands(trees, xmt_od.Names()) == commands
    data = od.build_od_commands(commands)
    assert xmt_od.xmt_od_commands(data) == trees


@settings(max_examples=25, deadline=None)
@given(od_command_lists.filter(bool))  # an empty unit has no XMT-A form (an empty <par>)
def test_generated_od_units_survive_an_xmt_file(commands: list[od.ODCommand]) -> None:
    data = od.build_od_commands(commands)
    content = BifsFile(2, bytes.fromhex("06005014000f00"), [], [(0.5, data)])
    doc = decoded_document(content)
    back = read_xmt(write_xmt(doc), "generated.xmt")
    assert canonical(back, header=False) == canonical(doc, header=False)
    assert od_units_bytes(back, back.stream_units("od")) == [(0.5, data)]


# --- malformed OD bytes ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "data",
    [
        bytes([0x01, 0x05, 0x01, 0x02]),  # an update claiming more bytes than there are
        bytes([0x01, 0x80, 0x80, 0x80, 0x80, 0x01]),  # a size field longer than four bytes
        bytes([0x03, 0x01, 0x00]),  # an ES_DescriptorUpdate cut inside its objectDescriptorId
        bytes([0x04, 0x03, 0x00, 0x40, 0x01]),  # an ES_DescriptorRemove with half an ES_ID
        bytes([0x05, 0x01, 0x00]),  # an IPMP update: no XMT-A form here
        bytes([0x01, 0x04, 0x11, 0x02, 0x00, 0x5F]),  # an MP4_OD in an OD stream
    ],
    ids=["overlong", "size-field", "cut-od-id", "odd-es-ids", "ipmp", "mp4-od"],
)
def test_malformed_od_bytes_raise_mp4fba_error(data: bytes) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        xmt_od.xmt_od_commands(data, unit=3)
    assert caught.value.path is not None and "OD access unit 3" in caught.value.path


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=40))
def test_arbitrary_od_bytes_decode_or_raise_mp4fba_error(data: bytes) -> None:
    try:
        trees = xmt_od.xmt_od_commands(data)
    except Mp4fbaError:
        return
    assert od.build_od_commands(xmt_od.od_commands(trees, xmt_od.Names())) is not None


def test_scene_decode_names_the_file_of_a_bad_od_unit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    coded, _ = _round_trip(_scene_paths()[0], tmp_path)
    content = parse_bifs_file(coded.read_bytes(), str(coded))
    content.od_access_units = [(0.0, b"\x01\x7f\x01")]
    broken = tmp_path / "broken.bifs"
    broken.write_bytes(build_bifs_file(content))
    assert main(["scene", "decode", str(broken), "-o", str(tmp_path / "no.xmt")]) == 1
    assert "broken.bifs" in capsys.readouterr().err
    assert not (tmp_path / "no.xmt").exists()


def test_demo_step_compares_the_od_stream_too(tmp_path: Path) -> None:
    from mp4fba.cli.scene import demo_step

    lines = demo_step(REPO / "examples", tmp_path)
    tts = next(line for line in lines if line.startswith("face_body_tts.xmt"))
    assert "1 OD AUs" in tts and "(decoded back: same scene)" in tts
    decoded = read_xmt_file(str(tmp_path / "scene" / "face_body_tts.decoded.xmt"))
    assert [type(c).__name__ for u in decoded.stream_units("od") for c in u.commands] == [
        "ObjectDescriptorUpdate"
    ]


@pytest.mark.parametrize(
    "command",
    [
        od.ES_DescriptorUpdate(
            1, [od.ES_Descriptor(1, URLstring=b"\xff\xfe", slConfigDescr=od.SLConfigDescriptor())]
        ),
        od.ES_DescriptorUpdate(
            1, [od.ES_Descriptor(1, URLstring=b"a\x01b", slConfigDescr=od.SLConfigDescriptor())]
        ),
        od.ES_DescriptorUpdate(
            1, [od.ES_Descriptor(1, slConfigDescr=od.SLConfigDescriptor(extension=b"\x00"))]
        ),
        od.ES_DescriptorUpdate(1, [od.ES_Descriptor(1, slConfigDescr=None)]),
        od.ObjectDescriptorUpdate([od.ObjectDescriptor(3, esIdRefDescr=[od.ES_ID_Ref(1)])]),
        od.ObjectDescriptorUpdate([od.ObjectDescriptor(3, extra=[od.RawDescriptor(0x40, b"x")])]),
    ],
    ids=["non-utf8-url", "control-url", "sl-extension", "no-sl", "es-id-ref", "unknown-tag"],
)
def test_od_content_without_an_xmt_form_is_refused(command: od.ODCommand) -> None:
    with pytest.raises(Mp4fbaError, match="no XMT-A form"):
        xmt_od.xmt_od_command(command)


def test_scene_decode_blames_a_bad_config_and_refuses_a_stray_oti(tmp_path: Path, capsys) -> None:
    coded, config, aus = tmp_path / "s.bifs", tmp_path / "s.cfg", tmp_path / "aus"
    assert (
        main(
            [
                "scene",
                "encode",
                str(REPO / "examples" / "face_fdp.xmt"),
                "-o",
                str(coded),
                "--config",
                str(config),
                "--split",
                str(aus),
            ]
        )
        == 0
    )
    bad = tmp_path / "bad.cfg"
    bad.write_bytes(b"\xff\xff")
    for source in (coded, aus / "au_001.bin"):
        assert (
            main(
                [
                    "scene",
                    "decode",
                    str(source),
                    "--config",
                    str(bad),
                    "-o",
                    str(tmp_path / "x.xmt"),
                ]
            )
            == 1
        )
        err = capsys.readouterr().err
        assert f"{bad}, BIFSConfig" in err and str(source) not in err
    assert main(["scene", "decode", str(coded), "--oti", "2", "-o", str(tmp_path / "y.xmt")]) == 1
    assert "--oti goes with --config" in capsys.readouterr().err
    assert not (tmp_path / "x.xmt").exists() and not (tmp_path / "y.xmt").exists()
