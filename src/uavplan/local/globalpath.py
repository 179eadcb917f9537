"""The global reference path: resampled at a fixed arc-length step, with local nearest-point queries.

:func:`global_path_for` is the one place that obtains the path: from a result.json (``flight_path``,
else ``path_abs``), or from :func:`uavplan.planner.plan_path` (ACOSRA_R, N = 500, T = 200), whose verified
flight path is followed.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..files import require_input_file
from ..geometry import absolute
from ..resultfile import checked_points
from ..scenario import Scenario
from .errors import PlanFileError

FloatArray = NDArray[np.float64]


def _simplify(pts: FloatArray, tolerance: float) -> NDArray[np.intp]:
    """Indices of the Ramer-Douglas-Peucker simplification of a polyline (first and last always kept)."""
    keep = np.zeros(pts.shape[0], dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, pts.shape[0] - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, ab = pts[i], pts[j] - pts[i]
        den = float(ab @ ab)
        rel = pts[i + 1 : j] - a
        t = np.clip(rel @ ab / den, 0.0, 1.0) if den > 0 else np.zeros(j - i - 1)
        d = np.linalg.norm(rel - t[:, None] * ab, axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep[i + 1 + k] = True
            stack.extend([(i, i + 1 + k), (i + 1 + k, j)])
    return np.flatnonzero(keep)


def _arc(pts: FloatArray) -> FloatArray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _resample(pts: FloatArray, cum: FloatArray, s: FloatArray) -> FloatArray:
    return np.stack([np.interp(s, cum, pts[:, i]) for i in range(3)], axis=1)


def _find_loops(pts: FloatArray, spacing: float, gap: float, min_arc: float) -> list[tuple[float, float]]:
    """Arc-length intervals (s_i, s_j) where the path comes back within ``gap`` of itself after ``min_arc``."""
    cum = _arc(pts)
    n = max(2, math.ceil(cum[-1] / spacing) + 1)
    s = np.linspace(0.0, cum[-1], n)
    q = _resample(pts, cum, s)
    window = math.ceil(8.0 * min_arc / (s[1] - s[0])) + 1
    loops: list[tuple[float, float]] = []
    i = 0
    while i < n - 1:
        far = q[i + 1 : i + 1 + window]
        d = np.linalg.norm(far - q[i], axis=1)
        arc = s[i + 1 : i + 1 + window] - s[i]
        hit = np.flatnonzero((d < gap) & (arc > min_arc))
        if hit.size:
            j = i + 1 + int(hit[-1])
            loops.append((float(s[i]), float(s[j])))
            i = j
        else:
            i += 1
    return loops


class GlobalPath:
    """A 3-D polyline (absolute altitudes) resampled every ``spacing`` metres of arc length.

    Back-and-forth spikes and small loops (the path returning within ``loop_gap`` metres of itself after more
    than ``loop_min_arc`` metres, e.g. from smoothing repeated waypoints) are cut out; they are listed in
    :attr:`loops_cut` as arc-length intervals of the given path.
    """

    def __init__(
        self,
        points: FloatArray,
        spacing: float = 2.0,
        tolerance: float = 0.25,
        loop_gap: float = 2.0,
        loop_min_arc: float = 10.0,
    ) -> None:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            raise PlanFileError(f"a global path needs at least 2 finite (x, y, z) points, got shape {pts.shape}")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-9])  # drop repeated points
        pts = pts[keep]
        if pts.shape[0] < 2:
            raise PlanFileError("the global path has zero length")
        self.loops_cut = _find_loops(pts, spacing, loop_gap, loop_min_arc) if loop_gap > 0 else []
        if self.loops_cut:
            cum = _arc(pts)
            pieces = []
            prev = 0.0
            for a, b in self.loops_cut:
                inside = (cum > prev) & (cum < a)
                pieces += [_resample(pts, cum, np.array([prev])), pts[inside], _resample(pts, cum, np.array([a]))]
                prev = b
            pieces += [_resample(pts, cum, np.array([prev])), pts[cum > prev]]
            pts = np.vstack(pieces)
            pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])]
        self.vertices = pts
        cum = _arc(pts)
        self.length = float(cum[-1])
        n = max(2, math.ceil(self.length / spacing) + 1)
        self.s = np.linspace(0.0, self.length, n)
        self.points = _resample(pts, cum, self.s)
        self.spacing = self.length / (n - 1)
        # A simplified polyline for fast distance queries (exact for a polyline input, within tolerance otherwise).
        keep_idx = _simplify(pts, tolerance)
        self.simplified = pts[keep_idx]
        self.tolerance = tolerance
        a, b = self.simplified[:-1], self.simplified[1:]
        self._seg_a = a
        self._seg_ab = b - a
        self._seg_den = np.maximum(np.einsum("ij,ij->i", self._seg_ab, self._seg_ab), 1e-300)
        self._seg_s0 = cum[keep_idx[:-1]]
        self._seg_s1 = cum[keep_idx[1:]]

    @property
    def start(self) -> FloatArray:
        """First point."""
        return self.points[0]

    @property
    def end(self) -> FloatArray:
        """Last point."""
        return self.points[-1]

    def index_range(self, s_lo: float, s_hi: float) -> slice:
        """Slice of resampled points with arc length in [s_lo, s_hi] (clamped to the path)."""
        lo = max(0, math.floor(s_lo / self.spacing))
        hi = min(self.points.shape[0], math.ceil(s_hi / self.spacing) + 1)
        return slice(lo, max(hi, lo + 1))

    def point_at(self, s: float) -> FloatArray:
        """The point at arc length s (clamped)."""
        s = min(max(s, 0.0), self.length)
        return np.array([np.interp(s, self.s, self.points[:, i]) for i in range(3)])

    def closest(self, p: FloatArray, s_lo: float, s_hi: float) -> tuple[float, float]:
        """(arc length, distance) of the resampled point nearest p among arc lengths [s_lo, s_hi]."""
        sl = self.index_range(s_lo, s_hi)
        d = np.linalg.norm(self.points[sl] - p, axis=1)
        k = int(np.argmin(d))
        return float(self.s[sl][k]), float(d[k])

    def distances(self, points: FloatArray, s_lo: float, s_hi: float) -> FloatArray:
        """Distance from each of points (..., 3) to the path between arc lengths s_lo and s_hi.

        Measured to the simplified polyline (:attr:`simplified`, within ``tolerance`` of the path), exactly
        per segment; only the segments overlapping [s_lo, s_hi] are considered.
        """
        lo = int(np.searchsorted(self._seg_s1, s_lo, side="left"))
        hi = int(np.searchsorted(self._seg_s0, s_hi, side="right"))
        lo = min(lo, self._seg_a.shape[0] - 1)
        hi = max(hi, lo + 1)
        a, ab, den = self._seg_a[lo:hi], self._seg_ab[lo:hi], self._seg_den[lo:hi]
        flat = np.asarray(points, dtype=np.float64).reshape(-1, 1, 3)
        rel = flat - a  # (N, G, 3)
        t = np.clip(np.einsum("ngj,gj->ng", rel, ab) / den, 0.0, 1.0)
        off = rel - t[..., None] * ab
        sq = np.einsum("ngj,ngj->ng", off, off).min(axis=1)
        return np.sqrt(sq).reshape(np.shape(points)[:-1])

    def exact_distances(self, points: FloatArray, chunk: int = 2048) -> FloatArray:
        """Exact distance from each point (N, 3) to the whole original polyline (for metrics)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        a = self.vertices[:-1]
        ab = self.vertices[1:] - a
        den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        out = np.empty(pts.shape[0])
        for i in range(0, pts.shape[0], chunk):
            p = pts[i : i + chunk, None, :]
            t = np.clip(np.einsum("nkj,kj->nk", p - a, ab) / den, 0.0, 1.0)
            out[i : i + chunk] = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(axis=1)
        return out


