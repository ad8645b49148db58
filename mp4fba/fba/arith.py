"""The adaptive arithmetic coder of FBA predictive mode (14496-2 FBA, H.263 Annex E style SAC).

16-bit registers, one adaptive frequency model per parameter, models halved when their total
reaches 16383, a 2-bit flush ending each segment, and a stuffed '1' after 22 zeros in the coded
bits (as the reference codec codes them). The arithmetic is exactly the reference
one; only its bookkeeping is fast:

* a renormalisation is done in two bulk steps (the bits `low` and `high` agree on, then the
  run of "straddle" E3 steps) instead of one bit at a time;
* a model keeps a Fenwick tree over its frequencies, so a cumulative count or a symbol
  look-up costs O(log n) instead of O(n); a model that has not adapted yet is uniform and
  needs no tree at all (every I-frame model is such a one).
"""

from __future__ import annotations

import functools
import itertools
import math
import os
from array import array
from collections.abc import Callable
from types import ModuleType
from typing import Any

from mp4fba.bits import BitWriter, bit_at
from mp4fba.errors import Mp4fbaError

Q1 = 16384
Q2 = 32768
Q3 = 49152
TOP = 65535
MAX_FREQUENCY = 16383
STUFFING_RUN = 22  # a '1' is stuffed after this many zeros of coded bits
LOOKAHEAD = 16  # bits in the decoder's code register
FLUSH_BITS = 2

_TREE_TEMPLATES: dict[int, list[int]] = {}


def _all_ones_tree(n: int) -> list[int]:
    """The Fenwick tree of n frequencies that are all 1 (index 0 unused)."""
    tree = _TREE_TEMPLATES.get(n)
    if tree is None:
        tree = [i & -i for i in range(n + 1)]
        _TREE_TEMPLATES[n] = tree
    return tree[:]


class AdaptiveModel:
    """An adaptive model of n symbols: freq[j] = 1 at the start, cum[0] = total (§2).

    The reference keeps cum[] in descending order (cum[j] = sum of freq[k] for k >= j);
    here `prefix(j)` = sum of freq[k] for k < j, so cum[j] = total - prefix(j).
    """

    __slots__ = ("freq", "n", "top", "total", "tree")

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError("a model needs at least one symbol")
        self.n = n
        self.total = n
        self.freq: list[int] | None = None  # None while uniform (no symbol coded yet)
        self.tree: list[int] | None = None
        self.top = 1 << (n.bit_length() - 1)

    def prefix(self, j: int) -> int:
        """Sum of the frequencies of symbols 0..j-1."""
        tree = self.tree
        if tree is None:
            return j
        total = 0
        while j:
            total += tree[j]
            j &= j - 1
        return total

    def frequency(self, s: int) -> int:
        """Frequency of symbol s."""
        return 1 if self.freq is None else self.freq[s]

    def update(self, s: int) -> None:
        """Count symbol s, halving every frequency first when the total is at its maximum."""
        freq = self.freq
        if freq is None:
            freq = self.freq = [1] * self.n
            self.tree = _all_ones_tree(self.n)
        if self.total == MAX_FREQUENCY:
            self._halve()
            freq = self.freq
            assert freq is not None
        tree = self.tree
        assert tree is not None
        freq[s] += 1
        self.total += 1
        n = self.n
        i = s + 1
        while i <= n:
            tree[i] += 1
            i += i & -i

    def _halve(self) -> None:
        assert self.freq is not None
        freq = [(f + 1) >> 1 for f in self.freq]
        n = self.n
        tree = [0] + freq
        for i in range(1, n + 1):
            j = i + (i & -i)
            if j <= n:
                tree[j] += tree[i]
        self.freq = freq
        self.tree = tree
        self.total = sum(freq)

    def frequencies(self) -> list[int]:
        """All n frequencies (for tests and reports)."""
        return [1] * self.n if self.freq is None else list(self.freq)


