"""Optimisation problems evaluated a whole population at a time (pymoo's vectorised ``Problem`` idea).

A problem is a box [lower, upper] in R^dim and a vectorised cost. It does not count evaluations
itself; an optimiser run counts them against its budget (see ``optimisers.base.Run``), while
:attr:`Problem.evaluations` keeps the lifetime total.

Under the feasibility rules (Deb 2000; a flight-mode :class:`PathProblem`) :meth:`Problem.evaluate` returns a
value that orders solutions as those rules do: a feasible solution's cost, below :attr:`Problem.infeasible_from`,
and for an infeasible one ``infeasible_from + violation``. Every optimiser compares values only, so each ranks
by the rules unchanged; :meth:`Problem.cost_of` turns a value back into the cost reports show (+inf when infeasible).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .cost import Backend, CostBreakdown, evaluate_paths, path_violation
from .encoding import SphericalEncoding
from .repair import REPAIR_OPERATORS, RepairParams, repair_waypoints
from .scenario import Scenario

FloatArray = NDArray[np.float64]


class Problem(ABC):
    """A box-bounded minimisation problem with a vectorised objective (+inf marks infeasible)."""

    name: str = "problem"
    #: Names of the repair operators :meth:`repair` accepts (empty: no repair).
    repair_operators: tuple[str, ...] = ()
    #: The operator applied to freshly sampled initial populations (None: no repair).
    init_repair: str | None = None
    #: Values of :meth:`evaluate` at or above this mark infeasible solutions; +inf: the paper's semantics (an
    #: infeasible solution is +inf), finite: the feasibility rules (the value above it is the violation).
    infeasible_from: float = math.inf

    def __init__(self, lower: FloatArray, upper: FloatArray) -> None:
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        if self.lower.shape != self.upper.shape or self.lower.ndim != 1:
            raise ValueError("lower and upper must be 1-D arrays of the same length")
        if np.any(self.lower > self.upper):
            raise ValueError("lower bound above upper bound")
        self.evaluations = 0

    @property
    def dim(self) -> int:
        """Number of decision variables."""
        return int(self.lower.shape[0])

    def evaluate(self, population: FloatArray) -> FloatArray:
        """Cost of every row of ``population`` (m, dim); never NaN (NaN is mapped to +inf)."""
        pop = np.atleast_2d(np.asarray(population, dtype=np.float64))
        if pop.shape[0] == 0:
            return np.empty(0)
        f = np.asarray(self._evaluate(pop), dtype=np.float64).reshape(pop.shape[0])
        self.evaluations += pop.shape[0]
        return np.where(np.isnan(f), np.inf, f)

    @abstractmethod
    def _evaluate(self, population: FloatArray) -> FloatArray:
        """Subclasses: the raw cost of each row."""

    @property
    def ranks_by_violation(self) -> bool:
        """True when infeasible solutions are ranked by their violation (the feasibility rules)."""
        return math.isfinite(self.infeasible_from)

    def cost_of(self, value: float) -> float:
        """The cost a value of :meth:`evaluate` stands for: itself when feasible, +inf when not."""
        return value if value < self.infeasible_from else math.inf

    def violation_of(self, value: float) -> float:
        """The violation a value of :meth:`evaluate` stands for: 0 when feasible, +inf without the rules."""
        if value < self.infeasible_from:
            return 0.0
        return value - self.infeasible_from if self.ranks_by_violation else math.inf

    def clip(self, population: FloatArray) -> FloatArray:
        """Clamp to the box."""
        return np.clip(population, self.lower, self.upper)

    def repair(self, population: FloatArray, operator: str, rng: np.random.Generator) -> FloatArray:
        """Move infeasible parts of each solution with the named operator; identity by default."""
        return population

    @property
    def repair_units(self) -> int:
        """How many parts (waypoints) of a solution :meth:`repair_per_unit` chooses an operator for."""
        return 1

    def repair_per_unit(self, population: FloatArray, choice: NDArray[np.intp], rng: np.random.Generator) -> FloatArray:
        """Repair part j of solution i with operator ``repair_operators[choice[i, j]]``; identity by default."""
        return population

    def sample_uniform(self, size: int, rng: np.random.Generator) -> FloatArray:
        """``size`` points uniform in the box."""
        return rng.uniform(self.lower, self.upper, size=(size, self.dim))

    def sample_initial(self, size: int, rng: np.random.Generator) -> FloatArray:
        """The paper's initial population: uniform in the box, then repaired with :attr:`init_repair`."""
        pop = self.sample_uniform(size, rng)
        if self.init_repair is not None:
            pop = self.repair(pop, self.init_repair, rng)
        return pop

    def describe(self, x: FloatArray) -> dict[str, Any]:
        """Problem-specific facts about one solution (for results); empty by default."""
        return {}


class FunctionProblem(Problem):
    """A plain vectorised test function on a box (sphere, Rastrigin, ...)."""

    def __init__(
        self, func: Callable[[FloatArray], FloatArray], lower: FloatArray, upper: FloatArray, name: str = "function"
    ) -> None:
        super().__init__(lower, upper)
        self.func = func
        self.name = name

    def _evaluate(self, population: FloatArray) -> FloatArray:
        return self.func(population)


@dataclass(frozen=True)
class PathEvaluation:
    """Decoded paths and their cost breakdown for a population."""

    waypoints: FloatArray
    cost: CostBreakdown


