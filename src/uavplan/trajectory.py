"""The flown trajectory: the waypoint polyline cleaned, smoothed, densely sampled and verified.

The optimiser scores waypoints and straight segments; a UAV flies a smooth curve. The optimum often
parks several waypoints on one point (a zero step costs nothing), and a spline through repeated or
nearly repeated points loops back on itself. So the polyline (start, waypoints, goal) is first
*cleaned*: (nearly) coincident waypoints are merged and waypoints whose removal keeps it feasible and
no costlier are dropped (:func:`clean_polyline`). The cleaned polyline is then smoothed with a cubic
smoothing spline over its normalised chord length (:mod:`uavplan.spline`) or a clamped cubic B-spline,
sampled at ≤ 1 map unit, and every candidate is verified on that sample: as safe as the polyline
(terrain band, obstacle solids, margins) and within the turn and climb limits of the scenario and the
vehicle's least turn radius (:func:`curve_shape`). Fallbacks, in order: the smoothed curve; the cleaned
polyline with its corners rounded by arcs of the turn radius (:func:`round_corners`); the cleaned
polyline itself, with a warning naming each corner and the limit it breaks.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import geometry
from ._optional import numba_module
from .scenario import Scenario
from .spatial_index import (
    GridIndex,
    boxes_near,
    built_pyramid,
    cost_index,
    cylinder_solid_boxes,
    prism_index,
    prism_solid_boxes,
)
from .spline import smoothing_spline
from .vehicle import Vehicle
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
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
    """The polyline without vertices closer than ``tol`` to the previous kept one, nor equal to it (start and goal
    kept; ``tol`` 0 drops the exact repeats).

    Waypoints with r = 0 repeat a point; a spline over the node index then loops back on itself.
    """

    def repeats(a: FloatArray, b: FloatArray) -> bool:
        gap = float(np.linalg.norm(a - b))
        return gap < tol or gap == 0.0

    keep = [0]
    for i in range(1, points.shape[0] - 1):
        if not repeats(points[i], points[keep[-1]]):
            keep.append(i)
    last = points.shape[0] - 1
    if last > 0:
        if len(keep) > 1 and repeats(points[last], points[keep[-1]]):
            keep[-1] = last
        else:
            keep.append(last)
    return points[keep]


def chord_sites(points: FloatArray) -> FloatArray:
    """Spline sites of distinct points: their cumulative chord length scaled to the node index's span 1..N.

    Over the node index, a short leg gets as much parameter as a long one, so the curve rushes through the
    long legs and overshoots around a cluster of near points: the hairpins of issue 20. Chord length gives
    each leg parameter in proportion to its length; scaling it to 1..N keeps the smoothing parameter's
    meaning (csaps' p depends on the sites' scale).
    """
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    n = points.shape[0]
    if n < 2 or chord[-1] <= 0.0:
        return np.arange(1.0, n + 1.0)
    sites = 1.0 + (n - 1.0) * chord / chord[-1]
    sites[-1] = float(n)
    return sites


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

    ``csaps``: per-coordinate cubic smoothing spline over the chord length (scaled to the node index's
    span 1..N, see :func:`chord_sites`) with parameter ``smooth`` (the reference's p = 0.95; 1
    interpolates), start and goal weighted so the curve ends where the path does. ``bspline``: clamped
    cubic B-spline whose control polygon is the polyline with extra points at fraction ``1 - smooth`` from
    each vertex (smaller fractions hug the corners closer).
    """
    pts = drop_repeated_points(np.asarray(points_abs, dtype=np.float64))
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    if method == "none" or pts.shape[0] < 3:
        return densify_polyline(pts)
    if method == "csaps":
        idx = chord_sites(pts)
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
    nearest_obstacle: int | None  # column of :func:`obstacle_clearance`: cylinders first, then prisms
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
    """(M, K + P) signed Euclidean distance from each point to each solid cylinder of radius R, then to each
    prism's footprint solid (negative inside)."""
    cylinders = geometry.cylinder_clearance(pts, scenario.obstacles)
    if scenario.prisms.count == 0:
        return cylinders
    return np.concatenate([cylinders, geometry.prism_clearance(pts, scenario.prisms)], axis=-1)


#: Samples per block of the obstacle checks: each block is tested against the obstacles near its bounding box only.
_PRISM_BLOCK = 256


def _cylinder_boxes(cyl: geometry.Cylinders) -> FloatArray:
    """(K, 6) boxes of the solid cylinders (:func:`spatial_index.boxes_near`'s layout)."""
    return cylinder_solid_boxes(cyl.cx, cyl.cy, cyl.radius, cyl.base, cyl.top)


def _prism_boxes(pr: geometry.Prisms) -> FloatArray:
    """(P, 6) boxes of the solid prisms (footprint box grown by the pad, base to top)."""
    return prism_solid_boxes(pr.bounds(), pr.pad, pr.base, pr.top)


