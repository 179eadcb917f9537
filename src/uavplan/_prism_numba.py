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


def all_ids(n: int) -> np.ndarray:
    """The id list of every one of n prisms (the brute-force loops)."""
    return np.arange(n, dtype=np.int64)


def empty_rows() -> np.ndarray:
    """No prisms, in the kernels' row layout."""
    return np.zeros((0, 8))
