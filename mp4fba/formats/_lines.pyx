# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The text writers' inner loop compiled ahead of time (Cython): rows of integers as lines.

A .bap file of 3,000 frames holds half a million numbers; turning each into a Python str costs
more than decoding the stream. formats/_ascii.int_lines falls back to Python where this
extension was not built; both give the same text.
"""

from libc.string cimport memcpy

ctypedef long long i64


def int_rows(const i64[:, ::1] rows, bytes before, bytes prefix):
    """Each row as one line: `before`, then `prefix`, then its numbers in decimal separated by
    single spaces, then a line feed. Returns the ASCII bytes."""
    cdef Py_ssize_t n = rows.shape[0]
    cdef Py_ssize_t m = rows.shape[1]
    cdef Py_ssize_t lb = len(before)
    cdef Py_ssize_t lp = len(prefix)
    out = bytearray(n * (lb + lp + 21 * m + 1) + 1)
    cdef unsigned char* o = out
    cdef const unsigned char* b = before
    cdef const unsigned char* p = prefix
    cdef unsigned char digits[24]
    cdef Py_ssize_t at = 0
    cdef Py_ssize_t i, j, k
    cdef i64 v
    cdef unsigned long long u
    for i in range(n):
        memcpy(o + at, b, lb)
        at += lb
        memcpy(o + at, p, lp)
        at += lp
        for j in range(m):
            if j:
                o[at] = 32  # ' '
                at += 1
            v = rows[i, j]
            if v < 0:
                o[at] = 45  # '-'
                at += 1
                u = <unsigned long long>(-(v + 1)) + 1
            else:
                u = <unsigned long long>v
            k = 0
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
        o[at] = 10  # '\n'
        at += 1
    del out[at:]
    return bytes(out)
