"""The flight cost of paper Eqs. 1-12 for a whole population of paths at once.

F = b1·F1 + b2·F2 + b3·F3 + b4·F4 with
- F1 the 3-D length (absolute altitude = z above ground + ground),
- F2 the threat/collision term against vertical solid cylinders (exact segment-cylinder test,
  flying above a cylinder's top is free) and prisms (extruded footprints: the same ring formula with the
  exact distance from the segment's part inside the band to the footprint in place of distance to axis - R),
- F3 the altitude term (distance to the middle of the band; ∞ outside it),
- F4 the turn and climb-change penalties.

Two backends compute the same numbers: plain numpy (chunked arrays) and a numba kernel.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import geometry
from ._optional import numba_module
from .geometry import Cylinders, Prisms
from .scenario import Scenario
from .spatial_index import (
    GridIndex,
    IndexMode,
    boxes_near,
    cost_index,
    cost_scan_index,
    cylinder_solid_boxes,
    no_pyramid,
    prism_scan_index,
    terrain_pyramid,
)
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]
Backend = Literal["auto", "numpy", "numba"]

TERMS = ("length", "threat", "altitude", "smoothness")
_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class CostBreakdown:
    """Total cost, each term and feasibility for m paths (arrays of shape (m,))."""

    total: FloatArray
    length: FloatArray
    threat: FloatArray
    altitude: FloatArray
    smoothness: FloatArray

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """True where the total is finite."""
        return np.isfinite(self.total)

    def __len__(self) -> int:
        return int(self.total.shape[0])

    def json_lines(self, ids: NDArray[np.int64]) -> list[str]:
        """``json.dumps({"path": ids[i], **self.row(i)})`` for every path, built column by column."""

        def col(a: FloatArray) -> list[str]:
            # repr of the whole list formats every float in C, exactly as float.__repr__ (json's form)
            out = repr(a.tolist())[1:-1].split(", ") if a.size else []
            for i in np.flatnonzero(~np.isfinite(a)).tolist():
                out[i] = "null"
            return out

        feas = ["true" if f else "false" for f in np.isfinite(self.total).tolist()]
        return [
            f'{{"path": {p}, "total": {t}, "length": {ln}, "threat": {th}, "altitude": {al}, '
            f'"smoothness": {sm}, "feasible": {fe}}}'
            for p, t, ln, th, al, sm, fe in zip(
                np.asarray(ids).tolist(),
                col(self.total),
                col(self.length),
                col(self.threat),
                col(self.altitude),
                col(self.smoothness),
                feas,
                strict=True,
            )
        ]

    def json_text(self, ids: NDArray[np.int64]) -> bytes:
        """The :meth:`json_lines`, each ended by a newline, as bytes (written by a numba kernel when there is one)."""
        text = numba_module("_csv_numba")
        if text is None or len(self) == 0:
            return "".join(line + "\n" for line in self.json_lines(ids)).encode()
        cols = np.ascontiguousarray(np.stack([self.total, self.length, self.threat, self.altitude, self.smoothness]))
        out = text.cost_json_lines(
            np.ascontiguousarray(ids, dtype=np.int64),
            cols.view(np.uint64),
            text.JSON_TEXT,
            text.JSON_ENDS,
            text.POW5_INV_SPLIT,
            text.POW5_SPLIT,
        )
        return out.tobytes()

    def row(self, i: int) -> dict[str, Any]:
        """Path i as a JSON-friendly dict; infinite values become ``None``."""

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "total": num(self.total[i]),
            "length": num(self.length[i]),
            "threat": num(self.threat[i]),
            "altitude": num(self.altitude[i]),
            "smoothness": num(self.smoothness[i]),
            "feasible": bool(math.isfinite(self.total[i])),
        }


#: Slack of the ground-clearance test: z above ground is recomputed as (z + ground) - ground, which may be
#: an ulp off, and a waypoint at the band's lower bound must not fail a clearance equal to that bound.
GROUND_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class _Model:
    """Scenario constants laid out for the kernels."""

    terrain: Terrain
    start: FloatArray
    goal: FloatArray
    cyl: FloatArray  # (K, 6): cx, cy, base, top, R + D, R + D + L
    zmin: float
    zmax: float
    turn_max: float
    climb_max: float
    weights: FloatArray
    keep_out_cylinders: Cylinders  # the margin solids; none with margin 0
    keep_out: FloatArray  # (K', 5) the margin solids for the kernels: cx, cy, base, top, radius
    clear_lo: float  # least height above ground along segments (-inf: waypoint band only)
    clear_hi: float  # most height above ground along segments (inf: none)
    index: GridIndex  # over the cylinders' boxes of influence (disabled: brute force)
    prism_index: GridIndex  # over the prisms' boxes of influence (disabled: brute force)
    prisms: Prisms  # the prisms' paper collision solids (pad + D, base to top)
    prism_reach: FloatArray  # (P,) the threat ring's reach beyond the footprint: pad + D + L
    keep_out_prisms: Prisms  # the prisms' margin solids; none with margin 0
    prism_rows: FloatArray  # (P, 8) the paper solids in the layout of ``_prism_numba``, with the threat reach
    keep_out_prism_rows: FloatArray  # (P', 8) the margin solids in that layout (none with margin 0)

    @property
    def elevation(self) -> FloatArray:
        """The DEM's cells."""
        return self.terrain.elevation

    @property
    def prism_edges(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """The prisms' edges (E, 4) and per-prism offsets (P + 1,) for the kernels (shared by every solid)."""
        return self.prisms.edges()

    @classmethod
    def of(cls, scenario: Scenario, index: IndexMode = "auto") -> _Model:
        c, safe = scenario.cost, scenario.safety
        return cls(
            terrain=scenario.terrain,
            start=scenario.start,
            goal=scenario.goal,
            zmin=scenario.altitude[0],
            zmax=scenario.altitude[1],
            turn_max=c.turn_max_deg,
            climb_max=c.climb_max_deg,
            weights=np.asarray(c.weights, dtype=np.float64),
            clear_lo=-np.inf if safe.ground_clearance is None else safe.ground_clearance - GROUND_TOLERANCE,
            clear_hi=np.inf if safe.max_altitude is None else safe.max_altitude + GROUND_TOLERANCE,
            # The kernels sort (or any-of) their candidates: they walk the grids listed by top.
            index=cost_scan_index(scenario, index),
            prism_index=prism_scan_index(scenario, index),
            **_solids(scenario),
        )


def _solids(scenario: Scenario) -> dict[str, Any]:
    """The obstacle fields of :class:`_Model` (the solids and their kernel rows), built once per scenario and
    obstacles: the search asks at every evaluation, and on a city's prisms their rows took a tenth of it."""
    key = (scenario.obstacles, scenario.prisms, scenario.cost, scenario.safety)
    cached = _SOLIDS.get(scenario)
    if cached is not None and all(a is b for a, b in zip(cached[0], key, strict=True)):
        return cached[1]
    o, c, safe = scenario.obstacles, scenario.cost, scenario.safety
    cyl = np.stack(
        [o.cx, o.cy, o.base, o.top, o.radius + c.uav_size, o.radius + c.uav_size + c.danger_distance], axis=1
    ).reshape(-1, 6)
    # With a margin the collision solids grow; the threat ring stays R + D + L around the obstacle.
    keep_out = scenario.keep_out() if safe.obstacle_margin > 0.0 else Cylinders.from_rows([])
    if scenario.prisms.count:
        prisms = scenario.keep_out_prisms_paper()
        keep_out_prisms = scenario.keep_out_prisms() if safe.obstacle_margin > 0.0 else _NO_PRISMS
        reach = prisms.pad + c.danger_distance
        rows, keep_rows = prism_rows(prisms, reach), prism_rows(keep_out_prisms, keep_out_prisms.pad)
    else:  # a cylinder-only scenario pays nothing for prisms
        prisms, keep_out_prisms, reach, rows, keep_rows = _NO_PRISMS, _NO_PRISMS, _NO_REACH, _NO_ROWS, _NO_ROWS
    k = keep_out
    solids = {
        "cyl": np.ascontiguousarray(cyl),
        "keep_out_cylinders": k,
        "keep_out": np.ascontiguousarray(np.stack([k.cx, k.cy, k.base, k.top, k.radius], axis=1).reshape(-1, 5)),
        "prisms": prisms,
        "prism_reach": reach,
        "keep_out_prisms": keep_out_prisms,
        "prism_rows": rows,
        "keep_out_prism_rows": keep_rows,
    }
    _SOLIDS[scenario] = (key, solids)
    return solids


_SOLIDS: weakref.WeakKeyDictionary[Scenario, tuple[tuple[Any, ...], dict[str, Any]]] = weakref.WeakKeyDictionary()
_NO_PRISMS = Prisms.empty()
_NO_REACH = np.zeros(0)
_NO_ROWS = np.zeros((0, 8))


def prism_rows(pr: Prisms, reach: FloatArray) -> FloatArray:
    """(P, 8) base, top, pad, reach and footprint bbox of each prism (the layout of ``_prism_numba``)."""
    if pr.count == 0:
        return _NO_ROWS
    return np.ascontiguousarray(np.column_stack([pr.base, pr.top, pr.pad, reach, pr.bounds()]))


def evaluate_paths(
    scenario: Scenario,
    waypoints: FloatArray,
    *,
    backend: Backend = "auto",
    check: bool = True,
    index: IndexMode = "auto",
) -> CostBreakdown:
    """Cost of m paths given as interior waypoints (m, n, 3), z above ground; start and goal are added.

    ``check`` raises :class:`~uavplan.errors.OffMapError` for a waypoint off the map; callers that
    produce waypoints by decoding (always on the map) may skip it. ``index`` "none" makes the numba kernel
    test every obstacle (the same numbers; for comparison).
    """
    w = _waypoints(scenario, waypoints, check)
    model = _Model.of(scenario, index)
    use_numba = backend == "numba" or (backend == "auto" and _numba_kernel() is not None)
    if use_numba:
        kernel = _numba_kernel()
        if kernel is None:
            raise RuntimeError("numba backend requested but numba is not importable")
        terms = _evaluate_numba(kernel, model, np.ascontiguousarray(w))
    else:
        terms = _evaluate_numpy(model, w)
    return _combine(terms, model.weights)


def _waypoints(scenario: Scenario, waypoints: FloatArray, check: bool) -> FloatArray:
    """``waypoints`` as an (m, n, 3) float array (one path may come as (n, 3)), checked on the map if asked."""
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim == 2:
        w = w[None]
    if w.ndim != 3 or w.shape[2] != 3:
        raise ValueError(f"waypoints must have shape (m, n, 3), got {w.shape}")
    if check and w.size:
        scenario.terrain.check_on_map(w[..., 0], w[..., 1], what="waypoint")
    return w


def evaluate_grouped(
    scenario: Scenario,
    points: FloatArray,
    starts: NDArray[np.int64],
    counts: NDArray[np.int64],
    *,
    check: bool = True,
) -> CostBreakdown:
    """Cost of paths of different lengths stored flat: path i is ``points[starts[i] : starts[i] + counts[i]]``.

    Paths with the same number of waypoints are evaluated together in one batch. ``check`` as in
    :func:`evaluate_paths` (a :class:`~uavplan.pathio.WaypointTable` is checked on reading).
    """
    m = counts.shape[0]
    out = np.empty((5, m))
    for c in np.unique(counts).tolist():
        members = np.flatnonzero(counts == c)
        if members.shape[0] == m and points.shape[0] == m * c and np.array_equal(starts, c * np.arange(m)):
            w = points.reshape(m, c, 3)  # the usual file: every path as long, in order (no gathered copy)
        else:
            w = points[starts[members][:, None] + np.arange(c)]
        res = evaluate_paths(scenario, w, check=check)
        out[:, members] = np.stack([res.total, res.length, res.threat, res.altitude, res.smoothness])
    return CostBreakdown(*out)


def _combine(terms: FloatArray, weights: FloatArray) -> CostBreakdown:
    length, threat, altitude, smooth = terms
    with np.errstate(invalid="ignore"):
        total = weights[0] * length + weights[1] * threat + weights[2] * altitude + weights[3] * smooth
    # A zero weight on an infinite term must still mark the path infeasible, never NaN.
    total = np.where(np.isfinite(threat) & np.isfinite(altitude), total, np.inf)
    return CostBreakdown(total, length, threat, altitude, smooth)


# ----------------------------------------------------------------------------------------------
# how far a path is from feasible

VIOLATION_TERMS = ("keep_out", "below", "above")


@dataclass(frozen=True)
class Violation:
    """How far each of m paths is from feasible (arrays of shape (m,), 0 exactly where the cost is finite).

    ``keep_out``: the depths (m) by which the segments enter the keep-out solids (margin included; cylinders and
    prisms), summed over segments and solids; ``below``: metres under the altitude band at the waypoints plus,
    per segment, under the ground clearance; ``above``: the same over the band and over the maximum altitude.
    """

    keep_out: FloatArray
    below: FloatArray
    above: FloatArray

    @property
    def total(self) -> FloatArray:
        """The sum of the three (the measure the feasibility rules rank infeasible paths by)."""
        return np.asarray(self.keep_out + self.below + self.above)


def path_violation(
    scenario: Scenario,
    waypoints: FloatArray,
    *,
    backend: Backend = "auto",
    check: bool = True,
    index: IndexMode = "auto",
) -> Violation:
    """The violation measure of m paths given as interior waypoints (m, n, 3), z above ground, as in
    :func:`evaluate_paths`: zero exactly for the paths it calls feasible."""
    w = _waypoints(scenario, waypoints, check)
    model = _Model.of(scenario, index)
    solids = scenario.keep_out()
    prism_solids = scenario.keep_out_prisms()
    module = kernel_module()
    if backend == "numba" and module is None:
        raise RuntimeError("numba backend requested but numba is not importable")
    if backend != "numpy" and module is not None:
        out = np.empty((3, w.shape[0]))
        rows = np.stack([solids.cx, solids.cy, solids.base, solids.top, solids.radius], axis=1).reshape(-1, 5)
        module.violation_terms(
            np.ascontiguousarray(w),
            model.start,
            model.goal,
            model.elevation,
            model.cyl,
            np.ascontiguousarray(rows),
            model.zmin,
            model.zmax,
            model.clear_lo,
            model.clear_hi,
            model.terrain.cell,
            model.terrain.cell_shift,
            *_pyramid_for(module.cost_terms, model),
            geometry.DEPTH_STEPS,
            geometry.DEPTH_FLOOR,
            *model.index.kernel_args(),
            *model.prism_edges,
            prism_rows(prism_solids, prism_solids.pad) if prism_solids.count else _NO_ROWS,
            model.prism_rows,
            *model.prism_index.kernel_args(),
            out,
        )
        return Violation(*out)
    return Violation(*_violation_numpy(model, solids, prism_solids, w))


@dataclass(frozen=True)
class WorstViolation:
    """The single worst breach of one path: which constraint, by how much (m) and where (map x, y)."""

    constraint: Literal["keep_out", "keep_out_prism", "ground_clearance", "max_altitude", "band_low", "band_high"]
    amount: float
    x: float
    y: float
    index: int  # the cylinder (keep_out), the prism (keep_out_prism) or the waypoint (band_*); -1 otherwise

    def message(self, scenario: Scenario) -> str:
        """One line for a user: e.g. "no path keeps 100 m above ground: the best found comes to 12.3 m short
        over (212, 140)"."""
        at = f"({self.x:.0f}, {self.y:.0f})"
        s, lo, hi = scenario.safety, *scenario.altitude
        if self.constraint == "ground_clearance":
            return (
                f"no path keeps {s.ground_clearance:g} m above ground: the best found comes to "
                f"{self.amount:.1f} m short over {at}"
            )
        if self.constraint == "max_altitude":
            return (
                f"no path stays below {s.max_altitude:g} m above ground: the best found goes "
                f"{self.amount:.1f} m over it at {at}"
            )
        if self.constraint == "keep_out":
            o, k = scenario.obstacles, self.index
            return (
                f"no path keeps clear of obstacles[{k}] (radius {o.radius[k]:g} + UAV size {scenario.cost.uav_size:g} "
                f"+ margin {s.obstacle_margin:g}): the best found enters it by {self.amount:.1f} m at {at}"
            )
        if self.constraint == "keep_out_prism":
            return (
                f"no path keeps clear of {scenario.prisms.names[self.index]} (footprint + UAV size "
                f"{scenario.cost.uav_size:g} + margin {s.obstacle_margin:g}): the best found enters it by "
                f"{self.amount:.1f} m at {at}"
            )
        side = "below" if self.constraint == "band_low" else "above"
        return (
            f"no path keeps its waypoints in the altitude band {lo:g}-{hi:g} m above ground: the best found has "
            f"waypoint {self.index + 1} {self.amount:.1f} m {side} it at {at}"
        )


def worst_violation(scenario: Scenario, points: FloatArray) -> WorstViolation | None:
    """The worst breach of the path ``points`` (start, waypoints, goal; (k, 3), z above ground), None when feasible."""
    rel = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = geometry.absolute(scenario.terrain, rel)
    found: list[WorstViolation] = []
    lo, hi = scenario.altitude
    inner = rel[1:-1]
    for j, (x, y, z) in enumerate(inner.tolist()):
        if z < lo:
            found.append(WorstViolation("band_low", lo - z, x, y, j))
        elif z > hi:
            found.append(WorstViolation("band_high", z - hi, x, y, j))
    solids = scenario.keep_out()
    # Only the solids whose boxes meet a segment's can be entered (ascending ids: the same first deepest pair).
    ids = _solids_met(
        cylinder_solid_boxes(solids.cx, solids.cy, solids.radius, solids.base, solids.top), pts, cost_index(scenario)
    )
    depth = geometry.segments_solid_depth(solids.subset(ids), pts[:-1], pts[1:])
    if depth.size and depth.max() > 0.0:
        seg, col = np.unravel_index(int(np.argmax(depth)), depth.shape)
        k = int(ids[col])
        t = np.linspace(0.0, 1.0, 1001)[:, None]
        along = pts[seg] + t * (pts[seg + 1] - pts[seg])
        inside = -geometry.cylinder_clearance(along, solids.subset(np.array([k])))[:, 0]
        px, py = along[int(np.argmax(inside)), :2]
        found.append(WorstViolation("keep_out", float(depth[seg, col]), float(px), float(py), k))
    prisms = scenario.keep_out_prisms()
    depth = geometry.segments_prism_depth(prisms, pts[:-1], pts[1:])
    if depth.size and depth.max() > 0.0:
        seg, p = np.unravel_index(int(np.argmax(depth)), depth.shape)
        t = np.linspace(0.0, 1.0, 1001)[:, None]
        along = pts[seg] + t * (pts[seg + 1] - pts[seg])
        inside = -geometry.prism_clearance(along, prisms.subset(np.array([p])))[:, 0]
        px, py = along[int(np.argmax(inside)), :2]
        found.append(WorstViolation("keep_out_prism", float(depth[seg, p]), float(px), float(py), int(p)))
    model = _Model.of(scenario)
    if model.clear_lo > -np.inf or model.clear_hi < np.inf:
        low, high = geometry.segment_ground_profile(scenario.terrain, pts[:-1], pts[1:])
        for name, excess, pick in (
            ("ground_clearance", model.clear_lo - low, np.argmin),
            ("max_altitude", high - model.clear_hi, np.argmax),
        ):
            worst = int(np.argmax(excess))
            if excess[worst] > 0.0:
                # where on that segment: the sample (at most half a cell apart) nearest the limit's wrong side
                a, b = pts[worst], pts[worst + 1]
                count = int(np.ceil(2.0 * np.hypot(*(b[:2] - a[:2])) / scenario.terrain.cell)) + 2
                along = a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)
                i = int(pick(geometry.above_ground(scenario.terrain, along)))
                found.append(WorstViolation(name, float(excess[worst]), float(along[i, 0]), float(along[i, 1]), -1))  # type: ignore[arg-type]
    return max(found, key=lambda v: v.amount) if found else None


