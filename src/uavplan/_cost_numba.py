"""numba kernel of the flight cost; mirrors ``cost._terms_numpy`` operation for operation."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import cgutils
from numba.cpython.unsafe.numbers import leading_zeros
from numba.extending import intrinsic

from ._index_numba import edge_t, next_cut, segment_candidates, sort_ids, walk_start
from ._prism_numba import band_interval as _band_interval
from ._prism_numba import hits_prisms, prism_threat, prisms_depth


@njit(cache=True)
def _cell_of(elev: np.ndarray, x: float, y: float, cell: float, shift: float) -> tuple[int, int]:
    """``Terrain.cell_index``: column ⌊x / cell + shift⌋ - 1 clamped (cell 1, shift 0.5: MATLAB's round)."""
    col = int(math.floor(x / cell + shift)) - 1  # noqa: RUF046 (numba needs the explicit int)
    row = int(math.floor(y / cell + shift)) - 1  # noqa: RUF046
    return min(max(row, 0), elev.shape[0] - 1), min(max(col, 0), elev.shape[1] - 1)


@njit(cache=True)
def _ground(elev: np.ndarray, x: float, y: float, cell: float, shift: float) -> float:
    """``Terrain.height_at``."""
    row, col = _cell_of(elev, x, y, cell, shift)
    return elev[row, col]


@njit(cache=True)
def _along(z0: float, z1: float, t: float) -> float:
    """``geometry._along``: altitude at t, exact at both ends."""
    if t <= 0.5:
        return z0 + t * (z1 - z0)
    return z1 - (1.0 - t) * (z1 - z0)


@njit(cache=True)
def segment_ground_profile(elev, x0, y0, z0, x1, y1, z1, cell, shift, stop_below=-math.inf, stop_above=math.inf):
    """``geometry.segment_ground_profile`` for one segment: (lowest, highest) height above the ground.

    An Amanatides–Woo walk: the next x and y cell-edge crossings are merged in order of t, and every
    piece between two cuts is scored against the cell of its midpoint, with the same arithmetic as numpy.
    The walk stops early once the lowest height is below ``stop_below`` or the highest above ``stop_above``.
    """
    gx0, gy0, gx1, gy1, kx0, ky0, nx, ny, upx, upy = walk_start(x0, y0, x1, y1, 0.0, 0.0, cell, shift - 1.0)
    dx = x1 - x0
    dy = y1 - y0
    low = math.inf
    high = -math.inf
    ix = 0
    iy = 0
    t_prev = 0.0
    for _ in range(nx + ny + 1):
        t_cut, ix, iy, _last = next_cut(ix, iy, nx, ny, kx0, ky0, upx, upy, gx0, gy0, gx1, gy1)
        mid = 0.5 * (t_prev + t_cut)
        ground = _ground(elev, x0 + mid * dx, y0 + mid * dy, cell, shift)
        za = _along(z0, z1, t_prev)
        zb = _along(z0, z1, t_cut)
        low = min(low, min(za, zb) - ground)
        high = max(high, max(za, zb) - ground)
        if low < stop_below or high > stop_above:
            break
        t_prev = t_cut
    return low, high


@intrinsic
def borrowed(typingctx, arr):
    """``arr`` as a view without its reference count, for a hot loop to pass to a function that only reads it
    while the caller holds ``arr``: numba increments and decrements the count of every array it passes to a call,
    atomic operations that cost a tenth of a hard segment's closer look (measured); on a null count it skips them."""

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        out = context.make_array(sig.return_type)(context, builder)
        for field in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, field, getattr(src, field))
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        return out._getvalue()

    return arr(arr), codegen


#: Cells per chunk of the pyramid check's finest pieces (walked exactly when their bound does not clear them); the
#: slack of every bound test, far above float noise.
WALK_CHUNK = 8
_BOUND_SLACK = 1e-9

#: The terrain pyramid's layout (``spatial_index.PYRAMID_BLOCK``, ``PYRAMID_FINEST``, ``PYRAMID_HEADER``): strides
#: per window, the finest level, the entries of ``meta`` before the level tables'.
PYRAMID_BLOCK = 2
PYRAMID_FINEST = 1
PYRAMID_HEADER = 6
_BLOCK_BITS = PYRAMID_BLOCK.bit_length() - 1


@njit(cache=True, inline="always")
def _axis_level(first, last):
    """The finest pyramid level (along one axis) at which the windows from the first stride of [first, last] and
    from its last stride but PYRAMID_BLOCK - 1 meet: the cells span at most 2 PYRAMID_BLOCK strides. From the
    extent's bit length, then one level coarser when the ends fall too far apart. Inlined."""
    m = max(PYRAMID_FINEST, 63 - leading_zeros(np.int64(last - first)) - _BLOCK_BITS)
    return m + ((last >> m) - (first >> m) >= 2 * PYRAMID_BLOCK)


