"""Rate-distortion curves of the encoder policies, drawn against the paper's Table 3.

`rd_curves(track)` codes one animation with each policy at a series of quantisers and measures,
for each stream, its bit rate and its largest error after the fill rules (steps at quant 1);
`draw_rd` plots kbit/s against max error, one curve per policy, with the paper's Table 3 columns
(Capin, Petajan, Ostermann; 30 frames/s) at the error each quantiser guarantees (half its step).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

from mp4fba.animation import Track
from mp4fba.compare import compare_tracks
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, decode, encode
from mp4fba.fba.skips import held_track
from mp4fba.outputs import atomic_output

RD_QUANTS = (1, 2, 4, 8, 16, 31)
# Table 3 of the seed paper, kbit/s at 30 frames/s, per quantiser
PAPER_TABLE_3 = {
    "paper: face only, efficient": {1: 2.295, 2: 1.800, 4: 1.405, 8: 0.974, 16: 0.551, 31: 0.300},
    "paper: body, periodic I, efficient": {
        1: 2.183,
        2: 1.961,
        4: 1.669,
        8: 1.345,
        16: 1.009,
        31: 0.705,
    },
    "paper: face and body": {1: 4.478, 2: 3.761, 4: 3.070, 8: 2.319, 16: 1.560, 31: 1.001},
}


@dataclass(frozen=True)
class RdPoint:
    """One stream: its quantiser, bit rate and largest error."""

    quant: int
    kbit_s: float
    max_error: float  # steps at quant 1


def rd_curves(
    track: Track,
    quants: Sequence[int] = RD_QUANTS,
    *,
    bap_steps: str = "std",
    intra_period: int | None = None,
) -> dict[str, list[RdPoint]]:
    """Per policy ("reference", "efficient"), the points of `track` at each quantiser."""
    period = intra_period if intra_period is not None else max(1, round(2 * track.fps))
    curves: dict[str, list[RdPoint]] = {"reference": [], "efficient": []}
    for policy in curves:
        for q in quants:
            settings = EncoderSettings(
                fap_quant=q,
                bap_quant=q,
                bap_steps=bap_steps,
                policy=policy,
                intra_period=period if policy == "efficient" else 0,
            )
            try:
                data = encode(track, settings)
            except Mp4fbaError:
                continue  # a quantiser too fine for the values: no point
            decoded = held_track(decode(data, bap_steps=bap_steps))
            errors = compare_tracks(track, decoded, bap_steps)
            curves[policy].append(
                RdPoint(
                    q,
                    len(data) * 8 / track.duration / 1000,
                    max((e.max_steps for e in errors), default=0.0),
                )
            )
    return curves


def draw_rd(
    curves: dict[str, list[RdPoint]],
    output: str | os.PathLike[str],
    *,
    title: str = "",
    size: tuple[int, int] = (1000, 700),
) -> None:
    """kbit/s against max error, one curve per policy, Table 3's columns as dashed lines."""
    from mp4fba.plot import _matplotlib

    figure_class, _canvas = _matplotlib()
    fig = figure_class(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    ax = fig.add_subplot()
    for name, points in curves.items():
        if not points:
            continue
        xs = [p.max_error for p in points]
        ys = [p.kbit_s for p in points]
        ax.plot(xs, ys, marker="o", label=f"{name} policy")
        for p in points:
            ax.annotate(
                f"q{p.quant}",
                (p.max_error, p.kbit_s),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
            )
    for name, column in PAPER_TABLE_3.items():
        qs = sorted(column)
        ax.plot(
            [q / 2 for q in qs],
            [column[q] for q in qs],
            linestyle="--",
            marker="x",
            linewidth=1,
            label=f"{name} (at q/2)",
        )
    ax.set_xscale("symlog", linthresh=0.5)
    ax.set_yscale("log")
    ax.set_xlabel("max error after the fill rules (steps at quant 1)")
    ax.set_ylabel("kbit/s")
    ax.set_title(title or "rate-distortion")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_output(output) as handle:
        fig.savefig(handle, format="png")
