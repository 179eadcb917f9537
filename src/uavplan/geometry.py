"""The geometry every module shares: absolute altitude, cylinder membership and clearance, segment–cylinder
intersection, and the terrain under a segment, cell by cell.

The cost (numpy backend), repair, the flight-path verification, the DWA and the figures call these; the numba
kernels (``_cost_numba``, ``_path_numba``) keep their own copies, tested equal to these on random inputs.

Conventions: points are ``(..., 3)`` arrays of map x, y and an altitude; "absolute" altitude is height above
the datum (z above ground + the ground of the point's DEM cell, the cell chosen by :meth:`Terrain.cell_index`).
A cylinder is solid: a disc of its radius between its base and top altitudes, both closed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

# the obstacle kinds, re-exported
from .world.obstacles import Cylinders, Prisms, ray_crossings
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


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


def _band_interval(
    z0: FloatArray, sz: FloatArray, base: FloatArray, top: FloatArray
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Whether the segment z0 + t·sz, t in [0, 1], reaches the band [base, top], and the interval [lo, hi] where
    it is inside it (the arithmetic of :func:`segment_band_approach`)."""
    flat = sz == 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ta = np.where(flat, -np.inf, (base - z0) / sz)
        tb = np.where(flat, np.inf, (top - z0) / sz)
    inside_flat = (z0 >= base) & (z0 <= top)
    lo = np.where(flat, np.where(inside_flat, 0.0, 1.0), np.maximum(0.0, np.minimum(ta, tb)))
    hi = np.where(flat, np.where(inside_flat, 1.0, 0.0), np.minimum(1.0, np.maximum(ta, tb)))
    return np.asarray(np.where(flat, inside_flat, lo <= hi)), np.asarray(lo), np.asarray(hi)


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
    in_band, lo, hi = _band_interval(z0, sz, base, top)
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


#: Golden-section steps of the prisms' depth (:func:`segments_prism_depth`; the bracket shrinks to 0.618^40 ≈ 4e-9
#: of the segment). A cylinder's depth is in closed form.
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
    segment that is a minimum of concave functions, so over the part inside the height band it peaks at an end,
    at the closest approach to the axis, at the middle of the band or where the radial term meets one of the two
    linear ones (a quadratic): the greatest depth at those points, in closed form (:func:`_cylinder_peaks`).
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
    for t in _cylinder_peaks(x0, y0, z0, sx, sy, sz, cyl):
        # a parameter off the band interval (or not a number: a degenerate segment) is clamped to it, or lo
        best = np.maximum(best, depth(np.where(np.isfinite(t), np.minimum(np.maximum(t, lo), hi), lo)))
    return np.where(hit, np.maximum(best, DEPTH_FLOOR), 0.0)


def _cylinder_peaks(
    x0: FloatArray, y0: FloatArray, z0: FloatArray, sx: FloatArray, sy: FloatArray, sz: FloatArray, cyl: Cylinders
) -> list[FloatArray]:
    """The parameters t where a segment's depth into a solid cylinder (radius R, base to top) may peak inside the
    band: the closest approach to the axis, the middle of the band, and where R - |p(t) - axis| meets z(t) - base
    or top - z(t). For a linear term alpha + beta t, squaring R - alpha - beta t = |p(t) - axis| gives
    (a - beta^2) t^2 + 2 (b + k beta) t + (c - k^2) = 0 with k = R - alpha, a = |s|^2, b = (p0 - axis) . s,
    c = |p0 - axis|^2 (horizontal); both roots, by the stable formula (a root that does not solve the unsquared
    equation is still a point of the segment: its depth is only lower). Non-finite where undefined. The numba
    kernel (``_cost_numba.solid_depth``) computes the same, operation for operation."""
    ex, ey = x0 - cyl.cx, y0 - cyl.cy
    a = sx * sx + sy * sy
    b = ex * sx + ey * sy
    c = ex * ex + ey * ey
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        peaks = [-b / a, (0.5 * (cyl.base + cyl.top) - z0) / sz]
        for alpha, beta in ((z0 - cyl.base, sz), (cyl.top - z0, -sz)):
            k = cyl.radius - alpha
            qa = a - beta * beta
            qb = b + k * beta
            qc = c - k * k
            q = -(qb + np.copysign(np.sqrt(qb * qb - qa * qc), qb))
            peaks += [q / qa, qc / q]
    return [np.asarray(t) for t in peaks]


