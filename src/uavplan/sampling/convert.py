"""A planner's polyline as exactly n interior waypoints (z above ground), keeping it valid where it can.

A polyline with more than n interior vertices is shortened by the shortest chain of valid chords
between its vertices that has at most n + 1 segments (dynamic programming over the vertices);
one with fewer gets extra points spread along its segments (the longest first), and a point on
a valid segment splits it into two valid ones. When no chain of n + 1 valid chords exists, the
polyline is resampled evenly by arc length and the result says the conversion is not valid (its
cost then says whether the flight cost accepts it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .validity import ValidityModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Waypoints:
    """n interior waypoints (z above ground) and whether every segment of start-waypoints-goal is valid."""

    waypoints: FloatArray  # (n, 3)
    valid: bool
    method: str  # "chords", "as-is", "padded" or "resampled"


def shortest_chord_chain(model: ValidityModel, poly: FloatArray, max_segments: int) -> list[int] | None:
    """Indices (0 and last included) of the shortest chain of valid chords with at most ``max_segments`` segments."""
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


def to_waypoints(model: ValidityModel, polyline_abs: FloatArray, n: int) -> Waypoints:
    """Exactly ``n`` interior waypoints (z above ground) from a start-to-goal polyline in absolute altitude."""
    poly = np.asarray(polyline_abs, dtype=np.float64)
    if poly.shape[0] - 2 > n:
        chain = shortest_chord_chain(model, poly, n + 1)
        if chain is None:
            inner = resample_polyline(poly, n)
            full = np.vstack([poly[:1], inner, poly[-1:]])
            return Waypoints(_relative(model, inner), bool(model.motions_valid(full[:-1], full[1:]).all()), "resampled")
        poly, method = poly[chain], "chords"
    else:
        method = "as-is"
    if poly.shape[0] - 2 < n:
        poly, method = pad_polyline(poly, n + 1), "padded" if method == "as-is" else method
    valid = bool(model.motions_valid(poly[:-1], poly[1:]).all())
    return Waypoints(_relative(model, poly[1:-1]), valid, method)


def _relative(model: ValidityModel, pts: FloatArray) -> FloatArray:
    out = np.array(pts, dtype=np.float64, copy=True)
    out[:, 2] -= model.ground(out[:, 0], out[:, 1])
    return out
