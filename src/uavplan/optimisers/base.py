"""The protocol every optimiser implements, the budget-keeping run, results and the registry.

An optimiser gets a :class:`~uavplan.problem.Problem`, a budget in fitness evaluations, a seeded
``numpy.random.Generator``, optionally a ready initial population and a callback. It spends the
budget through a :class:`Run`, which counts every evaluation, refuses to go over the budget,
keeps the best-so-far and the history. Adding an optimiser is one file: a ``Params`` dataclass,
an :class:`Optimiser` subclass with ``_search`` and a ``@register`` line.
"""

from __future__ import annotations

import dataclasses
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, get_type_hints

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from ..errors import BudgetError, InfeasibleScenarioError, ParameterError, UnknownAlgorithmError
from ..problem import Problem

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Progress:
    """What a callback sees after every iteration."""

    iteration: int
    evaluations: int
    budget: int
    best_cost: float


Callback = Callable[[Progress], None]


@dataclass(frozen=True)
class InitialPopulation:
    """An evaluated starting population and the evaluations it cost (charged to every run that uses it)."""

    x: FloatArray
    f: FloatArray
    evaluations: int

    def __post_init__(self) -> None:
        if self.x.ndim != 2 or self.f.shape != (self.x.shape[0],):
            raise ValueError("InitialPopulation: x must be (m, dim) and f (m,)")

    def best(self, k: int) -> tuple[FloatArray, FloatArray]:
        """Copies of the ``k`` best members and their costs, best first (stable: ties keep their order)."""
        order = np.argsort(self.f, kind="stable")[:k]
        return self.x[order].copy(), self.f[order].copy()


