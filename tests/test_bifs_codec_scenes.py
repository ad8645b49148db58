"""BIFS codec on generated scenes (drawn from the node tables), on malformed streams, and
through the `mp4fba scene` command line."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bifs.codec import decode_scene, encode_scene
from bifs.codec.config import BIFSConfig, decode_config, encode_config
from bifs.codec.container import BifsFile, build_bifs_file, parse_bifs_file
from bifs.fields import SFImageValue, sf_type
from bifs.nodes import NODE_TYPES, FieldDef, Node, Use, make_node
from bifs.scene import (
    AccessUnit,
    FieldReplace,
    IndexedValueDelete,
    IndexedValueInsert,
    IndexedValueReplace,
    NodeDelete,
    NodeInsert,
    NodeReplace,
    Route,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneDocument,
    SceneReplace,
    assign_node_ids,
    canonical,
)
from bifs.xmt import read_xmt, read_xmt_file, write_xmt
from mp4fba.bits import BitWriter
from mp4fba.cli import scene as scene_cli
from mp4fba.errors import Mp4fbaError
from tests.bifs_strategies import scenes as model_scenes
from tests.conftest import REPO, shared_path

# Nodes left out of generated scenes: special syntax (Script), quantisation switches
# (QuantizationParameter: lossy, tested on the reference scene), attribute references
# (Storage), and the two nodes whose strings GPAC codes specially (CacheTexture, BitWrapper).
EXCLUDED = {"Script", "QuantizationParameter", "Storage", "CacheTexture", "BitWrapper"}
# (Storage holds attribute references to DEF'd nodes: test_attribute_references_of_storage)
TOP_NODES = ["Group", "OrderedGroup"]

# + 0.0 turns -0.0 into 0.0: the XMT writer prints both as "0" (BIFS itself keeps the sign)
float32s = st.floats(
    width=32, allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6
).map(lambda x: x + 0.0)
texts = st.text(st.characters(codec="utf-8", exclude_categories=("Cc", "Cs")), max_size=12)


def _members(ndt_name: str) -> list[str]:
    return [
        name
        for name, t in NODE_TYPES.items()
        if ndt_name in t.ndts and name not in EXCLUDED and t.coding == "N"
    ]


def _sf_strategy(field_type: str) -> st.SearchStrategy[Any]:
    if field_type == "SFBool":
        return st.booleans()
    if field_type == "SFInt32":
        return st.one_of(st.integers(-5, 300), st.integers(-(2**31), 2**31 - 1))
    if field_type == "SFFloat":
        return float32s
    if field_type == "SFTime":
        return st.floats(min_value=0, max_value=1e6, allow_nan=False)
    sizes = {"SFVec2f": 2, "SFVec3f": 3, "SFColor": 3, "SFRotation": 4, "SFVec4f": 4}
    if field_type in sizes:
        return st.tuples(*[float32s] * sizes[field_type])
    if field_type == "SFString":
        return texts
    if field_type == "SFURL":
        return st.one_of(st.integers(1, 1023), st.text("abcdefgh:/.", min_size=1, max_size=12))
    if field_type == "SFImage":
        return st.integers(1, 3).flatmap(
            lambda c: st.integers(0, 3).flatmap(
                lambda n: st.lists(st.integers(0, (1 << (8 * c)) - 1), min_size=n, max_size=n).map(
                    lambda px: (
                        SFImageValue(n, 1 if n else 0, c, tuple(px))
                        if n
                        else SFImageValue(0, 0, c, ())
                    )
                )
            )
        )
    raise LookupError(field_type)


def _codable(fdef: FieldDef) -> bool:
    return not fdef.is_event and fdef.type not in ("SFCommandBuffer", "MFScript", "MFAttrRef")


@st.composite
def nodes(draw: st.DrawFn, ndt_name: str, depth: int, names: list[str]) -> Node:
    """A node of NDT `ndt_name` with random fields (children down to `depth`)."""
    name = draw(st.sampled_from(_members(ndt_name)))
    node = make_node(name)
    for fdef in node.type.fields_in("def"):
        if not _codable(fdef) or not draw(st.booleans()):
            continue
        if fdef.is_node:
            if depth <= 0 or not _members(fdef.ndt or ""):
                continue
            if fdef.type == "SFNode":
                node.fields[fdef.name] = draw(nodes(fdef.ndt, depth - 1, names))
            else:
                node.fields[fdef.name] = draw(
                    st.lists(nodes(fdef.ndt, depth - 1, names), max_size=2)
                )
        elif fdef.is_mf:
            node.fields[fdef.name] = draw(
                st.lists(_sf_strategy(sf_type(fdef.type)), max_size=draw(st.sampled_from([3, 12])))
            )
        else:
            node.fields[fdef.name] = draw(_sf_strategy(fdef.type))
    if draw(st.integers(0, 3)) == 0:
        node.def_name = f"D{len(names)}"
        names.append(node.def_name)
    return node


@st.composite
def documents(draw: st.DrawFn) -> SceneDocument:
    """A SceneReplace of a generated tree, then an AU of commands on its DEF'd nodes."""
    names: list[str] = []
    root = make_node(draw(st.sampled_from(TOP_NODES)))
    root.fields["children"] = draw(st.lists(nodes("SF3DNode", 2, names), min_size=1, max_size=3))
    root.def_name = "TOP"
    doc = SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])])
    defined = {n.def_name: n for n in doc.nodes() if n.def_name}
    commands: list[Any] = []
    for def_name in draw(st.lists(st.sampled_from(sorted(defined)), max_size=4)):
        node = defined[def_name]
        targets = [
            f
            for f in node.type.fields_in("in")
            if f.type not in ("SFNode", "MFNode", "SFCommandBuffer", "MFScript", "MFAttrRef")
        ]
        if not targets:
            continue
        fdef = draw(st.sampled_from(targets))
        element = _sf_strategy(sf_type(fdef.type))
        if fdef.is_mf:
            kind = draw(st.integers(0, 3))
            position = draw(st.one_of(st.just("BEGIN"), st.just("END"), st.integers(0, 300)))
            if kind == 0:
                commands.append(
                    FieldReplace(def_name, fdef.name, draw(st.lists(element, max_size=4)))
                )
            elif kind == 1:
                commands.append(IndexedValueInsert(def_name, fdef.name, position, draw(element)))
            elif kind == 2:
                commands.append(IndexedValueReplace(def_name, fdef.name, position, draw(element)))
            else:
                commands.append(IndexedValueDelete(def_name, fdef.name, position))
        else:
            commands.append(FieldReplace(def_name, fdef.name, draw(element)))
    commands.append(
        NodeInsert(
            "TOP", draw(st.sampled_from(["BEGIN", "END", 3])), draw(nodes("SF3DNode", 1, []))
        )
    )
    if draw(st.booleans()):
        commands.append(NodeReplace(sorted(defined)[-1], None))
    if commands:
        doc.access_units.append(AccessUnit(draw(st.floats(0.5, 100.0)), commands))
    return doc


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_generated_scenes_round_trip_through_bifs_and_xmt(doc: SceneDocument) -> None:
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    expected = canonical(doc, header=False)
    assert canonical(back, header=False) == expected
    # XMT -> BIFS -> XMT: the scene written as XMT codes to the same bytes and reads back
    again = read_xmt(write_xmt(doc))
    assert encode_scene(again).access_units == coded.access_units
    assert canonical(read_xmt(write_xmt(back)), header=False) == expected


