"""Seeding an optimiser's initial population with OMPL paths (``--param init=ompl``), the rest drawn as usual.

Each OMPL path, converted to n waypoints, enters through the inverse spherical encoding
(:meth:`~uavplan.encoding.SphericalEncoding.encode`); a path whose steps leave the encoding's
bounds is clipped there, so its decoding is then a different (nearby) path. The remaining
members are the paper's uniform, repaired start. Every member is evaluated and charged to the
run's budget as an ordinary initial population.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..optimisers.base import InitialPopulation
from ..problem import PathProblem

FloatArray = NDArray[np.float64]

#: The planner-level parameters that choose the initial population (taken out before the optimiser's own).
INIT_KEYS = ("init", "init_planner", "init_time", "init_paths")

#: Default share of the default OMPL time (the ACOSRA_R median) spent on the OMPL seeds.
DEFAULT_INIT_SHARE = 0.25


@dataclass(frozen=True)
class InitSpec:
    """Where the initial population comes from: ``uniform`` (the paper's) or ``ompl`` seeds plus uniform."""

    source: Literal["uniform", "ompl"] = "uniform"
    planner: str = "bitstar"
    time: float | None = None  # total OMPL seconds for all seeds; None: DEFAULT_INIT_SHARE × default_time_s(n)
    paths: int = 1  # independent OMPL plans, each time / paths seconds


def split_init_params(params: Mapping[str, Any] | None) -> tuple[InitSpec, dict[str, Any]]:
    """The initial-population settings among ``--param`` values, checked, and the optimiser's own parameters."""
    rest = dict(params or {})
    given = {k: rest.pop(k) for k in INIT_KEYS if k in rest}
    source = given.get("init", "uniform")
    if source not in ("uniform", "ompl"):
        raise ParameterError(f"parameter init: expected 'uniform' or 'ompl', got {source!r}")
    planner = given.get("init_planner", "bitstar")
    from .ompl_planner import PLANNERS

    if planner not in PLANNERS:
        raise ParameterError(f"parameter init_planner: expected one of {', '.join(PLANNERS)}, got {planner!r}")
    t = given.get("init_time")
    if t is not None and (isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t <= 0):
        raise ParameterError(f"parameter init_time: expected a number of seconds > 0, got {t!r}")
    paths = given.get("init_paths", 1)
    if isinstance(paths, bool) or not isinstance(paths, int) or paths < 1:
        raise ParameterError(f"parameter init_paths: expected a whole number >= 1, got {paths!r}")
    if source == "uniform" and len(given) > ("init" in given):
        raise ParameterError("parameters init_planner, init_time and init_paths need init=ompl")
    return InitSpec(source, planner, None if t is None else float(t), paths), rest


@dataclass
class SeededInitial:
    """An initial population with OMPL seeds, and what the seeds were."""

    population: InitialPopulation
    time_s: float
    seeds: list[dict[str, Any]] = field(default_factory=list)


def ompl_initial_population(problem: PathProblem, size: int, rng: np.random.Generator, spec: InitSpec) -> SeededInitial:
    """``spec.paths`` OMPL paths (encoded) and ``size - paths`` of the paper's uniform repaired start, evaluated."""
    from .planners import OmplParams, default_time_s, plan_with_ompl
    from .validity import ValidityModel

    tic = time.perf_counter()
    sc = problem.scenario
    total = spec.time if spec.time is not None else DEFAULT_INIT_SHARE * default_time_s(sc.n_waypoints)
    params = OmplParams(planner=spec.planner, time=total / spec.paths)  # type: ignore[arg-type]
    model = ValidityModel.of(sc)
    seeds, genomes = [], []
    for _ in range(min(spec.paths, size)):
        plan = plan_with_ompl(sc, params, int(rng.integers(1, 2**31 - 1)), model)
        g, clipped = problem.encoding.encode_rows(plan.waypoints.waypoints[None])
        genomes.append(g[0])
        seeds.append({"ompl_cost": plan.cost if math.isfinite(plan.cost) else None, "encodable": not bool(clipped[0])})
    rest = problem.sample_initial(size - len(genomes), rng)
    pop = np.vstack([np.asarray(genomes).reshape(-1, problem.dim), rest])
    f = problem.evaluate(pop)
    for s, v in zip(seeds, f[: len(seeds)].tolist(), strict=True):
        cost = problem.cost_of(v)  # a cost, never a feasibility-rule value (flight mode)
        s["cost_as_encoded"] = cost if math.isfinite(cost) else None
    return SeededInitial(InitialPopulation(pop, f, pop.shape[0]), time.perf_counter() - tic, seeds)
