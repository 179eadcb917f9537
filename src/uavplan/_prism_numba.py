"""numba kernels of the prism geometry the cost calls (``_cost_numba``); each mirrors its numpy reference in
:mod:`uavplan.geometry` operation for operation, so both backends give the same numbers.

Layout read by the kernels (built by ``cost._Model``):

- ``edges`` (E, 4): every ring edge x0, y0, x1, y1; prism p owns ``edges[offsets[p]:offsets[p + 1]]``;
- ``rows`` (P, 8): base, top, reach of the solid (pad), reach of the threat ring, footprint bbox xmin, ymin,
  xmax, ymax (the bbox rejects a segment farther than the threat reach along x or y).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

BASE, TOP, PAD, REACH, XMIN, YMIN, XMAX, YMAX = range(8)
_GOLDEN = 0.6180339887498949


@njit(cache=True)
def band_interval(z0, dz, base, top):
    """``geometry._band_interval``: the parameters [lo, hi] ⊂ [0, 1] where the segment is inside the height band
    (lo > hi: never); the cylinders' kernels use it too."""
    if dz == 0.0:
        if z0 < base or z0 > top:
            return 1.0, 0.0
        return 0.0, 1.0
    ta = (base - z0) / dz
    tb = (top - z0) / dz
    return max(0.0, min(ta, tb)), min(1.0, max(ta, tb))


@njit(cache=True)
def _point_edge(px, py, x0, y0, x1, y1):
    """``geometry._point_edge_distance`` for one point and edge."""
    ex = x1 - x0
    ey = y1 - y0
    wx = px - x0
    wy = py - y0
    length2 = ex * ex + ey * ey
    t = (wx * ex + wy * ey) / length2 if length2 > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    return math.hypot(wx - t * ex, wy - t * ey)


@njit(cache=True)
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def _segment_edge(ax, ay, bx, by, x0, y0, x1, y1):
    """``geometry._segment_edge_distance`` for one segment and edge."""
    sx = bx - ax
    sy = by - ay
    ex = x1 - x0
    ey = y1 - y0
    o1 = _sign(sx * (y0 - ay) - sy * (x0 - ax))
    o2 = _sign(sx * (y1 - ay) - sy * (x1 - ax))
    o3 = _sign(ex * (ay - y0) - ey * (ax - x0))
    o4 = _sign(ex * (by - y0) - ey * (bx - x0))
    if o1 * o2 < 0 and o3 * o4 < 0:
        return 0.0
    return min(
        min(_point_edge(ax, ay, x0, y0, x1, y1), _point_edge(bx, by, x0, y0, x1, y1)),
        min(_point_edge(x0, y0, ax, ay, bx, by), _point_edge(x1, y1, ax, ay, bx, by)),
    )


@njit(cache=True)
def _crosses(px, py, x0, y0, x1, y1):
    """``world.obstacles.ray_crossings`` for one point and edge."""
    if (y0 > py) == (y1 > py):
        return False
    return px < x0 + (py - y0) * (x1 - x0) / (y1 - y0)


@njit(cache=True)
def footprint_gap(edges, e0, e1, ax, ay, bx, by):
    """Horizontal distance from the segment a-b to the footprint of edges e0..e1: 0 when it crosses an edge or
    a is inside (even-odd), else the least segment-edge distance."""
    best = math.inf
    crossings = 0
    for e in range(e0, e1):
        x0 = edges[e, 0]
        y0 = edges[e, 1]
        x1 = edges[e, 2]
        y1 = edges[e, 3]
        if _crosses(ax, ay, x0, y0, x1, y1):
            crossings += 1
        d = _segment_edge(ax, ay, bx, by, x0, y0, x1, y1)
        if d < best:
            best = d
    if crossings % 2 == 1:
        return 0.0
    return best


@njit(cache=True)
def signed_footprint_distance(edges, e0, e1, px, py):
    """``geometry.footprint_distance`` for one point and footprint: negative inside."""
    best = math.inf
    crossings = 0
    for e in range(e0, e1):
        x0 = edges[e, 0]
        y0 = edges[e, 1]
        x1 = edges[e, 2]
        y1 = edges[e, 3]
        if _crosses(px, py, x0, y0, x1, y1):
            crossings += 1
        d = _point_edge(px, py, x0, y0, x1, y1)
        if d < best:
            best = d
    return -best if crossings % 2 == 1 else best