def test_routes_and_route_commands_round_trip() -> None:
    sensor = make_node("TimeSensor", def_name="T", cycleInterval=2.0)
    valuator = make_node("Valuator", def_name="V")
    fap = make_node("FAP", def_name="F")
    root = make_node("Group", children=[sensor, valuator, make_node("Face", fap=fap)])
    routes = [
        Route("T", "fraction_changed", "V", "inSFFloat", def_name="JAWROUTE"),
        Route("V", "outSFInt32", "F", "open_jaw"),
    ]
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(root, routes)]),
            AccessUnit(
                1.0,
                [
                    RouteReplace("JAWROUTE", Route("T", "fraction_changed", "V", "inSFFloat")),
                    RouteInsert(Route("V", "outSFInt32", "F", "head_yaw", def_name="EXTRA")),
                    RouteDelete("EXTRA"),
                    NodeDelete("V"),
                ],
            ),
        ]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(doc, header=False)
    assert back.access_units[0].commands[0].routes[0].def_name == "R0"  # GPAC's R<ID-1>


def test_local_quantization_parameter_codes_the_next_sibling_only() -> None:
    qp = make_node(
        "QuantizationParameter",
        isLocal=True,
        position3DQuant=True,
        position3DMin=(0.0, 0.0, 0.0),
        position3DMax=(1.0, 1.0, 1.0),
        position3DNbBits=4,
    )
    near = make_node("Transform", translation=(0.5, 0.25, 1.0))
    far = make_node("Transform", translation=(0.5, 0.25, 1.0))
    root = make_node("Group", children=[qp, near, far])
    doc = SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])])
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    children = back.access_units[0].commands[0].root.fields["children"]
    step = 1 / 15
    assert all(
        abs(a - b) <= step / 2 + 1e-6
        for a, b in zip(children[1].fields["translation"], (0.5, 0.25, 1.0))
    )
    assert children[1].fields["translation"] != (0.5, 0.25, 1.0)
    assert children[2].fields["translation"] == (0.5, 0.25, 1.0)