def _deepest(depth: Callable[[FloatArray], FloatArray], lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The greatest ``depth(t)`` found by :data:`DEPTH_STEPS` golden-section steps over t in [lo, hi] (ends
    included): the maximum of a concave function, elementwise."""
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
    return np.asarray(best)


# ----------------------------------------------------------------------------------------------
# points, segments and solid prisms (extruded footprints with holes; pad = horizontal reach beyond the footprint)

#: Point-edge pairs per block of the prism functions (bounds the (points, edges) temporaries to 8 MB each).
_PRISM_BLOCK = 1 << 20


def _edge_table(pr: Prisms) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray, BoolArray]:
    """Edge columns x0, y0, x1, y1, each prism's first edge (clamped for reduceat) and which prisms have none."""
    table, offsets = pr.edges()
    starts = np.minimum(offsets[:-1], max(table.shape[0] - 1, 0))
    return table[:, 0], table[:, 1], table[:, 2], table[:, 3], starts, offsets[1:] == offsets[:-1]


def _point_edge_distance(
    px: FloatArray, py: FloatArray, x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray
) -> FloatArray:
    """Distance from points to edges (broadcast); a degenerate edge (both ends equal) is its one point."""
    ex, ey = x1 - x0, y1 - y0
    wx, wy = px - x0, py - y0
    length2 = ex * ex + ey * ey
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(length2 > 0.0, (wx * ex + wy * ey) / length2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.hypot(wx - t * ex, wy - t * ey))


def _per_prism(values: NDArray[Any], starts: IntArray, empty: BoolArray, op: np.ufunc, fill: float) -> NDArray[Any]:
    """Reduce (n, E) per-edge values to (n, P) per prism with ``op`` (prisms without edges get ``fill``)."""
    if values.shape[1] == 0:
        return np.full((values.shape[0], starts.shape[0]), fill)
    out = op.reduceat(values, starts, axis=1)
    out[:, empty] = fill
    return np.asarray(out)


def _block_rows(edges: int) -> int:
    """Rows (points or segments) per block of at most :data:`_PRISM_BLOCK` row-edge pairs."""
    return max(1, _PRISM_BLOCK // max(edges, 1))


def footprint_distance(pr: Prisms, x: ArrayLike, y: ArrayLike) -> FloatArray:
    """(..., P) signed horizontal distance from points to each footprint: negative inside (even-odd rule over
    its rings, holes outside), the pad not subtracted."""
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    shape = bx.shape
    fx, fy = bx.reshape(-1, 1), by.reshape(-1, 1)
    x0, y0, x1, y1, starts, empty = _edge_table(pr)
    out = np.empty((fx.shape[0], pr.count))
    step = _block_rows(x0.shape[0])
    for lo in range(0, fx.shape[0], step):
        px, py = fx[lo : lo + step], fy[lo : lo + step]
        dist = _per_prism(_point_edge_distance(px, py, x0, y0, x1, y1), starts, empty, np.minimum, np.inf)
        crossings = ray_crossings(px, py, x0, y0, x1, y1).astype(np.int64)
        inside = _per_prism(crossings, starts, empty, np.add, 0) % 2 == 1
        out[lo : lo + step] = np.where(inside, -dist, dist)
    return out.reshape(*shape, pr.count)


def own_edges(pr: Prisms, which: NDArray[np.integer[Any]]) -> tuple[IntArray, IntArray, IntArray]:
    """Every edge of prism ``which[h]`` for each h: (owner h, edge index into ``pr.edges()``) per row, grouped by
    h in order, and where each h's rows start (for ``reduceat``; every prism has at least one edge)."""
    _, offsets = pr.edges()
    count = offsets[which + 1] - offsets[which]
    owner = np.repeat(np.arange(which.shape[0]), count)
    first = np.cumsum(count) - count
    return owner, offsets[which][owner] + np.arange(owner.shape[0]) - first[owner], first


def _own_footprint_distance(pr: Prisms, which: IntArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """(H,) signed distance from point h to the footprint of prism ``which[h]`` only (pairs of points and own edges)."""
    pair_point, pair_edge, first = own_edges(pr, which)
    x0, y0, x1, y1 = (pr.edges()[0][pair_edge, i] for i in range(4))
    px, py = x[pair_point], y[pair_point]
    dist = np.minimum.reduceat(_point_edge_distance(px, py, x0, y0, x1, y1), first)
    inside = np.add.reduceat(ray_crossings(px, py, x0, y0, x1, y1).astype(np.int64), first) % 2 == 1
    return np.asarray(np.where(inside, -dist, dist))


def prisms_covering(pr: Prisms, x: ArrayLike, y: ArrayLike) -> tuple[IntArray, IntArray]:
    """The pairs (point, prism) where the footprint grown by its pad holds the point horizontally (points
    flattened, row-major), in order of point then prism.

    Sparse: only the prisms whose grown bbox holds a point are measured, on their own edges (a city's thousands
    of buildings cost a bbox test each).
    """
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    fx, fy = bx.ravel(), by.ravel()
    b = pr.bounds()
    lo_x, hi_x, lo_y, hi_y = b[:, 0] - pr.pad, b[:, 2] + pr.pad, b[:, 1] - pr.pad, b[:, 3] + pr.pad
    points: list[IntArray] = []
    prisms: list[IntArray] = []
    step = _block_rows(pr.count)
    for lo in range(0, fx.shape[0], step):
        px, py = fx[lo : lo + step, None], fy[lo : lo + step, None]
        near = (px >= lo_x) & (px <= hi_x) & (py >= lo_y) & (py <= hi_y)
        pi, pp = np.nonzero(near)
        if pi.size:
            keep = _own_footprint_distance(pr, pp, px[pi, 0], py[pi, 0]) <= pr.pad[pp]
            points.append(pi[keep] + lo)
            prisms.append(pp[keep])
    if not points:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    return np.concatenate(points).astype(np.int64), np.concatenate(prisms).astype(np.int64)


def inside_prisms(pr: Prisms, x: ArrayLike, y: ArrayLike, z_abs: ArrayLike) -> BoolArray:
    """(..., P) True where a point lies in the closed solid prism p (footprint grown by its pad, base to top)."""
    bx, by, bz = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z_abs)))
    out = np.zeros((bx.size, pr.count), dtype=bool)
    pi, pp = prisms_covering(pr, bx, by)
    z = bz.ravel()[pi]
    out[pi, pp] = (z >= pr.base[pp]) & (z <= pr.top[pp])
    return out.reshape(*bx.shape, pr.count)


