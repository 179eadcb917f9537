"""The flown trajectory: the waypoint polyline smoothed, densely sampled and checked for safety.

The optimiser scores waypoints and straight segments; a UAV flies a smooth curve. Here the
polyline (start, waypoints, goal in absolute altitude) is smoothed with a cubic smoothing spline
(MATLAB ``csaps`` semantics, as the paper's figures; see :mod:`uavplan.spline`) or a clamped cubic
B-spline, sampled at ≤ 1 m spacing, and both curves are checked against the terrain band and every
obstacle solid.
The smoothed curve is offered only when it is as safe as the polyline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import geometry
from .scenario import Scenario
from .spline import smoothing_spline

FloatArray = NDArray[np.float64]
Smoothing = Literal["auto", "csaps", "bspline", "none"]

MAX_SPACING = 1.0
#: Slack of the margin tests on a curve (float noise on the ≤ 1 m samples, not a tolerance on safety).
_SLACK = 1e-9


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
        idx = np.arange(1.0, pts.shape[0] + 1.0)
        weights = np.ones(pts.shape[0])
        weights[[0, -1]] = 1e6
        spline = smoothing_spline(idx, pts, weights, smooth)
        out = _sample_curve(spline, 1.0, float(pts.shape[0]), length, MAX_SPACING)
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
    min_ground_clearance: float  # min height above ground, over every DEM cell the curve crosses
    max_height_above_ground: float
    band_violations: int  # samples whose height above ground is outside [zmin, zmax]
    off_map: int
    violates_margin: bool = False  # meets a keep-out solid (R + D + obstacle margin)
    below_clearance: bool = False  # comes below the scenario's ground clearance (or above its max altitude)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


def obstacle_clearance(scenario: Scenario, pts: FloatArray) -> FloatArray:
    """(M, K) signed Euclidean distance from each point to each solid cylinder of radius R (negative inside)."""
    return geometry.cylinder_clearance(pts, scenario.obstacles)


def curve_safety(scenario: Scenario, pts: FloatArray) -> CurveSafety:
    """Check a dense curve (absolute, straight between samples) against the terrain, band, obstacles and margins.

    The height above ground is taken over every DEM cell each piece between samples crosses; obstacles are
    checked at the samples (≤ 1 m apart).
    """
    terrain = scenario.terrain
    on_map = np.asarray(terrain.contains(pts[:, 0], pts[:, 1]))
    above = geometry.above_ground(terrain, pts)
    low, high = geometry.polyline_ground_profile(terrain, pts)
    zmin, zmax = scenario.altitude
    clear = obstacle_clearance(scenario, pts)
    safety = scenario.safety
    if clear.shape[1]:
        per_obstacle = clear.min(axis=0)
        k = int(np.argmin(per_obstacle))
        min_clear = float(per_obstacle[k])
        nearest: int | None = k
        collides = bool(geometry.inside_cylinders(scenario.keep_out_paper(), pts[:, 0], pts[:, 1], pts[:, 2]).any())
        violates = bool(geometry.inside_cylinders(scenario.keep_out(), pts[:, 0], pts[:, 1], pts[:, 2]).any())
    else:
        min_clear, nearest, collides, violates = math.inf, None, False, False
    below = (safety.ground_clearance is not None and low < safety.ground_clearance - _SLACK) or (
        safety.max_altitude is not None and high > safety.max_altitude + _SLACK
    )
    return CurveSafety(
        samples=int(pts.shape[0]),
        length=float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()),
        min_obstacle_clearance=min_clear,
        nearest_obstacle=nearest,
        collides=collides,
        min_ground_clearance=low,
        max_height_above_ground=high,
        band_violations=int(((above < zmin) | (above > zmax)).sum()),
        off_map=int((~on_map).sum()),
        violates_margin=violates,
        below_clearance=bool(below),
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
    #: the least clearances the scenario asks for (see :func:`required_clearances`)
    required: dict[str, float | None] = field(default_factory=dict)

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
            "clearance": self.clearances(),
        }

    def clearances(self) -> dict[str, dict[str, float | None]]:
        """Achieved least clearances (to the obstacles' solids of radius R, to the ground) of the polyline and
        of the flown curve, and the ones required."""
        flown = self.smoothed_safety if self.chosen == "smoothed" and self.smoothed_safety else self.polyline_safety

        def pair(c: CurveSafety) -> dict[str, float | None]:
            return {
                "obstacle": c.min_obstacle_clearance if math.isfinite(c.min_obstacle_clearance) else None,
                "ground": c.min_ground_clearance if math.isfinite(c.min_ground_clearance) else None,
            }

        return {"polyline": pair(self.polyline_safety), "flown": pair(flown), "required": dict(self.required)}


def compare_safety(scenario: Scenario, poly: CurveSafety, smooth: CurveSafety) -> list[str]:
    """Reasons why the smoothed curve is less safe than the polyline (empty: it is as safe).

    A scenario with safety margins judges the smoothed curve by them: it must keep the obstacle margin and
    the ground clearance (and maximum altitude) the polyline was planned to, and stay on the map and no
    higher than the band or the polyline. Without margins (the paper's scenarios) it must be no worse than
    the polyline in every respect, its closest approach to an obstacle included.
    """
    if scenario.safety.obstacle_margin > 0.0 or scenario.safety.along_segments:
        return _margin_reasons(scenario, poly, smooth)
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


def _margin_reasons(scenario: Scenario, poly: CurveSafety, smooth: CurveSafety) -> list[str]:
    """Why the smoothed curve breaks the scenario's safety margins where the polyline does not."""
    safety, reasons = scenario.safety, []
    zmax = scenario.altitude[1]
    if smooth.violates_margin and not poly.violates_margin:
        reasons.append(
            f"the smoothed curve passes {smooth.min_obstacle_clearance:.2f} m from an obstacle, inside the "
            f"UAV size + obstacle margin ({scenario.cost.uav_size:g} + {safety.obstacle_margin:g} m)"
        )
    if smooth.off_map > poly.off_map:
        reasons.append("the smoothed curve leaves the map")
    if smooth.below_clearance and not poly.below_clearance:
        reasons.append(
            f"the smoothed curve comes down to {smooth.min_ground_clearance:.1f} m above ground "
            f"(ground clearance {safety.ground_clearance} m, max altitude {safety.max_altitude} m)"
        )
    if smooth.max_height_above_ground > max(zmax, poly.max_height_above_ground) + _SLACK:
        reasons.append(
            f"the smoothed curve climbs to {smooth.max_height_above_ground:.1f} m above ground "
            f"(polyline {poly.max_height_above_ground:.1f} m, band maximum {zmax:g} m)"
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
    poly_abs = geometry.absolute(scenario.terrain, points)
    poly = densify_polyline(poly_abs)
    poly_s = curve_safety(scenario, poly)
    required = required_clearances(scenario)
    if method == "none":
        return FlightPath(poly, None, poly_s, None, method, "polyline", None, ["smoothing disabled"], required)
    methods: list[Smoothing] = ["csaps", "bspline"] if method == "auto" else [method]
    for kind in methods:
        for param in tighter_smoothing(smooth, retries):
            curve = smooth_polyline(poly_abs, kind, param)
            curve_s = curve_safety(scenario, curve)
            reasons = compare_safety(scenario, poly_s, curve_s)
            if not reasons:
                return FlightPath(poly, curve, poly_s, curve_s, kind, "smoothed", param, [], required)
    return FlightPath(poly, curve, poly_s, curve_s, kind, "polyline", param, reasons, required)


def required_clearances(scenario: Scenario) -> dict[str, float | None]:
    """The least distance to an obstacle's solid (R) sideways and above its top, and the least height above the
    ground, that a flight must keep (None: none)."""
    safety, any_obstacle = scenario.safety, scenario.obstacles.count > 0
    return {
        "obstacle": scenario.cost.uav_size + safety.obstacle_margin if any_obstacle else None,
        # the paper's solid is R + D wide but ends at the top face: above it the margin alone is kept
        "above_top": safety.obstacle_margin if any_obstacle else None,
        "ground": safety.ground_clearance,
    }
