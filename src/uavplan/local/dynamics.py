"""3-D kinematic UAV (point mass with bounded speed and acceleration) and its dynamic window.

State: position p and velocity v. A control is the velocity u to reach at the end of the next
control step; the acceleration (u - v) / dt is constant over the step, so the position update
p' = p + (v + u) dt / 2 is exact. The limits are Euclidean norms: |v| <= v_max, |u - v| / dt <= a_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..limits import check_rollout_points
from .errors import FlightParameterError

if TYPE_CHECKING:
    from ..scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class UavLimits:
    """Kinematic limits (paper §5.2.4: 10 m/s, 5 m/s²) and the control step."""

    max_speed: float = 10.0
    max_accel: float = 5.0
    dt: float = 0.1
    #: vertical speed limits (m/s) of the vehicle (None: only the speed limit), `uavplan fly` passes its vehicle's
    max_climb: float | None = None
    max_descent: float | None = None

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "dt", "max_climb", "max_descent"):
            value = getattr(self, name)
            if value is None and name in ("max_climb", "max_descent"):
                continue
            if not (math.isfinite(value) and value > 0):
                raise FlightParameterError(f"{name} must be a positive number, got {value:g}")
        # The DWA checks a full stop from top speed at every control step.
        check_rollout_points(
            self.max_speed / self.max_accel,
            self.dt,
            "stopping from full speed",
            "use a lower --max-speed or larger --max-accel",
        )

    @property
    def dv(self) -> float:
        """Largest velocity change in one control step (radius of the dynamic window)."""
        return self.max_accel * self.dt


def vehicle_limits(
    scenario: Scenario, *, max_speed: float | None = None, max_accel: float = 5.0, dt: float = 0.1
) -> UavLimits:
    """The DWA's limits for a scenario: in flight mode its vehicle's cruise speed and climb and descent rates; in
    paper mode the paper's (§5.2.4: 10 map units per s, no vertical limit), so Table 8 stays the paper's.

    ``max_speed`` (map units per s) overrides the speed; the vehicle's cruise speed is in m/s, converted with the
    map's scale.
    """
    if not scenario.flight_mode:
        paper = {} if max_speed is None else {"max_speed": max_speed}
        return UavLimits(max_accel=max_accel, dt=dt, **paper)
    vehicle = scenario.vehicle
    speed = vehicle.cruise_speed / scenario.terrain.metres_per_unit if max_speed is None else max_speed
    return UavLimits(
        max_speed=speed, max_accel=max_accel, dt=dt, max_climb=vehicle.climb_rate, max_descent=vehicle.descent_rate
    )


def step(p: FloatArray, v: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """One control step with constant acceleration from v to u: (new position, new velocity)."""
    return p + 0.5 * (v + u) * dt, np.array(u, dtype=np.float64)


def brake_command(v: FloatArray, limits: UavLimits) -> FloatArray:
    """Velocity after one step of full deceleration along -v (zero once slow enough)."""
    speed = float(np.linalg.norm(v))
    if speed <= limits.dv:
        return np.zeros(3)
    return v * (1.0 - limits.dv / speed)


@lru_cache(maxsize=8)
def _unit_offsets(grid: int, shell: int) -> FloatArray:
    """Offsets in the unit ball: a grid of ``grid`` points per axis inside it, plus ``shell`` points on its surface."""
    ticks = np.linspace(-1.0, 1.0, grid)
    cube = np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), axis=-1).reshape(-1, 3)
    inner = cube[np.einsum("ij,ij->i", cube, cube) <= 1.0 + 1e-12]
    if shell > 0:
        # Fibonacci sphere: nearly uniform directions, deterministic.
        k = np.arange(shell) + 0.5
        z = 1.0 - 2.0 * k / shell
        r = np.sqrt(1.0 - z * z)
        phi = math.pi * (3.0 - math.sqrt(5.0)) * k
        surface = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
        inner = np.vstack([inner, surface])
    out = np.ascontiguousarray(inner)
    out.setflags(write=False)
    return out


def sample_window(v: FloatArray, limits: UavLimits, grid: int = 9, shell: int = 64) -> FloatArray:
    """Velocity samples of the dynamic window {u : |u - v| <= a_max dt} ∩ {u : |u| <= v_max} (∩ the vertical
    speed limits, when set).

    A ``grid``³ lattice over the window's box kept inside the acceleration ball, plus ``shell``
    full-acceleration directions, each projected onto the speed ball (a projection onto a convex set
    that holds v cannot move a sample farther from v, so the acceleration limit still holds). The
    hold command u = v and the full-brake command are always included.
    """
    v = np.asarray(v, dtype=np.float64).reshape(3)
    u = v + limits.dv * _unit_offsets(grid, shell)
    speed = np.sqrt(np.einsum("ij,ij->i", u, u))
    if limits.max_climb is not None or limits.max_descent is not None:
        # onto the slab of allowed vertical speeds first: a projection onto a convex set holding v, as below
        low = -np.inf if limits.max_descent is None else -limits.max_descent
        high = np.inf if limits.max_climb is None else limits.max_climb
        u[:, 2] = np.clip(u[:, 2], min(low, v[2]), max(high, v[2]))
        speed = np.sqrt(np.einsum("ij,ij->i", u, u))
    over = speed > limits.max_speed
    if np.any(over):
        u[over] *= (limits.max_speed / speed[over])[:, None]
    extra = [brake_command(v, limits)[None]]
    if np.linalg.norm(v) <= limits.max_speed:
        extra.append(v[None])
    return np.vstack([u, *extra])
