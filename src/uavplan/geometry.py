"""The geometry every module shares: absolute altitude, cylinder membership and clearance, segment–cylinder
intersection, and the terrain under a segment, cell by cell.

The cost (numpy backend), repair, the flight-path verification, the DWA and the figures call these; the numba
kernels (``_cost_numba``, ``_path_numba``) keep their own copies, tested equal to these on random inputs.

Conventions: points are ``(..., 3)`` arrays of map x, y and an altitude; "absolute" altitude is height above
the datum (z above ground + the ground of the point's DEM cell, the cell chosen by :meth:`Terrain.cell_index`).
A cylinder is solid: a disc of its radius between its base and top altitudes, both closed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .world.obstacles import Cylinders, Prisms  # noqa: F401  (the obstacle kinds, re-exported)
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# ----------------------------------------------------------------------------------------------
# altitude


def absolute(terrain: Terrain, points: ArrayLike) -> FloatArray:
    """A copy of ``points`` (..., 3), z above ground -> absolute altitude (no map check)."""
    pts = np.array(points, dtype=np.float64, copy=True)
    pts[..., 2] += terrain.height_at(pts[..., 0], pts[..., 1], check=False)
    return pts


def above_ground(terrain: Terrain, points: ArrayLike) -> FloatArray:
    """Height above the ground of absolute points (..., 3); points off the map use the nearest edge cell."""
    pts = np.asarray(points, dtype=np.float64)
    return np.asarray(pts[..., 2] - terrain.height_at(pts[..., 0], pts[..., 1], check=False))


# ----------------------------------------------------------------------------------------------
# points and solid cylinders (arrays of centre x, y, base, top, radius; broadcast against points)


def inside_cylinders(cyl: Cylinders, x: ArrayLike, y: ArrayLike, z_abs: ArrayLike) -> BoolArray:
    """(..., K) True where a point lies in the closed solid cylinder k (disc of its radius between base and top)."""
    x, y, z = (np.asarray(v, dtype=np.float64)[..., None] for v in (x, y, z_abs))
    dist = np.hypot(x - cyl.cx, y - cyl.cy)
    return np.asarray((dist <= cyl.radius) & (z >= cyl.base) & (z <= cyl.top))


def first_cylinder_holding(cyl: Cylinders, x: float, y: float, z_abs: float) -> int | None:
    """Index of the first cylinder whose solid holds the point, or None."""
    hits = np.flatnonzero(inside_cylinders(cyl, x, y, z_abs))
    return int(hits[0]) if hits.size else None


def cylinder_gaps(points: ArrayLike, cyl: Cylinders) -> tuple[FloatArray, FloatArray]:
    """(..., K) radial gap (distance to the axis minus the radius) and vertical gap (above the top or below the
    base; negative inside the band) from absolute points (..., 3) to each cylinder."""
    p = np.asarray(points, dtype=np.float64)
    radial = np.hypot(p[..., 0, None] - cyl.cx, p[..., 1, None] - cyl.cy) - cyl.radius
    z = p[..., 2, None]
    return radial, np.maximum(cyl.base - z, z - cyl.top)


def cylinder_clearance(points: ArrayLike, cyl: Cylinders) -> FloatArray:
    """(..., K) signed Euclidean distance from absolute points (..., 3) to each solid cylinder; negative inside.

    Above a top face (or below a base) the distance includes the vertical gap; inside it is minus the depth
    to the nearest face.
    """
    p = np.asarray(points, dtype=np.float64)
    if cyl.count == 0:
        return np.full((*p.shape[:-1], 0), np.inf)
    radial, vertical = cylinder_gaps(p, cyl)
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(vertical, 0.0))
    return np.where((radial < 0) & (vertical < 0), np.maximum(radial, vertical), outside)


def push_out_of_cylinders(points: FloatArray, cyl: Cylinders, gap: float) -> bool:
    """Move every run of consecutive polyline points (M, 3) closer than ``gap`` to a cylinder onto that distance.

    In place; True when a point moved. A run climbs over the top when that is the shorter way; else it moves
    across its chord, all of it to the side of its point nearest the axis, so it lands on one arc in order (a
    radial push would fold a run that passes near the axis back on itself).
    """
    moved = False
    for k in range(cyl.count):
        one = cyl.subset(np.array([k]))
        radial, vertical = (g[:, 0] for g in cylinder_gaps(points, one))
        inside = (radial < gap) & (vertical < gap)
        if not inside.any():
            continue
        centre = np.array([cyl.cx[k], cyl.cy[k]])
        reach = cyl.radius[k] + gap
        edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
        for i, j in edges.reshape(-1, 2):  # the run is points[i:j]
            chord = points[min(j, points.shape[0] - 1), :2] - points[max(i - 1, 0), :2]
            length = float(np.hypot(*chord))
            normal = np.array([-chord[1], chord[0]]) / length if length > 1e-9 else np.array([0.0, 1.0])
            w = points[i:j, :2] - centre
            if w[int(np.argmin(radial[i:j]))] @ normal < 0.0:
                normal = -normal
            wn = w @ normal
            shift = np.sqrt(np.maximum(wn * wn - np.einsum("ij,ij->i", w, w) + reach * reach, 0.0)) - wn
            climb = float(cyl.top[k] + gap - points[i:j, 2].min())
            if climb < float(shift.max()):
                points[i:j, 2] = np.maximum(points[i:j, 2], cyl.top[k] + gap)
            else:
                points[i:j, :2] += shift[:, None] * normal
            moved = True
    return moved


# ----------------------------------------------------------------------------------------------
# segments and solid cylinders


def segment_band_approach(
    x0: FloatArray,
    y0: FloatArray,
    z0: FloatArray,
    sx: FloatArray,
    sy: FloatArray,
    sz: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    base: FloatArray,
    top: FloatArray,
) -> tuple[BoolArray, FloatArray]:
    """Per segment and cylinder: does the segment reach the cylinder's height band, and its closest horizontal
    approach to the axis while inside the band.

    Segments are p0 + t·s, t in [0, 1], given as broadcastable arrays (the caller adds a trailing cylinder
    axis); the segment meets the solid cylinder of radius r exactly when ``in_band & (d <= r)``. Where
    ``in_band`` is False, ``d`` is meaningless (possibly inf or nan) and must be masked by the caller.
    """
    # Parameter interval [lo, hi] ⊂ [0, 1] on which the segment is inside the cylinder's height band.
    flat = sz == 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ta = np.where(flat, -np.inf, (base - z0) / sz)
        tb = np.where(flat, np.inf, (top - z0) / sz)
    inside_flat = (z0 >= base) & (z0 <= top)
    lo = np.where(flat, np.where(inside_flat, 0.0, 1.0), np.maximum(0.0, np.minimum(ta, tb)))
    hi = np.where(flat, np.where(inside_flat, 1.0, 0.0), np.minimum(1.0, np.maximum(ta, tb)))
    in_band = np.where(flat, inside_flat, lo <= hi)
    # Closest horizontal approach to the axis over that interval (a clamped quadratic minimum).
    wx, wy = x0 - cx, y0 - cy
    a = sx * sx + sy * sy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(a > 0.0, -(wx * sx + wy * sy) / a, 0.0)
    t = np.minimum(np.maximum(t, lo), hi)
    # Where the band interval is empty, t can be huge; those entries are masked by the caller.
    with np.errstate(over="ignore", invalid="ignore"):
        d = np.sqrt((wx + t * sx) ** 2 + (wy + t * sy) ** 2)
    return np.asarray(in_band), np.asarray(d)


def segments_hit_cylinders(cyl: Cylinders, p0: ArrayLike, p1: ArrayLike) -> BoolArray:
    """(...,) True where the segment p0 -> p1 (absolute, (..., 3) each) meets any of the solid cylinders."""
    a = np.asarray(p0, dtype=np.float64)
    s = np.asarray(p1, dtype=np.float64) - a
    if cyl.count == 0:
        return np.zeros(a.shape[:-1], dtype=bool)
    x0, y0, z0 = (a[..., i, None] for i in range(3))
    sx, sy, sz = (s[..., i, None] for i in range(3))
    in_band, d = segment_band_approach(x0, y0, z0, sx, sy, sz, cyl.cx, cyl.cy, cyl.base, cyl.top)
    return np.asarray((in_band & (d <= cyl.radius)).any(axis=-1))


#: Golden-section steps of :func:`segments_solid_depth` (the bracket shrinks to 0.618^40 ≈ 4e-9 of the segment).
DEPTH_STEPS = 40
#: The depth given to a segment that meets a solid only on its surface (the solids are closed, so touching is
#: meeting): the violation measure is positive exactly when the cost calls the path infeasible.
DEPTH_FLOOR = 1e-9
_GOLDEN = 0.6180339887498949


def segments_solid_depth(cyl: Cylinders, p0: ArrayLike, p1: ArrayLike) -> FloatArray:
    """(..., K) how deep the segment p0 -> p1 (absolute, (..., 3) each) enters each solid cylinder; 0 where it
    does not meet it, at least :data:`DEPTH_FLOOR` where it does (the test of :func:`segments_hit_cylinders`).

    The depth is that of the segment's deepest point, a point's depth being its distance to the solid's surface
    (the least of radius minus distance to the axis, height above the base, depth below the top). Along the
    segment that is a minimum of concave functions, so a golden-section search over the part inside the height
    band finds its maximum.
    """
    a = np.asarray(p0, dtype=np.float64)
    s = np.asarray(p1, dtype=np.float64) - a
    if cyl.count == 0:
        return np.zeros((*a.shape[:-1], 0))
    x0, y0, z0 = (a[..., i, None] for i in range(3))
    sx, sy, sz = (s[..., i, None] for i in range(3))
    in_band, d = segment_band_approach(x0, y0, z0, sx, sy, sz, cyl.cx, cyl.cy, cyl.base, cyl.top)
    hit = in_band & (d <= cyl.radius)
    flat = sz == 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ta = np.where(flat, 0.0, (cyl.base - z0) / sz)
        tb = np.where(flat, 1.0, (cyl.top - z0) / sz)
    lo = np.where(hit, np.maximum(0.0, np.minimum(ta, tb)), 0.0)
    hi = np.where(hit, np.minimum(1.0, np.maximum(ta, tb)), 0.0)

    def depth(t: FloatArray) -> FloatArray:
        radial = cyl.radius - np.hypot(x0 + t * sx - cyl.cx, y0 + t * sy - cyl.cy)
        z = z0 + t * sz
        return np.asarray(np.minimum(radial, np.minimum(z - cyl.base, cyl.top - z)))

    best = np.maximum(depth(lo), depth(hi))
    left, right = lo, hi
    for _ in range(DEPTH_STEPS):
        m1 = right - _GOLDEN * (right - left)
        m2 = left + _GOLDEN * (right - left)
        d1, d2 = depth(m1), depth(m2)
        best = np.maximum(best, np.maximum(d1, d2))
        keep_left = d1 >= d2
        right = np.where(keep_left, m2, right)
        left = np.where(keep_left, left, m1)
    return np.where(hit, np.maximum(best, DEPTH_FLOOR), 0.0)


# ----------------------------------------------------------------------------------------------
# the terrain under a segment


def segment_ground_profile(terrain: Terrain, p0: ArrayLike, p1: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Lowest and highest height above the ground along each straight segment p0 -> p1 (absolute, (S, 3)).

    Exact over the DEM's cells: the segment's horizontal projection is cut where it crosses a cell edge
    (the edges of :meth:`Terrain.cell_index`, an Amanatides–Woo traversal done for all segments at once);
    on each piece the altitude is linear, so its extremes above that cell's ground are at the piece's ends.
    Segments should lie on the map (cells off it are clamped to the edge, as the look-up does).
    """
    a = np.asarray(p0, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(p1, dtype=np.float64).reshape(-1, 3)
    nseg = a.shape[0]
    if nseg == 0:
        return np.empty(0), np.empty(0)
    ga = np.stack(terrain.cell_coordinates(a[:, 0], a[:, 1]), axis=1)  # continuous cell coordinates (col, row)
    gb = np.stack(terrain.cell_coordinates(b[:, 0], b[:, 1]), axis=1)
    ka, kb = np.floor(ga), np.floor(gb)
    crossings = np.abs(kb - ka).astype(np.intp)  # (S, 2) edges crossed along each axis
    per_seg = crossings.sum(axis=1)
    # t of every edge crossing: for an increasing coordinate edges ka+1 .. kb, decreasing ka .. kb+1.
    ts = [np.zeros(nseg), np.ones(nseg)]
    owners = [np.arange(nseg), np.arange(nseg)]
    for axis in (0, 1):
        cnt = crossings[:, axis]
        seg = np.repeat(np.arange(nseg), cnt)
        step = np.arange(seg.shape[0]) - np.repeat(np.cumsum(cnt) - cnt, cnt)  # 0 .. cnt-1 within a segment
        up = kb[seg, axis] > ka[seg, axis]
        edge = np.where(up, ka[seg, axis] + 1.0 + step, ka[seg, axis] - step)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (edge - ga[seg, axis]) / (gb[seg, axis] - ga[seg, axis])
        ts.append(np.clip(t, 0.0, 1.0))
        owners.append(seg)
    t_all = np.concatenate(ts)
    owner = np.concatenate(owners)
    order = np.lexsort((t_all, owner))
    t_all, owner = t_all[order], owner[order]
    # Pieces between consecutive cut points of the same segment: per_seg + 1 of them per segment.
    t_lo, t_hi = t_all[:-1], t_all[1:]
    keep = owner[:-1] == owner[1:]
    t_lo, t_hi, seg = t_lo[keep], t_hi[keep], owner[:-1][keep]
    mid = 0.5 * (t_lo + t_hi)
    d = b - a
    mx = a[seg, 0] + mid * d[seg, 0]
    my = a[seg, 1] + mid * d[seg, 1]
    ground = terrain.height_at(mx, my, check=False)
    z_lo = _along(a[seg, 2], b[seg, 2], t_lo)
    z_hi = _along(a[seg, 2], b[seg, 2], t_hi)
    low = np.minimum(z_lo, z_hi) - ground
    high = np.maximum(z_lo, z_hi) - ground
    starts = np.cumsum(per_seg + 1) - (per_seg + 1)
    return np.minimum.reduceat(low, starts), np.maximum.reduceat(high, starts)


def _along(z0: FloatArray, z1: FloatArray, t: FloatArray) -> FloatArray:
    """Altitude at parameter t of a segment, exact at both ends (t = 0 gives z0 and t = 1 gives z1)."""
    return np.where(t <= 0.5, z0 + t * (z1 - z0), z1 - (1.0 - t) * (z1 - z0))


def polyline_ground_profile(terrain: Terrain, points_abs: ArrayLike) -> tuple[float, float]:
    """Lowest and highest height above the ground along a polyline (absolute (M, 3)), over every cell it crosses."""
    pts = np.asarray(points_abs, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 2:
        h = above_ground(terrain, pts)
        return (float(h.min()), float(h.max())) if h.size else (np.inf, -np.inf)
    low, high = segment_ground_profile(terrain, pts[:-1], pts[1:])
    return float(low.min()), float(high.max())
