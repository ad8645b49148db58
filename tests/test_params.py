"""The FAP/BAP tables: against the spec files, group structure, step tables, look-ups, FAPU."""

from __future__ import annotations

import csv
import re
from importlib import resources

import numpy as np
import pytest
from conftest import shared_path

from mp4fba import params
from mp4fba.errors import Mp4fbaError
from mp4fba.params import generate


def _spec_rows(name: str) -> list[dict[str, str]]:
    with shared_path("spec", name).open(encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle, delimiter="\t"))


def test_committed_tables_are_what_the_spec_generates():
    spec = shared_path("spec")
    for name, text in generate.generated_files(spec).items():
        committed = resources.files("mp4fba.params").joinpath(name).read_text(encoding="utf-8")
        assert committed == text, f"{name} differs from the spec: rerun mp4fba.params.generate"


def test_row_counts_and_numbering():
    assert len(params.FAPS) == 68 and len(params.BAPS) == 296
    assert [f.number for f in params.FAPS] == list(range(1, 69))
    assert [b.number for b in params.BAPS] == list(range(1, 297))
    assert [v.number for v in params.VISEMES] == list(range(15))
    assert [e.number for e in params.EXPRESSIONS] == list(range(7))


def test_faps_match_fap_table_tsv():
    rows = _spec_rows("fap_table.tsv")
    assert len(rows) == 68
    for row, info in zip(rows, params.FAPS, strict=True):
        assert info.number == int(row["fap"])
        assert info.name == row["name"]
        assert info.description == row["description"]
        assert info.group == int(row["group"])
        assert info.step == int(row["quant_step_QP"])
        if info.number > 2:
            assert info.unit == row["units"]
            assert info.bidirectional == (row["uni_bi"] == "B")
            assert info.direction == row["pos_motion"]
            assert info.i_range == int(row["I_range_default(+-)"])
            assert info.p_range == int(row["P_range_default(+-)"])
            assert info.fdp_subgroup == row["fdp_subgroup"]
        else:
            assert (info.unit, info.direction, info.fdp_subgroup) == ("", "", "")
            assert "0..63" in row["I_range_default(+-)"] and info.i_range == info.p_range == 63


def test_baps_match_bap_table_tsv():
    rows = _spec_rows("bap_table.tsv")
    assert len(rows) == 296
    for row, info in zip(rows, params.BAPS, strict=True):
        assert info.number == int(row["bap"])
        assert row["name"].startswith(info.name)
        assert info.description == row["description"]
        assert info.group == int(row["group"])
        assert info.step_std == int(row["quant_step_QP_std"])
        assert info.step_visage == int(row["quant_step_QP_visage_experimental"])
        if info.number <= 186:
            assert info.name == row["name"] and info.joint == row["joint(H-Anim)"]
        else:
            assert info.name == f"extension_bap_{info.number}"
            assert (info.joint, info.unit) == ("", "")
    assert [b.unit for b in params.BAPS[180:183]] == ["translation"] * 3
    assert {b.unit for b in params.BAPS[:180] + params.BAPS[183:186]} == {"1e-5 rad"}


@pytest.mark.parametrize("kind, table", [("FAP", params.FAPS), ("BAP", params.BAPS)])
def test_node_fields_match_the_bifs_names(kind, table):
    rows = _spec_rows(f"node_field_names/{kind}_node_fields.tsv")
    for row, info in zip(rows, table, strict=True):
        assert info.node_field == row["gpac_bifs_field_name"]
        assert (info.node_field == info.name) == (row["same"] == "yes")


def test_fap_group_sizes_and_order():
    assert [len(g) for g in params.FAP_GROUPS] == [2, 16, 12, 8, 4, 5, 3, 10, 4, 4]
    assert [n for group in params.FAP_GROUPS for n in group] == list(range(1, 69))


BAP_GROUP_SIZES = [
    3,
    4,
    4,
    6,
    6,
    5,
    5,
    7,
    7,
    12,
    15,
    18,
    18,
    12,
    16,
    16,
    13,
    13,
    6,
    22,
    22,
    22,
    22,
    22,
]