def _least_clearance(
    pts: FloatArray,
    boxes: FloatArray,
    clearance: Callable[[FloatArray, IntArray], FloatArray],
    reach: float,
    index: GridIndex | None = None,
    *,
    each: bool = True,
) -> tuple[FloatArray, float, int]:
    """Each point's least clearance to the solids whose boxes are ``boxes`` (with ``each``; else +inf), the least of
    all and the first solid (lowest id) it is to (-1: none): the numbers of the whole (M, K) table
    ``clearance(pts, every id)``, which is never built.

    Block by block, only the solids within a distance ``grow`` of the block (:func:`spatial_index.boxes_near`, on
    ``index`` when given) are scored, starting at ``reach``. Every solid left out is farther than ``grow`` from every
    point of the block, so a point's least is exact once it is at most ``grow``, and the block's least once it is at
    most ``grow`` or more than the least of all found so far (``each`` False: the least of all alone, far cheaper
    when the curve is far from every solid). Otherwise ``grow`` rises to the least found and the block (or its
    points still open) is scored again, after the other blocks.
    """
    count = boxes.shape[0]
    least_each = np.full(pts.shape[0], np.inf)
    best, best_id = math.inf, -1
    if count == 0 or pts.shape[0] == 0:
        return least_each, best, best_id
    every = np.arange(count)
    queue = deque(
        (np.arange(s, min(s + _PRISM_BLOCK, pts.shape[0])), reach) for s in range(0, pts.shape[0], _PRISM_BLOCK)
    )
    while queue:
        sel, grow = queue.popleft()
        block = pts[sel]
        # A non-finite distance (NaN samples): every solid, as the whole table.
        idx = boxes_near(boxes, block.min(axis=0), block.max(axis=0), grow, index) if math.isfinite(grow) else every
        if idx.size == 0:
            if each or best == math.inf:
                queue.append((sel, max(grow * 4.0, 1.0)))
            elif grow < best:  # else nothing within the least found so far: the block cannot beat it
                queue.append((sel, best))
            continue
        clear = clearance(block, idx)
        per_solid = clear.min(axis=0)
        j = int(np.argmin(per_solid))  # ids ascending: the first solid at the block's least
        value = float(per_solid[j])
        # The whole table's argmin is the lowest id at the least of all: ties between blocks go to the lower id.
        if value < best or (value == best and int(idx[j]) < best_id):
            best, best_id = value, int(idx[j])
        exact = idx.size == count
        if each:
            least = clear.min(axis=1)
            done = exact | (least <= grow)
            least_each[sel[done]] = least[done]
            if not done.all():  # the solids within the largest open least include each open point's nearest
                queue.append((sel[~done], float(least[~done].max())))
        elif not (exact or value <= grow or grow >= best):
            queue.append((sel, best))
    return least_each, best, best_id


def _kind_nearest(scenario: Scenario, pts: FloatArray, each: bool, prisms: bool) -> tuple[FloatArray, float, int]:
    """:func:`_least_clearance` over the cylinders' solids of radius R (on the cost index), or with ``prisms`` over
    the prisms' solids (footprint grown by the pad; on the prism index)."""
    if prisms:
        pr = scenario.prisms
        boxes, index = _prism_boxes(pr), prism_index(scenario)

        def clearance(block: FloatArray, ids: IntArray) -> FloatArray:
            return geometry.prism_clearance(block, pr if ids.size == pr.count else pr.subset(ids))

    else:
        o = scenario.obstacles
        boxes, index = _cylinder_boxes(o), cost_index(scenario)

        def clearance(block: FloatArray, ids: IntArray) -> FloatArray:
            return geometry.cylinder_clearance(block, o if ids.size == o.count else o.subset(ids))

    c = scenario.cost
    return _least_clearance(pts, boxes, clearance, c.uav_size + c.danger_distance, index, each=each)


def polyline_blocks(
    pr: geometry.Prisms, pts: FloatArray, reach: float = 0.0, index: GridIndex | None = None
) -> Iterator[tuple[FloatArray, IntArray]]:
    """A polyline (M, 3; one point: the point) in blocks of :data:`_PRISM_BLOCK` pieces (each block's last point
    starts the next), each with the prisms whose solid's box is within ``reach`` of the block's box: no piece of
    the block comes nearer than ``reach`` to any other prism. ``index``: a prism index whose boxes hold the solids'
    (e.g. ``prism_index(scenario)`` for its keep-out prisms), to look only at the prisms listed near each block."""
    if pts.shape[0] == 1:
        pts = np.vstack([pts, pts])
    boxes = _prism_boxes(pr)
    for start in range(0, pts.shape[0] - 1, _PRISM_BLOCK):
        block = pts[start : start + _PRISM_BLOCK + 1]
        yield block, boxes_near(boxes, block.min(axis=0), block.max(axis=0), reach, index)


def _segments_hit(pr: geometry.Prisms, pts: FloatArray, index: GridIndex | None = None) -> bool:
    """Whether a polyline's pieces (absolute (M, 3)) meet any of the solid prisms, block by block."""
    return any(
        idx.size and bool(geometry.segments_hit_prisms(pr.subset(idx), block[:-1], block[1:]).any())
        for block, idx in polyline_blocks(pr, pts, index=index)
    )


def _points_inside(cyl: geometry.Cylinders, pts: FloatArray, index: GridIndex | None) -> bool:
    """Whether any point (absolute (M, 3)) lies in a solid cylinder, block by block against the cylinders whose
    box meets the block's."""
    boxes = _cylinder_boxes(cyl)
    for start in range(0, pts.shape[0], _PRISM_BLOCK):
        block = pts[start : start + _PRISM_BLOCK]
        idx = boxes_near(boxes, block.min(axis=0), block.max(axis=0), 0.0, index)
        if idx.size and bool(geometry.inside_cylinders(cyl.subset(idx), block[:, 0], block[:, 1], block[:, 2]).any()):
            return True
    return False


def nearest_obstacle(scenario: Scenario, pts: FloatArray) -> tuple[FloatArray, float, int | None]:
    """Each point's least clearance to the obstacle solids (cylinders of radius R, prisms' footprints), the least
    of all and the column of :func:`obstacle_clearance` it is to (None: no obstacle); without the (M, K + P) table."""
    return _nearest(scenario, pts, True)


