"""OMPL's optimal sampling-based planners on a scenario: state space, validity callbacks, solve, simplify.

Requires the optional extra (``pip install 'uavplan[ompl]'``). The planner searches absolute
(x, y, z) for the shortest path (``PathLengthOptimizationObjective``, the 3-D length the flight
cost calls F1) that :class:`~uavplan.sampling.validity.ValidityModel` accepts, for a wall-time
budget or a number of motion checks. Motions are tested exactly by a ``MotionValidator``
subclass (no interpolation resolution).

Seeding: OMPL has one process-wide seed, settable only before its first random draw, so the
seed of the first plan in a process takes effect and later plans in the same process continue
OMPL's sequence. A plan bounded by time also depends on the machine's speed; a plan bounded by
``checks`` in a fresh process is reproducible.

nanobind prints a leak report at exit for every bound object still alive then. :func:`solve` keeps
all OMPL objects (setup, space, planner, the Python validity callbacks) local and returns only
numpy arrays, so they are freed when it returns and nothing is reported. The module's own objects in
reference cycles are freed by the collector at exit, which is why the ``uavplan`` script does not
``gc.freeze()`` after OMPL ran (see :func:`uavplan.cli.main`).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import geometry
from ..errors import ParameterError, UavplanError
from ..scenario import Scenario

if TYPE_CHECKING:  # the numba kernels load with the first plan, not with the registry
    from .validity import ValidityModel

FloatArray = NDArray[np.float64]

#: Registry name suffix -> OMPL geometric planner class name.
PLANNERS: dict[str, str] = {
    "rrtstar": "RRTstar",
    "informedrrtstar": "InformedRRTstar",
    "bitstar": "BITstar",
    "aitstar": "AITstar",
}

INSTALL_HINT = "pip install 'uavplan[ompl]'"


class OmplUnavailableError(UavplanError):
    """The optional ``ompl`` package (or one of its planners) is not available."""


@functools.cache
def ompl_modules() -> tuple[Any, Any, Any]:
    """``(ompl.base, ompl.geometric, ompl.util)``, imported once, with OMPL's console output at warnings."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        raise OmplUnavailableError(f"the OMPL planners need the optional extra: {INSTALL_HINT}") from None
    ou.setLogLevel(ou.LOG_ERROR)
    return ob, og, ou


def planner_class(key: str) -> Any:
    """The OMPL planner class for a key of :data:`PLANNERS` (a clear error when these bindings lack it)."""
    _, og, _ = ompl_modules()
    name = PLANNERS[key]
    cls = getattr(og, name, None)
    if cls is None:
        have = ", ".join(k for k, v in PLANNERS.items() if hasattr(og, v))
        raise OmplUnavailableError(f"the installed ompl Python bindings do not expose {name} (available here: {have})")
    return cls


@dataclass
class OmplSolution:
    """A planner's answer: its polyline (absolute, start to goal) and how it was found."""

    polyline: FloatArray  # (k, 3) absolute x, y, z; start and goal included
    exact: bool  # reached the goal (an approximate solution stops short of it)
    solve_s: float
    simplify_s: float
    state_checks: int
    motion_checks: int
    raw_vertices: int  # before simplification
    seed: int  # OMPL's process-wide seed (set by the first plan of the process)

    @property
    def checks_per_s(self) -> float:
        """State plus motion validity checks per second of planning."""
        total = self.solve_s + self.simplify_s
        return (self.state_checks + self.motion_checks) / total if total > 0 else 0.0

    def describe(self) -> dict[str, Any]:
        """JSON-friendly facts (for result files)."""
        return {
            "exact_solution": self.exact,
            "solve_s": self.solve_s,
            "simplify_s": self.simplify_s,
            "state_checks": self.state_checks,
            "motion_checks": self.motion_checks,
            "checks_per_s": self.checks_per_s,
            "raw_vertices": self.raw_vertices,
            "vertices": int(self.polyline.shape[0]),
            "ompl_seed": self.seed,
        }


_SEEDED: list[int] = []


def _seed_once(ou: Any, seed: int) -> int:
    """Seed OMPL's process-wide generator on the first plan; return the seed in effect (0: OMPL's own)."""
    if not _SEEDED:
        ou.RNG.setSeed(max(int(seed), 1))
        _SEEDED.append(int(ou.RNG.getSeed()))
    return _SEEDED[0]


