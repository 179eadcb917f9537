"""Reading a plan's result.json back: its scenario (DEM reloaded and checked), waypoints and verified flight path."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from .errors import ExportError, TerrainError, UavplanError
from .files import require_input_file
from .limits import MAX_ALTITUDE_M
from .scenario import (
    CostParams,
    Cylinders,
    EncodingParams,
    SafetyParams,
    Scenario,
    prisms_from_list,
    resolve_scenario,
)
from .tomlspec import format_validation_error
from .vehicle import Vehicle
from .world.georef import elevation_sha256
from .world.terrain import Terrain, load_dem, synthetic_terrain

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlanFile:
    """A result.json read back, with the scenario it was planned on."""

    path: Path
    doc: dict[str, Any]
    scenario: Scenario

    @property
    def label(self) -> str:
        """``algorithm · scenario · cost`` for legends and messages."""
        cost = self.doc.get("cost")
        what = f"cost {cost:.1f}" if isinstance(cost, int | float) else "infeasible"
        return f"{self.doc.get('algorithm', '?')} · {self.scenario.name} · {what}"

    @property
    def feasible(self) -> bool:
        """The optimiser's verdict (finite cost, no collision)."""
        return bool(self.doc.get("feasible")) and self.doc.get("cost") is not None

    @property
    def waypoints(self) -> FloatArray:
        """Start, waypoints, goal; z above ground (the planner's own)."""
        return np.asarray(self.doc["path"], dtype=np.float64).reshape(-1, 3)

    @property
    def waypoints_abs(self) -> FloatArray:
        """The waypoint polyline in absolute altitude."""
        return np.asarray(self.doc["path_abs"], dtype=np.float64).reshape(-1, 3)

    @property
    def flight_choice(self) -> str:
        """``smoothed``, ``rounded`` or ``polyline``: the curve result.json says is safe to fly."""
        return str((self.doc.get("safety") or {}).get("flight_path", "polyline"))

    @property
    def cleaned_abs(self) -> FloatArray:
        """The cleaned polyline the flight path is built from, absolute (older files: the waypoint polyline)."""
        cleaned = self.doc.get("cleaned_path_abs")
        if cleaned is None:
            return self.waypoints_abs
        return np.asarray(cleaned, dtype=np.float64).reshape(-1, 3)

    @property
    def cleaned(self) -> FloatArray:
        """The cleaned polyline, z above ground (older files: the waypoints)."""
        cleaned = self.doc.get("cleaned_path")
        if cleaned is None:
            return self.waypoints
        return np.asarray(cleaned, dtype=np.float64).reshape(-1, 3)

    @property
    def flight_path(self) -> FloatArray:
        """The verified flight path, dense (<= 1 unit between samples), absolute altitude."""
        return np.asarray(self.doc["flight_path"], dtype=np.float64).reshape(-1, 3)


# What export, view and fly read from a result.json, checked as strictly as a scenario file before any of it
# is used (a NaN coordinate once reached an int conversion). Keys nobody reads back are let through.
# Strict scalars (no "3" for 3.0, no true for 1; an int is a float), lax containers (a JSON list is a tuple).
Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Count = Annotated[int, Field(strict=True)]
Flag = Annotated[bool, Field(strict=True)]
Altitude = Annotated[Finite, Field(ge=-MAX_ALTITUDE_M, le=MAX_ALTITUDE_M)]
Point = tuple[Finite, Finite, Altitude]  # x, y (checked on the map once it is known), altitude
Points = Annotated[list[Point], Field(min_length=2)]


class _Block(BaseModel):
    """A block of result.json: its scalars strict (above), its containers lax, keys not read back allowed."""

    model_config = ConfigDict(extra="allow", strict=False)


class _SyntheticSpec(_Block):
    seed: Annotated[Count, Field(ge=0)]
    width: Annotated[Count, Field(ge=2)]
    height: Annotated[Count, Field(ge=2)]


class _MapGridSpec(_Block):
    cells_per_unit: Annotated[Finite, Field(gt=0)] = 1.0
    first_centre: Finite = 1.0


class _RasterSpec(_Block):
    crs: str
    tiepoint: tuple[Finite, Finite, Finite, Finite]
    pixel_scale: tuple[Annotated[Finite, Field(gt=0)], Annotated[Finite, Field(gt=0)]]
    pixel_is_point: Flag = False


class _DatumSpec(_Block):
    name: str
    kind: Literal["geoid", "ellipsoid"] = "geoid"
    stated_by: Literal["file", "scenario", "default"] = "default"


class _CropSpec(_Block):
    path: str
    window: tuple[Annotated[Count, Field(ge=0)], Annotated[Count, Field(ge=0)], Count, Count]
    crs: str
    transform: tuple[Finite, Finite, Finite, Finite, Finite, Finite]
    shape: tuple[Annotated[Count, Field(ge=2)], Annotated[Count, Field(ge=2)]]
    warped: Flag
    fill_nodata: Flag = False
    vertical_datum: _DatumSpec | None = None


