"""ASCII .fap files (Xface, Greta, VREng, visage dialects; a de facto format).

Layout: header ``version name fps nframes``, then per frame a mask line of 68 values (Greta
writes 69; the 69th is surplus) and a data line: the frame number, then
``viseme_select1 viseme_select2 viseme_blend viseme_def`` if FAP 1 is set,
``expression_select1 expression_intensity1 expression_select2 expression_intensity2 init_face
expression_def`` if FAP 2 is set, then one value per set FAP 3..68. Greta writes a single value
for a set FAP 1 (or FAP 2); such a line is read with a warning as viseme_select1 (or
expression_select1) = that value and the other fields 0, as the reference encoder codes it.
Values are read unchanged for every version (2.0 included); the writer writes version 2.1 with
68-value masks and LF.
"""

from __future__ import annotations

import os

import numpy as np

from mp4fba.animation import EXPRESSION_FIELDS, VISEME_FIELDS, FaceTrack, Track
from mp4fba.errors import Mp4fbaError
from mp4fba.formats._ascii import (
    ParsedFile,
    PathOrText,
    Source,
    check_version,
    check_writable,
    frame_numbers_of,
    frame_pairs,
    header_line,
    int_lines,
    load_source,
    mask_runs,
    mask_text,
    parse_data,
    parse_mask,
    warn_frame_gaps,
)
from mp4fba.outputs import write_text_atomic
from mp4fba.params import NUM_FAPS

FAP_VERSION = "2.1"
KNOWN_FAP_VERSIONS = ("2.0", "2.1", "2.2")
FAP_MASK_LENGTHS = (NUM_FAPS, NUM_FAPS + 1)  # 69 = Greta's surplus last slot


def _greta_warning(viseme: bool, expression: bool, count: int) -> str:
    fields = [
        name
        for present, name in (
            (viseme, "FAP 1 (viseme_select1)"),
            (expression, "FAP 2 (expression_select1)"),
        )
        if present
    ]
    lines = "this data line gives" if count == 1 else f"{count} data lines (from here) give"
    return (
        f"{lines} one value for {' and '.join(fields)}, as Greta writes it; the other "
        f"fields of {'these FAPs' if len(fields) > 1 else 'that FAP'} are read as 0"
    )


def _expectation(viseme: bool, expression: bool, low_level: int) -> str:
    parts = []
    if viseme:
        parts.append(f"{len(VISEME_FIELDS)} for FAP 1")
    if expression:
        parts.append(f"{len(EXPRESSION_FIELDS)} for FAP 2")
    parts.append(f"{low_level} for FAPs 3-68")
    return ", ".join(parts)


def _greta_count(viseme: bool, expression: bool, low_level: int) -> int:
    """The number of values of a data line in Greta's layout: one for FAP 1, one for FAP 2."""
    return int(viseme) + int(expression) + low_level


def _spread_greta_values(values: list[int], viseme: bool, expression: bool) -> list[int]:
    """Greta's one value per FAP 1/FAP 2 widened to the 4 and 6 fields, the others 0."""
    position = 0
    widened: list[int] = []
    for present, width in ((viseme, len(VISEME_FIELDS)), (expression, len(EXPRESSION_FIELDS))):
        if present:
            widened += [values[position]] + [0] * (width - 1)
            position += 1
    return widened + values[position:]


def parse_fap(path_or_text: PathOrText, *, name: str | None = None) -> ParsedFile:
    """Read a .fap file (path, bytes or text) into a track, with its version and warnings.

    `name` is the file name that errors carry (default: the path, or "<fap text>").
    """
    return fap_from_source(load_source(path_or_text, name, "<fap text>"))