@njit(cache=True, inline="always")
def ground_bounds(pyr, meta, r0, r1, c0, c1):
    """(highest, lowest) ground over the cells [r0, r1] x [c0, c1], or a little beyond, from the terrain pyramid
    (``spatial_index.terrain_pyramid``): per axis, the level whose windows from the box's first and last strides
    cover it (:func:`_axis_level`), so four reads of one table. Inlined: the hot loops call it once per
    box."""
    mr = _axis_level(r0, r1)
    mc = _axis_level(c0, c1)
    # Unsigned indices (all are >= 0): numba then drops its negative-index wrap-around, a quarter of the work.
    at = PYRAMID_HEADER + 3 * ((mr - PYRAMID_FINEST) * meta[np.uint64(1)] + (mc - PYRAMID_FINEST))
    off = meta[np.uint64(at)]
    width = meta[np.uint64(at + 2)]
    i1 = r0 >> mr
    i2 = max(i1, (r1 >> mr) - (PYRAMID_BLOCK - 1))
    j1 = 2 * (c0 >> mc)
    j2 = max(j1, 2 * ((c1 >> mc) - (PYRAMID_BLOCK - 1)))
    a = 2 * (off + i1 * width)
    b = 2 * (off + i2 * width)
    p, q, r, s = np.uint64(a + j1), np.uint64(a + j2), np.uint64(b + j1), np.uint64(b + j2)
    hi = max(max(pyr[p], pyr[q]), max(pyr[r], pyr[s]))
    lo = min(min(pyr[p + np.uint64(1)], pyr[q + np.uint64(1)]), min(pyr[r + np.uint64(1)], pyr[s + np.uint64(1)]))
    return hi, lo


@njit(cache=True, inline="always")
def box_bounds(pyr, meta, r0, r1, c0, c1):
    """(highest, lowest) ground over the whole coarse blocks that hold the cells [r0, r1] x [c0, c1], in one read
    each (the pyramid's box table, ``spatial_index._range_box_table``): coarser than :func:`ground_bounds` for a
    short box, tighter for a long segment's, and cheaper. Inlined."""
    shift = meta[np.uint64(2)]
    r_lo = r0 >> shift
    r_hi = r1 >> shift
    c_lo = c0 >> shift
    c_hi = c1 >> shift
    k = (((r_hi * (r_hi + 1)) >> 1) + r_lo) * meta[np.uint64(3)] + ((c_hi * (c_hi + 1)) >> 1) + c_lo
    return pyr[np.uint64(meta[np.uint64(4)] + k)], pyr[np.uint64(meta[np.uint64(5)] + k)]


@njit(cache=True, inline="always")
def _span(ra, rb):
    """The rows (or columns) from one cell to another, in order (the pyramid's entries hold one cell more around)."""
    return min(ra, rb), max(ra, rb)


@njit(cache=True, inline="always")
def _clears(ghi, glo, za, zb, clear_lo, clear_hi):
    """True when the altitudes za..zb clear the ground bounds (ghi, glo) by [clear_lo, clear_hi], with the slack."""
    if min(za, zb) - ghi < clear_lo + _BOUND_SLACK:
        return False
    return clear_hi == math.inf or max(za, zb) - glo <= clear_hi - _BOUND_SLACK


@njit(cache=True, inline="always")
def _grid_cell(g, count):
    """The cell holding grid coordinate g, clamped to [0, count) (as ``_cell_of``, up to rounding)."""
    return min(max(int(math.floor(g)), 0), count - 1)  # noqa: RUF046


@njit(cache=True)
def _cut_index(k0, up, g0, g1, lo, count, t):
    """The first crossing j in [lo, count] of the walk's grid lines (x or y) with t_j >= t (count when none)."""
    hi = count
    while lo < hi:
        mid = (lo + hi) // 2
        if edge_t(k0 + 1.0 + mid if up else k0 - mid, g0, g1) < t:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def root_clears(pyr, meta, ra, rb, ca, cb, za, zb, clear_lo, clear_hi):
    """The root test of a segment from cell (ra, ca) at altitude za to cell (rb, cb) at zb: True when the ground
    over the box of its end cells clears it, by the box table (one read) or else, for a box under two blocks, by
    the level tables (four). Inlined: the cost kernel runs it on every segment."""
    r0, r1 = _span(ra, rb)
    c0, c1 = _span(ca, cb)
    ghi, glo = box_bounds(pyr, meta, r0, r1, c0, c1)
    if _clears(ghi, glo, za, zb, clear_lo, clear_hi):
        return True
    if max(r1 - r0, c1 - c0) >= (2 << meta[np.uint64(2)]):
        return False  # two blocks or more: the level tables' bound is no tighter than the box table's
    ghi, glo = ground_bounds(pyr, meta, r0, r1, c0, c1)
    return _clears(ghi, glo, za, zb, clear_lo, clear_hi)


@njit(cache=True)
def polyline_ground_extremes(elev, pyr, meta, pts, cell, shift):
    """(lowest, highest) height above the ground along the polyline ``pts`` (M >= 2, absolute), over every cell it
    crosses: the min and max of :func:`segment_ground_profile` over its segments, walking only the segments whose
    pyramid bounds could still beat the extremes found so far (a branch and bound, the most promising first)."""
    nseg = pts.shape[0] - 1
    low_bound = np.empty(nseg)  # at most each segment's lowest height above the ground
    high_bound = np.empty(nseg)  # at least its highest
    if meta[0] == 0:  # no pyramid: every segment could hold either extreme
        low_bound[:] = -math.inf
        high_bound[:] = math.inf
    else:
        ra, ca = _cell_of(elev, pts[0, 0], pts[0, 1], cell, shift)
        for s in range(nseg):
            rb, cb = _cell_of(elev, pts[s + 1, 0], pts[s + 1, 1], cell, shift)
            r0, r1 = _span(ra, rb)
            c0, c1 = _span(ca, cb)
            hi, lo = ground_bounds(pyr, meta, r0, r1, c0, c1)
            box_hi, box_lo = box_bounds(pyr, meta, r0, r1, c0, c1)
            za, zb = pts[s, 2], pts[s + 1, 2]
            # With the bound tests' slack: a margin, not a correction (the walk's altitudes stay within za..zb).
            low_bound[s] = min(za, zb) - min(hi, box_hi) - _BOUND_SLACK
            high_bound[s] = max(za, zb) - max(lo, box_lo) + _BOUND_SLACK
            ra, ca = rb, cb
    # The most promising segments first, so that the extremes found prune the rest; then one pass over the others.
    first, second = np.argmin(low_bound), np.argmax(high_bound)
    low = math.inf
    high = -math.inf
    for k in range(nseg + 2):
        s = first if k == 0 else (second if k == 1 else k - 2)
        if low_bound[s] >= low and high_bound[s] <= high:
            continue  # it can hold neither extreme
        a, b = pts[s], pts[s + 1]
        seg_low, seg_high = segment_ground_profile(elev, a[0], a[1], a[2], b[0], b[1], b[2], cell, shift)
        low = min(low, seg_low)
        high = max(high, seg_high)
        # A walked segment's bounds can prune it again on the pass (its exact extremes are in low and high).
        low_bound[s] = math.inf
        high_bound[s] = -math.inf
    return low, high