class PathProblem(Problem):
    """UAV path planning on a scenario: spherical decision vectors, batched flight cost, waypoint repair."""

    repair_operators = REPAIR_OPERATORS

    def __init__(
        self,
        scenario: Scenario,
        *,
        repair: RepairParams | None = None,
        init_repair: str | None = "y",
        backend: Backend = "auto",
        feasibility_rules: bool | None = None,
    ) -> None:
        """``feasibility_rules`` (None: the scenario's flight mode) ranks infeasible paths by their violation."""
        self.scenario = scenario
        self.encoding = SphericalEncoding.for_scenario(scenario)
        super().__init__(self.encoding.lower, self.encoding.upper)
        self.repair_params = repair or RepairParams()
        if init_repair is not None and init_repair not in REPAIR_OPERATORS:
            raise ValueError(f"unknown repair operator {init_repair!r}; expected one of {REPAIR_OPERATORS}")
        self.init_repair = init_repair
        self.backend: Backend = backend
        self.name = scenario.name
        if scenario.flight_mode if feasibility_rules is None else feasibility_rules:
            self.infeasible_from = cost_bound(scenario)

    def _evaluate(self, population: FloatArray) -> FloatArray:
        ev = self.evaluate_paths(population)
        total = ev.cost.total
        if self.ranks_by_violation:
            bad = np.flatnonzero(~np.isfinite(total))
            if bad.size:
                total = total.copy()
                v = path_violation(self.scenario, ev.waypoints[bad], backend=self.backend, check=False)
                total[bad] = self.infeasible_from + v.total
        return total

    def evaluate_paths(self, population: FloatArray) -> PathEvaluation:
        """Decode and score a population without counting it (for reports, not for search)."""
        wps = self.encoding.decode(population)
        return PathEvaluation(wps, evaluate_paths(self.scenario, wps, backend=self.backend, check=False))

    def repair(self, population: FloatArray, operator: str, rng: np.random.Generator) -> FloatArray:
        """Decode, move infeasible waypoints with operator 'x', 'y' or 'z', re-encode (clipped)."""
        wps = self.encoding.decode(population)
        fixed = repair_waypoints(self.scenario, wps, operator, rng, self.repair_params)
        return self.encoding.encode(fixed)

    @property
    def repair_units(self) -> int:
        """One operator choice per waypoint."""
        return int(self.scenario.n_waypoints)

    def repair_per_unit(self, population: FloatArray, choice: NDArray[np.intp], rng: np.random.Generator) -> FloatArray:
        """Decode, move each infeasible waypoint with its own operator (``choice``, (m, n)), re-encode (clipped).

        Every operator repairs the decoded population once and each waypoint keeps the result of its
        own operator, so a waypoint's move does not depend on the operators drawn for the others.
        """
        wps = self.encoding.decode(population)
        out = wps.copy()
        for index, operator in enumerate(self.repair_operators):
            chosen = choice == index
            if chosen.any():
                fixed = repair_waypoints(self.scenario, wps, operator, rng, self.repair_params)
                out[chosen] = fixed[chosen]
        return self.encoding.encode(out)

    def path_points(self, x: FloatArray) -> FloatArray:
        """Start, decoded waypoints and goal of one solution as (n + 2, 3), z above ground."""
        wps = self.encoding.decode(np.asarray(x, dtype=np.float64)[None])[0]
        return np.vstack([self.scenario.start, wps, self.scenario.goal])

    def describe(self, x: FloatArray) -> dict[str, Any]:
        """The Cartesian path and its cost terms (under the feasibility rules, an infeasible path's violation)."""
        ev = self.evaluate_paths(np.asarray(x, dtype=np.float64)[None])
        out: dict[str, Any] = {"path": self.path_points(x), "terms": ev.cost.row(0)}
        if self.ranks_by_violation and not ev.cost.feasible[0]:
            v = path_violation(self.scenario, ev.waypoints, backend=self.backend, check=False)
            out["violation"] = {
                "keep_out": float(v.keep_out[0]),
                "below": float(v.below[0]),
                "above": float(v.above[0]),
            }
        return out


def cost_bound(scenario: Scenario) -> float:
    """A value above the cost of every feasible path of the scenario (the feasibility rules' ``infeasible_from``).

    Each term has a bound: every segment is at most the map's diagonal through its altitude span, a feasible
    segment gains less than the danger distance from each cylinder and prism, a waypoint in the band is at most half its
    width from the middle, and a turn or climb change at most 180° each.
    """
    t, c = scenario.terrain, scenario.cost
    (x0, x1), (y0, y1) = t.x_range, t.y_range
    low = float(np.min(t.elevation)) + min(scenario.altitude[0], float(scenario.start[2]), float(scenario.goal[2]))
    high = float(np.max(t.elevation)) + max(scenario.altitude[1], float(scenario.start[2]), float(scenario.goal[2]))
    n = scenario.n_waypoints
    terms = (
        (n + 1) * math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (high - low) ** 2),
        (n + 1) * (scenario.obstacles.count + scenario.prisms.count) * c.danger_distance,
        n * 0.5 * (scenario.altitude[1] - scenario.altitude[0]),
        n * 360.0,
    )
    return 2.0 * sum(abs(w) * b for w, b in zip(c.weights, terms, strict=True)) + 1.0
