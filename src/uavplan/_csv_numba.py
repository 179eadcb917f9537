"""numba parser of ``path,x,y,z`` waypoint rows, for files of many paths.

Numbers are converted exactly: a decimal with at most 15 significant digits and no exponent is an
integer below 2^53 divided by an exact power of ten, one correctly rounded division, so the
result equals Python's ``float()`` of the text (Clinger's fast path). Anything else (exponents,
longer numbers, quotes, a wrong number of fields) stops the parser, and the caller falls back to
the exact line-by-line reader, which also words the error messages.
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
            if seen == 0 or digits > 15 or frac > 22:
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
                v = mant / pow10[frac]
                xyz[row, field - 1] = -v if neg else v
        row += 1
    return OK, row
