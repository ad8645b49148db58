"""The node model loads every node of the tables and agrees with the spec's cross-checks."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from bifs import fields as F
from bifs.nodes import (
    MODES,
    NDT_NAMES,
    NODE_TYPES,
    Node,
    field_name_note,
    make_node,
    ndt,
    node_in_ndt,
    node_type,
)
from mp4fba.errors import Mp4fbaError


def bits_for(count: int) -> int:
    """bits(count-1): the smallest k with count-1 < 2**k."""
    return (count - 1).bit_length() if count > 0 else 0


def test_node_counts_per_version_match_the_readme() -> None:
    per_version = Counter(t.version for t in NODE_TYPES.values())
    assert len(NODE_TYPES) == 195
    assert per_version == {1: 100, 2: 12, 3: 3, 4: 5, 5: 39, 6: 12, 7: 11, 8: 2, 9: 6, 10: 5}
    assert len(NDT_NAMES) == 54


def test_memberships_agree_between_nodes_and_ndt_tables() -> None:
    from_nodes = {
        (t.name, n, t.version, e.code) for t in NODE_TYPES.values() for n, e in t.ndts.items()
    }
    from_tables = {
        (member, name, version, code)
        for name in NDT_NAMES
        for version in range(1, 11)
        for member, code in ndt(name, version).members.items()
    }
    assert from_nodes == from_tables
    assert len(from_nodes) == 486


@pytest.mark.parametrize("type_name", sorted(NODE_TYPES))
def test_index_widths_and_orders_are_consistent(type_name: str) -> None:
    node = node_type(type_name)
    for mode in MODES:
        ordered = node.fields_in(mode)
        assert [f.index[mode] for f in ordered] == list(range(len(ordered)))
        assert len(ordered) == node.counts[mode]
        if ordered:
            assert node.index_bits[mode] == bits_for(len(ordered))
    for entry_ndt, entry in node.ndts.items():
        assert entry.bits == ndt(entry_ndt, node.version).bits
        assert len(entry.escape_widths) == node.version - 1
    if node.coding == "N":
        for f in node.fields:
            assert (f.index["def"] is not None) == (f.event in ("field", "exposedField"))
            assert (f.index["in"] is not None) == (f.event in ("eventIn", "exposedField"))
            assert (f.index["out"] is not None) == (f.event in ("eventOut", "exposedField"))


def test_face_and_body_node_facts() -> None:
    fap, bap = node_type("FAP"), node_type("BAP")
    assert fap.index_bits["in"] == 7 and len(fap.fields_in("def")) == 68
    assert bap.index_bits["in"] == 9 and len(bap.fields_in("def")) == 296
    assert fap.field("open_jaw").gpac_default == F.INT32_MIN
    assert fap.field("open_jaw").default == math.inf
    assert node_type("Face").ndts["SFWorldNode"].code == 36
    assert node_type("Body").version == 2 and node_type("Body").ndts["SF3DNode"].code == 3
    assert node_type("Body").ndts["SF3DNode"].escape_widths == (6,)
    assert [f.name for f in node_type("FDP").fields_in("def")] == [
        "featurePointsCoord",
        "textureCoord",
        "faceDefTables",
        "faceSceneGraph",
        "useOrthoTexture",
    ]
    assert node_type("FaceDefMesh").field("faceSceneGraphNode").ndt == "SF3DNode"
    assert node_in_ndt("BodySegmentConnectionHint", "SFWorldNode")
    assert not node_in_ndt("IndexedFaceSet", "SF3DNode")
    ifs = node_type("IndexedFaceSet")
    assert (ifs.counts["def"], ifs.index_bits["def"], ifs.index_bits["in"]) == (14, 4, 3)


def test_defaults_are_values_of_their_field_type() -> None:
    for node in NODE_TYPES.values():
        for f in node.fields:
            if f.is_event or f.is_node or f.type == "SFCommandBuffer":
                continue
            for value in (f.default, f.gpac_default):
                if isinstance(value, float) and math.isinf(value):
                    continue
                if isinstance(value, tuple) and any(
                    isinstance(v, float) and math.isinf(v) for v in value
                ):
                    continue
                F.validate_value(f.type, value)
    assert node_type("Transform").field("scale").default == (1.0, 1.0, 1.0)
    assert node_type("TimeSensor").field("loop").default is False
    assert node_type("FontStyle").field("justify").default == ["BEGIN"]


def test_unknown_names_raise_clear_errors() -> None:
    with pytest.raises(Mp4fbaError, match="unknown node type 'Fcae'"):
        node_type("Fcae")
    with pytest.raises(Mp4fbaError, match="FAP 10 raise_b_lip_lm is the node field lower_b_lip_lm"):
        node_type("FAP").field("raise_b_lip_lm")
    with pytest.raises(Mp4fbaError, match="vc1roll"):
        node_type("BAP").field("vc1_roll")
    with pytest.raises(Mp4fbaError, match="out of range"):
        node_type("FAP").field_by_index("in", 68)


def test_fap_name_note_names_both_meanings() -> None:
    note = field_name_note("FAP", "stretch_l_cornerlip")
    assert note is not None and "FAP 53" in note and "FAP 6" in note and "stretch_l_corner" in note
    assert field_name_note("FAP", "open_jaw") is None
    assert field_name_note("Transform", "scale") is None


def test_make_node_checks_field_names() -> None:
    node = make_node("Transform", "T", translation=(1.0, 2.0, 3.0))
    assert isinstance(node, Node) and node.def_name == "T"
    assert node.get("translation") == (1.0, 2.0, 3.0)
    assert node.get("scale") == (1.0, 1.0, 1.0)
    with pytest.raises(Mp4fbaError):
        make_node("Transform", translatoin=(0.0, 0.0, 0.0))
