"""The JavaScript FBA decoder (mp4fba/web/fba/) against ours: random tracks through our encoder
decode to the same .dec.txt in node, and damaged streams fail in both with the same bit."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.dectxt import format_dec_txt
from tests.test_fba_codec import tracks

REPO = Path(__file__).resolve().parents[1]
CLI = REPO / "mp4fba" / "web" / "fba" / "cli.js"


@pytest.fixture(scope="module")
def node() -> str:
    """The node executable (skips without one; CI has it)."""
    found = shutil.which("node")
    if found is None:
        if os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail("node is missing, and CI needs it for the JavaScript decoder")
        pytest.skip("the JavaScript decoder is tested with node, which is not installed")
    return found


def js_decode(node: str, paths: list[Path], bap_steps: str) -> dict[str, dict]:
    run = subprocess.run(
        [node, str(CLI), "--bap-steps", bap_steps, *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(run.stdout)


def python_result(data: bytes, name: str, bap_steps: str) -> dict:
    try:
        return {"dec_txt": format_dec_txt(decode(data, bap_steps=bap_steps), name)}
    except Mp4fbaError as error:
        return {"error": error.message, "bit": error.bit}


@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    tracks(),
    st.integers(0, 31),
    st.integers(0, 31),
    st.sampled_from(["reference", "tight"]),
    st.integers(0, 4),
    st.booleans(),
    st.sampled_from(["std", "visage"]),
    st.integers(0, 2**31),
)
def test_node_decodes_what_python_decodes(
    node, tmp_path, track, fap_quant, bap_quant, ranges, period, start_codes, table, seed
):
    s = EncoderSettings(
        fap_quant=fap_quant,
        bap_quant=bap_quant,
        ranges=ranges,
        intra_period=period,
        start_codes=start_codes,
        bap_steps=table,
    )
    data = encode(track, s)
    # the whole stream, a cut one and one with a flipped bit: the same answer from both
    cut = data[: max(4, seed % len(data))]
    flipped = bytearray(data)
    bit = 32 + seed % (len(data) * 8 - 32)
    flipped[bit >> 3] ^= 0x80 >> (bit & 7)
    variants = {"whole.fba": data, "cut.fba": cut, "flipped.fba": bytes(flipped)}
    paths = []
    for name, payload in variants.items():
        path = tmp_path / f"{seed}_{name}"
        path.write_bytes(payload)
        paths.append(path)
    results = js_decode(node, paths, table)
    for path, payload in zip(paths, variants.values()):
        js, py = results[str(path)], python_result(payload, path.name, table)
        if "dec_txt" in py:
            assert js == py, path.name
        else:
            assert (js["error"], js["bit"]) == (py["error"], py["bit"]), path.name
    assert results[str(paths[0])]["dec_txt"] == format_dec_txt(
        decode(data, bap_steps=table), paths[0].name
    )


def test_node_decodes_efficient_streams_as_python_does(node, tmp_path) -> None:
    """Skipped planes, unsent range lists and I frames without the frame rate (efficient)."""
    from mp4fba.animation import FaceTrack, Track
    from mp4fba.formats.bapfile import read_bap
    from mp4fba.formats.fapfile import read_fap
    from tests.conftest import shared_path

    face = FaceTrack.empty(90)
    face.mask[:, 0] = True
    face.viseme[:, :3] = np.repeat([[1, 2, 63], [3, 4, 0], [5, 6, 40]], 30, axis=0)
    tracks = {
        "visemes": Track(30.0, face=face),
        "eyes": read_fap(shared_path("data", "fap", "vreng_eyes.fap")),
        "yes": read_bap(shared_path("data", "bap", "vreng_yes.bap")),
    }
    paths = []
    for name, track in tracks.items():
        for q in (1, 31):
            data = encode(
                track,
                EncoderSettings(fap_quant=q, bap_quant=q, policy="efficient", intra_period=25),
            )
            path = tmp_path / f"{name}_{q}.fba"
            path.write_bytes(data)
            paths.append(path)
    assert any(f.skip for f in decode(paths[0].read_bytes()).frames)
    results = js_decode(node, paths, "std")
    for path in paths:
        assert results[str(path)] == python_result(path.read_bytes(), path.name, "std"), path.name
