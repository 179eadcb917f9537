"""A plan as a mission: the verified flight path as waypoints, placed on the Earth, in a chosen altitude frame.

Which path: the one result.json verified (smoothed curve, rounded polyline or cleaned polyline). The
cleaned polyline's own vertices are the waypoints; a curve is resampled at ``spacing`` along its
length, and the straight legs between those samples are checked like any flight path (terrain band,
obstacle solids, map) by the rule that admitted the curve: as safe as the cleaned polyline. The spacing
is halved until they are. The mission carries the vehicle's cruise speed and an acceptance radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .. import geometry
from ..errors import ExportError
from ..prism_mesh import oriented_rings
from ..resultfile import PlanFile
from ..trajectory import (
    CurveSafety,
    compare_safety,
    curve_safety,
    densify_polyline,
    drop_repeated_points,
    polyline_blocks,
)
from ..vehicle import Vehicle
from ..world.georef import Georef, pymap3d_module

FloatArray = NDArray[np.float64]
AltitudeFrame = Literal["terrain", "relative", "amsl"]
ALTITUDE_FRAMES: tuple[str, ...] = ("terrain", "relative", "amsl")
DEFAULT_SPACING = 20.0
MIN_SPACING = 1.0
RING_POINTS = 64
#: acceptance radius (m) at the corners of a polyline: small, so the corners (the verified path) are flown
POLYLINE_ACCEPTANCE = 1.0


def acceptance_radius(source: str, spacing_m: float | None, vehicle: Vehicle) -> float:
    """Where a waypoint counts as reached (m): on a resampled curve half the spacing, at most the turn radius
    and at least 1 m (the vehicle moves on before it would turn back to a passed point); at a polyline's
    corners :data:`POLYLINE_ACCEPTANCE`."""
    if source == "polyline" or spacing_m is None:
        return POLYLINE_ACCEPTANCE
    return max(1.0, min(spacing_m / 2.0, vehicle.min_turn_radius))


@dataclass(frozen=True)
class ObstacleZone:
    """One cylinder on the Earth: centre, radius R + D (metres), base and top AMSL, a polygon ring."""

    index: int
    lat: float
    lon: float
    radius_m: float  # R + D + margin: the plan's keep-out radius
    base_amsl: float
    top_amsl: float
    height: float
    ring: FloatArray  # (RING_POINTS + 1, 2) lat, lon, closed, counter-clockwise on the map of the Earth
    flown_over: bool  # the path passes horizontally within R + D (above the top): no 2-D exclusion fence
    name: str | None = None  # the zone's name, when the scenario names its cylinders

    @property
    def label(self) -> str:
        """How messages and exports call it: its name, else "obstacle <index>"."""
        return self.name or f"obstacle {self.index}"


@dataclass(frozen=True)
class PrismZone:
    """One prism on the Earth: its footprint's rings (lat, lon), limits AMSL, and whether the path flies over it.

    The rings are the footprint itself (not grown by the UAV size or the margin: a polygon has no exact grown
    outline with straight edges), the exterior counter-clockwise and the holes clockwise on the Earth (GeoJSON's
    rule), each closed.
    """

    index: int
    name: str
    rings: list[FloatArray]  # each (n + 1, 2) lat, lon, closed
    base_amsl: float  # the lower limit
    top_amsl: float  # the upper limit
    height: float
    pad_m: float  # how far the solid reaches beyond the footprint (0 for a zone's or building's own footprint)
    flown_over: bool  # the path passes horizontally within pad + D + margin of the footprint: no 2-D fence

    @property
    def exterior(self) -> FloatArray:
        """The exterior ring (lat, lon), closed."""
        return self.rings[0]


@dataclass(frozen=True)
class Mission:
    """Waypoints (takeoff point first, goal last) with map, geodetic and frame altitudes, and the obstacles."""

    name: str
    points: FloatArray  # (n, 3) map x, y, absolute altitude
    above_ground: FloatArray  # (n,) height above the DEM
    lat: FloatArray
    lon: FloatArray
    amsl: FloatArray
    frame: AltitudeFrame
    home: tuple[float, float, float]  # lat, lon, AMSL of the ground under the start
    obstacles: list[ObstacleZone]
    source: str  # "smoothed", "rounded" (the cleaned polyline with arcs at its corners) or "polyline"
    spacing: float | None  # the resampling spacing used for a curve
    georef: str
    safety: CurveSafety  # of the exported legs, densely sampled
    notes: list[str] = field(default_factory=list)
    speed: float = Vehicle.cruise_speed  # m/s, written as MAV_CMD_DO_CHANGE_SPEED
    acceptance_radius: float = POLYLINE_ACCEPTANCE  # m, NAV_WAYPOINT param2
    prisms: list[PrismZone] = field(default_factory=list)  # the scenario's prisms (zones, buildings)

    @property
    def altitude(self) -> FloatArray:
        """Altitudes in the mission's frame."""
        if self.frame == "terrain":
            return self.above_ground
        if self.frame == "relative":
            return self.amsl - self.home[2]
        return self.amsl


