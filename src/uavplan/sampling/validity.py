"""Where a UAV may be and fly, for sampling-based planners: the flight cost's own feasibility, per state and segment.

States are absolute (x, y, z): a straight motion between two of them is then exactly the
segment the cost scores (it joins waypoints in absolute altitude). The model holds the cost's
constants (:class:`~uavplan.cost._Model`: the solids, the band, the ground clearance) and tests
them with :mod:`uavplan.geometry` and :class:`~uavplan.world.terrain.Terrain`:

- a **state** is valid when it is on the map, its height above ground is inside the altitude band
  (and at least the ground clearance, at most the maximum altitude, when the scenario sets them)
  and it is outside every solid the cost forbids: the cylinders of radius R + UAV size and, with an
  obstacle margin, the keep-out solids (R + D + margin, base - margin to top + margin), and the prisms
  grown alike (pad D + margin, base - margin to top + margin);
- a **segment** is clear when it meets none of those solids (the cost's exact test);
- the ground along a segment is checked exactly over the DEM's cells
  (:func:`~uavplan.geometry.segment_ground_profile`): with ``band_along_segments`` (the default for
  planning) the height above ground stays inside the band (and the clearance) over the whole length,
  which makes every point of a planned polyline a valid waypoint; without it only the scenario's own
  along-segment limits (ground clearance, maximum altitude) are checked, which is the cost's rule.

The batch functions (numpy, on geometry.py) are the reference; the scalar kernels (numba, on the
cost kernel's functions and ``_prism_numba``'s) answer one planner callback at a time, which is what OMPL asks for.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .. import _cost_numba, _prism_numba, geometry
from .._index_numba import listed_range, segment_candidates
from ..cost import _Model, prism_rows
from ..geometry import Cylinders, Prisms
from ..scenario import Scenario
from ..spatial_index import GridIndex, empty_index, keep_out_index, no_pyramid, prism_index, terrain_pyramid
from ..world.terrain import Terrain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# Layout of the kernels' constants array (one array, so that a numba call checks few arguments).
_X0, _X1, _Y0, _Y1, _CELL, _SHIFT, _STATE_LO, _STATE_HI, _SEG_LO, _SEG_HI, _ALONG = range(11)


@dataclass(frozen=True, eq=False)
class ValidityModel:
    """The scenario's constants for validity tests (absolute altitudes throughout)."""

    terrain: Terrain
    solids: Cylinders  # what no state or segment may meet (see :meth:`of`)
    zmin: float
    zmax: float
    clear_lo: float  # the cost's least height above ground along segments (-inf: none)
    clear_hi: float  # the cost's most height above ground along segments (inf: none)
    band_along_segments: bool = True
    index: GridIndex = dataclasses.field(default_factory=empty_index)  # over the solids (the cost's index)
    #: the prisms no state or segment may meet: pad grown by D + margin, band by the margin (with margin 0 the
    #: cost's collision prisms, grown by D)
    prisms: Prisms = dataclasses.field(default_factory=Prisms.empty)
    prism_index: GridIndex = dataclasses.field(default_factory=empty_index)  # over the prisms (the cost's)

    @classmethod
    def of(cls, scenario: Scenario, *, band_along_segments: bool = True) -> ValidityModel:
        """The model of ``scenario``: the cost's solids, altitude band and ground clearance."""
        m = _Model.of(scenario)
        # With a margin the keep-out solids hold the R + D cylinders (wider by the margin, taller by it at
        # both ends), so meeting either is meeting the keep-out solid; without one they are the cylinders.
        solids = m.keep_out_cylinders if m.keep_out_cylinders.count else scenario.keep_out_paper()
        # The solids are scenario.keep_out() either way (a zero margin inflates by nothing): its index.
        index = keep_out_index(scenario)
        prisms = scenario.keep_out_prisms()
        return cls(
            m.terrain, solids, m.zmin, m.zmax, m.clear_lo, m.clear_hi, band_along_segments, index, prisms,
            prism_index(scenario),
        )  # fmt: skip

    @property
    def state_bounds(self) -> tuple[float, float]:
        """The heights above ground a valid state lies between (band and clearance)."""
        return max(self.zmin, self.clear_lo), min(self.zmax, self.clear_hi)

    @property
    def segment_bounds(self) -> tuple[float, float]:
        """The heights above ground a valid segment keeps along its whole length (±inf: not checked)."""
        return self.state_bounds if self.band_along_segments else (self.clear_lo, self.clear_hi)

    @property
    def checks_along_segments(self) -> bool:
        """True when the ground is checked along segments, not only at their ends."""
        lo, hi = self.segment_bounds
        return lo > -math.inf or hi < math.inf

    def z_bounds(self) -> tuple[float, float]:
        """The absolute altitudes any valid state lies between."""
        lo, hi = self.state_bounds
        elev = self.terrain.elevation
        return float(elev.min()) + lo, float(elev.max()) + hi

    # ------------------------------------------------------------------------------------------
    # batch reference (numpy, on geometry.py)

    def states_valid(self, pts: FloatArray) -> BoolArray:
        """(m,) validity of absolute states (m, 3)."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        lo, hi = self.state_bounds
        above = geometry.above_ground(self.terrain, p)
        inside = geometry.inside_cylinders(self.solids, p[:, 0], p[:, 1], p[:, 2]).any(axis=-1)
        if self.prisms.count:
            inside |= geometry.inside_prisms(self.prisms, p[:, 0], p[:, 1], p[:, 2]).any(axis=-1)
        return np.asarray(self.terrain.contains(p[:, 0], p[:, 1]) & (above >= lo) & (above <= hi) & ~inside)

    def segments_clear(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) True where the segment a -> b (absolute, (m, 3) each) meets no solid (the cost's exact test)."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        hit = geometry.segments_hit_cylinders(self.solids, a, b)
        if self.prisms.count:
            hit |= geometry.segments_hit_prisms(self.prisms, a, b)
        return np.asarray(~hit)

    def segments_in_band(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) True where the height above ground stays within :attr:`segment_bounds` along the whole segment
        (exact on the DEM's cells; the segments must lie on the map)."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        lo, hi = self.segment_bounds
        low, high = geometry.segment_ground_profile(self.terrain, a, b)
        return np.asarray((low >= lo) & (high <= hi))

    def segments_valid(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) validity of whole motions: both ends valid, clear of the solids and (when checked) in the
        band or clearance throughout."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        ok = self.states_valid(a) & self.states_valid(b) & self.segments_clear(a, b)
        if self.checks_along_segments and ok.any():
            idx = np.flatnonzero(ok)  # both ends on the map, so the whole segment is
            ok[idx] = self.segments_in_band(a[idx], b[idx])
        return np.asarray(ok)

    # ------------------------------------------------------------------------------------------
    # scalar kernels (one planner callback)

    @functools.cached_property
    def _index_args(self) -> tuple[Any, ...]:
        """The index's arrays and the segment query's scratch (``stamp``: K + 1, its last slot the query count;
        ``cand``: K), for the kernels."""
        k = self.solids.count if self.index.enabled else 0
        return (*self.index.kernel_args(), np.full(k + 1, -1, dtype=np.int64), np.empty(k, dtype=np.int64))

    @functools.cached_property
    def _kernel_args(self) -> tuple[FloatArray, NDArray[np.float32], NDArray[np.int64], FloatArray, FloatArray]:
        """(elevation, terrain pyramid and its levels, solids (K, 5), constants): the numba kernels' first arguments."""
        t = self.terrain
        (x0, x1), (y0, y1) = t.x_range, t.y_range
        (slo, shi), (glo, ghi) = self.state_bounds, self.segment_bounds
        along = self.checks_along_segments
        consts = np.array([x0, x1, y0, y1, t.cell, t.cell_shift, slo, shi, glo, ghi, float(along)])
        s = self.solids
        solids = np.ascontiguousarray(np.stack([s.cx, s.cy, s.base, s.top, s.radius], axis=1).reshape(-1, 5))
        # The terrain pyramid of the cost kernel's ground check (built only when the ground is checked).
        pyr, pmeta = terrain_pyramid(t) if along else no_pyramid()
        return t.elevation, pyr, pmeta, solids, consts

    @functools.cached_property
    def _prism_args(self) -> tuple[Any, ...]:
        """(rows (P, 8), offsets (P + 1,), edges (E, 4)): the prisms in the layout of ``_prism_numba``; then the
        prism index's arrays, every prism's id and the segment query's scratch (as :attr:`_index_args`)."""
        table, offsets = self.prisms.edges()
        p = self.prisms.count
        q = p if self.prism_index.enabled else 0
        return (
            prism_rows(self.prisms, self.prisms.pad), offsets, np.ascontiguousarray(table.reshape(-1, 4)),
            *self.prism_index.kernel_args(), _prism_numba.all_ids(p),
            np.full(q + 1, -1, dtype=np.int64), np.empty(q, dtype=np.int64),
        )  # fmt: skip

    @functools.cached_property
    def state_valid(self) -> Callable[[float, float, float], bool]:
        """``state_valid(x, y, z)``: validity of one absolute state (numba kernel, same rule as :meth:`states_valid`).

        A compiled function with the model's arrays bound, so that a planner's callback pays one call.
        """
        elev, _, _, solids, consts = self._kernel_args
        args: tuple[Any, ...] = (elev, solids, consts, *self._index_args[:4])
        if not self.prisms.count:
            return functools.partial(_state_ok, *args)
        return functools.partial(_state_ok_prisms, *(*args, *self._prism_args))

    @functools.cached_property
    def motion_valid(self) -> Callable[[float, float, float, float, float, float], bool]:
        """``motion_valid(ax, ay, az, bx, by, bz)``: validity of one straight motion, both ends included (numba
        kernel, as :meth:`segments_valid`; bound like :attr:`state_valid`)."""
        args: tuple[Any, ...] = (*self._kernel_args, *self._index_args)
        if not self.prisms.count:
            return functools.partial(_motion_ok, *args)
        return functools.partial(_motion_ok_prisms, *(*args, *self._prism_args))

    def motions_valid(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """(m,) :attr:`motion_valid` for many motions, ends included (one compiled loop)."""
        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
        out = np.empty(a.shape[0], dtype=np.bool_)
        args: tuple[Any, ...] = (*self._kernel_args, *self._index_args)
        if self.prisms.count:
            _motions_ok_prisms(*(*args, *self._prism_args, a, b, out))
        else:
            _motions_ok(*(*args, a, b, out))
        return out


@njit(cache=True)
def _state_ok(elev, solids, consts, gheader, gstart, gitems, gzband, x, y, z):  # pragma: no cover - numba
    """``states_valid`` for one state: on the map, in the bounds above ground, outside every solid (with the
    index, the solids listed in the state's grid cell: the others' boxes do not hold it)."""
    if not (x >= consts[_X0] and x <= consts[_X1] and y >= consts[_Y0] and y <= consts[_Y1]):
        return False
    above = z - _cost_numba._ground(elev, x, y, consts[_CELL], consts[_SHIFT])
    if not (above >= consts[_STATE_LO] and above <= consts[_STATE_HI]):
        return False
    grid = gheader[3] > 0.0
    lo, hi = listed_range(gheader, gstart, x, y, solids.shape[0])
    for q in range(lo, hi):
        if _holds(solids, gitems[q] if grid else q, x, y, z):
            return False
    return True


@njit(cache=True)
def _holds(solids, c, x, y, z):  # pragma: no cover - numba
    """Solid c holds the point (closed)."""
    return z >= solids[c, 2] and z <= solids[c, 3] and math.hypot(x - solids[c, 0], y - solids[c, 1]) <= solids[c, 4]


@njit(cache=True)
def _solid_met(ax, ay, az, dx, dy, dz, a, xlo, xhi, ylo, yhi, solids, c):  # pragma: no cover - numba
    """The segment meets solid c (bounding-box rejection first)."""
    cx, cy, r = solids[c, 0], solids[c, 1], solids[c, 4]
    if cx - xhi > r or xlo - cx > r or cy - yhi > r or ylo - cy > r:
        return False
    d = _cost_numba._band_approach(ax, ay, az, dx, dy, dz, a, cx, cy, solids[c, 2], solids[c, 3])
    return d >= 0.0 and d <= r


@njit(cache=True)
def _segment_meets_solids(
    ax, ay, az, bx, by, bz, solids, gheader, gstart, gitems, gzband, stamp, cand
):  # pragma: no cover - numba
    """``geometry.segments_hit_cylinders`` for one segment, with a bounding-box rejection first (with the index:
    over the solids listed along the segment; whether any is met does not depend on the order)."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    a = dx * dx + dy * dy
    xlo, xhi, ylo, yhi = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
    k = solids.shape[0]
    if gheader[3] > 0.0:
        if max(az, bz) + gheader[6] < gheader[7] or min(az, bz) - gheader[6] > gheader[8]:
            return False
        stamp[k] += 1
        n = segment_candidates(gheader, gstart, gitems, gzband, ax, ay, az, bx, by, bz, stamp, stamp[k], cand)
        if n >= 0:
            for j in range(n):
                if _solid_met(ax, ay, az, dx, dy, dz, a, xlo, xhi, ylo, yhi, solids, cand[j]):
                    return True
            return False
    for c in range(k):
        if _solid_met(ax, ay, az, dx, dy, dz, a, xlo, xhi, ylo, yhi, solids, c):
            return True
    return False


@njit(cache=True)
def _motion_ok(
    elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, ax, ay, az, bx, by, bz
):  # pragma: no cover - numba
    """``segments_valid`` for one motion: both ends, the solids, then (when checked) the ground along it."""
    if not (
        _state_ok(elev, solids, consts, gheader, gstart, gitems, gzband, ax, ay, az)
        and _state_ok(elev, solids, consts, gheader, gstart, gitems, gzband, bx, by, bz)
    ):
        return False
    if _segment_meets_solids(ax, ay, az, bx, by, bz, solids, gheader, gstart, gitems, gzband, stamp, cand):
        return False
    if consts[_ALONG] == 0.0:
        return True
    return _cost_numba.segment_clear_pyramid(
        elev, pyr, pmeta, ax, ay, az, bx, by, bz, consts[_CELL], consts[_SHIFT], consts[_SEG_LO], consts[_SEG_HI]
    )


@njit(cache=True)
def _motions_ok(
    elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, a, b, out
):  # pragma: no cover - numba
    # Views without reference counts for the per-motion calls (this loop holds the arrays: _cost_numba.borrowed).
    view = _cost_numba.borrowed
    elev, pyr, pmeta, solids, consts = view(elev), view(pyr), view(pmeta), view(solids), view(consts)
    gheader, gstart, gitems, gzband = view(gheader), view(gstart), view(gitems), view(gzband)
    stamp, cand = view(stamp), view(cand)  # (written through: a view shares the data)
    for i in range(a.shape[0]):
        out[i] = _motion_ok(
            elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand,
            a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2],
        )  # fmt: skip


@njit(cache=True)
def _state_ok_prisms(
    elev, solids, consts, gheader, gstart, gitems, gzband, rows, offsets, edges, pheader, pstart, pitems, pzband,
    pall, pstamp, pcand, x, y, z,
):  # pragma: no cover - numba  # fmt: skip
    """``_state_ok`` and outside every prism (a zero-length segment meets a solid exactly when it is inside); with
    the prism index, the prisms listed in the state's cell (the others' boxes do not hold it)."""
    if not _state_ok(elev, solids, consts, gheader, gstart, gitems, gzband, x, y, z):
        return False
    if pheader[3] > 0.0:
        lo, hi = listed_range(pheader, pstart, x, y, 0)
        return not _prism_numba.hits_prisms(rows, offsets, edges, pitems[lo:hi], hi - lo, x, y, z, 0.0, 0.0, 0.0)
    return not _prism_numba.hits_prisms(rows, offsets, edges, pall, pall.shape[0], x, y, z, 0.0, 0.0, 0.0)


@njit(cache=True)
def _motion_ok_prisms(
    elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, rows, offsets, edges,
    pheader, pstart, pitems, pzband, pall, pstamp, pcand, ax, ay, az, bx, by, bz,
):  # pragma: no cover - numba  # fmt: skip
    """``_motion_ok`` and clear of every prism (a segment clear of a solid has both its ends outside it); with the
    prism index, the prisms listed along it (any-of: the order cannot matter)."""
    ids, n = pall, pall.shape[0]
    if pheader[3] > 0.0:
        q = pall.shape[0]
        pstamp[q] += 1
        got = segment_candidates(pheader, pstart, pitems, pzband, ax, ay, az, bx, by, bz, pstamp, pstamp[q], pcand)
        if got >= 0:
            ids, n = pcand, got
    if _prism_numba.hits_prisms(rows, offsets, edges, ids, n, ax, ay, az, bx - ax, by - ay, bz - az):
        return False
    return _motion_ok(
        elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, ax, ay, az, bx, by, bz
    )


@njit(cache=True)
def _motions_ok_prisms(
    elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, rows, offsets, edges,
    pheader, pstart, pitems, pzband, pall, pstamp, pcand, a, b, out,
):  # pragma: no cover - numba  # fmt: skip
    view = _cost_numba.borrowed  # (as in _motions_ok)
    elev, pyr, pmeta, solids, consts = view(elev), view(pyr), view(pmeta), view(solids), view(consts)
    gheader, gstart, gitems, gzband = view(gheader), view(gstart), view(gitems), view(gzband)
    stamp, cand = view(stamp), view(cand)  # (written through: a view shares the data)
    rows, offsets, edges, pall = view(rows), view(offsets), view(edges), view(pall)
    pstamp, pcand = view(pstamp), view(pcand)
    pheader, pstart, pitems, pzband = view(pheader), view(pstart), view(pitems), view(pzband)
    for i in range(a.shape[0]):
        out[i] = _motion_ok_prisms(
            elev, pyr, pmeta, solids, consts, gheader, gstart, gitems, gzband, stamp, cand, rows, offsets, edges,
            pheader, pstart, pitems, pzband, pall, pstamp, pcand, a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2],
        )  # fmt: skip
