"""`mp4fba check SCENE.xmt`: schema and semantic rules, every problem with its line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from lxml import etree

from bifs.check import check, schema_problems
from bifs.scene import SceneDocument
from bifs.schema_gen import schema_bytes
from bifs.xmt import write_xmt
from tests.bifs_strategies import FBA_NODES, scenes
from tests.conftest import REPO, shared_path

HEAD = (
    '<?xml version="1.0"?>\n<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002">\n<Body>\n'
    "<Replace><Scene><Group><children>\n"
)


def doc(inner: str, routes: str = "", commands: str = "") -> bytes:
    """`inner` starts on line 5; routes and commands follow on their own lines."""
    return (
        HEAD
        + inner
        + "\n</children></Group>\n"
        + routes
        + "\n</Scene></Replace>\n"
        + commands
        + "\n</Body>\n</XMT-A>\n"
    ).encode()


def messages(data: bytes) -> list[tuple[int | None, str]]:
    return [(p.line, p.message) for p in check(data, "scene.xmt")]


def test_schema_file_is_in_sync_with_the_node_tables() -> None:
    committed = (REPO / "schemas" / "xmt-a-mp4fba.xsd").read_bytes()
    assert committed == schema_bytes(), "run: python -m bifs.schema_gen > schemas/xmt-a-mp4fba.xsd"


def test_schema_accepts_examples_and_reference_scenes() -> None:
    paths = sorted((REPO / "examples").glob("*.xmt"))
    reference = shared_path("spec", "bifs", "reference")
    paths += sorted(reference.glob("*/*.xmt"))
    for path in paths:
        assert schema_problems(etree.fromstring(path.read_bytes()), path.name) == [], path


def test_schema_alone_rejects_unknown_attributes_and_misplaced_nodes() -> None:
    root = etree.fromstring(doc('<Transform translatoin="1 2 3"/>\n<Coordinate/>'))
    problems = schema_problems(root, "s.xmt")
    assert [p.line for p in problems] == [5, 6]
    assert "translatoin" in problems[0].message and "Coordinate" in problems[1].message
    assert all(p.rule and "schema" in p.rule for p in problems)


@pytest.mark.parametrize(
    "inner, words",
    [
        ('<Transform translation="1 2 x"/>', "translation"),
        ("<Shape><geometry><Box/><Sphere/></geometry></Shape>", "Sphere"),
        ('<TimeSensor loop="maybe"/>', "loop"),
        ("<Shape><appearance><Material/></appearance></Shape>", "Material"),
    ],
)
def test_schema_alone_rejects_bad_values_and_slots(inner: str, words: str) -> None:
    (problem,) = schema_problems(etree.fromstring(doc(inner)), "s.xmt")
    assert problem.line == 5 and words in problem.message


@pytest.mark.parametrize("path", sorted((REPO / "examples").glob("*.xmt")), ids=lambda p: p.name)
def test_examples_have_no_problems(path: Path) -> None:
    assert check(path.read_bytes(), path.name) == []


@pytest.mark.parametrize(
    "scene", ["r1_face_fap_routes", "r2_fdp_deftables", "r3_fit_tts_od", "r4_body_bap"]
)
def test_reference_scenes_have_no_problems(scene: str) -> None:
    path = shared_path("spec", "bifs", "reference", scene, f"{scene}.xmt")
    assert check(path.read_bytes(), path.name) == []


def test_reference_r5_uses_a_viseme_number_14496_2_does_not_define() -> None:
    path = shared_path(
        "spec", "bifs", "reference", "r5_quant_usenames_v2", "r5_quant_usenames_v2.xmt"
    )
    assert messages(path.read_bytes()) == [
        (43, "Viseme.viseme_select1 = 21 is not a viseme number of ISO/IEC 14496-2 (0..14)")
    ]


def test_node_data_type_rules() -> None:
    found = messages(
        doc(
            "<Coordinate/>\n"
            '<Shape DEF="S"><geometry><IndexedFaceSet DEF="I"/></geometry></Shape>\n'
            "<Face><fdp><FDP><faceDefTables><FaceDefTables><faceDefMesh><FaceDefMesh>"
            '<faceSceneGraphNode><IndexedFaceSet USE="I"/></faceSceneGraphNode></FaceDefMesh>'
            "</faceDefMesh></FaceDefTables></faceDefTables></FDP></fdp></Face>\n"
            '<Transform USE="S"/>'
        )
    )
    assert [line for line, _ in found] == [5, 7, 8]
    assert "Coordinate node cannot be used in Group.children" in found[0][1]
    assert "IndexedFaceSet node cannot be used in FaceDefMesh.faceSceneGraphNode" in found[1][1]
    assert "refers to a Shape node" in found[2][1]


def test_top_node_must_be_an_sftopnode() -> None:
    data = (
        HEAD.replace("<Group><children>\n", "") + "<Transform/>\n</Scene></Replace>\n"
        "</Body></XMT-A>"
    ).encode()
    assert any("SFTopNode" in message for _, message in messages(data))


def test_bounds_and_parameter_numbers() -> None:
    found = messages(
        doc(
            '<Face><fap><FAP open_jaw="-5" stretch_l_cornerlip="-3000000000"/></fap></Face>\n'
            '<Face><fap><FAP><viseme><Viseme viseme_select1="15"/></viseme>'
            '<expression><Expression expression_select2="9"/></expression></FAP></fap></Face>\n'
            '<Face><fdp><FDP><faceDefTables><FaceDefTables fapID="69"/></faceDefTables></FDP>'
            '</fdp><fit><FIT FAPs="3 -1 70" Graph="69"/></fit></Face>\n'
            '<Body><bdp><BDP><bodyDefTables><BodyDefTable bapIDs="1 297"/></bodyDefTables></BDP>'
            "</bdp></Body>\n"
            '<Shape><appearance><Appearance><material><Material transparency="1.5"/></material>'
            "</Appearance></appearance></Shape>"
        )
    )
    text = "\n".join(f"{line}: {message}" for line, message in found)
    assert "5: FAP.open_jaw = -5 is outside the node table's bounds [0, +I)" in text
    assert "6: Viseme.viseme_select1 = 15 is not a viseme number" in text
    assert "6: Expression.expression_select2 = 9 is not an expression number" in text
    assert "7: FaceDefTables.fapID = 69 is outside the node table's bounds [1, 68]" in text
    assert "7: FIT.FAPs[2] = 70 is outside" in text
    assert "7: FIT.Graph[0] = 69 is outside" in text
    assert "8: BodyDefTable.bapIDs[1] = 297 is outside the node table's bounds [1,296]" in text
    assert "9: Material.transparency = 1.5 is outside" in text
    assert "SFInt32" in text  # the 32-bit overflow is a syntax error, found in the same run


def test_many_bad_values_of_one_field_are_one_problem() -> None:
    found = messages(
        doc('<Shape><geometry><IndexedFaceSet coordIndex="0 -2 -3 1 -4"/></geometry></Shape>')
    )
    assert found == [
        (
            5,
            "IndexedFaceSet.coordIndex[1] = -2 is outside the node table's bounds "
            "[-1,+I) (3 of its 5 values are)",
        )
    ]


def test_fap_name_clash_is_explained_in_errors() -> None:
    found = messages(
        doc(
            '<Face><fap><FAP DEF="P"/></fap></Face>',
            commands='<Replace atNode="P" atField="raise_b_lip_lm" value="3"/>',
        )
    )
    assert len(found) == 1
    assert "FAP 10 raise_b_lip_lm is the node field lower_b_lip_lm" in found[0][1]


def test_route_rules() -> None:
    found = messages(
        doc(
            '<TimeSensor DEF="T"/>\n<Transform DEF="X"/>\n<Valuator DEF="V"/>',
            routes='<ROUTE fromNode="T" fromField="fraction_changed" toNode="X" '
            'toField="translation"/>\n'
            '<ROUTE fromNode="V" fromField="inSFFloat" toNode="V" toField="inSFFloat"/>\n'
            '<ROUTE fromNode="T" fromField="fraction_changed" toNode="NOPE" toField="x"/>\n'
            '<ROUTE fromNode="T" fromField="fraction_changed" toNode="V" toField="inSFFloat"/>\n'
            '<ROUTE fromNode="V" fromField="outSFInt32" toNode="T" toField="isActive"/>',
        )
    )
    lines = [line for line, _ in found]
    assert lines == [9, 10, 11, 13]
    assert "field types differ" in found[0][1]
    assert "V.inSFFloat is an eventIn; a route source must be an eventOut" in found[1][1]
    assert "NOPE" in found[2][1]
    assert "isActive" in found[3][1] and "eventOut" in found[3][1]


def test_command_rules() -> None:
    found = messages(
        doc(
            '<Transform DEF="T"/>',
            routes='<ROUTE DEF="R" fromNode="T" fromField="translation" toNode="T" toField="center"/>',
            commands='<par begin="1">\n'
            '<Insert atNode="T" position="300"><Shape/></Insert>\n'
            '<Insert atNode="T"><Coordinate/></Insert>\n'
            '<Delete atRoute="R2"/>\n'
            '<Replace atNode="T" atField="scale" value="-1 1 1"/>\n'
            "</par>",
        )
    )
    text = "\n".join(f"{line}: {message}" for line, message in found)
    assert "10: position 300 does not fit" in text
    assert "11: a Coordinate node cannot be used in T's children" in text
    assert "12: route 'R2' is not a DEF'd route" in text
    assert "13: Transform.scale = -1 is outside" in text


def test_od_links_must_name_a_descriptor() -> None:
    found = messages(
        doc(
            '<Sound2D><source><AudioSource url="&quot;od://od7&quot; '
            '&quot;od://9&quot;"/></source></Sound2D>'
        )
    )
    assert [line for line, _ in found] == [5, 5]
    assert "od7" in found[0][1] and "object descriptor 9" in found[1][1]


def test_every_problem_is_reported_in_one_run() -> None:
    found = messages(doc('<Fcae/>\n<Transform translatoin="1"/>\n<Shape USE="X"/>\n<Coordinate/>'))
    assert [line for line, _ in found] == [5, 6, 7, 8]


def test_not_xml_and_deep_nesting_are_single_problems() -> None:
    assert len(check(b"<XMT-A><Body>", "cut.xmt")) == 1
    deep = check(("<XMT-A>" + "<Group><children>" * 100_000).encode(), "deep.xmt")
    assert len(deep) == 1 and "deep" in deep[0].message


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(max_depth=2) | scenes(only_nodes=FBA_NODES))
def test_generated_scenes_pass_every_check(scene: SceneDocument) -> None:
    assert [str(p) for p in check(write_xmt(scene), "generated.xmt")] == []


def test_cli_check_exit_status(tmp_path: Path) -> None:
    good = REPO / "examples" / "face_fdp.xmt"
    bad = tmp_path / "bad.xmt"
    bad.write_bytes(doc("<Coordinate/>"))
    run = [sys.executable, "-m", "mp4fba", "check"]
    ok = subprocess.run(run + [str(good)], capture_output=True, text=True, cwd=REPO)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    failed = subprocess.run(run + [str(bad)], capture_output=True, text=True, cwd=REPO)
    assert failed.returncode == 1
    assert f"{bad}:5:1: a Coordinate node cannot be used" in failed.stdout


def test_commands_after_a_delete_or_replace_miss_their_target() -> None:
    found = messages(
        doc(
            '<Transform DEF="T"/><Transform DEF="U"/>',
            commands='<par begin="1">\n<Delete atNode="T"/>\n<Replace atNode="U"><Group DEF="V"/>'
            '</Replace>\n</par>\n<par begin="2">\n'
            '<Replace atNode="T" atField="scale" value="1 1 1"/>\n'
            '<Replace atNode="U" atField="scale" value="1 1 1"/>\n'
            '<Insert atNode="V"><Shape/></Insert>\n</par>',
        )
    )
    assert found == [
        (
            14,
            "command target 'T' does not exist at this time: an earlier command deleted or "
            "replaced it",
        ),
        (
            15,
            "command target 'U' does not exist at this time: an earlier command deleted or "
            "replaced it",
        ),
    ]


def test_name_notes_point_out_fap_names_that_mean_another_fap_in_14496_2() -> None:
    data = doc('<Face><fap><FAP stretch_l_cornerlip="5" stretch_l_corner="4"/></fap></Face>')
    assert check(data, "scene.xmt") == []
    (notice,) = check(data, "scene.xmt", name_notes=True)
    assert notice.line == 5 and notice.rule == "FAP/BAP names (notice)"
    assert "FAP 53" in notice.message and "FAP 6 stretch_l_cornerlip" in notice.message
