"""numba kernels of the DWA's static solids (cylinders and prisms): the rollouts' violations and clearances over
the solids near the UAV, and the flight record's least clearances, without a points x solids table.

Each mirrors its numpy reference operation for operation (:func:`uavplan.geometry.cylinder_gaps`,
:func:`uavplan.geometry.prism_gaps`, :func:`uavplan.geometry.cylinder_clearance`,
:func:`uavplan.geometry.prism_clearance`), so the numbers that decide anything are the same bit for bit; what they
skip is what a box test proves cannot matter (tests/test_dwa_dense.py checks both against the references).

(numba's cache keys on each kernel's own file: after editing this one, clear __pycache__.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._prism_numba import signed_footprint_distance

#: Solid kinds: a cylinder row is (cx, cy, radius, base, top, cx, cy, radius...) and a prism row its footprint bbox.
CYLINDER, PRISM = 0, 1
#: Samples per group of the rollout kernel's box tests.
_GROUP = 16


@njit(cache=True)
def _box_gap(kind, c, x, y, geo):
    """A lower bound of the horizontal gap (distance to the axis minus radius, footprint distance minus pad) of the
    point (x, y) to solid c, from its box (geo: cx, cy, radius for a cylinder, xmin, ymin, xmax, ymax, pad)."""
    if kind == CYLINDER:
        r = geo[c, 2]
        return max(abs(x - geo[c, 0]) - r, abs(y - geo[c, 1]) - r)
    pad = geo[c, 4]
    return max(max(geo[c, 0] - x, x - geo[c, 2]), max(geo[c, 1] - y, y - geo[c, 3])) - pad


@njit(cache=True)
def _side_gap(kind, c, x, y, geo, offsets, edges):
    """The exact horizontal gap of ``cylinder_gaps`` / ``prism_gaps`` to solid c."""
    if kind == CYLINDER:
        return math.hypot(x - geo[c, 0], y - geo[c, 1]) - geo[c, 2]
    return signed_footprint_distance(edges, offsets[c], offsets[c + 1], x, y) - geo[c, 4]


@njit(cache=True, error_model="numpy")  # numpy's division by zero (a zero influence), no exception
def rollout_solids(kind, geo, base, top, offsets, edges, pts, ids, inflate, far, influence, slack, fam, clear, prox):
    """Over the rollouts ``pts`` (S, K, 3) and the solids ``ids`` (C,): ``fam[s]`` = the worst violation
    max over k, c of min(inflate - side, inflate - vertical), ``clear[s, c]`` = min over k of
    hypot(max(side, 0), max(vertical, 0)), as ``statics.reference_violations`` computes them from the gaps, and
    ``prox[s, c]`` = ``dwa._proximity(clear - inflate, influence)``.

    A point whose vertical gap or box gap to a solid exceeds ``far`` (> inflate + influence) is skipped: its
    violation is negative and its clearance above ``far``; so is one whose gaps (the box gap less ``slack``) are
    at least ``inflate`` and whose box bound of the clearance is beyond ``far`` or the least found so far (it
    neither violates nor lowers that, or only beyond ``far``). So ``fam`` is
    exact where positive (else <= 0; -inf when nothing was measured), ``clear`` exact where at most ``far`` (else
    above it; inf when nothing was measured) and ``prox`` exact everywhere (0 beyond ``far``)."""
    s_count, k_count = pts.shape[0], pts.shape[1]
    c_count = ids.shape[0]
    for s in range(s_count):
        fam[s] = -math.inf
    clear[:, :] = math.inf
    prox[:, :] = 0.0
    # The bounding box of every sample's rollout, then of all of them: most solids are dismissed whole.
    lo = np.empty((s_count, 3))
    hi = np.empty((s_count, 3))
    for s in range(s_count):
        for d in range(3):
            a = pts[s, 0, d]
            b = a
            for k in range(1, k_count):
                v = pts[s, k, d]
                a = min(a, v)
                b = max(b, v)
            lo[s, d] = a
            hi[s, d] = b
    # The k-th points of all the rollouts: the first sample's and how far the others stray from it horizontally,
    # and their heights (the window is narrow, so they bunch: a solid far from a bunch skips those points).
    tube = np.empty(k_count)
    tlo = np.empty(k_count)
    thi = np.empty(k_count)
    for k in range(k_count):
        spread = 0.0
        zl = pts[0, k, 2]
        zh = zl
        for s in range(1, s_count):
            spread = max(spread, math.hypot(pts[s, k, 0] - pts[0, k, 0], pts[s, k, 1] - pts[0, k, 1]))
            zl = min(zl, pts[s, k, 2])
            zh = max(zh, pts[s, k, 2])
        tube[k] = spread * (1.0 + 1e-12) + slack
        tlo[k] = zl
        thi[k] = zh
    active = np.empty(k_count, dtype=np.int64)
    # Groups of consecutive samples (neighbours in the window's lattice: alike rollouts) and their boxes.
    g_count = (s_count + _GROUP - 1) // _GROUP
    glo = np.empty((g_count + 1, 3))
    ghi = np.empty((g_count + 1, 3))
    for d in range(3):
        for g in range(g_count):
            glo[g, d] = lo[g * _GROUP : min((g + 1) * _GROUP, s_count), d].min()
            ghi[g, d] = hi[g * _GROUP : min((g + 1) * _GROUP, s_count), d].max()
        glo[g_count, d] = glo[:g_count, d].min()  # and of all the samples
        ghi[g_count, d] = ghi[:g_count, d].max()
    for j in range(c_count):
        c = ids[j]
        if base[c] - ghi[g_count, 2] > far or glo[g_count, 2] - top[c] > far:
            continue
        if _box_lower(kind, c, glo[g_count], ghi[g_count], geo) > far:
            continue
        n_active = 0
        for k in range(k_count):
            if base[c] - thi[k] > far or tlo[k] - top[c] > far:
                continue
            if _box_gap(kind, c, pts[0, k, 0], pts[0, k, 1], geo) - tube[k] > far:
                continue  # every rollout's k-th point is within tube[k] of the first's: its box gap exceeds far
            active[n_active] = k
            n_active += 1
        if n_active == 0:
            continue
        for s in range(s_count):
            if s % _GROUP == 0:
                g = s // _GROUP
                if (
                    base[c] - ghi[g, 2] > far
                    or glo[g, 2] - top[c] > far
                    or _box_lower(kind, c, glo[g], ghi[g], geo) > far
                ):
                    s_skip = min(s + _GROUP, s_count)
                else:
                    s_skip = s
            if s < s_skip:
                continue
            if base[c] - hi[s, 2] > far or lo[s, 2] - top[c] > far:
                continue
            if _box_lower(kind, c, lo[s], hi[s], geo) > far:
                continue
            best = math.inf
            worst = fam[s]
            for q in range(n_active):
                k = active[q]
                x = pts[s, k, 0]
                y = pts[s, k, 1]
                z = pts[s, k, 2]
                vertical = max(base[c] - z, z - top[c])
                box = _box_gap(kind, c, x, y, geo) - slack  # <= its side gap
                low = max(box, vertical)
                if low > far:
                    continue
                if low >= inflate:  # it cannot violate: is its clearance beyond the least found, or beyond far?
                    bound = _hypot_bound(box, vertical)
                    if bound >= best or bound > far:
                        continue
                side = _side_gap(kind, c, x, y, geo, offsets, edges)
                v = min(inflate - side, inflate - vertical)
                if v > worst:
                    worst = v
                d = math.hypot(max(side, 0.0), max(vertical, 0.0))
                if d < best:
                    best = d
            clear[s, j] = best
            fam[s] = worst
            # np.square(np.clip(1 - (clear - inflate) / influence, 0, None)), operation for operation
            q = max(1.0 - (best - inflate) / influence, 0.0)
            prox[s, j] = q * q


@njit(cache=True)
def near_solids(
    kind, geo, base, top, offsets, edges, header, start, items, x, y, z, reach, slack, mark, out, side, vertical
):
    """The solids whose horizontal gap at (x, y) is at most ``reach``: of those the grid ``header``/``start``/
    ``items`` lists in the cells meeting the box p ± reach (one cell more each side, as
    ``spatial_index.listed_in_box``), or of all without the grid (``header[3]`` = 0). Writes their ids
    (ascending) into ``out`` and their gaps at (x, y, z) into ``side`` and ``vertical``; returns how many.
    ``mark`` (all False, count,) is scratch, left all False."""
    n = 0
    if header[3] > 0.0:
        h = header[2]
        nx = int(header[3])
        ny = int(header[4])
        c0 = max(math.floor((x - reach - header[0]) / h) - 1, 0)
        c1 = min(math.floor((x + reach - header[0]) / h) + 1, nx - 1)
        r0 = max(math.floor((y - reach - header[1]) / h) - 1, 0)
        r1 = min(math.floor((y + reach - header[1]) / h) + 1, ny - 1)
        if c0 > c1:
            r1 = r0 - 1  # the box misses the grid: nothing listed
        for r in range(r0, r1 + 1):
            for j in range(start[r * nx + c0], start[r * nx + c1 + 1]):
                o = items[j]
                if not mark[o]:
                    mark[o] = True
                    # a box gap beyond reach: its exact gap is too (kept out before the sort)
                    if _box_gap(kind, o, x, y, geo) <= reach + slack:
                        out[n] = o
                        n += 1
        for r in range(r0, r1 + 1):  # unmark what the walk marked
            for j in range(start[r * nx + c0], start[r * nx + c1 + 1]):
                mark[items[j]] = False
        out[:n] = np.sort(out[:n])
    else:
        for o in range(base.shape[0]):
            if _box_gap(kind, o, x, y, geo) <= reach + slack:
                out[n] = o
                n += 1
    m = 0
    for q in range(n):
        c = out[q]
        g = _side_gap(kind, c, x, y, geo, offsets, edges)
        if g <= reach:
            out[m] = c
            side[m] = g
            vertical[m] = max(base[c] - z, z - top[c])
            m += 1
    return m


@njit(cache=True)
def _box_lower(kind, c, lo, hi, geo):
    """A lower bound of the box gap of any point of the box [lo, hi] (x, y) to solid c (see :func:`_box_gap`)."""
    if kind == CYLINDER:
        r = geo[c, 2]
        gx = max(lo[0] - geo[c, 0], geo[c, 0] - hi[0])
        gy = max(lo[1] - geo[c, 1], geo[c, 1] - hi[1])
        return max(gx, gy) - r
    pad = geo[c, 4]
    gx = max(geo[c, 0] - hi[0], lo[0] - geo[c, 2])
    gy = max(geo[c, 1] - hi[1], lo[1] - geo[c, 3])
    return max(gx, gy) - pad


@njit(cache=True)
def _clearance(kind, c, x, y, z, geo, base, top, offsets, edges):
    """``cylinder_clearance`` / ``prism_clearance`` of one point and solid: signed, negative inside."""
    side = _side_gap(kind, c, x, y, geo, offsets, edges)
    vertical = max(base[c] - z, z - top[c])
    if side < 0.0 and vertical < 0.0:
        return max(side, vertical)
    return math.hypot(max(side, 0.0), max(vertical, 0.0))


@njit(cache=True)
def _hypot_bound(box, vertical):
    """A lower bound of the clearance hypot(max(side, 0), max(vertical, 0)) of a point outside the solid, from a
    lower bound ``box`` of its side gap (a hair under: hypot's rounding)."""
    return math.hypot(max(box, 0.0), max(vertical, 0.0)) * (1.0 - 1e-12)


@njit(cache=True)
def _lower(kind, c, x, y, z, geo, base, top, slack):
    """A lower bound of the signed clearance of the point to solid c (``_clearance``): the box bound of its
    Euclidean distance outside, the larger gap (both negative) inside."""
    box = _box_gap(kind, c, x, y, geo) - slack
    vertical = max(base[c] - z, z - top[c])
    if box > 0.0 or vertical > 0.0:
        return _hypot_bound(box, vertical)
    return max(box, vertical)


@njit(cache=True)
def least_clearances(kind, geo, base, top, offsets, edges, pos, slack, per_point, per_solid):
    """Fold the clearances of the points ``pos`` (N, 3) to the solids c into ``per_point`` (N,) and ``per_solid``
    (C,) (running minima, updated in place): the row and column minima of the (N, C) table of
    ``cylinder_clearance`` / ``prism_clearance``, without it. A pair is measured only when its box bound is
    below the running minimum it could lower."""
    n = pos.shape[0]
    c_count = base.shape[0]
    # Per solid: its nearest point, starting from the one nearest its box (so the bound dismisses the others).
    for c in range(c_count):
        first = 0
        low = math.inf
        for i in range(n):
            b = max(_box_gap(kind, c, pos[i, 0], pos[i, 1], geo), max(base[c] - pos[i, 2], pos[i, 2] - top[c]))
            if b < low:
                low = b
                first = i
        best = per_solid[c]
        for j in range(n):
            i = first + j if first + j < n else first + j - n
            x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
            above = max(best, per_point[i])
            # the cheap bound first (the larger gap, at most the clearance), then the Euclidean one
            if max(_box_gap(kind, c, x, y, geo) - slack, max(base[c] - z, z - top[c])) >= above:
                continue
            if _lower(kind, c, x, y, z, geo, base, top, slack) >= above:
                continue
            d = _clearance(kind, c, x, y, z, geo, base, top, offsets, edges)
            if d < best:
                best = d
            if d < per_point[i]:
                per_point[i] = d
        per_solid[c] = best


@njit(cache=True)
def first_touched(kind, geo, base, top, offsets, edges, pts, gap, slack, start):
    """The first solid c >= ``start`` that a point of ``pts`` (M, 3) comes closer to than ``gap`` both sideways and
    vertically (``(side < gap) & (vertical < gap)``, the test of ``geometry.push_out_of_cylinders`` /
    ``push_out_of_prisms``), or -1. A point whose box gap exceeds ``gap + slack`` is not measured."""
    m = pts.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = pts[:, d].min()
        hi[d] = pts[:, d].max()
    for c in range(start, base.shape[0]):
        if base[c] - hi[2] >= gap or lo[2] - top[c] >= gap or _box_lower(kind, c, lo, hi, geo) > gap + slack:
            continue
        for i in range(m):
            x = pts[i, 0]
            y = pts[i, 1]
            z = pts[i, 2]
            if max(base[c] - z, z - top[c]) >= gap or _box_gap(kind, c, x, y, geo) > gap + slack:
                continue
            if _side_gap(kind, c, x, y, geo, offsets, edges) < gap:
                return c
    return -1
