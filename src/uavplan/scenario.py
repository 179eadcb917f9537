"""Scenarios: terrain, mission, cylinder obstacles and cost constants; the paper's nine cases and TOML files."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .errors import ScenarioError
from .geometry import Cylinders, Prisms, first_cylinder_holding, first_prism_holding
from .limits import MAX_WAYPOINTS
from .vehicle import Vehicle
from .world.terrain import Terrain, load_paper_dem, synthetic_terrain

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CostParams:
    """Constants of the flight cost (paper Eqs. 1-12, reference-code values)."""

    weights: tuple[float, float, float, float] = (5.0, 1.0, 10.0, 1.0)
    uav_size: float = 1.0
    danger_distance: float = 10.0
    turn_max_deg: float = 45.0
    climb_max_deg: float = 45.0


@dataclass(frozen=True)
class EncodingParams:
    """Bounds and axis convention of the spherical waypoint encoding.

    ``phi_axis = "x"`` measures the azimuth from the x-axis, consistent with the centre
    φ0 = atan2(dy, dx). ``"reference"`` reproduces the authors' code, which puts sin φ on x and
    cos φ on y while still centring on atan2(dy, dx), tilting the search cone off the goal.
    """

    r_max_factor: float = 4.0
    angle_range: float = math.pi / 3
    phi_axis: Literal["x", "reference"] = "x"
    #: lower bound of each step's length as a fraction of |ST| / n (0, the paper's: a waypoint may repeat the
    #: previous one, which wastes it and makes the smoothed curve loop)
    r_min_factor: float = 0.0


@dataclass(frozen=True)
class SafetyParams:
    """Hard safety constraints of a flight, beyond the paper's model (see docs/safety.md).

    ``obstacle_margin`` (m) widens every cylinder's keep-out solid of radius R + D by the margin sideways
    and above its top (and below its base). ``ground_clearance`` (m) is the least height above the ground
    along the whole path, every DEM cell each segment crosses; ``None`` checks the altitude band at the
    waypoints only, as the paper does. ``max_altitude`` (m above ground, optional) caps the path likewise.
    """

    obstacle_margin: float = 0.0
    ground_clearance: float | None = None
    max_altitude: float | None = None

    @property
    def along_segments(self) -> bool:
        """True when the terrain is checked along the segments, not only at the waypoints."""
        return self.ground_clearance is not None or self.max_altitude is not None


def prisms_to_list(prisms: Prisms) -> list[dict[str, Any]]:
    """The prisms as result.json records them: per prism its name, rings (map x, y), base, height and pad."""
    return [
        {
            "name": prisms.names[p],
            "rings": [ring.tolist() for ring in prisms.rings(p)],
            "base": float(prisms.base[p]),
            "height": float(prisms.height[p]),
            "pad": float(prisms.pad[p]),
        }
        for p in range(prisms.count)
    ]


def prisms_from_list(records: list[dict[str, Any]]) -> Prisms:
    """The prisms of :func:`prisms_to_list`'s records (checked by the reader beforehand)."""
    if not records:
        return Prisms.empty()
    return Prisms.from_footprints(
        [[np.asarray(ring, dtype=np.float64) for ring in r["rings"]] for r in records],
        np.array([float(r["base"]) for r in records]),
        np.array([float(r["height"]) for r in records]),
        names=[str(r["name"]) for r in records],
        pad=np.array([float(r.get("pad", 0.0)) for r in records]),
    )


#: The margin and ground clearance of ``default`` and TOML scenarios (the paper's keep 0 and waypoint-only checks).
DEFAULT_OBSTACLE_MARGIN = 5.0