def absolute_point(scenario: Scenario, point: FloatArray) -> FloatArray:
    """A point given with z above ground (start, goal) with absolute altitude instead."""
    out = np.array(point, dtype=np.float64).reshape(3)
    scenario.terrain.check_on_map(out[0], out[1])
    return absolute(scenario.terrain, out)


def load_plan_json(path: str | os.PathLike[str]) -> FloatArray:
    """``flight_path`` (else ``path_abs``) of a result.json as an (M, 3) array of absolute positions."""
    p = require_input_file(path, "plan file", PlanFileError)
    try:
        data: Any = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{p}: not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise PlanFileError(f"{p}: expected a JSON object with 'flight_path' or 'path_abs'")
    for key in ("flight_path", "path_abs"):
        if data.get(key) is not None:
            return checked_points(data[key], key, str(p), PlanFileError)
    raise PlanFileError(f"{p}: no 'flight_path' or 'path_abs' (is it a uavplan result.json of a feasible plan?)")


def global_path_for(
    scenario: Scenario, plan_json: str | os.PathLike[str] | None = None, seed: int = 1, spacing: float = 2.0
) -> GlobalPath:
    """The global path to follow (absolute altitudes): from ``plan_json``, else planned as ``uavplan plan`` would
    (the scenario's default planner, :func:`uavplan.planner.default_algorithm`, at the paper budget)."""
    if plan_json is not None:
        pts = load_plan_json(plan_json)
        where = str(plan_json)
    else:
        from ..planner import default_algorithm, plan_path

        algorithm = default_algorithm(scenario)
        plan = plan_path(scenario, algorithm, pop_size=500, iterations=200, seed=seed)
        if not plan.result.feasible:
            raise PlanFileError(f"{scenario.name}: {algorithm} found no feasible global path (seed {seed})")
        pts = np.asarray(plan.flight_path, dtype=np.float64)
        where = f"{algorithm} plan of {scenario.name}"
    for label, point, end in (("start", scenario.start, pts[0]), ("goal", scenario.goal, pts[-1])):
        target = absolute_point(scenario, point)
        gap = float(np.linalg.norm(end - target))
        if gap > 30.0:
            raise PlanFileError(
                f"{where}: the path's {'first' if label == 'start' else 'last'} point "
                f"({end[0]:.1f}, {end[1]:.1f}, {end[2]:.1f}) is {gap:.1f} m from the scenario's {label} "
                f"({target[0]:.1f}, {target[1]:.1f}, {target[2]:.1f}); was it planned on {scenario.name}?"
            )
    scenario.terrain.check_on_map(pts[:, 0], pts[:, 1], what=f"{where}: path point")
    return GlobalPath(pts, spacing)
