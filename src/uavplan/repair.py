"""Waypoint repair (paper Algorithm 1): move waypoints that lie inside an obstacle along x, y or z.

Two styles:

- ``exact`` (default): a waypoint is infeasible when it lies in the closed disc of radius R + D of
  a cylinder whose height band holds its absolute altitude. Along x (y) it moves to a uniformly
  random point of the feasible part of its line, computed exactly as the map range minus every
  cylinder's chord. Along z it is lifted to a random height above the highest covering cylinder
  top and at most ground + zmax; when no such height exists it falls back to x or y. Prisms count the
  same way: inside the footprint grown by D + margin within the band widened by the margin; a line
  loses the exact parts within that reach of the footprint (:func:`prism_line_blocks`), and z lifts
  above the highest covering ceiling + margin.
- ``reference``: the authors' MATLAB operators, quirks included (strict ``< R`` test with no UAV
  size and no height check, a 200-point candidate grid, chords that accumulate over a path's
  waypoints, and a z lift that can end below the top of a tall obstacle). They know cylinders only:
  prisms are ignored (a waypoint inside a prism stays there).

All operators are vectorised over the population; the exact style also runs as numba kernels
(``_path_numba``, cylinders and prisms, on the spatial indexes) that take the same random numbers and
give the same waypoints bit for bit, with the numpy code kept as the reference.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import geometry
from .cost import prism_rows
from .encoding import path_kernels
from .geometry import Prisms
from .scenario import Scenario
from .spatial_index import (
    keep_out_index,
    keep_out_lines,
    keep_out_prism_index,
    keep_out_prism_lines,
)
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

REPAIR_OPERATORS: tuple[str, ...] = ("x", "y", "z")
_REFERENCE_GRID = 200


RepairStyle = Literal["exact", "reference"]


@dataclass(frozen=True)
class RepairParams:
    """How the operators behave (see the module docstring)."""

    style: RepairStyle = "exact"
    #: reference style only: keep chords of earlier waypoints of the same path (the MATLAB bug).
    accumulate_chords: bool = True


def infeasible_waypoints(scenario: Scenario, waypoints: FloatArray) -> BoolArray:
    """(m, n) mask of waypoints inside a keep-out solid (radius R + D + margin, its band widened by the margin;
    a prism's footprint grown by D + margin, its band by the margin)."""
    w = np.asarray(waypoints, dtype=np.float64)
    k = scenario.keep_out()
    pr = scenario.keep_out_prisms()
    if k.count == 0 and pr.count == 0:
        return np.zeros(w.shape[:2], dtype=bool)
    zabs = geometry.absolute(scenario.terrain, w)[..., 2]
    inside = geometry.inside_cylinders(k, w[..., 0], w[..., 1], zabs).any(axis=-1)
    if pr.count:
        inside = inside | geometry.inside_prisms(pr, w[..., 0], w[..., 1], zabs).any(axis=-1)
    return np.asarray(inside)


def repair_waypoints(
    scenario: Scenario,
    waypoints: FloatArray,
    operator: str,
    rng: np.random.Generator,
    params: RepairParams | None = None,
    *,
    backend: Literal["auto", "numpy"] = "auto",
) -> FloatArray:
    """Return a copy of ``waypoints`` (m, n, 3; z above ground) with infeasible ones moved by ``operator``.

    The exact style runs as numba kernels when numba is importable (``backend="numpy"`` forces
    the numpy reference); both draw the same random numbers in the same order.
    """
    params = params or RepairParams()
    if operator not in REPAIR_OPERATORS:
        raise ValueError(f"unknown repair operator {operator!r}; expected one of {REPAIR_OPERATORS}")
    w = np.array(waypoints, dtype=np.float64, copy=True)
    if (scenario.obstacles.count == 0 and scenario.prisms.count == 0) or w.size == 0:
        return w
    if params.style == "reference":  # the authors' operators know cylinders only: prisms are ignored
        if operator == "z":
            return _reference_z(scenario, w, rng)
        return _reference_xy(scenario, w, 0 if operator == "x" else 1, rng, params.accumulate_chords)
    kernels = path_kernels() if backend == "auto" else None
    if kernels is not None:
        _exact_numba(kernels, scenario, w, operator, rng)
        return w
    bad = infeasible_waypoints(scenario, w)
    if not bad.any():
        return w
    if operator == "z":
        _exact_z(scenario, w, bad, rng)
    else:
        _exact_line(scenario, w, bad, 0 if operator == "x" else 1, rng)
    return w


# ----------------------------------------------------------------------------------------------
# exact style


def _free_intervals(
    centre_along: FloatArray, offset_across: FloatArray, radius: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, FloatArray]:
    """Gaps of [lo, hi] left free by the chords of K discs on M lines.

    ``offset_across`` (M, K) is each line's distance from each disc centre, ``centre_along`` (K,)
    the centres' coordinate along the line. Returns gap starts and ends, both (M, K + 1).
    """
    c_lo, c_hi = _disc_chords(centre_along, offset_across, radius, lo, hi)
    return _gaps(c_lo, c_hi, lo, hi)


def _disc_chords(
    centre_along: FloatArray, offset_across: FloatArray, radius: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, FloatArray]:
    """(M, K) chords of K discs on M lines, clipped to [lo, hi]; a disc that misses its line gives [lo, lo]."""
    half_sq = radius**2 - offset_across**2
    cut = half_sq > 0.0
    half = np.sqrt(np.where(cut, half_sq, 0.0))
    # A disc that misses the line becomes an empty chord at the map's low end, which excludes nothing.
    c_lo = np.where(cut, np.clip(centre_along - half, lo, hi), lo)
    c_hi = np.where(cut, np.clip(centre_along + half, lo, hi), lo)
    return c_lo, c_hi


def _gaps(c_lo: FloatArray, c_hi: FloatArray, lo: float, hi: float) -> tuple[FloatArray, FloatArray]:
    """Gaps of [lo, hi] left free by the closed intervals [c_lo, c_hi] (M, J) on M lines: starts and ends, both
    (M, J + 1); an interval [lo, lo] excludes nothing."""
    order = np.argsort(c_lo, axis=1, kind="stable")
    c_lo = np.take_along_axis(c_lo, order, axis=1)
    c_hi = np.maximum.accumulate(np.take_along_axis(c_hi, order, axis=1), axis=1)
    m = c_lo.shape[0]
    starts = np.concatenate([np.full((m, 1), lo), c_hi], axis=1)
    ends = np.concatenate([c_lo, np.full((m, 1), hi)], axis=1)
    return starts, np.maximum(ends, starts)


def _sample_gaps(starts: FloatArray, ends: FloatArray, rng: np.random.Generator) -> tuple[FloatArray, BoolArray]:
    """A uniform point of the union of gaps per row, and whether the row had any free length."""
    lengths = ends - starts
    cum = np.cumsum(lengths, axis=1)
    total = cum[:, -1]
    u = rng.random(starts.shape[0]) * total
    k = np.minimum((cum <= u[:, None]).sum(axis=1), starts.shape[1] - 1)
    before = np.take_along_axis(cum, k[:, None], axis=1)[:, 0] - np.take_along_axis(lengths, k[:, None], axis=1)[:, 0]
    pos = np.take_along_axis(starts, k[:, None], axis=1)[:, 0] + (u - before)
    return pos, total > 0.0


def _exact_line(scenario: Scenario, w: FloatArray, bad: BoolArray, axis: int, rng: np.random.Generator) -> None:
    """Move the flagged waypoints along ``axis`` (0: x, 1: y) into the free part of their line, in place.

    The line is shrunk by every keep-out disc (radius R + D + margin), so a moved waypoint keeps the margin.
    """
    o = scenario.keep_out()
    pts = w[bad]
    across = 1 - axis
    centres_along = (o.cx, o.cy)[axis]
    centres_across = (o.cx, o.cy)[across]
    lo, hi = _line_range(scenario, axis)
    if scenario.prisms.count == 0:
        starts, ends = _free_intervals(centres_along, pts[:, across, None] - centres_across, o.radius, lo, hi)
    else:
        c_lo, c_hi = _disc_chords(centres_along, pts[:, across, None] - centres_across, o.radius, lo, hi)
        p_lo, p_hi = prism_line_blocks(scenario.keep_out_prisms(), pts[:, across], axis)
        p_lo, p_hi = np.clip(p_lo, lo, hi), np.clip(p_hi, lo, hi)
        starts, ends = _gaps(np.concatenate([c_lo, p_lo], axis=1), np.concatenate([c_hi, p_hi], axis=1), lo, hi)
    pos, ok = _sample_gaps(starts, ends, rng)
    pts[ok, axis] = np.clip(pos[ok], lo, hi)
    w[bad] = pts


def prism_line_blocks(pr: Prisms, across: FloatArray, axis: int) -> tuple[FloatArray, FloatArray]:
    """The parts of M lines blocked by the prisms' footprints grown by their pad, as closed intervals of the
    coordinate along the line: starts and ends (M, J), unused ones empty at -inf.

    A line runs along x (axis 0) at y = ``across`` or along y (axis 1) at x = ``across``. The blocked set, where
    the distance to the footprint is at most the pad, is exactly the union of the inside intervals (between
    consecutive edge crossings, even-odd) and, per edge, the line's interval within the pad of that edge (the
    edge grown by a disc is convex, so that is one interval). Only prisms whose grown bbox spans a line are
    measured (sparse pairs of line and prism, then their own edges).
    """
    q_all = np.asarray(across, dtype=np.float64).ravel()
    m = q_all.shape[0]
    b = pr.bounds()
    span_lo = b[:, 1 - axis] - pr.pad
    span_hi = b[:, 3 - axis] + pr.pad
    found: list[tuple[IntArray, IntArray]] = []
    step = max(1, (1 << 20) // max(pr.count, 1))
    for lo in range(0, m, step):
        q = q_all[lo : lo + step, None]
        li, pp = np.nonzero((q >= span_lo) & (q <= span_hi))
        found.append((li + lo, pp))
    line = np.concatenate([f[0] for f in found]) if found else np.empty(0, dtype=np.intp)
    prism = np.concatenate([f[1] for f in found]) if found else np.empty(0, dtype=np.intp)
    if line.size == 0:
        return np.full((m, 0), -np.inf), np.full((m, 0), -np.inf)
    pair, edge, first = geometry.own_edges(pr, prism)  # sorted: each (line, prism) pair's edges together
    n_edges = np.diff(pr.edges()[1])[prism]
    rank = np.arange(pair.shape[0]) - first[pair]  # the edge's place in its pair
    # edge ends in (along, across) coordinates of the lines
    a0, c0, a1, c1 = (pr.edges()[0][edge, i] for i in ((0, 1, 2, 3) if axis == 0 else (1, 0, 3, 2)))
    q = q_all[line][pair]
    # inside intervals: the line's crossings with the edges (the even-odd rule's half-open test), sorted within
    # each pair; consecutive crossings (first and second, third and fourth, ...) bound the inside
    crosses = (c0 > q) != (c1 > q)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = np.where(crosses, a0 + (q - c0) * (a1 - a0) / (c1 - c0), np.inf)
    at = at[np.lexsort((at, pair))]  # pair is the primary key and already sorted: groups stay in place
    following = np.concatenate([at[1:], [np.inf]])
    opens = (rank % 2 == 0) & np.isfinite(at) & (rank + 1 < n_edges[pair])
    # each edge grown by the pad: the union of the discs at its ends and the band along it
    e_lo, e_hi = _capsule_on_lines(a0, c0, a1, c1, pr.pad[prism][pair], q)
    used = np.isfinite(e_lo)
    lo_all = np.concatenate([at[opens], e_lo[used]])
    hi_all = np.concatenate([following[opens], e_hi[used]])
    owner = np.concatenate([line[pair][opens], line[pair][used]])
    # one row per line, as many columns as its most blocked line needs
    order = np.argsort(owner, kind="stable")
    owner, lo_all, hi_all = owner[order], lo_all[order], hi_all[order]
    per_line = np.bincount(owner, minlength=m)
    column = np.arange(owner.shape[0]) - (np.cumsum(per_line) - per_line)[owner]
    out_lo = np.full((m, int(per_line.max(initial=0))), -np.inf)
    out_hi = np.full(out_lo.shape, -np.inf)
    out_lo[owner, column] = lo_all
    out_hi[owner, column] = hi_all
    return out_lo, out_hi


def _capsule_on_lines(
    a0: FloatArray, c0: FloatArray, a1: FloatArray, c1: FloatArray, pad: FloatArray, q: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Interval of the line across = q within ``pad`` of the edge (a0, c0)-(a1, c1), all broadcast; empty ones
    at -inf."""
    lo = np.full(np.broadcast_shapes(q.shape, a0.shape), np.inf)
    hi = np.full(lo.shape, -np.inf)
    for ea, ec in ((a0, c0), (a1, c1)):  # the discs at the ends
        half_sq = pad**2 - (q - ec) ** 2
        half = np.sqrt(np.maximum(half_sq, 0.0))
        lo = np.where(half_sq >= 0.0, np.minimum(lo, ea - half), lo)
        hi = np.where(half_sq >= 0.0, np.maximum(hi, ea + half), hi)
    # the band: 0 <= (P - E0)·u <= length and |(P - E0) × u| <= pad, P = (s, q); both linear in s
    da, dc = a1 - a0, c1 - c0
    length = np.hypot(da, dc)
    with np.errstate(divide="ignore", invalid="ignore"):
        ua, uc = da / length, dc / length
        # projection: (s - a0) ua + (q - c0) uc in [0, length]
        p_lo = np.where(ua > 0, (0.0 - (q - c0) * uc) / ua + a0, (length - (q - c0) * uc) / ua + a0)
        p_hi = np.where(ua > 0, (length - (q - c0) * uc) / ua + a0, (0.0 - (q - c0) * uc) / ua + a0)
        # side: |(s - a0) uc - (q - c0) ua| <= pad
        s_lo = np.where(uc > 0, (-pad + (q - c0) * ua) / uc + a0, (pad + (q - c0) * ua) / uc + a0)
        s_hi = np.where(uc > 0, (pad + (q - c0) * ua) / uc + a0, (-pad + (q - c0) * ua) / uc + a0)
    proj_all = (ua == 0) & (((q - c0) * uc >= 0.0) & ((q - c0) * uc <= length))  # an edge across the lines
    side_all = (uc == 0) & (np.abs(q - c0) * np.abs(ua) <= pad)  # an edge along the lines
    b_lo = np.maximum(np.where(ua == 0, np.where(proj_all, -np.inf, np.inf), p_lo),
                      np.where(uc == 0, np.where(side_all, -np.inf, np.inf), s_lo))  # fmt: skip
    b_hi = np.minimum(np.where(ua == 0, np.where(proj_all, np.inf, -np.inf), p_hi),
                      np.where(uc == 0, np.where(side_all, np.inf, -np.inf), s_hi))  # fmt: skip
    band = (length > 0) & (b_lo <= b_hi)
    lo = np.where(band, np.minimum(lo, b_lo), lo)
    hi = np.where(band, np.maximum(hi, b_hi), hi)
    empty = lo > hi
    return np.where(empty, -np.inf, lo), np.where(empty, -np.inf, hi)


def _line_range(scenario: Scenario, axis: int) -> tuple[float, float]:
    """The map's extent along x (axis 0) or y (axis 1)."""
    return scenario.terrain.x_range if axis == 0 else scenario.terrain.y_range


def _exact_z(scenario: Scenario, w: FloatArray, bad: BoolArray, rng: np.random.Generator) -> None:
    """Lift flagged waypoints above the covering obstacles, or fall back to x/y where that is impossible."""
    o = scenario.keep_out()
    zmax = scenario.altitude[1]
    pts = w[bad]
    ground = scenario.terrain.height_at(pts[:, 0], pts[:, 1], check=False)
    zabs = pts[:, 2] + ground
    covers = np.hypot(pts[:, 0, None] - o.cx, pts[:, 1, None] - o.cy) <= o.radius
    # Everything at or above the waypoint that covers it has to be cleared.
    relevant = covers & (o.top >= zabs[:, None])
    ceiling = np.where(relevant, o.top, -np.inf).max(axis=1, initial=-np.inf)
    if scenario.prisms.count:
        pr = scenario.keep_out_prisms()
        point, prism = geometry.prisms_covering(pr, pts[:, 0], pts[:, 1])
        relevant_p = pr.top[prism] >= zabs[point]
        np.maximum.at(ceiling, point[relevant_p], pr.top[prism][relevant_p])
    room = ground + zmax - ceiling
    can_lift = room > 0.0
    # (ceiling, ground + zmax]: strictly above the top.
    new_abs = ground + zmax - rng.random(pts.shape[0]) * room
    pts[can_lift, 2] = (new_abs - ground)[can_lift]
    w[bad] = pts
    if not can_lift.all():
        rest = np.zeros_like(bad)
        rest[bad] = ~can_lift
        use_x = rng.random(int(rest.sum())) < 0.5
        for axis, pick in ((0, use_x), (1, ~use_x)):
            sub = np.zeros_like(bad)
            sub[rest] = pick
            if sub.any():
                _exact_line(scenario, w, sub, axis, rng)


def _exact_numba(kernels: Any, scenario: Scenario, w: FloatArray, operator: str, rng: np.random.Generator) -> None:
    """The exact style through the numba kernels, in place; the draws match ``_exact_line``/``_exact_z``."""
    o = scenario.keep_out()
    radius = o.radius
    elev = scenario.terrain.elevation
    cell, shift = scenario.terrain.cell, scenario.terrain.cell_shift
    mask = np.empty(w.shape[:2], dtype=np.bool_)
    gheader, gstart, gitems, gzband = keep_out_index(scenario).kernel_args()
    *solids, terms = _prism_solids(scenario)  # rows, offsets, edges of the keep-out prisms; the edges' terms
    pgrid = keep_out_prism_index(scenario).kernel_args()
    cyl = (o.cx, o.cy, radius, o.base, o.top, cell, shift, gheader, gstart, gitems, gzband)
    if kernels.infeasible(w, elev, _ground_range(scenario), *cyl, *solids, *pgrid, mask) == 0:
        return
    # Row-major: the order of w[bad] in the reference. Contiguous copies, because np.nonzero's are strided
    # views and the subsets below are not: one compiled signature of repair_line and lift instead of two.
    rows, cols = (np.ascontiguousarray(a) for a in np.nonzero(mask))

    def line(axis: int, r: IntArray, c: IntArray) -> None:
        along, across = (o.cx, o.cy) if axis == 0 else (o.cy, o.cx)
        lo, hi = _line_range(scenario, axis)
        u = rng.random(r.shape[0])
        discs, blocks = keep_out_lines(scenario, axis), keep_out_prism_lines(scenario, axis)
        kernels.repair_line(w, r, c, axis, u, along, across, radius, lo, hi, *discs, *solids, terms, *blocks)

    if operator != "z":
        line(0 if operator == "x" else 1, rows, cols)
        return
    can_lift = np.empty(rows.shape[0], dtype=np.bool_)
    zmax = float(scenario.altitude[1])
    u = rng.random(rows.shape[0])
    grid = (gheader, gstart, gitems, *solids, *pgrid[:3])
    kernels.lift(w, rows, cols, u, elev, o.cx, o.cy, radius, o.top, zmax, cell, shift, *grid, can_lift)
    if not can_lift.all():
        rest_r, rest_c = rows[~can_lift], cols[~can_lift]
        use_x = np.asarray(rng.random(rest_r.shape[0]) < 0.5)
        for axis, pick in ((0, use_x), (1, ~use_x)):
            if pick.any():
                line(axis, rest_r[pick], rest_c[pick])


def _prism_solids(scenario: Scenario) -> tuple[FloatArray, IntArray, FloatArray, FloatArray]:
    """The keep-out prisms in ``_prism_numba``'s layout (rows (P, 8), edge offsets (P + 1,), edges (E, 4)) and the
    edges' terms for the line moves (``_prism_numba.edge_terms``), built once per scenario; empty arrays of the same
    types without prisms (one compiled signature)."""
    cached = _SOLIDS.get(scenario)
    if cached is None:
        pr = scenario.keep_out_prisms()
        if pr.count == 0:
            cached = _NO_SOLIDS
        else:
            from ._prism_numba import edge_terms

            table, offsets = pr.edges()
            # own writable copies: a read-only array would be another type to numba (one more signature)
            edges = np.array(table.reshape(-1, 4), dtype=np.float64, order="C")
            rows = np.array(prism_rows(pr, pr.pad), dtype=np.float64, order="C")
            cached = (rows, np.array(offsets, dtype=np.int64, order="C"), edges, edge_terms(edges))
        _SOLIDS[scenario] = cached
    return cached


def _ground_range(scenario: Scenario) -> FloatArray:
    """The map's lowest and highest elevation (2,), once per terrain: every ground look-up lies within them."""
    cached = _GROUND_RANGE.get(scenario.terrain)
    if cached is None:
        elev = scenario.terrain.elevation
        cached = np.array([np.min(elev), np.max(elev)], dtype=np.float64)
        _GROUND_RANGE[scenario.terrain] = cached
    return cached


_NO_SOLIDS = (np.zeros((0, 8)), np.zeros(1, dtype=np.int64), np.zeros((0, 4)), np.zeros((0, 6)))
_SOLIDS: weakref.WeakKeyDictionary[Scenario, tuple[FloatArray, IntArray, FloatArray, FloatArray]] = (
    weakref.WeakKeyDictionary()
)
_GROUND_RANGE: weakref.WeakKeyDictionary[Terrain, FloatArray] = weakref.WeakKeyDictionary()


# ----------------------------------------------------------------------------------------------
# reference style (the authors' repair_x / repair_y / repair_z)


def _reference_xy(
    scenario: Scenario, w: FloatArray, axis: int, rng: np.random.Generator, accumulate: bool
) -> FloatArray:
    o = scenario.obstacles
    across = 1 - axis
    c_along = (o.cx, o.cy)[axis]
    c_across = (o.cx, o.cy)[across]
    grid = np.linspace(*_line_range(scenario, axis), _REFERENCE_GRID)
    m, n = w.shape[:2]
    excluded = np.zeros((m, _REFERENCE_GRID), dtype=bool)
    # Sequential over waypoints because excluded chords carry over from one waypoint to the next.
    for j in range(n):
        px, py = w[:, j, 0], w[:, j, 1]
        trigger = (np.hypot(px[:, None] - o.cx, py[:, None] - o.cy) < o.radius).any(axis=1)
        if not accumulate:
            excluded[:] = False
        if not trigger.any():
            continue
        off = w[trigger, j, across][:, None] - c_across
        in_band = o.radius**2 >= off**2
        half = np.sqrt(np.where(in_band, o.radius**2 - off**2, 0.0))
        lo, hi_ = c_along - half, c_along + half
        blocked = (
            in_band[:, None, :] & (grid[None, :, None] >= lo[:, None, :]) & (grid[None, :, None] <= hi_[:, None, :])
        ).any(axis=2)
        excluded[trigger] |= blocked
        allowed = ~excluded[trigger]
        keys = np.where(allowed, rng.random(allowed.shape), -1.0)
        choice = keys.argmax(axis=1)
        ok = allowed.any(axis=1)
        rows = np.flatnonzero(trigger)[ok]
        w[rows, j, axis] = grid[choice[ok]]
    return w


def _reference_z(scenario: Scenario, w: FloatArray, rng: np.random.Generator) -> FloatArray:
    o = scenario.obstacles
    zmax = scenario.altitude[1]
    ground = scenario.terrain.height_at(w[..., 0], w[..., 1], check=False)
    zabs = w[..., 2] + ground
    near = np.hypot(w[..., 0, None] - o.cx, w[..., 1, None] - o.cy) <= o.radius + scenario.cost.uav_size
    for k in range(o.count):
        hit = near[..., k] & (zabs <= o.top[k])
        if hit.any():
            # May land below the top when ground + zmax < top (the reference code's failure case).
            zabs = np.where(hit, o.top[k] + rng.random(zabs.shape) * (ground + zmax - o.top[k]), zabs)
    w[..., 2] = zabs - ground
    return w