def first_prism_holding(pr: Prisms, x: float, y: float, z_abs: float) -> int | None:
    """Index of the first prism whose solid holds the point, or None."""
    hits = np.flatnonzero(inside_prisms(pr, x, y, z_abs))
    return int(hits[0]) if hits.size else None


def prism_clearance(points: ArrayLike, pr: Prisms) -> FloatArray:
    """(..., P) signed Euclidean distance from absolute points (..., 3) to each solid prism (pad included);
    negative inside (minus the depth to the nearest face), as :func:`cylinder_clearance`."""
    p = np.asarray(points, dtype=np.float64)
    if pr.count == 0:
        return np.full((*p.shape[:-1], 0), np.inf)
    horizontal = footprint_distance(pr, p[..., 0], p[..., 1]) - pr.pad
    z = p[..., 2, None]
    vertical = np.maximum(pr.base - z, z - pr.top)
    outside = np.hypot(np.maximum(horizontal, 0.0), np.maximum(vertical, 0.0))
    return np.asarray(np.where((horizontal < 0) & (vertical < 0), np.maximum(horizontal, vertical), outside))


def _segment_edge_distance(
    ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray,
    x0: FloatArray, y0: FloatArray, x1: FloatArray, y1: FloatArray,
) -> FloatArray:  # fmt: skip
    """Distance between segments a-b and edges (broadcast): 0 where they cross, else the least of the four
    end-to-other-segment distances (touching and overlapping pairs give 0 through those)."""
    sx, sy = bx - ax, by - ay
    ex, ey = x1 - x0, y1 - y0
    o1 = np.sign(sx * (y0 - ay) - sy * (x0 - ax))
    o2 = np.sign(sx * (y1 - ay) - sy * (x1 - ax))
    o3 = np.sign(ex * (ay - y0) - ey * (ax - x0))
    o4 = np.sign(ex * (by - y0) - ey * (bx - x0))
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    ends = np.minimum(
        np.minimum(_point_edge_distance(ax, ay, x0, y0, x1, y1), _point_edge_distance(bx, by, x0, y0, x1, y1)),
        np.minimum(_point_edge_distance(x0, y0, ax, ay, bx, by), _point_edge_distance(x1, y1, ax, ay, bx, by)),
    )
    return np.asarray(np.where(proper, 0.0, ends))


