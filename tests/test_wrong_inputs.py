"""A file given to a command that reads another kind: the sentence says what the file looks
like (issue 12, wrong diagnoses), with its name, never a misreading of its bytes."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import shared_path

from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.systems.demux import read_mp4

NOT_MP4 = "this is not an MP4 file (which begins with a box such as ftyp): "


@pytest.mark.parametrize(
    "data, looks",
    [
        (b"\x00\x00\x01\xba" + bytes(40), "it looks like an FBA stream (.fba)"),
        (b"TTSI" + bytes(40), "it looks like a .ttsi speech file"),
        (b"<?xml version='1.0'?><XMT-A/>", "it looks like an XML document"),
        (b"2.1 count 25 200\n0 0 1\n", "it looks like a text file (.fap, .bap or .bvh)"),
        (bytes([0xF9, 0x34, 0x87, 0x85]) * 20, "its first bytes (F9 34 87 85) begin none of them"),
        (b"", "the file is empty"),
    ],
)
def test_the_mp4_reader_says_what_a_file_looks_like_instead(data: bytes, looks: str) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        read_mp4(data)
    assert caught.value.message == (looks if not data else NOT_MP4 + looks)
    assert caught.value.byte == 0


def test_an_mp4_beginning_with_another_box_is_still_read_and_box_types_print_escaped() -> None:
    stream = shared_path("refstreams", "vreng_hi__bq01.fba").read_bytes()
    with pytest.raises(Mp4fbaError, match="no 'moov' box"):
        read_mp4(b"\x00\x00\x00\x10styp" + bytes(8) + b"\x00\x00\x00\x08free")
    with pytest.raises(Mp4fbaError) as caught:  # a box whose type has a newline in it
        read_mp4(b"\x00\x00\x00\x08free" + b"\x00\x10\x00\x00ag\ne" + stream[:8])
    assert "box 'ag\\x0ae' claims" in caught.value.message and "\n" not in str(caught.value)


def test_render_demux_info_and_check_name_the_kind_they_were_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stream = shared_path("refstreams", "vreng_hi__bq01.fba")
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    assert main(["demux", str(stream), "-d", str(tmp_path / "out")]) == 1
    assert f"{stream}, byte 0: {NOT_MP4}it looks like an FBA stream" in capsys.readouterr().err
    assert main(["render", str(stream), "-o", str(tmp_path / "x.mp4")]) == 1
    assert "it looks like an FBA stream" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.mp4").exists()
    fap = shared_path("data", "fap", "xface_joy.fap")
    assert main(["info", str(fap)]) == 1
    assert "it looks like a text file (.fap, .bap or .bvh)" in capsys.readouterr().err
    assert main(["info", str(empty)]) == 1
    assert f"{empty}, byte 0: the file is empty" in capsys.readouterr().err
    assert main(["check", str(empty), str(stream)]) == 2
    out = capsys.readouterr().out
    assert f"{empty}: cannot be checked: the file is empty" in out and f"{stream}: OK" in out


@pytest.mark.parametrize("command", ["plot", "compare"])
def test_plot_and_compare_read_a_bad_fba_or_mp4_as_its_name_says(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    """Not "name it .fap or .bap": the file is named .fba (.mp4) and its reader says why not."""
    fap = shared_path("data", "fap", "xface_joy.fap")
    for name, says in (
        ("bad.fba", "bit 0 (byte 0, bit 0): the stream starts with 0x67617262"),
        ("bad.mp4", f"byte 0: {NOT_MP4}it looks like a text file"),
    ):
        bad = tmp_path / name
        bad.write_bytes(b"garbage\n")
        args = (
            [str(bad), "-o", str(tmp_path / "p.png")] if command == "plot" else [str(fap), str(bad)]
        )
        assert main([command, *args]) == 1
        err = capsys.readouterr().err
        assert f"{bad}, {says}" in err and ".fap or .bap" not in err, err


def test_a_scene_reader_given_a_stream_says_what_it_is(tmp_path: Path) -> None:
    from bifs.xmt import read_xmt

    stream = shared_path("refstreams", "vreng_hi__bq01.fba").read_bytes()
    with pytest.raises(Mp4fbaError) as caught:  # was "not well-formed XML: Document is empty"
        read_xmt(stream, "s.fba")
    assert caught.value.message.endswith("it looks like an FBA stream (.fba)")
    assert caught.value.file == "s.fba" and caught.value.byte == 0
    with pytest.raises(Mp4fbaError, match="the document is empty"):
        read_xmt(b"  \n", "empty.xmt")
    bom = b"\xef\xbb\xbf<XMT-A><Body><Replace><Scene><Group/></Scene></Replace></Body></XMT-A>"
    assert read_xmt(bom, "bom.xmt") is not None  # a byte order mark before '<' is fine


def test_the_fba_decoder_names_the_file_and_what_it_looks_like(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mp4fba.fba import decode

    with pytest.raises(Mp4fbaError) as caught:
        decode(b"TTSI" + bytes(40), name="s.ttsi")
    error = caught.value
    assert error.bit == 0
    assert error.message.endswith("0x000001BA: it looks like a .ttsi speech file")
    with pytest.raises(Mp4fbaError) as caught:  # bytes of no kind we know: no guess
        decode(bytes([0xF9, 0x34, 0x87, 0x85]) * 20, name="x.fba")
    assert caught.value.message.endswith("fba_object_start_code 0x000001BA")
    ttsi = tmp_path / "s.ttsi"
    ttsi.write_bytes(b"TTSI" + bytes(40))
    assert main(["render", "--fba", str(ttsi), "-o", str(tmp_path / "x.mp4")]) == 1
    assert f"{ttsi}, bit 0" in capsys.readouterr().err  # the place names the file
    for command in (["compare", str(ttsi), str(ttsi)], ["plot", str(ttsi), "-o", "x.png"]):
        assert main(command) == 1
        err = capsys.readouterr().err
        assert "looks like a .ttsi speech file" in err and ".fap or .bap" not in err, err
