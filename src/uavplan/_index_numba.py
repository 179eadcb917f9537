"""numba queries of :mod:`uavplan.spatial_index`: the obstacles whose boxes a segment or a point may meet.

(numba's cache keys on each kernel's own file: after editing this one, clear __pycache__ so that the kernels of
_cost_numba, _path_numba and sampling/validity recompile with it.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Up to this many candidates are sorted by insertion (in place); more by numpy's sort.
_INSERTION_MAX = 48


@njit(cache=True)
def sort_ids(cand, n):
    """Sort cand[:n] ascending in place."""
    if n > _INSERTION_MAX:
        cand[:n] = np.sort(cand[:n])
        return
    for i in range(1, n):
        v = cand[i]
        j = i - 1
        while j >= 0 and cand[j] > v:
            cand[j + 1] = cand[j]
            j -= 1
        cand[j + 1] = v


@njit(cache=True)
def edge_t(edge, g0, g1):
    """The walk's parameter t in [0, 1] where the line g0 -> g1 (grid coordinates) crosses the grid line ``edge``."""
    t = (edge - g0) / (g1 - g0)
    return min(max(t, 0.0), 1.0)


@njit(cache=True)
def walk_start(x0, y0, x1, y1, ox, oy, h, off):
    """The start of an Amanatides–Woo walk over a grid of ``h``-sided cells from ``(ox, oy)``, its coordinates
    shifted by ``off`` (the DEM's look-up: origin 0, ``off`` = shift - 1; an index: ``off`` 0): the segment's ends in
    grid coordinates (gx0, gy0, gx1, gy1), the first cell's (column, row), how many x and y grid lines it crosses,
    and whether x and y grow."""
    gx0 = (x0 - ox) / h + off
    gy0 = (y0 - oy) / h + off
    gx1 = (x1 - ox) / h + off
    gy1 = (y1 - oy) / h + off
    kx0 = math.floor(gx0)
    ky0 = math.floor(gy0)
    return (
        gx0,
        gy0,
        gx1,
        gy1,
        kx0,
        ky0,
        int(abs(math.floor(gx1) - kx0)),
        int(abs(math.floor(gy1) - ky0)),
        math.floor(gx1) > kx0,
        math.floor(gy1) > ky0,
    )


@njit(cache=True)
def next_cut(ix, iy, nx, ny, kx0, ky0, upx, upy, gx0, gy0, gx1, gy1):
    """One step of an Amanatides–Woo walk: the next of the ``nx`` x and ``ny`` y grid-line crossings in order of t
    (x first on a tie), given ``ix``/``iy`` already taken; returns (t, ix, iy, last), t = 1 once all are taken."""
    if ix >= nx and iy >= ny:
        return 1.0, ix, iy, True
    tx = edge_t(kx0 + 1.0 + ix if upx else kx0 - ix, gx0, gx1) if ix < nx else math.inf
    ty = edge_t(ky0 + 1.0 + iy if upy else ky0 - iy, gy0, gy1) if iy < ny else math.inf
    if tx <= ty:
        return tx, ix + 1, iy, False
    return ty, ix, iy + 1, False


@njit(cache=True, inline="always")
def segment_candidates(header, start, items, zband, x0, y0, z0, x1, y1, z1, stamp, sid, cand):
    """Write into cand the ids (in no particular order: see :func:`sort_ids`) of the obstacles listed in the
    grid cells the segment crosses at a height inside the cell's band; return how many. ``stamp`` (K,) holds,
    per obstacle, the last ``sid`` that listed it, so each is listed once per segment (a new ``sid`` each time).

    An Amanatides–Woo walk: the x and y grid-line crossings are merged in order of t, and each piece between
    two cuts lies in the cell of its midpoint. A piece whose altitude range (grown by the z slack) misses the
    cell's height band is skipped, and so is a listed obstacle whose own band it misses: neither can reach it
    inside its own band. On a grid listed by top (``spatial_index.by_top``, header[9] = 1) a cell is read only down
    to its first listing whose top is under the piece: every later one's is too. Returns -1 (test every obstacle)
    for a segment with a non-finite coordinate.
    """
    if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(x1) and math.isfinite(y1)):
        return -1  # no walk: the caller tests every obstacle
    if not (math.isfinite(z0) and math.isfinite(z1)):
        return -1
    zs = header[6]
    if max(z0, z1) + zs < header[7] or min(z0, z1) - zs > header[8]:
        return 0  # the whole segment passes above (or below) every obstacle's band
    ox = header[0]
    oy = header[1]
    h = header[2]
    nx = int(header[3])
    ny = int(header[4])
    ncell = nx * ny
    by_top = header[9] > 0.0
    gx0, gy0, gx1, gy1, kx0, ky0, steps_x, steps_y, upx, upy = walk_start(x0, y0, x1, y1, ox, oy, h, 0.0)
    dz = z1 - z0
    n = 0
    ix = 0
    iy = 0
    t_prev = 0.0
    for _ in range(steps_x + steps_y + 1):
        t_cut, ix, iy, _last = next_cut(ix, iy, steps_x, steps_y, kx0, ky0, upx, upy, gx0, gy0, gx1, gy1)
        mid = 0.5 * (t_prev + t_cut)
        col = int(math.floor(gx0 + mid * (gx1 - gx0)))  # noqa: RUF046 (numba needs the explicit int)
        row = int(math.floor(gy0 + mid * (gy1 - gy0)))  # noqa: RUF046
        if col >= 0 and col < nx and row >= 0 and row < ny:
            c = row * nx + col
            lo = start[c]
            hi = start[c + 1]
            if hi > lo:
                za = z0 + t_prev * dz
                zb = z0 + t_cut * dz
                ztop = max(za, zb) + zs
                zbot = min(za, zb) - zs
                if ztop >= zband[c, 0] and zbot <= zband[c, 1]:
                    for j in range(lo, hi):
                        if by_top and zbot > zband[ncell + j, 1]:
                            break  # this listing's top and every later one's are under the piece
                        o = items[j]
                        # Listed once, and only by a piece inside its own band (zband row ncell + j).
                        if stamp[o] != sid and ztop >= zband[ncell + j, 0] and zbot <= zband[ncell + j, 1]:
                            stamp[o] = sid
                            cand[n] = o
                            n += 1
        t_prev = t_cut
    return n


@njit(cache=True)
def point_cell(header, x, y):
    """The grid cell holding the point (x, y), or -1 outside the grid (then no obstacle's box holds it)."""
    col = math.floor((x - header[0]) / header[2])
    row = math.floor((y - header[1]) / header[2])
    nx = int(header[3])
    if col >= 0 and col < nx and row >= 0 and row < int(header[4]):
        return int(row) * nx + int(col)
    return -1


@njit(cache=True)
def listed_range(header, start, x, y, k):
    """The range of ``items`` listing the obstacles of the cell holding (x, y) (empty off the grid), or (0, k)
    for the disabled index (the caller then loops over every obstacle)."""
    if header[3] <= 0.0:
        return 0, k
    g = point_cell(header, x, y)
    if g < 0:
        return 0, 0
    return start[g], start[g + 1]
