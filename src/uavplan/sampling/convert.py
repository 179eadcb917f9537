"""A planner's polyline as exactly n interior waypoints (z above ground), keeping it feasible where it can.

In order, the first that works:

1. ``chords``: the shortest chain of valid chords between the polyline's vertices with at most n + 1
   segments (dynamic programming), then extra points spread on its longest segments (a point on a
   valid segment splits it into two valid ones); a polyline with at most n interior vertices is only
   padded (``as-is`` / ``padded``). Every segment is then valid in the planner's sense (in the band
   along its whole length).
2. ``cost-chords``: the shortest chain of exactly n + 1 chords between vertices that the flight cost
   accepts (the model with ``band_along_segments=False``: clear of every solid, margins included, and
   the scenario's ground clearance along each chord when it sets one; the band itself at the waypoints
   only, as the cost does). A planner that must stay in the band along every segment over rough terrain
   needs many short segments, more than n + 1; the cost without a ground clearance does not ask that.
3. The same two on the polyline subdivided (each segment halved, up to a few times), for more
   vertices to choose from.
4. ``resampled``: n points evenly spaced by arc length; ``valid`` then says whether the cost accepts
   them (its feasibility, as for ``cost-chords``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import geometry
from .validity import ValidityModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Waypoints:
    """n interior waypoints (z above ground) and whether start-waypoints-goal is valid (see the module docstring)."""

    waypoints: FloatArray  # (n, 3)
    valid: bool  # every segment valid: in the planner's sense, or for cost-chords / resampled the cost's (feasible)
    method: str  # "as-is", "padded", "chords", "cost-chords" or "resampled"


def shortest_chord_chain(
    model: ValidityModel, poly: FloatArray, max_segments: int, *, exact: bool = False
) -> list[int] | None:
    """Indices (0 and last included) of the shortest chain of valid chords with at most (``exact``: exactly)
    ``max_segments`` segments, or None."""
    k = poly.shape[0]
    i, j = np.triu_indices(k, 1)
    ok = np.zeros((k, k), dtype=bool)
    ok[i, j] = model.motions_valid(poly[i], poly[j])
    length = np.full((k, k), np.inf)
    length[ok] = np.linalg.norm(poly[j] - poly[i], axis=1)[ok[i, j]]
    best = np.full(k, np.inf)
    best[0] = 0.0
    parents: list[NDArray[np.intp]] = []
    answer: tuple[float, int] | None = None
    for step in range(1, max_segments + 1):
        cand = best[:, None] + length  # cand[a, b]: reach b from a in one more segment
        parent = np.argmin(cand, axis=0)
        best = cand[parent, np.arange(k)]
        parents.append(parent)
        if exact and step < max_segments:
            continue
        if np.isfinite(best[-1]) and (answer is None or best[-1] < answer[0]):
            answer = (float(best[-1]), step)
    if answer is None:
        return None
    chain = [k - 1]
    for step in range(answer[1], 0, -1):
        chain.append(int(parents[step - 1][chain[-1]]))
    return chain[::-1]


def pad_polyline(poly: FloatArray, segments: int) -> FloatArray:
    """The polyline with extra points on its segments so that it has exactly ``segments`` segments."""
    seg_len = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    parts = np.ones(seg_len.shape[0], dtype=np.intp)
    for _ in range(segments - seg_len.shape[0]):
        parts[int(np.argmax(seg_len / parts))] += 1  # split the segment whose pieces are longest
    out = [poly[:1]]
    for s, c in enumerate(parts.tolist()):
        frac = np.arange(1, c + 1, dtype=np.float64)[:, None] / c
        out.append(poly[s] + frac * (poly[s + 1] - poly[s]))
    return np.vstack(out)


def resample_polyline(poly: FloatArray, count: int) -> FloatArray:
    """``count`` interior points evenly spaced by arc length along the polyline."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], count + 2)[1:-1]
    return np.column_stack([np.interp(s, cum, poly[:, d]) for d in range(3)])


def to_waypoints(model: ValidityModel, polyline_abs: FloatArray, n: int, *, refinements: int = 3) -> Waypoints:
    """Exactly ``n`` interior waypoints (z above ground) from a start-to-goal polyline in absolute altitude."""
    poly = np.asarray(polyline_abs, dtype=np.float64)
    if poly.shape[0] - 2 <= n:
        method = "as-is" if poly.shape[0] - 2 == n else "padded"
        padded = pad_polyline(poly, n + 1)
        return Waypoints(_relative(model, padded[1:-1]), _all_valid(model, padded), method)
    cost_model = dataclasses.replace(model, band_along_segments=False)
    candidates = poly
    for _ in range(refinements + 1):
        chain = shortest_chord_chain(model, candidates, n + 1)
        if chain is not None:
            padded = pad_polyline(candidates[chain], n + 1)
            return Waypoints(_relative(model, padded[1:-1]), _all_valid(model, padded), "chords")
        chain = shortest_chord_chain(cost_model, candidates, n + 1, exact=True)
        if chain is not None:
            chosen = candidates[chain]
            return Waypoints(_relative(model, chosen[1:-1]), _all_valid(cost_model, chosen), "cost-chords")
        candidates = pad_polyline(candidates, 2 * (candidates.shape[0] - 1))
    inner = resample_polyline(poly, n)
    full = np.vstack([poly[:1], inner, poly[-1:]])
    return Waypoints(_relative(model, inner), _all_valid(cost_model, full), "resampled")


def _all_valid(model: ValidityModel, poly: FloatArray) -> bool:
    return bool(model.motions_valid(poly[:-1], poly[1:]).all())


def _relative(model: ValidityModel, pts: FloatArray) -> FloatArray:
    out = np.array(pts, dtype=np.float64, copy=True)
    out[:, 2] = geometry.above_ground(model.terrain, pts)
    return out
