"""Compiled text rendering of table cells: printf ``%.<p>g`` of float64 and ``%d`` of int64 arrays,
and the join of rendered cells into CSV rows.

Python's float formatting costs about a microsecond per value, which is most of the time a large
result takes to write (a 16,000-value bifurcation diagram has 3.2 M section coordinates).  The
kernels here produce the same characters as Python's ``format(x, '.<p>g')`` (correctly rounded,
ties to even): the value is scaled by an exact power of ten with an error-free product (Dekker),
so the rounding decision is made on the exact scaled value.  Values whose scale would not be
an exact double (|x| >= 10**p, or |x| < 10**(p - 23)) and precisions above 15 are rendered by
Python instead, which is rare for results.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

#: width of a rendered number: enough for ``-1.23456789012345e-308``
WIDTH = 24
#: the largest precision of the compiled path (the scaled value stays below 2**53)
MAX_PRECISION = 15

_POW10 = np.array([10.0 ** k for k in range(23)])  # exact doubles up to 10**22


@nb.njit(cache=True, inline="always")
def _two_prod(a, b):
    """(p, e) with p = fl(a b) and p + e = a b exactly (Veltkamp split, no fma needed)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


@nb.njit(cache=True, inline="always")
def _put(out, i, pos, ch):
    out[i, pos] = ch
    return pos + 1


@nb.njit(cache=True)
def _render_one(x, prec, pow10, out, i, digits):
    """Render x as '%.<prec>g' into out[i]; the length, or -1 if Python must do it."""
    pos = 0
    if x != x:
        for ch in (110, 97, 110):  # nan
            pos = _put(out, i, pos, ch)
        return pos
    neg = x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0.0)
    if neg:
        pos = _put(out, i, pos, 45)
    a = abs(x)
    if a == math.inf:
        for ch in (105, 110, 102):  # inf
            pos = _put(out, i, pos, ch)
        return pos
    if a == 0.0:
        return _put(out, i, pos, 48)
    lo_bound = pow10[prec - 1]
    hi_bound = pow10[prec]
    e10 = int(math.floor(math.log10(a)))
    hi = 0.0
    lo = 0.0
    found = False
    for _ in range(3):
        k = prec - 1 - e10
        if k < 0 or k > 22:
            return -1
        hi, lo = _two_prod(a, pow10[k])
        if hi < lo_bound or (hi == lo_bound and lo < 0.0):
            e10 -= 1
        elif hi > hi_bound or (hi == hi_bound and lo >= 0.0):
            e10 += 1
        else:
            found = True
            break
    if not found:
        return -1
    n = math.floor(hi)
    t = (hi - n) - 0.5  # exact: hi - n is a multiple of ulp(hi) in [0, 1)
    d = np.int64(n)
    if t > -lo or (t == -lo and d % 2 == 1):
        d += 1
    if d >= np.int64(hi_bound):
        d = d // 10
        e10 += 1
    for q in range(prec - 1, -1, -1):
        digits[q] = 48 + d % 10
        d = d // 10
    nd = prec
    while nd > 1 and digits[nd - 1] == 48:
        nd -= 1
    if -4 <= e10 < prec:
        if e10 >= 0:
            for q in range(e10 + 1):
                pos = _put(out, i, pos, digits[q] if q < nd else 48)
            if nd > e10 + 1:
                pos = _put(out, i, pos, 46)
                for q in range(e10 + 1, nd):
                    pos = _put(out, i, pos, digits[q])
        else:
            pos = _put(out, i, pos, 48)
            pos = _put(out, i, pos, 46)
            for q in range(-e10 - 1):
                pos = _put(out, i, pos, 48)
            for q in range(nd):
                pos = _put(out, i, pos, digits[q])
        return pos
    pos = _put(out, i, pos, digits[0])
    if nd > 1:
        pos = _put(out, i, pos, 46)
        for q in range(1, nd):
            pos = _put(out, i, pos, digits[q])
    pos = _put(out, i, pos, 101)
    pos = _put(out, i, pos, 45 if e10 < 0 else 43)
    ae = abs(e10)
    if ae >= 100:
        pos = _put(out, i, pos, 48 + ae // 100)
    pos = _put(out, i, pos, 48 + (ae // 10) % 10)
    return _put(out, i, pos, 48 + ae % 10)


@nb.njit(cache=True)
def _render_g(x, prec, pow10):
    n = x.shape[0]
    out = np.zeros((n, 24), np.uint8)
    lens = np.empty(n, np.int64)
    digits = np.empty(24, np.int64)
    for i in range(n):
        lens[i] = _render_one(x[i], prec, pow10, out, i, digits)
    return out, lens


@nb.njit(cache=True)
def _render_d(x):
    n = x.shape[0]
    out = np.zeros((n, 24), np.uint8)
    lens = np.empty(n, np.int64)
    tmp = np.empty(24, np.uint8)
    for i in range(n):
        v = x[i]
        neg = v < 0
        m = 0
        u = -v if neg else v
        while True:
            tmp[m] = 48 + u % 10
            u = u // 10
            m += 1
            if u == 0:
                break
        pos = 0
        if neg:
            out[i, 0] = 45
            pos = 1
        for q in range(m):
            out[i, pos + q] = tmp[m - 1 - q]
        lens[i] = pos + m
    return out, lens


def render_g(x: np.ndarray, prec: int) -> tuple[np.ndarray, np.ndarray]:
    """'%.<prec>g' of every value of x (float64, shape (n,)): (characters (n, w) uint8, lengths (n,))."""
    x = np.ascontiguousarray(x, dtype=np.float64).ravel()
    if 1 <= prec <= MAX_PRECISION:
        out, lens = _render_g(x, int(prec), _POW10)
    else:
        out, lens = np.zeros((len(x), WIDTH), np.uint8), np.full(len(x), -1, np.int64)
    for i in np.flatnonzero(lens < 0):
        s = format(float(x[i]), f".{prec}g").encode()
        if len(s) > out.shape[1]:
            out = np.pad(out, ((0, 0), (0, len(s) - out.shape[1])))
        out[i, :len(s)] = np.frombuffer(s, np.uint8)
        lens[i] = len(s)
    return out, lens


def render_d(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """'%d' of every value of x (integers, shape (n,)): (characters (n, 24) uint8, lengths (n,))."""
    return _render_d(np.ascontiguousarray(x, dtype=np.int64).ravel())


@nb.njit(cache=True)
def join_rows(chars, lens, start, every, count, n_rows):
    """CSV text of n_rows rows: column c of row r is cell start[c] + (r // every[c]) % count[c] of
    (chars, lens); cells separated by ',' and rows ended by '\\r\\n' (as :mod:`csv` writes). Returns the bytes as uint8."""
    ncol = start.shape[0]
    total = 0
    for r in range(n_rows):
        for c in range(ncol):
            total += lens[start[c] + (r // every[c]) % count[c]] + 1
        total += 1
    out = np.empty(total, np.uint8)
    pos = 0
    for r in range(n_rows):
        for c in range(ncol):
            cell = start[c] + (r // every[c]) % count[c]
            for q in range(lens[cell]):
                out[pos] = chars[cell, q]
                pos += 1
            if c < ncol - 1:
                out[pos] = 44
            else:
                out[pos] = 13
                out[pos + 1] = 10
                pos += 1
            pos += 1
    return out
