"""Closed-loop flight: DWA commands, the kinematic model and the moving spheres, logged step by step."""

from __future__ import annotations

import csv
import functools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..files import readable_json
from ..geometry import above_ground
from ..limits import check_flight_steps
from ..scenario import Scenario, prisms_to_list
from ..spatial_index import empty_index
from ..trajectory import obstacle_clearance
from .dwa import DwaParams, DwaPlanner
from .dynamics import UavLimits, step
from .globalpath import GlobalPath, absolute_point
from .obstacles import MovingObstacles
from .statics import StaticSolids

FloatArray = NDArray[np.float64]


@dataclass
class FlightLog:
    """One row per time step (row 0 is the initial state)."""

    t: FloatArray
    pos: FloatArray
    vel: FloatArray
    admissible: NDArray[np.int64]  #: admissible samples of the decision that led to this row (row 0: -1)
    feasible: NDArray[np.int64]
    braked: NDArray[np.bool_]
    tier: NDArray[np.int64]  #: 1 horizon, 2 stopping rollout, 3 emergency (band/corridor relaxed), 0 braked; row 0: -1
    visible: NDArray[np.int64]
    step_ms: FloatArray  #: wall time of that decision
    #: (N,) least signed distance to the static solids: the cylinders (R, no margin) and the prisms (their
    #: footprint solids); inf without any
    least_static: FloatArray = field(init=False)
    #: (K + P,) each cylinder's, then each prism's, least signed distance over the flight
    static_min: FloatArray = field(init=False)
    clear_moving: FloatArray = field(init=False)  #: (N, M) distance to each sphere's surface
    clear_ground: FloatArray = field(init=False)  #: (N,) height above the ground
    deviation: FloatArray = field(init=False)  #: (N,) distance to the global path
    scenario: Scenario | None = field(default=None, repr=False)  #: the scene flown (for :attr:`clear_static`)

    @property
    def clearance(self) -> FloatArray:
        """Nearest clearance of each row over cylinders, prisms, spheres and the ground."""
        parts = [self.clear_ground[:, None], self.least_static[:, None], self.clear_moving]
        return np.concatenate(parts, axis=1).min(axis=1)

    @functools.cached_property
    def clear_static(self) -> FloatArray:
        """(N, K + P) signed distance to each cylinder, then to each prism, computed on demand (the record keeps
        only its row and column minima, :attr:`least_static` and :attr:`static_min`: on a dense map the table is
        steps x thousands of obstacles)."""
        if self.scenario is None:
            raise ValueError("this flight log has no scenario to measure the static clearances against")
        count = self.scenario.obstacles.count + self.scenario.prisms.count
        return obstacle_clearance(self.scenario, self.pos).reshape(self.pos.shape[0], count)


@dataclass
class Flight:
    """A simulated flight with everything needed to plot and report it."""

    scenario: Scenario
    path: GlobalPath
    moving: MovingObstacles
    limits: UavLimits
    params: DwaParams
    log: FlightLog
    reached: bool
    time_limit: float
    metrics: dict[str, Any] = field(default_factory=dict)
    #: the reference the DWA followed: ``path`` moved inside the hard constraints where needed (None: ``path``)
    reference: GlobalPath | None = None