def _solids_met(boxes: FloatArray, pts: FloatArray, index: GridIndex) -> NDArray[np.intp]:
    """The solids (ascending ids) whose boxes meet the box of some segment of the polyline ``pts`` (absolute)."""
    if pts.shape[0] < 2:
        return np.zeros(0, dtype=np.intp)
    lo, hi = np.minimum(pts[:-1], pts[1:]), np.maximum(pts[:-1], pts[1:])
    return np.unique(np.concatenate([boxes_near(boxes, a, b, 0.0, index) for a, b in zip(lo, hi, strict=True)]))


def _full_paths(model: _Model, w: FloatArray) -> FloatArray:
    """Start, waypoints and goal of every path, (m, n + 2, 3), in absolute altitude."""
    pts = np.empty((w.shape[0], w.shape[1] + 2, 3))
    pts[:, 0] = model.start
    pts[:, 1:-1] = w
    pts[:, -1] = model.goal
    return geometry.absolute(model.terrain, pts)


def _violation_numpy(model: _Model, solids: Cylinders, prism_solids: Prisms, w: FloatArray) -> FloatArray:
    """The reference of ``_cost_numba.violation_terms``: (3, m) keep-out depth, below, above."""
    m, n = w.shape[0], w.shape[1]
    pts = _full_paths(model, w)
    zrel = w[..., 2]
    below = np.maximum(model.zmin - zrel, 0.0).sum(axis=1)
    above = np.maximum(zrel - model.zmax, 0.0).sum(axis=1)
    depth = geometry.segments_solid_depth(solids, pts[:, :-1], pts[:, 1:])  # (m, n + 1, K)
    if model.cyl.shape[0]:
        # a segment meeting an R + D cylinder is infeasible even where rounding keeps it off the keep-out solid
        depth = np.where((depth == 0.0) & _hits_each(model.cyl, pts[:, :-1], pts[:, 1:]), geometry.DEPTH_FLOOR, depth)
    keep_out = depth.sum(axis=(1, 2))
    if prism_solids.count:
        pdepth = geometry.segments_prism_depth(prism_solids, pts[:, :-1], pts[:, 1:])  # (m, n + 1, P)
        paper_in_band, paper_d = geometry.segment_prism_approach(model.prisms, pts[:, :-1], pts[:, 1:])
        paper_hit = paper_in_band & (paper_d <= model.prisms.pad)
        pdepth = np.where((pdepth == 0.0) & paper_hit, geometry.DEPTH_FLOOR, pdepth)
        keep_out = keep_out + pdepth.sum(axis=(1, 2))
    if model.clear_lo > -np.inf or model.clear_hi < np.inf:
        low, high = geometry.segment_ground_profile(
            model.terrain, pts[:, :-1].reshape(-1, 3), pts[:, 1:].reshape(-1, 3)
        )
        below = below + np.maximum(model.clear_lo - low, 0.0).reshape(m, n + 1).sum(axis=1)
        above = above + np.maximum(high - model.clear_hi, 0.0).reshape(m, n + 1).sum(axis=1)
    return np.stack([keep_out, below, above])


