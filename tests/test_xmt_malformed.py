"""Malformed XMT-A gives one clear Mp4fbaError with file, line and column, never another
exception, a hang, a network access or an entity expansion."""

from __future__ import annotations

import contextlib
import re
from xml.sax.saxutils import quoteattr

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bifs.check import check
from bifs.xmt import MAX_DEPTH, read_xmt
from mp4fba.errors import Mp4fbaError
from tests.conftest import REPO

HEAD = (
    '<?xml version="1.0"?>\n<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002"><Body><Replace>\n'
    "<Scene>\n"
)
TAIL = "\n</Scene></Replace></Body></XMT-A>\n"


def scene(inner: str) -> bytes:
    """`inner` starts on line 5, inside the scene's top Group."""
    return (HEAD + "<Group><children>\n" + inner + "\n</children></Group>" + TAIL).encode()


def error_of(data: bytes) -> Mp4fbaError:
    with pytest.raises(Mp4fbaError) as caught:
        read_xmt(data, "bad.xmt")
    return caught.value


@pytest.mark.parametrize(
    "inner, words, line, column",
    [
        ("<Fcae/>", "unknown node type <Fcae>.*did you mean Face", 5, 1),
        ('<Transform translatoin="1 2 3"/>', "no field 'translatoin'", 5, 12),
        (
            '  <Face><fap><FAP raise_b_lip_lm="3"/></fap></Face>',
            "raise_b_lip_lm.*FAP 10.*lower_b_lip_lm",
            5,
            19,
        ),
        ('<BAP vc1_roll="3"/>', "vc1_roll.*vc1roll", 5, 6),
        ('<Transform translation="a b c"/>', "not a valid SFVec3f", 5, 12),
        ('<Transform translation="1 2"/>', "expected 3 numbers", 5, 12),
        (
            '<Shape><geometry><IndexedFaceSet>\n<coord><Coordinate point="1 2 3 4"/></coord>'
            "</IndexedFaceSet></geometry></Shape>",
            "4 numbers do not make whole 3-component",
            6,
            20,
        ),
        (
            '<Shape><geometry><IndexedFaceSet coordIndex="0 1 x"/></geometry></Shape>',
            "expected an integer",
            5,
            34,
        ),
        ('<TimeSensor loop="maybe"/>', "expected true or false", 5, 13),
        ('<Shape USE="NOWHERE"/>', "USE='NOWHERE': no node is DEF'd", 5, 8),
        ('<Transform translation="0 0 0" addChildren="1 1 1"/>', "is an eventIn", 5, 32),
        ('<Transform children="x"/>', "write it as a <children> child element", 5, 12),
        ("<Transform><translation/></Transform>", "write it as an attribute", 5, 12),
        ("<Transform><Shape/></Transform>", "put the node inside the element of the field", 5, 12),
        ("<Transform>text</Transform>", "unexpected text", 5, 1),
        ('<WorldInfo DEF="two words"/>', "not a usable name", 5, 12),
        ('<ProtoInstance name="P"/>', "no PROTO of this name is declared before it", 5, 16),
    ],
)
def test_bad_scene_content_names_the_problem_and_place(
    inner: str, words: str, line: int, column: int
) -> None:
    error = error_of(scene(inner))
    assert error.file == "bad.xmt"
    assert error.line == line and error.column == column, str(error)
    assert re.search(words, error.message), error.message


def test_commands_with_bad_targets_or_attributes() -> None:
    base = HEAD + '<IndexedFaceSet DEF="G"/>' + TAIL.replace("</Body>", "{}</Body>")
    cases = [
        ('<Replace atNode="NOPE" atField="coord"/>', "atNode='NOPE'"),
        ('<Replace atNode="G" atField="ccw" value="true"/>', "ccw is a field"),
        ('<Replace atNode="G" atField="set_coordIndex" value="1 x"/>', "expected an integer"),
        ('<Replace atNode="G" atField="coord" value="1"/>', "node field"),
        ('<Insert atNode="G" position="middle"><Group/></Insert>', "BEGIN, END"),
        ('<Replace atNode="G" target="x"/>', "no attribute 'target'"),
        ('<Delete atNode="G" atField="solid" position="1"/>', "solid is a field"),
        ('<Delete atNode="G" atField="coord" position="1"/>', "needs a multiple-value"),
        ("<Fly/>", "not a command"),
        ('<par begin="soon"/>', "not a time"),
    ]
    for command, words in cases:
        error = error_of(base.format(command).encode())
        assert words in error.message, (command, error.message)
        assert error.line == 5