@njit(cache=True)
def segment_clear_pyramid(elev, pyr, meta, x0, y0, z0, x1, y1, z1, cell, shift, clear_lo, clear_hi):
    """True when the segment keeps its height above the ground within [clear_lo, clear_hi] on every cell it crosses:
    the decision of :func:`segment_ground_profile`, on the terrain pyramid (``spatial_index.terrain_pyramid``).

    First the bounds over the box of the segment's end cells (:func:`root_clears`); when they do not clear the
    segment, :func:`segment_clear_below_root` looks closer.
    """
    if meta[0] == 0:  # no pyramid: the exact walk
        low, high = segment_ground_profile(elev, x0, y0, z0, x1, y1, z1, cell, shift, clear_lo, clear_hi)
        return low >= clear_lo and high <= clear_hi
    ra, ca = _cell_of(elev, x0, y0, cell, shift)
    rb, cb = _cell_of(elev, x1, y1, cell, shift)
    if root_clears(pyr, meta, ra, rb, ca, cb, z0, z1, clear_lo, clear_hi):
        return True
    return segment_clear_below_root(elev, pyr, meta, x0, y0, z0, x1, y1, z1, cell, shift, clear_lo, clear_hi)


@njit(cache=True)
def segment_clear_below_root(elev, pyr, meta, x0, y0, z0, x1, y1, z1, cell, shift, clear_lo, clear_hi):
    """:func:`segment_clear_pyramid` for a segment whose root bound (the box of its end cells) does not clear it.

    The segment's parameter range is cut in halves, depth first and in order of t, down to chunks of at most
    ``WALK_CHUNK`` cells; both halves of a piece that does not pass are bounded together (independent reads,
    one branch for the pair), and each one that does not pass is looked at in turn. A piece passes whole when its
    altitude clears, with the bound slack, the highest (lowest) ground over its cells' bounding box grown by one
    cell (:func:`ground_bounds`). A chunk that does not pass is walked exactly as :func:`segment_ground_profile`
    walks it (the same cuts, midpoints and arithmetic; the walk jumps over the cell pieces of the passed chunks,
    and starts only when a chunk needs it). A skipped cell piece lies in one cell, held by the bounds of every
    passed piece it touches, so it would pass too.
    """
    nrow = elev.shape[0]
    ncol = elev.shape[1]
    # Grid coordinates as walk_start computes them (origin 0, offset shift - 1), the same numbers.
    off = shift - 1.0
    gx0 = x0 / cell + off
    gy0 = y0 / cell + off
    gdx = (x1 / cell + off) - gx0
    gdy = (y1 / cell + off) - gy0
    dz = z1 - z0
    span = max(abs(gdx), abs(gdy))
    depth = 0
    while span > WALK_CHUNK and depth < 40:
        span *= 0.5
        depth += 1
    # The exact walk's state (as in segment_ground_profile), set up when a chunk first needs it.
    started = False
    walked = False  # the walk has reached t = 1
    wx0 = wy0 = wx1 = wy1 = 0.0
    kx0 = ky0 = nx = ny = ix = iy = 0
    upx = upy = True
    t_prev = 0.0
    # The piece [i / 2^d, (i + 1) / 2^d] does not pass; bit d of ``pending`` marks its right sibling as not
    # passing either, to look at once this one is done. Cells from the grid coordinates (a rounding off a cell
    # edge moves a cell by one: the box's growth holds it); the bounds' altitudes by plain interpolation (within
    # an ulp of _along, far inside the slack).
    ra = _grid_cell(gy0, nrow)
    ca = _grid_cell(gx0, ncol)
    rb = _grid_cell(gy0 + gdy, nrow)
    cb = _grid_cell(gx0 + gdx, ncol)
    d = 0
    i = 0
    scale = 1.0
    pending = 0
    while True:
        ta = i * scale
        tb = (i + 1) * scale
        if d < depth:
            tm = (2 * i + 1) * (0.5 * scale)
            rm = _grid_cell(gy0 + tm * gdy, nrow)
            cm = _grid_cell(gx0 + tm * gdx, ncol)
            za = z0 + ta * dz
            zm = z0 + tm * dz
            zb = z0 + tb * dz
            r0, r1 = _span(ra, rm)
            c0, c1 = _span(ca, cm)
            hi_left, lo_left = ground_bounds(pyr, meta, r0, r1, c0, c1)
            r0, r1 = _span(rm, rb)
            c0, c1 = _span(cm, cb)
            hi_right, lo_right = ground_bounds(pyr, meta, r0, r1, c0, c1)
            left = _clears(hi_left, lo_left, za, zm, clear_lo, clear_hi)
            right = _clears(hi_right, lo_right, zm, zb, clear_lo, clear_hi)
            if not left:
                if not right:
                    pending |= 1 << (d + 1)
                d += 1
                i *= 2
                scale *= 0.5
                rb = rm
                cb = cm
                continue
            if not right:
                d += 1
                i = 2 * i + 1
                scale *= 0.5
                ra = rm
                ca = cm
                continue
        elif not walked:
            if not started:
                started = True
                wx0, wy0, wx1, wy1, kx0, ky0, nx, ny, upx, upy = walk_start(x0, y0, x1, y1, 0.0, 0.0, cell, off)
            # Walk exactly every cell piece that overlaps [ta, tb]: first jump over those ending before ta.
            if t_prev < ta:
                jx = _cut_index(kx0, upx, wx0, wx1, ix, nx, ta)
                jy = _cut_index(ky0, upy, wy0, wy1, iy, ny, ta)
                if jx > ix:
                    t_prev = max(t_prev, edge_t(kx0 + 1.0 + (jx - 1) if upx else kx0 - (jx - 1), wx0, wx1))
                if jy > iy:
                    t_prev = max(t_prev, edge_t(ky0 + 1.0 + (jy - 1) if upy else ky0 - (jy - 1), wy0, wy1))
                ix = jx
                iy = jy
            dx = x1 - x0
            dy = y1 - y0
            while True:
                t_cut, ix, iy, last = next_cut(ix, iy, nx, ny, kx0, ky0, upx, upy, wx0, wy0, wx1, wy1)
                mid = 0.5 * (t_prev + t_cut)
                ground = _ground(elev, x0 + mid * dx, y0 + mid * dy, cell, shift)
                pa = _along(z0, z1, t_prev)
                pb = _along(z0, z1, t_cut)
                if min(pa, pb) - ground < clear_lo or max(pa, pb) - ground > clear_hi:
                    return False
                t_prev = t_cut
                if last:
                    walked = True
                    break
                if t_prev >= tb:
                    break
        # This piece is done (its halves passed, or it was walked): on to the next pending one, climbing.
        while d > 0:
            if (i & 1) == 0 and (pending >> d) & 1:
                pending &= ~(1 << d)
                i += 1
                break
            i >>= 1
            d -= 1
            scale *= 2.0
        if d == 0:
            return True
        ra = _grid_cell(gy0 + (i * scale) * gdy, nrow)
        ca = _grid_cell(gx0 + (i * scale) * gdx, ncol)
        rb = _grid_cell(gy0 + ((i + 1) * scale) * gdy, nrow)
        cb = _grid_cell(gx0 + ((i + 1) * scale) * gdx, ncol)


