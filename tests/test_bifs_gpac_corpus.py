"""BIFS against GPAC's own test corpus (`spec/bifs/gpac_corpus/`): every access unit of the
29 scenes encoded from its XMT-A source and compared with MP4Box's bytes, and GPAC's bytes
decoded back to the scene.

Scenes not yet coded are listed in `NOT_YET` with the reason; their tests are strict xfails,
so a scene that starts to pass must be taken off the list.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from bifs.check import check
from bifs.codec import decode_scene, encode_scene
from bifs.codec.nodes import qp_values
from bifs.scene import SceneDocument, SceneReplace, canonical
from bifs.xmt import read_xmt, read_xmt_file, write_xmt
from tests.conftest import shared_path

# (scene, number of BIFS AUs), as in the corpus MANIFEST.tsv
SCENES = {
    "f1_fap_mask_routes": 4,
    "f3_fit_quant_commands": 4,
    "f5_bap_mask_qp_replace": 4,
    "f7_usenames_face_body": 4,
    "ts_2D_shapes_all": 1,
    "ts_2D_texturing_gradients_text": 1,
    "ts_3D_lighting_fog": 1,
    "ts_3D_shapes_cone": 1,
    "ts_3D_shapes_nonlineardeformer": 1,
    "ts_3D_viewpoint_anim": 1,
    "ts_command_delete_index": 2,
    "ts_command_delete_route": 2,
    "ts_command_insert_index": 2,
    "ts_command_insert_nodedef": 2,
    "ts_command_multiple_replace_field": 2,
    "ts_command_node_delete_ex": 2,
    "ts_command_proto_insert": 2,
    "ts_command_quantification": 6,
    "ts_command_replace_index": 2,
    "ts_command_replace_node_null": 2,
    "ts_command_replace_scene": 2,
    "ts_command_route_add_children": 5,
    "ts_command_route_node_exposedfield": 4,
    "ts_externproto_forestgump": 1,
    "ts_linking_inline_od": 1,
    "ts_misc_hc_proto_events": 1,
    "ts_proto_route": 1,
    "ts_script_initialize": 1,
    "ts_storage": 1,
}

NOT_YET: dict[str, str] = {}
"""Scenes whose AUs are not yet GPAC's, with the reason (none left)."""


@cache
def _corpus(name: str) -> tuple[Path, dict[str, Any]]:
    folder = shared_path("spec", "bifs", "gpac_corpus", name)
    return folder, json.loads((folder / f"{name}.config.json").read_text())


def _gpac_units(name: str) -> list[tuple[float, bytes]]:
    folder, config = _corpus(name)
    return [
        (unit["cts_ms"] / 1000, (folder / unit["file"]).read_bytes())
        for unit in config["access_units"]
        if unit["stream"] == "bifs"
    ]


def _use_names(name: str) -> bool:
    return " -def" in _corpus(name)[1]["encode_command"]


def _source(name: str) -> SceneDocument:
    folder, _ = _corpus(name)
    return read_xmt_file(str(folder / f"{name}.xmt"))


def _oti(name: str) -> int:
    return int(_corpus(name)[1]["tracks"][0]["decoder_config"]["oti"])


@cache
def _encoded(name: str) -> list[bytes]:
    coded = encode_scene(_source(name), version=_oti(name), use_names=_use_names(name))
    return [data for _, data in coded.access_units]


def _params(per_au: bool) -> list[Any]:
    params = []
    for name, count in SCENES.items():
        marks = [pytest.mark.xfail(reason=NOT_YET[name], strict=True)] if name in NOT_YET else []
        if per_au:
            params += [
                pytest.param(name, index, marks=marks, id=f"{name}-au{index + 1}")
                for index in range(count)
            ]
        else:
            params.append(pytest.param(name, marks=marks, id=name))
    return params


@pytest.mark.shared
def test_the_corpus_is_the_one_the_manifest_lists() -> None:
    rows = shared_path("spec", "bifs", "gpac_corpus", "MANIFEST.tsv").read_text().splitlines()
    header = rows[0].split("\t")
    counts: dict[str, int] = {}
    for row in rows[1:]:
        cells = dict(zip(header, row.split("\t")))
        if cells["stream"] == "bifs":
            counts[cells["scene"]] = counts.get(cells["scene"], 0) + 1
    assert counts == SCENES
    assert set(NOT_YET) <= set(SCENES)


