"""`mp4fba check` for FBA streams: the syntax as decoded, then value rules; every problem found."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from mp4fba.errors import Mp4fbaError, Mp4fbaWarning
from mp4fba.fba.decoder import DecodedStream, decode
from mp4fba.fba.layout import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX, blend_levels

RULE_VALUES = "14496-2 FBA FAP 1/2 semantics"
RULE_INTEROP = "interoperability: next_start_code() when byte-aligned"
STUFFING_BYTE_BITS = 8  # next_start_code() on a byte boundary: the whole byte 0x7F


def check(data: bytes, name: str, **options: Any) -> list[Mp4fbaError]:
    """Every problem of one stream, each with its bit offset and the rule it breaks.

    A syntax error stops decoding (what follows cannot be read in step), so it is the last
    problem reported; value problems are found in every decoded frame.
    """
    try:
        decoded = decode(data, bap_steps=options.get("bap_steps", "std"), name=name)
    except Mp4fbaError as error:
        return [error.located(file=name)]
    return decoded_problems(decoded, name)


def decoded_problems(decoded: DecodedStream, name: str) -> list[Mp4fbaError]:
    """The value rules of `check` over a stream already decoded (no syntax error)."""
    problems: list[Mp4fbaError] = []
    face = decoded.track.face
    if face is not None:
        # blend/intensity: 0..Lv x fap_quant, the values the reference models can reconstruct
        # (64 at fap_quant 4: the nearest level to 63); a P-frame sum may still leave that range
        blend_top = np.array(
            [
                blend_levels(f.fap_quant) * max(f.fap_quant, 1) if f.fap_quant >= 0 else 63
                for f in decoded.frames
            ]
        )
        fields = [
            (face.viseme[:, 0], face.mask[:, 0], VISEME_SELECT_MAX, "viseme_select1"),
            (face.viseme[:, 1], face.mask[:, 0], VISEME_SELECT_MAX, "viseme_select2"),
            (face.viseme[:, 2], face.mask[:, 0], blend_top, "viseme_blend"),
            (face.expression[:, 0], face.mask[:, 1], EXPRESSION_SELECT_MAX, "expression_select1"),
            (face.expression[:, 1], face.mask[:, 1], blend_top, "expression_intensity1"),
            (face.expression[:, 2], face.mask[:, 1], EXPRESSION_SELECT_MAX, "expression_select2"),
            (face.expression[:, 3], face.mask[:, 1], blend_top, "expression_intensity2"),
        ]
        for values, sent, top, field in fields:
            tops = np.broadcast_to(np.asarray(top), values.shape)
            for k in np.nonzero(sent & ((values < 0) | (values > tops)))[0]:
                frame = decoded.frames[int(k)]
                problems.append(
                    Mp4fbaError(
                        f"frame {frame.number}: {field} decodes to {int(values[k])}, outside "
                        f"0..{int(tops[k])}",
                        file=name,
                        bit=frame.bit_offset,
                        rule=RULE_VALUES,
                    )
                )
    problems += whole_byte_stuffing_warnings(decoded, name)
    if decoded.trailing_bytes:
        problems.append(
            Mp4fbaError(
                f"{decoded.trailing_bytes} bytes follow the end code 0x000001B1",
                file=name,
                bit=decoded.end_bit + 32,
                rule="14496-2 FBA object end",
            )
        )
    return problems


def whole_byte_stuffing_warnings(decoded: DecodedStream, name: str) -> list[Mp4fbaError]:
    """A warning when a plane start code follows a plane that ends on a byte boundary.

    There next_start_code() is the whole byte 0x7F, as 14496-2 asks (its stuffing is 1 to 8
    bits, and nextbits_bytealigned() looks past such a byte), but decoders of the reference
    software's lineage (visage, fbaref) look for the start code at the boundary itself and stop
    with "Marker bit stuffing error" (docs/decisions.md).
    """
    frames = decoded.frames
    places = [
        frame
        for previous, frame in itertools.pairwise(frames)
        if frame.start_code_offset is not None
        and (previous.bit_offset + previous.bit_length) % 8 == 0
        and frame.start_code_offset - (previous.bit_offset + previous.bit_length)
        == STUFFING_BYTE_BITS
    ]
    if not places:
        return []
    first = places[0]
    assert first.start_code_offset is not None
    more = f" ({len(places)} such planes, this the first)" if len(places) > 1 else ""
    return [
        Mp4fbaWarning(
            f"frame {first.number}: the plane before its start code ends on a byte boundary, so "
            f"the stuffing is a whole byte 0x7F{more}; this conforms to 14496-2, but decoders of "
            "the reference software's lineage (visage, fbaref) do not skip that byte and stop here "
            "(code such a stream without --start-codes for them)",
            file=name,
            bit=first.start_code_offset - STUFFING_BYTE_BITS,
            rule=RULE_INTEROP,
        )
    ]