def _hits_each(cyl: FloatArray, p0: FloatArray, p1: FloatArray) -> NDArray[np.bool_]:
    """(..., K) True where the segment meets the R + D cylinder k of the kernel's ``cyl`` rows (the cost's test)."""
    s = p1 - p0
    x0, y0, z0 = (p0[..., i, None] for i in range(3))
    sx, sy, sz = (s[..., i, None] for i in range(3))
    in_band, d = geometry.segment_band_approach(x0, y0, z0, sx, sy, sz, cyl[:, 0], cyl[:, 1], cyl[:, 2], cyl[:, 3])
    return np.asarray(in_band & (d <= cyl[:, 4]))


# ----------------------------------------------------------------------------------------------
# numpy backend

_CHUNK = 4096


def _evaluate_numpy(model: _Model, w: FloatArray) -> FloatArray:
    m = w.shape[0]
    out = np.empty((4, m))
    for lo in range(0, m, _CHUNK):
        out[:, lo : lo + _CHUNK] = _terms_numpy(model, w[lo : lo + _CHUNK])
    return out


def _terms_numpy(model: _Model, w: FloatArray) -> FloatArray:
    pts = _full_paths(model, w)
    x, y, zabs = pts[..., 0], pts[..., 1], pts[..., 2]

    sx, sy, sz = np.diff(x, axis=1), np.diff(y, axis=1), np.diff(zabs, axis=1)
    length = np.sqrt(sx * sx + sy * sy + sz * sz).sum(axis=1)

    threat = _threat_numpy(model.cyl, x[:, :-1], y[:, :-1], zabs[:, :-1], sx, sy, sz)
    if model.prisms.count:
        threat = threat + _prism_threat_numpy(model, pts)

    zrel = w[..., 2]
    mid = 0.5 * (model.zmin + model.zmax)
    in_band = (zrel >= model.zmin) & (zrel <= model.zmax)
    altitude = np.where(in_band, np.abs(zrel - mid), np.inf).sum(axis=1)
    _apply_safety(model, pts, threat, altitude)

    smooth = _smoothness_numpy(sx, sy, sz, model.turn_max, model.climb_max)
    return np.stack([length, threat, altitude, smooth])


