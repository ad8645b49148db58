"""XMT-A reader and writer: every node type, the scene nodes one by one, reference scenes,
and XMT -> write -> XMT round trips (examples and hypothesis scenes)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bifs import fields as F
from bifs.check import check
from bifs.nodes import NODE_TYPES, Node, Use, node_type
from bifs.scene import (
    AccessUnit,
    FieldReplace,
    IndexedValueDelete,
    IndexedValueInsert,
    IndexedValueReplace,
    NodeDelete,
    NodeInsert,
    NodeReplace,
    ObjectDescriptorUpdate,
    RouteDelete,
    RouteInsert,
    RouteReplace,
    SceneDocument,
    SceneReplace,
    canonical,
)
from bifs.xmt import read_xmt, write_xmt
from tests.bifs_strategies import FBA_NODES, example_value, scenes, value_fields
from tests.conftest import REPO, shared_path

HEAD = (
    b'<?xml version="1.0" encoding="UTF-8"?>\n'
    b'<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002">\n<Body>\n'
)
TAIL = b"\n</Body>\n</XMT-A>\n"


def scene_xml(inner: str, commands: str = "") -> bytes:
    """A document whose scene is `inner` inside Group.children, then `commands`."""
    return (
        HEAD
        + (
            f'<par begin="0"><Replace><Scene><Group DEF="TOP"><children>{inner}'
            f"</children></Group></Scene></Replace></par>{commands}"
        ).encode()
        + TAIL
    )


def top_children(doc: SceneDocument) -> list[Node | Use]:
    scene = doc.stream_units("bifs")[0].commands[0]
    assert isinstance(scene, SceneReplace) and scene.root is not None
    return list(scene.root.fields["children"])


def assert_round_trip(doc: SceneDocument) -> None:
    again = read_xmt(write_xmt(doc), "written.xmt")
    assert canonical(again, names=True) == canonical(doc, names=True)


# ---------------------------------------------------------------- field syntax


@pytest.mark.parametrize(
    "field_type, text, value",
    [
        ("SFBool", "true", True),
        ("SFBool", "FALSE", False),
        ("SFInt32", "-12", -12),
        ("SFInt32", "0x1F", 31),
        ("SFFloat", "1.5e2", 150.0),
        ("SFTime", "0.25", 0.25),
        ("SFVec2f", "1 2", (1.0, 2.0)),
        ("SFVec3f", " 1, 2 3 ", (1.0, 2.0, 3.0)),
        ("SFRotation", "0 1 0 1.57", (0.0, 1.0, 0.0, 1.57)),
        ("SFColor", "1 0 .5", (1.0, 0.0, 0.5)),
        ("MFVec3f", "1 2 3, 4 5 6", [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)]),
        ("MFVec3f", "1 2 3 4 5 6", [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)]),
        ("MFInt32", "", []),
        ("MFString", '"a b" "c\\"d"', ["a b", 'c"d']),
        ("MFString", "'x', 'y'", ["x", "y"]),
        ("MFString", "plain", ["plain"]),
        ("MFURL", '"od://20" "http://a/b"', [20, "http://a/b"]),
        ("SFURL", "od:7", 7),
        ("SFString", "  keep  ", "  keep  "),
        ("SFImage", "2 1 1 0 255", F.SFImageValue(2, 1, 1, (0, 255))),
        ("SFFloat", "-0", -0.0),
    ],
)
def test_field_values_parse_by_type(field_type: str, text: str, value: object) -> None:
    assert F.parse_value(field_type, text) == value
    assert F.parse_value(field_type, F.format_value(field_type, value)) == value


def test_negative_zero_keeps_its_sign_through_the_writer() -> None:
    from bifs.xmt import format_field

    for text in (F.format_value("SFFloat", -0.0), format_field("SFVec2f", (-0.0, 0.0))):
        assert text.startswith("-0")
        assert str(F.parse_value("SFFloat", text.split()[0])) == "-0.0"


@pytest.mark.parametrize(
    "field_type, text, reason",
    [
        ("SFInt32", "1.5", "integer"),
        ("SFInt32", "4294967296", "32-bit"),
        ("SFFloat", "nan", "decimal"),
        ("SFFloat", "1_0", "decimal"),
        ("SFFloat", "1e39", "32-bit"),
        ("SFVec3f", "1 2", "expected 3"),
        ("MFVec2f", "1 2 3", "whole 2-component"),
        ("SFBool", "yes", "true or false"),
        ("MFString", '"open', "not closed"),
        ("SFImage", "2 2 1 0", "needs 4 pixels"),
        ("MFInt32", "1 \u0661", "integer"),
        ("MFFloat", "1 2_0", "decimal"),
        ("MFFloat", "0 inf", "decimal"),
        ("MFVec3f", "0 0 1e39", "32-bit"),
        ("MFInt32", "1 2147483648", "32-bit"),
    ],
)
def test_bad_field_values_are_refused(field_type: str, text: str, reason: str) -> None:
    with pytest.raises(F.Mp4fbaError, match=reason):
        F.parse_value(field_type, text)


# ---------------------------------------------------------------- every node type


def first_member(ndt_name: str) -> str:
    """The first node (by version, then name) that may fill a field of NDT `ndt_name`."""
    members = [t for t in NODE_TYPES.values() if t.in_ndt(ndt_name) and t.name != "Script"]
    return min(members, key=lambda t: (t.version, t.name)).name


@pytest.mark.parametrize("type_name", sorted(NODE_TYPES))
def test_every_node_type_parses_with_all_its_fields(type_name: str) -> None:
    ntype = node_type(type_name)
    expected: dict[str, object] = {f.name: example_value(f) for f in value_fields(ntype)}
    for f in ntype.fields:
        if f.is_node and not f.is_event:
            child = Node(node_type(first_member(f.ndt or "")))
            expected[f.name] = child if f.type == "SFNode" else [child, Node(child.type)]
    node = Node(ntype, dict(expected), def_name="X")
    doc = SceneDocument(
        None,
        [
            AccessUnit(0.0, [SceneReplace(Node(node_type("Group"), def_name="G"), [])]),
            AccessUnit(1.0, [NodeReplace("G", node)]),
        ],
    )
    written = write_xmt(doc)
    again = read_xmt(written, f"{type_name}.xmt")
    parsed = again.access_units[1].commands[0].node
    assert isinstance(parsed, Node) and parsed.type is ntype and parsed.def_name == "X"
    assert list(parsed.fields) == list(expected)
    assert canonical(again) == canonical(doc)
    # our schema and every semantic rule accept it too
    assert check(written, f"{type_name}.xmt") == []


# ---------------------------------------------------------------- scene nodes one by one


def test_group_transform_shape_appearance_material() -> None:
    doc = read_xmt(
        scene_xml(
            '<Transform DEF="T" translation="0 1.5 0" rotation="0 1 0 0.5" scale="2 2 2">'
            "<children><Shape><appearance><Appearance><material>"
            '<Material diffuseColor="0.9 0.7 0.6" shininess="0.5" transparency="0.25"/>'
            "</material></Appearance></appearance></Shape></children></Transform>"
        )
    )
    (transform,) = top_children(doc)
    assert isinstance(transform, Node) and transform.name == "Transform"
    assert transform.fields["rotation"] == (0.0, 1.0, 0.0, 0.5)
    assert transform.get("center") == (0.0, 0.0, 0.0)
    shape = transform.fields["children"][0]
    material = shape.fields["appearance"].fields["material"]
    assert material.fields == {
        "diffuseColor": (0.9, 0.7, 0.6),
        "shininess": 0.5,
        "transparency": 0.25,
    }
    assert doc.node_ids == {"TOP": 1, "T": 2}
    assert_round_trip(doc)


def test_indexed_face_set_with_coordinate_texture_coordinate_normal_image_texture() -> None:
    doc = read_xmt(
        scene_xml(
            '<Shape><appearance><Appearance><texture><ImageTexture url="&quot;skin.png&quot;" '
            'repeatS="false"/></texture></Appearance></appearance>'
            '<geometry><IndexedFaceSet coordIndex="0 1 2 -1" texCoordIndex="0 1 2 -1" '
            'solid="false" creaseAngle="0.5">'
            '<coord><Coordinate DEF="C" point="0 0 0, 1 0 0, 0 1 0"/></coord>'
            '<texCoord><TextureCoordinate point="0 0 1 0 0 1"/></texCoord>'
            '<normal><Normal vector="0 0 1"/></normal>'
            "</IndexedFaceSet></geometry></Shape>"
        )
    )
    (shape,) = top_children(doc)
    assert isinstance(shape, Node)
    texture = shape.fields["appearance"].fields["texture"]
    assert texture.name == "ImageTexture" and texture.fields == {
        "url": ["skin.png"],
        "repeatS": False,
    }
    ifs = shape.fields["geometry"]
    assert ifs.fields["coordIndex"] == [0, 1, 2, -1] and ifs.fields["solid"] is False
    assert ifs.fields["coord"].fields["point"] == [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    assert ifs.fields["texCoord"].fields["point"] == [(0, 0), (1, 0), (0, 1)]
    assert ifs.fields["normal"].fields["vector"] == [(0, 0, 1)]
    assert_round_trip(doc)


def test_audio_source_world_info_viewpoint_quantization_parameter() -> None:
    doc = read_xmt(
        scene_xml(
            '<WorldInfo title="face" info="&quot;a&quot; &quot;b&quot;"/>'
            '<Viewpoint position="0 0 10" orientation="0 0 1 0" fieldOfView="0.8" '
            'description="front"/>'
            '<QuantizationParameter isLocal="false" position3DQuant="true" '
            'position3DMin="-1 -1 -1" position3DMax="1 1 1" position3DNbBits="10"/>'
            '<Sound2D><source><AudioSource url="&quot;od://5&quot;" pitch="1.25" '
            'numChan="1"/></source></Sound2D>'
        )
    )
    world, viewpoint, quant, sound = top_children(doc)
    assert isinstance(world, Node) and world.fields == {"title": "face", "info": ["a", "b"]}
    assert isinstance(viewpoint, Node) and viewpoint.fields["position"] == (0.0, 0.0, 10.0)
    assert isinstance(quant, Node) and quant.fields["position3DNbBits"] == 10
    assert isinstance(sound, Node)
    source = sound.fields["source"]
    assert source.name == "AudioSource" and source.fields["url"] == [5]
    assert source.fields["numChan"] == 1
    assert_round_trip(doc)


def test_face_fap_viseme_expression_fdp_fit() -> None:
    doc = read_xmt(
        scene_xml(
            '<Face DEF="F"><fap><FAP DEF="P" open_jaw="50" stretch_l_corner="3" '
            'stretch_l_cornerlip="4"><viseme><Viseme viseme_select1="3" viseme_blend="40"/></viseme>'
            '<expression><Expression expression_select1="2" expression_intensity1="50"/>'
            "</expression></FAP></fap>"
            '<fdp><FDP useOrthoTexture="true"><featurePointsCoord><Coordinate point="0 0 0"/>'
            '</featurePointsCoord><faceSceneGraph><Transform DEF="J"/></faceSceneGraph>'
            '<faceDefTables><FaceDefTables fapID="3" highLevelSelect="1"><faceDefTransform>'
            '<FaceDefTransform fieldId="2" rotationDef="1 0 0 0.35"><faceSceneGraphNode>'
            '<Transform USE="J"/></faceSceneGraphNode></FaceDefTransform></faceDefTransform>'
            "</FaceDefTables></faceDefTables></FDP></fdp>"
            '<fit><FIT FAPs="3 -1 5" numeratorCoefs="0.5 -0.25"/></fit></Face>',
            '<par begin="0.5"><Replace atNode="P" atField="open_jaw" value="60"/></par>',
        )
    )
    (face,) = top_children(doc)
    assert isinstance(face, Node)
    fap = face.fields["fap"]
    # stretch_l_corner is FAP 6 and stretch_l_cornerlip FAP 53 in the node
    assert node_type("FAP").field("stretch_l_corner").index["def"] == 5
    assert node_type("FAP").field("stretch_l_cornerlip").index["def"] == 52
    assert fap.fields["stretch_l_cornerlip"] == 4
    assert fap.fields["viseme"].fields == {"viseme_select1": 3, "viseme_blend": 40}
    fdp = face.fields["fdp"]
    transform_use = (
        fdp.fields["faceDefTables"][0].fields["faceDefTransform"][0].fields["faceSceneGraphNode"]
    )
    assert isinstance(transform_use, Use) and transform_use.node is fdp.fields["faceSceneGraph"][0]
    assert face.fields["fit"].fields["FAPs"] == [3, -1, 5]
    replace = doc.stream_units("bifs")[1].commands[0]
    assert doc.stream_units("bifs")[1].time == 0.5
    assert replace == FieldReplace("P", "open_jaw", 60)
    assert_round_trip(doc)


def test_body_bdp_bap_body_def_table_and_connection_hint() -> None:
    doc = read_xmt(
        scene_xml(
            '<Body><bdp><BDP><bodyDefTables><BodyDefTable DEF="BT" bodySceneGraphNodeName="l_forearm" '
            'bapIDs="38 40" vertexIds="0 1" bapCombinations="0 100 100 0" '
            'displacements="0 0.1 0 0 0.2 0"/></bodyDefTables></BDP></bdp>'
            '<bap><BAP DEF="B" l_elbow_flexion="5000" extensionBap296="7"/></bap></Body>',
            '<par begin="1"><Replace atNode="BT"><BodySegmentConnectionHint '
            'firstSegmentNodeName="a" secondSegmentNodeName="b" firstVertexIdList="1 2"/>'
            "</Replace></par>",
        )
    )
    (body,) = top_children(doc)
    assert isinstance(body, Node) and body.type.version == 2
    table = body.fields["bdp"].fields["bodyDefTables"][0]
    assert table.fields["bapIDs"] == [38, 40]
    assert table.fields["displacements"] == [(0.0, 0.1, 0.0), (0.0, 0.2, 0.0)]
    assert body.fields["bap"].fields["extensionBap296"] == 7
    replace = doc.access_units[1].commands[0]
    assert isinstance(replace, NodeReplace) and replace.node is not None
    assert isinstance(replace.node, Node) and replace.node.name == "BodySegmentConnectionHint"
    assert_round_trip(doc)


def test_timed_commands_of_every_kind() -> None:
    doc = read_xmt(
        scene_xml(
            '<Transform DEF="T"/><TimeSensor DEF="CLK"/>'
            '<Shape><geometry><IndexedFaceSet><coord><Coordinate DEF="C" point="0 0 0 1 1 1"/>'
            "</coord></IndexedFaceSet></geometry></Shape>",
            '<par begin="1"><Insert atNode="T" position="BEGIN"><Shape DEF="S"/></Insert>'
            '<Insert atNode="C" atField="point" position="1" value="2 2 2"/>'
            '<Replace atNode="C" atField="point" position="0" value="3 3 3"/>'
            '<Delete atNode="C" atField="point" position="END"/>'
            '<Insert><ROUTE DEF="R" fromNode="CLK" fromField="fraction_changed" toNode="CLK" '
            'toField="set_fraction"/></Insert></par>'
            '<par begin="2.5"><Replace atRoute="R"><ROUTE fromNode="CLK" fromField="isActive" '
            'toNode="CLK" toField="enabled"/></Replace><Delete atRoute="R"/>'
            '<Replace atNode="T" atField="children"><Shape USE="S"/><Group/></Replace>'
            '<Delete atNode="S"/><Replace atNode="T">NULL</Replace></par>',
        )
    )
    first, second = doc.access_units[1].commands, doc.access_units[2].commands
    assert [type(c) for c in first] == [
        NodeInsert,
        IndexedValueInsert,
        IndexedValueReplace,
        IndexedValueDelete,
        RouteInsert,
    ]
    assert first[0].position == "BEGIN" and first[1].value == (2.0, 2.0, 2.0)
    assert first[3].position == "END"
    assert [type(c) for c in second] == [
        RouteReplace,
        RouteDelete,
        FieldReplace,
        NodeDelete,
        NodeReplace,
    ]
    assert isinstance(second[2].value[0], Use) and second[4].node is None
    assert doc.route_ids == {"R": 1}
    assert_round_trip(doc)


def test_descriptors_and_od_updates_are_kept_losslessly() -> None:
    path = shared_path("spec", "bifs", "reference", "r3_fit_tts_od", "r3_fit_tts_od.xmt")
    doc = read_xmt(path.read_bytes(), path.name)
    assert doc.iod is not None and doc.iod.attributes["binaryID"] == "1"
    assert doc.bifs_config() is not None
    (od_update,) = doc.stream_units("od")[0].commands
    assert isinstance(od_update, ObjectDescriptorUpdate)
    assert od_update.descriptors[0].attributes["objectDescriptorID"] == "od20"
    es = od_update.descriptors[0].find("DecoderConfigDescriptor")
    assert es is not None and es.attributes == {"objectTypeIndication": "64", "streamType": "5"}
    face = top_children(doc)[0]
    assert isinstance(face, Node)
    assert face.fields["ttsSource"].fields["url"] == [20]  # od://od20 -> OD 20
    assert_round_trip(doc)


# ---------------------------------------------------------------- reference and example scenes

REFERENCE_SCENES = [
    "r1_face_fap_routes",
    "r2_fdp_deftables",
    "r3_fit_tts_od",
    "r4_body_bap",
    "r5_quant_usenames_v2",
]


@pytest.mark.parametrize("scene", REFERENCE_SCENES)
def test_reference_scenes_parse_and_match_their_gpac_dumps(scene: str) -> None:
    folder = shared_path("spec", "bifs", "reference", scene)
    ours = read_xmt((folder / f"{scene}.xmt").read_bytes(), scene)
    dump = read_xmt((folder / f"{scene}.mp4box_dump.xmt").read_bytes(), scene)
    assert_round_trip(ours)
    assert_round_trip(dump)
    if scene in ("r1_face_fap_routes", "r2_fdp_deftables", "r4_body_bap"):
        # GPAC renames DEFs, drops defaults and moves the FDP DEF: still the same scene
        assert canonical(ours, header=False) == canonical(dump, header=False)


def test_gpac_numbering_of_def_names() -> None:
    folder = shared_path("spec", "bifs", "reference", "r2_fdp_deftables")
    dump = read_xmt((folder / "r2_fdp_deftables.mp4box_dump.xmt").read_bytes())
    assert all(dump.node_ids[name] == int(name[1:]) + 1 for name in dump.node_ids)
    ours = read_xmt((folder / "r2_fdp_deftables.xmt").read_bytes())
    assert list(ours.node_ids.values()) == list(range(1, len(ours.node_ids) + 1))


EXAMPLES = sorted((REPO / "examples").glob("*.xmt"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_examples_round_trip(path: Path) -> None:
    assert_round_trip(read_xmt(path.read_bytes(), path.name))


def test_examples_exist() -> None:
    names = {p.name for p in EXAMPLES}
    assert {"face_fdp.xmt", "body_bdp.xmt", "face_body_tts.xmt"} <= names


# ---------------------------------------------------------------- generated scenes


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(any_def_order=True))
def test_generated_scenes_round_trip_through_xmt(doc: SceneDocument) -> None:
    written = write_xmt(doc)
    again = read_xmt(written, "generated.xmt")
    assert canonical(again, names=True) == canonical(doc, names=True)
    assert canonical(again) == canonical(doc)
    assert write_xmt(again) == written


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(only_nodes=FBA_NODES))
def test_generated_face_and_body_scenes_round_trip_through_xmt(doc: SceneDocument) -> None:
    again = read_xmt(write_xmt(doc), "generated.xmt")
    assert canonical(again, names=True) == canonical(doc, names=True)


def test_demo_step_checks_and_writes_every_example(tmp_path: Path) -> None:
    from bifs.demo import demo_step

    lines = demo_step(REPO / "examples", tmp_path)
    assert len(lines) == len(EXAMPLES)
    assert all("checks OK" in line and "reads back the same" in line for line in lines)
    for path in EXAMPLES:
        written = tmp_path / "scene" / f"{path.stem}.normalised.xmt"
        assert canonical(read_xmt(written.read_bytes())) == canonical(read_xmt(path.read_bytes()))


def test_conditional_command_buffer_holds_commands() -> None:
    doc = read_xmt(
        scene_xml(
            '<Transform DEF="T"/><TouchSensor DEF="TS"/>'
            '<Conditional DEF="C"><buffer><Replace atNode="T" atField="scale" value="2 2 2"/>'
            '<Insert atNode="T"><Shape/></Insert></buffer></Conditional>'
        )
    )
    conditional = top_children(doc)[2]
    assert isinstance(conditional, Node)
    first, second = conditional.fields["buffer"]
    assert first == FieldReplace("T", "scale", (2.0, 2.0, 2.0))
    assert isinstance(second, NodeInsert) and second.position == "END"
    assert_round_trip(doc)
    assert check(write_xmt(doc), "conditional.xmt") == []


@settings(max_examples=300, deadline=None)
@given(
    st.text(alphabet="0123456789+-.eE, _xinf\u0661", max_size=20),
    st.sampled_from(["MFFloat", "MFTime", "MFInt32", "MFVec2f"]),
)
def test_fast_number_lists_accept_exactly_the_strict_syntax(text: str, field_type: str) -> None:
    words = text.replace(",", " ").split()
    strict = F._parse_int if field_type == "MFInt32" else F._parse_float

    def outcome(parse: object) -> object:
        try:
            return parse()  # type: ignore[operator]
        except F.Mp4fbaError:
            return "error"

    slow = outcome(lambda: [strict(field_type, w) for w in words])
    if slow != "error" and field_type == "MFVec2f":
        slow = (
            "error" if len(words) % 2 else [tuple(slow[i : i + 2]) for i in range(0, len(slow), 2)]
        )
    assert outcome(lambda: F.parse_value(field_type, text)) == slow