@njit(cache=True)
def prism_gap(x0, y0, z0, dx, dy, dz, edges, e0, e1, base, top):
    """``geometry.segment_prism_approach`` for one segment and prism: the distance from the part of the segment
    inside the band to the footprint, or -1 when it never is in the band."""
    lo, hi = band_interval(z0, dz, base, top)
    if lo > hi:
        return -1.0
    return footprint_gap(edges, e0, e1, x0 + lo * dx, y0 + lo * dy, x0 + hi * dx, y0 + hi * dy)


@njit(cache=True)
def _far(rows, p, reach, xlo, xhi, ylo, yhi):
    """True when the segment's bbox is farther than ``reach`` from prism p's footprint bbox along x or y."""
    if rows[p, XMIN] - xhi > reach or xlo - rows[p, XMAX] > reach:
        return True
    return rows[p, YMIN] - yhi > reach or ylo - rows[p, YMAX] > reach


@njit(cache=True)
def prism_threat(rows, offsets, edges, ids, n, x0, y0, z0, dx, dy, dz):
    """Threat of one segment against the prisms ``ids[:n]`` (ascending: all of them, or those the spatial index
    lists; the others add nothing) ((reach - d) summed where d < reach), and whether it meets a solid (d <= pad:
    the threat is then meaningless)."""
    xlo = min(x0, x0 + dx)
    xhi = max(x0, x0 + dx)
    ylo = min(y0, y0 + dy)
    yhi = max(y0, y0 + dy)
    threat = 0.0
    for q in range(n):
        p = ids[q]
        reach = rows[p, REACH]
        if _far(rows, p, reach, xlo, xhi, ylo, yhi):
            continue
        d = prism_gap(x0, y0, z0, dx, dy, dz, edges, offsets[p], offsets[p + 1], rows[p, BASE], rows[p, TOP])
        if d < 0.0:
            continue
        if d <= rows[p, PAD]:
            return threat, True
        if d < reach:
            threat += reach - d
    return threat, False


@njit(cache=True)
def hits_prisms(rows, offsets, edges, ids, n, x0, y0, z0, dx, dy, dz):
    """``geometry.segments_hit_prisms`` for one segment and the prisms ``ids[:n]`` (any order: any-of)."""
    xlo = min(x0, x0 + dx)
    xhi = max(x0, x0 + dx)
    ylo = min(y0, y0 + dy)
    yhi = max(y0, y0 + dy)
    for q in range(n):
        p = ids[q]
        if _far(rows, p, rows[p, PAD], xlo, xhi, ylo, yhi):
            continue
        d = prism_gap(x0, y0, z0, dx, dy, dz, edges, offsets[p], offsets[p + 1], rows[p, BASE], rows[p, TOP])
        if d >= 0.0 and d <= rows[p, PAD]:
            return True
    return False


@njit(cache=True)
def _point_depth(x0, y0, z0, dx, dy, dz, t, edges, e0, e1, base, top, pad):
    """Depth of the segment's point at t in the solid (negative outside)."""
    sd = signed_footprint_distance(edges, e0, e1, x0 + t * dx, y0 + t * dy)
    z = z0 + t * dz
    return min(pad - sd, min(z - base, top - z))


@njit(cache=True)
def prism_depth(x0, y0, z0, dx, dy, dz, edges, e0, e1, base, top, pad, steps, floor):
    """``geometry.segments_prism_depth`` for one segment and prism: 0 when it does not meet the solid, else the
    depth found by the same golden-section search (at least ``floor``)."""
    d = prism_gap(x0, y0, z0, dx, dy, dz, edges, e0, e1, base, top)
    if d < 0.0 or d > pad:
        return 0.0
    lo, hi = band_interval(z0, dz, base, top)
    best = max(
        _point_depth(x0, y0, z0, dx, dy, dz, lo, edges, e0, e1, base, top, pad),
        _point_depth(x0, y0, z0, dx, dy, dz, hi, edges, e0, e1, base, top, pad),
    )
    left = lo
    right = hi
    for _ in range(steps):
        m1 = right - _GOLDEN * (right - left)
        m2 = left + _GOLDEN * (right - left)
        d1 = _point_depth(x0, y0, z0, dx, dy, dz, m1, edges, e0, e1, base, top, pad)
        d2 = _point_depth(x0, y0, z0, dx, dy, dz, m2, edges, e0, e1, base, top, pad)
        best = max(best, max(d1, d2))
        if d1 >= d2:
            right = m2
        else:
            left = m1
    return max(best, floor)


