"""numba kernels of the spherical decoding, the encoding and the exact-interval repair.

Each kernel mirrors its numpy reference (``encoding.SphericalEncoding``, ``repair._exact_*``)
operation for operation, so the results agree bit for bit wherever both use the same libm
function. Random numbers are never drawn here: the caller draws them from its
``numpy.random.Generator`` in the reference's order and passes them in, so a seeded run consumes
the same stream with either implementation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# One copy of the MATLAB-rounded cell look-up for every kernel. (numba's cache keys on this file only:
# after editing _ground, clear __pycache__ so these kernels recompile with it.)
from ._cost_numba import _ground
from ._index_numba import listed_range
from ._prism_numba import BASE, PAD, TOP, XMIN, YMIN, _sort_pairs, covers, line_blocks


@njit(cache=True)
def decode(g, n, start, reference_axis, xr0, xr1, yr0, yr1, zr0, zr1, out):
    """Decision vectors g (m, 3n) -> waypoints out (m, n, 3), as ``SphericalEncoding.decode``."""
    for i in range(g.shape[0]):
        x = start[0]
        y = start[1]
        z = start[2]
        for j in range(n):
            r = g[i, j]
            psi = g[i, n + j]
            phi = g[i, 2 * n + j]
            horiz = r * math.cos(psi)
            if reference_axis:
                dx = horiz * math.sin(phi)
                dy = horiz * math.cos(phi)
            else:
                dx = horiz * math.cos(phi)
                dy = horiz * math.sin(phi)
            dz = r * math.sin(psi)
            x = min(max(x + dx, xr0), xr1)
            y = min(max(y + dy, yr0), yr1)
            z = min(max(z + dz, zr0), zr1)
            out[i, j, 0] = x
            out[i, j, 1] = y
            out[i, j, 2] = z


@njit(cache=True)
def steps(w, start, dx, dy, dz, horiz):
    """Steps between waypoints (m, n, 3; the first from the start) as dx, dy, dz and hypot(dx, dy), each (m, n).

    ``math.hypot`` is libm's hypot, as numpy's (scalar) ``np.hypot``: the same bits.
    """
    for i in range(w.shape[0]):
        px = start[0]
        py = start[1]
        pz = start[2]
        for j in range(w.shape[1]):
            ex = w[i, j, 0] - px
            ey = w[i, j, 1] - py
            dx[i, j] = ex
            dy[i, j] = ey
            dz[i, j] = w[i, j, 2] - pz
            horiz[i, j] = math.hypot(ex, ey)
            px = w[i, j, 0]
            py = w[i, j, 1]
            pz = w[i, j, 2]


@njit(cache=True)
def _remainder(x, y):
    """``x % y`` (numpy's remainder, CPython's float %) for y > 0, without fmod when 0 < |x| < y."""
    if 0.0 < x < y:
        return x  # fmod gives x, positive: kept
    if -y < x < 0.0:
        return x + y  # fmod gives x, negative: moved by y, as CPython does
    return x % y


@njit(cache=True)
def assemble(horiz, dz, psi, phi, phi0, lower, upper, clip, out, clipped):
    """Genotype out (m, 3n) from step polar parts; φ brought within ±π of φ0, then clipped to the box.

    ``clipped[i]`` tells whether clipping changed row i (then its decoded waypoints move).
    """
    m, n = horiz.shape
    two_pi = 2.0 * math.pi
    for i in range(m):
        changed = False
        for j in range(n):
            rem = _remainder(phi[i, j] - phi0 + math.pi, two_pi)
            for b in range(3):
                if b == 0:
                    v = math.sqrt(horiz[i, j] ** 2 + dz[i, j] ** 2)
                elif b == 1:
                    v = psi[i, j]
                else:
                    v = phi0 + rem - math.pi
                col = b * n + j
                if clip:
                    c = min(max(v, lower[col]), upper[col])
                    if c != v:
                        changed = True
                    v = c
                out[i, col] = v
        clipped[i] = changed


@njit(cache=True)
def infeasible(
    w, elev, ground, cx, cy, radius, base, top, cell, shift, gheader, gstart, gitems, gzband,
    prows, poffsets, pedges, pheader, pstart, pitems, pzband, out,
):  # fmt: skip
    """(m, n) mask: waypoint inside a cylinder of radius ``radius`` whose height band holds it, or inside a prism
    (``prows`` in ``_prism_numba``'s layout: the keep-out solids, their pads and bands) whose band holds it.

    With the spatial indexes (``gheader``..``gzband`` over the cylinders, ``pheader``..``pzband`` over the prisms;
    0 columns: none) only the obstacles listed in the waypoint's grid cell are tested (the others' boxes do not
    hold it, and any-of does not depend on order), and none when the waypoint is above or below the cell's band;
    ``ground`` holds the map's lowest and highest elevation.
    """
    k = cx.shape[0]
    n_prisms = prows.shape[0]
    # the grids' headers as numbers: a call that passes arrays costs tens of ns here, one per waypoint adds up
    gon, gz0, gz1, gx, gy, gh, gnx, gny = _grid_numbers(gheader)
    pon, pz0, pz1, px, py, ph, pnx, pny = _grid_numbers(pheader)
    pcells = pnx * pny
    count = 0
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            x = w[i, j, 0]
            y = w[i, j, 1]
            zabs = 0.0
            have_z = False
            bad = False
            z = w[i, j, 2]
            # the waypoint's lowest and highest absolute altitude, whatever the ground under it (the map's lowest
            # and highest): above or below every obstacle of the map or of the cell, the DEM is not read
            zlo = z + ground[0]
            zhi = z + ground[1]
            lo, hi, g = 0, k, -1  # the disabled index: every cylinder
            if gon:
                lo, hi, g = 0, 0, -2
                if zhi >= gz0 and zlo <= gz1:
                    c = _grid_cell(x, y, gx, gy, gh, gnx, gny)
                    if c >= 0 and zhi >= gzband[c, 0] and zlo <= gzband[c, 1]:
                        lo, hi, g = gstart[c], gstart[c + 1], c
            if g >= 0 and hi > lo:
                zabs = z + _ground(elev, x, y, cell, shift)
                have_z = True
                if not (zabs >= gzband[g, 0] and zabs <= gzband[g, 1]):
                    hi = lo
            for q in range(lo, hi):
                c = gitems[q] if g >= 0 else q
                ex = x - cx[c]
                ey = y - cy[c]
                # A cheap rejection well outside the disc; the decision itself uses hypot, as numpy does.
                if ex * ex + ey * ey > 1.0001 * radius[c] * radius[c]:
                    continue
                if not have_z:  # the DEM look-up (a cache miss) only for waypoints near a cylinder
                    zabs = w[i, j, 2] + _ground(elev, x, y, cell, shift)
                    have_z = True
                if zabs < base[c] or zabs > top[c]:
                    continue
                if math.hypot(ex, ey) <= radius[c]:
                    bad = True
                    break
            if not bad and n_prisms:
                lo, hi, g = 0, n_prisms, -1
                if pon:
                    lo, hi, g = 0, 0, -2
                    if zhi >= pz0 and zlo <= pz1:
                        c = _grid_cell(x, y, px, py, ph, pnx, pny)
                        if c >= 0 and zhi >= pzband[c, 0] and zlo <= pzband[c, 1]:
                            lo, hi, g = pstart[c], pstart[c + 1], c
                if hi > lo and not have_z:
                    zabs = w[i, j, 2] + _ground(elev, x, y, cell, shift)
                    have_z = True
                if g >= 0 and not (zabs >= pzband[g, 0] and zabs <= pzband[g, 1]):
                    hi = lo
                for q in range(lo, hi):
                    if g >= 0:
                        # the listing's own band (grown by the slack), stored along the listings: a prism above or
                        # below the waypoint costs one sequential read
                        if not (zabs >= pzband[pcells + q, 0] and zabs <= pzband[pcells + q, 1]):
                            continue
                        p = pitems[q]
                    else:
                        p = q
                    # geometry.inside_prisms: base <= z <= top and covered horizontally (bbox, then distance)
                    if zabs >= prows[p, BASE] and zabs <= prows[p, TOP] and covers(prows, poffsets, pedges, p, x, y):
                        bad = True
                        break
            out[i, j] = bad
            if bad:
                count += 1
    return count


@njit(cache=True)
def _grid_numbers(header):
    """A grid header's numbers for :func:`infeasible`: enabled, its band (lowest base, highest top), origin, cell
    size, columns and rows."""
    return (
        header[3] > 0.0, header[7], header[8], header[0], header[1], header[2], int(header[3]), int(header[4]),
    )  # fmt: skip


@njit(cache=True)
def _grid_cell(x, y, x0, y0, h, nx, ny):
    """``_index_numba.point_cell`` on the header's numbers (the same arithmetic, so the same cell): the cell holding
    (x, y), or -1 off the grid."""
    col = math.floor((x - x0) / h)
    row = math.floor((y - y0) / h)
    if col >= 0 and col < nx and row >= 0 and row < ny:
        return int(row) * nx + int(col)
    return -1


@njit(cache=True)
def repair_line(
    w, rows, cols, axis, u, centre_along, centre_across, radius, lo, hi, lmeta, lstart, litems,
    prows, poffsets, pedges, pterms, pmeta, pstart, pitems,
):  # fmt: skip
    """Move waypoints (rows[p], cols[p]) along ``axis`` to the point u[p] of their line's free part, in place.

    ``repair._exact_line`` and ``_sample_gaps`` for one waypoint at a time: the blocked intervals (the discs'
    chords, and the prisms' blocks of ``_prism_numba.line_blocks``, ``pterms`` its edge terms), sorted by their
    low end, their running maximum, then the gaps between them. The free set, and so every gap of positive
    length, its start and the running sums of the lengths, depend only on the union of the intervals, not on
    their order or on intervals that exclude nothing ([lo, lo]: a disc that misses the line, a prism that does
    not span it); such intervals add only gaps of length 0 (exact zeros in the sums, never the gap a draw lands
    in), and the last gap (where a draw of u·total = total lands) is kept whatever its length, so the position is
    the reference's, bit for bit.

    With the spatial index (``spatial_index.line_lists``: meta, start, items; meta[2] = 0: none), of the discs
    (``lmeta``..``litems``) and of the prisms (``pmeta``..``pitems``), only the obstacles listed in the band of
    lines holding the line are measured.
    """
    k = centre_along.shape[0]
    n_prisms = prows.shape[0]
    grid = lmeta[2] > 0.0
    pgrid = pmeta[2] > 0.0
    n_edges = pedges.shape[0]
    most_edges = 1
    for p in range(n_prisms):
        most_edges = max(most_edges, poffsets[p + 1] - poffsets[p])
    # every chord, and per prism at most one interval per edge grown by the pad and one per two crossings
    cap = k + n_edges + n_edges // 2 + n_prisms + 1
    c_lo = np.empty(cap)
    c_hi = np.empty(cap)
    starts = np.empty(cap + 1)
    lengths = np.empty(cap + 1)
    cum = np.empty(cap + 1)
    xs = np.empty(most_edges)
    across = 1 - axis
    span_lo = YMIN if axis == 0 else XMIN  # the prisms' bbox across the lines (and + 2: its high end)
    for p in range(rows.shape[0]):
        i = rows[p]
        j = cols[p]
        off_pt = w[i, j, across]
        kk = 0  # intervals taken so far
        q0, q1 = _band_range(lmeta, lstart, off_pt, k)
        for q in range(q0, q1):
            c = litems[q] if grid else q
            off = off_pt - centre_across[c]
            half_sq = radius[c] ** 2 - off**2
            if half_sq > 0.0:
                half = math.sqrt(half_sq)
                c_lo[kk] = min(max(centre_along[c] - half, lo), hi)
                c_hi[kk] = min(max(centre_along[c] + half, lo), hi)
                kk += 1
        q0, q1 = _band_range(pmeta, pstart, off_pt, n_prisms)
        for q in range(q0, q1):
            b = pitems[q] if pgrid else q
            # line_blocks' own first test, here: about half the prisms a band lists miss its line
            pad = prows[b, PAD]
            if not (off_pt >= prows[b, span_lo] - pad and off_pt <= prows[b, span_lo + 2] + pad):
                continue
            kk = line_blocks(prows, poffsets, pedges, pterms, b, axis, off_pt, lo, hi, xs, c_lo, c_hi, kk)
        _sort_pairs(c_lo, c_hi, 0, kk)
        # the gaps of positive length, then the last one (from the running maximum to hi)
        ng = 0
        run = lo
        total = 0.0
        for g in range(kk + 1):
            s = run
            e = max(c_lo[g], s) if g < kk else max(hi, s)
            if g < kk:
                run = max(run, c_hi[g])
            if e > s or g == kk:
                starts[ng] = s
                lengths[ng] = e - s
                total += lengths[ng]
                cum[ng] = total
                ng += 1
        target = u[p] * total
        sel = 0
        for g in range(ng):
            if cum[g] <= target:
                sel += 1
        sel = min(sel, ng - 1)
        before = cum[sel] - lengths[sel]
        pos = starts[sel] + (target - before)
        if total > 0.0:
            w[i, j, axis] = min(max(pos, lo), hi)


@njit(cache=True)
def _band_range(meta, start, across, count):
    """The range of a line list's items for the band of lines holding ``across`` (empty outside the grid), or
    (0, count) for the disabled index (every obstacle)."""
    if not meta[2] > 0.0:
        return 0, count
    b = math.floor((across - meta[0]) / meta[1])
    if b >= 0 and b < meta[2]:
        return start[int(b)], start[int(b) + 1]
    return 0, 0


@njit(cache=True)
def lift(
    w, rows, cols, u, elev, cx, cy, radius, top, zmax, cell, shift, gheader, gstart, gitems,
    prows, poffsets, pedges, pheader, pstart, pitems, can_lift,
):  # fmt: skip
    """Lift waypoints (rows[p], cols[p]) to ground + zmax - u[p]·room above every covering top, in place.

    ``can_lift[p]`` is False where no room is left (the caller falls back to x or y there). A cylinder covers
    within its radius, a prism within its footprint grown by its pad (``prows``: the keep-out solids); with the
    spatial indexes only the obstacles listed in the waypoint's cell are looked at (the highest top: any order).
    """
    k = cx.shape[0]
    n_prisms = prows.shape[0]
    grid = gheader[3] > 0.0
    pgrid = pheader[3] > 0.0
    for p in range(rows.shape[0]):
        i = rows[p]
        j = cols[p]
        x = w[i, j, 0]
        y = w[i, j, 1]
        ground = _ground(elev, x, y, cell, shift)
        zabs = w[i, j, 2] + ground
        ceiling = -math.inf
        lo, hi = listed_range(gheader, gstart, x, y, k)
        for q in range(lo, hi):
            c = gitems[q] if grid else q
            if math.hypot(x - cx[c], y - cy[c]) <= radius[c] and top[c] >= zabs:
                ceiling = max(ceiling, top[c])
        lo, hi = listed_range(pheader, pstart, x, y, n_prisms)
        for q in range(lo, hi):
            b = pitems[q] if pgrid else q
            if prows[b, TOP] >= zabs and covers(prows, poffsets, pedges, b, x, y):
                ceiling = max(ceiling, prows[b, TOP])
        room = ground + zmax - ceiling
        ok = room > 0.0
        can_lift[p] = ok
        if ok:
            new_abs = ground + zmax - u[p] * room
            w[i, j, 2] = new_abs - ground


# Inlined (numba IR): as a kernel of its own it was compiled twice on an empty cache, for start = Literal 0 and
# for an int64 (tests/test_kernels.py), which took a third of archive_deviations' first compilation.
@njit(cache=True, inline="always")
def _sort_ints(a, start, stop):
    """Sort a[start:stop] in place (Shell sort with Ciura's gaps).

    Distinct integers have one sorted order, so this equals ``np.sort``; it is hand-written because
    numba's ``np.sort`` took about 3 s of the kernel's first compilation.
    """
    for gap in (701, 301, 132, 57, 23, 10, 4, 1):
        for i in range(start + gap, stop):
            v = a[i]
            j = i
            while j - gap >= start and a[j - gap] > v:
                a[j] = a[j - gap]
                j -= gap
            a[j] = v


@njit(cache=True)
def archive_deviations(archive, order, out):
    """out[d, ℓ] = Σ_e |x_e^d - x_ℓ^d| (transposed: its writes stay within a row), as ``aco.archive_deviations_numpy``.

    ``order`` (dim, k) holds any ascending argsort of each column (numpy's fast unstable one);
    runs of equal values are put back in index order here, in place, which is the stable order the
    numpy reference uses, so the prefix sums and the result are the same bits.
    """
    k, dim = archive.shape
    col = np.empty(k)
    vals = np.empty(k)  # the column in sorted order: the passes below read it sequentially
    for d in range(dim):
        idx = order[d]
        for e in range(k):
            col[e] = archive[e, d]
        for p in range(k):
            vals[p] = col[idx[p]]
        start = 0
        while start < k:
            stop = start + 1
            while stop < k and vals[stop] == vals[start]:
                stop += 1
            if stop - start > 1:
                _sort_ints(idx, start, stop)
                for p in range(start, stop):  # equal, but -0.0 and 0.0 differ in bits
                    vals[p] = col[idx[p]]
            start = stop
        total = 0.0
        for p in range(k):
            total += vals[p]
        acc = 0.0
        for p in range(k):
            v = vals[p]
            acc += v
            below = p + 1.0
            s = v * below - acc + (total - acc) - v * (k - below)
            out[d, idx[p]] = max(s, 0.0)


@njit(cache=True)
def _before(a, b):
    """a < b in numpy's sort order, where NaN comes after every number."""
    return a < b or (b != b and a == a)


@njit(cache=True)
def merge_archive(archive, fitness, new, f_new, new_order, out_x, out_f, keep):
    """The ``out_f.shape[0]`` best of archive ∪ new into out_x/out_f, best first; keep gets their merged indices.

    ``fitness`` is sorted and ``new_order`` is a stable argsort of ``f_new``: merging the two with
    ties going to the archive gives the order of a stable argsort of ``concatenate([fitness, f_new])``
    (index k_old + j for new ant j), as ``aco.merge_archive_numpy``.
    """
    k_old = fitness.shape[0]
    n_new = new_order.shape[0]
    dim = out_x.shape[1]
    i = 0
    j = 0
    # Rows are copied element by element: a slice assignment makes numba compile its shape-mismatch
    # error message (string formatting), about 2 s of this kernel's first compilation.
    for p in range(out_f.shape[0]):
        if j >= n_new or (i < k_old and not _before(f_new[new_order[j]], fitness[i])):
            keep[p] = i
            out_f[p] = fitness[i]
            for c in range(dim):
                out_x[p, c] = archive[i, c]
            i += 1
        else:
            q = new_order[j]
            keep[p] = k_old + q
            out_f[p] = f_new[q]
            for c in range(dim):
                out_x[p, c] = new[q, c]
            j += 1


@njit(cache=True)
def update_order(order, keep, k_old, archive, entrant_order, out):
    """Per-column ascending orders out (dim, k) of the merged ``archive`` from the old archive's ``order``.

    The survivors keep their relative order (renumbered by ``keep``); the entrants (the rows p with
    keep[p] >= k_old, in row order) come sorted per column in ``entrant_order`` (dim, n_in) and are
    merged in. Equal values may come in any order, which :func:`archive_deviations` accepts; NaN
    goes last, as in numpy's argsort.
    """
    k_new = keep.shape[0]
    dim = archive.shape[1]
    # np.empty and loops rather than np.full / np.zeros: each of those is one more numba overload to compile
    # (with its fill kernel) on an empty cache, for arrays filled here anyway.
    new_pos = np.empty(order.shape[1], dtype=np.int64)
    for e in range(order.shape[1]):
        new_pos[e] = -1
    n_in = 0
    for p in range(k_new):
        if keep[p] < k_old:
            new_pos[keep[p]] = p
        else:
            n_in += 1
    entrants = np.empty(n_in, dtype=np.int64)
    q = 0
    for p in range(k_new):
        if keep[p] >= k_old:
            entrants[q] = p
            q += 1
    n_s = k_new - n_in
    col = np.empty(k_new)
    # One spare slot each: the merge below reads one past the end of a used-up list.
    s_idx = np.empty(order.shape[1] + 1, dtype=np.int64)
    s_val = np.empty(order.shape[1] + 1)
    e_idx = np.empty(n_in + 1, dtype=np.int64)
    e_val = np.empty(n_in + 1)
    for e in range(order.shape[1] + 1):
        s_idx[e] = 0
        s_val[e] = 0.0
    for e in range(n_in + 1):
        e_idx[e] = 0
        e_val[e] = 0.0
    for d in range(dim):
        for e in range(k_new):
            col[e] = archive[e, d]
        row = order[d]
        q = 0
        for a in range(row.shape[0]):
            pos = new_pos[row[a]]
            s_idx[q] = pos  # overwritten by the next survivor when pos < 0
            s_val[q] = col[pos]
            q += pos >= 0
        eo = entrant_order[d]
        for b in range(n_in):
            e_idx[b] = entrants[eo[b]]
            e_val[b] = col[e_idx[b]]
        a = 0
        b = 0
        for p in range(k_new):
            # Written so that LLVM makes selects, not branches (which mispredict on this data): twice as fast.
            ev = e_val[b]
            sv = s_val[a]
            take = b < n_in and (a >= n_s or ev < sv or (sv != sv and ev == ev))
            out[d, p] = e_idx[b] if take else s_idx[a]
            b += take
            a += 1 - take


@njit(cache=True)
def sample_ants(archive, dev, xi, denom, guides, steps, lower, upper, clip, out):
    """out = guide + σ·step with σ = ξ·dev[guide] / denom (Eqs. 16-17), clipped to the box as ``np.clip`` does.

    A row whose coordinates share one guide (``guide_granularity="ant"``) reads that guide's rows of
    ``archive`` and ``dev`` contiguously, a loop LLVM vectorises (about five times faster); the
    arithmetic per coordinate is the same either way.
    """
    dim = guides.shape[1]
    for i in range(guides.shape[0]):
        g0 = guides[i, 0]
        one_guide = True
        for d in range(1, dim):
            one_guide &= guides[i, d] == g0
        if one_guide:
            a = archive[g0]
            s = dev[g0]
            st = steps[i]
            o = out[i]
            for d in range(dim):
                o[d] = _sample_one(a[d], s[d], st[d], xi, denom, lower[d], upper[d], clip)
        else:
            for d in range(dim):
                g = guides[i, d]
                out[i, d] = _sample_one(archive[g, d], dev[g, d], steps[i, d], xi, denom, lower[d], upper[d], clip)


@njit(cache=True, inline="always")
def _sample_one(centre, deviation, step, xi, denom, lower, upper, clip):
    """One coordinate of :func:`sample_ants`."""
    spread = xi * deviation / denom
    v = centre + spread * step
    if clip:
        # np.clip's order and NaN rule: min(max(v, lower), upper), a NaN kept.
        if not (v != v or v > lower):
            v = lower
        if not (v != v or v < upper):
            v = upper
    return v