@njit(cache=True)
def _band_approach(x0, y0, z0, dx, dy, dz, a, cx, cy, base, top):
    """``geometry.segment_band_approach`` for one segment and cylinder: the closest horizontal approach to the
    axis while inside the height band, or -1 when the segment never is (a = dx² + dy²)."""
    lo, hi = _band_interval(z0, dz, base, top)
    if lo > hi:
        return -1.0
    wx = x0 - cx
    wy = y0 - cy
    t = -(wx * dx + wy * dy) / a if a > 0.0 else 0.0
    t = min(max(t, lo), hi)
    ex = wx + t * dx
    ey = wy + t * dy
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def _hits_keep_out(keep_out, x0, y0, z0, dx, dy, dz):
    """``geometry.segments_hit_cylinders`` for one segment and the (K', 5) margin solids."""
    a = dx * dx + dy * dy
    for c in range(keep_out.shape[0]):
        d = _band_approach(x0, y0, z0, dx, dy, dz, a, keep_out[c, 0], keep_out[c, 1], keep_out[c, 2], keep_out[c, 3])
        if d >= 0.0 and d <= keep_out[c, 4]:
            return True
    return False


@njit(cache=True)
def _hits_listed(keep_out, cand, nc, x0, y0, z0, dx, dy, dz):
    """:func:`_hits_keep_out` over the solids ``cand[:nc]`` only."""
    a = dx * dx + dy * dy
    for j in range(nc):
        c = cand[j]
        d = _band_approach(x0, y0, z0, dx, dy, dz, a, keep_out[c, 0], keep_out[c, 1], keep_out[c, 2], keep_out[c, 3])
        if d >= 0.0 and d <= keep_out[c, 4]:
            return True
    return False


@njit(cache=True)
def _threat_listed(threat, cyl, cand, nc, x0, y0, z0, dx, dy, dz, a, xlo, xhi, ylo, yhi):
    """The cylinder loop of :func:`cost_terms` over the listed cylinders ``cand[:nc]`` (any order; reordered):
    (threat, hit) with the same threat, bit for bit, as the loop over all cylinders.

    A hit makes the threat infinite whatever came before, so the list is first scanned in the order given,
    stopping at a hit; otherwise the cylinders that add to the threat are sorted and added in cylinder order,
    as the full loop adds them (every cylinder not listed adds nothing: its box does not meet the segment).
    """
    nt = 0
    for j in range(nc):
        c = cand[j]
        reach = cyl[c, 5]
        if cyl[c, 0] - xhi > reach or xlo - cyl[c, 0] > reach:
            continue
        if cyl[c, 1] - yhi > reach or ylo - cyl[c, 1] > reach:
            continue
        d = _band_approach(x0, y0, z0, dx, dy, dz, a, cyl[c, 0], cyl[c, 1], cyl[c, 2], cyl[c, 3])
        if d < 0.0:
            continue
        if d <= cyl[c, 4]:
            return threat, True
        if d < reach:
            cand[nt] = c  # nt <= j: overwrites only entries already read
            nt += 1
    sort_ids(cand, nt)
    for j in range(nt):
        c = cand[j]
        # The same call on the same numbers: the same d as in the scan.
        d = _band_approach(x0, y0, z0, dx, dy, dz, a, cyl[c, 0], cyl[c, 1], cyl[c, 2], cyl[c, 3])
        threat += cyl[c, 5] - d
    return threat, False


