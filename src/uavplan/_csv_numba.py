"""numba text kernels: the parser of ``path,x,y,z`` waypoint rows and the writer of cost JSON lines.

Numbers are converted exactly, to what Python's ``float()`` gives for the text:

- digits that form an integer up to 2^53 (no exponent, at most 22 after the point): that integer
  divided by an exact power of ten, one correctly rounded division (Clinger's fast path);
- else up to 18 digits, as ``repr`` writes doubles (17 at most): the quotient is formed in double-double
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


_SPLIT = 134217729.0  # 2^27 + 1, Dekker's splitter for doubles
_LOW_BITS = 2047  # an integer below 2^64 minus its low 11 bits has at most 53 significant bits
_MIDPOINT_TOLERANCE = 2.0**-40  # the computed distance is within ~2^-50 ulp of the true one
_EXACT = 2**53  # integers up to here are doubles exactly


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
def long_quotient(mant, scale, fbox, ubox):
    """Correctly rounded ``mant / scale`` for 0 <= mant < 10^18 and scale = 10^k exact; NaN when too close to call.

    ``fbox`` and ``ubox`` are one double and its uint64 view, to read and build a double's bits.
    """
    q = float(mant) / scale
    high = float(mant - (mant & _LOW_BITS))  # exact: at most 53 significant bits
    low = float(mant & _LOW_BITS)
    p, e = _two_product(q, scale)
    residual = ((high - p) - e) + low  # mant - q·scale, exact but for one tiny rounding
    c = residual / scale
    r = q + c
    d = (q - r) + c  # signed distance from r to the true quotient
    # the gap to r's neighbour on d's side from r's bits (r > 0 and normal here): 2^(e-52), halved below a power of 2
    fbox[0] = r
    bits = ubox[0]
    expo = bits >> np.uint64(52)
    ubox[0] = (expo - np.uint64(53)) << np.uint64(52)  # ulp(r) / 2
    half_gap = fbox[0]
    if d < 0.0 and (bits & np.uint64((1 << 52) - 1)) == np.uint64(0):
        half_gap *= 0.5
    if abs(abs(d) - half_gap) <= half_gap * _MIDPOINT_TOLERANCE:
        return np.nan
    return r


@njit(cache=True)
def _field_digits(buf, i, j):
    """Significant digits of the number text buf[i:j] (leading zeros and the point not counted)."""
    n = 0
    for k in range(i, j):
        c = buf[k]
        if 49 <= c <= 57 or (c == 48 and n > 0):
            n += 1
    return n


@njit(cache=True)
def parse_rows(buf, start, pow10, bounds):
    """Parse the rows of ``buf[start:-1]`` into path ids (int64) and waypoints (float64, 3 columns).

    ``buf`` ends with a 0 byte that stops every scan (no bounds test per byte). A waypoint outside
    ``bounds`` (x0, x1, y0, y1: the map) stops the parser too. Returns (status, ids, xyz) with the rows
    parsed so far. Blank lines are skipped.
    """
    end = buf.shape[0] - 1
    if end < start or buf[end] != 0:
        return FALLBACK, np.empty(0, np.int64), np.empty((0, 3))
    # a row takes at least 7 bytes ("0,0,0,0"); the pages past the rows read are never touched
    cap = (end - start) // 7 + 1
    ids = np.empty(cap, dtype=np.int64)
    xyz = np.empty((cap, 3))
    fbox = np.empty(1)
    ubox = fbox.view(np.uint64)
    i = start
    row = 0
    while i < end:
        c = buf[i]
        while c == 32 or c == 9:
            i += 1
            c = buf[i]
        if c == 10 or c == 13:  # blank line
            i += 1
            continue
        if c == 0:
            if i == end:
                break
            return FALLBACK, ids[:row], xyz[:row]  # a NUL byte inside the text
        for field in range(4):
            c = buf[i]
            while c == 32 or c == 9:
                i += 1
                c = buf[i]
            neg = c == 45
            if c == 45 or c == 43:
                i += 1
            first = i
            mant = 0
            d = np.int64(buf[i]) - 48
            while 0 <= d <= 9:
                mant = mant * 10 + d
                i += 1
                d = np.int64(buf[i]) - 48
            seen = i - first
            frac = 0
            if field > 0 and buf[i] == 46:
                i += 1
                fs = i
                d = np.int64(buf[i]) - 48
                while 0 <= d <= 9:
                    mant = mant * 10 + d
                    i += 1
                    d = np.int64(buf[i]) - 48
                frac = i - fs
                seen += frac
            if seen == 0 or frac > 22:
                return FALLBACK, ids[:row], xyz[:row]
            if seen > 18 and _field_digits(buf, first, i) > 18:
                return FALLBACK, ids[:row], xyz[:row]
            c = buf[i]
            while c == 32 or c == 9:
                i += 1
                c = buf[i]
            if field < 3:
                if c != 44:
                    return FALLBACK, ids[:row], xyz[:row]
                i += 1
            else:
                if c == 13:
                    i += 1
                    c = buf[i]
                if c == 10:
                    i += 1
                elif i != end:
                    return FALLBACK, ids[:row], xyz[:row]
            if field == 0:
                ids[row] = -mant if neg else mant
            else:
                if mant <= _EXACT or frac == 0:
                    # One correctly rounded division of exact operands (Clinger); for frac == 0 a mantissa
                    # above 2**53 is rounded once, half to even, as float() rounds it.
                    v = mant / pow10[frac]
                else:
                    v = long_quotient(mant, pow10[frac], fbox, ubox)
                    if np.isnan(v):
                        return FALLBACK, ids[:row], xyz[:row]
                xyz[row, field - 1] = -v if neg else v
        x = xyz[row, 0]
        y = xyz[row, 1]
        if not (bounds[0] <= x <= bounds[1] and bounds[2] <= y <= bounds[3]):
            return FALLBACK, ids[:row], xyz[:row]  # the line-by-line reader names the line
        row += 1
    return OK, ids[:row], xyz[:row]


# ----------------------------------------------------------------------------------------------
# Output: doubles as Python's ``repr`` writes them (the shortest text that reads back to the same
# double, the closest such when there are several, ties to even), by Ryu (Adams 2018: d2s.c with
# 64-bit halves instead of 128-bit integers), then laid out as ``float.__repr__`` does:
# positional for decimal exponents -4 < e <= 16 with a ".0" for integers, else "d.ddde±XX".

_POW5_INV_BITCOUNT = 125
_POW5_BITCOUNT = 125


def _ryu_tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's 5^-q and 5^i tables as (low, high) uint64 pairs, computed exactly with Python integers."""
    inv = np.empty((342, 2), dtype=np.uint64)
    for q in range(342):
        p = 5**q
        v = (1 << (p.bit_length() - 1 + _POW5_INV_BITCOUNT)) // p + 1
        inv[q] = (v & (2**64 - 1), v >> 64)
    pos = np.empty((326, 2), dtype=np.uint64)
    for i in range(326):
        p = 5**i
        shift = p.bit_length() - _POW5_BITCOUNT
        v = p >> shift if shift >= 0 else p << -shift
        pos[i] = (v & (2**64 - 1), v >> 64)
    return inv, pos


