"""MAVLink plain-text waypoint files (``QGC WPL 110``), as Mission Planner, ArduPilot and QGroundControl load them.

One line per MISSION_ITEM, 12 tab-separated fields: seq, current, frame, command, param1-4,
latitude, longitude, altitude, autocontinue. Line 0 is the home position (AMSL, frame 0).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import MissionFileError
from .mission import Mission
from .qgc import (
    FRAMES,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_MISSION,
    SPEED_TYPE_GROUND,
)

HEADER = "QGC WPL 110"
FIELDS = 12


def _line(
    seq: int,
    current: int,
    frame: int,
    command: int,
    lat: float,
    lon: float,
    alt: float,
    params: tuple[float, float, float, float] = (0, 0, 0, 0),
) -> str:
    # repr: the shortest text that reads back to the same double (1e-7 degree is about 1 cm).
    values = [seq, current, frame, command, *params, repr(float(lat)), repr(float(lon)), repr(float(alt)), 1]
    return "\t".join(str(v) for v in values)


def wpl_text(mission: Mission) -> str:
    """The waypoint file of a mission: home, takeoff at the start, the cruise speed, then one NAV_WAYPOINT per point."""
    frame = FRAMES[mission.frame][0]
    alt = mission.altitude
    lines = [HEADER, _line(0, 1, 0, MAV_CMD_NAV_WAYPOINT, *mission.home)]
    lines.append(_line(1, 0, frame, MAV_CMD_NAV_TAKEOFF, mission.lat[0], mission.lon[0], alt[0]))
    speed = (SPEED_TYPE_GROUND, mission.speed, -1, 0)
    lines.append(_line(2, 0, MAV_FRAME_MISSION, MAV_CMD_DO_CHANGE_SPEED, 0.0, 0.0, 0.0, speed))
    accept = (0, mission.acceptance_radius, 0, 0)
    for i in range(1, mission.lat.shape[0]):
        lines.append(_line(i + 2, 0, frame, MAV_CMD_NAV_WAYPOINT, mission.lat[i], mission.lon[i], alt[i], accept))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class WplItem:
    """One line of a waypoint file."""

    seq: int
    current: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float
    autocontinue: int


def read_wpl(path: str | os.PathLike[str]) -> list[WplItem]:
    """The items of a ``QGC WPL 110`` file (item 0 is home); :class:`MissionFileError` naming the bad line."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError(f"{p}: cannot read the waypoint file: {exc}") from None
    if not lines or lines[0].strip() != HEADER:
        raise MissionFileError(f"{p}: line 1 must be '{HEADER}'")
    items: list[WplItem] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.rstrip("\r").split("\t")
        if len(fields) != FIELDS:
            raise MissionFileError(f"{p}: line {number} has {len(fields)} tab-separated fields, expected {FIELDS}")
        try:
            ints = [int(fields[i]) for i in (0, 1, 2, 3, 11)]
            floats = [float(fields[i]) for i in range(4, 11)]
        except ValueError:
            raise MissionFileError(f"{p}: line {number}: a field is not a number") from None
        if not all(math.isfinite(v) for v in floats[4:]):
            raise MissionFileError(f"{p}: line {number}: latitude, longitude and altitude must be finite")
        if ints[0] != len(items):
            raise MissionFileError(f"{p}: line {number}: sequence number {ints[0]}, expected {len(items)}")
        items.append(
            WplItem(
                ints[0],
                ints[1],
                ints[2],
                ints[3],
                (floats[0], floats[1], floats[2], floats[3]),
                floats[4],
                floats[5],
                floats[6],
                ints[4],
            )
        )
    if not items:
        raise MissionFileError(f"{p}: no items (line 2 must be the home position)")
    return items


__all__ = ["HEADER", "WplItem", "read_wpl", "wpl_text"]