def absolute_endpoints(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
    """Start and goal with absolute altitude."""
    ends = geometry.absolute(scenario.terrain, np.vstack([scenario.start, scenario.goal]))
    return ends[0], ends[1]


def solve(
    scenario: Scenario,
    planner: str,
    *,
    time_s: float,
    seed: int,
    checks: int | None = None,
    simplify_share: float = 0.1,
    planner_range: float | None = None,
    model: ValidityModel | None = None,
    first_solution_cap: float = 1.0,
) -> OmplSolution:
    """Run one OMPL planner on ``scenario`` for ``time_s`` seconds in total (or ``checks`` motion checks).

    ``simplify_share`` of the time goes to OMPL's path simplifier (shortcutting with the same
    validity). Without an exact solution at the end of the budget the planner keeps going until its first
    one, for at most ``first_solution_cap`` times the budget (1: stop at the budget). Raises
    :class:`OmplUnavailableError` without the extra.
    """
    if planner not in PLANNERS:
        raise ParameterError(f"unknown OMPL planner '{planner}'; expected one of {', '.join(PLANNERS)}")
    if not time_s > 0:
        raise ParameterError(f"the OMPL planner time must be > 0 s, got {time_s:g}")
    ob, og, ou = ompl_modules()
    cls = planner_class(planner)
    from .validity import ValidityModel

    seeded = _seed_once(ou, int(seed))
    model = model or ValidityModel.of(scenario)
    start, goal = absolute_endpoints(scenario)
    model.motion_valid(*start, *goal)  # compiles (or loads) the numba kernels before the clock starts

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i, (lo, hi) in enumerate((scenario.terrain.x_range, scenario.terrain.y_range, model.z_bounds())):
        bounds.setLow(i, lo)
        bounds.setHigh(i, hi)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    counts = [0, 0]
    state_ok, motion_ok = model.state_valid, model.motion_valid

    def state_valid(s: Any) -> bool:
        counts[0] += 1
        return state_ok(s[0], s[1], s[2])

    setup.setStateValidityChecker(state_valid)
    si = setup.getSpaceInformation()

    class ExactMotions(ob.MotionValidator):  # type: ignore[name-defined]
        """The exact segment test (no sampling resolution)."""

        def checkMotion(self, a: Any, b: Any) -> bool:  # OMPL's method name
            counts[1] += 1
            return motion_ok(a[0], a[1], a[2], b[0], b[1], b[2])

    validator = ExactMotions(si)
    si.setMotionValidator(validator)
    s0, s1 = space.allocState(), space.allocState()
    for i in range(3):
        s0[i], s1[i] = float(start[i]), float(goal[i])
    setup.setStartAndGoalStates(s0, s1)
    setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algo = cls(si)
    if planner_range is not None and hasattr(algo, "setRange"):
        algo.setRange(float(planner_range))
    setup.setPlanner(algo)

    t0 = time.perf_counter()
    deadline = t0 + time_s * (1.0 - simplify_share)
    cap = max(float(first_solution_cap), 1.0)
    if cap > 1.0:
        # The planners publish a solution to the problem definition only when they return; their best cost is
        # finite as soon as a path reaches the goal.
        if not hasattr(algo, "bestCost"):
            raise ParameterError(f"OMPL {PLANNERS[planner]} does not report its best cost; use first_solution_cap=1")

        def found() -> bool:
            return math.isfinite(float(algo.bestCost().value()))

        last_chance = t0 + cap * time_s * (1.0 - simplify_share)
        if checks is not None:
            limit, most = int(checks), int(cap * checks)
            status = setup.solve(
                ob.PlannerTerminationCondition(lambda: counts[1] >= most or (counts[1] >= limit and found()))
            )
        else:
            status = setup.solve(
                ob.PlannerTerminationCondition(
                    lambda: (now := time.perf_counter()) >= last_chance or (now >= deadline and found())
                )
            )
    elif checks is not None:
        limit = int(checks)
        status = setup.solve(ob.PlannerTerminationCondition(lambda: counts[1] >= limit))
    else:
        status = setup.solve(ob.PlannerTerminationCondition(lambda: time.perf_counter() >= deadline))
    solve_s = time.perf_counter() - t0
    exact = bool(setup.haveExactSolutionPath())
    if not bool(setup.haveSolutionPath()):
        return OmplSolution(np.vstack([start, goal]), False, solve_s, 0.0, counts[0], counts[1], 0, seeded)
    raw = setup.getSolutionPath().getStateCount()
    t1 = time.perf_counter()
    if exact and simplify_share > 0:
        # Bounded by checks, simplify fully (0 = no time limit), so the whole plan is deterministic.
        setup.simplifySolution(0.0 if checks is not None else time_s * simplify_share)
    simplify_s = time.perf_counter() - t1
    path = setup.getSolutionPath()
    poly = np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])
    if not exact:  # an approximate solution stops short of the goal: the cost scores the rest as a straight segment
        poly = np.vstack([poly, goal])
    del status
    return OmplSolution(poly, exact, solve_s, simplify_s, counts[0], counts[1], int(raw), seeded)