@dataclass
class OptimiseResult:
    """Outcome of one run, in the spirit of ``scipy.optimize.OptimizeResult``."""

    algorithm: str
    params: dict[str, Any]
    x: FloatArray
    cost: float
    evaluations: int
    budget: int
    iterations: int
    wall_time: float
    history: FloatArray  # best-so-far after the initial population (index 0) and after each iteration
    history_evaluations: NDArray[np.int64]  # evaluations spent at those points
    info: dict[str, Any] = field(default_factory=dict)  # problem facts about x (path, terms, ...)
    # wall seconds since the run started at those points (the time axis of an anytime curve)
    history_seconds: FloatArray = field(default_factory=lambda: np.empty(0))

    @property
    def feasible(self) -> bool:
        """True when the best cost is finite."""
        return math.isfinite(self.cost)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (infinite costs as ``None``)."""

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        info = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.info.items()}
        return {
            "algorithm": self.algorithm,
            "params": self.params,
            "cost": num(self.cost),
            "feasible": self.feasible,
            "evaluations": self.evaluations,
            "budget": self.budget,
            "iterations": self.iterations,
            "wall_time_s": self.wall_time,
            "x": self.x.tolist(),
            "history": {
                "best_cost": [num(v) for v in self.history],
                "evaluations": self.history_evaluations.tolist(),
                "seconds": self.history_seconds.tolist(),
            },
            **info,
        }


class Run:
    """Counts evaluations against a budget and keeps the best-so-far and its history.

    ``evaluate`` never spends more than what is left: callers shrink their last batch with
    :meth:`take` (a last partial iteration evaluates only what remains). Every iteration must pay
    for at least one evaluation on average, so :attr:`max_iterations` (the budget) caps the
    iterations: a loop that keeps going without spending raises :class:`BudgetError` instead of hanging.
    """

    def __init__(self, problem: Problem, budget: int, callback: Callback | None = None) -> None:
        if budget < 1:
            raise BudgetError(f"the evaluation budget must be at least 1, got {budget}")
        self.problem = problem
        self.budget = int(budget)
        self.used = 0
        self.iteration = 0
        self.max_iterations = self.budget
        self.best_x: FloatArray | None = None
        self.best_f = math.inf
        self._hist_f: list[float] = []
        self._hist_e: list[int] = []
        self._hist_t: list[float] = []
        self._callback = callback
        self._t0 = time.perf_counter()

    @property
    def remaining(self) -> int:
        """Evaluations left."""
        return self.budget - self.used

    @property
    def exhausted(self) -> bool:
        """True when nothing is left to spend."""
        return self.used >= self.budget

    def take(self, population: FloatArray) -> FloatArray:
        """The leading rows of ``population`` that the remaining budget can pay for."""
        return population[: max(self.remaining, 0)]

    def evaluate(self, population: FloatArray) -> FloatArray:
        """Evaluate (and pay for) every row; more rows than remain is a programming error."""
        pop = np.atleast_2d(population)
        if pop.shape[0] > self.remaining:
            raise BudgetError(f"asked to evaluate {pop.shape[0]} solutions with {self.remaining} evaluations left")
        f = self.problem.evaluate(pop)
        self.used += pop.shape[0]
        self._observe(pop, f)
        return f

    def charge(self, initial: InitialPopulation) -> None:
        """Account for an initial population evaluated elsewhere (shared between algorithms)."""
        if initial.evaluations > self.remaining:
            raise BudgetError(
                f"the initial population cost {initial.evaluations} evaluations, more than the budget of {self.budget}"
            )
        self.used += initial.evaluations
        self._observe(initial.x, initial.f)

    def _observe(self, pop: FloatArray, f: FloatArray) -> None:
        if f.size:
            i = int(np.argmin(f))
            if f[i] < self.best_f or self.best_x is None:
                self.best_f = float(f[i])
                self.best_x = np.array(pop[i], dtype=np.float64)

    def end_iteration(self) -> None:
        """Record the best-so-far; call once after the initial population and after every iteration."""
        self._hist_f.append(self.problem.cost_of(self.best_f))
        self._hist_e.append(self.used)
        self._hist_t.append(time.perf_counter() - self._t0)
        self.iteration = len(self._hist_f) - 1
        if self.iteration > self.max_iterations:
            raise BudgetError(
                f"iteration {self.iteration} of a run with a budget of {self.budget} evaluations: the optimiser "
                f"loop keeps iterating without spending its budget ({self.used} used)"
            )
        if self._callback is not None:
            self._callback(Progress(self.iteration, self.used, self.budget, self.problem.cost_of(self.best_f)))

    def result(self, algorithm: str, params: Mapping[str, Any]) -> OptimiseResult:
        """Package the run."""
        if self.best_x is None:
            raise BudgetError("the run evaluated nothing")
        return OptimiseResult(
            algorithm=algorithm,
            params=dict(params),
            x=self.best_x,
            cost=self.problem.cost_of(self.best_f),
            evaluations=self.used,
            budget=self.budget,
            iterations=self.iteration,
            wall_time=time.perf_counter() - self._t0,
            history=np.asarray(self._hist_f, dtype=np.float64),
            history_evaluations=np.asarray(self._hist_e, dtype=np.int64),
            info=self.problem.describe(self.best_x),
            history_seconds=np.asarray(self._hist_t, dtype=np.float64),
        )


def initial_population(
    problem: Problem, size: int, rng: np.random.Generator, run: Run | None = None, max_passes: int = 20
) -> InitialPopulation:
    """The paper's start for every algorithm: uniform in the box, repaired, redrawn until one is feasible.

    Under the feasibility rules (:attr:`Problem.ranks_by_violation`) the first pass is the start whatever it
    holds: the search ranks infeasible members by their violation, so it starts from the least-violating ones.
    With a ``run`` the evaluations are paid from its budget; a budget too small for one pass
    evaluates a smaller first population.
    """
    spent = 0
    for _ in range(max_passes):
        pop = problem.sample_initial(size, rng)
        if run is not None:
            pop = run.take(pop)
            if pop.shape[0] == 0:
                break
            f = run.evaluate(pop)
        else:
            f = problem.evaluate(pop)
        spent += pop.shape[0]
        if problem.ranks_by_violation or np.isfinite(f).any():
            return InitialPopulation(pop, f, spent)
    raise InfeasibleScenarioError(
        f"{problem.name}: no feasible path among {spent} repaired random candidates; the scenario may have "
        "no feasible path (start or goal walled in, or an altitude band that cannot clear the obstacles)",
        evaluations=spent,
    )


# ----------------------------------------------------------------------------------------------
# Parameters: each Params dataclass states its types and ranges with these annotations, and every
# override is checked against them (strictly: no str for a number, no float for an int, no NaN).

PopSize = Annotated[int, Field(ge=1)]
PositiveInt = Annotated[int, Field(ge=1)]
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
LevyIndex = Annotated[float, Field(gt=0, le=2)]

_CHECKERS: dict[type[Any], type[BaseModel]] = {}


def _checker(params_cls: type[Any]) -> type[BaseModel]:
    """A strict pydantic model mirroring a Params dataclass (built once per class)."""
    if params_cls not in _CHECKERS:
        hints = get_type_hints(params_cls, include_extras=True)
        fields: dict[str, Any] = {f.name: (hints[f.name], f.default) for f in dataclasses.fields(params_cls)}
        _CHECKERS[params_cls] = create_model(
            f"{params_cls.__name__}Check",
            __config__=ConfigDict(strict=True, allow_inf_nan=False, extra="forbid"),
            **fields,
        )
    return _CHECKERS[params_cls]


def checked_params(params_cls: type[Any], values: Mapping[str, Any]) -> Any:
    """An instance of ``params_cls`` from ``values``, each checked for type and range (:class:`ParameterError`)."""
    try:
        checked = _checker(params_cls).model_validate(dict(values))
    except ValidationError as exc:
        problems = []
        for e in exc.errors():
            name = ".".join(str(part) for part in e["loc"][:1])
            msg = "unknown parameter" if e["type"] == "extra_forbidden" else e["msg"]
            problems.append(f"parameter {name}: {msg}, got {e['input']!r}")
        raise ParameterError("; ".join(problems)) from None
    return params_cls(**{f.name: getattr(checked, f.name) for f in dataclasses.fields(params_cls)})


class Optimiser(ABC):
    """Base class: subclasses define ``Params`` (a dataclass with the paper defaults) and ``_search``."""

    name: str = "optimiser"
    Params: ClassVar[type[Any]]

    def __init__(self, params: Any | None = None, **overrides: Any) -> None:
        base = params if params is not None else self.Params()
        self.params = checked_params(type(base), {**dataclasses.asdict(base), **overrides}) if overrides else base

    def run(
        self,
        problem: Problem,
        budget: int,
        rng: np.random.Generator,
        initial: InitialPopulation | None = None,
        callback: Callback | None = None,
    ) -> OptimiseResult:
        """Minimise ``problem`` with at most ``budget`` evaluations."""
        run = Run(problem, budget, callback)
        if initial is None:
            initial = initial_population(problem, self.population_size, rng, run)
        else:
            run.charge(initial)
        run.end_iteration()
        if not run.exhausted:
            self._search(problem, run, rng, initial)
        return run.result(self.name, dataclasses.asdict(self.params))

    @property
    def population_size(self) -> int:
        """Size of the initial population this optimiser asks for."""
        return int(getattr(self.params, "pop_size", 50))

    @abstractmethod
    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        """Spend the rest of ``run``'s budget; call ``run.end_iteration()`` after every iteration."""


