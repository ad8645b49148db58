"""Scene forms GPAC writes and codes that the corpus showed: Conditional command buffers that
name nodes DEF'd after them, field syntax (unsigned SFImage pixels, MFAttrRef elements,
Replace of the Scene by NULL) and GPAC's own XMT-A dialect."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bifs.check import check
from bifs.codec import decode_scene, encode_scene, gpac_version
from bifs.codec.config import encode_config
from bifs.codec.nodes import NodeDecoder
from bifs.nodes import NODE_TYPES, Node, Use
from bifs.protos import ProtoDeclaration, ProtoField, script_type
from bifs.scene import (
    AccessUnit,
    FieldReplace,
    IndexedValueReplace,
    MultipleReplace,
    NodeInsert,
    Route,
    SceneDocument,
    assign_node_ids,
    canonical,
)
from bifs.xmt import read_xmt, write_xmt
from mp4fba.bits import BitReader
from mp4fba.errors import Mp4fbaError
from tests.bifs_strategies import FBA_NODES
from tests.bifs_strategies import scenes as model_scenes

HEAD = (
    b'<?xml version="1.0" encoding="UTF-8"?>\n'
    b'<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002">\n<Body>\n'
)
TAIL = b"\n</Body>\n</XMT-A>\n"

CONDITIONALS = (
    HEAD
    + b"""<Replace><Scene USENAMES="true">
 <OrderedGroup DEF="G"><children>
  <TimeSensor DEF="TS" loop="true"/>
  <TouchSensor DEF="TOUCH"/>
  <Conditional DEF="C"><buffer>
   <Delete atRoute="RTS"/>
   <Replace atNode="LATER" atField="loop" value="false"/>
   <Replace atNode="T3" atField="cycleInterval" value="2"/>
  </buffer></Conditional>
  <Conditional DEF="RC"><buffer>
   <Insert atNode="G" position="END"><TimeSensor DEF="T3"/></Insert>
   <Replace atNode="T3" atField="loop" value="true"/>
   <Insert><ROUTE DEF="RTS" fromNode="TS" fromField="isActive" toNode="LATER" toField="loop"/>
   </Insert>
  </buffer></Conditional>
  <TimeSensor DEF="LATER" loop="true"/>
 </children></OrderedGroup>
 <ROUTE DEF="RTS" fromNode="TS" fromField="isActive" toNode="LATER" toField="loop"/>
 <ROUTE fromNode="TOUCH" fromField="isActive" toNode="C" toField="activate"/>
 <ROUTE fromNode="TOUCH" fromField="isActive" toNode="RC" toField="reverseActivate"/>
</Scene></Replace>
<par begin="1"><Replace atNode="C" atField="buffer">
 <Replace atNode="LATER" atField="loop" value="true"/></Replace></par>