@njit(cache=True)
def prisms_depth(solids, paper, offsets, edges, ids, n, x0, y0, z0, dx, dy, dz, steps, floor):
    """Σ over the prisms ``ids[:n]`` (ascending; the others add exactly 0) of the segment's depth in the keep-out
    solids ``solids``; ``floor`` for a prism whose paper solid (``paper``: pad + D) it meets where rounding keeps
    it off the keep-out solid."""
    xlo = min(x0, x0 + dx)
    xhi = max(x0, x0 + dx)
    ylo = min(y0, y0 + dy)
    yhi = max(y0, y0 + dy)
    total = 0.0
    for q in range(n):
        p = ids[q]
        # farther than the keep-out pad from the bbox: off the keep-out solid and the paper one inside it
        if _far(solids, p, solids[p, PAD], xlo, xhi, ylo, yhi):
            continue
        e0 = offsets[p]
        e1 = offsets[p + 1]
        got = prism_depth(
            x0, y0, z0, dx, dy, dz, edges, e0, e1, solids[p, BASE], solids[p, TOP], solids[p, PAD], steps, floor
        )
        if got == 0.0:
            d = prism_gap(x0, y0, z0, dx, dy, dz, edges, e0, e1, paper[p, BASE], paper[p, TOP])
            if d >= 0.0 and d <= paper[p, PAD]:
                got = floor
        total += got
    return total


@njit(cache=True)
def in_grown_box(rows, p, x, y):
    """True when prism p's footprint bbox grown by its pad holds the point (``geometry.prisms_covering``'s filter)."""
    pad = rows[p, PAD]
    if not (x >= rows[p, XMIN] - pad and x <= rows[p, XMAX] + pad):
        return False
    return y >= rows[p, YMIN] - pad and y <= rows[p, YMAX] + pad


@njit(cache=True)
def covers(rows, offsets, edges, p, x, y):
    """``geometry.prisms_covering`` for one point and prism: its footprint bbox grown by the pad holds the point
    and the signed distance to the footprint is at most the pad (the same comparisons, so the same answer)."""
    if not in_grown_box(rows, p, x, y):
        return False
    return signed_footprint_distance(edges, offsets[p], offsets[p + 1], x, y) <= rows[p, PAD]


@njit(cache=True)
def _capsule(a0, c0, a1, c1, pad, q, length, ua, uc):
    """``repair._capsule_on_lines`` for one edge and line (the coordinate along it s, across it q): the interval
    of s within ``pad`` of the edge (a0, c0)-(a1, c1), of length ``length`` and unit direction (ua, uc) (see
    :func:`edge_terms`); empty when lo > hi. Branches stand for numpy's selections, so no division by zero is
    evaluated (numba would raise)."""
    lo = math.inf
    hi = -math.inf
    for end in range(2):
        ea = a0 if end == 0 else a1
        off = q - (c0 if end == 0 else c1)
        half_sq = pad * pad - off * off
        if half_sq >= 0.0:
            half = math.sqrt(half_sq)
            lo = min(lo, ea - half)
            hi = max(hi, ea + half)
    if not length > 0.0:
        return lo, hi
    w = q - c0
    # the projection on the edge within [0, length]: linear in s unless the edge runs across the lines
    if ua == 0.0:
        proj = w * uc >= 0.0 and w * uc <= length
        p_lo = -math.inf if proj else math.inf
        p_hi = math.inf if proj else -math.inf
    elif ua > 0:
        p_lo = (0.0 - w * uc) / ua + a0
        p_hi = (length - w * uc) / ua + a0
    else:
        p_lo = (length - w * uc) / ua + a0
        p_hi = (0.0 - w * uc) / ua + a0
    # the distance from the edge's line within the pad: linear in s unless the edge runs along the lines
    if uc == 0.0:
        side = abs(w) * abs(ua) <= pad
        s_lo = -math.inf if side else math.inf
        s_hi = math.inf if side else -math.inf
    elif uc > 0:
        s_lo = (-pad + w * ua) / uc + a0
        s_hi = (pad + w * ua) / uc + a0
    else:
        s_lo = (pad + w * ua) / uc + a0
        s_hi = (-pad + w * ua) / uc + a0
    b_lo = max(p_lo, s_lo)
    b_hi = min(p_hi, s_hi)
    if b_lo <= b_hi:
        lo = min(lo, b_lo)
        hi = max(hi, b_hi)
    return lo, hi


