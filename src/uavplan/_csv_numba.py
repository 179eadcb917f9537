"""numba parser of ``path,x,y,z`` waypoint rows, for files of many paths.

Numbers are converted exactly, to what Python's ``float()`` gives for the text:

- at most 15 significant digits (no exponent): an integer below 2^53 divided by an exact power of
  ten, one correctly rounded division (Clinger's fast path);
- 16 to 18 digits, as ``repr`` writes doubles (17 at most): the quotient is formed in double-double
  arithmetic (Dekker's error-free product), which is within ~2^-50 ulp of the true quotient, and
  the rounded result is accepted only when the true value is provably not within 2^-40 ulp of a
  rounding midpoint (integers convert directly). Closer cases fall back: about one in 2^39 of
  random texts, and exact ties, which ``tests/test_fast_io.py`` checks.

Anything else (exponents, longer numbers, quotes, a wrong number of fields) stops the parser, and
the caller falls back to the exact line-by-line reader, which also words the error messages.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OK = 0
FALLBACK = 1

_POW10 = np.array([10.0**k for k in range(23)])


@njit(cache=True)
def _skip_blanks(buf, i, end):
    while i < end and (buf[i] == 32 or buf[i] == 9):
        i += 1
    return i


_SPLIT = 134217729.0  # 2^27 + 1, Dekker's splitter for doubles
_LOW_BITS = 2047  # an integer below 2^64 minus its low 11 bits has at most 53 significant bits
_MIDPOINT_TOLERANCE = 2.0**-40  # the computed distance is within ~2^-50 ulp of the true one


@njit(cache=True)
def _two_product(a, b):
    """(p, e) with p = fl(a·b) and p + e = a·b exactly (Dekker), without an FMA."""
    p = a * b
    t = _SPLIT * a
    ahi = t - (t - a)
    alo = a - ahi
    t = _SPLIT * b
    bhi = t - (t - b)
    blo = b - bhi
    e = ((ahi * bhi - p) + ahi * blo + alo * bhi) + alo * blo
    return p, e


@njit(cache=True)
def long_quotient(mant, scale):
    """Correctly rounded ``mant / scale`` for 0 <= mant < 10^18 and scale = 10^k exact; NaN when too close to call."""
    q = float(mant) / scale
    high = float(mant - (mant & _LOW_BITS))  # exact: at most 53 significant bits
    low = float(mant & _LOW_BITS)
    p, e = _two_product(q, scale)
    residual = ((high - p) - e) + low  # mant - q·scale, exact but for one tiny rounding
    c = residual / scale
    r = q + c
    d = (q - r) + c  # signed distance from r to the true quotient
    if d >= 0.0:
        half_gap = 0.5 * (np.nextafter(r, np.inf) - r)
    else:
        half_gap = 0.5 * (r - np.nextafter(r, -np.inf))
    if abs(abs(d) - half_gap) <= half_gap * _MIDPOINT_TOLERANCE:
        return np.nan
    return r


@njit(cache=True)
def parse_rows(buf, start, ids, xyz, pow10):
    """Parse rows from ``buf[start:]`` into ``ids`` (int64) and ``xyz`` (float64, 3 columns).

    Returns (status, rows parsed). Blank lines are skipped.
    """
    end = buf.shape[0]
    i = start
    row = 0
    cap = ids.shape[0]
    while i < end:
        j = _skip_blanks(buf, i, end)
        if j >= end:
            break
        if buf[j] == 10 or buf[j] == 13:  # blank line
            i = j + 1
            continue
        if row >= cap:
            return FALLBACK, row
        i = j
        for field in range(4):
            i = _skip_blanks(buf, i, end)
            neg = False
            if i < end and (buf[i] == 45 or buf[i] == 43):
                neg = buf[i] == 45
                i += 1
            mant = 0
            digits = 0
            frac = 0
            seen = 0
            while i < end and 48 <= buf[i] <= 57:
                if mant > 0 or buf[i] != 48:
                    digits += 1
                mant = mant * 10 + (buf[i] - 48)
                seen += 1
                i += 1
            if field > 0 and i < end and buf[i] == 46:
                i += 1
                while i < end and 48 <= buf[i] <= 57:
                    if mant > 0 or buf[i] != 48:
                        digits += 1
                    mant = mant * 10 + (buf[i] - 48)
                    frac += 1
                    seen += 1
                    i += 1
            if seen == 0 or digits > 18 or frac > 22:
                return FALLBACK, row
            i = _skip_blanks(buf, i, end)
            if field < 3:
                if i >= end or buf[i] != 44:
                    return FALLBACK, row
                i += 1
            else:
                if i < end and buf[i] == 13:
                    i += 1
                if i < end and buf[i] != 10:
                    return FALLBACK, row
                i += 1
            if field == 0:
                ids[row] = -mant if neg else mant
            else:
                if digits <= 15:
                    v = mant / pow10[frac]
                elif frac == 0:
                    v = float(mant)  # int64 to double rounds half to even, as float() of the text
                else:
                    v = long_quotient(mant, pow10[frac])
                    if np.isnan(v):
                        return FALLBACK, row
                xyz[row, field - 1] = -v if neg else v
        row += 1
    return OK, row
