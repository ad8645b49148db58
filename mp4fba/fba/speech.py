"""The efficient policy for speech: FAP 1 visemes alone where they say what the mouth FAPs say.

A decoder resolves a viseme into the low-level mouth FAPs it never received (its viseme table is
the speech converter's, `mp4fba/tts/viseme_poses.tsv`). So a mouth FAP whose curve is the viseme
mix within the error bound need not be sent; one that carries more (a bookmark added to the pose)
is kept, and so are its left/right and inner/outer partners, which the decoder would otherwise
fill from it instead of from the viseme.

What the decoder shows of FAP 1 is a mouth, not its three fields: the "mouth tube" picks, frame by
frame, any viseme mix on the quantiser's blend grid whose mouth stays within the bound of the
input's mouth, and keeps one mix as long as it can (a frame that changes nothing is skipped in
the stream). The bound per mouth FAP is what the viseme_blend's own bound allows: the larger of
the FAP's bound and floor(e) / 63 of the distance between the input's two visemes in that FAP.
"""

from __future__ import annotations

import math

import numpy as np

from mp4fba.animation import FaceTrack, Track
from mp4fba.fba import layout
from mp4fba.fba.efficient import (
    EfficientResult,
    default_intra_period,
    encode_efficient,
    fap_bounds,
)
from mp4fba.fba.encoder import EncoderSettings
from mp4fba.fba.fill import IO_PARTNER, LR_PARTNER
from mp4fba.tts.visemes import VISEME_POSES

BLEND_MAX = 63


def viseme_mouth(viseme: np.ndarray) -> np.ndarray:
    """Low-level FAP values (n, 68) of each frame's viseme mix (select1, select2, blend)."""
    w = np.clip(viseme[:, 2], 0, BLEND_MAX)[:, None] / BLEND_MAX
    poses = VISEME_POSES.astype(np.float64)
    return np.asarray(w * poses[viseme[:, 0]] + (1.0 - w) * poses[viseme[:, 1]])


def visemes_alone(track: Track, e: float) -> Track | None:
    """The track without the mouth FAPs its visemes give back (None: nothing to leave out)."""
    face = track.face
    if face is None or not face.mask[:, 0].all():
        return None
    mouth = np.rint(viseme_mouth(face.viseme))  # FAP values are whole units
    bounds = fap_bounds(e)
    close = np.all(~face.mask | (np.abs(face.values - mouth) <= bounds), axis=0)
    close[:2] = False
    drop = close & face.mask.any(axis=0)
    changed = True
    while changed:  # keep what a kept partner would fill instead of the viseme
        kept = face.mask.any(axis=0) & ~drop
        bad = drop & (kept[LR_PARTNER] | kept[IO_PARTNER])
        changed = bool(bad.any())
        drop &= ~bad
    if not drop.any():
        return None
    mask = face.mask & ~drop
    values = np.where(mask, face.values, 0)
    alone = FaceTrack(mask, values, face.viseme.copy(), face.expression.copy())
    return Track(track.fps, face=alone, body=track.body, name=track.name)


# the mouth tube tries quantisers with at most this many blend levels (its states: 15 x 15 x
# levels; a finer grid is what the plain blend tube already does well)
MOUTH_TUBE_MAX_LEVELS = 8
_CHUNK = 64