POW5_INV_SPLIT, POW5_SPLIT = _ryu_tables()
_U32 = np.uint64(0xFFFFFFFF)
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U2 = np.uint64(2)
_U4 = np.uint64(4)
_U5 = np.uint64(5)
_U10 = np.uint64(10)
_U32S = np.uint64(32)
_U64 = np.uint64(64)


@njit(cache=True)
def _mul_64(a, b):
    """(high, low) 64-bit halves of the 128-bit product a·b of two uint64, from 32-bit pieces."""
    a_lo = a & _U32
    a_hi = a >> _U32S
    b_lo = b & _U32
    b_hi = b >> _U32S
    p00 = a_lo * b_lo
    p01 = a_lo * b_hi
    p10 = a_hi * b_lo
    p11 = a_hi * b_hi
    mid1 = p10 + (p00 >> _U32S)
    mid2 = p01 + (mid1 & _U32)
    return p11 + (mid1 >> _U32S) + (mid2 >> _U32S), (mid2 << _U32S) | (p00 & _U32)


@njit(cache=True)
def _mul_shift(m, lo, hi, j):
    """floor(m · (hi·2^64 + lo) / 2^j) for 64 < j < 128 (the 192-bit product's bits j and up)."""
    high0, _ = _mul_64(m, lo)  # only the high half of m·lo reaches bit 64
    high1, low1 = _mul_64(m, hi)
    total = high0 + low1
    if total < high0:
        high1 += _U1
    dist = np.uint64(j - 64)
    return (high1 << (_U64 - dist)) | (total >> dist)


