"""Reading a plan's result.json back: its scenario (DEM reloaded and checked), waypoints and verified flight path."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ExportError, TerrainError
from .files import require_input_file
from .georef import elevation_sha256
from .scenario import CostParams, Cylinders, EncodingParams, SafetyParams, Scenario, resolve_scenario
from .terrain import Terrain, load_dem, synthetic_terrain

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
        """``smoothed`` or ``polyline``: the curve result.json says is safe to fly."""
        return str((self.doc.get("safety") or {}).get("flight_path", "polyline"))

    @property
    def flight_path(self) -> FloatArray:
        """The verified flight path, dense (<= 1 unit between samples), absolute altitude."""
        return np.asarray(self.doc["flight_path"], dtype=np.float64).reshape(-1, 3)


def read_plan_file(path: str | os.PathLike[str]) -> PlanFile:
    """Read a result.json written by ``uavplan plan`` and rebuild its scenario; :class:`ExportError` if it cannot."""
    p = require_input_file(path, "result file", ExportError)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ExportError(f"{p} is not a result.json: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("scenario"), dict) or "path_abs" not in doc:
        raise ExportError(f"{p} is not a result.json written by 'uavplan plan' (no scenario or path)")
    try:
        scenario = _scenario_of(doc)
    except (KeyError, TypeError, ValueError) as exc:
        raise ExportError(f"{p}: malformed scenario block ({type(exc).__name__}: {exc})") from None
    return PlanFile(p, doc, scenario)


def _terrain_of(record: dict[str, Any]) -> Terrain:
    """The DEM a plan was made on, reloaded; refused when its cells are not the ones planned on."""
    if record.get("synthetic"):
        terrain = synthetic_terrain(**{k: int(v) for k, v in record["synthetic"].items()})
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
        obstacles=Cylinders.from_rows(sc["obstacles"]),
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
        mode="flight" if sc.get("mode") == "flight" else "paper",
    )


def finite_or_none(value: object) -> float | None:
    """A JSON number as a float, None for null / non-finite."""
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


__all__ = ["PlanFile", "finite_or_none", "read_plan_file"]
