"""Output failures in one place (mp4fba.outputs) and the everyday mistakes at a shell: every
one is a sentence naming the file, nothing half-written is left, devices and pipes are
written in place, `-` is standard output, and a command's outputs appear all or none."""

from __future__ import annotations

import errno
import os
import stat
import threading
from pathlib import Path

import pytest

from mp4fba.cli import main
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.formats.fapfile import read_fap
from mp4fba.outputs import (
    atomic_output,
    check_distinct,
    write_bytes_atomic,
    write_outputs,
)
from mp4fba.systems.sources import mux_files

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FAP = EXAMPLES / "xface_joy.fap"
SCENE = EXAMPLES / "face_fdp.xmt"


@pytest.fixture(scope="module")
def stream(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An .fba stream of the bundled face animation, made by library calls."""
    path = tmp_path_factory.mktemp("fba") / "joy.fba"
    path.write_bytes(encode(read_fap(FAP), EncoderSettings(start_codes=True)))
    return path


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    """A regular file, to put outputs 'under'."""
    path = tmp_path / "plain.txt"
    path.write_text("a file, not a folder\n")
    return path


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> str:
    """Run the CLI; it must exit 1 with one sentence (no traceback) holding `words`
    (`check` exits 2 for an input it cannot read and says so among its results, on stdout, as
    its --help says)."""
    assert main(argv) == (2 if argv[0] == "check" else 1)
    captured = capsys.readouterr()
    err = captured.out if argv[0] == "check" else captured.err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for word in words:
        assert word in err, err
    return err


# --- the writer ------------------------------------------------------------------------------


def test_a_path_under_a_file_is_one_sentence(a_file: Path) -> None:
    with pytest.raises(Mp4fbaError, match="is a file, not a folder") as caught:
        write_bytes_atomic(a_file / "x.fap", b"data")
    assert caught.value.file == str(a_file / "x.fap")


def test_a_folder_as_output_is_refused(tmp_path: Path) -> None:
    with pytest.raises(Mp4fbaError, match="folder") as caught:
        write_bytes_atomic(tmp_path, b"data")
    assert caught.value.file == str(tmp_path)


def test_an_unwritable_place_is_one_sentence() -> None:
    with pytest.raises(Mp4fbaError, match="cannot write the output") as caught:
        write_bytes_atomic("/proc/x.fba", b"data")
    assert caught.value.file == "/proc/x.fba"


def test_an_os_error_while_writing_names_the_file_and_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "out.fba"
    with (
        pytest.raises(Mp4fbaError, match="No space left") as caught,
        atomic_output(target) as handle,
    ):
        handle.write(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert caught.value.file == str(target)
    assert not target.exists() and _leftovers(tmp_path) == []


def test_dev_null_is_written_in_place() -> None:
    write_bytes_atomic(os.devnull, b"nothing")
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_a_named_pipe_is_written_in_place(tmp_path: Path) -> None:
    pipe = tmp_path / "pipe"
    os.mkfifo(pipe)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(pipe.read_bytes()))
    reader.start()
    write_bytes_atomic(pipe, b"through the pipe")
    reader.join(timeout=10)
    assert got == [b"through the pipe"]
    assert stat.S_ISFIFO(os.stat(pipe).st_mode)


@pytest.mark.parametrize("name", ["-", "/dev/stdout"])
def test_standard_output_by_name(name: str, capsysbinary: pytest.CaptureFixture[bytes]) -> None:
    write_bytes_atomic(name, b"\x00\x00\x01\xba")
    assert capsysbinary.readouterr().out == b"\x00\x00\x01\xba"
    assert os.path.islink("/dev/stdout") or not os.path.isfile("/dev/stdout")


def test_a_link_keeps_being_a_link(tmp_path: Path) -> None:
    real = tmp_path / "real.fba"
    real.write_bytes(b"old")
    link = tmp_path / "link.fba"
    link.symlink_to(real)
    write_bytes_atomic(link, b"new")
    assert link.is_symlink() and real.read_bytes() == b"new"


def test_outputs_appear_all_or_none(tmp_path: Path, a_file: Path) -> None:
    first = tmp_path / "first.fap"
    with pytest.raises(Mp4fbaError, match="not a folder"):
        write_outputs([(first, "text"), (a_file / "second.bap", b"bytes")])
    assert not first.exists() and _leftovers(tmp_path) == []
    write_outputs([(first, "text"), (tmp_path / "sub" / "second.bap", b"bytes")])
    assert (
        first.read_text() == "text" and (tmp_path / "sub" / "second.bap").read_bytes() == b"bytes"
    )


def test_two_outputs_on_one_path_and_an_output_over_its_input(tmp_path: Path) -> None:
    with pytest.raises(Mp4fbaError, match="two outputs on one path"):
        check_distinct([tmp_path / "o.fap", tmp_path / "." / "o.fap"])
    with pytest.raises(Mp4fbaError, match="two outputs on one path"):
        check_distinct(["-", "/dev/stdout"])
    source = tmp_path / "same.fap"
    source.write_text("x")
    with pytest.raises(Mp4fbaError, match="overwrite its own input"):
        check_distinct([source], [tmp_path / "same.fap"])
    check_distinct([os.devnull, os.devnull, tmp_path / "a", tmp_path / "b"], [source])


# --- the commands ----------------------------------------------------------------------------


def test_decode_output_under_a_file(
    stream: Path, a_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["decode", str(stream), "--fap", str(a_file / "x.fap")], capsys, "not a folder")


def test_decode_outputs_all_or_none(
    stream: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fap = tmp_path / "a.fap"
    _fails(["decode", str(stream), "--fap", str(fap), "--dec-txt", str(tmp_path)], capsys, "folder")
    assert not fap.exists()
    _fails(
        ["decode", str(stream), "--fap", str(fap), "--bap", str(fap)],
        capsys,
        "two outputs on one path",
    )


def test_a_folder_as_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (
        ["decode", str(tmp_path), "--fap", str(tmp_path / "x.fap")],
        ["info", str(tmp_path)],
        ["check", str(tmp_path)],
        ["scene", "encode", str(tmp_path), "-o", str(tmp_path / "x.bifs")],
        ["scene", "decode", str(tmp_path), "-o", str(tmp_path / "x.xmt")],
        ["bvh", str(tmp_path), "-o", str(tmp_path / "x.bap")],
        ["mux", "--fba", str(tmp_path), "-o", str(tmp_path / "x.mp4")],
        ["plot", str(tmp_path), "-o", str(tmp_path / "x.png")],
    ):
        _fails(argv, capsys, "folder")


def test_encode_refuses_to_overwrite_its_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    same = tmp_path / "same.fap"
    same.write_bytes(FAP.read_bytes())
    _fails(["encode", str(same), "-o", str(same)], capsys, "overwrite its own input")
    assert same.read_bytes() == FAP.read_bytes()


def test_encode_to_a_folder_an_unwritable_place_and_dev_null(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["encode", str(FAP), "-o", str(tmp_path)], capsys, "folder")
    _fails(["encode", str(FAP), "-o", "/proc/x.fba"], capsys, "cannot write the output")
    assert main(["encode", str(FAP), "-o", os.devnull]) == 0
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_encode_to_standard_output(
    stream: Path, capsysbinary: pytest.CaptureFixture[bytes]
) -> None:
    assert main(["encode", str(FAP), "-o", "-", "--start-codes", "--policy", "reference"]) == 0
    captured = capsysbinary.readouterr()
    assert captured.out == stream.read_bytes()
    assert b"bytes, 108 frames" in captured.err  # the report goes to stderr


def test_encode_into_a_named_pipe(stream: Path, tmp_path: Path) -> None:
    pipe = tmp_path / "pipe.fba"
    os.mkfifo(pipe)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(pipe.read_bytes()))
    reader.start()
    assert (
        main(["encode", str(FAP), "-o", str(pipe), "--start-codes", "--policy", "reference"]) == 0
    )
    reader.join(timeout=10)
    assert got == [stream.read_bytes()] and stat.S_ISFIFO(os.stat(pipe).st_mode)


def test_mux_output_mistakes(
    stream: Path, a_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["mux", "--fba", str(stream), "-o", str(a_file / "x.mp4")], capsys, "not a folder")
    _fails(["mux", "--fba", str(stream), "-o", str(tmp_path)], capsys, "folder")
    _fails(["mux", "--fba", str(stream), "-o", str(stream)], capsys, "overwrite its own input")


def test_mux_to_standard_output(
    stream: Path, tmp_path: Path, capsysbinary: pytest.CaptureFixture[bytes]
) -> None:
    file = tmp_path / "x.mp4"
    mux_files(file, fba=stream)
    assert main(["mux", "--fba", str(stream), "-o", "-"]) == 0
    assert capsysbinary.readouterr().out == file.read_bytes()


def test_scene_encode_outputs_all_or_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bifs = tmp_path / "a.bifs"
    _fails(
        ["scene", "encode", str(SCENE), "-o", str(bifs), "--config", str(tmp_path)],
        capsys,
        "folder",
    )
    assert not bifs.exists()


def test_demux_with_a_blocked_tracks_json(
    stream: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mp4 = tmp_path / "x.mp4"
    mux_files(mp4, fba=stream)
    out = tmp_path / "streams"
    (out / "tracks.json").mkdir(parents=True)
    _fails(["demux", str(mp4), "-d", str(out)], capsys, "folder")
    assert sorted(p.name for p in out.iterdir()) == ["tracks.json"]


def test_avatar_into_a_file(a_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _fails(["avatar", "-o", str(a_file)], capsys, "not a folder")


def test_speak_output_mistakes_before_any_speech(
    tmp_path: Path, a_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # refused before espeak-ng is asked for anything: no synthesis needed for these
    same = str(tmp_path / "x")
    _fails(["speak", "Hello.", "-o", same, "--wav", same], capsys, "two outputs on one path")
    fba = tmp_path / "a.fba"
    _fails(
        [
            "speak",
            "Hello.",
            "-o",
            str(fba),
            "--fap",
            str(tmp_path / "a.fap"),
            "--wav",
            str(tmp_path),
        ],
        capsys,
        "folder",
    )
    _fails(["speak", "--text-file", str(tmp_path), "-o", str(fba)], capsys, "folder")
    assert not fba.exists()


def test_render_refuses_outputs_it_could_not_all_write(
    stream: Path, tmp_path: Path, a_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video = tmp_path / "a.mp4"
    _fails(
        ["render", "--fba", str(stream), "-o", str(video), "--sheet", str(tmp_path)],
        capsys,
        "folder",
    )
    _fails(
        ["render", "--fba", str(stream), "-o", str(video), "--frames", str(a_file)],
        capsys,
        "not a folder",
    )
    _fails(["render", "--fba", str(stream), "-o", "-"], capsys, "standard output")
    assert not video.exists()


def test_bvh_and_plot_output_mistakes(
    tmp_path: Path, a_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bvh = tmp_path / "take.bvh"  # refused before it is read: its content does not matter
    bvh.write_text("HIERARCHY\n")
    _fails(["bvh", str(bvh), "-o", str(tmp_path)], capsys, "folder")
    _fails(["bvh", str(bvh), "-o", str(bvh)], capsys, "overwrite its own input")
    _fails(["plot", str(FAP), "-o", str(tmp_path)], capsys, "folder")
    _fails(["plot", str(FAP), "-o", str(a_file / "x.png")], capsys, "not a folder")


def test_decode_to_files_is_a_library_call(stream: Path, tmp_path: Path) -> None:
    from mp4fba.fba.files import decode_to_files

    fap, listing = tmp_path / "joy.fap", tmp_path / "joy.dec.txt"
    decoded, written = decode_to_files(stream, fap=fap, dec_txt=listing)
    assert written == [fap, listing] and len(decoded.frames) == 108
    assert read_fap(fap).n_frames == 108 and listing.read_text().startswith("#")
    with pytest.raises(Mp4fbaError, match="no BAPs"):
        decode_to_files(stream, fap=tmp_path / "again.fap", bap=tmp_path / "x.bap")
    assert not (tmp_path / "again.fap").exists()


def test_which_targets_are_written_in_place(tmp_path: Path) -> None:
    from mp4fba.outputs import _written_in_place

    assert _written_in_place(Path("/dev/stderr")) and _written_in_place(Path("/dev/fd/2"))
    assert _written_in_place(Path(os.devnull))
    assert not _written_in_place(tmp_path / "new.fba")
    assert not _written_in_place(Path("/dev/shm/mp4fba-none.fba"))


def test_decode_to_standard_output(
    stream: Path, capsysbinary: pytest.CaptureFixture[bytes]
) -> None:
    assert main(["decode", str(stream), "--fap", "-"]) == 0
    captured = capsysbinary.readouterr()
    assert captured.out.startswith(b"2.1 ") and b"wrote -" in captured.err


@pytest.mark.usefixtures("needs_espeak")
def test_speak_writes_its_stream_to_standard_output(
    tmp_path: Path, capsysbinary: pytest.CaptureFixture[bytes]
) -> None:
    assert main(["speak", "Hello.", "-o", "-", "--fap", str(tmp_path / "hello.fap")]) == 0
    captured = capsysbinary.readouterr()
    assert captured.out.startswith(b"\x00\x00\x01\xba") and b"wrote -" in captured.err
    assert read_fap(tmp_path / "hello.fap").n_frames > 0


def test_plot_to_standard_output(capsysbinary: pytest.CaptureFixture[bytes]) -> None:
    from tests.conftest import need_module

    need_module("matplotlib")
    assert main(["plot", str(FAP), "-o", "-"]) == 0
    captured = capsysbinary.readouterr()
    assert captured.out.startswith(b"\x89PNG") and b"parameters" in captured.err


def test_render_refuses_an_empty_frame_size(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["render", "x.mp4", "-o", "y.mp4", "--size", "0x0"])
    assert "width and height must be 16 to 8192 pixels" in capsys.readouterr().err