"""
    + TAIL
)


def test_conditionals_may_name_nodes_defd_later_or_in_another_buffer() -> None:
    assert check(CONDITIONALS, "c.xmt") == []
    doc = read_xmt(CONDITIONALS)
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False, names=True) == canonical(doc, header=False, names=True)
    again = read_xmt(write_xmt(back))
    assert canonical(again, header=False, names=True) == canonical(doc, header=False, names=True)
    assert encode_scene(again).access_units == coded.access_units


def test_a_buffer_naming_a_node_no_one_defines_is_still_refused() -> None:
    text = CONDITIONALS.replace(
        b'atNode="LATER" atField="loop" value="false"',
        b'atNode="NOBODY" atField="loop" value="false"',
    )
    problems = check(text, "c.xmt")
    assert problems and "NOBODY" in problems[0].message and problems[0].line == 10
    assert "in the document" in problems[0].message


def _round_trip(text: bytes) -> None:
    """`text` checks clean, codes, decodes to the same scene and reads back from XMT-A."""
    assert check(text, "s.xmt") == []
    doc = read_xmt(text)
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    assert canonical(back, header=False) == canonical(doc, header=False)
    again = read_xmt(write_xmt(back))
    assert canonical(again, header=False) == canonical(doc, header=False)


def test_sfimage_pixels_are_unsigned() -> None:
    text = (
        HEAD
        + b"""<Replace><Scene><Group><children><Shape><appearance><Appearance>
 <texture><PixelTexture image="2 1 4 0xFFFFFF00 0x80808080"/></texture>
 </Appearance></appearance></Shape></children></Group></Scene></Replace>"""
        + TAIL
    )
    _round_trip(text)
    pixels = (
        read_xmt(text)
        .access_units[0]
        .commands[0]
        .root.fields["children"][0]
        .fields["appearance"]
        .fields["texture"]
        .fields["image"]
        .pixels
    )
    assert pixels == (0xFFFFFF00, 0x80808080)
    too_big = text.replace(b"2 1 4", b"2 1 3")
    problems = check(too_big, "s.xmt")
    assert problems and "unsigned number below 2^24" in problems[0].message


def test_attribute_references_in_gpacs_element_form() -> None:
    text = (
        HEAD
        + b"""<Replace><Scene><OrderedGroup><children>
 <Transform2D DEF="TR"/><PlaneSensor2D DEF="PS"/>
 <Storage expireAfter="10" name="s"><storageList>
  <store node="TR" field="translation"/><store node="PS" field="offset"/>
 </storageList></Storage></children></OrderedGroup></Scene></Replace>"""
        + TAIL
    )
    _round_trip(text)
    storage = read_xmt(text).access_units[0].commands[0].root.fields["children"][2]
    assert storage.fields["storageList"] == ["TR.translation", "PS.offset"]
    assert b'<store node="TR" field="translation"/>' in write_xmt(read_xmt(text))
    wrong = text.replace(b'<store node="PS"', b'<keep node="PS"')
    assert any("<keep> is not allowed" in p.message for p in check(wrong, "s.xmt"))


def test_replace_of_the_scene_by_null() -> None:
    text = (
        HEAD
        + b"""<Replace><Scene><Group DEF="G"/></Scene></Replace>
<par begin="1"><Replace><Scene>NULL</Scene></Replace></par>"""
        + TAIL
    )
    _round_trip(text)
    doc = read_xmt(text)
    assert doc.access_units[1].commands[0].root is None
    assert b"<Scene>NULL</Scene>" in write_xmt(doc)
    coded = encode_scene(doc)
    # SceneReplace(11) reserved(6) | USENAMES(0) moreProtos(0), NULL: USE flag + all-ones ID
    # (nodeIDbits 1), hasROUTEs(0), moreCommands(0), padding
    assert coded.access_units[1][1] == bytes([0b11000000, 0b00110000])


# ---------------------------------------------------------------- GPAC's extended commands

EXTENDED = (
    HEAD
    + b"""<Replace><Scene>
 <ProtoDeclare name="BLINK" protoID="2">
  <field name="period" type="Time" vrml97Hint="exposedField" timeValue="2"/>
  <field name="on" type="Boolean" vrml97Hint="eventIn"/>
  <TimeSensor DEF="T"><IS><connect nodeField="cycleInterval" protoField="period"/>
   <connect nodeField="enabled" protoField="on"/></IS></TimeSensor>
 </ProtoDeclare>
 <Group DEF="G"><children>
  <Face DEF="F"><fap><FAP DEF="JAW" open_jaw="10"/></fap></Face>
  <Shape><geometry><IndexedFaceSet DEF="IFS" coordIndex="0 1 2 -1">
   <coord><Coordinate DEF="PTS" point="0 0 0 1 0 0 0 1 0"/></coord></IndexedFaceSet></geometry>
  </Shape>
  <ProtoInstance name="BLINK" DEF="B"><fieldValue name="period" timeValue="0.5"/></ProtoInstance>
  <TimeSensor DEF="CLOCK"/>
 </children></Group>
</Scene></Replace>
<par begin="1">
 <Replace extended="fields" atNode="JAW">
  <repField atField="open_jaw" value="30"/><repField atField="lower_t_midlip" value="-5"/>
  <repField atField="viseme"><Viseme viseme_select1="3" viseme_blend="20"/></repField>
 </Replace>
 <Replace extended="indices" atNode="PTS" atField="point">
  <repValue position="0" value="0 0 0.5"/><repValue position="2" value="0 2 0"/>
 </Replace>
 <Replace atNode="B" atField="period" value="4"/>