def test_category_13_integers_use_the_table_bits() -> None:
    viseme = make_node("Viseme", viseme_select1=21, viseme_blend=17)
    face = make_node("Face", fap=make_node("FAP", viseme=viseme))
    qp = make_node("QuantizationParameter")
    plain = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[face]))])]
    )
    quantised = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[qp, face]))])]
    )
    size_plain = len(encode_scene(plain).access_units[0][1])
    coded = encode_scene(quantised)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(quantised, header=False)
    # two SFInt32 of 32 bits became 5 + 6 bits; the QP node itself costs a few bytes
    assert len(coded.access_units[0][1]) < size_plain + 4
    with pytest.raises(Mp4fbaError, match="category 13"):
        viseme.fields["viseme_select1"] = 40  # [0, 31] in 5 bits
        encode_scene(quantised)


# ------------------------------------------------------------------ malformed streams


def _reference_units() -> list[tuple[bytes, list[tuple[float, bytes]]]]:
    found = []
    folder = shared_path("spec", "bifs", "reference")
    for scene in sorted(folder.glob("r*")):
        config = json.loads((scene / f"{scene.name}.config.json").read_text())
        units = [
            (u["cts_ms"] / 1000, (scene / u["file"]).read_bytes())
            for u in config["access_units"]
            if u["stream"] == "bifs"
        ]
        found.append((bytes.fromhex(config["tracks"][0]["decoder_specific_info_hex"]), units))
    return found


@pytest.mark.shared
def test_every_truncation_of_the_reference_aus_is_a_located_error() -> None:
    for config, units in _reference_units():
        for index, (time, data) in enumerate(units):
            for cut in range(0, len(data), max(1, len(data) // 40)):
                broken = units[:index] + [(time, data[:cut])]
                with pytest.raises(Mp4fbaError) as caught:
                    decode_scene(config, broken)
                assert caught.value.bit is not None and "access unit" in str(caught.value)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200), st.sampled_from([1, 2]))
def test_random_bytes_never_escape_as_another_exception(data: bytes, oti: int) -> None:
    config = bytes.fromhex("18280a000780") if oti == 1 else bytes.fromhex("06005014000f00")
    try:
        decode_scene(config, [(0.0, data)], object_type_indication=oti)
    except Mp4fbaError as error:
        assert error.bit is not None or error.path is not None


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=60))
def test_random_commands_after_a_valid_scene(data: bytes) -> None:
    root = make_node(
        "Group",
        def_name="G",
        children=[make_node("Face", def_name="F", fap=make_node("FAP", def_name="P"))],
    )
    coded = encode_scene(SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])]))
    try:
        decode_scene(coded.config, coded.access_units + [(1.0, data)])
    except Mp4fbaError as error:
        assert error.bit is not None


def _bits(*fields: tuple[int, int]) -> bytes:
    out = BitWriter()
    for value, nbits in fields:
        out.write(value, nbits)
    return out.getvalue()


def test_node_code_outside_the_ndt_is_named() -> None:
    # SceneReplace, reserved, USENAMES 0, moreProtos 0, USE 0, SFTopNode code 6 (only 1-4)
    data = _bits((3, 2), (0, 6), (0, 1), (0, 1), (0, 1), (6, 3))
    with pytest.raises(
        Mp4fbaError, match="node code 6 is not in the version 1 table of SFTopNode"
    ) as caught:
        decode_scene(bytes.fromhex("18280a000780"), [(0.0, data)])
    assert caught.value.bit == 11