def test_bap_group_sizes_membership_and_names():
    assert [len(g) for g in params.BAP_GROUPS] == BAP_GROUP_SIZES
    members = sorted(n for group in params.BAP_GROUPS for n in group)
    assert members == list(range(1, 297)), "every BAP is in exactly one group"
    for g, group in enumerate(params.BAP_GROUPS, start=1):
        assert all(params.bap(n).group == g for n in group)
        assert params.bap_group_of(group[0]) == g
    assert len(params.BAP_GROUP_NAMES) == 24 and params.BAP_GROUP_NAMES[0] == "pelvis"


def _refstream_bap_groups() -> dict[int, list[int]]:
    """Parse the two-column BAP group table of refstreams/README.md §3.7."""
    text = shared_path("refstreams", "README.md").read_text(encoding="utf-8")
    section = text[text.index("BAP groups, in listed") : text.index("### 3.8")]
    groups: dict[int, list[int]] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].isdigit():
            continue
        for number, body in ((cells[0], cells[1]), (cells[2], cells[3])):
            if match := re.fullmatch(r"(\d+)–(\d+)", body):
                baps = list(range(int(match[1]), int(match[2]) + 1))
            elif match := re.fullmatch(r"the BAPs of group (\d+), each \+ 1", body):
                baps = [b + 1 for b in groups[int(match[1])]]
            else:
                baps = [int(b) for b in body.split()]
            groups[int(number)] = baps
    return groups


def test_bap_groups_in_coding_order_match_refstreams_readme():
    listed = _refstream_bap_groups()
    assert sorted(listed) == list(range(1, 25))
    assert [tuple(listed[g]) for g in range(1, 25)] == list(params.BAP_GROUPS)


def test_bap_pred_scale():
    assert len(params.BAP_PRED_SCALE) == 32
    assert params.BAP_PRED_SCALE[:5] == (0, 1, 2, 3, 5) and params.BAP_PRED_SCALE[31] == 127
    assert list(params.BAP_PRED_SCALE) == sorted(set(params.BAP_PRED_SCALE))


def test_bap_step_tables_differ_as_refstreams_readme_says():
    std, visage = params.bap_steps("std"), params.bap_steps("visage")
    assert std.dtype == visage.dtype == np.int64 and std.shape == visage.shape == (296,)
    differing = set(np.flatnonzero(std != visage) + 1)
    assert len(differing) == 102
    big = {1, 2, 3, 32, 33, 34, 35, 38, 39, 184, 185, 186}
    assert all((std[b - 1], visage[b - 1]) == (64, 170) for b in big)
    assert all((std[b - 1], visage[b - 1]) == (64, 2) for b in (181, 182, 183))
    rest = differing - big - {181, 182, 183}
    assert len(rest) == 87 and all((std[b - 1], visage[b - 1]) == (128, 170) for b in rest)
    same = np.flatnonzero(std == visage)
    assert set(std[same]) == {256, 512, 1}
    assert set(std[186:]) == {1}


def test_fap_steps_match_refstreams_readme_list():
    text = shared_path("refstreams", "README.md").read_text(encoding="utf-8")
    match = re.search(r"For FAPs 3–68 it is ([\d\s]+)\.", text)
    assert match is not None
    listed = [int(v) for v in match.group(1).split()]
    steps = params.fap_steps()
    assert steps.dtype == np.int64 and steps.shape == (68,)
    assert steps[:2].tolist() == [1, 1] and steps[2:].tolist() == listed


def test_step_arrays_are_copies():
    params.fap_steps()[0] = 99
    params.bap_steps()[0] = 99
    assert params.fap_steps()[0] == 1 and params.bap_steps()[0] == 64


def test_lookup_by_number_name_and_node_field():
    assert params.fap(3).name == "open_jaw"
    assert params.fap("open_jaw").number == 3
    assert params.fap("3").number == 3
    assert params.fap(np.int64(48)).name == "head_pitch"
    assert params.fap("lower_b_lip_lm").number == 10  # node field only
    assert params.bap("vc1roll").number == 51 and params.bap("vc1_roll").number == 51
    assert params.bap(296).name == "extension_bap_296"
    assert params.bap("extensionBap187").number == 187


