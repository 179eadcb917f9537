"""TOML scenario files (see docs), validated with pydantic: kept apart so that the paper's scenarios load without it."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, NonNegativeFloat, model_validator

from .errors import ScenarioError, TerrainError
from .geometry import Cylinders, Prisms
from .limits import MAX_WAYPOINTS
from .scenario import DEFAULT_OBSTACLE_MARGIN, CostParams, EncodingParams, SafetyParams, Scenario, user_safety
from .tomlspec import read_toml, validate
from .vehicle import Vehicle
from .world.terrain import load_dem, synthetic_terrain

_Strict = ConfigDict(extra="forbid", allow_inf_nan=False)
Point3 = tuple[float, float, float]


class _Synthetic(BaseModel):
    model_config = _Strict
    seed: Annotated[int, Field(ge=0)] = 0
    width: Annotated[int, Field(ge=2)] = 400
    height: Annotated[int, Field(ge=2)] = 340


class _TerrainSpec(BaseModel):
    model_config = _Strict
    dem: str | None = None
    synthetic: _Synthetic | None = None
    fill_nodata: bool = False
    origin: tuple[Annotated[float, Field(ge=-90, le=90)], Annotated[float, Field(ge=-180, le=180)], float] | None = (
        None  # latitude, longitude of the map's origin corner; AMSL altitude of the map's height 0
    )
    # metres per cell (map x, y then in metres), or "geotiff": the GeoTIFF's own ModelPixelScale
    cell_size: Annotated[float, Field(gt=0)] | Literal["geotiff"] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> _TerrainSpec:
        if (self.dem is None) == (self.synthetic is None):
            raise ValueError("give exactly one of 'dem' or 'synthetic'")
        return self


class _Mission(BaseModel):
    model_config = _Strict
    start: Point3
    goal: Point3
    altitude: tuple[Annotated[float, Field(ge=0)], float] = (100.0, 200.0)
    waypoints: Annotated[int, Field(ge=1, le=MAX_WAYPOINTS)] = 10

    @model_validator(mode="after")
    def _check(self) -> _Mission:
        if self.altitude[0] >= self.altitude[1]:
            raise ValueError(f"altitude: zmin ({self.altitude[0]:g}) must be below zmax ({self.altitude[1]:g})")
        return self


class _Obstacle(BaseModel):
    """A cylinder (``center``, ``radius``) or an extruded polygon (``polygon``, optional ``holes`` and ``name``),
    both between an absolute ``base`` and ``base + height`` in map units."""

    model_config = _Strict
    center: tuple[float, float] | None = None
    radius: Annotated[float, Field(ge=0)] | None = None
    polygon: Annotated[list[tuple[float, float]], Field(min_length=3)] | None = None
    holes: list[Annotated[list[tuple[float, float]], Field(min_length=3)]] = []
    name: str | None = None
    base: float
    height: Annotated[float, Field(ge=0)]

    @model_validator(mode="after")
    def _one_kind(self) -> _Obstacle:
        if self.polygon is None:
            for key in ("center", "radius"):
                if getattr(self, key) is None:
                    raise ValueError(f"a cylinder needs '{key}' (or give 'polygon' for an extruded polygon)")
            if self.holes or self.name is not None:
                raise ValueError("'holes' and 'name' belong to a polygon obstacle: give 'polygon'")
        elif self.center is not None or self.radius is not None:
            raise ValueError("give 'polygon' (a prism) or 'center' and 'radius' (a cylinder), not both")
        return self


class _Cost(BaseModel):
    model_config = _Strict
    weights: tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat, NonNegativeFloat] = (5.0, 1.0, 10.0, 1.0)
    uav_size: Annotated[float, Field(ge=0)] = 1.0
    danger_distance: Annotated[float, Field(ge=0)] = 10.0
    turn_max_deg: Annotated[float, Field(ge=0, le=180)] = 45.0
    climb_max_deg: Annotated[float, Field(ge=0, le=180)] = 45.0


class _Encoding(BaseModel):
    model_config = _Strict
    r_max_factor: Annotated[float, Field(gt=0)] = 4.0
    r_min_factor: Annotated[float, Field(ge=0)] = 0.0
    angle_range: Annotated[float, Field(gt=0, le=math.pi)] = math.pi / 3
    phi_axis: Literal["x", "reference"] = "x"


class _Safety(BaseModel):
    model_config = _Strict
    obstacle_margin: Annotated[float, Field(ge=0)] = DEFAULT_OBSTACLE_MARGIN
    # None: the band's lower bound; "waypoints": the paper's check of the band at the waypoints only
    ground_clearance: Annotated[float, Field(ge=0)] | Literal["waypoints"] | None = None
    max_altitude: Annotated[float, Field(gt=0)] | None = None


class _Vehicle(BaseModel):
    model_config = _Strict
    cruise_speed: Annotated[float, Field(gt=0)] = Vehicle.cruise_speed
    climb_rate: Annotated[float, Field(gt=0)] = Vehicle.climb_rate
    descent_rate: Annotated[float, Field(gt=0)] = Vehicle.descent_rate
    turn_radius: Annotated[float, Field(ge=0)] | None = None
    bank_angle: Annotated[float, Field(gt=0, lt=90)] | None = None

    @model_validator(mode="after")
    def _one_turn(self) -> _Vehicle:
        if self.turn_radius is not None and self.bank_angle is not None:
            raise ValueError("give turn_radius or bank_angle, not both")
        return self

    def vehicle(self) -> Vehicle:
        """The vehicle of this table."""
        bank = Vehicle.bank_angle_deg if self.bank_angle is None else self.bank_angle
        return Vehicle(self.cruise_speed, self.climb_rate, self.descent_rate, self.turn_radius, bank)


class _ScenarioFile(BaseModel):
    model_config = _Strict
    name: str | None = None
    terrain: _TerrainSpec
    mission: _Mission
    obstacles: list[_Obstacle] = []
    cost: _Cost = _Cost()
    encoding: _Encoding = _Encoding()
    safety: _Safety = _Safety()
    vehicle: _Vehicle = _Vehicle()


def _safety_of(spec: _Safety, altitude: tuple[float, float]) -> SafetyParams:
    """The [safety] table with the defaults of user scenarios filled in."""
    if spec.ground_clearance == "waypoints":
        return SafetyParams(spec.obstacle_margin, None, spec.max_altitude)
    return user_safety(
        altitude,
        obstacle_margin=spec.obstacle_margin,
        ground_clearance=spec.ground_clearance,
        max_altitude=spec.max_altitude,
    )


def load_scenario_file(path: str | os.PathLike[str], n_waypoints: int | None = None) -> Scenario:
    """Read and validate a TOML scenario; relative DEM paths are taken from the file's folder."""
    p = Path(path)
    spec = validate(_ScenarioFile, read_toml(p, ScenarioError, "scenario"), ScenarioError, str(p))
    t = spec.terrain
    if t.dem is not None:
        dem_path = Path(t.dem)
        if not dem_path.is_absolute():
            dem_path = p.parent / dem_path
        try:
            terrain = load_dem(dem_path, fill_nodata=t.fill_nodata)
        except TerrainError as exc:
            raise ScenarioError(f"{p}: terrain.dem: {exc}") from exc
    else:
        assert t.synthetic is not None
        terrain = synthetic_terrain(t.synthetic.seed, t.synthetic.width, t.synthetic.height)
    if t.cell_size is not None:
        try:
            terrain = terrain.as_metric(None if t.cell_size == "geotiff" else t.cell_size)
        except TerrainError as exc:
            raise ScenarioError(f"{p}: terrain.cell_size: {exc}") from exc
    rows = [
        (*o.center, o.base, o.radius, o.height) for o in spec.obstacles if o.center is not None and o.radius is not None
    ]
    polygons = [(i, o) for i, o in enumerate(spec.obstacles) if o.polygon is not None]
    prisms = Prisms.from_footprints(
        [[o.polygon or [], *o.holes] for _, o in polygons],
        [o.base for _, o in polygons],
        [o.height for _, o in polygons],
        names=[o.name or f"obstacles[{i}]" for i, o in polygons],
    )
    c = spec.cost
    try:
        return Scenario(
            name=spec.name or p.stem,
            terrain=terrain,
            start=np.array(spec.mission.start),
            goal=np.array(spec.mission.goal),
            altitude=spec.mission.altitude,
            n_waypoints=n_waypoints if n_waypoints is not None else spec.mission.waypoints,
            obstacles=Cylinders.from_rows(rows),
            prisms=prisms,
            cost=CostParams(c.weights, c.uav_size, c.danger_distance, c.turn_max_deg, c.climb_max_deg),
            encoding=EncodingParams(**spec.encoding.model_dump()),
            geo_origin=t.origin,
            safety=_safety_of(spec.safety, spec.mission.altitude),
            vehicle=spec.vehicle.vehicle(),
            mode="flight",
        )
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {str(exc).split(': ', 1)[-1]}") from exc
