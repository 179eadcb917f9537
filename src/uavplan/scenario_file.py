"""TOML scenario files (see docs), validated with pydantic: kept apart so that the paper's scenarios load without it."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, NonNegativeFloat, model_validator

from .errors import GeoreferenceError, ScenarioError, TerrainError, UavplanError
from .geometry import Cylinders, Prisms
from .limits import MAX_WAYPOINTS
from .scenario import DEFAULT_OBSTACLE_MARGIN, CostParams, EncodingParams, SafetyParams, Scenario, user_safety
from .tomlspec import read_toml, union_tag, validate
from .vehicle import Vehicle
from .world.mission import GeoPoint
from .world.terrain import Terrain, load_dem, synthetic_terrain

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
    # The map's CRS (metres) for a DEM read through its CRS: default the file's own, or UTM for a geographic file.
    crs: str | None = None
    # What the DEM's heights are measured from (world.raster.parse_vertical_datum); default: as the file states.
    vertical_datum: str | None = None
    # Metres of DEM read around a lat/lon mission's start-goal box (default max(500 m, 20 % of their distance)).
    crop_margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> _TerrainSpec:
        if (self.dem is None) == (self.synthetic is None):
            raise ValueError("give exactly one of 'dem' or 'synthetic'")
        return self


class _GeoPoint(BaseModel):
    """A mission point on the Earth: ``{ lat = …, lon = …, agl = … }`` or with ``amsl`` instead of ``agl``."""

    model_config = _Strict
    lat: Annotated[float, Field(ge=-90, le=90)]
    lon: Annotated[float, Field(ge=-180, le=180)]
    agl: float | None = None
    amsl: float | None = None

    @model_validator(mode="after")
    def _one_height(self) -> _GeoPoint:
        if (self.agl is None) == (self.amsl is None):
            raise ValueError("give exactly one of 'agl' or 'amsl'")
        return self

    def point(self) -> GeoPoint:
        """The world.mission point of this table."""
        if self.agl is not None:
            return GeoPoint(self.lat, self.lon, self.agl, "agl")
        assert self.amsl is not None
        return GeoPoint(self.lat, self.lon, self.amsl, "amsl")


class _Mission(BaseModel):
    model_config = _Strict
    start: Point3 | _GeoPoint
    goal: Point3 | _GeoPoint
    altitude: tuple[Annotated[float, Field(ge=0)], float] = (100.0, 200.0)
    waypoints: Annotated[int, Field(ge=1, le=MAX_WAYPOINTS)] = 10

    @model_validator(mode="after")
    def _check(self) -> _Mission:
        if isinstance(self.start, _GeoPoint) != isinstance(self.goal, _GeoPoint):
            raise ValueError("start and goal must both be map points [x, y, z] or both { lat, lon, agl | amsl }")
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


class _GeoPolygon(BaseModel):
    """An extruded polygon on the Earth: ``polygon_geo = [[lon, lat], …]`` (optional ``holes_geo``) from
    ``lower_limit`` to ``upper_limit`` (m; absent: unlimited), both ``reference`` AGL or AMSL (the AGL rule)."""

    model_config = _Strict
    polygon_geo: Annotated[list[tuple[float, float]], Field(min_length=3)]
    holes_geo: list[Annotated[list[tuple[float, float]], Field(min_length=3)]] = []
    lower_limit: float = 0.0
    upper_limit: float | None = None
    reference: Literal["AGL", "AMSL"] = "AGL"
    name: str | None = None


def _obstacle_kind(value: Any) -> str:
    """Which obstacle table this is: ``geo`` when it gives ``polygon_geo``, else one in map units."""
    given = value if isinstance(value, dict) else vars(value)
    return "geo obstacle" if "polygon_geo" in given else "map obstacle"


_AnyObstacle = Annotated[
    Annotated[_Obstacle, union_tag("map obstacle")] | Annotated[_GeoPolygon, union_tag("geo obstacle")],
    Discriminator(_obstacle_kind),
]


class _SourceFile(BaseModel):
    """``[[zones]]`` / ``[[buildings]]``: a zone or OSM file, relative to the TOML's folder."""

    model_config = _Strict
    file: str
    #: buildings only: the height of a building without ``height`` or ``building:levels`` (m)
    default_height: Annotated[float, Field(gt=0)] | None = None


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
    obstacles: list[_AnyObstacle] = []
    zones: list[_SourceFile] = []
    buildings: list[_SourceFile] = []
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