def fap_from_source(source: Source) -> ParsedFile:
    """Read the .fap text of a loaded source."""
    header, pairs = frame_pairs(source, "FAP")
    check_version(source, header, KNOWN_FAP_VERSIONS, "FAP", "read as 2.1")
    n = len(pairs)
    face = FaceTrack.empty(n)
    frame_numbers = np.zeros(n, np.int64)
    mask_length = 0
    greta_lines: list[tuple[int, bool, bool]] = []
    for k, (mask_no, mask_line, data_no, data_line) in enumerate(pairs):
        tokens = mask_line.split()
        full_mask = parse_mask(
            source,
            mask_no,
            mask_line,
            tokens,
            FAP_MASK_LENGTHS,
            "FAP",
            first_length=mask_length or None,
        )
        mask_length = len(tokens)
        if len(tokens) > NUM_FAPS and full_mask[NUM_FAPS]:
            source.warn("the 69th mask value is 1; it is ignored (Greta's surplus slot)", mask_no)
        mask = full_mask[:NUM_FAPS]
        low_level = np.flatnonzero(mask[2:]) + 2
        expected = len(VISEME_FIELDS) * mask[0] + len(EXPRESSION_FIELDS) * mask[1] + len(low_level)
        data_tokens = data_line.split()
        viseme, expression = bool(mask[0]), bool(mask[1])
        greta = _greta_count(viseme, expression, len(low_level))
        if greta != expected and len(data_tokens) - 1 == greta:
            frame_numbers[k], short = parse_data(source, data_no, data_line, data_tokens, greta, "")
            values = _spread_greta_values(short, viseme, expression)
            greta_lines.append((data_no, viseme, expression))
        else:
            frame_numbers[k], values = parse_data(
                source,
                data_no,
                data_line,
                data_tokens,
                int(expected),
                _expectation(viseme, expression, len(low_level)),
            )
        face.mask[k] = mask
        position = 0
        if mask[0]:
            face.viseme[k] = values[: len(VISEME_FIELDS)]
            position = len(VISEME_FIELDS)
        if mask[1]:
            face.expression[k] = values[position : position + len(EXPRESSION_FIELDS)]
            position += len(EXPRESSION_FIELDS)
        face.values[k, low_level] = values[position:]
    if greta_lines:
        line, viseme, expression = greta_lines[0]
        source.warn(_greta_warning(viseme, expression, len(greta_lines)), line)
    data_lines = [data_no for _, _, data_no, _ in pairs]
    warn_frame_gaps(source, frame_numbers, data_lines)
    track = Track(fps=header.fps, face=face, name=header.name, frame_numbers=frame_numbers)
    return ParsedFile(
        track, header.version, header.frame_count, mask_length or NUM_FAPS, source.warnings
    )


def read_fap(path_or_text: PathOrText, *, name: str | None = None) -> Track:
    """Read a .fap file (path, bytes, or text holding a line break) into a track."""
    return parse_fap(path_or_text, name=name).track


def format_fap(track: Track) -> str:
    """The track's face part as .fap text: version 2.1, 68-value masks, LF line ends."""
    face = track.face
    if face is None:
        raise Mp4fbaError("the track has no face part, so there is nothing to write as .fap")
    check_writable(np.where(face.mask[:, :1], face.viseme, 0), "FAP 1 field")
    check_writable(np.where(face.mask[:, 1:2], face.expression, 0), "FAP 2 field")
    check_writable(np.where(face.mask, face.values, 0), "FAP")
    parts = [header_line(FAP_VERSION, track.name, track.fps, face.n_frames) + "\n"]
    frame_numbers = frame_numbers_of(track)
    for start, end in mask_runs(face.mask):
        mask = face.mask[start]
        # per frame: its number, FAP 1's and FAP 2's fields if masked, the low-level FAPs
        columns = [frame_numbers[start:end, None]]
        if mask[0]:
            columns.append(face.viseme[start:end])
        if mask[1]:
            columns.append(face.expression[start:end])
        columns.append(face.values[start:end, 2:][:, mask[2:]])
        block = np.concatenate([np.asarray(c, np.int64) for c in columns], axis=1)
        parts.append(int_lines(block, before=mask_text(mask) + "\n"))
    return "".join(parts)


def write_fap(track: Track, path: str | os.PathLike[str]) -> None:
    """Write the track's face part to `path` as a .fap file (whole or not at all)."""
    write_text_atomic(path, format_fap(track))