def _apply_safety(model: _Model, pts: FloatArray, threat: FloatArray, altitude: FloatArray) -> None:
    """The safety constraints, in place: a path that meets a margin solid gets threat ∞, one that leaves the
    ground clearance (or max altitude) on some cell gets altitude ∞.

    Each check runs only on the paths still feasible (as the numba kernel does), so an infeasible path keeps
    the paper's terms and the two backends agree term by term.
    """
    if model.keep_out_cylinders.count:
        rows = np.flatnonzero(np.isfinite(threat) & np.isfinite(altitude))
        hit = geometry.segments_hit_cylinders(model.keep_out_cylinders, pts[rows, :-1], pts[rows, 1:])
        threat[rows[hit.any(axis=1)]] = np.inf
    if model.keep_out_prisms.count:
        rows = np.flatnonzero(np.isfinite(threat) & np.isfinite(altitude))
        hit = geometry.segments_hit_prisms(model.keep_out_prisms, pts[rows, :-1], pts[rows, 1:])
        threat[rows[hit.any(axis=1)]] = np.inf
    if model.clear_lo > -np.inf or model.clear_hi < np.inf:
        rows = np.flatnonzero(np.isfinite(threat) & np.isfinite(altitude))
        seg_from, seg_to = pts[rows, :-1].reshape(-1, 3), pts[rows, 1:].reshape(-1, 3)
        low, high = geometry.segment_ground_profile(model.terrain, seg_from, seg_to)
        shape = (rows.shape[0], pts.shape[1] - 1)
        bad = (low.reshape(shape) < model.clear_lo).any(axis=1) | (high.reshape(shape) > model.clear_hi).any(axis=1)
        altitude[rows[bad]] = np.inf