@njit(cache=True)
def cost_terms(
    w, start, goal, elev, cyl, zmin, zmax, turn_max, climb_max, keep_out, clear_lo, clear_hi, cell, shift,
    pyr, pmeta, gheader, gstart, gitems, gzband, pedges, poffsets, prows, pkeep, pheader, pstart, pitems, pzband,
    out,
):  # fmt: skip
    """Fill out[0..3, i] with length, threat, altitude and smoothness of path i.

    ``keep_out`` (K', 5) holds the margin solids (empty: none); ``clear_lo``/``clear_hi`` bound the height
    above ground along every segment (±inf: the waypoint band only); ``cell``/``shift`` the DEM look-up;
    ``pyr``/``pmeta`` the terrain pyramid (``spatial_index.terrain_pyramid``, see :func:`segment_clear_pyramid`);
    ``gheader``..``gzband`` the spatial index over the cylinders (``spatial_index.GridIndex``; 0 columns: none).
    The prisms (layout of :mod:`uavplan._prism_numba`): ``pedges``/``poffsets`` their edges, ``prows`` the paper
    solids (pad + D) with the threat reach, ``pkeep`` the margin solids (empty: none); ``pheader``..``pzband``
    the spatial index over the prisms (``spatial_index.prism_index``; 0 columns: none).
    """
    nprism = prows.shape[0]
    pgrid = pheader[3] > 0.0
    pall = np.arange(nprism)
    pstamp = np.full(nprism if pgrid else 0, -1, dtype=np.int64)
    pcand = np.empty(nprism if pgrid else 0, dtype=np.int64)
    psid = 0
    # The prism index's overall height band, as scalars (as for the cylinders' below).
    p_zs, p_lo, p_hi = (pheader[6], pheader[7], pheader[8]) if pgrid else (0.0, 0.0, 0.0)
    nkeep = keep_out.shape[0] + pkeep.shape[0]
    profile = clear_lo > -math.inf or clear_hi < math.inf
    m, n = w.shape[0], w.shape[1]
    npts = n + 2
    nseg = npts - 1
    k = cyl.shape[0]
    grid = gheader[3] > 0.0
    stamp = np.full(k if grid else 0, -1, dtype=np.int64)
    cand = np.empty(k if grid else 0, dtype=np.int64)
    sid = 0
    # The index's overall height band, tested here on scalars: a call that passes arrays costs tens of ns.
    g_zs, g_lo, g_hi = (gheader[6], gheader[7], gheader[8]) if grid else (0.0, 0.0, 0.0)
    mid = 0.5 * (zmin + zmax)
    deg = 180.0 / math.pi
    px = np.empty(npts)
    py = np.empty(npts)
    pz = np.empty(npts)
    sx = np.empty(nseg)
    sy = np.empty(nseg)
    sz = np.empty(nseg)
    prev_nz = np.empty(nseg, dtype=np.int64)
    next_nz = np.empty(nseg, dtype=np.int64)
    horiz = np.empty(nseg)
    seglen = np.empty(nseg)
    cos_turn = math.cos(turn_max / deg)
    cos_climb = math.cos(climb_max / deg)
    # The waypoints' DEM cells, kept for the ground check's first test (the start's and goal's are fixed).
    prow = np.empty(npts, dtype=np.int64)
    pcol = np.empty(npts, dtype=np.int64)
    prow[0], pcol[0] = _cell_of(elev, start[0], start[1], cell, shift)
    prow[npts - 1], pcol[npts - 1] = _cell_of(elev, goal[0], goal[1], cell, shift)
    pyramid = pmeta[0] > 0
    # The closer look's arrays without their reference counts (the kernel holds them: see borrowed).
    elev_view, pyr_view, pmeta_view = borrowed(elev), borrowed(pyr), borrowed(pmeta)
    for i in range(m):
        px[0] = start[0]
        py[0] = start[1]
        pz[0] = start[2] + _ground(elev, start[0], start[1], cell, shift)
        altitude = 0.0
        for j in range(n):
            x = w[i, j, 0]
            y = w[i, j, 1]
            px[j + 1] = x
            py[j + 1] = y
            zr = w[i, j, 2]
            if profile:  # (loop-invariant) keep the cells for the ground check; the paper's model needs none
                r, c = _cell_of(elev, x, y, cell, shift)
                prow[j + 1] = r
                pcol[j + 1] = c
                pz[j + 1] = zr + elev[r, c]
            else:
                pz[j + 1] = zr + _ground(elev, x, y, cell, shift)
            if zr >= zmin and zr <= zmax:
                altitude += abs(zr - mid)
            else:
                altitude = math.inf
        px[npts - 1] = goal[0]
        py[npts - 1] = goal[1]
        pz[npts - 1] = goal[2] + _ground(elev, goal[0], goal[1], cell, shift)

        length = 0.0
        threat = 0.0
        hit = False
        last = -1
        for s in range(nseg):
            dx = px[s + 1] - px[s]
            dy = py[s + 1] - py[s]
            dz = pz[s + 1] - pz[s]
            sx[s] = dx
            sy[s] = dy
            sz[s] = dz
            a = dx * dx + dy * dy
            horiz[s] = math.sqrt(a)
            seglen[s] = math.sqrt(a + dz * dz)
            length += seglen[s]
            if dx != 0.0 or dy != 0.0:
                last = s
            prev_nz[s] = last if last >= 0 else s
            if hit:
                continue
            xlo = min(px[s], px[s + 1])
            xhi = max(px[s], px[s + 1])
            ylo = min(py[s], py[s + 1])
            yhi = max(py[s], py[s + 1])
            listed = False
            if grid:
                if max(pz[s], pz[s + 1]) + g_zs < g_lo or min(pz[s], pz[s + 1]) - g_zs > g_hi:
                    listed = True  # above (or below) every cylinder's band: no threat, no hit
                else:
                    nc = segment_candidates(
                        gheader, gstart, gitems, gzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], stamp,
                        sid, cand,
                    )  # fmt: skip
                    sid += 1
                    if nc >= 0:
                        listed = True
                        threat, hit = _threat_listed(
                            threat, cyl, cand, nc, px[s], py[s], pz[s], dx, dy, dz, a, xlo, xhi, ylo, yhi
                        )
            for c in range(0 if listed else k):
                # Bounding-box rejection: farther than R + D + L along one axis means no effect.
                reach = cyl[c, 5]
                if cyl[c, 0] - xhi > reach or xlo - cyl[c, 0] > reach:
                    continue
                if cyl[c, 1] - yhi > reach or ylo - cyl[c, 1] > reach:
                    continue
                d = _band_approach(px[s], py[s], pz[s], dx, dy, dz, a, cyl[c, 0], cyl[c, 1], cyl[c, 2], cyl[c, 3])
                if d < 0.0:  # never inside the height band
                    continue
                if d <= cyl[c, 4]:
                    hit = True
                    break
                if d < cyl[c, 5]:
                    threat += cyl[c, 5] - d
            if nprism and not hit:
                nids = nprism
                if pgrid:
                    nids = 0
                    if not (max(pz[s], pz[s + 1]) + p_zs < p_lo or min(pz[s], pz[s + 1]) - p_zs > p_hi):
                        nids = segment_candidates(
                            pheader, pstart, pitems, pzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1],
                            pstamp, psid, pcand,
                        )  # fmt: skip
                        psid += 1
                if nids > 0 and pgrid:
                    # The listed prisms in prism order: their threat terms add as over all of them (the others'
                    # boxes miss the segment: they add nothing).
                    sort_ids(pcand, nids)
                    got, hit = prism_threat(prows, poffsets, pedges, pcand, nids, px[s], py[s], pz[s], dx, dy, dz)
                    threat += got
                elif nids != 0:  # no index, or a segment it cannot walk (-1): every prism
                    got, hit = prism_threat(prows, poffsets, pedges, pall, nprism, px[s], py[s], pz[s], dx, dy, dz)
                    threat += got
        if hit:
            threat = math.inf
        if nkeep and not hit and altitude < math.inf:
            for s in range(nseg):
                bad = False
                listed = False
                if grid:
                    # The index's boxes cover the keep-out solids too (``spatial_index.cost_index``).
                    if max(pz[s], pz[s + 1]) + g_zs < g_lo or min(pz[s], pz[s + 1]) - g_zs > g_hi:
                        listed = True  # above (or below) every cylinder's band
                    else:
                        nc = segment_candidates(
                            gheader, gstart, gitems, gzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1],
                            stamp, sid, cand,
                        )  # fmt: skip
                        sid += 1
                        if nc >= 0:
                            listed = True
                            bad = _hits_listed(keep_out, cand, nc, px[s], py[s], pz[s], sx[s], sy[s], sz[s])
                if not listed:
                    bad = _hits_keep_out(keep_out, px[s], py[s], pz[s], sx[s], sy[s], sz[s])
                if not bad and pkeep.shape[0] > 0:
                    nids = nprism
                    if pgrid:
                        nids = segment_candidates(
                            pheader, pstart, pitems, pzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1],
                            pstamp, psid, pcand,
                        )  # fmt: skip
                        psid += 1
                    ax, ay, az = px[s], py[s], pz[s]
                    if nids > 0 and pgrid:  # any-of: the order of the listed prisms cannot matter
                        bad = hits_prisms(pkeep, poffsets, pedges, pcand, nids, ax, ay, az, sx[s], sy[s], sz[s])
                    elif nids != 0:
                        bad = hits_prisms(pkeep, poffsets, pedges, pall, nprism, ax, ay, az, sx[s], sy[s], sz[s])
                if bad:
                    threat = math.inf
                    break
        if profile and altitude < math.inf and threat < math.inf:
            for s in range(nseg):
                # The root test of segment_clear_pyramid, here on the waypoints' own cells: most segments pass
                # it, and a call costs more than the test.
                if pyramid:
                    if root_clears(
                        pyr, pmeta, prow[s], prow[s + 1], pcol[s], pcol[s + 1], pz[s], pz[s + 1], clear_lo, clear_hi
                    ):
                        continue
                    ok = segment_clear_below_root(
                        elev_view, pyr_view, pmeta_view, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], cell,
                        shift, clear_lo, clear_hi,
                    )  # fmt: skip
                else:
                    ok = segment_clear_pyramid(
                        elev_view, pyr_view, pmeta_view, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], cell,
                        shift, clear_lo, clear_hi,
                    )  # fmt: skip
                if not ok:
                    altitude = math.inf
                    break

        smooth = 0.0
        if nseg >= 2:
            last = -1
            for s in range(nseg - 1, -1, -1):
                if sx[s] != 0.0 or sy[s] != 0.0:
                    last = s
                next_nz[s] = last if last >= 0 else s
            for s in range(nseg - 1):
                p = prev_nz[s]
                q = next_nz[s + 1]
                cross = abs(sx[p] * sy[q] - sy[p] * sx[q])
                dot = sx[p] * sx[q] + sy[p] * sy[q]
                # |cross|² + dot² = (|s1| |s2|)²: skip atan2 only for turns clearly below the
                # threshold; the decision itself is made on the angle, as in the numpy backend.
                hyp = horiz[p] * horiz[q]
                if hyp > 0.0 and dot <= (cos_turn + 1e-9) * hyp:
                    turn = math.atan2(cross, dot) * deg
                    if turn > turn_max:
                        smooth += turn
                # Climb change |c2 - c1| with c = atan2(own dz, borrowed horizontal length): the
                # angle between the vectors (h1, z1) and (h2, z2), both in the right half-plane.
                h1 = horiz[p]
                z1 = sz[s]
                h2 = horiz[q]
                z2 = sz[s + 1]
                if (h1 == 0.0 and z1 == 0.0) or (h2 == 0.0 and z2 == 0.0):
                    dc = abs(math.atan2(z2, h2) - math.atan2(z1, h1)) * deg
                    if dc > climb_max:
                        smooth += dc
                    continue
                c_cross = abs(h1 * z2 - z1 * h2)
                c_dot = h1 * h2 + z1 * z2
                len1 = seglen[s] if p == s else math.sqrt(h1 * h1 + z1 * z1)
                len2 = seglen[s + 1] if q == s + 1 else math.sqrt(h2 * h2 + z2 * z2)
                if c_dot <= (cos_climb + 1e-9) * len1 * len2:
                    dc = math.atan2(c_cross, c_dot) * deg
                    if dc > climb_max:
                        smooth += dc
        out[0, i] = length
        out[1, i] = threat
        out[2, i] = altitude
        out[3, i] = smooth


