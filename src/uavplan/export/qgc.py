"""QGroundControl ``.plan`` files (JSON), as QGC's plan-file documentation and loader define them.

File version 1 with ``groundStation``, mission version 2 (``firmwareType``, ``vehicleType``,
``cruiseSpeed``, ``hoverSpeed``, ``plannedHomePosition`` [lat, lon, AMSL], ``items``), geofence
version 2 (exclusion circles and polygons version 1) and rally points version 2 ([lat, lon, alt] relative to
home, the form every QGC release loads). Each item is a SimpleItem: a MISSION_ITEM with 7 params
(param5/6/7 = latitude, longitude, altitude), its MAV_FRAME and QGC's ``AltitudeMode``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import MissionFileError
from .mission import Mission

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_MISSION = 2  # a command without a position
SPEED_TYPE_GROUND = 1  # MAV_CMD_DO_CHANGE_SPEED param1: ground speed
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2
# Altitude frame -> (MAV_FRAME, QGC AltitudeMode): GLOBAL = AMSL (QGC "Absolute", 2),
# GLOBAL_RELATIVE_ALT = above home (QGC "Relative", 1), GLOBAL_TERRAIN_ALT = above terrain (QGC "Terrain frame", 4).
FRAMES: dict[str, tuple[int, int]] = {"amsl": (0, 2), "relative": (3, 1), "terrain": (10, 4)}


def _speed_item(seq: int, speed: float) -> dict[str, Any]:
    """MAV_CMD_DO_CHANGE_SPEED: ground speed ``speed`` m/s, throttle unchanged (-1), absolute (0)."""
    return {
        "autoContinue": True,
        "command": MAV_CMD_DO_CHANGE_SPEED,
        "doJumpId": seq,
        "frame": MAV_FRAME_MISSION,
        "params": [SPEED_TYPE_GROUND, speed, -1, 0, 0, 0, 0],
        "type": "SimpleItem",
    }


def _item(
    seq: int, command: int, frame: str, lat: float, lon: float, alt: float, accept: float = 0.0
) -> dict[str, Any]:
    mav_frame, mode = FRAMES[frame]
    return {
        "AMSLAltAboveTerrain": None,
        "Altitude": alt,
        "AltitudeMode": mode,
        "autoContinue": True,
        "command": command,
        "doJumpId": seq,
        "frame": mav_frame,
        # param1-4: hold time / pitch, acceptance radius (m; 0: the autopilot's default), pass radius (0: through),
        # yaw NaN (keep heading)
        "params": [0, accept, 0, None, lat, lon, alt],
        "type": "SimpleItem",
    }


def plan_document(
    mission: Mission,
    *,
    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type: int = MAV_TYPE_QUADROTOR,
    cruise_speed: float | None = None,
    hover_speed: float | None = None,
) -> dict[str, Any]:
    """The .plan JSON of a mission: takeoff at the start, the cruise speed (MAV_CMD_DO_CHANGE_SPEED), one
    NAV_WAYPOINT per further point with the mission's acceptance radius, fence, rally. The speeds default to
    the mission's."""
    alt = mission.altitude
    lat, lon = mission.lat, mission.lon
    accept = mission.acceptance_radius
    items = [_item(1, MAV_CMD_NAV_TAKEOFF, mission.frame, float(lat[0]), float(lon[0]), float(alt[0]))]
    items.append(_speed_item(2, mission.speed))
    for i in range(1, lat.shape[0]):
        items.append(
            _item(i + 2, MAV_CMD_NAV_WAYPOINT, mission.frame, float(lat[i]), float(lon[i]), float(alt[i]), accept)
        )
    circles = [
        {"circle": {"center": [z.lat, z.lon], "radius": z.radius_m}, "inclusion": False, "version": 1}
        for z in mission.obstacles
        if not z.flown_over
    ]
    # QGC's fence polygons have no holes: the exterior is fenced (a hole stays forbidden, the conservative side),
    # as an open ring of [lat, lon].
    polygons = [
        {"inclusion": False, "polygon": [[float(la), float(lo)] for la, lo in z.exterior[:-1]], "version": 1}
        for z in mission.prisms
        if not z.flown_over
    ]
    goal_relative = float(mission.amsl[-1] - mission.home[2])
    return {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": mission.speed if cruise_speed is None else cruise_speed,
            "firmwareType": firmware_type,
            "globalPlanAltitudeMode": FRAMES[mission.frame][1],
            "hoverSpeed": mission.speed if hover_speed is None else hover_speed,
            "items": items,
            "plannedHomePosition": list(mission.home),
            "vehicleType": vehicle_type,
            "version": 2,
        },
        "rallyPoints": {"points": [[float(lat[-1]), float(lon[-1]), goal_relative]], "version": 2},
        "version": 1,
    }


def plan_text(mission: Mission, **kwargs: Any) -> str:
    """The .plan file's text (floats as repr, so they read back exactly)."""
    return json.dumps(plan_document(mission, **kwargs), indent=4, allow_nan=False) + "\n"


@dataclass(frozen=True)
class PlanItem:
    """One SimpleItem of a .plan read back."""

    command: int
    frame: int
    altitude_mode: int | None
    lat: float
    lon: float
    alt: float


def read_plan(path: str | os.PathLike[str]) -> tuple[tuple[float, float, float], list[PlanItem]]:
    """Home position and the SimpleItems with a position (not commands such as DO_CHANGE_SPEED) of a .plan
    file, with the keys QGC's loader requires checked."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        if doc.get("fileType") != "Plan" or doc.get("version") != 1:
            raise MissionFileError(f"{p}: not a QGroundControl plan (fileType 'Plan', version 1)")
        mission = doc["mission"]
        if mission.get("version") != 2:
            raise MissionFileError(f"{p}: mission version {mission.get('version')}, expected 2")
        home = tuple(float(v) for v in mission["plannedHomePosition"])
        items = []
        for k, it in enumerate(mission["items"]):
            if it.get("type") != "SimpleItem" or len(it["params"]) != 7:
                raise MissionFileError(f"{p}: mission item {k} is not a SimpleItem with 7 params")
            params = it["params"]
            if int(it["frame"]) == MAV_FRAME_MISSION:
                continue
            items.append(
                PlanItem(
                    int(it["command"]),
                    int(it["frame"]),
                    it.get("AltitudeMode"),
                    float(params[4]),
                    float(params[5]),
                    float(params[6]),
                )
            )
    except MissionFileError:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise MissionFileError(f"{p}: malformed .plan ({type(exc).__name__}: {exc})") from None
    if len(home) != 3:
        raise MissionFileError(f"{p}: plannedHomePosition must be [lat, lon, alt]")
    return (home[0], home[1], home[2]), items


__all__ = ["FRAMES", "MAV_CMD_DO_CHANGE_SPEED", "PlanItem", "plan_document", "plan_text", "read_plan"]
