"""BodyDefTables: BAP values (extension BAPs too) displace exactly the vertices a table names."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mp4fba.compositor.body import table_displacement
from mp4fba.compositor.figure import Figure
from mp4fba.compositor.model import BodyDefTable, BodyModel
from mp4fba.compositor.sources import load_parts
from mp4fba.errors import Mp4fbaError

EXAMPLE = Path(__file__).parent.parent / "examples" / "body_def_tables.xmt"


def bulge() -> BodyDefTable:
    """One BAP (38), three keys: 0 -> 0, 80000 -> 1.5 cm, 160000 -> 2 cm along +z."""
    return BodyDefTable(
        "lUpperArm",
        np.array([38]),
        np.array([4, 5]),
        np.array([0, 80000, 160000]),
        np.array([[0, 0, 0]] * 2 + [[0, 0, 0.015]] * 2 + [[0, 0, 0.02]] * 2, float),
    )


def frame(**values: float) -> np.ndarray:
    result = np.zeros(296)
    for number, value in values.items():
        result[int(number[1:]) - 1] = value
    return result


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (0, 0.0),
        (40000, 0.0075),
        (80000, 0.015),
        (120000, 0.0175),
        (160000, 0.02),
        (300000, 0.02),
        (-50000, 0.0),
    ],
)
def test_one_bap_is_piecewise_linear_between_keys_and_held_beyond_them(
    value: float, expected: float
) -> None:
    shift = table_displacement(bulge(), frame(b38=value))
    assert np.allclose(shift, [[0, 0, expected]] * 2, atol=1e-12)


@given(st.floats(-200000, 200000), st.floats(-200000, 200000))
def test_two_bap_keys_follow_the_nearest_point_of_their_polyline(a: float, b: float) -> None:
    # keys (0,0) -> (100,0) -> (100,100): displacement 0 -> 1 -> 3 along y
    table = BodyDefTable(
        "m",
        np.array([40, 41]),
        np.array([0]),
        np.array([0, 0, 100, 0, 100, 100]),
        np.array([[0, 0, 0], [0, 1, 0], [0, 3, 0]], float),
    )
    y = table_displacement(table, frame(b40=a, b41=b))[0, 1]
    first = np.clip(a / 100, 0, 1)  # on the first piece
    second = 1 + 2 * np.clip(b / 100, 0, 1)  # on the second piece
    d_first = np.hypot(a - 100 * first, b)
    d_second = np.hypot(a - 100, b - 100 * np.clip(b / 100, 0, 1))
    assert y == pytest.approx(first if d_first <= d_second else second, abs=1e-9)


def test_tables_of_the_wrong_size_are_refused() -> None:
    with pytest.raises(Mp4fbaError, match="need 6 displacements"):
        BodyDefTable("m", np.array([38]), np.array([0, 1]), np.array([0, 1, 2]), np.zeros((4, 3)))
    with pytest.raises(Mp4fbaError, match=r"bapIDs in 1\.\.296"):
        BodyDefTable("m", np.array([297]), np.array([0]), np.array([0, 1]), np.zeros((2, 3)))
    with pytest.raises(Mp4fbaError, match="two or more keys"):
        BodyDefTable("m", np.array([1, 2]), np.array([0]), np.array([0, 1, 2]), np.zeros((1, 3)))


@pytest.fixture(scope="module")
def example() -> BodyModel:
    presentation = load_parts(scene=EXAMPLE)
    assert presentation.body is not None
    return presentation.body


def test_the_example_scene_carries_its_two_tables(example: BodyModel) -> None:
    assert [(t.mesh, list(t.bap_ids)) for t in example.tables] == [
        ("Chest", [188]),
        ("lUpperArm", [38]),
    ]


def test_an_extension_bap_moves_exactly_the_vertices_its_table_names(example: BodyModel) -> None:
    figure = Figure(None, example)
    rest = figure.points(None, frame())
    breathing = figure.points(None, frame(b188=500))
    moved = np.nonzero(np.any(breathing != rest, axis=1))[0]
    chest = figure.mesh_slice("Chest")
    assert list(moved) == [chest.start + v for v in (4, 5, 6, 7)]
    assert np.allclose(breathing[moved] - rest[moved], [0, 0, 0.015], atol=1e-12)


def test_a_masked_bap_drives_no_table(example: BodyModel) -> None:
    figure = Figure(None, example)
    mask = np.zeros(296, bool)
    assert np.array_equal(figure.points(None, frame(b188=1000), mask), figure.points(None, frame()))


def test_the_table_deforms_before_the_joint_turns_the_segment(example: BodyModel) -> None:
    figure = Figure(None, example)
    arm = figure.mesh_slice("lUpperArm")
    turned = frame(b38=80000)  # the elbow bends: the upper arm itself does not turn
    # the table moves the rest-place points, in the segment's own coordinates; skinning then
    # poses them (this box's corners by the elbow blend with the forearm)
    rest = next(s.mesh.points for s in example.segments if s.mesh.name == "lUpperArm")
    shift = figure.pose(None, turned).points[arm] - rest
    assert np.allclose(shift[4:], [0, 0, 0.015], atol=1e-7)
    assert np.allclose(shift[:4], 0.0)


def test_the_scene_commands_drive_the_tables() -> None:
    presentation = load_parts(scene=EXAMPLE)
    assert presentation.track is not None and presentation.track.body is not None
    times = presentation.times
    assert times is not None
    body = presentation.track.body
    at = int(np.searchsorted(times, 1.0))  # the breath's command
    assert body.mask[at, 187] and body.values[at, 187] == 1000


def test_a_table_naming_no_segment_or_a_vertex_outside_it_is_noted_and_dropped(
    tmp_path: Path,
) -> None:
    text = EXAMPLE.read_text(encoding="utf-8")
    text = text.replace('bodySceneGraphNodeName="Chest"', 'bodySceneGraphNodeName="Nobody"')
    text = text.replace(
        'vertexIds="4 5 6 7" bapCombinations="0 80000 160000"',
        'vertexIds="4 5 6 8" bapCombinations="0 80000 160000"',
    )
    broken = tmp_path / "broken.xmt"
    broken.write_text(text, encoding="utf-8")
    presentation = load_parts(scene=broken)
    assert presentation.body is not None and presentation.body.tables == []
    notes = " ".join(presentation.notes)
    assert "'Nobody', which is no body segment" in notes
    assert "moves vertex 8 of a mesh of 8 points" in notes