def user_safety(altitude: tuple[float, float], **overrides: float | None) -> SafetyParams:
    """The safety of ``default`` and TOML scenarios: a 5 m margin and the band's lower bound as ground clearance."""
    values: dict[str, float | None] = {"obstacle_margin": DEFAULT_OBSTACLE_MARGIN, "ground_clearance": altitude[0]}
    values.update({k: v for k, v in overrides.items() if v is not None})
    return SafetyParams(**values)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything a path is planned and scored against."""

    name: str
    terrain: Terrain
    start: FloatArray  # (x, y, z above ground)
    goal: FloatArray
    altitude: tuple[float, float] = (100.0, 200.0)
    n_waypoints: int = 10
    obstacles: Cylinders = field(default_factory=lambda: Cylinders.from_rows([]))
    #: Extruded polygons (zones, buildings) beside the cylinders; absolute base and top like theirs.
    prisms: Prisms = field(default_factory=Prisms.empty)
    cost: CostParams = field(default_factory=CostParams)
    encoding: EncodingParams = field(default_factory=EncodingParams)
    # Where the map lies on the Earth when its DEM has no CRS: [terrain] origin = [lat, lon, alt_amsl] (georef.py).
    geo_origin: tuple[float, float, float] | None = None
    safety: SafetyParams = field(default_factory=SafetyParams)
    # Who flies the path (speed, climb and descent rates, turn radius): the flight path's limits, not the cost's.
    vehicle: Vehicle = field(default_factory=Vehicle)
    #: How a search ranks paths (the one owner of "flight mode"): ``paper`` keeps the paper's semantics (an
    #: infeasible path costs inf); ``flight`` (``default`` and TOML scenarios) ranks by Deb's feasibility rules.
    mode: Literal["paper", "flight"] = "paper"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", np.asarray(self.start, dtype=np.float64).reshape(3))
        object.__setattr__(self, "goal", np.asarray(self.goal, dtype=np.float64).reshape(3))
        object.__setattr__(self, "altitude", (float(self.altitude[0]), float(self.altitude[1])))
        self.validate()

    def validate(self) -> None:
        """Raise :class:`ScenarioError` with a one-line message for an inconsistent scenario."""
        zmin, zmax = self.altitude
        for what, values in (("start", self.start), ("goal", self.goal), ("altitude", self.altitude)):
            if not np.all(np.isfinite(values)):
                raise ScenarioError(f"{self.name}: mission.{what}: every value must be a finite number")
        if not np.all(np.isfinite(self.obstacles.rows())):
            raise ScenarioError(f"{self.name}: obstacles: every value must be a finite number")
        if not zmin < zmax:
            raise ScenarioError(f"{self.name}: mission.altitude: zmin ({zmin:g}) must be below zmax ({zmax:g})")
        if self.mode not in ("paper", "flight"):
            raise ScenarioError(f"{self.name}: mode: expected 'paper' or 'flight', got {self.mode!r}")
        if not 1 <= self.n_waypoints <= MAX_WAYPOINTS:
            raise ScenarioError(
                f"{self.name}: mission.waypoints: must be between 1 and {MAX_WAYPOINTS}, got {self.n_waypoints}"
            )
        enc = self.encoding
        if not 0.0 <= enc.r_min_factor < enc.r_max_factor:
            raise ScenarioError(
                f"{self.name}: encoding.r_min_factor: must be >= 0 and below r_max_factor ({enc.r_max_factor:g}), "
                f"got {enc.r_min_factor:g}"
            )
        obs = self.obstacles
        for what, arr in (("radius", obs.radius), ("height", obs.height)):
            neg = np.flatnonzero(arr < 0)
            if neg.size:
                raise ScenarioError(f"{self.name}: obstacles[{neg[0]}].{what}: must be >= 0, got {arr[neg[0]]:g}")
        self._validate_prisms()
        self._validate_safety()
        margin = self.safety.obstacle_margin
        for what, point in (("start", self.start), ("goal", self.goal)):
            x, y, z = (float(v) for v in point)
            if not bool(self.terrain.contains(x, y)):
                raise ScenarioError(
                    f"{self.name}: mission.{what}: ({x:g}, {y:g}) is off the map ({self.terrain.extent_text()})"
                )
            ground = float(self.terrain.height_at(x, y))
            k = self._obstacle_holding(x, y, z + ground)
            if k is not None:
                within = f" + obstacle margin {margin:g}" if margin > 0 else ""
                label = obs.name_of(k) or f"obstacles[{k}]"
                raise ScenarioError(
                    f"{self.name}: mission.{what}: ({x:g}, {y:g}, {z:g} above ground) is inside {label} "
                    f"(centre ({obs.cx[k]:g}, {obs.cy[k]:g}), radius {obs.radius[k]:g} "
                    f"+ UAV size {self.cost.uav_size:g}{within})"
                )
            p = first_prism_holding(self.keep_out_prisms(), x, y, z + ground) if self.prisms.count else None
            if p is not None:
                within = f" + obstacle margin {margin:g}" if margin > 0 else ""
                raise ScenarioError(
                    f"{self.name}: mission.{what}: ({x:g}, {y:g}, {z:g} above ground) is inside {self.prisms.names[p]} "
                    f"(footprint + UAV size {self.cost.uav_size:g}{within}, {self.prisms.base[p]:g} to "
                    f"{self.prisms.top[p]:g} m)"
                )
            clearance, ceiling = self.safety.ground_clearance, self.safety.max_altitude
            if clearance is not None and z < clearance:
                raise ScenarioError(
                    f"{self.name}: mission.{what}: {z:g} m above ground is below the ground clearance {clearance:g} m"
                )
            if ceiling is not None and z > ceiling:
                raise ScenarioError(
                    f"{self.name}: mission.{what}: {z:g} m above ground is above the maximum altitude {ceiling:g} m"
                )

    @property
    def flight_mode(self) -> bool:
        """True for a flight-mode scenario: searches rank by the feasibility rules and never give up early."""
        return self.mode == "flight"

    def _validate_prisms(self) -> None:
        """Finite vertices and limits, heights and pads >= 0, and at least 3 distinct vertices per ring (vectorised:
        a city has thousands of buildings, and every ``replace`` validates again)."""
        pr = self.prisms
        if pr.count == 0:
            return
        if len(pr.names) != pr.count:
            raise ScenarioError(f"{self.name}: prisms: {len(pr.names)} names for {pr.count} prisms")
        rings = pr.ring_start.shape[0] - 1
        ring_of_vertex = np.repeat(np.arange(rings), np.diff(pr.ring_start))
        prism_of_ring = np.repeat(np.arange(pr.count), np.diff(pr.prism_ring))
        bad_vertex = ~np.isfinite(pr.vertices).all(axis=1)
        bad = ~(np.isfinite(pr.base) & np.isfinite(pr.height) & np.isfinite(pr.pad))
        bad[prism_of_ring[ring_of_vertex[bad_vertex]]] = True
        if bad.any():
            p = int(np.flatnonzero(bad)[0])
            raise ScenarioError(f"{self.name}: {pr.names[p]}: every vertex, base and height must be a finite number")
        for what, values in (("height", pr.height), ("pad", pr.pad)):
            neg = np.flatnonzero(values < 0)
            if neg.size:
                p = int(neg[0])
                raise ScenarioError(f"{self.name}: {pr.names[p]}: {what} must be >= 0, got {values[p]:g}")
        # distinct vertices per ring, up to 3: its first vertex, the first one unlike it, and any unlike both
        sizes = np.diff(pr.ring_start)
        distinct = np.zeros(rings, dtype=np.int64)
        filled = np.flatnonzero(sizes > 0)
        if filled.size:
            starts = pr.ring_start[filled]
            index = np.arange(pr.vertices.shape[0])
            first = pr.vertices[pr.ring_start[ring_of_vertex]]
            unlike_first = (pr.vertices != first).any(axis=1)
            second_at = np.minimum.reduceat(np.where(unlike_first, index, index.shape[0]), starts)
            has_second = second_at < index.shape[0]
            second = np.zeros(rings, dtype=np.int64)
            second[filled] = np.where(has_second, second_at, starts)
            unlike_both = unlike_first & (pr.vertices != pr.vertices[second[ring_of_vertex]]).any(axis=1)
            has_third = np.logical_or.reduceat(unlike_both, starts)
            distinct[filled] = 1 + has_second.astype(np.int64) + has_third.astype(np.int64)
        few = np.flatnonzero(distinct < 3)
        if few.size:
            ring = int(few[0])
            p = int(prism_of_ring[ring])
            kind = "the exterior ring" if ring == pr.prism_ring[p] else f"hole {ring - int(pr.prism_ring[p])}"
            raise ScenarioError(
                f"{self.name}: {pr.names[p]}: {kind} needs at least 3 distinct vertices, got {int(distinct[ring])}"
            )

    def _validate_safety(self) -> None:
        s = self.safety
        for what, value in (("obstacle_margin", s.obstacle_margin), ("ground_clearance", s.ground_clearance)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ScenarioError(f"{self.name}: safety.{what}: must be a finite number >= 0, got {value:g}")
        if s.max_altitude is not None:
            low = s.ground_clearance if s.ground_clearance is not None else 0.0
            if not (math.isfinite(s.max_altitude) and s.max_altitude > low):
                raise ScenarioError(
                    f"{self.name}: safety.max_altitude: must be a finite number above {low:g}, got {s.max_altitude:g}"
                )

    def keep_out(self) -> Cylinders:
        """The solids a path must not meet: radius R + D + margin, from base - margin to top + margin.

        With margin 0 these are the paper's collision solids (R + D, base to top), bit for bit.
        """
        m = self.safety.obstacle_margin
        return self.keep_out_paper().inflated(m, m)

    def keep_out_paper(self) -> Cylinders:
        """The paper's collision solids: radius R + D from base to top (no margin)."""
        return self.obstacles.inflated(self.cost.uav_size)

    def keep_out_prisms(self) -> Prisms:
        """The prisms a path must not meet: pad grown by D + margin, the band by the margin below and above."""
        m = self.safety.obstacle_margin
        return self.prisms.inflated(self.cost.uav_size + m, m)

    def keep_out_prisms_paper(self) -> Prisms:
        """The prisms' collision solids without a margin: pad grown by D (as :meth:`keep_out_paper`)."""
        return self.prisms.inflated(self.cost.uav_size)

    def _obstacle_holding(self, x: float, y: float, z_abs: float) -> int | None:
        return first_cylinder_holding(self.keep_out(), x, y, z_abs)

    def check_plannable(self) -> None:
        """Raise :class:`ScenarioError` when no path can be planned: start and goal at one map position.

        (A scenario with start = goal still scores given segments, which the cost tests use.)
        """
        if self.planar_distance == 0.0:
            # The spherical encoding spreads waypoints along the start-goal bearing within a radius
            # proportional to |ST|: with no horizontal distance there is neither.
            sx, sy = (float(v) for v in self.start[:2])
            raise ScenarioError(
                f"{self.name}: mission.goal: start and goal are at the same map position ({sx:g}, {sy:g}); "
                "a path needs a horizontal distance between them"
            )

    @property
    def planar_distance(self) -> float:
        """Horizontal start-goal distance |ST|."""
        return float(np.hypot(*(self.goal[:2] - self.start[:2])))

    def with_waypoints(self, n: int) -> Scenario:
        """The same scenario with ``n`` interior waypoints."""
        return replace(self, n_waypoints=int(n))

    def with_encoding(self, **changes: Any) -> Scenario:
        """The same scenario with some encoding parameters changed."""
        return replace(self, encoding=replace(self.encoding, **changes))

    def to_metric(self, cell_size_m: float | None = None) -> Scenario:
        """The same mission on the same DEM cells with map x, y in metres (the real-world version of a
        scenario given in cell units): positions and radii scaled by the cell size (the DEM's own, unless
        given); altitudes, UAV size, danger distance and margins are metres already and stay."""
        if self.terrain.metric:
            return self
        terrain = self.terrain.as_metric(cell_size_m)
        o = self.obstacles

        def moved(point: FloatArray) -> FloatArray:
            x, y = terrain.from_cells(point[0], point[1])
            return np.array([float(x), float(y), point[2]])

        cx, cy = terrain.from_cells(o.cx, o.cy)
        metric_obstacles = Cylinders(cx, cy, o.base, o.radius * terrain.cell, o.height, o.names)
        pr = self.prisms
        vx, vy = terrain.from_cells(pr.vertices[:, 0], pr.vertices[:, 1])
        metric_prisms = Prisms(
            np.ascontiguousarray(np.stack([vx, vy], axis=1).reshape(-1, 2)),
            pr.ring_start, pr.prism_ring, pr.base, pr.height, pr.pad * terrain.cell, pr.names,
        )  # fmt: skip
        return replace(
            self,
            terrain=terrain,
            start=moved(self.start),
            goal=moved(self.goal),
            obstacles=metric_obstacles,
            prisms=metric_prisms,
        )

    def with_safety(self, **changes: float | None) -> Scenario:
        """The same scenario with some safety settings changed (``obstacle_margin``, ``ground_clearance``,
        ``max_altitude``); raises :class:`ScenarioError` when start or goal then violate them."""
        unknown = set(changes) - {"obstacle_margin", "ground_clearance", "max_altitude"}
        if unknown:
            raise ScenarioError(f"{self.name}: unknown safety setting(s) {', '.join(sorted(unknown))}")
        return replace(self, safety=replace(self.safety, **changes))  # type: ignore[arg-type]

    def with_vehicle(self, vehicle: Vehicle) -> Scenario:
        """The same scenario flown by another vehicle."""
        return replace(self, vehicle=vehicle)

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly summary (for result files).

        The vehicle is left out (result.json gives it apart): it does not change what a path costs, and this
        summary names a study's runs (``study.tasks.scenario_hash``).
        """
        return {
            "name": self.name,
            "terrain": self.terrain.source,
            "map_size": [self.terrain.width, self.terrain.height],
            "map_units": "m" if self.terrain.metric else "cell",
            "cell_size_m": self.terrain.cell_size_m,
            "start": self.start.tolist(),
            "goal": self.goal.tolist(),
            "altitude": list(self.altitude),
            "waypoints": self.n_waypoints,
            "obstacles": self.obstacles.rows().tolist(),
            # only written when named, so an unnamed (paper) description is what it was before names existed
            **({"obstacle_names": list(self.obstacles.names)} if any(self.obstacles.names) else {}),
            "cost": {
                "weights": list(self.cost.weights),
                "uav_size": self.cost.uav_size,
                "danger_distance": self.cost.danger_distance,
                "turn_max_deg": self.cost.turn_max_deg,
                "climb_max_deg": self.cost.climb_max_deg,
            },
            "encoding": {
                "r_max_factor": self.encoding.r_max_factor,
                "angle_range": self.encoding.angle_range,
                "phi_axis": self.encoding.phi_axis,
                "r_min_factor": self.encoding.r_min_factor,
            },
            "safety": {
                "obstacle_margin": self.safety.obstacle_margin,
                "ground_clearance": self.safety.ground_clearance,
                "max_altitude": self.safety.max_altitude,
            },
            # only written when there are prisms, so a cylinder-only description is what it was before prisms
            **({"prisms": self._describe_prisms()} if self.prisms.count else {}),
            # only flight mode is written, so a paper-mode description (and the study stores' scenario hash of it)
            # is what it was before modes existed
            **({"mode": self.mode} if self.flight_mode else {}),
        }

    def _describe_prisms(self) -> list[dict[str, Any]]:
        return prisms_to_list(self.prisms)


# --------------------------------------------------------------------------------------------
# The paper's Table 1 (start, goal as x, y, z above ground; obstacles as x, y, base, R, h).

PAPER_CASES: dict[int, dict[str, Any]] = {
    1: {
        "start": (200, 100, 150),
        "goal": (800, 800, 150),
        "obstacles": [
            (300, 200, 150, 100, 250),
            (500, 500, 150, 100, 250),
            (650, 550, 150, 100, 100),
            (80, 180, 150, 80, 100),
            (500, 700, 150, 179, 500),
            (700, 800, 150, 70, 100),
            (920, 680, 150, 120, 100),
            (500, 360, 150, 110, 500),
        ],
    },
    2: {
        "start": (250, 80, 150),
        "goal": (950, 650, 150),
        "obstacles": [
            (200, 320, 150, 100, 350),
            (430, 150, 150, 150, 350),
            (440, 520, 150, 130, 350),
            (750, 550, 150, 100, 350),
            (650, 320, 150, 90, 170),
        ],
    },
    3: {
        "start": (220, 80, 150),
        "goal": (850, 750, 150),
        "obstacles": [
            (170, 330, 150, 130, 350),
            (430, 150, 150, 130, 350),
            (300, 240, 150, 50, 200),
            (750, 640, 150, 70, 180),
            (500, 450, 150, 70, 350),
            (620, 730, 150, 100, 350),
            (880, 550, 150, 100, 350),
        ],
    },
    4: {
        "start": (220, 80, 150),
        "goal": (850, 750, 150),
        "obstacles": [
            (380, 460, 150, 80, 350),
            (720, 320, 150, 70, 350),
            (550, 390, 150, 80, 350),
            (740, 560, 150, 60, 150),
            (350, 240, 150, 60, 350),
            (540, 140, 150, 60, 350),
            (570, 620, 150, 60, 350),
        ],
    },
    5: {
        "start": (360, 100, 150),
        "goal": (850, 750, 150),
        "obstacles": [
            (300, 380, 150, 130, 350),
            (580, 190, 150, 150, 350),
            (590, 540, 150, 145, 350),
            (585, 350, 150, 80, 150),
            (800, 630, 150, 50, 150),
            (850, 550, 150, 80, 350),
        ],
    },
    6: {
        "start": (200, 100, 150),
        "goal": (850, 750, 150),
        "obstacles": [
            (400, 230, 150, 90, 350),
            (250, 310, 150, 80, 200),
            (550, 140, 150, 80, 200),
            (550, 450, 150, 80, 200),
            (360, 580, 150, 150, 350),
            (750, 350, 150, 150, 350),
            (950, 620, 150, 85, 350),
            (650, 730, 150, 120, 350),
        ],
    },
    7: {
        "start": (280, 100, 150),
        "goal": (1000, 600, 150),
        "obstacles": [
            (240, 450, 150, 135, 350),
            (450, 160, 150, 135, 350),
            (520, 400, 150, 90, 200),
            (550, 450, 150, 80, 200),
            (360, 580, 150, 150, 350),
        ],
    },
    8: {
        "start": (200, 100, 150),
        "goal": (850, 750, 150),
        "obstacles": [
            (120, 360, 150, 120, 350),
            (850, 590, 150, 110, 350),
            (350, 220, 150, 120, 350),
            (450, 590, 150, 110, 350),
            (650, 460, 150, 100, 150),
            (650, 305, 150, 150, 350),
            (650, 100, 150, 100, 350),
        ],
    },
    9: {
        "start": (220, 130, 150),
        "goal": (960, 430, 150),
        "obstacles": [
            (150, 420, 150, 100, 350),
            (760, 720, 150, 130, 350),
            (400, 220, 150, 160, 350),
            (450, 600, 150, 160, 350),
            (500, 400, 150, 100, 150),
            (800, 400, 150, 130, 350),
        ],
    },
}

# The embedded default: synthetic hills, no file needed.
DEFAULT_SYNTHETIC = {"seed": 7, "width": 400, "height": 340}
DEFAULT_CASE: dict[str, Any] = {
    "start": (30, 30, 150),
    "goal": (370, 310, 150),
    "obstacles": [
        (105, 85, 100, 45, 400),
        (200, 165, 100, 55, 400),
        (285, 250, 100, 40, 400),
        (135, 230, 100, 45, 130),
        (270, 105, 100, 50, 400),
        (330, 170, 100, 30, 400),
    ],
}


def paper_scenario(case: int, n_waypoints: int = 10, dem: str | os.PathLike[str] | None = None) -> Scenario:
    """Case 1..9 of the paper's Table 1 on ChrismasTerrain.tif."""
    if case not in PAPER_CASES:
        raise ScenarioError(f"paper:{case}: no such case (the paper has cases 1 to 9)")
    spec = PAPER_CASES[case]
    return Scenario(
        name=f"paper:{case}",
        terrain=load_paper_dem(dem),
        start=np.array(spec["start"], dtype=np.float64),
        goal=np.array(spec["goal"], dtype=np.float64),
        n_waypoints=n_waypoints,
        obstacles=Cylinders.from_rows(spec["obstacles"]),
    )


