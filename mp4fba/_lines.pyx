# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The text writers' inner loop compiled ahead of time (Cython): rows of integers as lines.

A .bap file of 3,000 frames holds half a million numbers; turning each into a Python str costs
more than decoding the stream. formats/_ascii.int_lines falls back to Python where this
extension was not built; both give the same text.
"""

from libc.string cimport memcpy

ctypedef long long i64


def int_rows(const i64[::1] numbers, const i64[::1] flat, Py_ssize_t width,
             const i64[::1] order, bytes before, bytes prefix):
    """One line per row: `before`, `prefix`, numbers[i], then the values flat[i * width + k]
    for k in `order`, in decimal, separated by single spaces, then a line feed. Returns the
    ASCII bytes."""
    cdef Py_ssize_t n = numbers.shape[0]
    cdef Py_ssize_t m = order.shape[0]
    cdef Py_ssize_t lb = len(before)
    cdef Py_ssize_t lp = len(prefix)
    out = bytearray(n * (lb + lp + 21 * (m + 1) + 1) + 1)
    cdef unsigned char* o = out
    cdef const unsigned char* b = before
    cdef const unsigned char* p = prefix
    cdef Py_ssize_t at = 0
    cdef Py_ssize_t i, j
    for i in range(n):
        memcpy(o + at, b, lb)
        at += lb
        memcpy(o + at, p, lp)
        at += lp
        at = _put(o, at, numbers[i])
        for j in range(m):
            o[at] = 32  # ' '
            at += 1
            at = _put(o, at, flat[i * width + order[j]])
        o[at] = 10  # '\n'
        at += 1
    del out[at:]
    return bytes(out)


cdef inline Py_ssize_t _put(unsigned char* o, Py_ssize_t at, i64 v) noexcept:
    """Write v in decimal at o[at]; returns the position after it."""
    cdef unsigned char digits[24]
    cdef Py_ssize_t k = 0
    cdef unsigned long long u
    if v < 0:
        o[at] = 45  # '-'
        at += 1
        u = <unsigned long long>(-(v + 1)) + 1
    else:
        u = <unsigned long long>v
    while True:
        digits[k] = <unsigned char>(48 + u % 10)
        u //= 10
        k += 1
        if u == 0:
            break
    while k:
        k -= 1
        o[at] = digits[k]
        at += 1
    return at