@njit(cache=True)
def _point_depth(x0, y0, z0, dx, dy, dz, t, cx, cy, base, top, radius):
    """Distance to the solid's surface of the segment's point at t (negative outside the disc)."""
    ex = x0 + t * dx - cx
    ey = y0 + t * dy - cy
    z = z0 + t * dz
    return min(radius - math.hypot(ex, ey), min(z - base, top - z))


@njit(cache=True, inline="always")
def _peak_depth(x0, y0, z0, dx, dy, dz, t, lo, hi, cx, cy, base, top, radius):
    """:func:`_point_depth` at t clamped to [lo, hi], or at lo where t is not finite (as in
    ``geometry.segments_solid_depth``)."""
    if math.isfinite(t):
        t = min(max(t, lo), hi)
    else:
        t = lo
    return _point_depth(x0, y0, z0, dx, dy, dz, t, cx, cy, base, top, radius)


@njit(cache=True, inline="always")
def _ratio(num, den):
    """num / den, NaN for a zero den (numpy's inf or NaN there: both stand for no parameter)."""
    return num / den if den != 0.0 else math.nan


@njit(cache=True)
def solid_depth(x0, y0, z0, dx, dy, dz, cx, cy, base, top, radius, floor):
    """``geometry.segments_solid_depth`` for one segment and solid: 0 when it does not meet it, else the depth
    of its deepest point (at least ``floor``), at the same candidate points (``geometry._cylinder_peaks``)."""
    a = dx * dx + dy * dy
    d = _band_approach(x0, y0, z0, dx, dy, dz, a, cx, cy, base, top)
    if d < 0.0 or d > radius:
        return 0.0
    lo, hi = _band_interval(z0, dz, base, top)
    best = max(
        _point_depth(x0, y0, z0, dx, dy, dz, lo, cx, cy, base, top, radius),
        _point_depth(x0, y0, z0, dx, dy, dz, hi, cx, cy, base, top, radius),
    )
    ex = x0 - cx
    ey = y0 - cy
    b = ex * dx + ey * dy
    c = ex * ex + ey * ey
    best = max(best, _peak_depth(x0, y0, z0, dx, dy, dz, _ratio(-b, a), lo, hi, cx, cy, base, top, radius))
    mid = _ratio(0.5 * (base + top) - z0, dz)
    best = max(best, _peak_depth(x0, y0, z0, dx, dy, dz, mid, lo, hi, cx, cy, base, top, radius))
    for piece in range(2):
        alpha = z0 - base if piece == 0 else top - z0
        beta = dz if piece == 0 else -dz
        k = radius - alpha
        qa = a - beta * beta
        qb = b + k * beta
        qc = c - k * k
        disc = qb * qb - qa * qc
        q = -(qb + math.copysign(math.sqrt(disc), qb)) if disc >= 0.0 else math.nan
        best = max(best, _peak_depth(x0, y0, z0, dx, dy, dz, _ratio(q, qa), lo, hi, cx, cy, base, top, radius))
        best = max(best, _peak_depth(x0, y0, z0, dx, dy, dz, _ratio(qc, q), lo, hi, cx, cy, base, top, radius))
    return max(best, floor)