def edge_terms(edges: np.ndarray) -> np.ndarray:
    """(E, 6) per edge, for lines along x then along y: the edge's length and the unit direction's components
    along and across the lines (NaN for a degenerate edge), computed as ``repair._capsule_on_lines`` does."""
    out = np.empty((edges.shape[0], 6))
    for axis in (0, 1):
        ia, ic = (0, 1) if axis == 0 else (1, 0)
        da, dc = edges[:, 2 + ia] - edges[:, ia], edges[:, 2 + ic] - edges[:, ic]
        length = np.hypot(da, dc)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[:, 3 * axis], out[:, 3 * axis + 1], out[:, 3 * axis + 2] = length, da / length, dc / length
    return out


@njit(cache=True)
def _clip(v, lo, hi):
    """``np.clip`` of one number."""
    return min(max(v, lo), hi)


@njit(cache=True)
def line_blocks(rows, offsets, edges, terms, p, axis, q, lo, hi, xs, out_lo, out_hi, n):
    """Append to ``out_lo``/``out_hi`` from index n the blocked intervals of the line along ``axis`` at the across
    coordinate q by prism p's footprint grown by its pad, as ``repair.prism_line_blocks`` gives them for a line it
    pairs with p, each clipped to [lo, hi] (``np.clip``), then merged where they overlap; returns the new count.

    The same tests (the grown bbox spans q) and the same arithmetic (``terms``: :func:`edge_terms`), so the same
    interval ends, bit for bit; the merge keeps their union, which is all the repair's gaps depend on, and
    intervals clipped to [lo, lo], which exclude nothing, are left out. ``xs`` is scratch for the edge crossings
    (at least as long as p's edge count).
    """
    pad = rows[p, PAD]
    span_lo = rows[p, YMIN if axis == 0 else XMIN] - pad
    span_hi = rows[p, YMAX if axis == 0 else XMAX] + pad
    if not (q >= span_lo and q <= span_hi):
        return n
    ia = 0 if axis == 0 else 1  # the coordinate along the line, then across it
    ic = 1 - ia
    e0 = offsets[p]
    e1 = offsets[p + 1]
    first = n
    nx = 0
    for e in range(e0, e1):
        a0 = edges[e, ia]
        c0 = edges[e, ic]
        a1 = edges[e, 2 + ia]
        c1 = edges[e, 2 + ic]
        if (c0 > q) != (c1 > q):  # the even-odd rule's half-open crossing
            xs[nx] = a0 + (q - c0) * (a1 - a0) / (c1 - c0)
            nx += 1
        t = 3 * axis
        b_lo, b_hi = _capsule(a0, c0, a1, c1, pad, q, terms[e, t], terms[e, t + 1], terms[e, t + 2])
        if b_lo <= b_hi and _clip(b_hi, lo, hi) != lo:
            out_lo[n] = _clip(b_lo, lo, hi)
            out_hi[n] = _clip(b_hi, lo, hi)
            n += 1
    # inside: between consecutive crossings in order along the line (first and second, third and fourth, ...)
    _sort_pairs(xs, xs, 0, nx)
    for r in range(0, nx, 2):
        if r + 1 < e1 - e0:
            b_hi = _clip(xs[r + 1] if r + 1 < nx else math.inf, lo, hi)
            if b_hi != lo:
                out_lo[n] = _clip(xs[r], lo, hi)
                out_hi[n] = b_hi
                n += 1
    # merge this prism's overlapping intervals: fewer for the caller to sort, the same union
    _sort_pairs(out_lo, out_hi, first, n)
    last = first
    for r in range(first + 1, n):
        if out_lo[r] <= out_hi[last]:
            out_hi[last] = max(out_hi[last], out_hi[r])
        else:
            last += 1
            out_lo[last] = out_lo[r]
            out_hi[last] = out_hi[r]
    return min(n, last + 1)


@njit(cache=True)
def _sort_pairs(keys, vals, start, stop):
    """Sort keys[start:stop] ascending in place, carrying vals along (``vals`` may be ``keys``); insertion sort up to
    16, else Shell sort with Ciura's gaps; ties in any order."""
    n = stop - start
    for gap in (701, 301, 132, 57, 23, 10, 4, 1):
        if gap > 1 and (n <= 16 or gap >= n):
            continue
        for i in range(start + gap, stop):
            kv = keys[i]
            vv = vals[i]
            j = i
            while j - gap >= start and keys[j - gap] > kv:
                keys[j] = keys[j - gap]
                vals[j] = vals[j - gap]
                j -= gap
            keys[j] = kv
            vals[j] = vv


def all_ids(n: int) -> np.ndarray:
    """The id list of every one of n prisms (the brute-force loops)."""
    return np.arange(n, dtype=np.int64)


def empty_rows() -> np.ndarray:
    """No prisms, in the kernels' row layout."""
    return np.zeros((0, 8))
