"""Rate control for the efficient policy: the error bound that lands a stream on a bit rate.

`encode_at_rate` searches the bound (steps at quant 1) of `mp4fba.fba.efficient`: a larger bound
never needs more decisions, so the rate falls as it grows. The stream kept is the one closest to
the target; it must be within 10 % of it. A target below what the loosest bound gives (headers,
I frames and one symbol per frame stay) or above what a lossless stream needs is refused with the
closest reachable rate.
"""

from __future__ import annotations

import math
from dataclasses import replace

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba.efficient import EfficientResult, encode_efficient
from mp4fba.fba.encoder import EncoderSettings
from mp4fba.params import BAP_PRED_SCALE

TOLERANCE = 0.10
LOOSEST = 2.0**17  # steps at quant 1: beyond every value a 5-bit range holds
SEARCH_STEPS = 18


def _at(track: Track, settings: EncoderSettings, e: float, fit: bool = False) -> EfficientResult:
    return encode_efficient(track, replace(settings, policy="efficient", max_error=e), fit=fit)


def finest(track: Track, settings: EncoderSettings, fit: bool = False) -> EfficientResult:
    """The stream at the smallest bound that codes: 0 (lossless), else half a step at the
    finest quantiser whose widest range holds every value."""
    try:
        return _at(track, settings, 0.0, fit)
    except Mp4fbaError:
        pass
    for q in range(1, 32):
        e = max(q / 2, BAP_PRED_SCALE[q] / 2) if track.body is not None else q / 2
        try:
            return _at(track, settings, e, fit)
        except Mp4fbaError:
            continue
    return _at(track, settings, LOOSEST, fit)


def encode_at_rate(
    track: Track, settings: EncoderSettings, kbps: float, *, fit: bool = False
) -> EfficientResult:
    """The efficient stream within 10 % of `kbps` kbit/s (the closest one the search finds)."""
    if not (kbps > 0 and math.isfinite(kbps)):
        raise Mp4fbaError(f"the target bit rate must be a positive number of kbit/s, not {kbps}")
    lossless = finest(track, settings, fit)
    loosest = _at(track, settings, LOOSEST, fit)
    if kbps < loosest.kbit_s * (1 - TOLERANCE):
        raise Mp4fbaError(
            f"{kbps:g} kbit/s is below the lowest rate this input reaches with I frames every "
            f"{settings.intra_period or 'never'} frames: the closest reachable setting is "
            f"--kbps {loosest.kbit_s:.3f} (every value allowed to stay put)"
        )
    if kbps > lossless.kbit_s * (1 + TOLERANCE):
        raise Mp4fbaError(
            f"{kbps:g} kbit/s is more than this input needs at the finest error bound a 5-bit "
            f"range allows: the closest reachable setting is --kbps {lossless.kbit_s:.3f} "
            f"(--max-error {lossless.max_error:g})"
        )
    best = min((lossless, loosest), key=lambda r: abs(r.kbit_s - kbps))
    lo = math.log2(lossless.max_error) if lossless.max_error > 0 else -4.0
    hi = math.log2(LOOSEST)  # log2 of the bound; the rate falls as it grows
    for _ in range(SEARCH_STEPS):
        if abs(best.kbit_s - kbps) <= TOLERANCE * kbps / 4:
            break
        mid = (lo + hi) / 2
        result = _at(track, settings, 2.0**mid, fit)
        if abs(result.kbit_s - kbps) < abs(best.kbit_s - kbps):
            best = result
        if result.kbit_s > kbps:
            lo = mid
        else:
            hi = mid
    if abs(best.kbit_s - kbps) > TOLERANCE * kbps:
        raise Mp4fbaError(
            f"no error bound lands this input within 10 % of {kbps:g} kbit/s: the closest "
            f"reachable setting is --kbps {best.kbit_s:.3f} (--max-error {best.max_error:.4g})"
        )
    return best