def _nearest(scenario: Scenario, pts: FloatArray, each: bool) -> tuple[FloatArray, float, int | None]:
    """:func:`nearest_obstacle`; with ``each`` False the per-point array is +inf (the least of all alone)."""
    per_point, least, k = _kind_nearest(scenario, pts, each, prisms=False)
    nearest = k if k >= 0 else None
    if scenario.prisms.count:
        per_prism, prism_least, p = _kind_nearest(scenario, pts, each, prisms=True)
        per_point = np.minimum(per_point, per_prism)
        if p >= 0 and (prism_least < least or nearest is None):  # ties go to the cylinder, the earlier column
            least, nearest = prism_least, scenario.obstacles.count + p
    return per_point, least, nearest


def _obstacle_summary(scenario: Scenario, pts: FloatArray) -> tuple[float, int | None, bool, bool]:
    """(least clearance, its column of :func:`obstacle_clearance`, collides with R + D, meets a keep-out solid) of
    the samples ``pts``, cylinders then prisms (the prisms' pieces between samples too: :func:`_segments_hit`).

    Block by block over the obstacles near each block (found on the spatial indexes): the same numbers, and the
    same first nearest obstacle, as the whole tables.
    """
    _, least, nearest = _nearest(scenario, pts, False)
    collides = violates = False
    if scenario.obstacles.count:
        index = cost_index(scenario)  # its boxes hold every keep-out solid (margin or not)
        collides = _points_inside(scenario.keep_out_paper(), pts, index)
        violates = _points_inside(scenario.keep_out(), pts, index)
    if scenario.prisms.count:
        index = prism_index(scenario)
        collides = collides or _segments_hit(scenario.keep_out_prisms_paper(), pts, index)
        violates = violates or _segments_hit(scenario.keep_out_prisms(), pts, index)
    return least, nearest, collides, violates


def _ground_extremes(terrain: Terrain, pts: FloatArray) -> tuple[float, float]:
    """:func:`geometry.polyline_ground_profile` (the same numbers), on the terrain pyramid when the plan built one
    (flight mode's ground clearance): only the segments whose bounds could hold an extreme are walked."""
    kernels = numba_module("_cost_numba")
    pyramid = built_pyramid(terrain)
    # Non-finite points keep the numpy walk's answer (NaN, or its error): the kernel's min and max would skip them.
    if kernels is None or pyramid is None or pts.shape[0] < 2 or not np.isfinite(pts).all():
        return geometry.polyline_ground_profile(terrain, pts)
    low, high = kernels.polyline_ground_extremes(
        terrain.elevation, *pyramid, np.ascontiguousarray(pts, dtype=np.float64), terrain.cell, terrain.cell_shift
    )
    return float(low), float(high)


def curve_safety(scenario: Scenario, pts: FloatArray) -> CurveSafety:
    """Check a dense curve (absolute, straight between samples) against the terrain, band, obstacles and margins.

    The height above ground is taken over every DEM cell each piece between samples crosses; obstacles are
    checked at the samples (≤ 1 m apart).
    """
    terrain = scenario.terrain
    on_map = np.asarray(terrain.contains(pts[:, 0], pts[:, 1]))
    above = geometry.above_ground(terrain, pts)
    low, high = _ground_extremes(terrain, pts)
    zmin, zmax = scenario.altitude
    min_clear, nearest, collides, violates = _obstacle_summary(scenario, pts)
    safety = scenario.safety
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


@dataclass(frozen=True)
class FlightLimits:
    """What a flight path may not exceed: the scenario's turn and climb angles, the vehicle's turn radius."""

    turn_max_deg: float
    climb_max_deg: float
    min_turn_radius: float  # metres
    scale: float  # metres per horizontal map unit (see :attr:`uavplan.world.terrain.Terrain.metres_per_unit`)

    @classmethod
    def of(cls, scenario: Scenario) -> FlightLimits:
        """The limits of a scenario and its vehicle."""
        c = scenario.cost
        return cls(c.turn_max_deg, c.climb_max_deg, scenario.vehicle.min_turn_radius, scenario.terrain.metres_per_unit)


