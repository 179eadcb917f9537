"""Typed exceptions: every user-facing failure of uavplan is one of these, with a one-line message."""

from __future__ import annotations


class UavplanError(Exception):
    """Base class; the CLI prints the message on one line and exits non-zero."""


class TerrainError(UavplanError):
    """A DEM that is missing, unreadable, malformed or has no-data cells."""


class DataNotFoundError(TerrainError):
    """A data file (the paper DEM) that the user has to point to."""


class ScenarioError(UavplanError):
    """A malformed or inconsistent scenario."""


class OffMapError(UavplanError):
    """A point outside the map's [1, width] x [1, height] range."""


class WaypointFileError(UavplanError):
    """A malformed waypoint CSV given to ``uavplan cost``."""


class UnknownAlgorithmError(UavplanError):
    """An optimiser name that is not in the registry."""


class ParameterError(UavplanError):
    """An optimiser parameter that does not exist or has a bad value."""


class InfeasibleScenarioError(UavplanError):
    """No feasible path could be found to start the search from (``evaluations``: what the attempt spent)."""

    def __init__(self, message: str, evaluations: int = 0) -> None:
        super().__init__(message)
        self.evaluations = evaluations


class BudgetError(UavplanError):
    """An evaluation budget too small for what was asked."""


class ResourceLimitError(UavplanError):
    """A request that would allocate more memory or steps than uavplan's stated limits allow."""


class OutputPathError(UavplanError):
    """An output folder that is an existing file, cannot be created or is not writable."""


class GeoreferenceError(UavplanError):
    """A map that cannot be placed on the Earth: no georeference and no origin, or a malformed origin."""


class ObstacleFileError(UavplanError):
    """A zone or building file that is unreadable, empty, in an unknown CRS, or holds a broken geometry."""


class ExportError(UavplanError):
    """A plan that cannot be exported: infeasible, unsafe, an unknown format or altitude frame."""


class MissionFileError(UavplanError):
    """A malformed mission file (QGC WPL, QGroundControl .plan) given to uavplan's readers."""


class StoreError(UavplanError):
    """A results store that is missing, unreadable or from an incompatible version."""


class StudyConfigError(UavplanError):
    """A study file (TOML) or command-line grid with an unknown key, algorithm or a bad value."""