def _threat_numpy(
    cyl: FloatArray, x0: FloatArray, y0: FloatArray, z0: FloatArray, sx: FloatArray, sy: FloatArray, sz: FloatArray
) -> FloatArray:
    """Σ threat over segments and cylinders; ∞ where a segment meets a solid cylinder of radius R + D."""
    if cyl.shape[0] == 0:
        return np.zeros(x0.shape[0])
    cx, cy, base, top, r_hit, r_threat = (cyl[:, i] for i in range(6))
    x0, y0, z0 = x0[..., None], y0[..., None], z0[..., None]
    sx, sy, sz = sx[..., None], sy[..., None], sz[..., None]
    in_band, d = geometry.segment_band_approach(x0, y0, z0, sx, sy, sz, cx, cy, base, top)
    hit = in_band & (d <= r_hit)
    contrib = np.where(in_band & (d < r_threat), r_threat - d, 0.0)
    total = contrib.sum(axis=(1, 2))
    return np.where(hit.any(axis=(1, 2)), np.inf, total)


def _prism_threat_numpy(model: _Model, pts: FloatArray) -> FloatArray:
    """Σ threat over segments and prisms, (reach - d) where d < reach (d: the in-band part's distance to the
    footprint); ∞ where a segment meets a paper solid (d <= pad + D)."""
    in_band, d = geometry.segment_prism_approach(model.prisms, pts[:, :-1], pts[:, 1:])
    reach = model.prism_reach
    hit = in_band & (d <= model.prisms.pad)
    contrib = np.where(in_band & (d < reach), reach - d, 0.0)
    return np.asarray(np.where(hit.any(axis=(1, 2)), np.inf, contrib.sum(axis=(1, 2))))