def mouth_tube(face: FaceTrack, fap_quant: int, e: float) -> np.ndarray:
    """FAP 1 fields (n, 4) on `fap_quant`'s blend grid: each frame's mouth within the bound of
    the input's (see the module text), one mix held as long as it fits, the one nearest the
    input over its run. The viseme_def bits are the input's."""
    mult = fap_quant or 1
    grid = np.arange(layout.blend_levels(fap_quant) + 1) * mult
    states = np.array(
        [
            (a, b, g)
            for a in range(layout.VISEME_SELECT_MAX + 1)
            for b in range(layout.VISEME_SELECT_MAX + 1)
            for g in grid
            if a != b or g == grid[-1]
        ],
        np.int64,
    )
    poses = VISEME_POSES.astype(np.float64)
    columns = np.nonzero(np.abs(poses).max(axis=0))[0]
    shown = np.rint(viseme_mouth(states))[:, columns]
    target = np.rint(viseme_mouth(face.viseme))[:, columns]
    span = np.abs(poses[face.viseme[:, 0]] - poses[face.viseme[:, 1]])[:, columns]
    bound = np.maximum(fap_bounds(e)[columns], np.floor(math.floor(e + 1e-9) / BLEND_MAX * span))
    scale = layout.FAP_QP[columns].astype(np.float64)
    n = len(target)
    fits = np.zeros((n, len(states)), bool)
    cost = np.zeros((n, len(states)))
    for a in range(0, n, _CHUNK):
        diff = np.abs(shown[None, :, :] - target[a : a + _CHUNK, None, :])
        fits[a : a + _CHUNK] = np.all(diff <= bound[a : a + _CHUNK, None, :], axis=2)
        cost[a : a + _CHUNK] = ((diff / scale) ** 2).sum(axis=2)
    weights = viseme_weights(states)
    for k, v in input_peaks(face.viseme):  # at the input's peak of viseme v, v leads
        leads = weights[:, v] >= weights.max(axis=1) - 1e-9
        if (fits[k] & leads).any():
            fits[k] &= leads
    for _round in range(LIP_SYNC_ROUNDS):
        path = cheapest_path(states, fits, cost)
        late = late_peaks(face.viseme, states[path])
        if not late:
            break
        for k, v in late:  # its peak is elsewhere: show v there as fully as the bound allows
            best = np.where(fits[k], weights[:, v], -1.0)
            fits[k] &= weights[:, v] >= best.max() - 1e-9
    else:
        path = cheapest_path(states, fits, cost)
    out = face.viseme.copy()
    out[:, :3] = states[path]
    return out


# estimated bits of a plane that changes FAP 1 (header, skip field, flushes, viseme_def) and of
# each select or blend that changes in it; the error sum only breaks ties
_PLANE_BITS, _SELECT_BITS, _BLEND_BITS, _ERROR_WEIGHT = 13.0, 4.9, 2.0, 1e-6
LIP_SYNC_ROUNDS = 3


