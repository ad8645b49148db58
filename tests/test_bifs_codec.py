"""BIFS codec: bit I/O, BIFSConfig, SF/MF values, quantisation, and GPAC's reference streams."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bifs.codec import decode_scene, encode_scene
from bifs.codec.config import BIFSConfig, decode_config, encode_config
from bifs.codec.fields import (
    mf_uses_list,
    read_bulk,
    read_mantissa_float,
    read_sf_value,
    write_bulk,
    write_mantissa_float,
    write_sf_value,
)
from bifs.codec.quant import inverse_quantize, quantize
from bifs.fields import SFImageValue
from bifs.nodes import make_node
from bifs.scene import AccessUnit, FieldReplace, SceneDocument, SceneReplace, canonical
from bifs.xmt import read_xmt, read_xmt_file, write_xmt
from mp4fba.bits import BitReader, BitWriter, bits_for
from mp4fba.errors import Mp4fbaError
from tests.conftest import shared_path

SCENES = [
    "r1_face_fap_routes",
    "r2_fdp_deftables",
    "r3_fit_tts_od",
    "r4_body_bap",
    "r5_quant_usenames_v2",
]
float32s = st.floats(width=32, allow_nan=False, allow_infinity=False)


# ------------------------------------------------------------------ bits


def test_bits_for_follows_gpac_get_bit_size() -> None:
    assert [bits_for(n) for n in (0, 1, 2, 3, 4, 7, 8, 67, 295)] == [0, 1, 2, 2, 3, 3, 4, 7, 9]


@given(st.lists(st.tuples(st.integers(0, 2**70), st.integers(0, 70)), max_size=60))
def test_bit_writer_and_reader_agree(fields: list[tuple[int, int]]) -> None:
    out = BitWriter()
    for value, nbits in fields:
        out.write(value, nbits)
    data = out.getvalue()
    assert len(data) == (sum(n for _, n in fields) + 7) // 8
    reader = BitReader(data)
    for value, nbits in fields:
        assert reader.read(nbits) == value & ((1 << nbits) - 1)
    assert reader.remaining() < 8


def test_reading_past_the_end_names_the_bit() -> None:
    reader = BitReader(b"\xff")
    reader.read(5)
    with pytest.raises(Mp4fbaError) as caught:
        reader.read(4, "a test field")
    assert caught.value.bit == 5 and "a test field" in str(caught.value)


# ------------------------------------------------------------------ BIFSConfig


def test_config_v1_matches_gpac_dsi() -> None:
    config = BIFSConfig(nodeIDbits=3, pixelWidth=320, pixelHeight=240)
    assert encode_config(config).hex() == "18280a000780"
    assert decode_config(bytes.fromhex("1830")) == BIFSConfig(nodeIDbits=3, pixelMetric=True)


@given(
    st.integers(0, 31),
    st.integers(0, 31),
    st.integers(0, 31),
    st.booleans(),
    st.booleans(),
    st.booleans(),
    st.one_of(st.none(), st.tuples(st.integers(0, 65535), st.integers(0, 65535))),
)
def test_config_v2_round_trip(
    nodes: int,
    routes: int,
    protos: int,
    mesh: bool,
    pmf: bool,
    metric: bool,
    size: tuple[int, int] | None,
) -> None:
    config = BIFSConfig(
        version=2,
        nodeIDbits=nodes,
        routeIDbits=routes,
        protoIDbits=protos,
        use3DMeshCoding=mesh,
        usePredictiveMFField=pmf,
        pixelMetric=metric,
        pixelWidth=size[0] if size else None,
        pixelHeight=size[1] if size else None,
    )
    data = encode_config(config)
    assert decode_config(data, 2) == config
    assert len(data) == (1 + 1 + 15 + 1 + 2 + (32 if size else 0) + 7) // 8


def test_anim_config_round_trip_and_bad_configs() -> None:
    config = BIFSConfig(nodeIDbits=4, isCommandStream=False, randomAccess=True, animNodeIDs=(3, 7))
    assert decode_config(encode_config(config)) == config
    with pytest.raises(Mp4fbaError):
        encode_config(BIFSConfig(version=1, protoIDbits=2))
    with pytest.raises(Mp4fbaError) as caught:
        decode_config(b"\x18")
    assert caught.value.bit is not None


@given(st.binary(max_size=12), st.sampled_from([1, 2]))
def test_any_config_bytes_decode_or_fail_cleanly(data: bytes, version: int) -> None:
    try:
        config = decode_config(data, version)
    except Mp4fbaError as error:
        assert error.bit is not None
    else:
        assert encode_config(config) == data


# ------------------------------------------------------------------ SF values

SF_SAMPLES = {
    "SFBool": st.booleans(),
    "SFInt32": st.integers(-(2**31), 2**31 - 1),
    "SFFloat": float32s,
    "SFTime": st.floats(allow_nan=False, allow_infinity=False),
    "SFVec2f": st.tuples(float32s, float32s),
    "SFVec3f": st.tuples(float32s, float32s, float32s),
    "SFColor": st.tuples(float32s, float32s, float32s),
    "SFRotation": st.tuples(float32s, float32s, float32s, float32s),
    "SFVec4f": st.tuples(float32s, float32s, float32s, float32s),
    "SFString": st.text(max_size=40),
    "SFURL": st.one_of(st.text(max_size=20), st.integers(0, 1023)),
}


@pytest.mark.parametrize("field_type", sorted(SF_SAMPLES))
@settings(max_examples=40)
@given(data=st.data())
def test_sf_values_round_trip(field_type: str, data: st.DataObject) -> None:
    value = data.draw(SF_SAMPLES[field_type])
    out = BitWriter()
    write_sf_value(out, field_type, value, False)
    reader = BitReader(out.getvalue())
    assert read_sf_value(reader, field_type, False) == value


def test_sf_layouts_follow_systems_md() -> None:
    out = BitWriter()
    write_sf_value(out, "SFString", "l_forearm", False)  # nbBits 4, length 9, 9 bytes
    assert out.tell() == 5 + 4 + 72
    out = BitWriter()
    write_sf_value(out, "SFURL", 20, False)  # isOD 1, ODID 20 in 10 bits
    assert out.getvalue() == bytes([0b10000010, 0b10000000])
    out = BitWriter()
    write_sf_value(out, "SFString", "", False)
    assert out.tell() == 5
    image = SFImageValue(2, 1, 3, (0x112233, 0x445566))
    out = BitWriter()
    write_sf_value(out, "SFImage", image, False)
    assert out.tell() == 12 + 12 + 2 + 48
    assert read_sf_value(BitReader(out.getvalue()), "SFImage", False) == image


@given(float32s)
def test_mantissa_float_keeps_the_top_mantissa_bits(value: float) -> None:
    out = BitWriter()
    write_mantissa_float(out, value)
    back = read_mantissa_float(BitReader(out.getvalue()))
    bits = struct.unpack(">I", struct.pack(">f", value))[0]
    exponent = (bits >> 23) & 0xFF
    if value == 0 or exponent in (0, 255):
        return  # zero, denormals: GPAC's coding does not represent them
    expected = struct.unpack(">f", struct.pack(">I", bits & 0xFFFFFE00))[0]
    assert back == expected


@pytest.mark.parametrize("sf_type", ["SFInt32", "SFFloat", "SFVec2f", "SFVec3f", "SFRotation"])
@settings(max_examples=25)
@given(data=st.data())
def test_bulk_vectors_equal_value_by_value_coding(sf_type: str, data: st.DataObject) -> None:
    values = data.draw(st.lists(SF_SAMPLES[sf_type], min_size=1, max_size=30))
    bulk, single = BitWriter(), BitWriter()
    bulk.write(1, 3)
    single.write(1, 3)
    assert write_bulk(bulk, sf_type, values)
    for value in values:
        write_sf_value(single, sf_type, value, False)
    assert bulk.getvalue() == single.getvalue()
    reader = BitReader(bulk.getvalue(), start_bit=3)
    assert read_bulk(reader, sf_type, len(values)) == values


def test_mf_list_or_vector_as_gpac() -> None:
    # Coordinate with 4 or 5 points: list; coordIndex with 8 values: vector (traces r1/r2)
    assert mf_uses_list(4) and mf_uses_list(5) and mf_uses_list(6)
    assert not mf_uses_list(8)


def test_quantiser_matches_the_reference_and_inverts() -> None:
    assert quantize(-1.0, 1.0, 10, 0.25) == 639
    assert quantize(-1.0, 1.0, 10, -5.0) == 0 and quantize(-1.0, 1.0, 10, 5.0) == 1023
    assert inverse_quantize(-1.0, 1.0, 10, 639) == pytest.approx(0.2492668, abs=1e-6)
    for q in range(0, 1024, 31):
        assert quantize(-1.0, 1.0, 10, inverse_quantize(-1.0, 1.0, 10, q)) == q


# ------------------------------------------------------------------ worked layout


def test_worked_layout_of_systems_md_2_9() -> None:
    root = make_node("Group", children=[make_node("Face", fap=make_node("FAP"))])
    doc = SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])])
    coded = encode_scene(doc)
    assert coded.access_units == [(0.0, bytes.fromhex("c005a1c02700"))]
    assert coded.object_type_indication == 1
    assert decode_config(coded.config).nodeIDbits == 1


def test_v2_escape_sample_of_systems_md_2_10() -> None:
    """Body/BDP/BodyDefTable/BAP in a v1 stream: escape codes, as MP4Box wrote them."""
    table = make_node("BodyDefTable", bodySceneGraphNodeName="seg", bapIDs=[1, 2])
    body = make_node(
        "Body",
        def_name="N0",
        bdp=make_node("BDP", bodyDefTables=[table]),
        bap=make_node("BAP", def_name="N1", sacroiliac_tilt=5),
    )
    doc = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[body]))])]
    )
    coded = encode_scene(doc, version=1)
    assert coded.access_units[0][1].hex() == (
        "c005a00e69a4c5b9b2b3d0000000080000000a1550000000000b40"
    )
    assert decode_config(coded.config).nodeIDbits == 2
    assert encode_scene(doc).object_type_indication == 2


def test_field_replace_of_a_v1_node_keeps_a_v1_config() -> None:
    fap = make_node("FAP", def_name="F", open_jaw=5)
    doc = SceneDocument(
        access_units=[
            AccessUnit(
                0.0, [SceneReplace(make_node("Group", children=[make_node("Face", fap=fap)]))]
            ),
            AccessUnit(1.0, [FieldReplace("F", "head_pitch", 30)]),
        ]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(doc, header=False)
    # Replace(10) Field(01) nodeID-1=0 (1 bit), IN index 47 (7 bits), then 32 bits of 30
    assert coded.access_units[1][1][:2] == bytes([0b10010010, 0b11110000])


# ------------------------------------------------------------------ GPAC reference streams


def _reference(name: str) -> tuple[Path, dict, bytes, list[tuple[float, bytes]]]:
    folder = shared_path("spec", "bifs", "reference", name)
    config = json.loads((folder / f"{name}.config.json").read_text())
    track = config["tracks"][0]
    units = [
        (unit["cts_ms"] / 1000, (folder / unit["file"]).read_bytes())
        for unit in config["access_units"]
        if unit["stream"] == "bifs"
    ]
    return folder, track, bytes.fromhex(track["decoder_specific_info_hex"]), units


@pytest.mark.shared
@pytest.mark.parametrize("name", SCENES)
def test_xmt_encodes_to_gpac_bytes(name: str) -> None:
    folder, track, dsi, units = _reference(name)
    doc = read_xmt_file(str(folder / f"{name}.xmt"))
    coded = encode_scene(doc, version=1, use_names=name.startswith("r5"))
    assert coded.access_units == units
    assert coded.config == dsi and track["decoder_config"]["oti"] == 1


@pytest.mark.shared
@pytest.mark.parametrize("name", SCENES)
def test_config_version_follows_the_content(name: str) -> None:
    folder, _, dsi, units = _reference(name)
    doc = read_xmt_file(str(folder / f"{name}.xmt"))
    coded = encode_scene(doc, use_names=name.startswith("r5"))
    has_v2_nodes = name in ("r4_body_bap", "r5_quant_usenames_v2")
    assert coded.object_type_indication == (2 if has_v2_nodes else 1)
    assert coded.access_units == units  # the AU bytes do not depend on the config version
    ours = decode_config(coded.config, coded.object_type_indication)
    gpacs = decode_config(dsi, 1)
    assert (
        ours.nodeIDbits,
        ours.routeIDbits,
        ours.pixelMetric,
        ours.pixelWidth,
        ours.pixelHeight,
    ) == (
        gpacs.nodeIDbits,
        gpacs.routeIDbits,
        gpacs.pixelMetric,
        gpacs.pixelWidth,
        gpacs.pixelHeight,
    )
    if has_v2_nodes:  # GPAC writes v1 here; we do not (docs/decisions.md)
        assert coded.config != dsi and ours.version == 2


def _close(a: object, b: object, tolerance: float) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_close(x, y, tolerance) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, abs_tol=tolerance)
    return a == b


@pytest.mark.shared
@pytest.mark.parametrize("name", SCENES)
def test_gpac_bytes_decode_to_the_scene(name: str) -> None:
    folder, _, dsi, units = _reference(name)
    decoded = decode_scene(dsi, units)
    source = read_xmt_file(str(folder / f"{name}.xmt"))
    source.access_units = source.stream_units("bifs")
    names = name.startswith("r5")
    ours, theirs = (
        canonical(decoded, header=False, names=names),
        canonical(source, header=False, names=names),
    )
    if names:  # r5: USENAMES came from MP4Box -def, and 10-bit position quantisation
        for command in source.access_units[0].commands:
            if isinstance(command, SceneReplace):
                command.use_names = True
        theirs = canonical(source, header=False, names=True)
        assert ours != theirs and _close(ours, theirs, 1.0 / 1023)
    else:
        assert ours == theirs
    dump = read_xmt_file(str(folder / f"{name}.mp4box_dump.xmt"))
    dump.access_units = dump.stream_units("bifs")
    assert _close(ours, canonical(dump, header=False, names=names), 1e-5)
    # re-encoding what we decoded gives GPAC's bytes back
    assert encode_scene(decoded, version=1).access_units == units


@pytest.mark.shared
@pytest.mark.parametrize("name", SCENES[:4] + SCENES[4:])
def test_encoder_writes_every_element_where_gpac_traces_it(name: str) -> None:
    folder, _, _, _ = _reference(name)
    doc = read_xmt_file(str(folder / f"{name}.xmt"))
    traces: list[list[tuple[int, int, int]]] = []
    encode_scene(doc, version=1, use_names=name.startswith("r5"), traces=traces)
    written = [{offset: (nbits, value) for offset, nbits, value in trace} for trace in traces]
    rows = (folder / f"{name}.bifs_trace.tsv").read_text().splitlines()[1:]
    checked = 0
    for row in rows:
        au, offset, element, nbits, value = row.split("\t")[:5]
        if not offset or element in ("string", "name") or int(nbits) == 0:
            continue
        got = written[int(au) - 1].get(int(offset))
        assert got is not None, f"AU {au} bit {offset}: nothing written where GPAC wrote {element}"
        assert got[0] == int(nbits), f"AU {au} bit {offset} {element}"
        if value == "?":
            continue
        if element == "SFFloat":
            assert struct.unpack(">f", got[1].to_bytes(4, "big"))[0] == pytest.approx(
                float(value), rel=1e-5, abs=1e-6
            )
        elif element == "SFTime":
            assert struct.unpack(">d", got[1].to_bytes(8, "big"))[0] == float(value)
        elif element == "SFInt32":
            assert got[1] - (got[1] >> 31 << 32) == int(value)
        elif value.lstrip("-").isdigit():
            assert got[1] == int(value), f"AU {au} bit {offset} {element}"
        checked += 1
    assert checked > 20 or name.startswith("r5")


@pytest.mark.shared
@pytest.mark.parametrize("name", SCENES)
def test_decoded_scene_survives_xmt(name: str) -> None:
    _, _, dsi, units = _reference(name)
    decoded = decode_scene(dsi, units)
    again = read_xmt(write_xmt(decoded))
    assert canonical(again) == canonical(decoded)
    coded = encode_scene(again, version=1)
    assert coded.access_units == units and coded.config == dsi
