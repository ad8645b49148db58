"""The `.dec.txt` listing of a decoded stream, character for character as fbaref writes it
(docs/reference/standards.md): the reference decoder's view, quirky timestamps included.

Written from the decoder's own rows (no numpy, no Track): a mask line once per I frame, the
values of each frame from its coding-order row, BAPs put in ascending number.
"""

from __future__ import annotations

from array import array

from mp4fba.fba.decoder import DecodedStream, _Rows
from mp4fba.textlines import int_text, ordered_lines

HEADER = (
    "# FRAME <n> intra=<0|1> set=<paramset> pts=<ms> fap_quant bap_quant frame_rate seconds "
    "freq_offset skip\n"
    "# FAPMASK <68>; FAP <n> <values: [v1 v2 blend def] [e1 i1 e2 i2 init def] llFAPs...>\n"
    "# BAPMASK <296>; BAP <n> <values of masked BAPs in index order>\n"
)
_MASK_DIGITS = bytes.maketrans(b"\x00\x01", b"01")


def format_dec_txt(decoded: DecodedStream, stream_name: str) -> str:
    """The .dec.txt text of a decoded stream; `stream_name` is the .fba file name it names."""
    lines = [f"# fbaref decode of {stream_name}\n", HEADER]
    numbers = [info.number for info in decoded.frames]
    face = _part_lines(decoded.face_rows, "FAP", numbers)
    body = _part_lines(decoded.body_rows, "BAP", numbers)
    for i, info in enumerate(decoded.frames):
        lines.append(
            f"FRAME {info.number} intra={int(info.is_intra)} set={info.paramset} "
            f"pts={info.ref_pts} fap_quant={info.fap_quant} bap_quant={info.bap_quant} "
            f"frame_rate={info.frame_rate} seconds={info.seconds} "
            f"freq_offset={info.frequency_offset} skip={info.skip}\n"
        )
        if info.paramset & 1 and face:
            lines += face[i]
        if info.paramset & 2 and body:
            lines += body[i]
    return "".join(lines)


def _mask_line(kind: str, mask: bytes) -> str:
    return f"{kind}MASK " + " ".join(mask.translate(_MASK_DIGITS).decode("ascii")) + "\n"


def _part_lines(rows: _Rows | None, kind: str, numbers: list[int]) -> list[tuple[str, str]]:
    """Per frame, its mask line and values line of one part (empty where it has none)."""
    if rows is None:
        return []
    out: list[tuple[str, str]] = [("", "")] * len(numbers)
    for (mask, coded), frames in zip(rows.epochs, rows.frames_by_epoch()):
        if not frames:
            continue
        mask_line = _mask_line(kind, mask)
        if kind == "FAP":  # FAP 1 and 2's fields first, then the low-level FAPs (coding order)
            for i in frames:
                values = array("q")
                values.frombytes(rows.values[i])
                vis, expr = rows.extras[i]
                fields = [
                    numbers[i],
                    *(vis if mask[0] else ()),
                    *(expr if mask[1] else ()),
                    *values.tolist(),
                ]
                out[i] = (mask_line, "FAP " + int_text(fields) + "\n")
            continue
        # BAPs in ascending number: the coding-order columns sorted by BAP number
        order = sorted(range(len(coded)), key=coded.__getitem__)
        flat = array("q")
        flat.frombytes(b"".join(rows.values[i] for i in frames))
        text = ordered_lines([numbers[i] for i in frames], flat, len(coded), order, prefix="BAP ")
        for i, line in zip(frames, text.splitlines(keepends=True)):
            out[i] = (mask_line, line)
    return out