@dataclass
class CurveShape:
    """How a densely sampled curve turns and climbs (angles in degrees, lengths in metres).

    Turning is horizontal and measured over chords of one map unit of horizontal arc (so a sample
    spacing far below it adds no noise): the heading change between successive chords, and the arc
    between their midpoints over it as the turn radius. Climb is the slope of each such chord.
    """

    max_heading_change_deg: float
    heading_at: int | None  # sample where the largest heading change is
    min_turn_radius: float  # inf: no turn
    radius_at: int | None
    max_climb_deg: float
    max_descent_deg: float
    climb_at: int | None  # sample where the steepest climb or descent starts
    length: float
    sample_xy: FloatArray = field(repr=False, default_factory=lambda: np.empty((0, 2)))

    @property
    def max_curvature(self) -> float:
        """Largest curvature (1/m) of the horizontal track."""
        return 0.0 if not math.isfinite(self.min_turn_radius) else 1.0 / max(self.min_turn_radius, 1e-12)

    def breaches(self, limits: FlightLimits, what: str = "the curve") -> list[str]:
        """Which limits the curve breaks, one phrase each (empty: none)."""
        out = []
        if self.max_heading_change_deg > limits.turn_max_deg + _ANGLE_SLACK:
            out.append(
                f"{what} turns {self.max_heading_change_deg:.0f}° at {self._where(self.heading_at)} "
                f"(turn limit {limits.turn_max_deg:g}°)"
            )
        if self.min_turn_radius < limits.min_turn_radius * (1.0 - _RADIUS_SLACK):
            out.append(
                f"{what} turns on a {self.min_turn_radius:.1f} m radius at {self._where(self.radius_at)} "
                f"(vehicle minimum {limits.min_turn_radius:.1f} m)"
            )
        steepest = max(self.max_climb_deg, self.max_descent_deg)
        if steepest > limits.climb_max_deg + _ANGLE_SLACK:
            kind = "climbs" if self.max_climb_deg >= self.max_descent_deg else "descends"
            out.append(
                f"{what} {kind} at {steepest:.0f}° at {self._where(self.climb_at)} "
                f"(climb limit {limits.climb_max_deg:g}°)"
            )
        return out

    def _where(self, i: int | None) -> str:
        if i is None or not self.sample_xy.shape[0]:
            return "?"
        x, y = self.sample_xy[i]
        return f"({x:.0f}, {y:.0f})"

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly figures (None for no turn)."""
        finite = math.isfinite(self.min_turn_radius)
        return {
            "length_m": self.length,
            "max_heading_change_deg": self.max_heading_change_deg,
            "min_turn_radius_m": self.min_turn_radius if finite else None,
            "max_curvature_per_m": self.max_curvature,
            "max_climb_deg": self.max_climb_deg,
            "max_descent_deg": self.max_descent_deg,
        }


#: slack of the angle and radius tests (float noise on chords of one map unit, not a tolerance on a limit)
_ANGLE_SLACK = 1e-6
_RADIUS_SLACK = 1e-3


def curve_shape(pts: FloatArray, scale: float = 1.0, chord: float = MAX_SPACING) -> CurveShape:
    """Heading changes, turn radii and slopes of a dense curve (absolute), over chords of ``chord`` map units.

    ``scale`` is metres per horizontal map unit (altitudes are metres): radii and slopes are in metres.
    """
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    step_h = np.hypot(*np.diff(p[:, :2], axis=0).T) if n > 1 else np.empty(0)
    length = float(np.sqrt((step_h * scale) ** 2 + np.diff(p[:, 2]) ** 2).sum()) if n > 1 else 0.0
    s = np.concatenate([[0.0], np.cumsum(step_h)])
    # nxt[i]: the first sample at least one chord of horizontal arc beyond sample i (n: none)
    nxt = np.searchsorted(s, s + chord, side="left")
    i = np.flatnonzero(nxt < n)
    j = nxt[i]
    rise = p[j, 2] - p[i, 2]
    run = (s[j] - s[i]) * scale
    slope = np.degrees(np.arctan2(rise, run))
    climb = float(max(slope.max(initial=0.0), 0.0))
    descent = float(max(-slope.min(initial=0.0), 0.0))
    climb_at = int(i[np.argmax(np.abs(slope))]) if slope.size else None
    ok = nxt[j] < n
    i, j = i[ok], j[ok]
    k = nxt[j]
    a = (p[j, :2] - p[i, :2]) * scale
    b = (p[k, :2] - p[j, :2]) * scale
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.einsum("ij,ij->i", a, b)
    turn = np.degrees(np.arctan2(np.abs(cross), dot))
    with np.errstate(divide="ignore"):
        # the heading turns by `turn` between the chords' midpoints, (s_k - s_i) / 2 of arc apart: on a circle
        # that is the radius exactly, and where an arc meets a straight leg it errs large, never small (the
        # circumradius of i, j, k errs small there)
        radius = (s[k] - s[i]) * scale / (2.0 * np.radians(turn))
    return CurveShape(
        max_heading_change_deg=float(turn.max(initial=0.0)),
        heading_at=int(j[np.argmax(turn)]) if turn.size else None,
        min_turn_radius=float(radius.min(initial=np.inf)),
        radius_at=int(j[np.argmin(radius)]) if radius.size else None,
        max_climb_deg=climb,
        max_descent_deg=descent,
        climb_at=climb_at,
        length=length,
        sample_xy=p[:, :2],
    )


def flight_time(pts: FloatArray, vehicle: Vehicle, scale: float = 1.0) -> float:
    """Seconds to fly a curve (absolute) at cruise speed, slower on legs steeper than the climb or descent rate."""
    d = np.diff(np.asarray(pts, dtype=np.float64).reshape(-1, 3), axis=0)
    leg = np.sqrt((np.hypot(d[:, 0], d[:, 1]) * scale) ** 2 + d[:, 2] ** 2)
    t = np.maximum.reduce(
        [
            leg / vehicle.cruise_speed,
            np.maximum(d[:, 2], 0.0) / vehicle.climb_rate,
            np.maximum(-d[:, 2], 0.0) / vehicle.descent_rate,
        ]
    )
    return float(t.sum())


# ----------------------------------------------------------------------------------------------
# cleaning the waypoint polyline

#: waypoints closer than this (map units) to the previous kept one are merged into it
MERGE_TOL = 1.0
#: longer polylines are only merged, not thinned (dropping is k rounds of k candidates, O(k³) point scores)
MAX_THINNED = 200


def _polyline_cost(scenario: Scenario, candidates: FloatArray) -> FloatArray:
    """Flight cost of (m, k, 3) interior waypoints (z above ground) between the scenario's start and goal."""
    from .cost import evaluate_paths

    return np.asarray(evaluate_paths(scenario, candidates, check=False).total)