def segment_prism_approach(pr: Prisms, p0: ArrayLike, p1: ArrayLike) -> tuple[BoolArray, FloatArray]:
    """Per segment p0 -> p1 (absolute, (..., 3) each) and prism: does the segment reach the prism's height band,
    and the least horizontal distance from the part of it inside the band to the footprint ((..., P) each).

    The distance is exact: 0 when that part crosses an edge or has an end inside the footprint (even-odd), else
    the least segment-edge distance. The segment meets the solid exactly when ``in_band & (d <= pad)``; where
    ``in_band`` is False, ``d`` is inf.
    """
    a, b = np.broadcast_arrays(np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64))
    shape = a.shape[:-1]
    a, s = a.reshape(-1, 3), (b - a).reshape(-1, 3)
    count = pr.count
    x0, y0, x1, y1, starts, empty = _edge_table(pr)
    _, offsets = pr.edges()
    owner = np.repeat(np.arange(count), np.diff(offsets))  # the prism of each edge
    in_band = np.empty((a.shape[0], count), dtype=bool)
    d = np.empty((a.shape[0], count))
    step = _block_rows(x0.shape[0])
    for lo_row in range(0, a.shape[0], step):
        sa, ss = a[lo_row : lo_row + step], s[lo_row : lo_row + step]
        band, lo, hi = _band_interval(sa[:, 2, None], ss[:, 2, None], pr.base, pr.top)
        lo, hi = np.where(band, lo, 0.0), np.where(band, hi, 0.0)
        # the part inside each prism's band, per prism (n, P), then per edge (n, E)
        ax, ay = sa[:, 0, None] + lo * ss[:, 0, None], sa[:, 1, None] + lo * ss[:, 1, None]
        bx, by = sa[:, 0, None] + hi * ss[:, 0, None], sa[:, 1, None] + hi * ss[:, 1, None]
        eax, eay, ebx, eby = ax[:, owner], ay[:, owner], bx[:, owner], by[:, owner]
        dist = _per_prism(_segment_edge_distance(eax, eay, ebx, eby, x0, y0, x1, y1), starts, empty, np.minimum, np.inf)
        crossings = ray_crossings(eax, eay, x0, y0, x1, y1).astype(np.int64)
        inside = _per_prism(crossings, starts, empty, np.add, 0) % 2 == 1
        in_band[lo_row : lo_row + step] = band
        d[lo_row : lo_row + step] = np.where(band, np.where(inside, 0.0, dist), np.inf)
    return in_band.reshape(*shape, count), d.reshape(*shape, count)


