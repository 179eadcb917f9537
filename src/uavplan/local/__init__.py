"""Local planning: a 3-D dynamic window approach that follows a global path among moving spheres."""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .dwa import Decision, DwaParams, DwaPlanner
    from .dynamics import UavLimits, brake_command, sample_window, step
    from .errors import FlightParameterError, MovingObstacleError, PlanFileError
    from .globalpath import GlobalPath, absolute_point, global_path_for, load_plan_json
    from .obstacles import (
        MovingObstacles,
        MovingSphere,
        cylinder_clearance,
        load_moving_file,
        parse_moving,
        parse_obstacle_flag,
    )
    from .simulate import Flight, FlightLog, flight_metrics, simulate, write_flight_json, write_trajectory_csv

# Submodules load on first use, so that importing ``uavplan.local.command`` (for the CLI) stays cheap.
_WHERE: dict[str, str] = {
    "Decision": "dwa",
    "DwaParams": "dwa",
    "DwaPlanner": "dwa",
    "Flight": "simulate",
    "FlightLog": "simulate",
    "FlightParameterError": "errors",
    "GlobalPath": "globalpath",
    "MovingObstacleError": "errors",
    "MovingObstacles": "obstacles",
    "MovingSphere": "obstacles",
    "PlanFileError": "errors",
    "UavLimits": "dynamics",
    "absolute_point": "globalpath",
    "brake_command": "dynamics",
    "cylinder_clearance": "obstacles",
    "flight_metrics": "simulate",
    "global_path_for": "globalpath",
    "load_moving_file": "obstacles",
    "load_plan_json": "globalpath",
    "parse_moving": "obstacles",
    "parse_obstacle_flag": "obstacles",
    "sample_window": "dynamics",
    "simulate": "simulate",
    "step": "dynamics",
    "write_flight_json": "simulate",
    "write_trajectory_csv": "simulate",
}


class _Package(types.ModuleType):
    """This package's module type: importing a submodule never replaces the public name it shares.

    ``simulate`` is both a function and a submodule; the import system sets the package attribute
    of a freshly imported submodule, which would otherwise hide the function.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and name in _WHERE:
            return  # the submodule stays in sys.modules
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    """Import the submodule that defines ``name`` on first access (PEP 562)."""
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    "write_flight_json",
    "write_trajectory_csv",
]