# ----------------------------------------------------------------------------------------------
# Registry


@dataclass(frozen=True)
class AlgorithmInfo:
    """A registry entry: how to build the optimiser and what to cite."""

    name: str
    cls: type[Optimiser]
    preset: Mapping[str, Any]
    summary: str
    reference: str

    def make(self, **params: Any) -> Optimiser:
        """An optimiser with the preset and then ``params`` applied over the defaults."""
        opt = self.cls(**{**self.preset, **params})
        opt.name = self.name
        return opt

    def defaults(self) -> dict[str, Any]:
        """Default parameters of this entry, preset included."""
        return dataclasses.asdict(dataclasses.replace(self.cls.Params(), **self.preset))


REGISTRY: dict[str, AlgorithmInfo] = {}


def register(
    name: str, *, summary: str, reference: str, preset: Mapping[str, Any] | None = None
) -> Callable[[type[Optimiser]], type[Optimiser]]:
    """Class decorator adding an optimiser (optionally a preset of it) to the registry."""

    def deco(cls: type[Optimiser]) -> type[Optimiser]:
        if name in REGISTRY:
            raise ValueError(f"optimiser {name!r} registered twice")
        REGISTRY[name] = AlgorithmInfo(name, cls, dict(preset or {}), summary, reference)
        return cls

    return deco


def get_algorithm(name: str) -> AlgorithmInfo:
    """The registry entry for ``name`` or :class:`UnknownAlgorithmError` listing the known names."""
    from . import _ensure_loaded

    _ensure_loaded()
    key = name.strip().lower().replace("_", "-")
    if key not in REGISTRY:
        raise UnknownAlgorithmError(f"unknown algorithm '{name}'; known: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[key]


def make_optimiser(name: str, **params: Any) -> Optimiser:
    """Build a registered optimiser with parameter overrides; unknown parameters are a clear error."""
    info = get_algorithm(name)
    known = {f.name for f in dataclasses.fields(info.cls.Params)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ParameterError(
            f"algorithm '{info.name}' has no parameter {', '.join(unknown)}; its parameters: {', '.join(sorted(known))}"
        )
    try:
        return info.make(**params)
    except ParameterError as exc:
        raise ParameterError(f"algorithm '{info.name}': {exc}") from None
