"""One run of a study on whatever process gets it (a local worker or a cluster machine): a record or a failure.

Each process warms up once per algorithm, repair style and waypoint count (a tiny run that compiles
the numba kernels) before it times anything, so a run's wall time is the optimiser's alone.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from dataclasses import dataclass
from typing import Any

from ..errors import InfeasibleScenarioError, ScenarioError, UavplanError
from ..scenario import Scenario
from .records import RunRecord, history_grid, history_on_grid
from .tasks import Task, package_version, scenario_hash

#: Warm-up size: enough for one initial population and one iteration of every optimiser.
_WARM_POP = 8
_warmed: set[tuple[Any, ...]] = set()
#: Fields a record takes from its task unchanged.
_SHARED_FIELDS = (
    "run_id", "experiment", "label", "algorithm", "scenario", "case", "scenario_hash", "waypoints", "run_index",
    "pop_size", "budget", "profile", "repair_style",
)  # fmt: skip
_scenarios: dict[tuple[str, int, str | None, float | None, str | None], tuple[Scenario, str]] = {}


@dataclass(frozen=True)
class Failure:
    """A run that raised: its task and a one-line reason (the traceback's last lines in ``detail``).

    ``lost`` marks a run lost to the infrastructure (a worker process or the Dask scheduler gone), not
    one that raised by itself; either is kept as a failure and retried when the grid is run again.
    """

    task: Task
    message: str
    detail: str = ""
    lost: bool = False


def limit_threads() -> None:
    """One thread per process for numpy/numba: the grid's parallelism is its processes."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # a missing or odd BLAS is no reason to lose a run
        pass


def _scenario(task: Task) -> Scenario:
    """The task's scenario, loaded once per process and checked against the hash the client computed."""
    key = (task.scenario, task.waypoints, task.dem, task.margin, task.ground_clearance)
    if key not in _scenarios:
        sc = task.resolve()
        _scenarios[key] = (sc, scenario_hash(sc))
    sc, digest = _scenarios[key]
    if digest != task.scenario_hash:
        raise ScenarioError(
            f"{task.scenario} (n = {task.waypoints}) on this machine has content hash {digest[:12]}..., "
            f"the client's has {task.scenario_hash[:12]}...: a different DEM or scenario file"
        )
    return sc


def _plan(task: Task, sc: Scenario, pop_size: int, budget: int) -> Any:
    from ..planner import plan_path

    # The warm-up shrinks the population; planners without one (OMPL) have no pop_size to shrink.
    params = {**task.params, "pop_size": pop_size} if "pop_size" in task.params else dict(task.params)
    return plan_path(
        sc,
        task.algorithm,
        pop_size=pop_size,
        evaluations=budget,
        seed=task.seed,
        profile=task.profile,
        params=params,
        encoding=task.encoding,
        repair_style=task.repair_style,  # type: ignore[arg-type]
        smoothing="none",  # the flight path is not part of a study record; smoothing it would only cost time
    )


def warm_up(task: Task, sc: Scenario) -> None:
    """Compile what the task's run will call, on a tiny budget, once per process (not timed, not recorded)."""
    key = (task.algorithm, task.repair_style, task.profile, task.waypoints)
    if key in _warmed:
        return
    _warmed.add(key)
    try:
        _plan(task, sc, _WARM_POP, 3 * _WARM_POP)
    except Exception:  # e.g. a population too small for this algorithm; the real run reports real problems
        pass


def execute(task: Task) -> RunRecord | Failure:
    """Run one task; an exception becomes a :class:`Failure` so one bad run does not stop a grid."""
    limit_threads()
    try:
        sc = _scenario(task)
        warm_up(task, sc)
        t0 = time.perf_counter()
        plan = _plan(task, sc, task.pop_size, task.budget)
    except InfeasibleScenarioError as exc:
        # No feasible start among the repaired random candidates: a result of the cell (an infeasible run,
        # as the paper counts it), not an error to retry; the same seed would find none again.
        never = tuple(math.inf for _ in history_grid(task.budget))
        return record_of(task, math.inf, {}, exc.evaluations, time.perf_counter() - t0, [], never)
    except Exception as exc:
        message = " ".join(str(exc).split()) if isinstance(exc, UavplanError) else f"{type(exc).__name__}: {exc}"
        detail = "".join(traceback.format_exception(exc)[-3:])
        return Failure(task, " ".join(message.split()), detail)
    res = plan.result
    grid = history_grid(task.budget)
    history = history_on_grid(res.history, res.history_evaluations, grid)
    # A seeded run (init=ompl) spent its seeds' planning time before the optimiser's clock started.
    offset = float(res.info.get("init", {}).get("time_s", 0.0))
    timed = res.history_seconds.shape == res.history.shape  # a planner scored once (OMPL) keeps no times
    seconds = history_on_grid(res.history_seconds + offset, res.history_evaluations, grid) if timed else ()
    return record_of(
        task,
        res.cost,
        res.info.get("terms", {}),
        res.evaluations,
        res.wall_time,
        plan.points.tolist(),
        tuple(float(v) for v in history),
        tuple(float(v) for v in seconds),
    )


def record_of(
    task: Task,
    cost: float,
    terms: dict[str, float],
    evaluations: int,
    wall_time_s: float,
    path: list[list[float]],
    history: tuple[float, ...] = (),
    history_seconds: tuple[float, ...] = (),
) -> RunRecord:
    """The record of a finished task."""
    shared = {name: getattr(task, name) for name in _SHARED_FIELDS}
    return RunRecord(
        **shared,
        params=dict(task.params),
        seed=task.base_seed,
        encoding=dict(task.encoding_overrides),
        version=package_version(),
        cost=float(cost) if math.isfinite(cost) else math.inf,
        feasible=bool(math.isfinite(cost)),
        terms={k: float(v) for k, v in terms.items()},
        evaluations=int(evaluations),
        wall_time_s=float(wall_time_s),
        path=path,
        history=history,
        history_seconds=history_seconds,
        sweep=dict(task.sweep),
        config=task.identity(),
        host=socket.gethostname(),
    )