def test_field_index_out_of_range_is_named() -> None:
    root = make_node("Group", children=[make_node("Face", fap=make_node("FAP", def_name="P"))])
    coded = encode_scene(SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(root)])]))
    # Replace Field of node 1 (1 bit), FAP IN index 100 of 68
    data = _bits((2, 2), (1, 2), (0, 1), (100, 7), (0, 32), (0, 1))
    with pytest.raises(Mp4fbaError, match="field index 100 is out of range: FAP has 68") as caught:
        decode_scene(coded.config, coded.access_units + [(1.0, data)])
    assert caught.value.bit == 5 and "access unit 2" in str(caught.value)


def test_use_of_an_unknown_node_and_trailing_garbage() -> None:
    data = _bits((3, 2), (0, 6), (0, 1), (0, 1), (1, 1), (0, 3))  # top node USE of ID 1
    with pytest.raises(Mp4fbaError, match="no earlier node DEFines"):
        decode_scene(bytes.fromhex("18280a000780"), [(0.0, data)])
    good = bytes.fromhex("c005a1c02700")
    with pytest.raises(Mp4fbaError, match="left after the last command"):
        decode_scene(encode_config(BIFSConfig(nodeIDbits=1)), [(0.0, good + b"\x00")])
    assert decode_scene(encode_config(BIFSConfig(nodeIDbits=1)), [(0.0, good)])


def test_encoder_refuses_what_bifs_cannot_hold() -> None:
    face = make_node("Face", fap=make_node("Viseme"))  # Viseme is not an SFFAPNode
    doc = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[face]))])]
    )
    with pytest.raises(Mp4fbaError, match="cannot stand where SFFAPNode"):
        encode_scene(doc)
    doc = SceneDocument(access_units=[AccessUnit(0.0, [FieldReplace("NOPE", "x", 1)])])
    with pytest.raises(Mp4fbaError):
        encode_scene(doc)


# ------------------------------------------------------------------ .bifs file and CLI


def main(argv: list[str]) -> int:
    """`mp4fba ARGV` with only the scene command registered (as mp4fba.cli.main runs it), so
    the test does not depend on other subcommand modules."""
    import argparse

    parser = argparse.ArgumentParser(prog="mp4fba")
    scene_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Mp4fbaError:
        return 1


@given(
    st.lists(st.tuples(st.floats(0, 1e6), st.binary(max_size=20)), max_size=5),
    st.binary(max_size=10),
    st.sampled_from([1, 2]),
)
def test_bifs_file_round_trip(units: list[tuple[float, bytes]], config: bytes, oti: int) -> None:
    units.sort(key=lambda u: u[0])
    content = BifsFile(oti, config, units, [])
    data = build_bifs_file(content)
    assert parse_bifs_file(data) == content
    for cut in range(len(data)):
        with pytest.raises(Mp4fbaError):
            parse_bifs_file(data[:cut])
    with pytest.raises(Mp4fbaError, match="follow the last"):
        parse_bifs_file(data + b"\x00")


def test_scene_cli_encode_decode(tmp_path: Path) -> None:
    root = make_node(
        "Group",
        children=[
            make_node(
                "Body", def_name="B", bap=make_node("BAP", def_name="BP", l_elbow_flexion=500)
            )
        ],
    )
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(root)]),
            AccessUnit(0.5, [FieldReplace("BP", "r_elbow_flexion", 7)]),
        ]
    )
    source = tmp_path / "body.xmt"
    source.write_bytes(write_xmt(doc))
    out, cfg, split = tmp_path / "body.bifs", tmp_path / "body.cfg", tmp_path / "aus"
    assert (
        main(
            [
                "scene",
                "encode",
                str(source),
                "-o",
                str(out),
                "--config",
                str(cfg),
                "--split",
                str(split),
            ]
        )
        == 0
    )
    content = parse_bifs_file(out.read_bytes())
    assert content.object_type_indication == 2 and cfg.read_bytes() == content.config
    assert [p.name for p in sorted(split.iterdir())] == ["au_001.bin", "au_002.bin"]
    assert (split / "au_002.bin").read_bytes() == content.access_units[1][1]
    assert [t for t, _ in content.access_units] == [0.0, 0.5]
    back = tmp_path / "back.xmt"
    assert main(["scene", "decode", str(out), "--config", str(cfg), "-o", str(back)]) == 0
    assert canonical(read_xmt_file(str(back)), header=False) == canonical(doc, header=False)
    assert main(["scene", "encode", str(source), "-o", str(out), "--gpac-v1"]) == 0
    assert parse_bifs_file(out.read_bytes()).object_type_indication == 1
    (tmp_path / "bad.bifs").write_bytes(out.read_bytes()[:-3])
    assert main(["scene", "decode", str(tmp_path / "bad.bifs"), "-o", str(back)]) == 1