def check_frame(frame: str) -> AltitudeFrame:
    """An altitude frame name, or :class:`ExportError` listing the frames."""
    if frame not in ALTITUDE_FRAMES:
        raise ExportError(f"unknown altitude frame '{frame}'; expected one of {', '.join(ALTITUDE_FRAMES)}")
    return frame  # type: ignore[return-value]


def check_spacing(spacing: float) -> float:
    """A resampling spacing: a finite number of at least :data:`MIN_SPACING` map units."""
    if not (isinstance(spacing, int | float) and math.isfinite(spacing) and spacing >= MIN_SPACING):
        raise ExportError(f"--spacing must be a finite number >= {MIN_SPACING:g}, got {spacing}")
    return float(spacing)


def resample_curve(curve: FloatArray, spacing: float) -> FloatArray:
    """Points on a dense curve at equal arc length, at most ``spacing`` apart; its first and last points kept."""
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    count = max(1, math.ceil(s[-1] / spacing))
    targets = np.linspace(0.0, s[-1], count + 1)
    out = np.stack([np.interp(targets, s, curve[:, k]) for k in range(3)], axis=1)
    out[0], out[-1] = curve[0], curve[-1]
    return out


def _legs_safety(plan: PlanFile, points: FloatArray) -> CurveSafety:
    return curve_safety(plan.scenario, densify_polyline(points))


def mission_points(plan: PlanFile, spacing: float = DEFAULT_SPACING) -> tuple[FloatArray, str, float | None, list[str]]:
    """The waypoints to fly (absolute altitude), which path they come from, the spacing used, notes."""
    if not plan.feasible:
        raise ExportError(f"{plan.path}: the plan is infeasible (no collision-free path was found); nothing to export")
    notes: list[str] = []
    choice = plan.flight_choice
    if choice not in ("smoothed", "rounded"):
        pts = drop_repeated_points(plan.cleaned_abs, tol=1e-9)
        warnings = (plan.doc.get("safety") or {}).get("warnings") or []
        notes.extend(f"the polyline breaks a limit: {w}" for w in warnings)
        return pts, "polyline", None, notes
    curve = plan.flight_path
    # The legs must meet the standard the curve itself was admitted by: as safe as the cleaned polyline.
    reference = _legs_safety(plan, plan.cleaned_abs)
    what = "the smoothed curve" if choice == "smoothed" else "the rounded polyline"
    step = check_spacing(spacing)
    while True:
        pts = resample_curve(curve, step)
        reasons = compare_safety(plan.scenario, reference, _legs_safety(plan, pts), f"{what}'s waypoints")
        if not reasons:
            break
        if step <= MIN_SPACING:
            raise ExportError(
                f"{plan.path}: {what}'s waypoints at {step:g} spacing are less safe than the polyline: "
                + "; ".join(reasons)
            )
        step = max(MIN_SPACING, step / 2.0)
    if step < spacing:
        notes.append(f"spacing reduced from {spacing:g} to {step:g} so the straight legs are as safe as the polyline")
    return pts, choice, step, notes


def _zones(plan: PlanFile, georef: Georef, legs: FloatArray) -> list[ObstacleZone]:
    pymap3d = pymap3d_module()
    o = plan.scenario.obstacles
    inflate = plan.scenario.cost.uav_size + plan.scenario.safety.obstacle_margin  # the plan's own keep-out radius
    theta = np.linspace(0.0, 2.0 * math.pi, RING_POINTS + 1)
    zones = []
    for k in range(o.count):
        r = float(o.radius[k] + inflate)
        cx, cy = float(o.cx[k]), float(o.cy[k])
        lat_c, lon_c, base = (float(v) for v in georef.to_geodetic(cx, cy, float(o.base[k])))
        # Map +y is south: east, then north (-y), then west is counter-clockwise on the Earth (GeoJSON's rule).
        ring_lat, ring_lon, _ = georef.to_geodetic(cx + r * np.cos(theta), cy - r * np.sin(theta), np.zeros_like(theta))
        ring_lat[-1], ring_lon[-1] = ring_lat[0], ring_lon[0]
        east, north, _ = pymap3d.geodetic2enu(ring_lat, ring_lon, 0.0 * ring_lat, lat_c, lon_c, 0.0)
        horizontal = np.hypot(legs[:, 0] - cx, legs[:, 1] - cy)
        zones.append(
            ObstacleZone(
                index=k,
                lat=lat_c,
                lon=lon_c,
                radius_m=float(np.mean(np.hypot(east[:-1], north[:-1]))),
                base_amsl=base,
                top_amsl=base + float(o.height[k]),
                height=float(o.height[k]),
                ring=np.stack([ring_lat, ring_lon], axis=1),
                flown_over=bool((horizontal <= r).any()),
                name=o.name_of(k),
            )
        )
    return zones