def hard_safety_reasons(scenario: Scenario, before: CurveSafety, after: CurveSafety, what: str) -> list[str]:
    """Why the curve ``after`` breaks a hard constraint of the scenario that ``before`` keeps (empty: none).

    The hard constraints are the collision solids (R + D), the keep-out solids (margin included), the ground
    clearance and ceiling, the map and the altitude band. Unlike :func:`compare_safety` in the paper's
    scenarios, the closest approach to an obstacle may shrink while it stays outside them: a cleaned
    polyline's shortcut and a rounded corner's arc are judged so.
    """
    zmin, zmax = scenario.altitude
    out = []
    if after.collides and not before.collides:
        out.append(f"{what} meets an obstacle (radius R + D)")
    if after.violates_margin and not before.violates_margin:
        out.append(
            f"{what} passes {after.min_obstacle_clearance:.2f} m from an obstacle, inside the UAV size + obstacle "
            f"margin ({scenario.cost.uav_size:g} + {scenario.safety.obstacle_margin:g} m)"
        )
    if after.below_clearance and not before.below_clearance:
        out.append(f"{what} comes down to {after.min_ground_clearance:.1f} m above ground")
    if after.off_map > before.off_map:
        out.append(f"{what} leaves the map")
    if after.min_ground_clearance < min(zmin, before.min_ground_clearance) - _SLACK:
        out.append(f"{what} comes down to {after.min_ground_clearance:.1f} m above ground (band minimum {zmin:g} m)")
    if after.max_height_above_ground > max(zmax, before.max_height_above_ground) + _SLACK:
        out.append(f"{what} climbs to {after.max_height_above_ground:.1f} m above ground (band maximum {zmax:g} m)")
    return out


