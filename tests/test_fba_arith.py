"""The fast arithmetic coder against a literal, bit-at-a-time transcription of the reference."""

from __future__ import annotations

import random

import pytest
from conftest import require_compiled_coder
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.bits import BitWriter
from mp4fba.errors import Mp4fbaError
from mp4fba.fba.arith import AdaptiveModel, decode_segment, encode_segment


class NaiveModel:
    """freq[]/cum[] exactly as refstreams/README.md §3.10 writes them (cum descending)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.freq = [1] * n
        self.cum = [n - j for j in range(n + 1)]

    def update(self, s: int) -> None:
        if self.cum[0] == 16383:
            c = 0
            for k in range(self.n - 1, -1, -1):
                self.freq[k] = (self.freq[k] + 1) // 2
                c += self.freq[k]
                self.cum[k] = c
            self.cum[self.n] = 0
        self.freq[s] += 1
        for j in range(s + 1):
            self.cum[j] += 1


def naive_encode(segments: list[list[tuple[int, NaiveModel]]]) -> str:
    bits: list[str] = []
    for segment in segments:
        low, high, pending, zerorun = 0, 65535, 0, 0

        def put(b: int) -> None:
            nonlocal pending, zerorun
            for bit in [b] + [1 - b] * pending:
                if zerorun == 22:
                    bits.append("1")
                    zerorun = 0
                bits.append(str(bit))
                zerorun = 0 if bit else zerorun + 1
            pending = 0

        for s, model in segment:
            cum = model.cum
            length = high - low + 1
            high = low - 1 + (length * cum[s]) // cum[0]
            low = low + (length * cum[s + 1]) // cum[0]
            while True:
                if high < 32768:
                    put(0)
                elif low >= 32768:
                    put(1)
                    low -= 32768
                    high -= 32768
                elif low >= 16384 and high < 49152:
                    pending += 1
                    low -= 16384
                    high -= 16384
                else:
                    break
                low = 2 * low
                high = 2 * high + 1
            model.update(s)
        pending += 1
        put(0 if low < 16384 else 1)
    return "".join(bits)


def pack(bits: str) -> bytes:
    bits += "0" * (-len(bits) % 8)
    return int(bits, 2).to_bytes(len(bits) // 8, "big") if bits else b""


def random_segments(rng: random.Random, sizes: list[int], count: int, skew: float):
    """Segments of symbols; each parameter has a P model used across segments."""
    segments = []
    for _ in range(count):
        seg = []
        for i, n in enumerate(sizes):
            centre = n // 2
            s = min(n - 1, max(0, int(rng.gauss(centre, skew * n)))) if skew else rng.randrange(n)
            seg.append((i, s))
        segments.append(seg)
    return segments


def code_both(sizes: list[int], segments: list[list[tuple[int, int]]]) -> tuple[str, bytes]:
    naive_models = [NaiveModel(n) for n in sizes]
    fast_models = [AdaptiveModel(n) for n in sizes]
    expected = naive_encode([[(s, naive_models[i]) for i, s in seg] for seg in segments])
    sink = BitWriter()
    for seg in segments:
        encode_segment(sink, [s for _, s in seg], [fast_models[i] for i, _ in seg], adapt=True)
    assert sink.tell() == len(expected)
    return expected, sink.getvalue()


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(1, 3721), min_size=1, max_size=6),
    st.integers(1, 30),
    st.sampled_from([0.0, 0.001, 0.01, 0.2]),
    st.integers(0, 2**32),
)
def test_fast_coder_writes_and_reads_the_reference_bits(sizes, count, skew, seed):
    rng = random.Random(seed)
    segments = random_segments(rng, sizes, count, skew)
    expected, data = code_both(sizes, segments)
    assert data == pack(expected)
    # decode back with fresh models, segment after segment
    models = [AdaptiveModel(n) for n in sizes]
    padded = data + bytes(16)
    pos = 0
    for seg in segments:
        symbols, pos = decode_segment(padded, len(expected), pos, [models[i] for i, _ in seg], True)
        assert symbols == [s for _, s in seg]
    assert pos == len(expected)


def test_halving_at_16383_matches_the_reference():
    # one 3-symbol model coded 20000 times crosses the 16383 total several times
    rng = random.Random(7)
    segments = [[(0, rng.choice([0, 1, 1, 2, 1]))] for _ in range(20000)]
    expected, data = code_both([3], segments)
    assert data == pack(expected)
    model = AdaptiveModel(3)
    for _, s in (seg[0] for seg in segments):
        model.update(s)
    naive = NaiveModel(3)
    for _, s in (seg[0] for seg in segments):
        naive.update(s)
    assert model.frequencies() == naive.freq and model.total == naive.cum[0]


def test_uniform_int_model_is_a_fresh_model():
    sink_a, sink_b = BitWriter(), BitWriter()
    encode_segment(sink_a, [5, 0, 930], [931, 931, 931], adapt=False)
    encode_segment(sink_b, [5, 0, 930], [AdaptiveModel(931) for _ in range(3)], adapt=True)
    assert sink_a.getvalue() == sink_b.getvalue()


def test_stuffing_is_inserted_and_checked():
    # the last symbol of a large uniform model codes as long runs of zeros
    symbols = [3720] * 12
    naive = naive_encode([[(s, NaiveModel(3721)) for s in symbols]])
    assert "0" * 22 + "1" in naive
    sink = BitWriter()
    encode_segment(sink, symbols, [3721] * 12, adapt=False)
    data = sink.getvalue()
    assert data == pack(naive)
    got, end = decode_segment(data + bytes(16), len(naive), 0, [3721] * 12, False)
    assert got == symbols and end == len(naive)
    # break the first stuffed bit: a '0' where the stuffed '1' must be
    where = naive.index("0" * 22 + "1") + 22
    broken = naive[:where] + "0" + naive[where + 1 :]
    with pytest.raises(Mp4fbaError) as error:
        decode_segment(pack(broken) + bytes(16), len(broken), 0, [3721] * 12, False)
    assert error.value.bit == where


def test_truncated_segment_is_an_error_with_the_bit_offset():
    sink = BitWriter()
    encode_segment(sink, [100, 200, 300], [3721] * 3, adapt=False)
    n = sink.tell()
    data = sink.getvalue()
    with pytest.raises(Mp4fbaError) as error:
        decode_segment(data + bytes(16), n - 3, 0, [3721] * 3, False)
    assert error.value.bit == n - 3


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.lists(st.integers(1, 3721), min_size=0, max_size=5), min_size=1, max_size=3),
    st.integers(1, 12),
    st.integers(0, 2**32),
    st.booleans(),
)
def test_compiled_kernels_give_the_same_bits_as_pure_python(segments, frames, seed, adaptive):
    require_compiled_coder()
    from mp4fba.fba.arith import PartModels

    rng = random.Random(seed)
    gaps = [rng.randint(0, 2) for _ in segments]
    fast = PartModels(segments, gaps, adaptive, fast=True)
    slow = PartModels(segments, gaps, adaptive, fast=False)
    sink_fast, sink_slow = BitWriter(), BitWriter()
    coded = []
    for _ in range(frames):
        symbols = [
            [min(n - 1, max(0, int(rng.gauss(n / 2, n / 50 + 1)))) for n in seg] for seg in segments
        ]
        fixed = [rng.randint(0, 1) for _ in range(sum(gaps))]
        fast.encode(sink_fast, symbols, fixed)
        slow.encode(sink_slow, symbols, fixed)
        coded.append((symbols, fixed))
    assert sink_fast.getvalue() == sink_slow.getvalue() and sink_fast.tell() == sink_slow.tell()
    data = sink_fast.getvalue() + bytes(16)
    lengths = []
    for backend in (True, False):
        reader = PartModels(segments, gaps, adaptive, fast=backend)
        pos = 0
        costs: list[list[float]] = []
        for symbols, fixed in coded:
            got, bits, pos = reader.decode(data, sink_fast.tell(), pos, costs)
            assert [list(map(int, g)) for g in got] == symbols and bits == fixed
        assert pos == sink_fast.tell()
        lengths.append(costs)
    assert lengths[0] == lengths[1]  # the ideal code lengths (info's bits per group) too


def test_compiled_models_halve_as_the_pure_python_ones():
    """Past a total of 16383 every model halves: over 16,500 frames the compiled coder (block
    sums of 64 symbols) writes and reads the same bits as the pure-Python one (Fenwick tree)."""
    require_compiled_coder()
    from mp4fba.fba.arith import PartModels

    segments = [[3, 64, 65, 130]]
    rng = random.Random(7)
    frames = [
        [[rng.choice((0, n // 2, n - 1, rng.randrange(n))) for n in segments[0]]]
        for _ in range(16500)
    ]
    sinks = []
    for fast in (True, False):
        models, sink = PartModels(segments, [0], adaptive=True, fast=fast), BitWriter()
        for symbols in frames:
            models.encode(sink, symbols, [])
        sinks.append(sink)
    assert sinks[0].getvalue() == sinks[1].getvalue()
    data = sinks[0].getvalue() + bytes(16)
    reader = PartModels(segments, [0], adaptive=True, fast=True)
    pos = 0
    for symbols in frames:
        got, _, pos = reader.decode(data, sinks[0].tell(), pos)
        assert [int(v) for v in got[0]] == symbols[0]
    assert pos == sinks[0].tell()


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.lists(st.integers(1, 400), min_size=1, max_size=4), min_size=1, max_size=3),
    st.integers(1, 4),
    st.integers(0, 2**32),
)
def test_compiled_and_pure_python_coders_report_a_cut_part_alike(segments, frames, seed):
    """Wherever a part is cut (inside a segment or in the fixed bits after one), both coders
    raise the same sentence at the same bit."""
    require_compiled_coder()
    from mp4fba.fba.arith import PartModels

    rng = random.Random(seed)
    gaps = [rng.randint(0, 3) for _ in segments]
    writer_models = PartModels(segments, gaps, True, fast=False)
    sink = BitWriter()
    for _ in range(frames):
        symbols = [[rng.randrange(n) for n in seg] for seg in segments]
        writer_models.encode(sink, symbols, [rng.randint(0, 1) for _ in range(sum(gaps))])
    data, total = sink.getvalue() + bytes(16), sink.tell()
    for nbits in range(total):
        answers = []
        for backend in (True, False):
            reader = PartModels(segments, gaps, True, fast=backend)
            pos = 0
            try:
                for _ in range(frames):
                    pos = reader.decode(data, nbits, pos)[2]
                answers.append(("clean", pos))
            except Mp4fbaError as error:
                answers.append((error.message, error.bit))
        assert answers[0] == answers[1], nbits
