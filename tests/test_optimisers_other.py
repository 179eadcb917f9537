"""The compared optimisers (AVOA, CCO-AVOA, ACOPA_R, BIPOP-CMA-ES, L-SHADE) on the common protocol.

Calibration (pop 50, 20,000 evaluations, seeds 0-9, best cost: min / median / max; see the report):

=========  ==============================  ===========================
algorithm  sphere-10 (±5.12)               shifted_rastrigin(10, seed=0)
=========  ==============================  ===========================
random     4.67 / 12.4 / 16.2              67.0 / 76.9 / 80.8
avoa       0 / 2e-311 / 3e-288             2.98 / 12.4 / 45.8
ccoavoa    0 / 0 / 0                       7.99 / 20.4 / 41.8
acopar     1.3e-40 / 3.2e-38 / 1.5e-36     2.98 / 4.97 / 23.4
cmaes      5.7e-15 / 9.8e-15 / 3.2e-14     1.99 / 2.98 / 3.98
de         1.5e-47 / 6.7e-45 / 1.4e-41     0 / 0 / 0
=========  ==============================  ===========================

(AVOA's moves are drawn towards the origin, hence its sphere results; the shifted Rastrigin is the
real check.) Half-infinite sphere below (optimum inside the finite half): max over seeds 0-9 of
8.8e-10 (avoa), 4.4e-10 (ccoavoa), 1.2e-30 (acopar), 2.6e-14 (cmaes), 0 (de).
The cmaes row is the default BIPOP-CMA-ES with tolfun_rel = 1e-4 (measured 2026-12-15; with the first run
capped at 1/4 and tolfun_rel off, the default before, the Rastrigin column was 1.99 / 3.48 / 4.97).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from uavplan.optimisers import InitialPopulation, OptimiseResult, get_algorithm, make_optimiser
from uavplan.optimisers.avoa import _Elites, parse_addons
from uavplan.optimisers.cmaes import penalised
from uavplan.optimisers.de import lehmer_mean
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.scenario import default_scenario
from uavplan.testfunctions import shifted_rastrigin, sphere

ALGOS = ["avoa", "ccoavoa", "acopar", "cmaes", "de"]
BUDGET = 20_000
POP = 50

# tolerances with margin over the calibration maxima above
SPHERE_TOL = 1e-8
RASTRIGIN_TOL = {"avoa": 55.0, "ccoavoa": 55.0, "acopar": 35.0, "cmaes": 10.0, "de": 1.0}


def random_search(problem: FunctionProblem, budget: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    return float(problem.evaluate(problem.sample_uniform(budget, rng)).min())


@pytest.mark.parametrize("name", ALGOS)
def test_classic_functions(name: str) -> None:
    for problem, tol in ((sphere(10), SPHERE_TOL), (shifted_rastrigin(10, seed=0), RASTRIGIN_TOL[name])):
        res = make_optimiser(name, pop_size=POP).run(problem, BUDGET, np.random.default_rng(7))
        assert res.evaluations == BUDGET
        assert res.cost < tol, (problem.name, res.cost)
        rs = random_search(problem, BUDGET, seed=7)
        assert res.cost < 0.75 * rs, (problem.name, res.cost, rs)


@pytest.mark.parametrize("name", ALGOS)
def test_embedded_scenario_feasible_and_improves(name: str) -> None:
    problem = PathProblem(default_scenario())
    # cma's eigen-decompositions dominate its cost on 30-D: a larger λ keeps the test quick
    extra = {"cma_popsize": 30} if name == "cmaes" else {}
    res = make_optimiser(name, pop_size=60, **extra).run(problem, 6000, np.random.default_rng(3))
    assert res.evaluations == 6000
    assert math.isfinite(res.cost)
    assert res.cost < res.history[0]  # better than the best repaired random path it started from
    assert res.info["path"].shape == (default_scenario().n_waypoints + 2, 3)


class Counting(FunctionProblem):
    """A function problem that records the size of every evaluated batch."""

    def __init__(self, func: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray, name: str) -> None:
        super().__init__(func, lo, hi, name)
        self.batches: list[int] = []

    def _evaluate(self, population: np.ndarray) -> np.ndarray:
        self.batches.append(population.shape[0])
        return super()._evaluate(population)


def counting_sphere(dim: int) -> Counting:
    return Counting(lambda x: np.sum(x * x, axis=1), np.full(dim, -5.12), np.full(dim, 5.12), "sphere")


@pytest.mark.parametrize("name", ALGOS)
@pytest.mark.parametrize("budget", [1234, POP + 17, 3 * POP - 1])
def test_budget_exact(name: str, budget: int) -> None:
    problem = counting_sphere(5)
    res = make_optimiser(name, pop_size=POP).run(problem, budget, np.random.default_rng(0))
    assert res.evaluations == budget
    assert problem.evaluations == budget  # nothing evaluated behind the run's back
    assert sum(problem.batches) == budget
    assert res.history_evaluations[-1] == budget


def test_acopar_duplicates_are_paid_for() -> None:
    """A collapsed archive (all members identical) makes every ant a duplicate: each is perturbed for 1 FE."""
    problem = counting_sphere(4)
    x = np.tile(np.array([1.0, -2.0, 0.5, 3.0]), (POP, 1))
    initial = InitialPopulation(x, problem.evaluate(x), POP)
    problem.batches.clear()
    res = make_optimiser("acopar", pop_size=POP).run(problem, 1001, np.random.default_rng(0), initial=initial)
    assert res.evaluations == 1001
    assert sum(problem.batches) == 1001 - POP
    assert any(b not in (POP, 1001 - POP) for b in problem.batches[:3])  # a duplicate batch follows the ants
    assert res.cost < float(initial.f[0])


def test_acopar_restarts_while_infeasible() -> None:
    """Infeasible almost everywhere: the archive is re-initialised at 10 % milestones, within the budget."""
    lo, hi = np.full(3, -5.12), np.full(3, 5.12)
    problem = Counting(lambda x: np.where(np.all(x > 5.0, axis=1), 1.0, np.inf), lo, hi, "sliver")
    calls: list[int] = []
    sample = problem.sample_initial

    def spy(size: int, rng: np.random.Generator) -> np.ndarray:
        calls.append(size)
        return sample(size, rng)

    problem.sample_initial = spy  # type: ignore[method-assign]
    x = np.random.default_rng(1).uniform(lo, hi, (POP, 3))
    initial = InitialPopulation(x, np.full(POP, np.inf), POP)
    res = make_optimiser("acopar", pop_size=POP).run(problem, 2345, np.random.default_rng(0), initial=initial)
    assert res.evaluations == 2345
    assert problem.evaluations == 2345 - POP  # the initial costs were given; every other FE went through the run
    assert len(calls) >= 5  # one restart per 10 % milestone while the best stays +inf
    assert not np.isnan(res.history).any()


def test_cmaes_restarts_grow_the_population() -> None:
    problem = counting_sphere(2)
    res = make_optimiser("cmaes", pop_size=20, cma_popsize=6, restarts="ipop").run(
        problem, 3001, np.random.default_rng(0)
    )
    assert res.evaluations == 3001
    sizes = set(problem.batches[1:-1])  # generation sizes after the initial population
    assert {6, 12, 24} <= sizes  # λ = 6 (cma's 4 + ⌊3 ln 2⌋), doubled at each restart
    assert res.cost < 1e-10


def test_ccoavoa_extra_evaluations_counted() -> None:
    problem = counting_sphere(5)
    res = make_optimiser("ccoavoa", pop_size=POP).run(problem, 1234, np.random.default_rng(0))
    assert res.evaluations == 1234
    # initial population; Cauchy and quasi-opposite point of B1 after every full iteration (t = 0 included,
    # on the initial costs); 22 full iterations of 50 + 2; a last partial batch of the 38 left
    assert problem.batches == [POP, 1, 1] + [POP, 1, 1] * 22 + [38]


@pytest.mark.parametrize("name", ALGOS)
def test_seeded(name: str) -> None:
    def run(seed: int) -> OptimiseResult:
        return make_optimiser(name, pop_size=30).run(shifted_rastrigin(6, seed=1), 2000, np.random.default_rng(seed))

    a, b, c = run(11), run(11), run(12)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.x, c.x)


CENTRE = np.array([-1.5] + [1.0] * 9)


def half_infinite(x: np.ndarray) -> np.ndarray:
    assert np.isfinite(x).all(), "an optimiser produced a NaN or infinite decision vector"
    return np.where(x[:, 0] > 0.0, np.inf, np.sum((x - CENTRE) ** 2, axis=1))


@pytest.mark.parametrize("name", ALGOS)
def test_infinite_costs(name: str) -> None:
    problem = FunctionProblem(half_infinite, np.full(10, -5.12), np.full(10, 5.12), "half-inf")
    res = make_optimiser(name, pop_size=POP).run(problem, BUDGET, np.random.default_rng(5))
    assert not np.isnan(res.history).any()
    assert res.x[0] <= 0.0
    assert res.cost < 1e-6


def test_defaults_follow_table5() -> None:
    avoa = get_algorithm("avoa").defaults()
    assert (avoa["p1"], avoa["p2"], avoa["p3"], avoa["alpha"], avoa["beta"], avoa["gamma"]) == (
        0.6,
        0.4,
        0.6,
        0.8,
        0.2,
        2.5,
    )
    assert avoa["pop_size"] == 500 and avoa["cco_addons"] == "" and avoa["avoa_elites"] == "persistent"
    cco = get_algorithm("ccoavoa").defaults()
    assert parse_addons(cco["cco_addons"]) == {"chaos", "cauchy", "qobl"} and cco["l0"] == 0.7
    acopa = get_algorithm("acopar").defaults()
    assert (acopa["xi"], acopa["q"], acopa["exp_window"], acopa["exp_nwin"]) == (0.6, 0.2, 30, 2)
    for name in ALGOS:
        assert get_algorithm(name).defaults()["pop_size"] == 500


def test_elite_rule_matches_the_sequential_loop() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        f = rng.integers(0, 6, n).astype(float)
        f[rng.random(n) < 0.3] = np.inf
        x = rng.random((n, 2))
        e = _Elites(np.zeros(2))
        e.f1, e.f2 = float(rng.choice([np.inf, 2.0])), np.inf
        f1, f2, x1, x2 = e.f1, e.f2, e.x1.copy(), e.x2.copy()
        for xi, fi in zip(x, f, strict=True):  # the authors' loop
            if fi < f1:
                f1, x1 = fi, xi
            if f1 < fi < f2:
                f2, x2 = fi, xi
        e.update_sequential(x, f)
        assert (e.f1, e.f2) == (f1, f2)
        np.testing.assert_array_equal(e.x1, x1)
        np.testing.assert_array_equal(e.x2, x2)


def test_helpers_never_produce_nan() -> None:
    assert lehmer_mean(np.array([0.5, 0.9]), np.array([np.inf, 1.0])) == pytest.approx(0.5)
    assert lehmer_mean(np.array([0.2, 0.4]), np.array([1.0, 1.0])) == pytest.approx(0.2 / 0.6)
    f = np.array([np.inf, 3.0, np.inf])
    u = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])
    out = penalised(f, u, np.array([0.5, 0.5]))
    assert np.isfinite(out).all() and out[1] == 3.0 and out[0] > 3.0 and out[2] > 3.0
    assert np.isfinite(penalised(np.full(3, np.inf), u, u[0])).all()
    # a batch without a finite cost ranks above the best cost found so far
    assert (penalised(np.full(3, np.inf), u, u[0], 5000.0) > 5000.0).all()