def _segment_prism_hits(pr: Prisms, a: FloatArray, s: FloatArray) -> tuple[IntArray, IntArray]:
    """The pairs (segment, prism) where the segment a + t·s ((N, 3) each) meets the solid, in order: the test of
    :func:`segment_prism_approach` (the same arithmetic) on the pairs whose bboxes and bands overlap only."""
    b = pr.bounds()
    x0, y0, z0 = a[:, 0], a[:, 1], a[:, 2]
    x1, y1, z1 = x0 + s[:, 0], y0 + s[:, 1], z0 + s[:, 2]
    rows_list: list[IntArray] = []
    cols_list: list[IntArray] = []
    step = _block_rows(pr.count)
    for lo in range(0, a.shape[0], step):
        sl = slice(lo, lo + step)
        xlo, xhi = np.minimum(x0[sl], x1[sl])[:, None], np.maximum(x0[sl], x1[sl])[:, None]
        ylo, yhi = np.minimum(y0[sl], y1[sl])[:, None], np.maximum(y0[sl], y1[sl])[:, None]
        zlo, zhi = np.minimum(z0[sl], z1[sl])[:, None], np.maximum(z0[sl], z1[sl])[:, None]
        far = (b[:, 0] - xhi > pr.pad) | (xlo - b[:, 2] > pr.pad) | (b[:, 1] - yhi > pr.pad) | (ylo - b[:, 3] > pr.pad)
        r, c = np.nonzero(~far & (zhi >= pr.base) & (zlo <= pr.top))
        rows_list.append(r + lo)
        cols_list.append(c)
    rows = np.concatenate(rows_list).astype(np.int64) if rows_list else np.empty(0, dtype=np.int64)
    cols = np.concatenate(cols_list).astype(np.int64) if cols_list else np.empty(0, dtype=np.int64)
    if rows.size == 0:
        return rows, cols
    band, lo_t, hi_t = _band_interval(z0[rows], s[rows, 2], pr.base[cols], pr.top[cols])
    rows, cols, lo_t, hi_t = rows[band], cols[band], lo_t[band], hi_t[band]
    if rows.size == 0:
        return rows, cols
    ax, ay = x0[rows] + lo_t * s[rows, 0], y0[rows] + lo_t * s[rows, 1]
    bx, by = x0[rows] + hi_t * s[rows, 0], y0[rows] + hi_t * s[rows, 1]
    # every pair against its prism's own edges
    pair, edge, first = own_edges(pr, cols)
    ex0, ey0, ex1, ey1 = (pr.edges()[0][edge, i] for i in range(4))
    gaps = _segment_edge_distance(ax[pair], ay[pair], bx[pair], by[pair], ex0, ey0, ex1, ey1)
    dist = np.minimum.reduceat(gaps, first)
    inside = np.add.reduceat(ray_crossings(ax[pair], ay[pair], ex0, ey0, ex1, ey1).astype(np.int64), first) % 2 == 1
    hit = np.where(inside, 0.0, dist) <= pr.pad[cols]
    return rows[hit], cols[hit]


def segments_hit_prisms(pr: Prisms, p0: ArrayLike, p1: ArrayLike) -> BoolArray:
    """(...,) True where the segment p0 -> p1 (absolute, (..., 3) each) meets any of the solid prisms.

    Sparse: only the prisms whose bbox (grown by the pad) and band overlap the segment's are measured."""
    a, b = np.broadcast_arrays(np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64))
    out = np.zeros(a.shape[:-1], dtype=bool)
    if pr.count == 0 or out.size == 0:
        return out
    rows, _ = _segment_prism_hits(pr, a.reshape(-1, 3), (b - a).reshape(-1, 3))
    out.reshape(-1)[rows] = True
    return out


def segments_prism_depth(pr: Prisms, p0: ArrayLike, p1: ArrayLike) -> FloatArray:
    """(..., P) how deep the segment p0 -> p1 (absolute, (..., 3) each) enters each solid prism; 0 where it does
    not meet it, at least :data:`DEPTH_FLOOR` where it does (the test of :func:`segments_hit_prisms`).

    A point's depth is the least of pad minus its signed footprint distance, its height above the base and its
    depth below the top; the segment's is found by a golden-section search (:func:`_deepest`) over the part inside
    the band (the deepest point for a convex footprint, where the depth is concave along the segment; a lower
    bound for a concave one).
    """
    a, b = np.broadcast_arrays(np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64))
    shape = a.shape[:-1]
    if pr.count == 0:
        return np.zeros((*shape, 0))
    a, s = a.reshape(-1, 3), (b - a).reshape(-1, 3)
    rows, cols = _segment_prism_hits(pr, a, s)
    out = np.zeros((a.shape[0], pr.count))
    if rows.size == 0:
        return out.reshape(*shape, pr.count)
    x0, y0, z0 = (a[rows, i] for i in range(3))
    sx, sy, sz = (s[rows, i] for i in range(3))
    base, top, pad = pr.base[cols], pr.top[cols], pr.pad[cols]
    _, lo, hi = _band_interval(z0, sz, base, top)

    def depth(t: FloatArray) -> FloatArray:
        sd = _own_footprint_distance(pr, cols, x0 + t * sx, y0 + t * sy)
        z = z0 + t * sz
        return np.asarray(np.minimum(pad - sd, np.minimum(z - base, top - z)))

    out[rows, cols] = np.maximum(_deepest(depth, lo, hi), DEPTH_FLOOR)
    return out.reshape(*shape, pr.count)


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


