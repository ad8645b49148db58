"""Output files appear whole or not at all: write to a temporary file, then rename.

Every failure to write becomes the project's error naming the file (`Mp4fbaError`), and the
places no file can go (a folder, a path under a file) are refused before anything is made.
Targets that are not regular files are written in place: the null device, a terminal, a named
pipe (``/dev/null``, ``/dev/stdout``); ``-`` is standard output. A command with several outputs
writes them with `write_outputs`: all of them or none.
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from mp4fba.errors import Mp4fbaError

STDOUT = "-"  # as an output path: standard output
# other names of standard output: written through the process's own handle, so that what the
# command prints after it does not land on top of it (opening them anew starts at byte 0)
STDOUT_NAMES = ("/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")

PathLike = str | os.PathLike[str]


def is_stdout(path: PathLike) -> bool:
    """True for the output name `-` and the other names of standard output."""
    name = os.fspath(path)
    return name == STDOUT or os.path.abspath(name) in STDOUT_NAMES


# names of a process's own open files: written in place, whatever they lead to
OPEN_FILE_NAMES = ("/dev/stdin", "/dev/stdout", "/dev/stderr", "/dev/fd/", "/proc/self/fd/")


def _written_in_place(target: Path) -> bool:
    """A target to open and write as it is, not to replace: a name of an open file of this
    process (/dev/stderr even when it leads to a regular file), or an existing target that is
    neither a regular file nor a folder (/dev/null, a terminal, a named pipe)."""
    name = os.path.abspath(target)
    if name in OPEN_FILE_NAMES or name.startswith(OPEN_FILE_NAMES[3:]):
        return True
    try:
        mode = target.stat().st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _cannot_write(path: PathLike, error: OSError) -> Mp4fbaError:
    reason = error.strerror or str(error)
    return Mp4fbaError(f"cannot write the output: {reason}", file=os.fspath(path))


def check_output_place(path: PathLike) -> None:
    """Refuse an output path no file can be written at: a folder, or a path under a file."""
    if is_stdout(path):
        return
    target = Path(path)
    if target.is_dir():
        raise Mp4fbaError("this is a folder: give a file name for the output", file=str(target))
    if _written_in_place(target):
        return
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if folder.exists() and not folder.is_dir():
        raise Mp4fbaError(f"cannot write here: {folder} is a file, not a folder", file=str(target))


def _same_place(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _one_place(a: str, b: str) -> bool:
    if is_stdout(a) or is_stdout(b):
        return is_stdout(a) and is_stdout(b)
    return _same_place(Path(a), Path(b))


def check_distinct(
    outputs: Iterable[PathLike | None], inputs: Iterable[PathLike | None] = ()
) -> None:
    """Refuse two outputs on one path, and an output that would overwrite an input."""
    seen: list[str] = []
    for output in outputs:
        if output is None or os.fspath(output) == os.devnull:
            continue
        name = os.fspath(output)
        for earlier in seen:
            if _one_place(earlier, name):
                raise Mp4fbaError(
                    f"two outputs on one path ({earlier} and {name}): give each its own", file=name
                )
        seen.append(name)
    for source in inputs:
        if source is None or is_stdout(source):
            continue
        for name in seen:
            if not is_stdout(name) and _same_place(Path(source), Path(name)):
                raise Mp4fbaError(
                    "the output would overwrite its own input: give another name", file=name
                )


def check_outputs(
    outputs: Iterable[PathLike | None], inputs: Iterable[PathLike | None] = ()
) -> None:
    """Before any work: every output has a place a file can go, no two share one, and none
    overwrites an input."""
    names = [output for output in outputs if output is not None]
    check_distinct(names, inputs)
    for name in names:
        check_output_place(name)


@contextlib.contextmanager
def atomic_output(path: PathLike, mode: str = "wb", **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file beside `path`; on success rename it to `path`, on error delete it.

    `-` gives standard output, and a device or named pipe is written in place. Any OSError
    becomes an `Mp4fbaError` naming `path` (a broken pipe stays what it is).
    """
    check_output_place(path)
    if is_stdout(path):
        with _stdout(mode, **kwargs) as handle:
            yield handle
        return
    target = Path(path)
    if target.is_symlink() and not _written_in_place(target):
        target = Path(os.path.realpath(target))  # replace the file the link names, not the link
    try:
        if _written_in_place(target):
            with open(target, mode, **kwargs) as handle:
                yield handle
            return
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    except BrokenPipeError:
        raise
    except OSError as error:
        raise _cannot_write(path, error) from None
    try:
        os.chmod(tmp, _default_file_mode())  # mkstemp makes 0600 files; outputs get the usual mode
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
        os.replace(tmp, target)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(error, OSError) and not isinstance(error, BrokenPipeError):
            raise _cannot_write(path, error) from None
        raise


@contextlib.contextmanager
def _stdout(mode: str, **kwargs: Any) -> Iterator[IO[Any]]:
    """Standard output as a binary or text handle, flushed and left open afterwards."""
    binary = sys.stdout.buffer
    if "b" in mode:
        yield binary
    else:
        text = io.TextIOWrapper(binary, write_through=True, **kwargs)
        try:
            yield text
        finally:
            text.detach()
    binary.flush()


def _default_file_mode() -> int:
    """0666 less the process umask, as open() would give a new file."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_bytes_atomic(path: PathLike, data: bytes) -> None:
    """Write `data` to `path` so that no partial file is ever left behind."""
    with atomic_output(path, "wb") as handle:
        handle.write(data)


def write_text_atomic(path: PathLike, text: str) -> None:
    """Write `text` (UTF-8, LF) to `path` so that no partial file is ever left behind."""
    with atomic_output(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write(text)


def write_outputs(
    files: Sequence[tuple[PathLike, bytes | str]], inputs: Iterable[PathLike | None] = ()
) -> None:
    """Write every file (text as UTF-8) or none: each goes to a temporary file first, and the
    renames happen only once all of them are written. Standard output comes last."""
    check_outputs([path for path, _ in files], inputs)
    with contextlib.ExitStack() as pending:
        for path, data in files:
            if not is_stdout(path):
                handle = pending.enter_context(atomic_output(path, "wb"))
                handle.write(data.encode("utf-8") if isinstance(data, str) else data)
    for path, data in files:
        if is_stdout(path):
            write_bytes_atomic(path, data.encode("utf-8") if isinstance(data, str) else data)
