"""The flown trajectory: the waypoint polyline smoothed, densely sampled and checked for safety.

The optimiser scores waypoints and straight segments; a UAV flies a smooth curve. Here the
polyline (start, waypoints, goal in absolute altitude) is smoothed with a cubic smoothing spline
(MATLAB ``csaps`` semantics, as the paper's figures) or a clamped cubic B-spline, sampled at
≤ 1 m spacing, and both curves are checked against the terrain band and every obstacle solid.
The smoothed curve is offered only when it is as safe as the polyline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .scenario import Scenario

FloatArray = NDArray[np.float64]
Smoothing = Literal["auto", "csaps", "bspline", "none"]

MAX_SPACING = 1.0


def to_absolute(scenario: Scenario, points: FloatArray) -> FloatArray:
    """Points with z above ground -> absolute altitude."""
    pts = np.array(points, dtype=np.float64, copy=True)
    pts[:, 2] += scenario.terrain.height_at(pts[:, 0], pts[:, 1], check=False)
    return pts


def densify_polyline(points: FloatArray, spacing: float = MAX_SPACING) -> FloatArray:
    """The polyline through ``points`` sampled with at most ``spacing`` between samples (vertices kept)."""
    seg = np.diff(points, axis=0)
    counts = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / spacing).astype(int))
    which = np.repeat(np.arange(seg.shape[0]), counts)
    k = np.arange(which.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
    # k·(1/c) is exactly what np.linspace(0, 1, c, endpoint=False) computes for sample k of a segment.
    frac = k * np.repeat(1.0 / counts, counts)
    return np.vstack([points[which] + frac[:, None] * seg[which], points[-1:]])


def drop_repeated_points(points: FloatArray, tol: float = 1.0) -> FloatArray:
    """The polyline without vertices closer than ``tol`` to the previous kept one (start and goal kept).

    Waypoints with r = 0 repeat a point; a spline over the node index then loops back on itself.
    """
    keep = [0]
    for i in range(1, points.shape[0] - 1):
        if np.linalg.norm(points[i] - points[keep[-1]]) >= tol:
            keep.append(i)
    last = points.shape[0] - 1
    if last > 0:
        if len(keep) > 1 and np.linalg.norm(points[last] - points[keep[-1]]) < tol:
            keep[-1] = last
        else:
            keep.append(last)
    return points[keep]


def _sample_curve(curve: Any, t0: float, t1: float, approx_length: float, spacing: float) -> FloatArray:
    """Sample a parametric curve until consecutive samples are at most ``spacing`` apart."""
    count = max(16, math.ceil(2.0 * approx_length / spacing))
    for _ in range(12):
        pts = np.asarray(curve(np.linspace(t0, t1, count)), dtype=np.float64)
        if np.linalg.norm(np.diff(pts, axis=0), axis=1).max() <= spacing:
            return pts
        count *= 2
    return pts


def smooth_polyline(points_abs: FloatArray, method: Smoothing = "csaps", smooth: float = 0.95) -> FloatArray:
    """Dense samples (≤ 1 m apart) of the smoothed curve through the polyline; start and goal stay fixed.

    ``csaps``: per-coordinate cubic smoothing spline over the node index with parameter ``smooth``
    (the reference's p = 0.95; 1 interpolates), start and goal weighted so the curve ends where the
    path does. ``bspline``: clamped cubic B-spline whose control polygon is the polyline with extra
    points at fraction ``1 - smooth`` from each vertex (smaller fractions hug the corners closer).
    """
    pts = drop_repeated_points(np.asarray(points_abs, dtype=np.float64))
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    if method == "none" or pts.shape[0] < 3:
        return densify_polyline(pts)
    if method == "csaps":
        from csaps import CubicSmoothingSpline

        idx = np.arange(1.0, pts.shape[0] + 1.0)
        weights = np.ones(pts.shape[0])
        weights[[0, -1]] = 1e6
        spline = CubicSmoothingSpline(idx, pts.T, weights=weights, smooth=smooth)
        out = _sample_curve(lambda t: spline(t).T, 1.0, float(pts.shape[0]), length, MAX_SPACING)
    elif method == "bspline":
        from scipy.interpolate import BSpline

        frac = min(max(1.0 - smooth, 1e-6), 0.5)
        seg = np.diff(pts, axis=0)
        near_start = pts[:-1] + frac * seg
        near_end = pts[1:] - frac * seg
        ctrl = np.vstack([np.stack([pts[:-1], near_start, near_end], axis=1).reshape(-1, 3), pts[-1:]])
        degree = 3
        inner = np.linspace(0.0, 1.0, ctrl.shape[0] - degree + 1)
        knots = np.concatenate([np.zeros(degree), inner, np.ones(degree)])
        out = _sample_curve(BSpline(knots, ctrl, degree), 0.0, 1.0, length, MAX_SPACING)
    else:
        raise ValueError(f"unknown smoothing method {method!r}")
    out[0], out[-1] = pts[0], pts[-1]
    return out


def tighter_smoothing(smooth: float, steps: int = 4) -> list[float]:
    """The smoothing parameter and successively tighter ones (closer to the polyline), to retry with."""
    return [1.0 - (1.0 - smooth) / 10.0**k for k in range(steps + 1)]


@dataclass
class CurveSafety:
    """Safety figures of one densely sampled curve (absolute coordinates)."""

    samples: int
    length: float
    min_obstacle_clearance: float  # Euclidean distance to the nearest obstacle solid (radius R); < 0 inside
    nearest_obstacle: int | None
    collides: bool  # meets a solid of radius R + D (what the cost calls a collision)
    min_ground_clearance: float  # min height above ground
    max_height_above_ground: float
    band_violations: int  # samples whose height above ground is outside [zmin, zmax]
    off_map: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


def obstacle_clearance(scenario: Scenario, pts: FloatArray) -> FloatArray:
    """(M, K) signed Euclidean distance from each point to each solid cylinder of radius R (negative inside)."""
    o = scenario.obstacles
    if o.count == 0:
        return np.full((pts.shape[0], 0), np.inf)
    rho = np.hypot(pts[:, 0, None] - o.cx, pts[:, 1, None] - o.cy)
    z = pts[:, 2, None]
    dh = np.maximum(rho - o.radius, 0.0)
    dv = np.maximum(np.maximum(o.base - z, z - o.top), 0.0)
    outside = np.hypot(dh, dv)
    depth = np.minimum(np.minimum(o.radius - rho, z - o.base), o.top - z)
    return np.where((dh > 0) | (dv > 0), outside, -depth)


def curve_safety(scenario: Scenario, pts: FloatArray) -> CurveSafety:
    """Check a dense curve against the terrain band and every obstacle solid."""
    on_map = np.asarray(scenario.terrain.contains(pts[:, 0], pts[:, 1]))
    ground = scenario.terrain.height_at(pts[:, 0], pts[:, 1], check=False)
    above = pts[:, 2] - ground
    zmin, zmax = scenario.altitude
    clear = obstacle_clearance(scenario, pts)
    if clear.shape[1]:
        per_obstacle = clear.min(axis=0)
        k = int(np.argmin(per_obstacle))
        min_clear = float(per_obstacle[k])
        nearest: int | None = k
        o = scenario.obstacles
        rho = np.hypot(pts[:, 0, None] - o.cx, pts[:, 1, None] - o.cy)
        in_band = (pts[:, 2, None] >= o.base) & (pts[:, 2, None] <= o.top)
        collides = bool((in_band & (rho <= o.radius + scenario.cost.uav_size)).any())
    else:
        min_clear, nearest, collides = math.inf, None, False
    return CurveSafety(
        samples=int(pts.shape[0]),
        length=float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()),
        min_obstacle_clearance=min_clear,
        nearest_obstacle=nearest,
        collides=collides,
        min_ground_clearance=float(above.min()),
        max_height_above_ground=float(above.max()),
        band_violations=int(((above < zmin) | (above > zmax)).sum()),
        off_map=int((~on_map).sum()),
    )


@dataclass
class FlightPath:
    """The polyline and smoothed curves, their safety, and which one is offered for flight."""

    polyline: FloatArray
    smoothed: FloatArray | None
    polyline_safety: CurveSafety
    smoothed_safety: CurveSafety | None
    method: str
    chosen: Literal["smoothed", "polyline"]
    parameter: float | None = None
    reasons: list[str] = field(default_factory=list)

    @property
    def points(self) -> FloatArray:
        """The offered flight path (dense, absolute)."""
        return self.smoothed if self.chosen == "smoothed" and self.smoothed is not None else self.polyline

    def report(self) -> dict[str, Any]:
        """JSON-friendly safety report."""
        return {
            "smoothing": self.method,
            "smoothing_parameter": self.parameter,
            "flight_path": self.chosen,
            "why_polyline": self.reasons or None,
            "polyline": self.polyline_safety.to_dict(),
            "smoothed": self.smoothed_safety.to_dict() if self.smoothed_safety else None,
        }


def compare_safety(scenario: Scenario, poly: CurveSafety, smooth: CurveSafety) -> list[str]:
    """Reasons why the smoothed curve is less safe than the polyline (empty: it is as safe)."""
    zmin, zmax = scenario.altitude
    reasons = []
    if smooth.collides and not poly.collides:
        reasons.append("the smoothed curve meets an obstacle (radius R + D)")
    if smooth.off_map > poly.off_map:
        reasons.append("the smoothed curve leaves the map")
    if smooth.min_ground_clearance < min(zmin, poly.min_ground_clearance) - 1e-9:
        reasons.append(
            f"the smoothed curve comes down to {smooth.min_ground_clearance:.1f} m above ground "
            f"(polyline {poly.min_ground_clearance:.1f} m, band minimum {zmin:g} m)"
        )
    if smooth.max_height_above_ground > max(zmax, poly.max_height_above_ground) + 1e-9:
        reasons.append(
            f"the smoothed curve climbs to {smooth.max_height_above_ground:.1f} m above ground "
            f"(polyline {poly.max_height_above_ground:.1f} m, band maximum {zmax:g} m)"
        )
    if smooth.min_obstacle_clearance < poly.min_obstacle_clearance - 1e-9:
        reasons.append(
            f"the smoothed curve passes {smooth.min_obstacle_clearance:.2f} m from an obstacle "
            f"(polyline {poly.min_obstacle_clearance:.2f} m)"
        )
    return reasons


def flight_path(
    scenario: Scenario, points: FloatArray, method: Smoothing = "auto", smooth: float = 0.95, retries: int = 4
) -> FlightPath:
    """Smooth and verify the path ``points`` (start, waypoints, goal; z above ground).

    The smoothing is retried with tighter parameters until the curve is as safe as the polyline;
    ``auto`` tries the paper's cubic smoothing spline first, then the corner-hugging B-spline. If no
    curve is as safe, the polyline is the flight path and the report says why.
    """
    poly_abs = to_absolute(scenario, points)
    poly = densify_polyline(poly_abs)
    poly_s = curve_safety(scenario, poly)
    if method == "none":
        return FlightPath(poly, None, poly_s, None, method, "polyline", None, ["smoothing disabled"])
    methods: list[Smoothing] = ["csaps", "bspline"] if method == "auto" else [method]
    for kind in methods:
        for param in tighter_smoothing(smooth, retries):
            curve = smooth_polyline(poly_abs, kind, param)
            curve_s = curve_safety(scenario, curve)
            reasons = compare_safety(scenario, poly_s, curve_s)
            if not reasons:
                return FlightPath(poly, curve, poly_s, curve_s, kind, "smoothed", param)
    return FlightPath(poly, curve, poly_s, curve_s, kind, "polyline", param, reasons)