def test_structure_errors() -> None:
    assert "root element" in error_of(b"<Scene/>").message
    assert "no <Body>" in error_of(b'<XMT-A xmlns="urn:mpeg:mpeg4:xmta:schema:2002"/>').message
    two_roots = scene("").replace(b"</children></Group>", b"</children></Group><Group/>")
    assert "one top node" in error_of(two_roots).message
    assert "not well-formed" in error_of(b"<XMT-A><Body></XMT-A>").message


def test_external_entity_is_refused_before_parsing() -> None:
    data = (
        b'<?xml version="1.0"?>\n<!DOCTYPE XMT-A [\n<!ENTITY leak SYSTEM "file:///etc/passwd">'
        b"\n]>\n<XMT-A><Body>&leak;</Body></XMT-A>"
    )
    error = error_of(data)
    assert "DOCTYPE" in error.message and error.line == 2


def test_entity_expansion_bomb_is_refused() -> None:
    lol = "".join(f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * 10}">' for i in range(1, 10))
    data = (
        f'<?xml version="1.0"?><!DOCTYPE XMT-A [<!ENTITY l0 "lol">{lol}]>'
        "<XMT-A><Body>&l9;</Body></XMT-A>"
    ).encode()
    error = error_of(data)
    assert "ENTITY" in error.message or "DOCTYPE" in error.message


def test_undeclared_entity_reference_is_a_syntax_error() -> None:
    error = error_of(scene('<WorldInfo title="&secret;"/>'))
    assert "not well-formed" in error.message and error.line == 5


def test_100000_deep_nesting_is_a_clean_error() -> None:
    data = (HEAD + "<Group><children>" * 100_000 + TAIL).encode()
    error = error_of(data)
    assert "deep" in error.message and error.line == 4


def test_nesting_just_over_our_limit_is_refused_by_the_reader() -> None:
    depth = MAX_DEPTH + 1  # 2 * 101 elements: under libxml2's 256, over our node limit
    inner = "<Group><children>" * depth + "</children></Group>" * depth
    error = error_of(scene(inner))
    assert "nested deeper than 100" in error.message
    inner = "<Group><children>" * MAX_DEPTH + "</children></Group>" * MAX_DEPTH
    read_xmt(scene(inner[len("<Group><children>") : -len("</children></Group>")]), "ok.xmt")


def test_oversized_document_is_refused_before_parsing() -> None:
    with pytest.raises(Mp4fbaError, match="more than the 100"):
        read_xmt(b" " * 101 + scene(""), "big.xmt", max_bytes=100)


def test_collecting_mode_reports_every_problem() -> None:
    problems: list[Mp4fbaError] = []
    read_xmt(
        scene('<Fcae/>\n<Transform translatoin="1"/>\n<Shape USE="X"/>'),
        "bad.xmt",
        problems=problems,
    )
    assert [p.line for p in problems] == [5, 6, 7]


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_raise_another_exception(data: bytes) -> None:
    with contextlib.suppress(Mp4fbaError):
        read_xmt(data, "random.xmt")


@settings(max_examples=100, deadline=None)
@given(
    st.text(max_size=40),
    st.sampled_from(
        ["translation", "scale", "rotation", "children", "bboxSize", "DEF", "USE", "center"]
    ),
)
def test_random_attribute_values_never_raise_another_exception(text: str, attribute: str) -> None:
    with contextlib.suppress(Mp4fbaError):
        read_xmt(scene(f"<Transform {attribute}={quoteattr(text)}/>"), "random.xmt")


EXAMPLE = (REPO / "examples" / "face_fdp.xmt").read_bytes()


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, len(EXAMPLE) - 1), st.integers(0, 5), st.binary(max_size=6)),
        min_size=1,
        max_size=4,
    )
)
def test_mutated_example_gives_only_located_problems(edits: list[tuple[int, int, bytes]]) -> None:
    data = bytearray(EXAMPLE)
    for position, deleted, inserted in edits:
        data[position : position + deleted] = inserted
    try:
        read_xmt(bytes(data), "mutated.xmt")
    except Mp4fbaError as error:
        assert error.file == "mutated.xmt"
    for problem in check(bytes(data), "mutated.xmt"):
        assert isinstance(problem, Mp4fbaError) and problem.file == "mutated.xmt"