def encode_segment(
    sink: BitWriter, symbols: list[int], models: list[AdaptiveModel | int], adapt: bool
) -> None:
    """Code one segment (decoder_reset .. flush): symbols[i] with models[i], then the flush.

    A model given as an int n is a fresh uniform model of n symbols (an I-frame model, which
    codes one symbol before it is replaced). With `adapt`, AdaptiveModels are updated.
    Symbols must already be checked to lie in 0..n-1.
    """
    low = 0
    high = TOP
    pending = 0
    zerorun = 0
    write = sink.write
    for s, model in zip(symbols, models):
        if isinstance(model, int):
            total = model
            cum_s = model - s
            cum_s1 = cum_s - 1
        else:
            total = model.total
            cum_s = total - model.prefix(s)
            cum_s1 = cum_s - model.frequency(s)
            if adapt:
                model.update(s)
        length = high - low + 1
        high = low - 1 + (length * cum_s) // total
        low = low + (length * cum_s1) // total
        # E1/E2: the leading bits low and high agree on are final.
        k = 16 - (low ^ high).bit_length()
        if k:
            first = low >> 15
            if pending:
                # first bit, then `pending` opposite bits, then the other k-1 bits
                rest = k - 1
                value = (((first << pending) | (0 if first else (1 << pending) - 1)) << rest) | (
                    (low >> (16 - k)) & ((1 << rest) - 1)
                )
                count = 1 + pending + rest
                pending = 0
            else:
                value = low >> (16 - k)
                count = k
            zerorun = _put_bits(write, value, count, zerorun)
            low = (low << k) & 0xFFFF
            high = ((high << k) | ((1 << k) - 1)) & 0xFFFF
        # E3: low = 01..., high = 10...: drop the second bit, remember an opposite bit.
        straddle = low & ~high & 0x7FFF
        if straddle & 0x4000:
            k3 = 15 - ((~straddle) & 0x7FFF).bit_length()
            pending += k3
            low = (low << k3) & 0x7FFF
            high = (((high << k3) | ((1 << k3) - 1)) & 0x7FFF) | 0x8000
    # flush: one more opposite bit, then the bit that selects the final quarter
    pending += 1
    first = 0 if low < Q1 else 1
    value = (first << pending) | (0 if first else (1 << pending) - 1)
    _put_bits(write, value, pending + 1, zerorun)


def _put_bits(write: Callable[[int, int], None], value: int, count: int, zerorun: int) -> int:
    """Write `count` coded bits through the stuffing filter; returns the new zero run."""
    if count <= STUFFING_RUN:
        lead = count - value.bit_length()  # leading zeros of this chunk
        if zerorun + lead < STUFFING_RUN or (value == 0 and zerorun + count <= STUFFING_RUN):
            # a run of 22 zeros cannot be completed with a bit still to follow inside the chunk
            write(value, count)
            return zerorun + count if value == 0 else (value & -value).bit_length() - 1
    for i in range(count - 1, -1, -1):
        if zerorun == STUFFING_RUN:
            write(1, 1)
            zerorun = 0
        b = (value >> i) & 1
        write(b, 1)
        zerorun = 0 if b else zerorun + 1
    return zerorun