class _TerrainRecordSpec(_Block):
    dem: str | None = None
    synthetic: _SyntheticSpec | None = None
    elevation_sha256: str | None = None
    cell_size_m: Annotated[Finite, Field(gt=0)] | None = None
    map_grid: _MapGridSpec | None = None
    raster: _RasterSpec | None = None
    origin: Point | None = None
    crop: _CropSpec | None = None
    vertical_datum: _DatumSpec | None = None


class _CostSpec(_Block):
    weights: tuple[Finite, Finite, Finite, Finite]
    uav_size: Finite
    danger_distance: Finite
    turn_max_deg: Finite
    climb_max_deg: Finite


class _EncodingSpec(_Block):
    r_max_factor: Finite
    angle_range: Finite
    phi_axis: Literal["x", "reference"]
    r_min_factor: Finite = 0.0


class _SafetySpec(_Block):
    obstacle_margin: Finite = 0.0
    ground_clearance: Finite | None = None
    max_altitude: Finite | None = None


Vertex = tuple[Finite, Finite]
Ring = Annotated[list[Vertex], Field(min_length=3)]


class _PrismSpec(_Block):
    name: str
    rings: Annotated[list[Ring], Field(min_length=1)]  # exterior first, then holes; map x, y
    base: Altitude
    height: Annotated[Finite, Field(ge=0, le=2 * MAX_ALTITUDE_M)]
    pad: Annotated[Finite, Field(ge=0)] = 0.0


class _ScenarioSpec(_Block):
    name: str
    map_size: tuple[Count, Count] | None = None  # columns, rows of the DEM
    map_units: Literal["m", "cell"] = "cell"
    cell_size_m: Annotated[Finite, Field(gt=0)] | None = None
    start: Point
    goal: Point
    altitude: tuple[Finite, Finite]
    waypoints: Annotated[Count, Field(ge=1)]
    obstacles: list[tuple[Finite, Finite, Finite, Finite, Finite]] = []
    obstacle_names: list[str] = []  # only written when the cylinders are named (zones)
    prisms: list[_PrismSpec] = []  # absent in files written before prisms existed
    cost: _CostSpec
    encoding: _EncodingSpec
    safety: _SafetySpec | None = None
    mode: Literal["paper", "flight"] = "paper"

    @model_validator(mode="after")
    def _one_name_per_cylinder(self) -> _ScenarioSpec:
        if self.obstacle_names and len(self.obstacle_names) != len(self.obstacles):
            raise ValueError(f"obstacle_names: {len(self.obstacle_names)} names for {len(self.obstacles)} obstacles")
        return self


class _PlanSafetySpec(_Block):
    flight_path: Literal["smoothed", "rounded", "polyline"] = "polyline"
    warnings: list[str] | None = None  # the limits the polyline breaks, quoted in the export's notes


Positive = Annotated[Finite, Field(gt=0)]


class _VehicleSpec(_Block):
    cruise_speed: Positive = 10.0
    climb_rate: Positive = 3.0
    descent_rate: Positive = 2.0
    turn_radius: Annotated[Finite, Field(ge=0)] | None = None
    bank_angle_deg: Annotated[Finite, Field(gt=0, lt=90)] = 30.0


class _ResultSpec(_Block):
    scenario: _ScenarioSpec
    terrain_record: _TerrainRecordSpec | None = None
    algorithm: str = "?"
    cost: Finite | None = None
    feasible: Flag = False
    path: Points
    path_abs: Points
    flight_path: Points
    cleaned_path: Points | None = None
    cleaned_path_abs: Points | None = None
    safety: _PlanSafetySpec | None = None
    vehicle: _VehicleSpec | None = None


def planned_scenario(path: str | os.PathLike[str]) -> Scenario | None:
    """The scenario a result.json was planned on, or None for a bare path file (only a ``flight_path``)."""
    p = require_input_file(path, "result file", ExportError)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ExportError(f"{p} is not a result.json: {' '.join(str(exc).split())}") from None
    if not isinstance(doc, dict) or "scenario" not in doc:
        return None
    return read_plan_file(p).scenario