def _nearest_nonzero(nonzero: NDArray[np.bool_], forward: bool) -> NDArray[np.intp]:
    """Per segment, index of the nearest segment with non-zero horizontal projection at or before
    it (``forward=False``) or at or after it (``forward=True``); itself when there is none."""
    m, s = nonzero.shape
    idx = np.broadcast_to(np.arange(s), (m, s))
    if not forward:
        found = np.maximum.accumulate(np.where(nonzero, idx, -1), axis=1)
        return np.where(found < 0, idx, found)
    found = np.minimum.accumulate(np.where(nonzero, idx, s)[:, ::-1], axis=1)[:, ::-1]
    return np.where(found >= s, idx, found)


def _smoothness_numpy(sx: FloatArray, sy: FloatArray, sz: FloatArray, turn_max: float, climb_max: float) -> FloatArray:
    if sx.shape[1] < 2:
        return np.zeros(sx.shape[0])
    nonzero = (sx != 0.0) | (sy != 0.0)
    i1 = _nearest_nonzero(nonzero, forward=False)[:, :-1]
    i2 = _nearest_nonzero(nonzero, forward=True)[:, 1:]
    take = np.take_along_axis
    ax, ay = take(sx, i1, 1), take(sy, i1, 1)
    bx, by = take(sx, i2, 1), take(sy, i2, 1)
    turn = np.arctan2(np.abs(ax * by - ay * bx), ax * bx + ay * by) * _DEG
    # Each segment keeps its own climb; only its horizontal length is borrowed when it has none
    # (MyCost.m). |c2 - c1| for c = atan2(z, h), h >= 0, is the angle between (h1, z1) and (h2, z2).
    horiz = np.sqrt(sx * sx + sy * sy)
    h1, z1 = take(horiz, i1, 1), sz[:, :-1]
    h2, z2 = take(horiz, i2, 1), sz[:, 1:]
    dclimb = np.arctan2(np.abs(h1 * z2 - z1 * h2), h1 * h2 + z1 * z2) * _DEG
    # A zero vector has climb 0 by atan2's convention, so the change is the other segment's climb.
    degenerate = ((h1 == 0.0) & (z1 == 0.0)) | ((h2 == 0.0) & (z2 == 0.0))
    if degenerate.any():
        direct = np.abs(np.arctan2(z2, h2) - np.arctan2(z1, h1)) * _DEG
        dclimb = np.where(degenerate, direct, dclimb)
    return np.where(turn > turn_max, turn, 0.0).sum(axis=1) + np.where(dclimb > climb_max, dclimb, 0.0).sum(axis=1)


