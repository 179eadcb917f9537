"""Where a UAV may be and fly, for sampling-based planners: the flight cost's own feasibility, per state and segment.

States are absolute (x, y, z): a straight motion between two of them is then exactly the
segment the cost scores (it joins waypoints in absolute altitude). The model is built on the
cost's functions (its cylinder table of radius R + UAV size and its exact segment-cylinder test,
the terrain's nearest-cell ground):

- a **state** is valid when it is on the map, its height above ground is inside the altitude band
  and it is outside every solid cylinder of radius R + UAV size (closed, as the cost's hit test);
- a **segment** is clear when it meets no such cylinder (the cost's exact test: threat finite);
- with ``band_along_segments`` (the default for planning) a segment must also stay inside the band
  over its whole length, tested exactly on the DEM's cells: the ground is constant on each cell,
  so the height above ground is checked at every cell-boundary crossing. The cost itself only
  checks the band at waypoints, so this is stricter, and it makes every point of a planned
  polyline a valid waypoint.

The batch functions (numpy, on the cost's code) are the reference; the scalar kernels (numba)
answer one planner callback at a time, which is what OMPL asks for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..cost import _Model, _threat_numpy
from ..scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class ValidityModel:
    """The scenario's constants for validity tests (absolute altitudes throughout)."""

    elevation: FloatArray
    cyl: FloatArray  # (K, 6) the cost's table: cx, cy, base, top, R + UAV size, R + UAV size + L
    zmin: float
    zmax: float
    band_along_segments: bool = True

    @classmethod
    def of(cls, scenario: Scenario, *, band_along_segments: bool = True) -> ValidityModel:
        """The model of ``scenario`` (the cost's cylinder table and altitude band)."""
        m = _Model.of(scenario)
        return cls(m.elevation, m.cyl, m.zmin, m.zmax, band_along_segments)

    @property
    def width(self) -> int:
        """Map width in cells (x in [1, width])."""
        return int(self.elevation.shape[1])

    @property
    def height(self) -> int:
        """Map height in cells (y in [1, height])."""
        return int(self.elevation.shape[0])

    def z_bounds(self) -> tuple[float, float]:
        """The absolute altitudes any valid state lies between."""
        return float(self.elevation.min()) + self.zmin, float(self.elevation.max()) + self.zmax

    def ground(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Ground elevation under map points (the cost's nearest-cell look-up)."""
        col = np.clip(np.floor(np.asarray(x, dtype=np.float64) + 0.5).astype(np.intp) - 1, 0, self.width - 1)
        row = np.clip(np.floor(np.asarray(y, dtype=np.float64) + 0.5).astype(np.intp) - 1, 0, self.height - 1)
        return np.asarray(self.elevation[row, col])

    # ------------------------------------------------------------------------------------------
    # batch reference (numpy)

    def states_valid(self, pts: FloatArray) -> BoolArray:
        """(m,) validity of absolute states (m, 3)."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        on_map = (x >= 1.0) & (x <= self.width) & (y >= 1.0) & (y <= self.height)
        above = z - self.ground(x, y)
        in_band = (above >= self.zmin) & (above <= self.zmax)
        c = self.cyl
        inside = (np.hypot(x[:, None] - c[:, 0], y[:, None] - c[:, 1]) <= c[:, 4]) & (
            (z[:, None] >= c[:, 2]) & (z[:, None] <= c[:, 3])
        )
        return np.asarray(on_map & in_band & ~inside.any(axis=1))

    def segments_clear(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) True where the segment a -> b (absolute, (m, 3) each) meets no solid cylinder (the cost's test)."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        d = b - a
        threat = _threat_numpy(
            self.cyl, a[:, :1], a[:, 1:2], a[:, 2:], d[:, :1], d[:, 1:2], d[:, 2:]
        )  # one segment per row
        return np.asarray(np.isfinite(threat))

    def segments_in_band(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) True where the height above ground stays in the band along the whole segment (exact on cells)."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        out = np.empty(a.shape[0], dtype=bool)
        for i in range(a.shape[0]):
            t = _cell_breaks_numpy(a[i], b[i])
            mid = 0.5 * (t[:-1] + t[1:])
            d = b[i] - a[i]
            g = self.ground(a[i, 0] + mid * d[0], a[i, 1] + mid * d[1])
            z0, z1 = a[i, 2] + t[:-1] * d[2] - g, a[i, 2] + t[1:] * d[2] - g
            lo, hi = np.minimum(z0, z1), np.maximum(z0, z1)
            out[i] = bool((lo >= self.zmin).all() and (hi <= self.zmax).all())
        return out

    def segments_valid(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) validity of whole motions: both ends valid, clear of cylinders and (optionally) in band throughout."""
        ok = self.states_valid(a) & self.states_valid(b) & self.segments_clear(a, b)
        if self.band_along_segments and ok.any():
            idx = np.flatnonzero(ok)
            ok[idx] = self.segments_in_band(np.asarray(a).reshape(-1, 3)[idx], np.asarray(b).reshape(-1, 3)[idx])
        return np.asarray(ok)

    # ------------------------------------------------------------------------------------------
    # scalar kernels (one planner callback)

    def state_valid(self, x: float, y: float, z: float) -> bool:
        """Validity of one absolute state (numba kernel, same rule as :meth:`states_valid`)."""
        return bool(_state_ok(x, y, z, self.elevation, self.cyl, self.zmin, self.zmax))

    def motion_valid(self, ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> bool:
        """Validity of one straight motion, both ends included (numba kernel, as :meth:`segments_valid`)."""
        e, c, lo, hi = self.elevation, self.cyl, self.zmin, self.zmax
        return bool(
            _state_ok(ax, ay, az, e, c, lo, hi)
            and _state_ok(bx, by, bz, e, c, lo, hi)
            and _motion_ok(ax, ay, az, bx, by, bz, e, c, lo, hi, self.band_along_segments)
        )

    def motions_valid(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) :meth:`motion_valid` for many motions, ends included (one compiled loop)."""
        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
        out = np.empty(a.shape[0], dtype=np.bool_)
        _motions_ok(a, b, self.elevation, self.cyl, self.zmin, self.zmax, self.band_along_segments, out)
        return out


def _cell_breaks_numpy(a: FloatArray, b: FloatArray) -> FloatArray:
    """Sorted segment parameters in [0, 1] where the nearest DEM cell changes (x or y + 0.5 crosses an integer)."""
    ts = [np.array([0.0, 1.0])]
    for k in (0, 1):
        lo, hi = sorted((float(a[k]), float(b[k])))
        d = float(b[k] - a[k])
        if d != 0.0:
            edges = np.arange(math.ceil(lo + 0.5), math.floor(hi + 0.5) + 1, dtype=np.float64) - 0.5
            ts.append((edges - a[k]) / d)
    t = np.unique(np.concatenate(ts))
    return t[(t >= 0.0) & (t <= 1.0)]


@njit(cache=True)
def _ground_at(elev: np.ndarray, x: float, y: float) -> float:
    col = min(max(int(math.floor(x + 0.5)) - 1, 0), elev.shape[1] - 1)  # noqa: RUF046 (numba needs the int)
    row = min(max(int(math.floor(y + 0.5)) - 1, 0), elev.shape[0] - 1)  # noqa: RUF046
    return elev[row, col]


@njit(cache=True)
def _state_ok(x: float, y: float, z: float, elev: np.ndarray, cyl: np.ndarray, zmin: float, zmax: float) -> bool:
    if not (x >= 1.0 and x <= elev.shape[1] and y >= 1.0 and y <= elev.shape[0]):
        return False
    above = z - _ground_at(elev, x, y)
    if above < zmin or above > zmax:
        return False
    for c in range(cyl.shape[0]):
        if z >= cyl[c, 2] and z <= cyl[c, 3] and math.hypot(x - cyl[c, 0], y - cyl[c, 1]) <= cyl[c, 4]:
            return False
    return True


@njit(cache=True)
def _segment_clear(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, cyl: np.ndarray
) -> bool:  # pragma: no cover - numba
    # The cost kernel's per-segment test (cost._threat_numpy / _cost_numba.cost_terms), without the threat sum.
    dx, dy, dz = bx - ax, by - ay, bz - az
    a = dx * dx + dy * dy
    xlo, xhi, ylo, yhi = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
    for c in range(cyl.shape[0]):
        r = cyl[c, 4]
        if cyl[c, 0] - xhi > r or xlo - cyl[c, 0] > r or cyl[c, 1] - yhi > r or ylo - cyl[c, 1] > r:
            continue
        base, top = cyl[c, 2], cyl[c, 3]
        if dz == 0.0:
            if az < base or az > top:
                continue
            lo, hi = 0.0, 1.0
        else:
            ta, tb = (base - az) / dz, (top - az) / dz
            lo, hi = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
            if lo > hi:
                continue
        wx, wy = ax - cyl[c, 0], ay - cyl[c, 1]
        t = -(wx * dx + wy * dy) / a if a > 0.0 else 0.0
        t = min(max(t, lo), hi)
        ex, ey = wx + t * dx, wy + t * dy
        if math.sqrt(ex * ex + ey * ey) <= r:
            return False
    return True


@njit(cache=True)
def _segment_in_band(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, elev: np.ndarray, zmin: float, zmax: float
) -> bool:  # pragma: no cover - numba
    # Breakpoints where floor(x + 0.5) or floor(y + 0.5) changes; between them the ground is one cell.
    dx, dy, dz = bx - ax, by - ay, bz - az
    nx = 0 if dx == 0.0 else int(math.floor(max(ax, bx) + 0.5)) - int(math.ceil(min(ax, bx) + 0.5)) + 1  # noqa: RUF046
    ny = 0 if dy == 0.0 else int(math.floor(max(ay, by) + 0.5)) - int(math.ceil(min(ay, by) + 0.5)) + 1  # noqa: RUF046
    nx, ny = max(nx, 0), max(ny, 0)
    t = np.empty(nx + ny + 2)
    t[0], t[1] = 0.0, 1.0
    k = 2
    if nx:
        e0 = math.ceil(min(ax, bx) + 0.5)
        for i in range(nx):
            t[k] = (e0 + i - 0.5 - ax) / dx
            k += 1
    if ny:
        e0 = math.ceil(min(ay, by) + 0.5)
        for i in range(ny):
            t[k] = (e0 + i - 0.5 - ay) / dy
            k += 1
    t = np.sort(t)
    for i in range(t.shape[0] - 1):
        t0, t1 = min(max(t[i], 0.0), 1.0), min(max(t[i + 1], 0.0), 1.0)
        if t1 <= t0:
            continue
        tm = 0.5 * (t0 + t1)
        g = _ground_at(elev, ax + tm * dx, ay + tm * dy)
        h0, h1 = az + t0 * dz - g, az + t1 * dz - g
        if min(h0, h1) < zmin or max(h0, h1) > zmax:
            return False
    return True


@njit(cache=True)
def _motion_ok(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    elev: np.ndarray,
    cyl: np.ndarray,
    zmin: float,
    zmax: float,
    along: bool,
) -> bool:  # pragma: no cover - numba
    if not _segment_clear(ax, ay, az, bx, by, bz, cyl):
        return False
    return (not along) or _segment_in_band(ax, ay, az, bx, by, bz, elev, zmin, zmax)


@njit(cache=True)
def _motions_ok(a, b, elev, cyl, zmin, zmax, along, out):  # pragma: no cover - numba
    for i in range(a.shape[0]):
        out[i] = (
            _state_ok(a[i, 0], a[i, 1], a[i, 2], elev, cyl, zmin, zmax)
            and _state_ok(b[i, 0], b[i, 1], b[i, 2], elev, cyl, zmin, zmax)
            and _motion_ok(a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2], elev, cyl, zmin, zmax, along)
        )