@njit(cache=True)
def _pow5_factor(v):
    count = 0
    while v % _U5 == _U0:
        v = v // _U5
        count += 1
    return count


@njit(cache=True)
def _pow5bits(e):
    return ((e * 1217359) >> 19) + 1


@njit(cache=True)
def _shortest(bits, inv, pos):
    """(digits, exponent): the shortest decimal digits·10^exponent that reads back to the positive finite double."""
    ieee_mant = bits & np.uint64((1 << 52) - 1)
    ieee_exp = int(bits >> np.uint64(52)) & 2047
    if ieee_exp == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = ieee_mant
    else:
        e2 = ieee_exp - 1023 - 52 - 2
        m2 = (_U1 << np.uint64(52)) | ieee_mant
    even = (m2 & _U1) == _U0
    mv = _U4 * m2
    mm_shift = _U1 if (ieee_mant != _U0 or ieee_exp <= 1) else _U0
    vm_trailing = False
    vr_trailing = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = _POW5_INV_BITCOUNT + _pow5bits(q) - 1
        i = -e2 + q + k
        lo, hi = inv[q, 0], inv[q, 1]
        vr = _mul_shift(mv, lo, hi, i)
        vp = _mul_shift(mv + _U2, lo, hi, i)
        vm = _mul_shift(mv - _U1 - mm_shift, lo, hi, i)
        if q <= 21:
            if mv % _U5 == _U0:
                vr_trailing = _pow5_factor(mv) >= q
            elif even:
                vm_trailing = _pow5_factor(mv - _U1 - mm_shift) >= q
            elif _pow5_factor(mv + _U2) >= q:
                vp -= _U1
    else:
        q = ((-e2 * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = _pow5bits(i) - _POW5_BITCOUNT
        j = q - k
        lo, hi = pos[i, 0], pos[i, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + _U2, lo, hi, j)
        vm = _mul_shift(mv - _U1 - mm_shift, lo, hi, j)
        if q <= 1:
            vr_trailing = True
            if even:
                vm_trailing = mm_shift == _U1
            else:
                vp -= _U1
        elif q < 63:
            vr_trailing = (mv & ((_U1 << np.uint64(q)) - _U1)) == _U0
    removed = 0
    last = _U0
    if vm_trailing or vr_trailing:
        # Ryu's two loops in one: drop digits while the interval holds two candidates, then (vm exact)
        # while vm ends in 0; the first condition cannot hold again once false.
        while vp // _U10 > vm // _U10 or (vm_trailing and vm % _U10 == _U0):
            vm_trailing = vm_trailing and vm % _U10 == _U0
            vr_trailing = vr_trailing and last == _U0
            last = vr % _U10
            vr //= _U10
            vp //= _U10
            vm //= _U10
            removed += 1
        if vr_trailing and last == _U5 and vr % _U2 == _U0:
            last = _U4  # round half to even
        up = (vr == vm and (not even or not vm_trailing)) or last >= _U5
        out = vr + (_U1 if up else _U0)
    else:
        round_up = False
        while vp // _U10 > vm // _U10:
            round_up = vr % _U10 >= _U5
            vr //= _U10
            vp //= _U10
            vm //= _U10
            removed += 1
        out = vr + (_U1 if (vr == vm or round_up) else _U0)
    return out, e10 + removed


@njit(cache=True)
def _decimal_length(v):
    """Number of decimal digits of ``v`` (uint64 below 10^19), by multiplications rather than divisions."""
    n = 1
    p = _U10
    while v >= p and n < 19:
        p *= _U10
        n += 1
    return n


# _put_int, _put_digits and _put_text are inlined (numba IR): called with literal arguments (at = 0, dot_after = 0
# or 1), a kernel of their own was compiled once per literal value on an empty cache (tests/test_kernels.py).
@njit(cache=True, inline="always")
def _put_int(buf, at, v):
    """Write the decimal digits of the integer ``v`` (any sign) at ``buf[at:]``; returns the new end."""
    if v < 0:
        buf[at] = 45
        at += 1
        u = np.uint64(-(v + 1)) + _U1  # -v without overflow for the most negative int64
    else:
        u = np.uint64(v)
    n = _decimal_length(u)
    for k in range(n - 1, -1, -1):
        buf[at + k] = 48 + int(u % _U10)
        u //= _U10
    return at + n


@njit(cache=True, inline="always")
def _put_digits(buf, at, digits, nd, dot_after):
    """Write the ``nd`` digits of ``digits`` at ``buf[at:]``, with a "." after the first ``dot_after`` of them
    when 0 < dot_after < nd (no dot otherwise)."""
    dot = 0 < dot_after < nd
    end = at + nd + (1 if dot else 0)
    p = end - 1
    for k in range(nd - 1, -1, -1):  # backwards, from the last digit
        buf[p] = np.uint8(48 + (digits % _U10))
        digits //= _U10
        p -= 1
        if dot and k == dot_after:
            buf[p] = 46
            p -= 1
    return end


@njit(cache=True)
def put_repr(buf, at, bits, inv, pos):
    """Write ``repr`` of the finite double with these ``bits`` at ``buf[at:]`` (<= 24 bytes); returns the new end."""
    if bits >> np.uint64(63):
        buf[at] = 45
        at += 1
        bits &= np.uint64((1 << 63) - 1)
    if bits == _U0:
        buf[at] = 48
        buf[at + 1] = 46
        buf[at + 2] = 48
        return at + 3
    digits, exp10 = _shortest(bits, inv, pos)
    nd = _decimal_length(digits)
    decpt = exp10 + nd  # x = 0.d1d2...dn · 10^decpt
    if -4 < decpt <= 16:
        if decpt <= 0:
            buf[at] = 48
            buf[at + 1] = 46
            at += 2
            for _ in range(-decpt):
                buf[at] = 48
                at += 1
            return _put_digits(buf, at, digits, nd, 0)
        if decpt >= nd:
            at = _put_digits(buf, at, digits, nd, 0)
            for _ in range(decpt - nd):
                buf[at] = 48
                at += 1
            buf[at] = 46
            buf[at + 1] = 48
            return at + 2
        return _put_digits(buf, at, digits, nd, decpt)
    at = _put_digits(buf, at, digits, nd, 1)
    e = decpt - 1
    buf[at] = 101
    buf[at + 1] = 45 if e < 0 else 43
    at += 2
    e = abs(e)
    if e < 10:
        buf[at] = 48
        at += 1
    return _put_int(buf, at, e)


_KEYS = ['{"path": '] + [f', "{k}": ' for k in ("total", "length", "threat", "altitude", "smoothness", "feasible")]
JSON_TEXT = np.frombuffer("".join(_KEYS).encode(), dtype=np.uint8).copy()
JSON_ENDS = np.cumsum([len(k) for k in _KEYS]).astype(np.int64)
_EXP_MASK = np.uint64(2047 << 52)


@njit(cache=True, inline="always")
def _put_text(buf, at, text, lo, hi):
    for k in range(lo, hi):
        buf[at] = text[k]
        at += 1
    return at


@njit(cache=True)
def cost_json_lines(ids, bits, text, ends, inv, pos):
    """``CostBreakdown.json_lines`` joined by newlines (with a final one) as bytes.

    ``bits`` holds the five columns (total, length, threat, altitude, smoothness) as uint64 views of
    the doubles; a non-finite value is written ``null``, and a path is feasible when its total is finite.
    """
    m = ids.shape[0]
    buf = np.empty(m * 256, dtype=np.uint8)  # a line is at most ~230 bytes
    at = 0
    for i in range(m):
        at = _put_text(buf, at, text, 0, ends[0])
        at = _put_int(buf, at, ids[i])
        for c in range(5):
            at = _put_text(buf, at, text, ends[c], ends[c + 1])
            b = bits[c, i]
            if (b & _EXP_MASK) == _EXP_MASK:  # inf or nan
                buf[at] = 110
                buf[at + 1] = 117
                buf[at + 2] = 108
                buf[at + 3] = 108
                at += 4
            else:
                at = put_repr(buf, at, b, inv, pos)
        at = _put_text(buf, at, text, ends[5], ends[6])
        if (bits[0, i] & _EXP_MASK) == _EXP_MASK:
            buf[at] = 102
            buf[at + 1] = 97
            buf[at + 2] = 108
            buf[at + 3] = 115
            buf[at + 4] = 101
            at += 5
        else:
            buf[at] = 116
            buf[at + 1] = 114
            buf[at + 2] = 117
            buf[at + 3] = 101
            at += 4
        buf[at] = 125
        buf[at + 1] = 10
        at += 2
    return buf[:at]