# ----------------------------------------------------------------------------------------------
# numba backend: the same arithmetic, one compiled loop over paths (no temporaries).


def kernel_module() -> Any:
    """The numba cost module (``_cost_numba``), or None when numba is not importable."""
    return numba_module("_cost_numba")


def _numba_kernel() -> Any:
    module = kernel_module()
    return None if module is None else module.cost_terms


def _evaluate_numba(kernel: Any, model: _Model, w: FloatArray) -> FloatArray:
    out = np.empty((4, w.shape[0]))
    kernel(
        w,
        model.start,
        model.goal,
        model.elevation,
        model.cyl,
        model.zmin,
        model.zmax,
        model.turn_max,
        model.climb_max,
        model.keep_out,
        model.clear_lo,
        model.clear_hi,
        model.terrain.cell,
        model.terrain.cell_shift,
        *_pyramid_for(kernel, model),
        *model.index.kernel_args(),
        *model.prism_edges,
        model.prism_rows,
        model.keep_out_prism_rows,
        *model.prism_index.kernel_args(),
        out,
    )
    return out


def _pyramid_for(kernel: Any, model: _Model) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """The kernel's terrain pyramid (only needed, and only built, when the ground is checked along segments)."""
    if model.clear_lo > -np.inf or model.clear_hi < np.inf:
        return terrain_pyramid(model.terrain)
    return no_pyramid()
