"""Optimisation problems evaluated a whole population at a time (pymoo's vectorised ``Problem`` idea).

A problem is a box [lower, upper] in R^dim and a vectorised cost. It does not count evaluations
itself; an optimiser run counts them against its budget (see ``optimisers.base.Run``), while
:attr:`Problem.evaluations` keeps the lifetime total.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .cost import Backend, CostBreakdown, evaluate_paths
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
    ) -> None:
        self.scenario = scenario
        self.encoding = SphericalEncoding.for_scenario(scenario)
        super().__init__(self.encoding.lower, self.encoding.upper)
        self.repair_params = repair or RepairParams()
        if init_repair is not None and init_repair not in REPAIR_OPERATORS:
            raise ValueError(f"unknown repair operator {init_repair!r}; expected one of {REPAIR_OPERATORS}")
        self.init_repair = init_repair
        self.backend: Backend = backend
        self.name = scenario.name

    def _evaluate(self, population: FloatArray) -> FloatArray:
        return self.evaluate_paths(population).cost.total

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
        """The Cartesian path and its cost terms."""
        ev = self.evaluate_paths(np.asarray(x, dtype=np.float64)[None])
        return {"path": self.path_points(x), "terms": ev.cost.row(0)}
