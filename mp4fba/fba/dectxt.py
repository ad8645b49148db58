"""The `.dec.txt` listing of a decoded stream, character for character as fbaref writes it
(refstreams/README.md §5): the reference decoder's view, quirky timestamps included."""

from __future__ import annotations

from typing import Any

from mp4fba.fba.decoder import DecodedStream
from mp4fba.formats._ascii import int_lines, int_text, mask_runs, mask_text

HEADER = (
    "# FRAME <n> intra=<0|1> set=<paramset> pts=<ms> fap_quant bap_quant frame_rate seconds "
    "freq_offset skip\n"
    "# FAPMASK <68>; FAP <n> <values: [v1 v2 blend def] [e1 i1 e2 i2 init def] llFAPs...>\n"
    "# BAPMASK <296>; BAP <n> <values of masked BAPs in index order>\n"
)


def format_dec_txt(decoded: DecodedStream, stream_name: str) -> str:
    """The .dec.txt text of a decoded stream; `stream_name` is the .fba file name it names."""
    lines = [f"# fbaref decode of {stream_name}\n", HEADER]
    track = decoded.track
    face, body = track.face, track.body
    # the frames after an I frame share its mask: each mask line is made once per run
    face_runs = _run_of_frame(face.mask) if face is not None else []
    body_runs = _run_of_frame(body.mask) if body is not None else []
    face_lines: dict[int, str] = {}
    body_lines: dict[int, str] = {}
    body_data = _bap_lines(body, [f.number for f in decoded.frames]) if body is not None else []
    for i, info in enumerate(decoded.frames):
        n = info.number
        lines.append(
            f"FRAME {n} intra={int(info.is_intra)} set={info.paramset} pts={info.ref_pts} "
            f"fap_quant={info.fap_quant} bap_quant={info.bap_quant} frame_rate={info.frame_rate} "
            f"seconds={info.seconds} freq_offset={info.frequency_offset} skip={info.skip}\n")
        if info.paramset & 1 and face is not None:
            mask = face.mask[i]
            run = face_runs[i]
            if run not in face_lines:
                face_lines[run] = "FAPMASK " + mask_text(mask) + "\n"
            lines.append(face_lines[run])
            values: list[int] = [n]
            if mask[0]:
                values += face.viseme[i].tolist()
            if mask[1]:
                values += face.expression[i].tolist()
            values += face.values[i, 2:][mask[2:]].tolist()
            lines.append("FAP " + int_text(values) + "\n")
        if info.paramset & 2 and body is not None:
            mask = body.mask[i]
            run = body_runs[i]
            if run not in body_lines:
                body_lines[run] = "BAPMASK " + mask_text(mask) + "\n"
            lines.append(body_lines[run])
            lines.append(body_data[i])
    return "".join(lines)


def _bap_lines(body: Any, numbers: list[int]) -> list[str]:
    """Each frame's BAP line ("BAP n v..."), made a run of equal masks at a time."""
    import numpy as np

    out: list[str] = []
    for start, end in mask_runs(body.mask):
        block = np.column_stack([np.array(numbers[start:end], np.int64),
                                 body.values[start:end][:, body.mask[start]]])
        out += int_lines(block, prefix="BAP ").splitlines(keepends=True)
    return out


def _run_of_frame(mask: Any) -> list[int]:
    """For each frame, the index of its run of equal mask rows."""
    run_of: list[int] = []
    for run, (start, end) in enumerate(mask_runs(mask)):
        run_of += [run] * (end - start)
    return run_of