EXAMPLES = sorted((REPO / "examples").glob("*.xmt"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_examples_round_trip(path: Path) -> None:
    doc = read_xmt_file(str(path))
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    doc.access_units = doc.stream_units("bifs")
    has_qp = any(n.type.name == "QuantizationParameter" for n in doc.nodes())
    if not has_qp:
        assert canonical(back, header=False) == canonical(doc, header=False)
    assert (
        encode_scene(back, version=coded.object_type_indication).access_units == coded.access_units
    )
    assert coded.object_type_indication == (
        2 if any(n.type.version >= 2 for n in doc.nodes()) else 1
    )
    assert not math.isnan(len(coded.config))


ALL_CODABLE = sorted(
    name for name, t in NODE_TYPES.items() if name not in EXCLUDED and t.coding == "N"
)


@pytest.mark.parametrize("name", ALL_CODABLE)
@settings(max_examples=4, deadline=None)
@given(data=st.data())
def test_every_node_type_codes_with_all_its_fields(name: str, data: st.DataObject) -> None:
    """Each node of the tables, every codable DEF field set, replaces a DEF'd node."""
    node = make_node(name, def_name="X")
    for fdef in node.type.fields_in("def"):
        if not _codable(fdef):
            continue
        if fdef.is_node:
            members = _members(fdef.ndt or "")
            if not members:
                continue
            child = make_node(data.draw(st.sampled_from(members)))
            node.fields[fdef.name] = (
                child if fdef.type == "SFNode" else [child, make_node(child.type.name)]
            )
        elif fdef.is_mf:
            node.fields[fdef.name] = data.draw(
                st.lists(_sf_strategy(sf_type(fdef.type)), min_size=1, max_size=9)
            )
        else:
            node.fields[fdef.name] = data.draw(_sf_strategy(fdef.type))
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(make_node("Group", def_name="T"))]),
            AccessUnit(1.0, [NodeReplace("T", node)]),
        ]
    )
    coded = encode_scene(doc)
    assert coded.object_type_indication == (
        2 if any(n.type.version >= 2 for n in doc.nodes()) else 1
    )
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    assert canonical(back, header=False) == canonical(doc, header=False)
    assert encode_scene(back).access_units == coded.access_units


@pytest.mark.shared
def test_bifs_file_carries_od_units_and_muxer_entry_points(tmp_path: Path) -> None:
    from mp4fba.systems.scene import read_bifs_file, scene_streams

    folder = shared_path("spec", "bifs", "reference")
    source = folder / "r3_fit_tts_od" / "r3_fit_tts_od.xmt"
    out = tmp_path / "r3.bifs"
    assert main(["scene", "encode", str(source), "-o", str(out)]) == 0
    content = read_bifs_file(out)
    assert [t for t, _ in content.od_access_units] == [0.0]
    assert content.od_access_units[0][1][0] == 0x01  # ObjectDescriptorUpdate tag
    streams = scene_streams(folder / "r4_body_bap" / "r4_body_bap.xmt")
    assert streams.object_type_indication == 2
    dcd = streams.iod.find("DecoderConfigDescriptor") if streams.iod else None
    assert dcd is not None and dcd.attributes["objectTypeIndication"] == "2"
    assert dcd.find("BIFSv2Config") is not None and dcd.find("BIFSConfig") is None
    assert [len(data) for _, data in streams.access_units] == [341, 13, 74]