# ----------------------------------------------------------------------------------------------
# points and prisms: the gaps and the push of the flight checks and the DWA (after the prism core above)


def prism_gaps(points: ArrayLike, pr: Prisms) -> tuple[FloatArray, FloatArray]:
    """(..., P) horizontal gap (signed footprint distance minus the pad) and vertical gap (above the top or below
    the base; negative inside the band) from absolute points (..., 3) to each prism, as :func:`cylinder_gaps`."""
    p = np.asarray(points, dtype=np.float64)
    horizontal = footprint_distance(pr, p[..., 0], p[..., 1]) - pr.pad
    z = p[..., 2, None]
    return horizontal, np.maximum(pr.base - z, z - pr.top)


def nearest_on_footprint(pr: Prisms, p: int, x: FloatArray, y: FloatArray) -> FloatArray:
    """(n, 2) the point of prism p's footprint boundary (any of its rings) nearest to each point (x, y)."""
    table, offsets = pr.edges()
    e = table[offsets[p] : offsets[p + 1]]
    x0, y0, ex, ey = e[:, 0], e[:, 1], e[:, 2] - e[:, 0], e[:, 3] - e[:, 1]
    wx, wy = x[:, None] - x0, y[:, None] - y0
    length2 = ex * ex + ey * ey
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(length2 > 0.0, (wx * ex + wy * ey) / length2, 0.0), 0.0, 1.0)
    qx, qy = x0 + t * ex, y0 + t * ey
    best = np.argmin(np.hypot(x[:, None] - qx, y[:, None] - qy), axis=1)
    rows = np.arange(x.shape[0])
    return np.stack([qx[rows, best], qy[rows, best]], axis=1)


def push_out_of_prisms(points: FloatArray, pr: Prisms, gap: float) -> bool:
    """Move every run of consecutive polyline points (M, 3) closer than ``gap`` to a prism onto that distance.

    In place; True when a point moved. A run climbs over the top when that is the shorter way; else each point
    moves straight away from its nearest footprint boundary point to ``pad + gap`` from it (out of the footprint
    for a point inside it). Meant for a path already clear of the solid and too close to it, as the DWA's
    reference is: a run across a footprint lands on its nearer sides, which no push can make a detour of.
    """
    moved = False
    for k in range(pr.count):
        one = pr.subset(np.array([k]))
        horizontal, vertical = (g[:, 0] for g in prism_gaps(points, one))
        inside = (horizontal < gap) & (vertical < gap)
        if not inside.any():
            continue
        reach = float(pr.pad[k]) + gap
        edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
        for i, j in edges.reshape(-1, 2):  # the run is points[i:j]
            run = points[i:j]
            q = nearest_on_footprint(pr, k, run[:, 0], run[:, 1])
            away = run[:, :2] - q
            dist = np.hypot(away[:, 0], away[:, 1])
            signed = horizontal[i:j] + pr.pad[k]  # the signed footprint distance: negative inside
            # Outward: away from the boundary outside the footprint, towards (and through) it inside.
            unit = np.where((signed < 0.0)[:, None], -away, away) / np.maximum(dist, 1e-12)[:, None]
            shift = reach - signed
            climb = float(pr.top[k] + gap - run[:, 2].min())
            if climb < float(shift.max()):
                points[i:j, 2] = np.maximum(run[:, 2], pr.top[k] + gap)
            else:
                points[i:j, :2] = q + unit * reach
            moved = True
    return moved