def cheapest_path(states: np.ndarray, fits: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Per frame, the state (index) among those that fit, with the fewest estimated bits over
    the whole track (Viterbi: keeping a state costs nothing, a change costs a plane)."""
    n = len(fits)
    choices = [
        np.nonzero(row)[0] if row.any() else np.array([int(np.argmin(c))])
        for row, c in zip(fits, cost)
    ]
    prev = choices[0]
    total = cost[0, prev] * _ERROR_WEIGHT
    back: list[np.ndarray] = []
    for k in range(1, n):
        cur = choices[k]
        a, b = states[prev][:, None, :], states[cur][None, :, :]
        step = (
            _SELECT_BITS * (a[..., 0] != b[..., 0])
            + _SELECT_BITS * (a[..., 1] != b[..., 1])
            + _BLEND_BITS * (a[..., 2] != b[..., 2])
        )
        step = np.where(prev[:, None] == cur[None, :], 0.0, step + _PLANE_BITS)
        paths = total[:, None] + step
        arg = np.argmin(paths, axis=0)
        back.append(arg)
        total = paths[arg, np.arange(len(cur))] + cost[k, cur] * _ERROR_WEIGHT
        prev = cur
    path = np.zeros(n, np.int64)
    j = int(np.argmin(total))
    for k in range(n - 1, -1, -1):
        path[k] = choices[k][j]
        if k:
            j = int(back[k - 1][j])
    return path


def viseme_weights(viseme: np.ndarray) -> np.ndarray:
    """(n, 15) weight of each viseme in each frame's mix."""
    n = len(viseme)
    weights = np.zeros((n, layout.VISEME_SELECT_MAX + 1))
    rows = np.arange(n)
    blend = np.clip(viseme[:, 2], 0, BLEND_MAX) / BLEND_MAX
    np.add.at(weights, (rows, viseme[:, 0]), blend)
    np.add.at(weights, (rows, viseme[:, 1]), 1 - blend)
    return weights


def input_peaks(viseme: np.ndarray) -> list[tuple[int, int]]:
    """(frame, viseme) where a frame's dominant viseme reaches a local maximum of its weight."""
    w = viseme_weights(viseme)
    n = len(viseme)
    dominant = np.argmax(w, axis=1)
    return [
        (k, int(dominant[k]))
        for k in range(n)
        if (k == 0 or w[k, dominant[k]] > w[k - 1, dominant[k]])
        and (k + 1 == n or w[k, dominant[k]] >= w[k + 1, dominant[k]])
    ]


def late_peaks(original: np.ndarray, coded: np.ndarray) -> list[tuple[int, int]]:
    """The input's viseme peaks (frame, viseme: the dominant viseme at a local maximum of its
    weight) whose peak in the coded mix, between the neighbouring input peaks, lies more than
    one frame away."""
    w_out = viseme_weights(coded)
    n = len(original)
    peaks = input_peaks(original)
    late = []
    for i, (k, v) in enumerate(peaks):
        lo = peaks[i - 1][0] + 1 if i else 0
        hi = peaks[i + 1][0] if i + 1 < len(peaks) else n
        w = w_out[lo:hi, v]
        best = np.nonzero(w >= w.max() - 1e-9)[0] + lo
        if np.min(np.abs(best - k)) > 1:
            late.append((k, v))
    return late


def mouth_tube_track(track: Track, fap_quant: int, e: float) -> Track | None:
    """The track with its FAP 1 along the mouth tube (None: no FAP 1 in every frame)."""
    face = track.face
    if face is None or not face.mask[:, 0].all():
        return None
    viseme = mouth_tube(face, fap_quant, e)
    tubed = FaceTrack(face.mask.copy(), face.values.copy(), viseme, face.expression.copy())
    return Track(track.fps, face=tubed, body=track.body, name=track.name)


def tube_quants(track: Track, e: float) -> list[int]:
    """Quantisers the mouth tube tries: blend steps within the bound (q // 2 <= floor(e)), few
    blend levels, and fine enough for every low-level FAP the track still sends."""
    face = track.face
    assert face is not None
    used = np.asarray(face.mask.any(axis=0))
    used[:2] = False
    bounds = fap_bounds(e)
    ok = [
        q
        for q in range(1, 32)
        if q // 2 <= math.floor(e + 1e-9)
        and layout.blend_levels(q) + 1 <= MOUTH_TUBE_MAX_LEVELS
        and np.all(layout.FAP_QP[used] * q // 2 <= bounds[used])
    ]
    if not ok:
        return []
    # 4 to 6 blend levels did best on the benchmark's text (rd_bench); try three such grids
    top = max(ok)
    picks = {math.ceil(top / 2), math.ceil(top * 0.4), math.ceil(top / 3)}
    return sorted(q for q in picks if q in ok) or [top]


def encode_speech_track(track: Track, settings: EncoderSettings) -> EfficientResult:
    """The cheapest of the efficient streams of the whole track, of its visemes alone, and of
    those along the mouth tube at each quantiser it allows."""
    e = settings.max_error if settings.max_error is not None else settings.fap_quant / 2
    best = encode_efficient(track, settings)
    alone = visemes_alone(track, e)
    if alone is not None:
        other = encode_efficient(alone, settings)
        if len(other.data) < len(best.data):
            best = other
    base = alone if alone is not None else track
    for q in tube_quants(base, e) if base.face is not None else []:
        tubed = mouth_tube_track(base, q, e)
        if tubed is None:
            break
        other = encode_efficient(tubed, settings, exact_fap_quant=q)
        if len(other.data) < len(best.data):
            best = other
    return best


def encode_speech(
    track: Track, *, fap_quant: int = 1, frequency_offset: int = 0, max_error: float | None = None
) -> bytes:
    """`mp4fba speak`'s efficient stream: I frames every 2 s, no plane start codes."""
    settings = EncoderSettings(
        fap_quant=fap_quant,
        policy="efficient",
        max_error=max_error,
        intra_period=default_intra_period(track.fps),
        frequency_offset=frequency_offset,
    )
    settings.validate()
    return encode_speech_track(track, settings).data