def test_indexed_node_values_uses_names_and_command_buffers() -> None:
    fap = make_node("FAP", def_name="JAW_FAP")
    conditional = make_node(
        "Conditional", def_name="COND", buffer=[FieldReplace("JAW_FAP", "open_jaw", 99)]
    )
    shape = make_node("Shape", def_name="SKIN")
    root = make_node(
        "Group", def_name="TOP", children=[make_node("Face", fap=fap), conditional, shape]
    )
    routes = [Route("COND", "isActive", "COND", "reverseActivate", def_name="LOOP")]
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(root, routes, use_names=True)]),
            AccessUnit(
                2.0,
                [
                    IndexedValueInsert("TOP", "children", "END", make_node("Shape")),
                    IndexedValueReplace("TOP", "children", 0, make_node("Group")),
                    NodeInsert("TOP", 1, make_node("Transform", def_name="LATE")),
                    FieldReplace("LATE", "children", [make_node("Shape")]),
                    IndexedValueDelete("TOP", "children", "BEGIN"),
                ],
            ),
        ]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False, names=True) == canonical(doc, header=False, names=True)
    assert back.access_units[0].commands[0].routes[0].def_name == "LOOP"
    buffer = back.access_units[0].commands[0].root.fields["children"][1].fields["buffer"]
    assert buffer == [FieldReplace("JAW_FAP", "open_jaw", 99)]


def test_route_inserts_after_a_scene_replace_join_its_routes() -> None:
    sensor = make_node("TimeSensor", def_name="T")
    valuator = make_node("Valuator", def_name="V")
    root = make_node("Group", children=[sensor, valuator])
    route = Route("T", "fraction_changed", "V", "inSFFloat")
    separate = SceneDocument(
        access_units=[
            AccessUnit(
                0.0, [SceneReplace(root), RouteInsert(route), FieldReplace("T", "loop", True)]
            )
        ]
    )
    joined = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(root, [route]), FieldReplace("T", "loop", True)])
        ]
    )
    assert encode_scene(separate).access_units == encode_scene(joined).access_units
    coded = encode_scene(separate)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(joined, header=False)


@pytest.mark.shared
@settings(max_examples=150, deadline=None)
@given(st.data())
def test_bit_flipped_reference_aus_decode_or_fail_cleanly(data: st.DataObject) -> None:
    config, units = data.draw(st.sampled_from(_reference_units()))
    index = data.draw(st.integers(0, len(units) - 1))
    damaged = bytearray(units[index][1])
    for bit in data.draw(st.lists(st.integers(0, 8 * len(damaged) - 1), min_size=1, max_size=4)):
        damaged[bit // 8] ^= 0x80 >> (bit % 8)
    try:
        decode_scene(config, units[:index] + [(units[index][0], bytes(damaged))])
    except Mp4fbaError as error:
        assert error.bit is not None and error.path is not None


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_scenes())
def test_model_strategy_scenes_round_trip(doc: SceneDocument) -> None:
    """The node model's own scene strategy (tests/bifs_strategies.py), DEF/USE and ROUTEs included."""
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    assert canonical(back, header=False) == canonical(doc, header=False)


def test_a_defd_node_is_coded_where_the_stream_first_meets_it() -> None:
    # Layer2D: children is DEF field 0, background DEF field 2; the document DEFs the
    # background and USEs it in children, so the stream (table order) meets the USE first:
    # GPAC codes the node there and a USE in background.
    background = make_node("Background2D", def_name="BG")
    layer = Node(
        NODE_TYPES["Layer2D"], {"background": background, "children": [Use("BG", node=background)]}
    )
    doc = SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(layer)])])
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(doc, header=False)
    root = back.access_units[0].commands[0].root
    assert list(root.fields) == ["children", "background"]
    assert isinstance(root.fields["children"][0], Node) and isinstance(
        root.fields["background"], Use
    )
    swapped = Node(
        NODE_TYPES["Layer2D"], {"children": [background], "background": Use("BG", node=background)}
    )
    again = encode_scene(SceneDocument(access_units=[AccessUnit(0.0, [SceneReplace(swapped)])]))
    assert again.access_units == coded.access_units


def test_attribute_references_of_storage() -> None:
    sensor = make_node("TimeSensor", def_name="CLOCK")
    storage = make_node("Storage", storageList=["CLOCK.cycleInterval", "CLOCK.loop"])
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(make_node("Group", children=[sensor, storage]))])
        ]
    )
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    stored = back.access_units[0].commands[0].root.fields["children"][1]
    assert stored.fields["storageList"] == ["N0.cycleInterval", "N0.loop"]
    storage.fields["storageList"] = ["NOWHERE.loop"]
    with pytest.raises(Mp4fbaError, match="does not name a DEF'd node"):
        encode_scene(doc)