def test_colliding_fap_names_need_the_explicit_lookup():
    # "stretch_l_cornerlip" is FAP 6 by its 14496-2 name and FAP 53 as a BIFS node field.
    assert params.fap("stretch_l_cornerlip").number == 6
    assert params.fap_by_name("stretch_l_cornerlip").number == 6
    assert params.fap_by_node_field("stretch_l_cornerlip").number == 53
    assert params.fap("stretch_l_corner").number == 6
    assert params.fap_by_node_field("stretch_l_corner").number == 6
    with pytest.raises(Mp4fbaError, match="14496-2 name"):
        params.fap_by_name("stretch_l_corner")
    with pytest.raises(Mp4fbaError, match="BIFS"):
        params.fap_by_node_field("stretch_l_cornerlip_o")
    assert params.bap_by_name("vc1_roll").number == params.bap_by_node_field("vc1roll").number


@pytest.mark.parametrize("key", [0, 69, -1, "nose", "", True, 3.0, None])
def test_unknown_fap_is_an_error(key):
    with pytest.raises(Mp4fbaError):
        params.fap(key)


@pytest.mark.parametrize("key", [0, 297, "elbow", "VC1ROLL", False, b"1"])
def test_unknown_bap_is_an_error(key):
    with pytest.raises(Mp4fbaError):
        params.bap(key)


def test_unknown_step_table():
    with pytest.raises(Mp4fbaError, match="std, visage"):
        params.bap_steps("standard")


def test_visemes_and_expressions():
    assert params.VISEMES[1].name == "PP" and params.VISEMES[1].phonemes == ("p", "b", "m")
    assert params.VISEMES[0].phonemes == () and params.VISEMES[14].examples == ("book",)
    assert params.EXPRESSIONS[1].name == "joy" and params.EXPRESSIONS[0].description == ""
    assert [e.name for e in params.EXPRESSIONS[1:]] == [
        "joy",
        "sadness",
        "anger",
        "fear",
        "disgust",
        "surprise",
    ]


def _face(**moved: tuple[float, ...]) -> dict[str, tuple[float, ...]]:
    points = {
        "3.1": (-30.0, 10.0, 0.0),
        "3.3": (-30.0, 0.0, 0.0),
        "3.2": (30.0, 10.0, 0.0),
        "3.11": (-10.0, 5.0, 0.0),
        "9.15": (0.0, -35.0, 0.0),
        "2.2": (0.0, -65.0, 0.0),
        "8.3": (-25.0, -70.0, 0.0),
        "8.4": (25.0, -70.0, 0.0),
    }
    points.update(moved)
    return points


def test_fapu_from_feature_points():
    fapu = params.fapu_from_feature_points(_face())
    assert fapu.irisd == pytest.approx(10 / 1024)
    assert fapu.es == pytest.approx(60 / 1024)
    assert fapu.ens == pytest.approx(np.hypot(10, 40) / 1024)
    assert fapu.mns == pytest.approx(30 / 1024)
    assert fapu.mw == pytest.approx(50 / 1024)
    assert fapu.unit("MW") == fapu.mw and fapu.unit("AU") == 1e-5
    with pytest.raises(Mp4fbaError):
        fapu.unit("cm")


def test_fapu_in_two_dimensions():
    points = {k: v[:2] for k, v in _face().items()}
    assert params.fapu_from_feature_points(points).mw == pytest.approx(50 / 1024)


def test_fapu_missing_or_bad_point():
    points = _face()
    del points["9.15"]
    with pytest.raises(Mp4fbaError, match=r"9\.15"):
        params.fapu_from_feature_points(points)
    with pytest.raises(Mp4fbaError, match="coincide"):
        params.fapu_from_feature_points(_face(**{"8.4": (-25.0, -70.0, 0.0)}))
    with pytest.raises(Mp4fbaError, match="coordinates"):
        params.fapu_from_feature_points(_face(**{"2.2": (1.0,)}))
    with pytest.raises(Mp4fbaError):
        params.fapu_from_feature_points(_face(**{"2.2": ("a", "b")}))