def _through_crs(t: _TerrainSpec, dem: Path, geo_mission: bool) -> bool:
    """Whether the DEM is read through its CRS (world.raster) rather than as cells: a mission in lat/lon, a map
    CRS or vertical datum asked for, a VRT, or ``cell_size = "geotiff"`` on a geographic file (else degrees)."""
    if geo_mission or t.crs is not None or t.vertical_datum is not None or dem.suffix.lower() == ".vrt":
        if t.cell_size is not None and t.cell_size != "geotiff":
            raise ScenarioError(
                "terrain.cell_size: a DEM read through its CRS (lat/lon mission, crs, vertical_datum, VRT) is in "
                "its own metres; leave cell_size out"
            )
        return True
    if t.cell_size == "geotiff" and dem.suffix.lower() in (".tif", ".tiff"):
        from .world.raster import raster_info, rasterio_available

        return rasterio_available() and raster_info(dem).is_geographic
    return False


def _crs_terrain(
    t: _TerrainSpec, dem: Path, start: Point3 | _GeoPoint, goal: Point3 | _GeoPoint
) -> tuple[Terrain, Point3, Point3]:
    """The DEM read through its CRS (cropped to a lat/lon mission) and the mission's points in map metres."""
    from .world.mission import mission_terrain, point_on_map
    from .world.raster import load_raster, parse_vertical_datum

    datum = parse_vertical_datum(t.vertical_datum) if t.vertical_datum is not None else None
    if isinstance(start, _GeoPoint) and isinstance(goal, _GeoPoint):
        ends = (start.point(), goal.point())
        terrain, georef = mission_terrain(
            dem, ends, crs=t.crs, vertical_datum=datum, fill_nodata=t.fill_nodata, crop_margin=t.crop_margin
        )
        s = point_on_map(terrain, georef, ends[0], "mission.start")
        g = point_on_map(terrain, georef, ends[1], "mission.goal")
        return terrain, (float(s[0]), float(s[1]), float(s[2])), (float(g[0]), float(g[1]), float(g[2]))
    assert not isinstance(start, _GeoPoint) and not isinstance(goal, _GeoPoint)
    terrain = load_raster(dem, None, crs=t.crs, fill_nodata=t.fill_nodata, vertical_datum=datum)
    return terrain, start, goal


def _world_obstacles(
    spec: _ScenarioFile, p: Path, terrain: Terrain, origin: Any, inline: tuple[Cylinders, Prisms]
) -> tuple[Cylinders, Prisms]:
    """The inline obstacles and after them those given on the Earth: ``polygon_geo`` tables, then ``[[zones]]``
    and ``[[buildings]]`` files (the inline ones unchanged when there are none)."""
    geo = [(i, o) for i, o in enumerate(spec.obstacles) if isinstance(o, _GeoPolygon)]
    if not (geo or spec.zones or spec.buildings):
        return inline
    from .world.georef import terrain_georef
    from .world.readers import load_buildings, load_zones, osm
    from .world.readers._common import GeoZone, concat_cylinders, concat_prisms, zones_to_obstacles

    for what, sources in (("zones", spec.zones), ("buildings", spec.buildings)):
        for k, source in enumerate(sources):
            if what == "zones" and source.default_height is not None:
                raise ScenarioError(f"{p}: zones[{k}].default_height: only [[buildings]] have a default height")
    try:
        georef = terrain_georef(terrain, origin)
    except GeoreferenceError as exc:
        raise ScenarioError(f"{p}: obstacles on the Earth (polygon_geo, zones, buildings): {exc}") from exc

    def local(name: str) -> Path:
        return Path(name) if Path(name).is_absolute() else p.parent / name

    zones = [
        GeoZone(
            f"obstacles[{i}]" if o.name is None else o.name,
            rings=tuple(np.asarray(r, dtype=np.float64) for r in (o.polygon_geo, *o.holes_geo)),
            floor=o.lower_limit,
            floor_ref=o.reference,
            ceiling=o.upper_limit,
            ceiling_ref=o.reference,
        )
        for i, o in geo
    ]
    cylinders, prisms = [inline[0]], [inline[1]]
    if zones:
        c, pr = zones_to_obstacles(terrain, georef, zones, p)
        cylinders.append(c)
        prisms.append(pr)
    for source in spec.zones:
        c, pr = load_zones(terrain, georef, local(source.file))
        cylinders.append(c)
        prisms.append(pr)
    for source in spec.buildings:
        height = source.default_height if source.default_height is not None else osm.DEFAULT_BUILDING_HEIGHT_M
        prisms.append(load_buildings(terrain, georef, local(source.file), height))
    return concat_cylinders(cylinders), concat_prisms(prisms)