def clean_polyline(scenario: Scenario, points: FloatArray) -> FloatArray:
    """The path ``points`` (start, waypoints, goal; z above ground) cleaned for flying.

    (Nearly) coincident consecutive waypoints are merged (closer than :data:`MERGE_TOL`); then, one at a
    time, the waypoint whose removal costs least is dropped while the path stays feasible, no costlier
    and as safe (:func:`hard_safety_reasons`). Every candidate of a round is scored in one batch. A path that
    is infeasible, or whose ends are not the scenario's start and goal, only loses exact repeats.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    exact = drop_repeated_points(pts, tol=0.0) if pts.shape[0] > 2 else pts
    if pts.shape[0] <= 2 or not (np.array_equal(pts[0], scenario.start) and np.array_equal(pts[-1], scenario.goal)):
        return exact
    cost = float(_polyline_cost(scenario, pts[None, 1:-1])[0])
    if not math.isfinite(cost):
        return exact
    terrain = scenario.terrain

    def safety(p: FloatArray) -> CurveSafety:
        return curve_safety(scenario, densify_polyline(geometry.absolute(terrain, p)))

    reference = safety(pts)
    merged = drop_repeated_points(pts, tol=MERGE_TOL)
    merged[0], merged[-1] = pts[0], pts[-1]
    if merged.shape[0] < pts.shape[0]:
        merged_cost = float(_polyline_cost(scenario, merged[None, 1:-1])[0])
        if math.isfinite(merged_cost) and not hard_safety_reasons(scenario, reference, safety(merged), ""):
            pts, cost = merged, min(cost, merged_cost)
        else:
            pts = exact
            cost = float(_polyline_cost(scenario, pts[None, 1:-1])[0])
    while 2 < pts.shape[0] <= MAX_THINNED:
        inner = pts[1:-1]
        k = inner.shape[0]
        # candidate c drops interior waypoint c: all k candidates as one (k, k - 1, 3) batch
        keep = ~np.eye(k, dtype=bool)
        candidates = np.broadcast_to(inner, (k, k, 3))[keep].reshape(k, k - 1, 3)
        costs = _polyline_cost(scenario, candidates)
        order = np.argsort(costs, kind="stable")
        for c in order[costs[order] <= cost].tolist():
            # Only the new leg, from the dropped waypoint's predecessor to its successor, needs checking: every
            # other leg is one of the accepted polyline's, and the hard constraints hold leg by leg.
            if not hard_safety_reasons(scenario, reference, safety(pts[[c, c + 2]]), ""):
                pts, cost = np.vstack([pts[:1], candidates[c], pts[-1:]]), float(costs[c])
                break
        else:
            break
    return pts


# ----------------------------------------------------------------------------------------------
# rounding the corners of a polyline


@dataclass
class RoundedCorners:
    """A polyline with arcs at its corners: the dense curve, and the corners that could not be rounded."""

    curve: FloatArray | None
    arcs: list[tuple[int, FloatArray]]  # (corner = vertex index, dense arc) of every rounded corner
    problems: list[str]


def round_corners(poly_abs: FloatArray, radius: float, spacing: float = MAX_SPACING) -> RoundedCorners:
    """The polyline (absolute, vertices) with each corner replaced by a horizontal arc of ``radius`` map units.

    The arc is tangent to both legs (tangent length r·tan(θ/2) from the corner) and its altitude follows a
    cubic Hermite blend of the two legs' slopes, so the climb changes smoothly. A corner whose arc does not
    fit on its legs (two arcs may not overlap on one leg) is a problem, and there is then no curve.
    """
    pts = drop_repeated_points(np.asarray(poly_abs, dtype=np.float64).reshape(-1, 3), tol=0.0)
    m = pts.shape[0]
    if m < 3:
        return RoundedCorners(densify_polyline(pts, spacing), [], [])
    d = np.diff(pts, axis=0)
    h = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d[:, :2] / h[:, None]
        grade = d[:, 2] / h
    u1, u2 = u[:-1], u[1:]
    cross = u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0]
    theta = np.arctan2(np.abs(cross), np.einsum("ij,ij->i", u1, u2))
    vertical = (h[:-1] == 0.0) | (h[1:] == 0.0)
    theta = np.where(vertical, 0.0, theta)
    tangent = radius * np.tan(theta / 2.0)
    problems = []
    for c in np.flatnonzero(vertical).tolist():
        problems.append(f"corner {c + 1} at ({pts[c + 1, 0]:.0f}, {pts[c + 1, 1]:.0f}) has a vertical leg")
    # the tangent lengths of the two corners of a leg must fit on it (the end legs have one corner)
    use = np.concatenate([[0.0], tangent]) + np.concatenate([tangent, [0.0]])
    for leg in np.flatnonzero(use > h * (1.0 + 1e-12)).tolist():
        problems.append(
            f"leg {leg}-{leg + 1} ({h[leg]:.1f} units) is too short for arcs of radius {radius:.1f} units "
            "at its corners"
        )
    if problems:
        return RoundedCorners(None, [], problems)
    out: list[FloatArray] = [pts[:1]]
    arcs: list[tuple[int, FloatArray]] = []
    for c in np.flatnonzero(theta > 1e-9).tolist():
        v, t, th = pts[c + 1], tangent[c], theta[c]
        a, b = u1[c], u2[c]
        t1 = np.array([v[0] - t * a[0], v[1] - t * a[1], v[2] - t * grade[c]])
        t2 = np.array([v[0] + t * b[0], v[1] + t * b[1], v[2] + t * grade[c + 1]])
        side = 1.0 if cross[c] > 0 else -1.0
        normal = side * np.array([-a[1], a[0]])  # towards the centre
        centre = t1[:2] + radius * normal
        arc_len = radius * th
        # 4 samples per spacing: chords short enough that the radius measured over them (curve_shape) is r
        # within _RADIUS_SLACK (a chord δ is shorter than its arc by δ² / (24 r²) relative)
        q = np.linspace(0.0, 1.0, max(2, math.ceil(4.0 * arc_len / spacing) + 1))
        ang = side * th * q
        r0 = t1[:2] - centre
        cos, sin = np.cos(ang), np.sin(ang)
        xy = centre + np.stack([r0[0] * cos - r0[1] * sin, r0[0] * sin + r0[1] * cos], axis=1)
        # cubic Hermite in q: z(0) = t1, z(1) = t2, dz/dq = slope × arc length at both ends
        h00, h10, h01, h11 = 2 * q**3 - 3 * q**2 + 1, q**3 - 2 * q**2 + q, -2 * q**3 + 3 * q**2, q**3 - q**2
        z = h00 * t1[2] + h10 * grade[c] * arc_len + h01 * t2[2] + h11 * grade[c + 1] * arc_len
        arc = np.column_stack([xy, z])
        arc[0], arc[-1] = t1, t2
        arcs.append((c + 1, arc))
        out.append(arc)
    out.append(pts[-1:])
    curve = densify_polyline(drop_repeated_points(np.vstack(out), tol=0.0), spacing)
    return RoundedCorners(curve, arcs, [])


# ----------------------------------------------------------------------------------------------
# the verified flight path

FlightKind = Literal["smoothed", "rounded", "polyline"]


@dataclass
class FlightPath:
    """The cleaned polyline, the candidate curves, their safety and shape, and which one is offered for flight.

    ``chosen`` is the first of smoothed curve, rounded polyline and polyline that is as safe as the cleaned
    polyline and within the limits; the polyline is offered in the end regardless, and ``warnings`` then
    name each limit it breaks.
    """

    polyline: FloatArray  # dense cleaned polyline, absolute
    smoothed: FloatArray | None
    polyline_safety: CurveSafety
    smoothed_safety: CurveSafety | None
    method: str
    chosen: FlightKind
    parameter: float | None = None
    reasons: list[str] = field(default_factory=list)
    #: the least clearances the scenario asks for (see :func:`required_clearances`)
    required: dict[str, float | None] = field(default_factory=dict)
    cleaned: FloatArray | None = None  # the cleaned polyline's vertices, z above ground
    rounded: FloatArray | None = None
    rounded_safety: CurveSafety | None = None
    shape: CurveShape | None = None  # of the offered curve
    limits: FlightLimits | None = None
    warnings: list[str] = field(default_factory=list)
    time_s: float | None = None  # flight time of the offered curve at the vehicle's speed and rates
    vehicle: Vehicle | None = None
    given: int = 0  # vertices of the polyline given (the optimiser's path, or a sampling planner's own polyline)

    @property
    def points(self) -> FloatArray:
        """The offered flight path (dense, absolute)."""
        if self.chosen == "smoothed" and self.smoothed is not None:
            return self.smoothed
        if self.chosen == "rounded" and self.rounded is not None:
            return self.rounded
        return self.polyline

    @property
    def flown_safety(self) -> CurveSafety:
        """Safety of the offered curve."""
        if self.chosen == "smoothed" and self.smoothed_safety is not None:
            return self.smoothed_safety
        if self.chosen == "rounded" and self.rounded_safety is not None:
            return self.rounded_safety
        return self.polyline_safety

    def report(self) -> dict[str, Any]:
        """JSON-friendly safety report."""
        return {
            "smoothing": self.method,
            "smoothing_parameter": self.parameter,
            "flight_path": self.chosen,
            "why_polyline": self.reasons or None,
            "polyline": self.polyline_safety.to_dict(),
            "smoothed": self.smoothed_safety.to_dict() if self.smoothed_safety else None,
            "rounded": self.rounded_safety.to_dict() if self.rounded_safety else None,
            "clearance": self.clearances(),
            "warnings": self.warnings or None,
        }

    def figures(self) -> dict[str, Any]:
        """Length, flight time, curvature, climb and descent of the offered curve (result.json's ``flight``)."""
        out: dict[str, Any] = {"kind": self.chosen}
        if self.shape is not None:
            out.update(self.shape.to_dict())
        out["flight_time_s"] = self.time_s
        if self.shape is not None and self.vehicle is not None:
            # the vertical speed the steepest climb and descent ask for at cruise speed (the flight time has the
            # vehicle slow down where that exceeds its rate)
            v = self.vehicle.cruise_speed
            out["climb_rate_at_cruise_m_s"] = v * math.sin(math.radians(self.shape.max_climb_deg))
            out["descent_rate_at_cruise_m_s"] = v * math.sin(math.radians(self.shape.max_descent_deg))
        if self.limits is not None:
            out["limits"] = {
                "turn_max_deg": self.limits.turn_max_deg,
                "climb_max_deg": self.limits.climb_max_deg,
                "min_turn_radius_m": self.limits.min_turn_radius,
                "metres_per_unit": self.limits.scale,
            }
        out["warnings"] = self.warnings or None
        return out

    def clearances(self) -> dict[str, dict[str, float | None]]:
        """Achieved least clearances (to the obstacles' solids of radius R, to the ground) of the polyline and
        of the flown curve, and the ones required."""

        def pair(c: CurveSafety) -> dict[str, float | None]:
            return {
                "obstacle": c.min_obstacle_clearance if math.isfinite(c.min_obstacle_clearance) else None,
                "ground": c.min_ground_clearance if math.isfinite(c.min_ground_clearance) else None,
            }

        return {
            "polyline": pair(self.polyline_safety),
            "flown": pair(self.flown_safety),
            "required": dict(self.required),
        }


def compare_safety(
    scenario: Scenario, poly: CurveSafety, smooth: CurveSafety, what: str = "the smoothed curve"
) -> list[str]:
    """Reasons why the smoothed curve (or ``what``) is less safe than the polyline (empty: it is as safe).

    A scenario with safety margins judges the smoothed curve by them: it must keep the obstacle margin and
    the ground clearance (and maximum altitude) the polyline was planned to, and stay on the map and no
    higher than the band or the polyline. Without margins (the paper's scenarios) it must be no worse than
    the polyline in every respect, its closest approach to an obstacle included.
    """
    if scenario.safety.obstacle_margin > 0.0 or scenario.safety.along_segments:
        return _margin_reasons(scenario, poly, smooth, what)
    zmin, zmax = scenario.altitude
    reasons = []
    if smooth.collides and not poly.collides:
        reasons.append(f"{what} meets an obstacle (radius R + D)")
    if smooth.off_map > poly.off_map:
        reasons.append(f"{what} leaves the map")
    if smooth.min_ground_clearance < min(zmin, poly.min_ground_clearance) - 1e-9:
        reasons.append(
            f"{what} comes down to {smooth.min_ground_clearance:.1f} m above ground "
            f"(polyline {poly.min_ground_clearance:.1f} m, band minimum {zmin:g} m)"
        )
    if smooth.max_height_above_ground > max(zmax, poly.max_height_above_ground) + 1e-9:
        reasons.append(
            f"{what} climbs to {smooth.max_height_above_ground:.1f} m above ground "
            f"(polyline {poly.max_height_above_ground:.1f} m, band maximum {zmax:g} m)"
        )
    if smooth.min_obstacle_clearance < poly.min_obstacle_clearance - 1e-9:
        reasons.append(
            f"{what} passes {smooth.min_obstacle_clearance:.2f} m from an obstacle "
            f"(polyline {poly.min_obstacle_clearance:.2f} m)"
        )
    return reasons


def _margin_reasons(scenario: Scenario, poly: CurveSafety, smooth: CurveSafety, what: str) -> list[str]:
    """Why the smoothed curve breaks the scenario's safety margins where the polyline does not."""
    safety, reasons = scenario.safety, []
    zmax = scenario.altitude[1]
    if smooth.violates_margin and not poly.violates_margin:
        reasons.append(
            f"{what} passes {smooth.min_obstacle_clearance:.2f} m from an obstacle, inside the "
            f"UAV size + obstacle margin ({scenario.cost.uav_size:g} + {safety.obstacle_margin:g} m)"
        )
    if smooth.off_map > poly.off_map:
        reasons.append(f"{what} leaves the map")
    if smooth.below_clearance and not poly.below_clearance:
        reasons.append(
            f"{what} comes down to {smooth.min_ground_clearance:.1f} m above ground "
            f"(ground clearance {safety.ground_clearance} m, max altitude {safety.max_altitude} m)"
        )
    if smooth.max_height_above_ground > max(zmax, poly.max_height_above_ground) + _SLACK:
        reasons.append(
            f"{what} climbs to {smooth.max_height_above_ground:.1f} m above ground "
            f"(polyline {poly.max_height_above_ground:.1f} m, band maximum {zmax:g} m)"
        )
    return reasons


def flight_path(
    scenario: Scenario,
    points: FloatArray,
    method: Smoothing = "auto",
    smooth: float = 0.95,
    retries: int = 4,
    *,
    clean: bool = True,
) -> FlightPath:
    """Clean, smooth and verify the path ``points`` (start, waypoints, goal; z above ground).

    The smoothing is retried with tighter parameters until the curve is as safe as the cleaned polyline and
    within the limits (:class:`FlightLimits`); ``auto`` tries the cubic smoothing spline first, then the
    corner-hugging B-spline. Then the polyline with rounded corners; failing that, the polyline, with
    warnings. ``clean=False`` keeps the waypoints as given.
    """
    limits = FlightLimits.of(scenario)
    cleaned = clean_polyline(scenario, points) if clean else np.asarray(points, dtype=np.float64)
    poly_abs = geometry.absolute(scenario.terrain, cleaned)
    poly = densify_polyline(poly_abs)
    poly_s = curve_safety(scenario, poly)
    fp = FlightPath(
        poly, None, poly_s, None, method, "polyline", None, [], required_clearances(scenario), cleaned, limits=limits
    )
    fp.given = int(np.asarray(points).reshape(-1, 3).shape[0])
    reasons: list[str] = []
    if method == "none":
        reasons.append("smoothing disabled")
    else:
        methods: list[Smoothing] = ["csaps", "bspline"] if method == "auto" else [method]
        for kind in methods:
            for param in tighter_smoothing(smooth, retries):
                curve = smooth_polyline(poly_abs, kind, param)
                curve_s = curve_safety(scenario, curve)
                why = compare_safety(scenario, poly_s, curve_s)
                shape = None
                if not why:
                    shape = curve_shape(curve, limits.scale)
                    why = shape.breaches(limits, "the smoothed curve")
                fp.smoothed, fp.smoothed_safety, fp.method, fp.parameter = curve, curve_s, kind, param
                if not why:
                    fp.chosen, fp.shape = "smoothed", shape
                    return _finish(scenario, fp)
                reasons = why
        if _rounded(scenario, fp, poly_abs, reasons):
            return _finish(scenario, fp)
    fp.reasons = reasons
    fp.shape = curve_shape(poly, limits.scale)
    fp.warnings = corner_warnings(poly_abs, limits)
    return _finish(scenario, fp)


def _rounded(scenario: Scenario, fp: FlightPath, poly_abs: FloatArray, reasons: list[str]) -> bool:
    """Try the cleaned polyline with corners rounded at the turn radius; True (and ``fp`` set) when it holds."""
    assert fp.limits is not None
    rc = round_corners(poly_abs, fp.limits.min_turn_radius / fp.limits.scale)
    if rc.curve is None:
        reasons.append("corners cannot be rounded: " + "; ".join(rc.problems))
        return False
    rs = curve_safety(scenario, rc.curve)
    fp.rounded, fp.rounded_safety = rc.curve, rs
    # The arcs are judged by the hard constraints (margins, terrain), not by the closest approach the polyline
    # happens to have: in the paper's scenarios it often grazes R + D along a leg, and any arc cuts inside.
    why = hard_safety_reasons(scenario, fp.polyline_safety, rs, "the rounded polyline")
    if why:
        # name the corners: each arc checked on its own against margins and terrain
        for corner, arc in rc.arcs:
            bad = hard_safety_reasons(
                scenario, fp.polyline_safety, curve_safety(scenario, arc), f"the arc at corner {corner}"
            )
            reasons.extend(bad)
        if not any("corner" in r for r in reasons):
            reasons.extend(why)
        return False
    shape = curve_shape(rc.curve, fp.limits.scale)
    why = shape.breaches(fp.limits, "the rounded polyline")
    if why:
        reasons.extend(why)
        return False
    fp.chosen, fp.shape, fp.reasons = "rounded", shape, list(reasons)
    return True


def _finish(scenario: Scenario, fp: FlightPath) -> FlightPath:
    fp.vehicle = scenario.vehicle
    fp.time_s = flight_time(fp.points, scenario.vehicle, scenario.terrain.metres_per_unit)
    return fp


def corner_warnings(poly_abs: FloatArray, limits: FlightLimits) -> list[str]:
    """Each limit a polyline (absolute vertices) breaks, naming the corner or leg: sharp corners have no radius."""
    pts = drop_repeated_points(np.asarray(poly_abs, dtype=np.float64).reshape(-1, 3), tol=0.0)
    if pts.shape[0] < 2:
        return []
    d = np.diff(pts, axis=0)
    h = np.hypot(d[:, 0], d[:, 1]) * limits.scale
    slope = np.degrees(np.arctan2(np.abs(d[:, 2]), h))
    out = []
    if pts.shape[0] > 2:
        a, b = d[:-1, :2], d[1:, :2]
        turn = np.degrees(np.arctan2(np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.einsum("ij,ij->i", a, b)))
        where = [f"{c + 1} ({pts[c + 1, 0]:.0f}, {pts[c + 1, 1]:.0f})" for c in range(turn.shape[0])]
        sharp = np.flatnonzero(turn > limits.turn_max_deg + _ANGLE_SLACK)
        for c in sharp.tolist():
            out.append(f"corner {where[c]} turns {turn[c]:.0f}° (turn limit {limits.turn_max_deg:g}°)")
        bent = np.flatnonzero(turn > 1e-6)
        if bent.size and limits.min_turn_radius > 0:
            out.append(
                f"corner{'s' if bent.size > 1 else ''} {', '.join(where[c] for c in bent.tolist())}: "
                f"a sharp turn (no radius; vehicle minimum {limits.min_turn_radius:.1f} m)"
            )
    for leg in np.flatnonzero(slope > limits.climb_max_deg + _ANGLE_SLACK).tolist():
        kind = "climbs" if d[leg, 2] > 0 else "descends"
        out.append(f"leg {leg}-{leg + 1} {kind} at {slope[leg]:.0f}° (climb limit {limits.climb_max_deg:g}°)")
    return out


def required_clearances(scenario: Scenario) -> dict[str, float | None]:
    """The least distance to an obstacle's solid (R) sideways and above its top, and the least height above the
    ground, that a flight must keep (None: none)."""
    safety, any_obstacle = scenario.safety, scenario.obstacles.count + scenario.prisms.count > 0
    return {
        "obstacle": scenario.cost.uav_size + safety.obstacle_margin if any_obstacle else None,
        # the paper's solid is R + D wide but ends at the top face: above it the margin alone is kept
        "above_top": safety.obstacle_margin if any_obstacle else None,
        "ground": safety.ground_clearance,
    }
