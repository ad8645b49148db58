"""The layout the ASCII .fap and .bap files share: header line, then mask/data line pairs.

Reading rules (the reference encoder's, made strict where fbaref only warns; see
docs/decisions.md): a line holding only whitespace, or whose first other character is ``#``, is
skipped; LF and CRLF read the same; tokens are separated by whitespace. The first kept line is
the header ``version name fps nframes``, the name being whatever lies between the version and
the last two tokens. Then each frame is a mask line (0/1 tokens) and a data line (the frame
number, then the values of the set mask bits). Values are decimal numbers rounded to the nearest
integer, halves away from zero.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.textlines import ordered_lines

MAX_FILE_BYTES = 1 << 29  # 512 MiB: larger animation files are refused before they are read
VALUE_LIMIT = (1 << 31) - 1  # values are C longs in every known reader; beyond is nonsense
FRAME_NUMBER_LIMIT = (1 << 63) - 1
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+\Z", re.ASCII)
_TOKEN = re.compile(r"\S+")
_MASK_TOKENS = frozenset({"0", "1"})

PathOrText = str | bytes | os.PathLike[str]


@dataclass
class ParsedFile:
    """A .fap/.bap file read: the track, its header fields and the warnings of lenient rules."""

    track: Track
    version: str
    header_frames: int
    mask_length: int
    warnings: list[Mp4fbaError] = field(default_factory=list)


@dataclass(frozen=True)
class Header:
    """The header line ``version name fps nframes``."""

    version: str
    name: str
    fps: float
    frame_count: int
    line: int


@dataclass
class Source:
    """The text of an input and the name its errors carry."""

    text: str
    display: str
    warnings: list[Mp4fbaError] = field(default_factory=list)

    def error(
        self, message: str, line: int | None = None, column: int | None = None
    ) -> Mp4fbaError:
        """An error at `line` (1-based) and `column` of this input."""
        return Mp4fbaError(message, file=self.display, line=line, column=column)

    def warn(self, message: str, line: int | None = None) -> None:
        """Record a warning for a lenient rule."""
        self.warnings.append(self.error(message, line))


def _decode(data: bytes, source_name: str) -> tuple[str, list[Mp4fbaError]]:
    try:
        return data.decode("utf-8-sig"), []
    except UnicodeDecodeError as error:
        warning = Mp4fbaError(
            f"the file is not UTF-8 (byte {error.start}); read as Latin-1",
            file=source_name,
            byte=error.start,
        )
        return data.decode("latin-1"), [warning]


def load_source(path_or_text: PathOrText, name: str | None, default_name: str) -> Source:
    """The text to read: bytes, a str holding a line break (or blank) as text, else a path."""
    if isinstance(path_or_text, bytes):
        display = name or default_name
        text, warnings = _decode(path_or_text, display)
        return Source(text, display, warnings)
    if isinstance(path_or_text, str) and (
        not path_or_text.strip() or "\n" in path_or_text or "\r" in path_or_text
    ):
        return Source(path_or_text, name or default_name)
    if not isinstance(path_or_text, (str, os.PathLike)):
        raise Mp4fbaError(f"cannot read an animation from a {type(path_or_text).__name__}")
    path = Path(path_or_text)
    display = name or str(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise Mp4fbaError(
                f"the file is {size} bytes, more than the {MAX_FILE_BYTES} an "
                "animation file may have",
                file=display,
            )
        data = path.read_bytes()
    except OSError as error:
        reason = error.strerror or error
        raise Mp4fbaError(f"cannot read the file: {reason}", file=display) from None
    text, warnings = _decode(data, display)
    return Source(text, display, warnings)


def kept_lines(text: str) -> Iterator[tuple[int, str]]:
    """(1-based line number, line) for every line that is neither blank nor a `#` comment."""
    for number, line in enumerate(text.split("\n"), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            yield number, line


def column_of(line: str, index: int) -> int:
    """The 1-based column where token `index` of `line` starts."""
    for k, match in enumerate(_TOKEN.finditer(line)):
        if k == index:
            return match.start() + 1
    return len(line) + 1


def _integer(token: str, limit: int) -> int | None:
    """`token` as an integer of at most `limit` in magnitude, or None."""
    if len(token) > 24 or _INTEGER.match(token) is None:
        return None
    number = int(token)
    return number if abs(number) <= limit else None


def _number(token: str) -> float | None:
    if _DECIMAL.match(token) is None:
        return None
    return float(token)


def parse_header(source: Source, line_no: int, line: str, what: str) -> Header:
    """The header line, with fps and the frame count taken from its last two tokens."""
    matches = list(_TOKEN.finditer(line))
    if len(matches) < 3:
        raise source.error(
            f"the {what} header must be 'version name fps nframes', but this line "
            f"has {len(matches)} token(s)",
            line_no,
            1,
        )
    version, fps_token, count_token = matches[0].group(), matches[-2].group(), matches[-1].group()
    if _number(version) is None:
        raise source.error(
            f"the {what} header starts with the version number (e.g. 2.1), not {version!r}",
            line_no,
            1,
        )
    fps = _number(fps_token)
    if fps is None or not math.isfinite(fps) or fps <= 0:
        raise source.error(
            f"the second-to-last header token is the frame rate, a positive "
            f"number, not {fps_token!r}",
            line_no,
            matches[-2].start() + 1,
        )
    frame_count = _integer(count_token, FRAME_NUMBER_LIMIT)
    if frame_count is None or frame_count < 0:
        raise source.error(
            f"the last header token is the number of frames, a non-negative "
            f"integer, not {count_token!r}",
            line_no,
            matches[-1].start() + 1,
        )
    name = line[matches[0].end() : matches[-2].start()].strip()
    return Header(version, name, fps, frame_count, line_no)


def parse_mask(
    source: Source,
    line_no: int,
    line: str,
    tokens: list[str],
    lengths: tuple[int, ...],
    what: str,
    first_length: int | None = None,
) -> np.ndarray:
    """A mask line of 0/1 tokens whose count is one of `lengths`, and `first_length` (the
    first mask line's count) when given: all mask lines of a file have one length."""
    if len(tokens) not in lengths:
        expected = " or ".join(map(str, lengths))
        raise source.error(
            f"a {what} mask line has {expected} values (0 or 1), this one has {len(tokens)}",
            line_no,
            1,
        )
    if not _MASK_TOKENS.issuperset(tokens):
        index = next(i for i, token in enumerate(tokens) if token not in _MASK_TOKENS)
        raise source.error(
            f"{what} mask value {index + 1} must be 0 or 1, not {tokens[index]!r}",
            line_no,
            column_of(line, index),
        )
    if first_length is not None and len(tokens) != first_length:
        raise source.error(
            f"this {what} mask line has {len(tokens)} values, the first one had {first_length}",
            line_no,
            1,
        )
    return np.array([token == "1" for token in tokens], dtype=bool)


def round_half_away(value: float) -> int:
    """`value` rounded to the nearest integer, halves away from zero (C lround)."""
    magnitude = abs(value)
    whole = math.floor(magnitude)
    if magnitude - whole >= 0.5:
        whole += 1
    return -whole if value < 0 else whole


def _value(source: Source, line_no: int, line: str, index: int, token: str) -> int:
    number = _number(token)
    if number is None:
        raise source.error(
            f"value {index} of the data line must be a number, not {token!r}",
            line_no,
            column_of(line, index),
        )
    if not abs(number) <= VALUE_LIMIT + 0.5:
        raise source.error(
            f"value {index} of the data line ({token}) is outside the range ±{VALUE_LIMIT}",
            line_no,
            column_of(line, index),
        )
    result = round_half_away(number)
    if abs(result) > VALUE_LIMIT:
        raise source.error(
            f"value {index} of the data line ({token}) is outside the range ±{VALUE_LIMIT}",
            line_no,
            column_of(line, index),
        )
    return result


def parse_data(
    source: Source, line_no: int, line: str, tokens: list[str], expected: int, expectation: str
) -> tuple[int, list[int]]:
    """The frame number and the `expected` values of a data line."""
    frame_token = tokens[0]
    frame_number = _integer(frame_token, FRAME_NUMBER_LIMIT)
    if frame_number is None:
        raise source.error(
            f"a data line starts with the frame number, an integer, not {frame_token!r}",
            line_no,
            column_of(line, 0),
        )
    found = len(tokens) - 1
    if found != expected:
        raise source.error(
            f"the data line has {found} value(s) after the frame number, but the "
            f"mask line above asks for {expected} ({expectation})",
            line_no,
            column_of(line, min(len(tokens), expected + 1)),
        )
    values: list[int] | None = None
    if line.isascii() and "_" not in line:
        try:
            values = [int(token) for token in tokens[1:]]
        except ValueError:
            values = None
        if values is not None and values and max(map(abs, values)) > VALUE_LIMIT:
            values = None
    if values is None:
        values = [
            _value(source, line_no, line, index, token)
            for index, token in enumerate(tokens[1:], start=1)
        ]
    return frame_number, values


def check_version(
    source: Source, header: Header, known: tuple[str, ...], what: str, consequence: str
) -> None:
    """Warn when the header's version is none of `known`; `consequence` says how it is read."""
    if header.version not in known:
        source.warn(
            f"{what} file version {header.version} is none of {', '.join(known)}; {consequence}",
            header.line,
        )


def frame_pairs(source: Source, what: str) -> tuple[Header, list[tuple[int, str, int, str]]]:
    """The header and (mask line no., mask line, data line no., data line) for every frame."""
    lines = list(kept_lines(source.text))
    if not lines:
        raise source.error(
            f"the {what} file is empty: it needs a header line 'version name fps nframes'"
        )
    header = parse_header(source, lines[0][0], lines[0][1], what)
    body = lines[1:]
    if len(body) % 2:
        line_no, _ = body[-1]
        raise source.error(
            f"the file ends after a mask line: the data line of frame {len(body) // 2} is missing",
            line_no,
        )
    pairs = [
        (body[k][0], body[k][1], body[k + 1][0], body[k + 1][1]) for k in range(0, len(body), 2)
    ]
    if header.frame_count != len(pairs):
        source.warn(
            f"the header announces {header.frame_count} frames, the file holds {len(pairs)}",
            header.line,
        )
    return header, pairs


def warn_frame_gaps(source: Source, frame_numbers: np.ndarray, data_lines: list[int]) -> None:
    """Warn once when frame numbers do not count up by one: frames are coded one per period in
    file order, so a gap (or a repeat) does not delay or drop anything."""
    if len(frame_numbers) < 2:
        return
    before, after = frame_numbers[:-1], frame_numbers[1:]
    jumps = np.flatnonzero(after != before + 1)  # at the largest number, + 1 wraps: a jump too
    if not jumps.size:
        return
    first = int(jumps[0])
    source.warn(
        f"the frame numbers go from {frame_numbers[first]} to {frame_numbers[first + 1]}"
        f"{f' ({jumps.size} such places)' if jumps.size > 1 else ''}; frames are played "
        "one per frame period in file order, whatever their numbers",
        data_lines[first + 1],
    )


def format_number(value: float) -> str:
    """A frame rate as the shortest text that reads back to the same float."""
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def header_line(version: str, name: str, fps: float, n_frames: int) -> str:
    """The header line; refuses a name that would break the line."""
    if any(ch in name for ch in "\n\r"):
        raise Mp4fbaError(
            f"the track name {name!r} contains a line break, which the header line cannot hold"
        )
    parts = [version, name.strip(), format_number(fps), str(n_frames)]
    return " ".join(part for part in parts if part)


def check_writable(values: np.ndarray, what: str) -> None:
    """Refuse values the reader would refuse (beyond ±VALUE_LIMIT); column k is `what` k+1."""
    outside = (values > VALUE_LIMIT) | (values < -VALUE_LIMIT)
    if outside.any():
        frame, column = np.argwhere(outside)[0]
        raise Mp4fbaError(
            f"{what} {column + 1} has the value {values[frame, column]} in frame "
            f"{frame}, outside the range ±{VALUE_LIMIT} that .fap/.bap files hold"
        )


def int_lines(rows: np.ndarray, before: str = "", prefix: str = "") -> str:
    """One line per row of an integer array (at least one column): `before` (e.g. a mask line
    and its line feed), `prefix`, the row's numbers separated by single spaces, a line feed."""
    block = np.ascontiguousarray(rows, np.int64)
    return ordered_lines(
        block[:, 0].copy(),
        block[:, 1:].ravel(),
        block.shape[1] - 1,
        list(range(block.shape[1] - 1)),
        before,
        prefix,
    )


def mask_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of equal rows of a (frames, parameters) mask: the frames
    after an I frame share its mask, so a writer formats a mask line once per run."""
    if not len(mask):
        return []
    changes = np.flatnonzero((mask[1:] != mask[:-1]).any(axis=1)) + 1
    bounds = [0, *changes.tolist(), len(mask)]
    return list(itertools.pairwise(bounds))


def mask_text(mask_row: np.ndarray) -> str:
    """A mask row as its line: 0 and 1 separated by spaces."""
    return " ".join(np.where(mask_row, "1", "0").tolist())


def frame_numbers_of(track: Track) -> np.ndarray:
    """The track's frame numbers, or 0, 1, 2, ... when it has none."""
    if track.frame_numbers is None:
        return np.arange(track.n_frames, dtype=np.int64)
    return np.asarray(track.frame_numbers, np.int64)
