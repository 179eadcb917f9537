"""Local planning: a 3-D dynamic window approach that follows a global path among moving spheres."""

from __future__ import annotations

from ..geometry import cylinder_clearance
from .dwa import Decision, DwaParams, DwaPlanner
from .dynamics import UavLimits, brake_command, sample_window, step, vehicle_limits
from .errors import FlightParameterError, MovingObstacleError, PlanFileError
from .globalpath import GlobalPath, absolute_point, global_path_for, load_plan_json
from .obstacles import (
    MovingObstacles,
    MovingSphere,
    load_moving_file,
    parse_moving,
    parse_obstacle_flag,
)
from .simulate import Flight, FlightLog, flight_metrics, simulate, write_flight_json, write_trajectory_csv

__all__ = [
    "Decision",
    "DwaParams",
    "DwaPlanner",
    "Flight",
    "FlightLog",
    "FlightParameterError",
    "GlobalPath",
    "MovingObstacleError",
    "MovingObstacles",
    "MovingSphere",
    "PlanFileError",
    "UavLimits",
    "absolute_point",
    "brake_command",
    "cylinder_clearance",
    "flight_metrics",
    "global_path_for",
    "load_moving_file",
    "load_plan_json",
    "parse_moving",
    "parse_obstacle_flag",
    "sample_window",
    "simulate",
    "step",
    "vehicle_limits",
    "write_flight_json",
    "write_trajectory_csv",
]
