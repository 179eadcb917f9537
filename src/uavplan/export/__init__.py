"""Mission export: a plan's verified flight path as QGroundControl .plan, MAVLink WPL, GeoJSON, KML or CSV.

``export_plan`` reads result.json, places the path on the Earth (georef), builds the mission in the
chosen altitude frame and writes the file atomically (a temporary file renamed into place), so a
failed export never leaves a partial file. Needs the optional extra ``export`` (pyproj, pymap3d).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ExportError
from ..files import write_text_atomic
from ..resultfile import read_plan_file
from ..trajectory import flight_time
from ..vehicle import Vehicle
from ..world.georef import georef_from_record, terrain_record
from .gis import geojson_text, kml_text
from .mission import ALTITUDE_FRAMES, DEFAULT_SPACING, Mission, build_mission, check_frame, check_spacing
from .qgc import plan_text
from .wpl import wpl_text


def csv_text(mission: Mission) -> str:
    """One row per waypoint: map x, y, z (absolute), height above ground, latitude, longitude, AMSL, frame altitude."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = ["index", "kind", "x", "y", "z", "height_above_ground", "lat", "lon", "alt_amsl", "alt_frame", "alt"]
    writer.writerow(header)
    alt = mission.altitude
    for i in range(mission.points.shape[0]):
        x, y, z = (repr(float(v)) for v in mission.points[i])
        writer.writerow(
            [
                i,
                "takeoff" if i == 0 else "waypoint",
                x,
                y,
                z,
                repr(float(mission.above_ground[i])),
                repr(float(mission.lat[i])),
                repr(float(mission.lon[i])),
                repr(float(mission.amsl[i])),
                mission.frame,
                repr(float(alt[i])),
            ]
        )
    return buf.getvalue()


WRITERS: dict[str, Callable[[Mission], str]] = {
    "qgc": plan_text,
    "wpl": wpl_text,
    "geojson": geojson_text,
    "kml": kml_text,
    "csv": csv_text,
}
FORMATS: tuple[str, ...] = tuple(WRITERS)


def check_format(fmt: str) -> str:
    """An export format name, or :class:`ExportError` listing the formats."""
    if fmt not in WRITERS:
        raise ExportError(f"unknown export format '{fmt}'; expected one of {', '.join(FORMATS)}")
    return fmt


@dataclass(frozen=True)
class ExportReport:
    """What was exported: the file, the mission and its notes."""

    path: Path
    mission: Mission
    vehicle: Vehicle  # the plan's, with the caller's options
    seconds: float  # flight time of the exported legs at the vehicle's speed and rates
    unit: str = "m"  # the map's unit (Terrain.unit) of the mission's map coordinates and clearances


def check_amsl_datum(record: Mapping[str, Any]) -> None:
    """Refuse a plan whose DEM heights are ellipsoidal: every format writes AMSL altitudes (the home position at
    least), and turning ellipsoidal heights into AMSL needs a geoid grid uavplan does not have."""
    datum = record.get("vertical_datum") or {}
    if datum.get("kind") == "ellipsoid":
        raise ExportError(
            f"the DEM's heights are ellipsoidal ({datum.get('name')}), not AMSL, and uavplan has no geoid model to "
            "convert them; convert the DEM to a geoid datum (e.g. EGM2008) first, or set [terrain] vertical_datum "
            "if the file mislabels them"
        )


def export_plan(
    result: str | os.PathLike[str],
    fmt: str,
    out: str | os.PathLike[str],
    *,
    origin: Sequence[float] | None = None,
    altitude: str = "amsl",
    spacing: float = DEFAULT_SPACING,
    vehicle_options: Mapping[str, float | None] | None = None,
) -> ExportReport:
    """Export the verified flight path of ``result`` (a result.json) as ``fmt`` to ``out``, flown by the plan's
    vehicle with ``vehicle_options`` (:meth:`Vehicle.with_options`) applied.

    Every argument is checked before anything is read; nothing is written unless all succeeds.
    """
    writer = WRITERS[check_format(fmt)]
    check_frame(altitude)
    check_spacing(spacing)
    Vehicle().with_options(**(vehicle_options or {}))  # the options checked before anything is read
    if fmt == "kml" and altitude != "amsl":
        raise ExportError("KML is written with absolute altitudes (AMSL): use --altitude amsl")
    plan = read_plan_file(result)
    record = plan.doc.get("terrain_record") or terrain_record(plan.scenario.terrain, plan.scenario.geo_origin)
    check_amsl_datum(record)
    georef = georef_from_record(record, origin)
    vehicle = plan.scenario.vehicle.with_options(**(vehicle_options or {}))
    mission = build_mission(plan, georef, altitude, spacing, vehicle)
    seconds = flight_time(mission.points, vehicle, plan.scenario.terrain.metres_per_unit)
    return ExportReport(write_text_atomic(out, writer(mission)), mission, vehicle, seconds, plan.scenario.terrain.unit)


__all__ = [
    "ALTITUDE_FRAMES",
    "FORMATS",
    "ExportReport",
    "check_format",
    "csv_text",
    "export_plan",
]
