"""Every reference stream decodes to its .dec.txt, and its input encodes to the same bytes."""

from __future__ import annotations

import hashlib
import shlex
from pathlib import Path

import pytest
from conftest import SHARED, shared_path

from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.dectxt import format_dec_txt
from mp4fba.formats.bapfile import read_bap
from mp4fba.formats.fapfile import read_fap


def manifest_rows() -> list[dict[str, str]]:
    path = SHARED / "refstreams" / "MANIFEST.tsv"
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    names = lines[0].split("\t")
    return [dict(zip(names, line.split("\t"))) for line in lines[1:] if line.strip()]


ROWS = manifest_rows()
OK_ROWS = [r for r in ROWS if r["status"].startswith("OK")]
FAILED_ROWS = [r for r in ROWS if r["status"].startswith("ENCODE_FAILED")]


def settings_of(row: dict[str, str]) -> EncoderSettings:
    """fbaref's options as EncoderSettings; fbaref's default BAP table is visage."""
    settings = EncoderSettings(bap_steps="visage")
    args = shlex.split(row["params"])
    for option, value in zip(args[::2], args[1::2]):
        if option == "--fap-quant":
            settings.fap_quant = int(value)
        elif option == "--bap-quant":
            settings.bap_quant = int(value)
        elif option == "--bqp":
            settings.bap_steps = value
        elif option == "--ifreq":
            settings.intra_period = int(value)
        elif option == "--frame-rate":
            settings.frame_rate = int(value)
        elif option == "--frame-seconds":
            settings.seconds = int(value)
        elif option == "--freq-offset":
            settings.frequency_offset = int(value)
        else:
            raise AssertionError(f"unknown fbaref option {option}")
    return settings


def read_input(row: dict[str, str]):
    paths = [shared_path("refstreams", p) for p in row["input_file"].split("+")]
    tracks = [read_fap(p) if p.suffix == ".fap" else read_bap(p) for p in paths]
    assert len(tracks) == 1, "combined inputs are not in the shared set yet"
    return tracks[0]


def table_of(row: dict[str, str]) -> str:
    return "std" if row["bqp_table"] == "std" else "visage"


def test_manifest_is_there():
    shared_path("refstreams", "MANIFEST.tsv")
    assert len(OK_ROWS) >= 31 and len(FAILED_ROWS) >= 2


@pytest.mark.shared
@pytest.mark.parametrize("row", OK_ROWS, ids=[r["output_file"] for r in OK_ROWS])
def test_decodes_to_its_dec_txt(row):
    data = shared_path("refstreams", row["output_file"]).read_bytes()
    expected = shared_path("refstreams", row["decoded_output_file"]).read_text()
    decoded = decode(data, bap_steps=table_of(row))
    assert format_dec_txt(decoded, row["output_file"]) == expected
    assert len(decoded.frames) == int(row["frames"])
    assert sum(f.is_intra for f in decoded.frames) == int(row["intra_frames"])


@pytest.mark.shared
@pytest.mark.parametrize("row", OK_ROWS, ids=[r["output_file"] for r in OK_ROWS])
def test_encodes_to_the_same_bytes(row):
    data = encode(read_input(row), settings_of(row))
    assert len(data) == int(row["bytes"])
    assert hashlib.sha256(data).hexdigest() == row["sha256"]


@pytest.mark.shared
@pytest.mark.parametrize(
    "row", FAILED_ROWS, ids=[r["input_file"] + " " + r["params"] for r in FAILED_ROWS]
)
def test_failed_rows_fail_with_a_clear_error(row):
    settings = settings_of(row)
    with pytest.raises(Mp4fbaError) as error:
        encode(read_input(row), settings)
    message = str(error.value)
    # fbaref names the parameter 0-based ("#31" is BAP 32)
    index = int(row["status"].split("Parameter #")[1].split(":")[0])
    assert f"BAP {index + 1} (" in message
    assert "frame 0" in message
    assert "the smallest bap_quant that holds every value of this track is 1" in message
    # and that advice is right
    settings.bap_quant = 1
    encode(read_input(row), settings)


def test_vreng_eyes_frame_zero_layout():
    """The worked example of refstreams/README.md §3.14, field by field."""
    data = shared_path("refstreams", "vreng_eyes__fq04.fba").read_bytes()
    bits = "".join(f"{b:08b}" for b in data)
    assert bits[32:51] == "1" + "01" + "1" + f"{2:08b}" + "0000" + "0" + "0" + "0"
    assert bits[51:56] == "00100"
    assert bits[62:77] == "1" + "01" + "111111110000"
    assert bits[104:336] == "1" * 232
    decoded = decode(data)
    assert [f.bit_offset for f in decoded.frames[:1]] == [32]
    assert bits[decoded.frames[1].bit_offset : decoded.frames[1].bit_offset + 4] == "0010"


def test_stream_with_a_stuffed_bit_is_read(tmp_path: Path):
    """xface_joy__fq31 holds one stuffed '1' after 22 zeros (README §6)."""
    data = shared_path("refstreams", "xface_joy__fq31.fba").read_bytes()
    assert len(decode(data).frames) == 108