@njit(cache=True)
def _depth_listed(depth, cyl, solids, cand, nc, x0, y0, z0, dx, dy, dz, a, floor):
    """The solid loop of :func:`violation_terms` over the listed solids ``cand[:nc]``: the depths added in solid
    order (sorted first), as the loop over all solids adds them (a solid not listed adds exactly 0)."""
    sort_ids(cand, nc)
    for j in range(nc):
        c = cand[j]
        got = solid_depth(
            x0, y0, z0, dx, dy, dz, solids[c, 0], solids[c, 1], solids[c, 2], solids[c, 3], solids[c, 4], floor
        )
        if got == 0.0:
            d = _band_approach(x0, y0, z0, dx, dy, dz, a, cyl[c, 0], cyl[c, 1], cyl[c, 2], cyl[c, 3])
            if d >= 0.0 and d <= cyl[c, 4]:
                got = floor
        depth += got
    return depth


@njit(cache=True)
def violation_terms(
    w, start, goal, elev, cyl, solids, zmin, zmax, clear_lo, clear_hi, cell, shift, pyr, pmeta, steps, floor,
    gheader, gstart, gitems, gzband, pedges, poffsets, psolids, ppaper, pheader, pstart, pitems, pzband, out,
):  # fmt: skip
    """Fill out[0..2, i] with how far path i is from feasible: depth into the solids, shortfall below, excess above.

    Zero exactly where :func:`cost_terms` gives a finite cost. ``solids`` (K, 5: cx, cy, base, top, radius) are
    the keep-out solids (the paper's R + D cylinders without a margin); a segment that meets one of the R + D
    cylinders in ``cyl`` but (by rounding) not its keep-out solid counts ``floor``. Below: the waypoints under the
    band and the segments under ``clear_lo``; above: the waypoints over the band and the segments over
    ``clear_hi`` (each segment by its worst cell). ``gheader``..``gzband``: the index over both (as in
    :func:`cost_terms`; its boxes cover the solids and the R + D cylinders). The prisms' keep-out solids
    ``psolids`` and paper solids ``ppaper`` (layout of :mod:`uavplan._prism_numba`) add their depths the same way,
    over the prisms the index ``pheader``..``pzband`` lists along the segment (as in :func:`cost_terms`).
    """
    nprism = psolids.shape[0]
    pgrid = pheader[3] > 0.0
    pall = np.arange(nprism)
    pstamp = np.full(nprism if pgrid else 0, -1, dtype=np.int64)
    pcand = np.empty(nprism if pgrid else 0, dtype=np.int64)
    profile = clear_lo > -math.inf or clear_hi < math.inf
    elev_view, pyr_view, pmeta_view = borrowed(elev), borrowed(pyr), borrowed(pmeta)  # (see borrowed)
    m, n = w.shape[0], w.shape[1]
    npts = n + 2
    k = cyl.shape[0]
    ks = solids.shape[0]
    grid = gheader[3] > 0.0 and ks == k
    stamp = np.full(k if grid else 0, -1, dtype=np.int64)
    cand = np.empty(k if grid else 0, dtype=np.int64)
    sid = 0
    g_zs, g_lo, g_hi = (gheader[6], gheader[7], gheader[8]) if grid else (0.0, 0.0, 0.0)
    px = np.empty(npts)
    py = np.empty(npts)
    pz = np.empty(npts)
    for i in range(m):
        below = 0.0
        above = 0.0
        px[0] = start[0]
        py[0] = start[1]
        pz[0] = start[2] + _ground(elev, start[0], start[1], cell, shift)
        for j in range(n):
            px[j + 1] = w[i, j, 0]
            py[j + 1] = w[i, j, 1]
            zr = w[i, j, 2]
            pz[j + 1] = zr + _ground(elev, px[j + 1], py[j + 1], cell, shift)
            if zr < zmin:
                below += zmin - zr
            elif zr > zmax:
                above += zr - zmax
        px[npts - 1] = goal[0]
        py[npts - 1] = goal[1]
        pz[npts - 1] = goal[2] + _ground(elev, goal[0], goal[1], cell, shift)
        depth = 0.0
        for s in range(npts - 1):
            dx = px[s + 1] - px[s]
            dy = py[s + 1] - py[s]
            dz = pz[s + 1] - pz[s]
            a = dx * dx + dy * dy
            brute = not grid
            # With the index: nothing when the segment passes above (or below) every solid, else the listed ones.
            if grid and not (max(pz[s], pz[s + 1]) + g_zs < g_lo or min(pz[s], pz[s + 1]) - g_zs > g_hi):
                nc = segment_candidates(
                    gheader, gstart, gitems, gzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], stamp,
                    sid, cand,
                )  # fmt: skip
                sid += 1
                if nc >= 0:
                    depth = _depth_listed(depth, cyl, solids, cand, nc, px[s], py[s], pz[s], dx, dy, dz, a, floor)
                brute = nc < 0
            for c in range(ks if brute else 0):
                got = solid_depth(
                    px[s], py[s], pz[s], dx, dy, dz, solids[c, 0], solids[c, 1], solids[c, 2], solids[c, 3],
                    solids[c, 4], floor,
                )  # fmt: skip
                if got == 0.0 and c < k:
                    d = _band_approach(px[s], py[s], pz[s], dx, dy, dz, a, cyl[c, 0], cyl[c, 1], cyl[c, 2], cyl[c, 3])
                    if d >= 0.0 and d <= cyl[c, 4]:
                        got = floor
                depth += got
            if nprism:
                nids = nprism
                if pgrid:
                    nids = segment_candidates(
                        pheader, pstart, pitems, pzband, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1],
                        pstamp, s + i * npts, pcand,
                    )  # fmt: skip
                if nids > 0 and pgrid:
                    sort_ids(pcand, nids)  # in prism order: the depths add as over all prisms (the others add 0)
                    depth += prisms_depth(
                        psolids, ppaper, poffsets, pedges, pcand, nids, px[s], py[s], pz[s], dx, dy, dz, steps, floor
                    )
                elif nids != 0:
                    depth += prisms_depth(
                        psolids, ppaper, poffsets, pedges, pall, nprism, px[s], py[s], pz[s], dx, dy, dz, steps, floor
                    )
            if profile:
                ok = segment_clear_pyramid(
                    elev_view, pyr_view, pmeta_view, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], cell,
                    shift, clear_lo, clear_hi,
                )  # fmt: skip
                if not ok:
                    low, high = segment_ground_profile(
                        elev, px[s], py[s], pz[s], px[s + 1], py[s + 1], pz[s + 1], cell, shift
                    )
                    if low < clear_lo:
                        below += clear_lo - low
                    if high > clear_hi:
                        above += high - clear_hi
        out[0, i] = depth
        out[1, i] = below
        out[2, i] = above