def decode_segment(
    data: bytes,
    nbits: int,
    start: int,
    models: list[AdaptiveModel | int],
    adapt: bool,
    costs: list[float] | None = None,
) -> tuple[list[int], int]:
    """Decode one segment starting at bit `start`: one symbol per model; returns (symbols, end).

    `data` must be followed by at least 16 zero bytes of padding (`nbits` is the real length).
    With `costs`, the ideal code length of each symbol (log2 total/freq) is appended to it.
    `end` is the bit after the segment's last coded bit: the decoder's 16-bit look-ahead minus
    the 14 bits the reference rewinds, counted in coded bits so that a stuffed bit inside the
    look-ahead does not shift it (decisions.md). Stuffing errors inside the segment, and a
    segment that runs past the end of the stream, raise Mp4fbaError with the bit offset.
    """
    pos = start
    zerorun = 0
    read_count = 0  # coded (destuffed) bits read
    stuffed: list[tuple[int, int, bool]] = []  # (coded index it precedes, raw bit, was a '1')
    from_bytes = int.from_bytes

    # the first 16 bits of the code register
    code, pos, zerorun = _read_bits(data, pos, LOOKAHEAD, zerorun, read_count, stuffed)
    read_count = LOOKAHEAD
    low = 0
    high = TOP
    symbols: list[int] = []
    append = symbols.append
    # past this the segment's end (at most 17 raw bits behind pos) is beyond the stream
    limit = nbits + LOOKAHEAD + 1
    for model in models:
        if pos > limit:
            raise Mp4fbaError(
                "the stream ends inside an arithmetic-coded segment",
                bit=nbits,
                rule="14496-2 FBA segment",
            )
        length = high - low + 1
        if isinstance(model, int):
            total = model
            s = total - 1 - ((code - low + 1) * total - 1) // length
            cum_s = total - s
            cum_s1 = cum_s - 1
        else:
            total = model.total
            u = total - ((code - low + 1) * total - 1) // length  # 1..total
            tree = model.tree
            if tree is None:
                s = u - 1
                cum_s = total - s
                cum_s1 = cum_s - 1
            else:
                # Fenwick descent: largest s with prefix(s) < u
                s = 0
                acc = 0
                step = model.top
                n = model.n
                while step:
                    nxt = s + step
                    if nxt <= n and acc + tree[nxt] < u:
                        s = nxt
                        acc += tree[nxt]
                    step >>= 1
                assert model.freq is not None
                cum_s = total - acc
                cum_s1 = cum_s - model.freq[s]
            if adapt:
                model.update(s)
        append(s)
        if costs is not None:
            costs.append(math.log2(total / (cum_s - cum_s1)))
        high = low - 1 + (length * cum_s) // total
        low = low + (length * cum_s1) // total
        k = 16 - (low ^ high).bit_length()
        straddle_from = k
        if k:
            low = (low << k) & 0xFFFF
            high = ((high << k) | ((1 << k) - 1)) & 0xFFFF
        straddle = low & ~high & 0x7FFF
        k3 = 0
        if straddle & 0x4000:
            k3 = 15 - ((~straddle) & 0x7FFF).bit_length()
            low = (low << k3) & 0x7FFF
            high = (((high << k3) | ((1 << k3) - 1)) & 0x7FFF) | 0x8000
        shift = straddle_from + k3
        if shift:
            # fast path of the stuffing filter: no run of 22 zeros can end inside these bits
            if zerorun + shift <= STUFFING_RUN:
                # mp4fba.bits.read_bits_at, inlined: this is the coder's innermost loop
                byte = pos >> 3
                bits = (from_bytes(data[byte : byte + 5], "big") >> (40 - (pos & 7) - shift)) & (
                    (1 << shift) - 1
                )
                pos += shift
                zerorun = zerorun + shift if bits == 0 else (bits & -bits).bit_length() - 1
            else:
                bits, pos, zerorun = _read_bits(data, pos, shift, zerorun, read_count, stuffed)
            read_count += shift
            if straddle_from:
                code = ((code << straddle_from) & 0xFFFF) | (bits >> k3)
            if k3:
                code = (code & 0x8000) | ((code << k3) & 0x7FFF) | (bits & ((1 << k3) - 1))
    coded = read_count - LOOKAHEAD + FLUSH_BITS  # bits the encoder wrote, without stuffing
    end = start + coded
    for index, raw, ok in stuffed:
        if index < coded:
            if not ok:
                raise Mp4fbaError(
                    "a '0' follows 22 zeros of arithmetic-coded bits, where a stuffed '1' must be",
                    bit=raw,
                    rule="14496-2 FBA marker bit stuffing",
                )
            end += 1
    if end > nbits:
        raise Mp4fbaError(
            "the stream ends inside an arithmetic-coded segment",
            bit=nbits,
            rule="14496-2 FBA segment",
        )
    return symbols, end


def _read_bits(
    data: bytes,
    pos: int,
    count: int,
    zerorun: int,
    read_count: int,
    stuffed: list[tuple[int, int, bool]],
) -> tuple[int, int, int]:
    """Read `count` coded bits one by one through the stuffing filter (the slow path)."""
    value = 0
    for i in range(count):
        if zerorun == STUFFING_RUN:
            stuffed.append((read_count + i, pos, bit_at(data, pos) == 1))
            pos += 1
            zerorun = 0
        b = bit_at(data, pos)
        pos += 1
        value = (value << 1) | b
        zerorun = 0 if b else zerorun + 1
    return value, pos, zerorun


# -- the models of one part of a frame: one interface, two back ends -------------------------


def _compiled_kernels() -> ModuleType | None:
    """The compiled kernels (the _sac extension), or None where it was not built or
    MP4FBA_PURE_PYTHON=1 asks for the pure-Python coder."""
    if os.environ.get("MP4FBA_PURE_PYTHON", "") == "1":
        return None
    try:
        from mp4fba.fba import _sac
    except ImportError:
        return None
    return _sac


_KERNELS = _compiled_kernels()
USE_KERNELS = _KERNELS is not None