def test_decoded_node_ids_are_kept_when_re_encoding() -> None:
    face = make_node("Face", def_name="HEAD", fap=make_node("FAP", def_name="JAW"))
    doc = SceneDocument(
        access_units=[
            AccessUnit(0.0, [SceneReplace(make_node("Group", children=[face]), use_names=True)]),
            AccessUnit(1.0, [FieldReplace("JAW", "open_jaw", 3)]),
        ]
    )
    assign_node_ids(doc)
    doc.node_ids = {"HEAD": 5, "JAW": 12}  # sparse IDs, as another encoder may choose
    face.node_id, face.fields["fap"].node_id = 5, 12
    coded = encode_scene(doc)
    assert decode_config(coded.config).nodeIDbits == 4
    back = decode_scene(coded.config, coded.access_units)
    assert back.node_ids == {"HEAD": 5, "JAW": 12}
    assert encode_scene(back).access_units == coded.access_units


def test_quantised_normals_and_rotations_decode_near_the_input() -> None:
    qp = make_node("QuantizationParameter", normalQuant=True, normalNbBits=12)
    normals = [(0.0, 0.0, 1.0), (0.6, 0.0, -0.8), (-0.48, 0.6, 0.64), (0.0, -1.0, 0.0)]
    rotation = (0.0, 0.6, 0.8, 1.2)
    shape = make_node(
        "Shape", geometry=make_node("IndexedFaceSet", normal=make_node("Normal", vector=normals))
    )
    transform = make_node("Transform", rotation=rotation, children=[shape])
    doc = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[qp, transform]))])]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    decoded = back.access_units[0].commands[0].root.fields["children"][1]
    got = decoded.fields["children"][0].fields["geometry"].fields["normal"].fields["vector"]
    for a, b in zip(got, normals, strict=True):
        assert all(abs(x - y) < 2e-3 for x, y in zip(a, b, strict=True))
    assert all(abs(x - y) < 2e-3 for x, y in zip(decoded.fields["rotation"], rotation, strict=True))


def test_efficient_float_coding_under_a_qp() -> None:
    qp = make_node("QuantizationParameter", useEfficientCoding=True)
    valuator = make_node("Valuator", Factor1=1.2345678, Offset1=-3.0)
    doc = SceneDocument(
        access_units=[AccessUnit(0.0, [SceneReplace(make_node("Group", children=[qp, valuator]))])]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    fields = back.access_units[0].commands[0].root.fields["children"][1].fields
    assert fields["Offset1"] == -3.0  # short mantissa: exact
    assert fields["Factor1"] != 1.2345678 and abs(fields["Factor1"] - 1.2345678) < 1e-4
    plain = SceneDocument(
        access_units=[
            AccessUnit(
                0.0,
                [
                    SceneReplace(
                        make_node("Group", children=[make_node("QuantizationParameter"), valuator])
                    )
                ],
            )
        ]
    )
    assert len(coded.access_units[0][1]) < len(encode_scene(plain).access_units[0][1])


def test_fdp_codes_face_scene_graph_before_face_def_tables() -> None:
    shape = make_node("Shape", def_name="SKIN")
    mesh = make_node("FaceDefMesh", faceSceneGraphNode=Use("SKIN", node=shape))
    fdp = Node(
        NODE_TYPES["FDP"],
        {
            "faceSceneGraph": [shape],
            "useOrthoTexture": True,
            "faceDefTables": [make_node("FaceDefTables", faceDefMesh=[mesh])],
        },
    )
    doc = SceneDocument(
        access_units=[
            AccessUnit(
                0.0, [SceneReplace(make_node("Group", children=[make_node("Face", fdp=fdp)]))]
            )
        ]
    )
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    # the decoder keeps fields in stream order: DEF 3, then 2, then 4 (GPAC's FDP swap)
    decoded_fdp = back.access_units[0].commands[0].root.fields["children"][0].fields["fdp"]
    assert list(decoded_fdp.fields) == ["faceSceneGraph", "faceDefTables", "useOrthoTexture"]
    assert canonical(back, header=False) == canonical(doc, header=False)