</par>
<par begin="2">
 <Replace extended="globalQuant"><QuantizationParameter position3DQuant="true"
  position3DMin="-2 -2 -2" position3DMax="2 2 2" position3DNbBits="10"/></Replace>
 <Delete extended="deleteOrder" atNode="CLOCK"/>
</par>
<par begin="3"><Replace atNode="PTS" atField="point" value="0 0 0 1 1 1 -1 0 0"/></par>
<par begin="4"><Insert extended="protos"><ProtoDeclare name="EMPTY" protoID="3">
  <Group/></ProtoDeclare></Insert></par>
<par begin="5"><Delete extended="protos" value="EMPTY"/></par>
<par begin="6"><Delete extended="allProtos"/></par>
"""
    + TAIL
)


def test_extended_commands_and_protos_round_trip() -> None:
    assert check(EXTENDED, "e.xmt") == []
    doc = read_xmt(EXTENDED)
    coded = encode_scene(doc)
    assert coded.object_type_indication == 2  # PROTOs need a BIFSv2Config
    back = decode_scene(coded.config, coded.access_units, object_type_indication=2)
    ours, theirs = canonical(back, header=False), canonical(doc, header=False)
    # only the points after the global quantiser (10 bits in [-2, 2]) move, by < 4/1023
    assert ours[1][:3] == theirs[1][:3] and ours[1][4:] == theirs[1][4:]
    points, written = back.access_units[3].commands[0].value, doc.access_units[3].commands[0].value
    assert points != written
    assert all(abs(a - b) < 4 / 1023 for p, q in zip(points, written) for a, b in zip(p, q))
    assert encode_scene(back).access_units == coded.access_units
    again = read_xmt(write_xmt(doc))
    assert canonical(again, names=True) == canonical(doc, names=True)
    # Insert(00) extended(01) type 4 = multiple field replace (8 bits) ...
    assert coded.access_units[1][1][0] == 0b00010000 and coded.access_units[1][1][1] >> 4 == 4


def test_gpac_writes_a_v2_config_only_for_protos() -> None:
    assert gpac_version(read_xmt(EXTENDED)) == 2
    assert gpac_version(read_xmt(CONDITIONALS)) == 1


def test_extended_command_mistakes_are_located() -> None:
    wrong = EXTENDED.replace(b'extended="deleteOrder"', b'extended="deleteEverything"')
    problems = check(wrong, "e.xmt")
    assert any(
        "deleteEverything" in p.message and "GPAC's extended commands" in p.message and p.line == 33
        for p in problems
    ), problems
    wrong = EXTENDED.replace(b'<repValue position="2"', b'<repValue position="END"')
    assert any("explicit positions" in p.message for p in check(wrong, "e.xmt"))
    wrong = EXTENDED.replace(b'protoField="on"', b'protoField="off"')
    assert any(
        "has no interface field 'off'" in p.message and p.line == 9 for p in check(wrong, "e.xmt")
    )
    wrong = EXTENDED.replace(
        b'nodeField="enabled" protoField="on"', b'nodeField="loop" protoField="period"'
    )
    assert any("the types differ" in p.message for p in check(wrong, "e.xmt"))


# ---------------------------------------------------------------- hypothesis: all of it at once

_FLOATS = st.floats(-1e4, 1e4, width=32, allow_nan=False).map(lambda x: float(x) + 0.0)
_INTERFACE_VALUES: dict[str, st.SearchStrategy[Any]] = {
    "SFBool": st.booleans(),
    "SFInt32": st.integers(-(2**31) + 1, 2**31 - 1),
    "SFFloat": _FLOATS,
    "SFTime": st.floats(0, 1e6, allow_nan=False),
    "SFVec3f": st.tuples(_FLOATS, _FLOATS, _FLOATS),
    "SFVec2f": st.tuples(_FLOATS, _FLOATS),
    "SFColor": st.tuples(*[st.floats(0, 1, width=32).map(float)] * 3),
    "SFString": st.text(st.characters(codec="utf-8", exclude_categories=("Cc", "Cs")), max_size=6),
    "MFInt32": st.lists(st.integers(-1000, 1000), max_size=3),
}
# body fields an interface field of each type can be IS'd to: (node, field)
_IS_TARGETS = {
    "SFBool": [("TimeSensor", "loop"), ("TimeSensor", "enabled")],
    "SFTime": [("TimeSensor", "cycleInterval"), ("TimeSensor", "startTime")],
    "SFVec3f": [("Transform", "translation"), ("Transform", "scale")],
}


_STATEMENTS = st.sampled_from(
    [
        "n = n + {k};",
        "if (n > {k}) n = 0; else n++;",
        "out = n / {k};",
        "var a, b;",
        "for (i = 0; i < {k}; i++) out += i;",
        "while (n < {k}) {{ n += 2; out = -n; }}",
        "switch (n) {{ case {k}: out = 1; break; case 0: out = 2.5e-3; default: out = 0; }}",
        "txt = 'a' + n + \"b\";",
        "out = n > {k} ? n : (n + 1) * 0.5;",
        "n = Math.max(n, {k});",
        "if (!value) return;",
        "list[n % 2] = new SFVec3f(1, 2, {k});",
    ]
)


@st.composite
def scripts(draw: Any) -> Node:
    """A Script with an interface (eventIn go, field n, eventOut out) and a few statements."""
    interface = [
        ProtoField("go", "eventIn", "SFTime"),
        ProtoField("n", "field", "SFInt32", draw(st.integers(-100, 100))),
        ProtoField("out", "eventOut", "SFFloat"),
    ]
    body = " ".join(
        draw(_STATEMENTS).format(k=draw(st.integers(0, 70000)))
        for _ in range(draw(st.integers(1, 4)))
    )
    functions = f"function go(value, time) {{ {body} }}"
    if draw(st.booleans()):
        functions = "function initialize() { n = 0; }\n" + functions
    return Node(
        script_type(NODE_TYPES["Script"], interface),
        {"url": [f"javascript: {functions}"]},
        def_name="SCR",
    )


@st.composite
def gpac_scenes(draw: Any) -> SceneDocument:
    """A face/body scene (bifs.testing) plus a PROTO whose body IS-links a Transform and a
    TimeSensor to its interface, two instances of it, a Conditional whose buffer names nodes
    DEF'd after it, a Script, and timed multiple/indexed replaces of FAP and instance
    fields."""
    doc = draw(model_scenes(only_nodes=FBA_NODES, max_depth=3, commands=True))
    scene = doc.access_units[0].commands[0]
    kinds = draw(st.lists(st.sampled_from(sorted(_INTERFACE_VALUES)), min_size=1, max_size=4))
    fields = []
    for index, kind in enumerate(kinds):
        event = draw(st.sampled_from(["field", "exposedField", "eventIn", "eventOut"]))
        value = None if event in ("eventIn", "eventOut") else draw(_INTERFACE_VALUES[kind])
        fields.append(ProtoField(f"f{index}", event, kind, value))
    sensor = Node(NODE_TYPES["TimeSensor"], def_name="INNER")
    body = Node(NODE_TYPES["Transform"], {"children": [sensor]})
    for item in fields:
        for node_name, field_name in _IS_TARGETS.get(item.type, []):
            target = body if node_name == "Transform" else sensor
            if field_name not in target.connects and draw(st.booleans()):
                target.connects[field_name] = item.name
    proto = ProtoDeclaration(
        "P", None, fields, [body], [Route("INNER", "isActive", "INNER", "enabled")]
    )
    scene.protos = [proto]
    later = Node(NODE_TYPES["TimeSensor"], def_name="LATER")
    instances = []
    for number in range(2):
        instance = Node(proto.node_type(), def_name=f"INST{number}")
        for item in fields:
            if item.value is not None and draw(st.booleans()):
                instance.fields[item.name] = draw(_INTERFACE_VALUES[item.type])
        instances.append(instance)
    condition = Node(
        NODE_TYPES["Conditional"],
        {
            "buffer": [
                FieldReplace("LATER", "loop", draw(st.booleans())),
                NodeInsert(
                    "LATER_GROUP", "END", Node(NODE_TYPES["TimeSensor"], def_name="INSERTED")
                ),
                FieldReplace("INSERTED", "cycleInterval", 2.0),
            ]
        },
        def_name="COND",
    )
    group = Node(NODE_TYPES["Group"], {"children": [later]}, def_name="LATER_GROUP")
    script = draw(scripts())
    scene.root.fields.setdefault("children", []).extend([condition, *instances, group, script])
    scene.routes.append(Route("LATER", "isActive", "COND", "activate"))
    scene.routes.append(Route("LATER", "cycleTime", "SCR", "go"))
    commands: list[Any] = []
    exposed = [f for f in fields if f.event == "exposedField"]
    if exposed:
        item = draw(st.sampled_from(exposed))
        commands.append(FieldReplace("INST0", item.name, draw(_INTERFACE_VALUES[item.type])))
    commands.append(MultipleReplace("LATER", {"loop": True, "cycleInterval": 3.0}))
    commands.append(IndexedValueReplace("LATER_GROUP", "children", 0, Use("LATER")))
    doc.access_units.append(AccessUnit(9.0, commands))
    doc.node_ids, doc.route_ids = {}, {}
    assign_node_ids(doc)
    return doc


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(gpac_scenes())
def test_protos_scripts_conditionals_and_face_body_commands_round_trip(doc: SceneDocument) -> None:
    coded = encode_scene(doc)
    back = decode_scene(
        coded.config, coded.access_units, object_type_indication=coded.object_type_indication
    )
    assert canonical(back, header=False) == canonical(doc, header=False)
    assert encode_scene(back).access_units == coded.access_units
    text = write_xmt(doc)
    assert check(text, "g.xmt") == []
    again = read_xmt(text)
    assert canonical(again, header=False, names=True) == canonical(doc, header=False, names=True)
    assert encode_scene(again).access_units == coded.access_units
    decoded_text = write_xmt(back)
    assert check(decoded_text, "d.xmt") == []
    assert encode_scene(read_xmt(decoded_text)).access_units == coded.access_units


# ---------------------------------------------------------------- what is still refused


def test_script_interfaces_and_javascript_round_trip_and_bad_scripts_are_located() -> None:
    text = (
        HEAD
        + b"""<Replace><Scene><Group><children>
 <Script DEF="S" url="javascript: function f(v) {}">
  <field name="f" type="Time" vrml97Hint="eventIn"/>
  <field name="n" type="Integer" vrml97Hint="field" intValue="3"/>
 </Script><TimeSensor DEF="T"/></children></Group>
 <ROUTE fromNode="T" fromField="cycleTime" toNode="S" toField="f"/></Scene></Replace>"""
        + TAIL
    )
    assert check(text, "s.xmt") == []
    doc = read_xmt(text)
    script = doc.access_units[0].commands[0].root.fields["children"][0]
    assert [f.name for f in script.type.fields] == ["url", "directOutput", "mustEvaluate", "f", "n"]
    assert script.type.field("f").index["in"] == 1  # after url, as GPAC indexes them
    assert canonical(read_xmt(write_xmt(doc)), names=True) == canonical(doc, names=True)
    wrong = text.replace(b'toField="f"', b'toField="g"')
    assert any("has no field 'g'" in p.message for p in check(wrong, "s.xmt"))
    coded = encode_scene(doc)
    back = decode_scene(coded.config, coded.access_units)
    assert canonical(back, header=False) == canonical(doc, header=False)
    decoded = back.access_units[0].commands[0].root.fields["children"][0]
    assert decoded.fields["url"] == ["javascript: function f(v) {  }"]
    assert [f.name for f in decoded.type.fields][3:] == ["f", "n"]
    assert encode_scene(read_xmt(write_xmt(back))).access_units == coded.access_units
    broken = text.replace(b"function f(v) {}", b"function f(v) { a === b; }")
    with pytest.raises(Mp4fbaError, match="BIFS scripts cannot code") as caught:
        encode_scene(read_xmt(broken))
    assert caught.value.line == 5


def test_3d_mesh_coding_and_predictive_mf_fields_are_refused_where_they_start() -> None:
    text = (
        HEAD
        + b"""<Replace><Scene><Group><children><Shape><geometry>
 <IndexedFaceSet coordIndex="0 1 2 -1"><coord><Coordinate point="0 0 0 1 0 0 0 1 0"/>
 </coord></IndexedFaceSet></geometry></Shape></children></Group></Scene></Replace>"""
        + TAIL
    )
    coded = encode_scene(read_xmt(text))
    mesh = dataclasses.replace(coded.bifs_config, version=2, use3DMeshCoding=True)
    with pytest.raises(Mp4fbaError, match="3D mesh coded IndexedFaceSet") as caught:
        decode_scene(encode_config(mesh), coded.access_units, object_type_indication=2)
    assert caught.value.bit is not None and "access unit 1" in str(caught.value.path)
    predictive = dataclasses.replace(coded.bifs_config, version=2, usePredictiveMFField=True)
    decoder = NodeDecoder(predictive)
    with pytest.raises(Mp4fbaError, match="predictive MF field coding is not supported") as bad:
        decoder.read_field(BitReader(bytes([0x80])), NODE_TYPES["Coordinate"].field("point"))
    assert bad.value.bit is not None


SCRIPTED = (
    HEAD
    + b"""<Replace><Scene><Group><children>
 <Script url="javascript: function go(v, t) { if (n > 2) n = 0; else n++; out = n / 2.5; }">
  <field name="go" type="Time" vrml97Hint="eventIn"/>
  <field name="n" type="Integer" vrml97Hint="field" intValue="3"/>
  <field name="out" type="Float" vrml97Hint="eventOut"/>
 </Script></children></Group></Scene></Replace>"""
    + TAIL
)


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.binary(min_size=1, max_size=64), st.sampled_from([0, 1, 2, 3]))
def test_any_bytes_after_a_proto_or_script_start_decode_or_fail_cleanly(
    tail: bytes, start: int
) -> None:
    """Random bits where a PROTO list, an extended command, a Script or an IS'd body starts:
    an Mp4fbaError with a place, never another exception."""
    coded = encode_scene(read_xmt(EXTENDED))
    scripted = encode_scene(read_xmt(SCRIPTED), version=2)
    heads = [
        (coded.config, coded.access_units[0][1][:2]),  # SceneReplace, then the PROTO list
        (coded.config, bytes([0b00010000])),  # Insert + extended, then type and body
        (scripted.config, scripted.access_units[0][1][:12]),  # inside a Script
        (coded.config, coded.access_units[0][1][:40]),  # inside the scene, after the PROTO
    ]
    config, head = heads[start]
    try:
        decode_scene(config, [(0.0, head + tail)], object_type_indication=2)
    except Mp4fbaError as error:
        assert error.path is not None and error.path.startswith("BIFS access unit 1")


NESTED = (
    HEAD
    + b"""<Replace><Scene>
 <ProtoDeclare name="OUTER">
  <field name="size" type="Float" vrml97Hint="exposedField" floatValue="2"/>
  <field name="kids" type="Nodes" vrml97Hint="exposedField"/>
  <ProtoDeclare name="INNER">
   <field name="r" type="Float" vrml97Hint="field" floatValue="1"/>
   <Shape><geometry><Sphere><IS><connect nodeField="radius" protoField="r"/></IS></Sphere>
   </geometry></Shape>
  </ProtoDeclare>
  <Transform DEF="T"><children><ProtoInstance name="INNER"><fieldValue name="r" floatValue="3"/>
   </ProtoInstance></children><IS><connect nodeField="addChildren" protoField="kids"/></IS>
  </Transform>
 </ProtoDeclare>
 <Group><children><ProtoInstance name="OUTER" DEF="O"><fieldValue name="size" floatValue="5"/>
  <fieldValue name="kids"><node><Shape/><Shape/></node></fieldValue></ProtoInstance>
 </children></Group>
</Scene></Replace>
<par begin="1"><Replace atNode="O" atField="size" value="7"/></par>"""
    + TAIL
)


def test_nested_protos_and_node_valued_interfaces_round_trip() -> None:
    _round_trip(NESTED)
    coded = encode_scene(read_xmt(NESTED))
    back = decode_scene(coded.config, coded.access_units, object_type_indication=2)
    assert [p.proto_id for p in back.protos()] == [1, 2]
    assert encode_scene(read_xmt(write_xmt(back))).access_units == coded.access_units
    both = NESTED.replace(b'nodeField="addChildren"', b'nodeField="children"')
    problems = check(both, "n.xmt")
    assert len(problems) == 1 and "BIFS codes only the IS link" in problems[0].message