@pytest.mark.shared
@pytest.mark.parametrize(("name", "index"), _params(per_au=True))
def test_access_unit_is_gpacs_bytes(name: str, index: int) -> None:
    ours = _encoded(name)
    theirs = [data for _, data in _gpac_units(name)]
    assert len(ours) == len(theirs)
    assert ours[index] == theirs[index], (
        f"{name} AU {index + 1}: {len(ours[index])} bytes, GPAC {len(theirs[index])}"
    )


def quantiser_step(doc: SceneDocument) -> float:
    """The coarsest step of any quantiser a QuantizationParameter of `doc` switches on (0 when
    there is none): decoded values are within it of the source values."""
    step = 0.0
    for node in doc.nodes():
        if node.type.name != "QuantizationParameter":
            continue
        values = qp_values(node)
        for kind in (
            "position3D",
            "position2D",
            "drawOrder",
            "color",
            "textureCoordinate",
            "angle",
            "scale",
            "key",
            "size",
        ):
            if not values[f"{kind}Quant"]:
                continue
            low, high = values[f"{kind}Min"], values[f"{kind}Max"]
            span = (
                max(h - lo for h, lo in zip(high, low)) if isinstance(high, tuple) else high - low
            )
            if math.isfinite(span):
                step = max(step, span / ((1 << values[f"{kind}NbBits"]) - 1))
    return step


def close(a: Any, b: Any, tolerance: float) -> bool:
    """Canonical forms equal, floats within `tolerance`."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(close(x, y, tolerance) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or math.isclose(a, b, abs_tol=tolerance)
    return bool(a == b)


@pytest.mark.shared
@pytest.mark.parametrize("name", _params(per_au=False))
def test_gpac_bytes_decode_to_the_scene(name: str) -> None:
    _, config = _corpus(name)
    track = config["tracks"][0]
    units = _gpac_units(name)
    decoded = decode_scene(
        bytes.fromhex(track["decoder_specific_info_hex"]),
        units,
        object_type_indication=track["decoder_config"]["oti"],
    )
    source = _source(name)
    source.access_units = source.stream_units("bifs")
    names = _use_names(name)
    if names:  # MP4Box -def turns USENAMES on whatever the source says
        for command in source.access_units[0].commands:
            if isinstance(command, SceneReplace):
                command.use_names = True
    ours = canonical(decoded, header=False, names=names)
    theirs = canonical(source, header=False, names=names)
    assert close(ours, theirs, quantiser_step(source))
    again = encode_scene(decoded, version=track["decoder_config"]["oti"], use_names=names)
    assert again.access_units == units
    # and `scene decode`'s XMT-A of it checks clean and codes to GPAC's bytes again
    text = write_xmt(decoded)  # (the BIFS stream alone: its OD stream is not decoded here)
    assert [p for p in check(text, f"{name}.decoded.xmt") if p.rule != "OD links"] == []
    reread = encode_scene(read_xmt(text), version=track["decoder_config"]["oti"], use_names=names)
    assert reread.access_units == units


def _dump_path(name: str) -> Path:
    folder, _ = _corpus(name)
    return folder / f"{name}.mp4box_dump.xmt"


@pytest.mark.shared
@pytest.mark.parametrize("name", list(SCENES))
def test_gpacs_own_dump_and_the_source_check_clean(name: str) -> None:
    """GPAC's dialect of XMT-A (MP4Box -xmt) and the source both pass `check`, and both read
    back from our own XMT-A writer as the same scene (Script scenes too)."""
    for path in (_dump_path(name), _corpus(name)[0] / f"{name}.xmt"):
        assert check(path.read_bytes(), str(path)) == []
        doc = read_xmt_file(str(path))
        again = read_xmt(write_xmt(doc))
        assert canonical(again, names=True) == canonical(doc, names=True)


@pytest.mark.shared
@pytest.mark.parametrize("name", _params(per_au=False))
def test_gpacs_own_dump_codes_to_its_bytes(name: str) -> None:
    """The dump codes to GPAC's AUs (the corpus says each re-encodes to them with MP4Box)."""
    assert _corpus(name)[1]["dump_reencodes_to_same_aus"]
    doc = read_xmt_file(str(_dump_path(name)))
    coded = encode_scene(doc, version=_oti(name), use_names=_use_names(name))
    assert [data for _, data in coded.access_units] == [data for _, data in _gpac_units(name)]
