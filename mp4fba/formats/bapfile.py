"""ASCII .bap files (visage, Greta, VREng dialects; a de facto format).

Layout: header ``version name fps nframes``, then per frame a mask line of 186 values (3.1, and
VREng's "3.2") or 296 values (visage's 3.2) and a data line: the frame number, then one value per
set BAP in number order. The unit of VREng's 186-value "3.2" files (degrees x 1e5/180) cannot be
told from the file, so the caller chooses it with `units`; nothing is converted by default.
"""

from __future__ import annotations

import os

import numpy as np

from mp4fba.animation import NUM_PREDEFINED_BAPS, BodyTrack, Track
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
from mp4fba.params import BAPS, NUM_BAPS

BAP_MASK_LENGTHS = (NUM_PREDEFINED_BAPS, NUM_BAPS)
KNOWN_BAP_VERSIONS = ("3.1", "3.2")
WRITE_VERSIONS = {"3.1": NUM_PREDEFINED_BAPS, "3.2": NUM_BAPS}
# units: "rad1e5" = values are 1e-5 rad (taken as they are); "vreng_deg" = VREng's "3.2" unit,
# degrees x 1e5/180, converted to 1e-5 rad (x pi) for the rotation BAPs.
BAP_UNITS = ("rad1e5", "vreng_deg")
_ROTATION = np.array([info.unit == "1e-5 rad" for info in BAPS])


def _check_units(units: str) -> None:
    if units not in BAP_UNITS:
        raise Mp4fbaError(
            f"unknown BAP unit {units!r}: use rad1e5 (1e-5 rad, as written) or "
            "vreng_deg (VREng's degrees x 1e5/180)"
        )


def vreng_degrees_to_rad1e5(values: np.ndarray) -> np.ndarray:
    """VREng "3.2" values (degrees x 1e5/180) of rotation BAPs in 1e-5 rad, rounded half away."""
    scaled = values.astype(np.float64) * np.pi
    converted = (np.sign(scaled) * np.floor(np.abs(scaled) + 0.5)).astype(np.int64)
    return np.where(_ROTATION, converted, values)


def parse_bap(
    path_or_text: PathOrText, *, units: str = "rad1e5", name: str | None = None
) -> ParsedFile:
    """Read a .bap file (path, bytes or text) into a track, with its version and warnings."""
    return bap_from_source(load_source(path_or_text, name, "<bap text>"), units)


def bap_from_source(source: Source, units: str = "rad1e5") -> ParsedFile:
    """Read the .bap text of a loaded source."""
    _check_units(units)
    header, pairs = frame_pairs(source, "BAP")
    check_version(source, header, KNOWN_BAP_VERSIONS, "BAP", "the mask length decides")
    n = len(pairs)
    body = BodyTrack.empty(n)
    frame_numbers = np.zeros(n, np.int64)
    mask_length = 0
    for k, (mask_no, mask_line, data_no, data_line) in enumerate(pairs):
        tokens = mask_line.split()
        mask = parse_mask(
            source,
            mask_no,
            mask_line,
            tokens,
            BAP_MASK_LENGTHS,
            "BAP",
            first_length=mask_length or None,
        )
        mask_length = len(tokens)
        masked = np.flatnonzero(mask)
        frame_numbers[k], values = parse_data(
            source, data_no, data_line, data_line.split(), len(masked), "one per set BAP"
        )
        body.mask[k, : len(mask)] = mask
        body.values[k, masked] = values
    mask_length = mask_length or NUM_BAPS
    _check_dialect(source, header.version, header.line, mask_length, units)
    if units == "vreng_deg":
        body.values = np.where(body.mask, vreng_degrees_to_rad1e5(body.values), 0)
    warn_frame_gaps(source, frame_numbers, [data_no for _, _, data_no, _ in pairs])
    track = Track(fps=header.fps, body=body, name=header.name, frame_numbers=frame_numbers)
    return ParsedFile(track, header.version, header.frame_count, mask_length, source.warnings)


def _check_dialect(source: Source, version: str, line: int, mask_length: int, units: str) -> None:
    if units == "vreng_deg" and mask_length != NUM_PREDEFINED_BAPS:
        raise source.error(
            f"VREng's degree unit belongs to 186-value masks; this file has "
            f"{mask_length}-value masks (visage's 3.2, in 1e-5 rad)",
            line,
        )
    if units == "vreng_deg" and version != "3.2":
        source.warn(
            f"the file says version {version}, but its values are read as VREng's "
            "3.2 degrees as asked",
            line,
        )
    if units == "rad1e5" and version == "3.2" and mask_length == NUM_PREDEFINED_BAPS:
        source.warn(
            "a 3.2 file with 186-value masks is VREng's dialect, whose values may be "
            "degrees x 1e5/180; they are read unchanged as 1e-5 rad (choose vreng_deg "
            "to convert them)",
            line,
        )
    if version == "3.1" and mask_length == NUM_BAPS:
        source.warn("a 3.1 file normally has 186-value masks; this one has 296", line)


def read_bap(path_or_text: PathOrText, *, units: str = "rad1e5", name: str | None = None) -> Track:
    """Read a .bap file (path, bytes, or text holding a line break) into a track.

    `units`: "rad1e5" (default, values taken as written, as fbaref does) or "vreng_deg".
    """
    return parse_bap(path_or_text, units=units, name=name).track


def format_bap(track: Track, version: str = "3.2") -> str:
    """The track's body part as .bap text: 3.2 with 296-value masks, or 3.1 with 186."""
    body = track.body
    if body is None:
        raise Mp4fbaError("the track has no body part, so there is nothing to write as .bap")
    if version not in WRITE_VERSIONS:
        raise Mp4fbaError(f"a .bap file is written as version 3.1 or 3.2, not {version!r}")
    width = WRITE_VERSIONS[version]
    extension = np.flatnonzero(body.mask[:, width:].any(axis=0))
    if extension.size:
        raise Mp4fbaError(
            f"BAP {width + 1 + int(extension[0])} is set, and a version "
            f"{version} file only holds BAPs 1 to {width}: write version 3.2"
        )
    check_writable(np.where(body.mask, body.values, 0), "BAP")
    parts = [header_line(version, track.name, track.fps, body.n_frames) + "\n"]
    frame_numbers = frame_numbers_of(track)
    for start, end in mask_runs(body.mask):
        row_mask = body.mask[start]
        # per frame its mask line, then its number and masked values
        block = np.column_stack([frame_numbers[start:end], body.values[start:end][:, row_mask]])
        parts.append(int_lines(block, before=mask_text(row_mask[:width]) + "\n"))
    return "".join(parts)


def write_bap(track: Track, path: str | os.PathLike[str], *, version: str = "3.2") -> None:
    """Write the track's body part to `path` as a .bap file (whole or not at all)."""
    write_text_atomic(path, format_bap(track, version))
