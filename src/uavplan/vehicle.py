"""The vehicle a plan is flown by: cruise speed, climb and descent rates and the least turn radius (metres, m/s).

The defaults are a small multirotor's: 10 m/s cruise (the paper's DWA speed), 3 m/s climb, 2 m/s descent
and a turn radius from a 30° bank at cruise speed, r = v² / (g · tan φ) ≈ 17.7 m. Map units are converted
with :attr:`uavplan.world.terrain.Terrain.metres_per_unit`: the DEM's cell size on a cell-unit map whose cell size is
known (the paper's 5 m), else one map unit is taken to be a metre.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from .errors import ParameterError

#: standard gravity (m/s²), for the turn radius of a bank angle
GRAVITY = 9.80665


@dataclass(frozen=True)
class Vehicle:
    """Speed and manoeuvre limits of the UAV; ``turn_radius`` None derives it from ``bank_angle_deg``."""

    cruise_speed: float = 10.0
    climb_rate: float = 3.0
    descent_rate: float = 2.0
    turn_radius: float | None = None
    bank_angle_deg: float = 30.0

    def __post_init__(self) -> None:
        for name in ("cruise_speed", "climb_rate", "descent_rate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParameterError(f"vehicle.{name}: must be a finite number > 0, got {value}")
        r = self.turn_radius
        if r is not None and not (isinstance(r, int | float) and math.isfinite(r) and r >= 0):
            raise ParameterError(f"vehicle.turn_radius: must be a finite number >= 0 (metres), got {r}")
        phi = self.bank_angle_deg
        if not (isinstance(phi, int | float) and 0 < phi < 90):
            raise ParameterError(f"vehicle.bank_angle_deg: must be between 0 and 90 degrees (exclusive), got {phi}")

    @property
    def min_turn_radius(self) -> float:
        """The least horizontal turn radius (m): the one given, else v² / (g · tan φ) at cruise speed."""
        if self.turn_radius is not None:
            return float(self.turn_radius)
        return self.cruise_speed**2 / (GRAVITY * math.tan(math.radians(self.bank_angle_deg)))

    def with_options(
        self,
        *,
        speed: float | None = None,
        climb_rate: float | None = None,
        descent_rate: float | None = None,
        turn_radius: float | None = None,
        bank_angle: float | None = None,
    ) -> Vehicle:
        """The vehicle with the command line's settings (None keeps a value); a bank angle replaces a radius."""
        if turn_radius is not None and bank_angle is not None:
            raise ParameterError("give --turn-radius or --bank-angle, not both")
        changes: dict[str, Any] = {
            k: float(v)
            for k, v in (("cruise_speed", speed), ("climb_rate", climb_rate), ("descent_rate", descent_rate))
            if v is not None
        }
        if turn_radius is not None:
            changes["turn_radius"] = float(turn_radius)
        if bank_angle is not None:
            changes.update(turn_radius=None, bank_angle_deg=float(bank_angle))
        return replace(self, **changes) if changes else self

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form, with the turn radius in force."""
        return {**asdict(self), "min_turn_radius": self.min_turn_radius}

    @classmethod
    def from_dict(cls, doc: dict[str, Any] | None) -> Vehicle:
        """The vehicle of a result.json's ``vehicle`` block (None: the defaults, as older files were planned)."""
        if not doc:
            return cls()
        keys = ("cruise_speed", "climb_rate", "descent_rate", "turn_radius", "bank_angle_deg")
        return cls(**{k: doc[k] for k in keys if k in doc})


__all__ = ["GRAVITY", "Vehicle"]