def default_scenario(n_waypoints: int = 10) -> Scenario:
    """The embedded default scenario: synthetic hills, six cylinders (one low enough to fly over)."""
    return Scenario(
        name="default",
        terrain=synthetic_terrain(**DEFAULT_SYNTHETIC),
        start=np.array(DEFAULT_CASE["start"], dtype=np.float64),
        goal=np.array(DEFAULT_CASE["goal"], dtype=np.float64),
        n_waypoints=n_waypoints,
        obstacles=Cylinders.from_rows(DEFAULT_CASE["obstacles"]),
        safety=user_safety((100.0, 200.0)),
        mode="flight",
    )


def load_scenario_file(path: str | os.PathLike[str], n_waypoints: int | None = None) -> Scenario:
    """Read and validate a TOML scenario; relative DEM paths are taken from the file's folder."""
    from .scenario_file import load_scenario_file as load  # pydantic only for TOML files

    return load(path, n_waypoints)


def with_safety_options(scenario: Scenario, margin: float | None, ground_clearance: str | None) -> Scenario:
    """The scenario with the command line's ``--margin`` (m) and ``--ground-clearance`` (m, or ``waypoints`` for
    the paper's check of the band at the waypoints only); unset options keep the scenario's values."""
    changes: dict[str, float | None] = {}
    if margin is not None:
        if not (math.isfinite(margin) and margin >= 0):
            raise ScenarioError(f"--margin must be a finite number >= 0 (metres), got {margin:g}")
        changes["obstacle_margin"] = float(margin)
    if ground_clearance is not None:
        text = ground_clearance.strip().lower()
        if text == "waypoints":
            changes["ground_clearance"] = None
        else:
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if not (math.isfinite(value) and value >= 0):
                raise ScenarioError(
                    f"--ground-clearance must be a number >= 0 (metres) or 'waypoints', got '{ground_clearance}'"
                )
            changes["ground_clearance"] = value
    return scenario.with_safety(**changes) if changes else scenario