def static_clearances(scenario: Scenario, pos: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The row and column minima of ``obstacle_clearance(scenario, pos)`` (per point (N,), per cylinder then
    prism (K + P,)), by numba kernels that measure only the pairs a box bound cannot dismiss, without the table."""
    per_point = np.full(pos.shape[0], np.inf)
    none = empty_index()
    per_cyl = StaticSolids.of_cylinders(scenario.obstacles, none).least_clearances(pos, per_point)
    per_prism = StaticSolids.of_prisms(scenario.prisms, none).least_clearances(pos, per_point)
    return per_point, np.concatenate([per_cyl, per_prism])


def _fill_clearances(log: FlightLog, scenario: Scenario, path: GlobalPath, moving: MovingObstacles) -> None:
    pos = log.pos
    log.scenario = scenario
    log.least_static, log.static_min = static_clearances(scenario, pos)
    log.clear_moving = moving.clearance(pos, log.t).reshape(pos.shape[0], moving.count)
    log.clear_ground = above_ground(scenario.terrain, pos)
    log.deviation = path.exact_distances(pos)


def simulate(
    scenario: Scenario,
    path: GlobalPath,
    moving: MovingObstacles | None = None,
    limits: UavLimits | None = None,
    params: DwaParams | None = None,
    time_limit: float | None = None,
) -> Flight:
    """Fly from the scenario's start (at rest) until the goal is within tolerance or the time limit passes."""
    moving = moving or MovingObstacles()
    limits = limits or UavLimits()
    params = params or DwaParams()
    planner = DwaPlanner(scenario, path, limits, params, moving)
    if time_limit is None:
        time_limit = 3.0 * path.length / limits.max_speed + 60.0
    check_flight_steps(time_limit, limits.dt)
    p = absolute_point(scenario, scenario.start)
    v = np.zeros(3)
    max_steps = math.ceil(time_limit / limits.dt - 1e-9)
    n = max_steps + 1
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    adm = np.full(n, -1, dtype=np.int64)
    fea = np.full(n, -1, dtype=np.int64)
    brk = np.zeros(n, dtype=bool)
    tier = np.full(n, -1, dtype=np.int64)
    vis = np.zeros(n, dtype=np.int64)
    ms = np.zeros(n)
    pos[0], vel[0] = p, v
    reached = False
    k = 0
    while True:
        if float(np.linalg.norm(planner.goal - p)) <= params.goal_tolerance:
            reached = True
            break
        if k >= max_steps:
            break
        tic = time.perf_counter()
        d = planner.control(p, v, k * limits.dt)
        ms[k + 1] = (time.perf_counter() - tic) * 1e3
        p, v = step(p, v, d.u, limits.dt)
        k += 1
        pos[k], vel[k] = p, v
        adm[k], fea[k], brk[k], vis[k] = d.admissible, d.feasible, d.braked, d.visible
        tier[k] = d.tier
    rows = k + 1
    log = FlightLog(
        np.arange(rows, dtype=np.float64) * limits.dt,
        pos[:rows],
        vel[:rows],
        adm[:rows],
        fea[:rows],
        brk[:rows],
        tier[:rows],
        vis[:rows],
        ms[:rows],
    )
    _fill_clearances(log, scenario, path, moving)
    reference = planner.path if planner.path is not path else None
    flight = Flight(scenario, path, moving, limits, params, log, reached, float(time_limit), reference=reference)
    flight.metrics = flight_metrics(flight)
    return flight


def _min_or_none(a: FloatArray) -> float | None:
    return float(a.min()) if a.size else None


def flight_metrics(flight: Flight) -> dict[str, Any]:
    """Reached, time, length, minimum clearances, deviation (from the global path), the reference's largest shift
    from it, infeasible steps, collisions, timing."""
    log = flight.log
    steps = log.t.shape[0] - 1
    length = float(np.linalg.norm(np.diff(log.pos, axis=0), axis=1).sum())
    hit_static = log.least_static < 0
    hit_moving = np.any(log.clear_moving < 0, axis=1) if log.clear_moving.size else np.zeros(steps + 1, bool)
    hit_ground = log.clear_ground < 0
    step_ms = log.step_ms[1:]
    names = flight.moving.names
    goal = absolute_point(flight.scenario, flight.scenario.goal)
    return {
        "reached_goal": bool(flight.reached),
        "time_s": float(log.t[-1]),
        "flown_length_m": length,
        "global_path_length_m": flight.path.length,
        "steps": int(steps),
        "final_distance_to_goal_m": float(np.linalg.norm(log.pos[-1] - goal)),
        "min_clearance_m": {
            "overall": float(log.clearance.min()),
            "static": [float(v) for v in log.static_min],
            "moving": {names[i]: _min_or_none(log.clear_moving[:, i]) for i in range(log.clear_moving.shape[1])},
            "ground": float(log.clear_ground.min()),
        },
        "max_deviation_m": float(log.deviation.max()),
        "reference_shift_m": float(flight.path.exact_distances(flight.reference.points).max())
        if flight.reference
        else 0.0,
        "mean_deviation_m": float(log.deviation.mean()),
        "steps_without_feasible_sample": int(np.count_nonzero(log.feasible[1:] == 0)),
        "stopping_tier_steps": int(np.count_nonzero(log.tier == 2)),
        "emergency_tier_steps": int(np.count_nonzero(log.tier == 3)),
        "brake_steps": int(np.count_nonzero(log.braked)),
        "collisions": int(np.count_nonzero(hit_static | hit_moving | hit_ground)),
        "collision_steps": {
            "static": int(np.count_nonzero(hit_static)),
            "moving": int(np.count_nonzero(hit_moving)),
            "ground": int(np.count_nonzero(hit_ground)),
        },
        "max_speed_mps": float(np.linalg.norm(log.vel, axis=1).max()),
        "max_accel_mps2": float(np.linalg.norm(np.diff(log.vel, axis=0), axis=1).max() / flight.limits.dt)
        if steps
        else 0.0,
        "ms_per_step": {
            "mean": float(step_ms.mean()) if steps else 0.0,
            "p95": float(np.percentile(step_ms, 95)) if steps else 0.0,
            "max": float(step_ms.max()) if steps else 0.0,
        },
    }


def flight_record(flight: Flight, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """flight.json: metrics, parameters, scene and global path."""
    return {
        "scenario": flight.scenario.name,
        # The unit of every length along the map in metrics (its *_m keys included), as result.json says it.
        "map_units": flight.scenario.describe()["map_units"],
        "metrics": flight.metrics,
        "limits": {"max_speed": flight.limits.max_speed, "max_accel": flight.limits.max_accel, "dt": flight.limits.dt},
        "dwa": flight.params.to_dict(),
        "time_limit_s": flight.time_limit,
        "moving_obstacles": flight.moving.to_list(),
        "static_obstacles": flight.scenario.obstacles.rows().tolist(),
        **({"static_prisms": prisms_to_list(flight.scenario.prisms)} if flight.scenario.prisms.count else {}),
        "global_path": flight.path.simplified.tolist(),
        "global_path_loops_cut": [list(c) for c in flight.path.loops_cut],
        "reference_path": flight.reference.simplified.tolist() if flight.reference else None,
        **(extra or {}),
    }


def write_trajectory_csv(flight: Flight, path: str | os.PathLike[str]) -> Path:
    """trajectory.csv: t, x, y, z, vx, vy, vz, clearance, then per-kind clearances, deviation, decision info."""
    log = flight.log
    out = Path(path)
    with out.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "t",
                "x",
                "y",
                "z",
                "vx",
                "vy",
                "vz",
                "clearance",
                "clearance_static",
                "clearance_moving",
                "clearance_ground",
                "deviation",
                "admissible_samples",
                "feasible_samples",
                "tier",
                "visible_moving",
            ]
        )
        cs = log.least_static
        cm = log.clear_moving.min(axis=1) if log.clear_moving.size else np.full(log.t.shape, np.inf)
        clearance = log.clearance
        # repr: the shortest text that reads back to the same double (positions are exact, as in path.csv)
        for i in range(log.t.shape[0]):
            w.writerow(
                [
                    repr(float(log.t[i])),
                    *(repr(float(v)) for v in log.pos[i]),
                    *(repr(float(v)) for v in log.vel[i]),
                    *(repr(float(v)) for v in (clearance[i], cs[i], cm[i], log.clear_ground[i], log.deviation[i])),
                    int(log.admissible[i]),
                    int(log.feasible[i]),
                    int(log.tier[i]),
                    int(log.visible[i]),
                ]
            )
    return out


def write_flight_json(flight: Flight, path: str | os.PathLike[str], extra: dict[str, Any] | None = None) -> Path:
    """flight.json (infinite clearances, e.g. with no obstacle of a kind, are written as null)."""
    out = Path(path)

    def clean(obj: Any) -> Any:
        if isinstance(obj, float) and not math.isfinite(obj):
            return None
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple):
            return [clean(v) for v in obj]
        return obj

    out.write_text(readable_json(clean(flight_record(flight, extra))), encoding="utf-8")
    return out