def read_plan_file(path: str | os.PathLike[str]) -> PlanFile:
    """Read a result.json written by ``uavplan plan`` and rebuild its scenario; :class:`ExportError` if it cannot."""
    p = require_input_file(path, "result file", ExportError)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ExportError(f"{p} is not a result.json: {' '.join(str(exc).split())}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("scenario"), dict) or "path_abs" not in doc:
        raise ExportError(f"{p} is not a result.json written by 'uavplan plan' (no scenario or path)")
    try:
        _ResultSpec.model_validate(doc)
    except ValidationError as exc:
        raise ExportError(f"{p}: {format_validation_error(exc)}") from None
    synthetic, size = (doc.get("terrain_record") or {}).get("synthetic"), doc["scenario"].get("map_size")
    if synthetic and size is not None and [synthetic["width"], synthetic["height"]] != list(size):
        # Refused before the terrain is made: a damaged size could ask for a 50-million-cell map first.
        raise ExportError(f"{p}: terrain_record.synthetic is not the scenario's map_size {list(size)}")
    n = int(doc["scenario"]["waypoints"])
    if len(doc["path"]) != n + 2 or len(doc["path_abs"]) != n + 2:
        raise ExportError(f"{p}: path and path_abs must hold start, {n} waypoints and goal ({n + 2} points)")
    try:
        scenario = _scenario_of(doc)
    except (KeyError, TypeError, ValueError) as exc:
        raise ExportError(f"{p}: malformed scenario block ({type(exc).__name__}: {exc})") from None
    for key in ("path", "path_abs", "flight_path", "cleaned_path", "cleaned_path_abs"):
        if doc.get(key) is None:
            continue
        pts = np.asarray(doc[key], dtype=np.float64)
        scenario.terrain.check_on_map(pts[:, 0], pts[:, 1], what=f"{p}: {key} point")
    return PlanFile(p, doc, scenario)


_POINTS = TypeAdapter(dict[str, Points])


def checked_points(value: object, key: str, source: str, error: type[UavplanError] = ExportError) -> FloatArray:
    """A result.json point list (``flight_path``, ``path_abs``, ``path``) as an (M, 3) array of finite floats,
    at least two points; ``error`` naming ``source``, ``key`` and each bad entry otherwise."""
    try:
        return np.asarray(_POINTS.validate_python({key: value})[key], dtype=np.float64).reshape(-1, 3)
    except ValidationError as exc:
        raise error(f"{source}: {format_validation_error(exc)}") from None


def _terrain_of(record: dict[str, Any]) -> Terrain:
    """The DEM a plan was made on, reloaded; refused when its cells are not the ones planned on."""
    if record.get("synthetic"):
        terrain = synthetic_terrain(**{k: int(v) for k, v in record["synthetic"].items()})
    elif record.get("crop"):
        from .world.raster import RasterCrop, load_crop

        terrain = load_crop(RasterCrop.from_dict(record["crop"]))
    elif record.get("dem"):
        try:
            terrain = load_dem(record["dem"])
        except TerrainError as exc:
            if "no-data" not in str(exc):
                raise
            terrain = load_dem(record["dem"], fill_nodata=True)  # the plan's scenario filled them
    else:
        raise ExportError("result.json names no DEM file to reload (a DEM given as an array cannot be exported)")
    want = record.get("elevation_sha256")
    if want and elevation_sha256(terrain) != want:
        raise ExportError(f"the DEM {terrain.source} is not the one the plan was made on (its cells changed)")
    return terrain


def _scenario_of(doc: dict[str, Any]) -> Scenario:
    """The scenario of a result.json: from its description and terrain record (older files: by name)."""
    sc = doc["scenario"]
    record = doc.get("terrain_record")
    if record is None:
        name = str(sc["name"])
        if name.startswith("paper:") or name == "default":
            return resolve_scenario(name, int(sc["waypoints"]))
        raise ExportError("result.json has no terrain record (written by an older uavplan); plan again")
    terrain = _terrain_of(record)
    if terrain.cell_size_m is None and record.get("cell_size_m") is not None:
        terrain = Terrain(terrain.elevation, terrain.source, float(record["cell_size_m"]))
    if sc.get("map_units") == "m":
        terrain = terrain.as_metric(sc.get("cell_size_m"))
    safety = sc.get("safety") or {}
    cost = sc["cost"]
    enc = sc["encoding"]
    origin = record.get("origin")
    # Every Scenario field result.json describes; a new field of Scenario belongs here too.
    return Scenario(
        name=str(sc["name"]),
        terrain=terrain,
        start=np.asarray(sc["start"], dtype=np.float64),
        goal=np.asarray(sc["goal"], dtype=np.float64),
        altitude=(float(sc["altitude"][0]), float(sc["altitude"][1])),
        n_waypoints=int(sc["waypoints"]),
        obstacles=Cylinders.from_rows(sc["obstacles"], names=[str(n) for n in sc.get("obstacle_names") or ()]),
        prisms=prisms_from_list(sc.get("prisms") or []),
        cost=CostParams(
            tuple(float(w) for w in cost["weights"]),  # type: ignore[arg-type]
            float(cost["uav_size"]),
            float(cost["danger_distance"]),
            float(cost["turn_max_deg"]),
            float(cost["climb_max_deg"]),
        ),
        encoding=EncodingParams(
            float(enc["r_max_factor"]),
            float(enc["angle_range"]),
            enc["phi_axis"],
            r_min_factor=float(enc.get("r_min_factor", 0.0)),
        ),
        geo_origin=(float(origin[0]), float(origin[1]), float(origin[2])) if origin else None,
        safety=SafetyParams(
            obstacle_margin=float(safety.get("obstacle_margin", 0.0)),
            ground_clearance=None if safety.get("ground_clearance") is None else float(safety["ground_clearance"]),
            max_altitude=None if safety.get("max_altitude") is None else float(safety["max_altitude"]),
        ),
        vehicle=Vehicle.from_dict(doc.get("vehicle")),
        mode="flight" if sc.get("mode") == "flight" else "paper",
    )


def finite_or_none(value: object) -> float | None:
    """A JSON number as a float, None for null / non-finite."""
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


__all__ = ["PlanFile", "checked_points", "finite_or_none", "read_plan_file"]
