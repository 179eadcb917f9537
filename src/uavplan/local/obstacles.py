"""Moving spheres (back-and-forth or straight-line motion) and their TOML file.

Back-and-forth motion follows the authors' per-step rule o <- o + V dt sin(2 pi t / T) in closed form,
so positions do not depend on the control step:

    position(t) = c + V (T / 2 pi) (1 - cos(2 pi t / T)),   velocity(t) = V sin(2 pi t / T).

Without a period the sphere moves in a straight line, position(t) = c + V t.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from ..tomlspec import read_toml, validate
from .errors import MovingObstacleError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MovingSphere:
    """One moving sphere: start centre (absolute altitude), radius, velocity amplitude, period (None: straight line)."""

    center: tuple[float, float, float]
    radius: float
    velocity: tuple[float, float, float]
    period: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        label = self.name or "moving obstacle"
        if not all(math.isfinite(c) for c in (*self.center, *self.velocity)):
            raise MovingObstacleError(f"{label}: center and velocity must be finite")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise MovingObstacleError(f"{label}: radius must be > 0, got {self.radius:g}")
        if self.period is not None and not (math.isfinite(self.period) and self.period > 0):
            raise MovingObstacleError(f"{label}: period must be > 0, got {self.period:g}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "name": self.name,
            "center": list(self.center),
            "radius": self.radius,
            "velocity": list(self.velocity),
            "period": self.period,
        }


class MovingObstacles:
    """A set of moving spheres as parallel arrays; positions and velocities at any time in closed form."""

    def __init__(self, spheres: Sequence[MovingSphere] = ()) -> None:
        self.spheres = tuple(spheres)
        m = len(self.spheres)
        self.center = np.array([s.center for s in self.spheres], dtype=np.float64).reshape(m, 3)
        self.radius = np.array([s.radius for s in self.spheres], dtype=np.float64).reshape(m)
        self.velocity = np.array([s.velocity for s in self.spheres], dtype=np.float64).reshape(m, 3)
        periods = [s.period if s.period is not None else math.inf for s in self.spheres]
        self.period = np.array(periods, dtype=np.float64).reshape(m)
        self._oscillating = np.isfinite(self.period)
        self._safe_period = np.where(self._oscillating, self.period, 1.0)

    @property
    def count(self) -> int:
        """Number of spheres."""
        return len(self.spheres)

    @property
    def names(self) -> list[str]:
        """Names, ``O1``, ``O2``, ... where none was given."""
        return [s.name or f"O{i + 1}" for i, s in enumerate(self.spheres)]

    def positions(self, t: float | FloatArray) -> FloatArray:
        """Centres at time(s) t: shape (m, 3) for a scalar t, (*t.shape, m, 3) for an array."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        w = 2.0 * math.pi / self._safe_period
        travel = np.where(self._oscillating, (1.0 - np.cos(w * t)) / w, t)  # (..., m)
        return self.center + travel[..., None] * self.velocity

    def velocities(self, t: float | FloatArray) -> FloatArray:
        """Velocities at time(s) t, shaped as :meth:`positions`."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        w = 2.0 * math.pi / self._safe_period
        factor = np.where(self._oscillating, np.sin(w * t), 1.0)
        return factor[..., None] * self.velocity

    def clearance(self, points: FloatArray, t: float | FloatArray) -> FloatArray:
        """Distance from each point to each sphere's surface at time t (negative inside): (..., m).

        ``points`` (..., 3) with ``t`` scalar or of shape ``points.shape[:-1]``.
        """
        centres = self.positions(t)
        if centres.ndim == 2:
            centres = np.broadcast_to(centres, (*np.shape(points)[:-1], *centres.shape))
        d = np.linalg.norm(np.asarray(points)[..., None, :] - centres, axis=-1)
        return d - self.radius

    def to_list(self) -> list[dict[str, Any]]:
        """JSON-friendly form of every sphere."""
        return [{**s.to_dict(), "name": n} for s, n in zip(self.spheres, self.names, strict=True)]


# --------------------------------------------------------------------------------------------
# The TOML file: [[moving]] center = [x, y, z], radius, velocity = [vx, vy, vz], period (optional), name.

Vec3 = tuple[float, float, float]


class _Sphere(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = ""
    center: Vec3
    radius: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    velocity: Vec3 = (0.0, 0.0, 0.0)
    period: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None


class _MovingFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    moving: list[_Sphere] = []


def parse_moving(raw: dict[str, Any], source: str = "moving obstacles") -> MovingObstacles:
    """Validate a parsed TOML document (``{"moving": [...]}``)."""
    spec = validate(_MovingFile, raw, MovingObstacleError, source)
    spheres = [
        MovingSphere(s.center, s.radius, s.velocity, s.period, s.name or f"O{i + 1}") for i, s in enumerate(spec.moving)
    ]
    return MovingObstacles(spheres)


def load_moving_file(path: str | os.PathLike[str]) -> MovingObstacles:
    """Read and validate a moving-obstacle TOML file."""
    return parse_moving(read_toml(path, MovingObstacleError, "moving-obstacle"), str(path))


def parse_obstacle_flag(text: str, index: int = 0) -> MovingSphere:
    """``x,y,z,R,vx,vy,vz[,T]`` (absolute altitude; without T the sphere moves in a straight line)."""
    fields = [f.strip() for f in text.split(",")]
    if len(fields) not in (7, 8):
        raise MovingObstacleError(f"--obstacle '{text}': expected x,y,z,R,vx,vy,vz[,T] (7 or 8 numbers)")
    try:
        vals = [float(f) for f in fields]
    except ValueError:
        raise MovingObstacleError(f"--obstacle '{text}': every field must be a number") from None
    period = vals[7] if len(vals) == 8 else None
    try:
        return MovingSphere((vals[0], vals[1], vals[2]), vals[3], (vals[4], vals[5], vals[6]), period, f"F{index + 1}")
    except MovingObstacleError as exc:
        raise MovingObstacleError(f"--obstacle '{text}': {str(exc).split(': ', 1)[-1]}") from None