def load_scenario_file(path: str | os.PathLike[str], n_waypoints: int | None = None) -> Scenario:
    """Read and validate a TOML scenario; relative DEM paths are taken from the file's folder."""
    p = Path(path)
    spec = validate(_ScenarioFile, read_toml(p, ScenarioError, "scenario"), ScenarioError, str(p))
    t = spec.terrain
    m = spec.mission
    start, goal = m.start, m.goal
    if t.crop_margin is not None and not isinstance(start, _GeoPoint):
        raise ScenarioError(f"{p}: terrain.crop_margin: crops a DEM to a mission given in lat/lon; this one is not")
    if t.dem is not None:
        dem_path = Path(t.dem)
        if not dem_path.is_absolute():
            dem_path = p.parent / dem_path
        try:
            if _through_crs(t, dem_path, isinstance(start, _GeoPoint)):
                terrain, start, goal = _crs_terrain(t, dem_path, start, goal)
            else:
                terrain = load_dem(dem_path, fill_nodata=t.fill_nodata)
        except UavplanError as exc:
            raise ScenarioError(f"{p}: terrain.dem: {exc}") from exc
    else:
        assert t.synthetic is not None
        if isinstance(start, _GeoPoint) or t.crs is not None or t.vertical_datum is not None:
            raise ScenarioError(f"{p}: terrain.synthetic: a synthetic map has no CRS (lat/lon, crs, vertical_datum)")
        terrain = synthetic_terrain(t.synthetic.seed, t.synthetic.width, t.synthetic.height)
    if terrain.crop is not None and t.origin is not None:
        raise ScenarioError(f"{p}: terrain.origin: this DEM is placed by its own CRS; origin is for a DEM without one")
    if t.cell_size is not None and terrain.crop is None:
        try:
            terrain = terrain.as_metric(None if t.cell_size == "geotiff" else t.cell_size)
        except TerrainError as exc:
            raise ScenarioError(f"{p}: terrain.cell_size: {exc}") from exc
    assert not isinstance(start, _GeoPoint) and not isinstance(goal, _GeoPoint)
    inline = [(i, o) for i, o in enumerate(spec.obstacles) if isinstance(o, _Obstacle)]
    circles = [
        (i, (*o.center, o.base, o.radius, o.height)) for i, o in inline if o.center is not None and o.radius is not None
    ]
    rows = [row for _, row in circles]
    polygons = [(i, o) for i, o in inline if o.polygon is not None]
    # In a list that mixes kinds a cylinder's place among the cylinders is not its [[obstacles]] index: name it by
    # the index (only then, so that a cylinder-only scenario is described as before names existed).
    circle_names = [f"obstacles[{i}]" for i, _ in circles] if len(circles) != len(spec.obstacles) else []
    prisms = Prisms.from_footprints(
        [[o.polygon or [], *o.holes] for _, o in polygons],
        [o.base for _, o in polygons],
        [o.height for _, o in polygons],
        names=[o.name or f"obstacles[{i}]" for i, o in polygons],
    )
    cylinders, prisms = _world_obstacles(spec, p, terrain, t.origin, (Cylinders.from_rows(rows, circle_names), prisms))

    c = spec.cost
    try:
        return Scenario(
            name=spec.name or p.stem,
            terrain=terrain,
            start=np.array(start),
            goal=np.array(goal),
            altitude=spec.mission.altitude,
            n_waypoints=n_waypoints if n_waypoints is not None else spec.mission.waypoints,
            obstacles=cylinders,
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
