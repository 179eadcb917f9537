"""Missions given on the Earth: start and goal in latitude / longitude over any georeferenced DEM, built into a
flight-mode :class:`~uavplan.scenario.Scenario` with no TOML (``uavplan plan --dem … --from … --to …``).

The DEM is read through rasterio (:mod:`uavplan.world.raster`), cropped to the mission; zones and buildings are
read by :func:`uavplan.world.readers.load_sources` only when some are given.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..errors import GeoreferenceError, OffMapError, ScenarioError
from .georef import Georef, check_origin, terrain_georef
from .raster import GEO_HINT, VerticalDatum, load_raster

if TYPE_CHECKING:
    from ..scenario import Scenario
    from .terrain import Terrain

#: The altitude band (m above ground) of a mission that gives none: 30 m up to 120 m, the usual open-category cap.
DEFAULT_BAND = (30.0, 120.0)
#: Height of a building that states neither ``height`` nor ``building:levels`` (m).
DEFAULT_BUILDING_HEIGHT = 10.0


@dataclass(frozen=True)
class GeoPoint:
    """A point of a mission on the Earth: latitude, longitude (degrees, WGS 84) and a height above ground (``agl``)
    or above mean sea level (``amsl``)."""

    lat: float
    lon: float
    height: float
    frame: Literal["agl", "amsl"] = "agl"

    def __post_init__(self) -> None:
        check_origin((self.lat, self.lon, self.height), "point")


def _numbers(text: str, count: int, what: str, form: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ScenarioError(f"{what} expects {form} ({count} comma-separated numbers), got '{text}'")
    return values


def parse_geo_point(text: str, what: str) -> GeoPoint:
    """``LAT,LON,AGL`` (degrees, degrees, metres above ground) from the command line."""
    lat, lon, agl = _numbers(text, 3, what, "LAT,LON,AGL")
    try:
        return GeoPoint(lat, lon, agl, "agl")
    except GeoreferenceError as exc:
        raise GeoreferenceError(f"{what}: {str(exc).split(': ', 1)[-1]}") from None


def parse_band(text: str, what: str = "--band") -> tuple[float, float]:
    """``LO,HI``: the altitude band in metres above ground, 0 <= LO < HI."""
    lo, hi = _numbers(text, 2, what, "LO,HI")
    return check_band((lo, hi), what)


def check_band(band: Sequence[float], what: str) -> tuple[float, float]:
    """An altitude band (m above ground) with 0 <= LO < HI; else :class:`ScenarioError`."""
    lo, hi = (float(v) for v in band)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0:
        raise ScenarioError(f"{what}: LO must be a finite number >= 0 and HI finite, got {lo:g},{hi:g}")
    if lo >= hi:
        raise ScenarioError(f"{what}: LO ({lo:g}) must be below HI ({hi:g})")
    return lo, hi


def point_on_map(terrain: Terrain, georef: Georef, point: GeoPoint, what: str) -> np.ndarray:
    """Map (x, y, height above ground) of a geodetic mission point; :class:`OffMapError` when it is off the DEM.

    An AMSL height needs heights above mean sea level in the DEM: it is refused over an ellipsoidal datum.
    """
    x, y, _ = georef.from_geodetic(point.lat, point.lon, 0.0)
    xf, yf = float(x), float(y)
    if not bool(terrain.contains(xf, yf)):
        raise OffMapError(
            f"{what} ({point.lat:g}, {point.lon:g}) is off the DEM {terrain.source} "
            f"(map ({xf:.1f}, {yf:.1f}) outside {terrain.extent_text()})"
        )
    if point.frame == "agl":
        return np.array([xf, yf, point.height])
    datum = terrain.crop.vertical_datum if terrain.crop is not None else None
    if datum is not None and not datum.is_amsl:
        raise GeoreferenceError(
            f"{what}: an AMSL height needs a DEM in heights above mean sea level; this one is {datum.name}"
        )
    return np.array([xf, yf, point.height - float(terrain.height_at(xf, yf))])


def mission_terrain(
    dem: str | os.PathLike[str],
    points: Sequence[GeoPoint],
    *,
    crs: str | None = None,
    vertical_datum: VerticalDatum | None = None,
    fill_nodata: bool = False,
    crop_margin: float | None = None,
) -> tuple[Terrain, Georef]:
    """The DEM cropped to the mission's points (:mod:`uavplan.world.raster`; ``crop_margin`` metres around their
    box, default :func:`~uavplan.world.raster.crop_margin`) and its georeference."""
    if crop_margin is not None and not (math.isfinite(crop_margin) and crop_margin >= 0):
        raise ScenarioError(f"the crop margin must be a finite number >= 0 (metres), got {crop_margin:g}")
    terrain = load_raster(
        dem,
        [(p.lon, p.lat) for p in points],
        crs=crs,
        fill_nodata=fill_nodata,
        vertical_datum=vertical_datum,
        margin_m=crop_margin,
    )
    return terrain, terrain_georef(terrain)


@dataclass(frozen=True)
class MissionSpec:
    """A mission as the command line gives it: DEM, start and goal on the Earth, band, zones and buildings."""

    dem: Path
    start: GeoPoint
    goal: GeoPoint
    band: tuple[float, float] = DEFAULT_BAND
    zones: tuple[Path, ...] = ()
    buildings: tuple[Path, ...] = ()
    default_building_height: float = DEFAULT_BUILDING_HEIGHT
    waypoints: int = 10
    crs: str | None = None
    vertical_datum: VerticalDatum | None = None
    fill_nodata: bool = False
    crop_margin: float | None = None  # metres of DEM around the start-goal box (None: world.raster.crop_margin)
    name: str | None = None


def build_mission_scenario(spec: MissionSpec) -> Scenario:
    """The flight-mode scenario of a mission given on the Earth (no TOML): terrain cropped to it, start and goal
    in map metres, the band's floor as ground clearance, zones and buildings as cylinders and prisms."""
    from ..geometry import Cylinders, Prisms
    from ..scenario import Scenario, user_safety

    band = check_band(spec.band, "--band")
    if not (math.isfinite(spec.default_building_height) and spec.default_building_height > 0):
        raise ScenarioError(
            f"--default-building-height must be a finite number > 0 (metres), got {spec.default_building_height:g}"
        )
    terrain, georef = mission_terrain(
        spec.dem,
        (spec.start, spec.goal),
        crs=spec.crs,
        vertical_datum=spec.vertical_datum,
        fill_nodata=spec.fill_nodata,
        crop_margin=spec.crop_margin,
    )
    start = point_on_map(terrain, georef, spec.start, "--from")
    goal = point_on_map(terrain, georef, spec.goal, "--to")
    cylinders, prisms = Cylinders.from_rows([]), Prisms.empty()
    if spec.zones or spec.buildings:
        try:
            from .readers import load_sources  # pyosmium, shapely (the geo extra)
        except ImportError as exc:
            raise ScenarioError(f"--zones/--buildings need the zone and building readers ({exc}; {GEO_HINT})") from None
        cylinders, prisms = load_sources(
            terrain, georef, list(spec.zones), list(spec.buildings), spec.default_building_height
        )
    return Scenario(
        name=spec.name or f"mission:{Path(spec.dem).stem}",
        terrain=terrain,
        start=start,
        goal=goal,
        altitude=band,
        n_waypoints=spec.waypoints,
        obstacles=cylinders,
        prisms=prisms,
        safety=user_safety(band),
        mode="flight",
    )


__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_BUILDING_HEIGHT",
    "GeoPoint",
    "MissionSpec",
    "build_mission_scenario",
    "check_band",
    "mission_terrain",
    "parse_band",
    "parse_geo_point",
    "point_on_map",
]