def resolve_scenario(
    spec: str, n_waypoints: int | None = None, dem: str | os.PathLike[str] | None = None, *, metric: bool = False
) -> Scenario:
    """Load the scenario ``spec`` names: ``paper:N``, ``default`` or a TOML file (``uavplan.load_scenario``).

    ``n_waypoints`` overrides its waypoint count, ``dem`` locates the paper's DEM, ``metric`` gives a paper
    case in metres."""
    if metric and not spec.startswith("paper:"):
        raise ScenarioError(
            f"scenario '{spec}': --metric converts the paper's scenarios; give a TOML scenario its "
            "units with [terrain] cell_size"
        )
    if spec.startswith("paper:"):
        tail = spec.removeprefix("paper:")
        if not tail.isdigit():
            raise ScenarioError(f"scenario '{spec}': expected paper:1 ... paper:9")
        sc = paper_scenario(int(tail), n_waypoints if n_waypoints is not None else 10, dem)
        return sc.to_metric() if metric else sc
    if spec == "default":
        return default_scenario(n_waypoints if n_waypoints is not None else 10)
    if n_waypoints is not None and n_waypoints < 1:
        raise ScenarioError(f"--waypoints must be at least 1, got {n_waypoints}")
    return load_scenario_file(spec, n_waypoints)