def _prism_zones(plan: PlanFile, georef: Georef, legs: FloatArray) -> list[PrismZone]:
    """The scenario's prisms on the Earth, each marked flown over when a leg passes horizontally within its keep-out
    reach (pad + D + margin) of the footprint: a 2-D exclusion polygon would forbid the path there."""
    sc = plan.scenario
    pr = sc.prisms
    if not pr.count:
        return []
    reach = sc.cost.uav_size + sc.safety.obstacle_margin
    # The horizontal distance from each leg to each footprint: the legs and the prisms laid flat at altitude 0,
    # so that every leg is in every prism's band (exact between the samples, unlike a test at the samples);
    # block by block, against the prisms within the reach of each block.
    flat = replace(pr, base=np.zeros(pr.count), height=np.zeros(pr.count))
    over = np.zeros(pr.count, dtype=bool)
    for block, idx in polyline_blocks(flat, np.column_stack([legs[:, :2], np.zeros(legs.shape[0])]), reach):
        if idx.size:
            near = flat.subset(idx)
            _, distance = geometry.segment_prism_approach(near, block[:-1], block[1:])
            over[idx] |= (distance <= near.pad + reach).any(axis=0)
    zones = []
    for p in range(pr.count):
        rings = []
        # Map +y is south: a ring counter-clockwise on the map is clockwise on the Earth, so each is reversed.
        for ring in oriented_rings(pr, p):
            earth = np.vstack([ring[::-1], ring[-1:]])
            lat, lon, _ = georef.to_geodetic(earth[:, 0], earth[:, 1], np.zeros(earth.shape[0]))
            rings.append(np.stack([lat, lon], axis=1))
        x0, y0 = pr.vertices[pr.ring_start[pr.prism_ring[p]]]
        base = float(georef.to_geodetic(x0, y0, float(pr.base[p]))[2])
        zones.append(
            PrismZone(
                index=p,
                name=pr.names[p],
                rings=rings,
                base_amsl=base,
                top_amsl=base + float(pr.height[p]),
                height=float(pr.height[p]),
                pad_m=float(pr.pad[p]) * sc.terrain.metres_per_unit,
                flown_over=bool(over[p]),
            )
        )
    return zones


def build_mission(
    plan: PlanFile,
    georef: Georef,
    frame: str = "amsl",
    spacing: float = DEFAULT_SPACING,
    vehicle: Vehicle | None = None,
) -> Mission:
    """The mission of a plan: waypoints on the Earth in ``frame``, the obstacles as zones, flown by ``vehicle``
    (default: the plan's)."""
    flyer = plan.scenario.vehicle if vehicle is None else vehicle
    chosen = check_frame(frame)
    check_spacing(spacing)
    pts, source, step, notes = mission_points(plan, spacing)
    terrain = plan.scenario.terrain
    if source == "polyline":
        # The planner's own heights above ground at its waypoints, exactly as result.json has them.
        rel = drop_repeated_points(plan.cleaned, tol=1e-9)
        above = rel[:, 2] if rel.shape == pts.shape else pts[:, 2] - terrain.height_at(pts[:, 0], pts[:, 1])
    else:
        above = pts[:, 2] - terrain.height_at(pts[:, 0], pts[:, 1])
    lat, lon, amsl = georef.to_geodetic(pts[:, 0], pts[:, 1], pts[:, 2])
    ground = float(terrain.height_at(pts[0, 0], pts[0, 1]))
    home_lat, home_lon, home_amsl = (float(v) for v in georef.to_geodetic(pts[0, 0], pts[0, 1], ground))
    legs = densify_polyline(pts)
    zones = _zones(plan, georef, legs)
    over = [z.name or str(z.index) for z in zones if z.flown_over]
    if over:
        notes.append(
            "obstacles flown over (not fenced, a 2-D exclusion circle would forbid the path): " + ", ".join(over)
        )
    prism_zones = _prism_zones(plan, georef, legs)
    over_prisms = [z.name for z in prism_zones if z.flown_over]
    if over_prisms:
        notes.append(
            "prisms flown over or passed close by (not fenced, a 2-D exclusion polygon would forbid the path): "
            + ", ".join(over_prisms)
        )
    return Mission(
        name=f"{plan.scenario.name} {plan.doc.get('algorithm', '')}".strip(),
        points=pts,
        above_ground=np.asarray(above, dtype=np.float64),
        lat=lat,
        lon=lon,
        amsl=amsl,
        frame=chosen,
        home=(home_lat, home_lon, home_amsl),
        obstacles=zones,
        source=source,
        spacing=step,
        georef=georef.describe(),
        safety=curve_safety(plan.scenario, legs),
        notes=notes,
        speed=flyer.cruise_speed,
        acceptance_radius=acceptance_radius(
            source, None if step is None else step * plan.scenario.terrain.metres_per_unit, flyer
        ),
        prisms=prism_zones,
    )


__all__ = [
    "ALTITUDE_FRAMES",
    "DEFAULT_SPACING",
    "POLYLINE_ACCEPTANCE",
    "Mission",
    "ObstacleZone",
    "PrismZone",
    "acceptance_radius",
    "build_mission",
    "check_frame",
    "check_spacing",
    "mission_points",
    "resample_curve",
]
