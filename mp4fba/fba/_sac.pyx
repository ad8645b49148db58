# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The arithmetic coder's inner loops over numpy arrays, compiled ahead of time (Cython).

The same arithmetic as arith.py (14496-2 FBA arithmetic coding), written bit by bit as the reference does:
a compiled loop needs no bulk tricks. One call codes a whole part of a frame: its segments
and the fixed bits between them, so that Python pays one call per part. arith.py falls back to
its pure-Python coder where this extension was not built; both give the same bits.

A model state is one int32 array: [m, then per model n, foff, boff, total, nblocks (5*m
values), then the frequency pool, then the block-sum pool]; model j's frequencies sit at
state[foff:foff + n] and the sums of its blocks of 64 at state[boff:boff + nblocks] (offsets
are absolute). Fresh (I-frame) models keep only their sizes: they are uniform.
"""

from libc.math cimport log2
from libc.stdlib cimport free, malloc

from array import array

ctypedef long long i64
ctypedef int i32  # a model state entry: frequencies, tree sums and offsets all fit

cdef i64 Q1 = 16384
cdef i64 Q2 = 32768
cdef i64 Q3 = 49152
cdef i64 MAX_FREQUENCY = 16383
cdef i64 STUFFING_RUN = 22
# a model's frequencies are summed in blocks of BLOCK symbols: a look-up scans the block sums,
# then one block (short sequential runs, where a Fenwick tree jumps about the memory)
cdef enum:
    BLOCK_BITS = 6
    BLOCK = 64

# out[-2] after a failed decode_part: 1 = the stream ends inside a segment, 2 = bad stuffing,
# 3 = the stream ends in the fixed-length bits between two segments (inside the plane)
TRUNCATED = 1
STUFFING = 2
PLANE_ENDS = 3


def new_state(sizes, bint adaptive):
    """A state of fresh models (uniform: freq 1); without `adaptive` only the sizes are kept.

    An array.array of C ints (no numpy: the decoder's start-up stays light)."""
    sizes = [int(n) for n in sizes]
    cdef Py_ssize_t m = len(sizes)
    cdef Py_ssize_t head = 1 + 5 * m
    cdef Py_ssize_t pool = sum(sizes) if adaptive else 0
    cdef Py_ssize_t blocks = sum([(n + BLOCK - 1) >> BLOCK_BITS for n in sizes]) if adaptive else 0
    state = array("i", bytes(4 * (head + pool + blocks)))
    state[0] = m
    for j in range(m):
        state[1 + 5 * j] = sizes[j]
    if adaptive:
        _init_array(state)
    return state


cdef void _init_array(i32[::1] state):
    _init(&state[0])


cdef void _init(i32* state) noexcept:
    cdef i64 m = state[0]
    cdef i64 f = 1 + 5 * m
    cdef i64 pool = 0
    cdef i64 j, base, n, b, nblocks, i
    for j in range(m):
        pool += state[1 + 5 * j]
    b = f + pool
    for j in range(m):
        base = 1 + 5 * j
        n = state[base]
        nblocks = (n + BLOCK - 1) >> BLOCK_BITS
        state[base + 1] = f
        state[base + 2] = b
        state[base + 3] = n
        state[base + 4] = nblocks
        for i in range(n):
            state[f + i] = 1
        for i in range(nblocks):
            state[b + i] = min(BLOCK, n - i * BLOCK)
        f += n
        b += nblocks


cdef inline void _update(i32* state, i64 base, i64 s) noexcept:
    """Count symbol s of the model at `base`, halving its frequencies first at the maximum."""
    cdef i64 n = state[base]
    cdef i32* freq = state + state[base + 1]
    cdef i32* blocks = state + state[base + 2]
    cdef i64 total, k, v
    if state[base + 3] == MAX_FREQUENCY:
        total = 0
        for k in range(state[base + 4]):
            blocks[k] = 0
        for k in range(n):
            v = (freq[k] + 1) >> 1
            freq[k] = <i32>v
            blocks[k >> BLOCK_BITS] += <i32>v
            total += v
        state[base + 3] = <i32>total
    freq[s] += 1
    blocks[s >> BLOCK_BITS] += 1
    state[base + 3] += 1


cdef inline i64 _prefix(i32* state, i64 base, i64 s) noexcept:
    """Sum of the frequencies of symbols 0..s-1 of the model at `base`."""
    cdef i32* freq = state + state[base + 1]
    cdef i32* blocks = state + state[base + 2]
    cdef i64 acc = 0
    cdef i64 k
    for k in range(s >> BLOCK_BITS):
        acc += blocks[k]
    for k in range((s >> BLOCK_BITS) << BLOCK_BITS, s):
        acc += freq[k]
    return acc


cdef inline i64 _find(i32* state, i64 base, i64 u, i64* acc_out) noexcept:
    """The largest symbol s whose prefix sum is below u (1 <= u <= total); prefix(s) goes to
    acc_out."""
    cdef i32* freq = state + state[base + 1]
    cdef i32* blocks = state + state[base + 2]
    cdef i64 last_block = state[base + 4] - 1
    cdef i64 last = state[base] - 1
    cdef i64 acc = 0
    cdef i64 b = 0
    cdef i64 s
    while b < last_block and acc + blocks[b] < u:
        acc += blocks[b]
        b += 1
    s = b << BLOCK_BITS
    while s < last and acc + freq[s] < u:
        acc += freq[s]
        s += 1
    acc_out[0] = acc
    return s


cdef inline i64 _bit(const unsigned char* data, i64 pos) noexcept:
    return (data[pos >> 3] >> (7 - (pos & 7))) & 1


def decode_part(const unsigned char[::1] data_view, i64 nbits, i64 start, i32[::1] state_view,
                bint adaptive, i64[::1] seg_ends, i64[::1] gaps, i64[::1] out_view,
                double[::1] costs_view=None):
    """Decode the segments of one part; symbols then gap bits go to out. Returns the end bit,
    or -1 with out[-2] = error kind and out[-1] = its bit offset. With `costs_view`, the ideal
    code length of each symbol (log2 total/frequency) goes there too."""
    cdef double* costs = &costs_view[0] if costs_view is not None else NULL
    cdef const unsigned char* data = &data_view[0]
    cdef i32* state = &state_view[0]
    cdef i64* out = &out_view[0]
    cdef i64 m = state[0]
    cdef i64 pos = start
    cdef i64 limit = nbits + 17
    cdef i64 nout_gap = m
    cdef i64 j = 0
    cdef Py_ssize_t last = out_view.shape[0] - 1
    cdef Py_ssize_t seg, e
    cdef i64 seg_end, zerorun, read, first_bad, seg_start, nev, capacity, code, low, high
    cdef i64 base, length, total, u, s, acc, cum_s, cum_s1, b, coded, end, g
    cdef int r
    cdef i64* ev_index
    cdef i64* ev_raw
    cdef unsigned char* ev_ok
    for seg in range(seg_ends.shape[0]):
        seg_end = seg_ends[seg]
        zerorun = 0
        read = 0
        first_bad = -1
        seg_start = pos
        # stuffing events: the coded index they precede, the raw bit offset, whether it was '1'
        capacity = 2 * (seg_end - j) + 8
        ev_index = <i64*>malloc(capacity * sizeof(i64))
        ev_raw = <i64*>malloc(capacity * sizeof(i64))
        ev_ok = <unsigned char*>malloc(capacity)
        if ev_index == NULL or ev_raw == NULL or ev_ok == NULL:
            free(ev_index)
            free(ev_raw)
            free(ev_ok)
            raise MemoryError()
        nev = 0
        code = 0
        for r in range(16):
            if zerorun == STUFFING_RUN:
                if nev < capacity:
                    ev_index[nev] = read
                    ev_raw[nev] = pos
                    ev_ok[nev] = <unsigned char>_bit(data, pos)
                    nev += 1
                pos += 1
                zerorun = 0
            b = _bit(data, pos)
            pos += 1
            zerorun = 0 if b else zerorun + 1
            code = (code << 1) | b
            read += 1
        low = 0
        high = 65535
        while j < seg_end:
            if pos > limit:
                free(ev_index)
                free(ev_raw)
                free(ev_ok)
                out[last - 1] = TRUNCATED
                out[last] = nbits
                return -1
            base = 1 + 5 * j
            length = high - low + 1
            if adaptive:
                total = state[base + 3]
                u = total - ((code - low + 1) * total - 1) // length
                s = _find(state, base, u, &acc)
                cum_s = total - acc
                cum_s1 = cum_s - state[state[base + 1] + s]
                _update(state, base, s)
            else:
                total = state[base]
                s = total - 1 - ((code - low + 1) * total - 1) // length
                cum_s = total - s
                cum_s1 = cum_s - 1
            out[j] = s
            if costs != NULL:
                costs[j] = log2(<double>total / <double>(cum_s - cum_s1))
            j += 1
            high = low - 1 + (length * cum_s) // total
            low = low + (length * cum_s1) // total
            while True:
                if high < Q2:
                    pass
                elif low >= Q2:
                    low -= Q2
                    high -= Q2
                    code -= Q2
                elif low >= Q1 and high < Q3:
                    low -= Q1
                    high -= Q1
                    code -= Q1
                else:
                    break
                if zerorun == STUFFING_RUN:
                    if nev < capacity:
                        ev_index[nev] = read
                        ev_raw[nev] = pos
                        ev_ok[nev] = <unsigned char>_bit(data, pos)
                        nev += 1
                    pos += 1
                    zerorun = 0
                b = _bit(data, pos)
                pos += 1
                zerorun = 0 if b else zerorun + 1
                low = 2 * low
                high = 2 * high + 1
                code = 2 * code + b
                read += 1
        coded = read - 16 + 2
        end = seg_start + coded
        for e in range(nev):
            if ev_index[e] < coded:
                if ev_ok[e] == 0 and first_bad < 0:
                    first_bad = ev_raw[e]
                end += 1
        free(ev_index)
        free(ev_raw)
        free(ev_ok)
        if first_bad >= 0:
            out[last - 1] = STUFFING
            out[last] = first_bad
            return -1
        if end > nbits:
            out[last - 1] = TRUNCATED
            out[last] = nbits
            return -1
        pos = end
        for g in range(gaps[seg]):
            if pos >= nbits:
                out[last - 1] = PLANE_ENDS
                out[last] = nbits
                return -1
            out[nout_gap] = _bit(data, pos)
            nout_gap += 1
            pos += 1
    return pos


def decode_levels(const unsigned char[::1] data_view, i64 nbits, i64 start, i32[::1] state_view,
                  bint adaptive, i64[::1] seg_ends, i64[::1] gaps, i64[::1] out_view,
                  const i64[::1] offsets, const i64[::1] steps, i64[::1] recon, bint accumulate):
    """decode_part, then the reconstruction of the last segment's parameters in place:
    recon[i] = (recon[i] if accumulate else 0) + (symbol - offsets[i]) * steps[i]."""
    cdef i64 end = decode_part(data_view, nbits, start, state_view, adaptive, seg_ends, gaps,
                               out_view)
    cdef Py_ssize_t n = recon.shape[0]
    cdef Py_ssize_t first = (seg_ends[seg_ends.shape[0] - 1] - n) if seg_ends.shape[0] else 0
    cdef Py_ssize_t i
    if end < 0:
        return end
    if accumulate:
        for i in range(n):
            recon[i] += (out_view[first + i] - offsets[i]) * steps[i]
    else:
        for i in range(n):
            recon[i] = (out_view[first + i] - offsets[i]) * steps[i]
    return end


def encode_part(const i64[::1] symbols_view, i32[::1] state_view, bint adaptive,
                i64[::1] seg_ends, const i64[::1] gap_bits, i64[::1] gaps,
                unsigned char[::1] out_view):
    """Code the segments of one part, each followed by its fixed bits, into out (one byte per
    bit); returns the number of bits."""
    cdef i32* state = &state_view[0]
    cdef unsigned char* out = &out_view[0]
    cdef const i64* symbols = &symbols_view[0] if symbols_view.shape[0] else NULL
    cdef i64 nout = 0
    cdef i64 j = 0
    cdef i64 g = 0
    cdef Py_ssize_t seg
    cdef i64 seg_end, low, high, pending, zerorun, s, base, total, acc, cum_s, cum_s1
    cdef i64 length, bit, k, b, x
    cdef bint flushing
    for seg in range(seg_ends.shape[0]):
        seg_end = seg_ends[seg]
        low = 0
        high = 65535
        pending = 0
        zerorun = 0
        while True:
            flushing = j == seg_end
            if not flushing:
                s = symbols[j]
                base = 1 + 5 * j
                if adaptive:
                    total = state[base + 3]
                    acc = _prefix(state, base, s)
                    cum_s = total - acc
                    cum_s1 = cum_s - state[state[base + 1] + s]
                    _update(state, base, s)
                else:
                    total = state[base]
                    cum_s = total - s
                    cum_s1 = cum_s - 1
                length = high - low + 1
                high = low - 1 + (length * cum_s) // total
                low = low + (length * cum_s1) // total
                j += 1
            while True:
                if flushing:
                    pending += 1
                    bit = 0 if low < Q1 else 1
                elif high < Q2:
                    bit = 0
                elif low >= Q2:
                    bit = 1
                    low -= Q2
                    high -= Q2
                elif low >= Q1 and high < Q3:
                    pending += 1
                    low = 2 * (low - Q1)
                    high = 2 * (high - Q1) + 1
                    continue
                else:
                    break
                for k in range(pending + 1):
                    b = bit if k == 0 else 1 - bit
                    if zerorun == STUFFING_RUN:
                        out[nout] = 1
                        nout += 1
                        zerorun = 0
                    out[nout] = <unsigned char>b
                    nout += 1
                    zerorun = 0 if b else zerorun + 1
                pending = 0
                if flushing:
                    break
                low = 2 * low
                high = 2 * high + 1
            if flushing:
                break
        for x in range(gaps[seg]):
            out[nout] = <unsigned char>gap_bits[g]
            nout += 1
            g += 1
    return nout