def kernels() -> ModuleType:
    """The compiled kernels; an error where they are not there."""
    if _KERNELS is None:
        raise RuntimeError(
            "the compiled arithmetic coder (mp4fba.fba._sac) is not built: "
            "reinstall with a C compiler, or use the pure-Python coder"
        )
    return _KERNELS


# an I frame starts fresh models: their state is made once per model layout, then copied
# (a FAP layout's adaptive state is about 160 000 ints; at most 31 * 60 * 2 + 1 symbols a model)
FRESH_STATES_KEPT = 8


@functools.lru_cache(maxsize=FRESH_STATES_KEPT)
def _fresh_kernel_state(sizes: tuple[int, ...], adaptive: bool) -> array[int]:
    """The compiled coder's state of fresh models of these sizes (never handed out itself)."""
    return kernels().new_state(list(sizes), adaptive)  # type: ignore[no-any-return]


class PartModels:
    """The models of one part of a frame: its segments in order, each followed by fixed bits.

    `segments` lists the model sizes of each segment (coding order) and `gaps` the number of
    fixed-length bits after each (viseme_def: 1; init_face, expression_def: 2). Fresh models
    (`adaptive=False`) are the I-frame ones; adaptive ones are the P models, kept from one P
    frame to the next. Where the compiled extension is built (and fast is not False) its
    kernels run; else the pure-Python coder. Both give the same bits.
    """

    def __init__(
        self, segments: list[list[int]], gaps: list[int], adaptive: bool, fast: bool | None = None
    ) -> None:
        self.segments = [list(seg) for seg in segments]
        self.gaps = list(gaps)
        self.adaptive = adaptive
        self.fast = USE_KERNELS if fast is None else fast
        self._models: list[list[Any]] | None = None
        self._state: array[int] | None = None
        counts = list(itertools.accumulate(len(seg) for seg in self.segments))
        self._seg_ends = array("q", counts)
        self._gaps = array("q", self.gaps)
        self.size = counts[-1] if counts else 0
        self._n_fixed = sum(self.gaps)
        bounds = [0, *counts]
        self._slices = [slice(a, b) for a, b in itertools.pairwise(bounds)]
        self._out: array[int] | None = None  # the kernels' output, reused from call to call

    def _python_models(self) -> list[list[Any]]:
        if self._models is None:
            self._models = [
                [AdaptiveModel(n) for n in seg] if self.adaptive else list(seg)
                for seg in self.segments
            ]
        return self._models

    def _kernel_state(self) -> array[int]:
        if self._state is None:
            sizes = tuple(n for seg in self.segments for n in seg)
            self._state = _fresh_kernel_state(sizes, self.adaptive)[:]  # the kernels adapt it
        return self._state

    def _kernel_out(self) -> array[int]:
        if self._out is None:
            self._out = array("q", bytes(8 * (self.size + self._n_fixed + 2)))
        return self._out

    def _kernel_failed(self, out: array[int]) -> Mp4fbaError:
        if out[-2] == 2:
            return Mp4fbaError(
                "a '0' follows 22 zeros of arithmetic-coded bits, where a stuffed '1' must be",
                bit=int(out[-1]),
                rule="14496-2 FBA marker bit stuffing",
            )
        if out[-2] == 3:  # in the fixed-length bits after a segment, as _decode_python says
            return Mp4fbaError(
                "the stream ends inside a plane", bit=int(out[-1]), rule="14496-2 FBA syntax"
            )
        return Mp4fbaError(
            "the stream ends inside an arithmetic-coded segment",
            bit=int(out[-1]),
            rule="14496-2 FBA segment",
        )

    def decode(
        self, data: bytes, nbits: int, start: int, costs: list[list[float]] | None = None
    ) -> tuple[list[Any], list[int], int]:
        """Decode the part at bit `start`: (symbols of each segment, the fixed bits, end bit).

        `data` must be followed by at least 16 zero bytes (`nbits` is the real length)."""
        if not self.fast:
            return self._decode_python(data, nbits, start, costs)
        out = self._kernel_out()
        lengths = array("d", bytes(8 * self.size)) if costs is not None else None
        end = kernels().decode_part(
            data,
            nbits,
            start,
            self._kernel_state(),
            self.adaptive,
            self._seg_ends,
            self._gaps,
            out,
            lengths,
        )
        if end < 0:
            raise self._kernel_failed(out)
        if costs is not None and lengths is not None:
            costs.extend(lengths[part].tolist() for part in self._slices)
        symbols = [out[part] for part in self._slices]
        fixed = out[self.size : self.size + self._n_fixed].tolist() if self._n_fixed else []
        return symbols, fixed, int(end)

    def decode_levels(
        self,
        data: bytes,
        nbits: int,
        start: int,
        offsets: array[int],
        steps: array[int],
        recon: array[int],
        accumulate: bool,
    ) -> tuple[list[Any], list[int], int]:
        """Decode the part and reconstruct its last segment (the low-level parameters) into
        `recon` in place: recon[i] = (recon[i] if accumulate else 0) + (symbol - offsets[i]) *
        steps[i]. Returns (symbols of the other segments, the fixed bits, end bit)."""
        if not self.fast:
            symbols, fixed, end = self._decode_python(data, nbits, start, None)
            apply_levels(recon, symbols[-1] if symbols else (), offsets, steps, accumulate)
            return symbols[:-1], fixed, end
        out = self._kernel_out()
        end = kernels().decode_levels(
            data,
            nbits,
            start,
            self._kernel_state(),
            self.adaptive,
            self._seg_ends,
            self._gaps,
            out,
            offsets,
            steps,
            recon,
            accumulate,
        )
        if end < 0:
            raise self._kernel_failed(out)
        symbols = [out[part] for part in self._slices[:-1]]
        fixed = out[self.size : self.size + self._n_fixed].tolist() if self._n_fixed else []
        return symbols, fixed, int(end)

    def _decode_python(
        self, raw: bytes, nbits: int, start: int, costs: list[list[float]] | None
    ) -> tuple[list[Any], list[int], int]:
        pos = start
        symbols: list[Any] = []
        fixed: list[int] = []
        for models, gap in zip(self._python_models(), self.gaps):
            seg_costs: list[float] | None = [] if costs is not None else None
            syms, pos = decode_segment(raw, nbits, pos, models, self.adaptive, seg_costs)
            if costs is not None and seg_costs is not None:
                costs.append(seg_costs)
            symbols.append(syms)
            if pos + gap > nbits:
                raise Mp4fbaError(
                    "the stream ends inside a plane", bit=nbits, rule="14496-2 FBA syntax"
                )
            for _ in range(gap):
                fixed.append(bit_at(raw, pos))
                pos += 1
        return symbols, fixed, pos

    def encode(self, sink: BitWriter, symbols: list[Any], fixed: list[int]) -> None:
        """Code the part: each segment's symbols, its flush, then its fixed bits."""
        if not self.fast:
            g = 0
            for models, syms, gap in zip(self._python_models(), symbols, self.gaps):
                encode_segment(sink, [int(v) for v in syms], models, self.adaptive)
                for _ in range(gap):
                    sink.write(fixed[g], 1)
                    g += 1
            return
        import numpy as np  # the encoder's arrays; decoding needs no numpy

        flat = (
            (
                np.concatenate(symbols).astype(np.int64, copy=False)
                if len(symbols) > 1
                else np.asarray(symbols[0], np.int64)
            )
            if symbols
            else np.zeros(0, np.int64)
        )
        out = np.empty(34 * self.size + 8 * len(self.segments) + len(fixed) + 64, np.uint8)
        n = kernels().encode_part(
            flat,
            self._kernel_state(),
            self.adaptive,
            self._seg_ends,
            np.asarray(fixed, np.int64),
            self._gaps,
            out,
        )
        # not bitgrammar.pack_bits: `out` is already a uint8 array, a bytes round trip costs ~2 us
        packed = np.packbits(out[:n]).tobytes()
        sink.write(int.from_bytes(packed, "big") >> (-n & 7), n)


def apply_levels(
    recon: array[int], symbols: Any, offsets: array[int], steps: array[int], accumulate: bool
) -> None:
    """The reconstruction of a segment of low-level parameters, in place (the pure-Python
    twin of the compiled decode_levels): recon[i] = (recon[i] if accumulate else 0) +
    (symbols[i] - offsets[i]) * steps[i]."""
    if accumulate:
        for i, (s, o, step) in enumerate(zip(symbols, offsets, steps)):
            recon[i] += (int(s) - o) * step
    else:
        for i, (s, o, step) in enumerate(zip(symbols, offsets, steps)):
            recon[i] = (int(s) - o) * step
