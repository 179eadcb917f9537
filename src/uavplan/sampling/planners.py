"""OMPL's planners on the optimisers' protocol: ``ompl-rrtstar``, ``-informedrrtstar``, ``-bitstar``, ``-aitstar``.

The budget is planner wall time (``time``, default :func:`default_time_s`, the median ACOSRA_R
run time at that n) or a number of motion checks (``checks``). The planner's polyline becomes
exactly n interior waypoints (:func:`~uavplan.sampling.convert.to_waypoints`) scored with the
flight cost, so its cost is comparable with every optimiser's; the polyline itself is kept as
the flight path. ``ompl`` is imported only when a planner is built.

In flight mode (:attr:`~uavplan.scenario.Scenario.flight_mode`) the verdict is about the path that is flown:
when the n waypoints are valid they are the flight path (``scored: waypoints``), and when no choice of n
waypoints reproduces the planner's valid polyline, the polyline itself is scored and flown (``scored:
polyline``; its cost then sums over its own vertices). A planner without an exact solution at the end of its
budget keeps planning for a first one, up to ``first_solution_cap`` times the budget.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from .. import geometry
from ..cost import evaluate_paths
from ..errors import ParameterError
from ..optimisers.base import (
    Callback,
    InitialPopulation,
    Optimiser,
    OptimiseResult,
    Positive,
    PositiveInt,
    Progress,
    Run,
    register,
)
from ..problem import PathProblem, Problem
from ..scenario import Scenario
from .ompl_planner import PLANNERS, OmplSolution, planner_class, solve

if TYPE_CHECKING:  # numba kernels: loaded with the first plan, not with the registry
    from .convert import Waypoints
    from .validity import ValidityModel

FloatArray = NDArray[np.float64]

#: Median ACOSRA_R optimiser time (s) at the paper budget (500 × 201 evaluations) by n: paper cases 1, 4, 7,
#: seed 1, on the project's shared 2-core machine, one core (``taskset -c 1 python benchmarks/vs_ompl.py
#: --acosrar-times 10,20,30 --cases 1,4,7 --seeds 1``; 0.30-0.32, 0.52-0.56, 0.75-0.79 s in two calls of
#: 2026-12-15; the table held 0.35, 0.61, 0.89 s before that day's kernels, and 0.49, 0.71, 1.46 s before
#: 2026-12-14's). Under load the same runs take longer, which is why the comparison gives every planner the
#: time ACOSRA_R took in the same cell. Between the rows it is interpolated, beyond n = 30 scaled with n.
ACOSRAR_MEDIAN_TIME_S: dict[int, float] = {10: 0.31, 20: 0.54, 30: 0.77}


def default_time_s(n: int) -> float:
    """The default planner time at n waypoints: the median ACOSRA_R run time (:data:`ACOSRAR_MEDIAN_TIME_S`)."""
    ns = sorted(ACOSRAR_MEDIAN_TIME_S)
    ts = [ACOSRAR_MEDIAN_TIME_S[k] for k in ns]
    if n > ns[-1]:
        return ts[-1] * n / ns[-1]
    return float(np.interp(n, ns, ts))


@dataclass(frozen=True)
class OmplParams:
    """Settings of an OMPL planner run."""

    planner: Literal["rrtstar", "informedrrtstar", "bitstar", "aitstar"] = "bitstar"
    time: Positive | None = None  # planner wall time in s; None: default_time_s(n)
    checks: PositiveInt | None = None  # stop after this many motion checks instead of the time (reproducible)
    simplify_share: Annotated[float, Field(ge=0, lt=1)] = 0.1  # of the time, for OMPL's path simplifier
    range: Positive | None = None  # longest edge of the tree planners (None: OMPL's default)
    # flight mode: without an exact solution at the budget's end, keep planning up to this many times the budget
    first_solution_cap: Annotated[float, Field(ge=1)] = 50.0


@dataclass(frozen=True)
class OmplPlan:
    """One OMPL plan converted to n waypoints and scored."""

    solution: OmplSolution
    waypoints: Waypoints
    cost: float
    terms: dict[str, Any]
    time_s: float
    path: FloatArray  # what ``cost`` scores: start, waypoints (or the polyline's vertices), goal; z above ground
    scored: str  # "waypoints" (the n waypoints) or "polyline" (flight mode: the planner's polyline itself)


def plan_with_ompl(scenario: Scenario, params: OmplParams, seed: int, model: ValidityModel | None = None) -> OmplPlan:
    """Plan on ``scenario``, convert to exactly n waypoints and score them with the flight cost."""
    from .convert import to_waypoints
    from .validity import ValidityModel

    model = model or ValidityModel.of(scenario)
    budget = params.time if params.time is not None else default_time_s(scenario.n_waypoints)
    sol = solve(
        scenario,
        params.planner,
        time_s=budget,
        seed=seed,
        checks=params.checks,
        simplify_share=params.simplify_share,
        planner_range=params.range,
        model=model,
        first_solution_cap=params.first_solution_cap if scenario.flight_mode else 1.0,
    )
    wps = to_waypoints(model, sol.polyline, scenario.n_waypoints)
    path = np.vstack([scenario.start, wps.waypoints, scenario.goal])
    scored = "waypoints"
    if scenario.flight_mode and not wps.valid:
        # no n waypoints reproduce the valid polyline: score (and fly) the polyline itself
        path = sol.polyline.copy()
        path[:, 2] = geometry.above_ground(scenario.terrain, sol.polyline)
        path[0], path[-1] = scenario.start, scenario.goal
        scored = "polyline"
    res = evaluate_paths(scenario, path[1:-1][None], check=False)
    return OmplPlan(sol, wps, float(res.total[0]), res.row(0), budget, path, scored)


class OmplPlanner(Optimiser):
    """An OMPL planner: time-budgeted, scored with the flight cost at exactly n waypoints."""

    name = "ompl-bitstar"
    Params = OmplParams
    params: OmplParams

    def __init__(self, params: Any | None = None, **overrides: Any) -> None:
        super().__init__(params, **overrides)
        planner_class(self.params.planner)  # a one-line error now when ompl (or this planner) is missing

    def run(
        self,
        problem: Problem,
        budget: int,
        rng: np.random.Generator,
        initial: InitialPopulation | None = None,
        callback: Callback | None = None,
    ) -> OptimiseResult:
        """Plan for the time budget (``budget``, in evaluations, does not apply: one evaluation scores the path)."""
        if not isinstance(problem, PathProblem):
            raise ParameterError(f"{self.name} plans paths: it needs a path problem, not {problem.name}")
        tic = time.perf_counter()
        sc = problem.scenario
        plan = plan_with_ompl(sc, self.params, int(rng.integers(1, 2**31 - 1)))
        x, clipped = problem.encoding.encode_rows(plan.waypoints.waypoints[None])
        problem.evaluations += 1
        if callback is not None:
            callback(Progress(1, 1, 1, plan.cost))
        polyline_rel = plan.solution.polyline.copy()
        polyline_rel[:, 2] = geometry.above_ground(sc.terrain, plan.solution.polyline)
        params = {**dataclasses.asdict(self.params), "time": plan.time_s}
        info: dict[str, Any] = {
            "path": plan.path,
            "terms": plan.terms,
            "budget_kind": "time",
            "time_budget_s": plan.time_s,
            # flight mode flies what was scored; the paper's comparison scores n waypoints and flies the polyline
            "flight_polyline": plan.path if sc.flight_mode else polyline_rel,
            "ompl": {
                "planner": PLANNERS[self.params.planner],
                **plan.solution.describe(),
                "scored": plan.scored,
                "conversion": plan.waypoints.method,
                "conversion_valid": plan.waypoints.valid,
                "encodable": not bool(clipped[0]),
                "polyline_abs": plan.solution.polyline.tolist(),
            },
        }
        cost = plan.cost
        return OptimiseResult(
            algorithm=self.name,
            params=params,
            x=x[0],
            cost=cost,
            evaluations=1,
            budget=1,
            iterations=1,
            wall_time=time.perf_counter() - tic,
            history=np.array([cost]),
            history_evaluations=np.array([1], dtype=np.int64),
            info=info,
        )

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        raise NotImplementedError("OMPL planners override run(); they have no population search")


_REFS = {
    "rrtstar": "Karaman & Frazzoli (2011), Sampling-based algorithms for optimal motion planning, IJRR 30(7)",
    "informedrrtstar": "Gammell, Srinivasa & Barfoot (2014), Informed RRT*, IROS",
    "bitstar": "Gammell, Barfoot & Srinivasa (2020), Batch Informed Trees (BIT*), IJRR 39(5)",
    "aitstar": "Strub & Gammell (2022), Adaptively Informed Trees (AIT*) and Effort Informed Trees (EIT*), IJRR 41(4)",
}

for _key, _cls_name in PLANNERS.items():
    register(
        f"ompl-{_key}",
        summary=f"OMPL {_cls_name}: shortest valid path in planner time, scored at n waypoints "
        "(optional extra: pip install 'uavplan[ompl]')",
        reference=_REFS[_key] + "; OMPL, Sucan, Moll & Kavraki (2012), IEEE RAM 19(4)",
        preset={"planner": _key},
    )(OmplPlanner)
