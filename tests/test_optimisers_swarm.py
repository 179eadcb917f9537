"""PSO, SPSO, EEFO and HLOA on the common optimiser protocol.

Calibration of the tolerances (pop 50, 20,000 evaluations, default parameters, seeds 0..49;
"median of 5" = the median over seeds 5g..5g+4, g = 0..9, the statistic the test uses):

sphere-10 (±5.12)        all 50 runs: best / median / worst        worst median of 5
  random search          4.7 / 12.4 / 16.2 (seeds 0..9)            8.7 (best median of 5)
  pso                    8.9e-23 / 4.5e-21 / 6.5e-20               3.2e-20
  spso                   1.8e-09 / 2.2e-07 / 3.6e-05               8.3e-07
  eefo                   0 / 0 / 0 (the optimum lies on the box diagonal, which EEFO's resting moves sample)
  hloa                   1e-255 / 7e-205 / 6e-176 (HLOA is drawn to the origin)
shifted-rastrigin-10 (seed 0)
  random search          medians of 5 between 71.6 and 79.4
  pso                    0.99 / 5.97 / 14.9                        9.95
  spso                   3.0 / 9.95 / 27.9                         14.9
  eefo                   2.6 / 6.6 / 14.9                          10.6
  hloa                   10.8 / 36.9 / 72.4                        53.1 (HLOA is weak off-centre: see docs)

The tolerances below sit well above the worst median of 5 and well below random search; each
optimiser must also beat random search with the same budget, computed in the test, by a factor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan.optimisers import InitialPopulation, make_optimiser
from uavplan.optimisers import eefo as eefo_mod
from uavplan.optimisers import hloa as hloa_mod
from uavplan.optimisers import pso as pso_mod
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.scenario import default_scenario
from uavplan.testfunctions import shifted_rastrigin, sphere

NAMES = ["pso", "spso", "eefo", "hloa"]
SEEDS = range(5)
POP, BUDGET = 50, 20_000

# Per optimiser: (sphere tolerance, shifted-Rastrigin tolerance, factor by which it beats random search on Rastrigin)
TOL = {
    "pso": (1e-12, 20.0, 3.0),
    "spso": (1e-4, 25.0, 2.5),
    "eefo": (1e-12, 20.0, 3.0),
    # 58 sits above HLOA's worst median of 5 (53.1) and 19 % below random search's best (71.6); 53.1 x 1.3 < 71.6.
    "hloa": (1e-12, 58.0, 1.3),
}


def _median_cost(name: str, problem: FunctionProblem, budget: int = BUDGET, **params: object) -> float:
    costs = [
        make_optimiser(name, pop_size=POP, **params).run(problem, budget, np.random.default_rng(s)).cost for s in SEEDS
    ]
    return float(np.median(costs))


def _random_search(problem: FunctionProblem, budget: int = BUDGET) -> float:
    """The broken variant: the same budget spent on uniform samples (median over the same seeds)."""
    return float(
        np.median([problem.evaluate(problem.sample_uniform(budget, np.random.default_rng(s))).min() for s in SEEDS])
    )


@pytest.fixture(scope="module")
def random_baselines() -> dict[str, float]:
    return {"sphere": _random_search(sphere(10)), "rastrigin": _random_search(shifted_rastrigin(10, seed=0))}


# ----------------------------------------------------------------------------------------------
# 1. classic functions


@pytest.mark.parametrize("name", NAMES)
def test_sphere(name: str, random_baselines: dict[str, float]) -> None:
    tol = TOL[name][0]
    got = _median_cost(name, sphere(10))
    assert got <= tol, f"{name} on sphere: median {got:.3g} > {tol:g}"
    assert got * 1e3 < random_baselines["sphere"]


@pytest.mark.parametrize("name", NAMES)
def test_shifted_rastrigin(name: str, random_baselines: dict[str, float]) -> None:
    tol, factor = TOL[name][1], TOL[name][2]
    got = _median_cost(name, shifted_rastrigin(10, seed=0))
    rnd = random_baselines["rastrigin"]
    assert got <= tol, f"{name} on shifted Rastrigin: median {got:.3g} > {tol:g}"
    assert got * factor < rnd, f"{name}: {got:.3g} does not beat random search {rnd:.3g} by {factor}x"


def test_plain_pso_and_zero_attraction_contrast() -> None:
    """PSO's alternative mechanics still work; PSO without attraction (c1 = c2 = 0, v0 = 0) never moves and fails."""
    prob = sphere(10)
    assert _median_cost("pso", prob, mechanics="plain") <= 1e-12
    assert _median_cost("pso", prob, c1=0.0, c2=0.0) > 1.0


# ----------------------------------------------------------------------------------------------
# 2. the embedded scenario


@pytest.fixture(scope="module")
def path_problem() -> PathProblem:
    return PathProblem(default_scenario())


@pytest.mark.parametrize("name", NAMES)
def test_feasible_path_on_embedded_scenario(name: str, path_problem: PathProblem) -> None:
    res = make_optimiser(name, pop_size=60).run(path_problem, 6000, np.random.default_rng(3))
    assert res.feasible and math.isfinite(res.cost)
    assert res.evaluations == 6000
    assert res.history[-1] < res.history[0]  # improves on the best repaired random path it started from
    assert np.all(np.isfinite(res.x))
    assert np.all(res.x >= path_problem.lower) and np.all(res.x <= path_problem.upper)


# ----------------------------------------------------------------------------------------------
# 3. exact budgets


@pytest.mark.parametrize("update", ["synchronous", "sequential"])
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("budget", [1234, 57, 50, 3])
def test_budget_exact(name: str, update: str, budget: int) -> None:
    prob = sphere(6)
    res = make_optimiser(name, pop_size=50, update=update).run(prob, budget, np.random.default_rng(1))
    assert res.evaluations == budget
    assert prob.evaluations == budget  # nothing evaluated outside the run
    assert res.history_evaluations[-1] == budget
    assert np.all(np.diff(res.history_evaluations) > 0)


@pytest.mark.parametrize("name", NAMES)
def test_budget_exact_on_path_problem(name: str, path_problem: PathProblem) -> None:
    before = path_problem.evaluations
    res = make_optimiser(name, pop_size=60).run(path_problem, 1234, np.random.default_rng(2))
    assert res.evaluations == 1234 == path_problem.evaluations - before
    steps = np.diff(res.history_evaluations)
    assert np.all(steps[:-1] == 60) and 0 < steps[-1] <= 60  # full iterations, then a last partial one


def test_given_initial_population_is_used() -> None:
    """A supplied initial population is charged and used as the starting swarm (its size wins)."""
    prob = sphere(4)
    rng = np.random.default_rng(0)
    x = prob.sample_uniform(10, rng)
    init = InitialPopulation(x, prob.evaluate(x), 10)
    for name in NAMES:
        res = make_optimiser(name, pop_size=500).run(prob, 95, np.random.default_rng(1), initial=init)
        assert res.evaluations == 95
        assert res.history_evaluations.tolist()[:3] == [10, 20, 30]
        assert res.history[0] == init.f.min()


# ----------------------------------------------------------------------------------------------
# 4. determinism


@pytest.mark.parametrize("update", ["synchronous", "sequential"])
@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result(name: str, update: str) -> None:
    prob = shifted_rastrigin(5, seed=1)

    def go(seed: int):
        return make_optimiser(name, pop_size=20, update=update).run(prob, 1500, np.random.default_rng(seed))

    a, b, c = go(7), go(7), go(8)
    assert np.array_equal(a.x, b.x) and a.cost == b.cost
    assert np.array_equal(a.history, b.history)
    assert not np.array_equal(a.x, c.x)


# ----------------------------------------------------------------------------------------------
# 5. the algorithms' own elitism (the best-so-far history is monotone by construction of Run)


def test_pso_personal_bests_never_worsen(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[tuple[np.ndarray, float, float]] = []
    original = pso_mod._Swarm.settle

    def settle(self, rows, f):
        before = self.pbest_f.copy()
        original(self, rows, f)
        assert np.all(self.pbest_f <= before)
        assert self.gbest_f == self.pbest_f.min()
        tied = self.pbest_x[self.pbest_f == self.gbest_f]
        assert any(np.array_equal(self.gbest_x, row) for row in tied)
        seen.append((self.pbest_f.copy(), before.min(), self.gbest_f))

    monkeypatch.setattr(pso_mod._Swarm, "settle", settle)
    for name in ("pso", "spso"):
        for update in ("synchronous", "sequential"):
            seen.clear()
            res = make_optimiser(name, pop_size=20, update=update).run(
                shifted_rastrigin(5), 1000, np.random.default_rng(0)
            )
            assert seen and res.cost == min(s[2] for s in seen)


@pytest.mark.parametrize("update", ["synchronous", "sequential"])
def test_eefo_population_is_greedy(update: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fits: list[np.ndarray] = []
    original = eefo_mod.Eefo._candidates

    def candidates(self, idx, pop, fit, *args):
        fits.append(fit.copy())
        return original(self, idx, pop, fit, *args)

    monkeypatch.setattr(eefo_mod.Eefo, "_candidates", candidates)
    make_optimiser("eefo", pop_size=20, update=update).run(shifted_rastrigin(5), 1000, np.random.default_rng(0))
    assert len(fits) > 10
    steps = np.diff(np.array(fits), axis=0)
    assert np.all(steps <= 0)  # every eel keeps its position unless strictly better
    assert np.any(steps < 0)


@pytest.mark.parametrize("update", ["synchronous", "sequential"])
def test_hloa_population_costs_never_worsen(update: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fits: list[np.ndarray] = []
    original = hloa_mod.escape_mask

    def mask(fit, f_min, mode):
        fits.append(fit.copy())
        assert f_min <= fit.min()
        return original(fit, f_min, mode)

    monkeypatch.setattr(hloa_mod, "escape_mask", mask)
    make_optimiser("hloa", pop_size=20, update=update).run(shifted_rastrigin(5), 1000, np.random.default_rng(0))
    steps = np.diff(np.array(fits), axis=0)
    assert np.all(steps <= 0) and np.any(steps < 0)


# ----------------------------------------------------------------------------------------------
# 6. infinite costs

C = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 2.5, -3.5, 0.0, 1.5, -0.5])  # off the diagonal, inside the finite half


def _half_infinite() -> FunctionProblem:
    """Shifted sphere, +inf wherever x_0 < 0 (half the box); also checks that no NaN is ever proposed."""

    def f(x: np.ndarray) -> np.ndarray:
        assert not np.isnan(x).any(), "NaN proposed"
        return np.where(x[:, 0] >= 0.0, np.sum((x - C) ** 2, axis=1), np.inf)

    return FunctionProblem(f, np.full(10, -5.12), np.full(10, 5.12), name="half-infinite")


# Calibration (seed 0..9, 20,000 evaluations, pop 50): worst pso 1.2e-20, spso 2.3e-6, eefo 1.7e-8, hloa 0.13,
# hloa faithful 1.1; random search 6.5..16.4. Sequential, 5,000 evaluations (seeds 0..4): worst pso 5.6e-5,
# spso 1e-16, eefo 4.4e-3, hloa 1.0.
INF_CASES = [
    ("pso", {}, 20_000, 1e-3),
    ("spso", {}, 20_000, 1e-3),
    ("eefo", {}, 20_000, 1e-3),
    ("hloa", {}, 20_000, 0.5),
    ("hloa", {"nan": "faithful"}, 20_000, 1.5),
    ("pso", {"update": "sequential"}, 5000, 0.05),
    ("spso", {"update": "sequential"}, 5000, 0.05),
    ("eefo", {"update": "sequential"}, 5000, 0.05),
    ("hloa", {"update": "sequential"}, 5000, 2.0),
]


@pytest.mark.parametrize(("name", "params", "budget", "tol"), INF_CASES)
def test_infinite_half_of_the_box(name: str, params: dict[str, object], budget: int, tol: float) -> None:
    prob = _half_infinite()
    res = make_optimiser(name, pop_size=POP, **params).run(prob, budget, np.random.default_rng(0))
    assert not np.isnan(res.history).any() and not np.isnan(res.x).any()
    assert res.x[0] >= 0.0 and res.cost <= tol
    rnd = float(prob.evaluate(prob.sample_uniform(budget, np.random.default_rng(0))).min())
    assert rnd > 4 * tol


@pytest.mark.parametrize("name", NAMES)
def test_single_feasible_start(name: str) -> None:
    """All but one initial individual infeasible: no NaN, and the search still finds the finite half."""
    prob = _half_infinite()
    rng = np.random.default_rng(5)
    x = prob.sample_uniform(30, rng)
    x[:, 0] = -np.abs(x[:, 0]) - 0.1
    x[7, 0] = 2.0
    init = InitialPopulation(x, prob.evaluate(x), 30)
    assert np.isinf(init.f).sum() == 29
    res = make_optimiser(name).run(prob, 3000, np.random.default_rng(0), initial=init)
    assert math.isfinite(res.cost) and res.cost < init.f[7]
    assert not np.isnan(res.history).any()


def test_escape_mask_with_infinite_costs() -> None:
    fit = np.array([1.0, 2.0, np.inf, 5.0, np.inf])
    with np.errstate(all="raise"):  # no inf - inf anywhere
        robust = hloa_mod.escape_mask(fit, 1.0, "robust")
        faithful = hloa_mod.escape_mask(fit, 1.0, "faithful")
    # α over finite costs: (5 - f)/(5 - 1) = 1, 0.75, -, 0; infinite -> α = 0
    assert robust.tolist() == [False, False, True, True, True]
    assert not faithful.any()  # MATLAB: f_max = inf makes every α NaN
    finite = np.array([1.0, 2.0, 4.0, 5.0])
    assert hloa_mod.escape_mask(finite, 1.0, "faithful").tolist() == [False, False, True, True]
    assert hloa_mod.escape_mask(finite, 1.0, "robust").tolist() == [False, False, True, True]
    flat = np.full(4, 3.0)
    assert not hloa_mod.escape_mask(flat, 3.0, "robust").any() and not hloa_mod.escape_mask(flat, 3.0, "faithful").any()
    assert hloa_mod.escape_mask(np.full(3, np.inf), math.inf, "robust").all()


# ----------------------------------------------------------------------------------------------
# Parameters and helpers


def test_defaults_match_table_5() -> None:
    pso = make_optimiser("pso").params
    assert (pso.pop_size, pso.w, pso.w_damp, pso.c1, pso.c2) == (500, 0.729, 1.0, 1.496, 1.496)
    assert (pso.vmax_frac, pso.mechanics, pso.update) == (0.5, "spso_like", "synchronous")
    spso = make_optimiser("spso").params
    assert (spso.pop_size, spso.w, spso.w_damp, spso.c1, spso.c2, spso.vmax_frac) == (500, 1.0, 0.98, 1.5, 1.5, 0.5)
    eefo = make_optimiser("eefo").params
    assert (eefo.pop_size, eefo.update, eefo.levy_abs) == (500, "synchronous", True)
    hloa = make_optimiser("hloa").params
    assert (hloa.pop_size, hloa.update, hloa.nan, hloa.crypsis) == (500, "synchronous", "robust", "code")
    assert hloa_mod.PALETTE.size == 30 and np.unique(hloa_mod.PALETTE).size == 30


def test_spso_inertia_damping(monkeypatch: pytest.MonkeyPatch) -> None:
    ws: list[float] = []
    original = pso_mod._Swarm.move

    def move(self, rows, w, *args):
        ws.append(w)
        return original(self, rows, w, *args)

    monkeypatch.setattr(pso_mod._Swarm, "move", move)
    make_optimiser("spso", pop_size=10).run(sphere(3), 10 + 30, np.random.default_rng(0))
    assert ws == pytest.approx([1.0, 0.98, 0.98**2])
    ws.clear()
    make_optimiser("pso", pop_size=10).run(sphere(3), 10 + 30, np.random.default_rng(0))
    assert ws == pytest.approx([0.729] * 3)


def test_pso_velocity_clamp_and_mirroring() -> None:
    prob = sphere(4, bound=1.0)
    x = np.array([[0.9, 0.0, -0.9, 0.0]])
    swarm = pso_mod._Swarm(x, prob.evaluate(x))
    swarm.v[:] = [5.0, 0.1, -5.0, 0.0]
    p = pso_mod.PsoParams(c1=0.0, c2=0.0, w=1.0)
    vmax = p.vmax_frac * (prob.upper - prob.lower)
    new = swarm.move(slice(0, 1), 1.0, p, "spso_like", prob, vmax, np.random.default_rng(0))
    assert new.tolist() == [[1.0, 0.1, -1.0, 0.0]]  # clamped to ±1, moved, clipped to the box
    assert swarm.v.tolist() == [[-1.0, 0.1, 1.0, 0.0]]  # mirrored where the box was left


def test_eefo_direction_mask() -> None:
    rng = np.random.default_rng(0)
    early = eefo_mod.direction_mask(2000, 12, 1, 100, rng).sum(axis=1)
    assert early.min() == 3 and early.max() == 12  # ⌈x + 2⌉ with x > 0 before the last iteration
    assert np.all(eefo_mod.direction_mask(50, 12, 100, 100, rng).sum(axis=1) == 2)
    assert eefo_mod.direction_mask(5, 1, 1, 10, rng).all()


def test_hloa_distinct_indices() -> None:
    r = hloa_mod.distinct_indices(5000, 6, 4, np.random.default_rng(0))
    assert r.min() == 0 and r.max() == 5
    assert np.all(np.sort(r, axis=1)[:, 1:] != np.sort(r, axis=1)[:, :-1])


@pytest.mark.parametrize("update", ["synchronous", "sequential"])
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("pop", [1, 2, 3, 4])
def test_tiny_populations(name: str, update: str, pop: int) -> None:
    """Partners and distinct indices degrade gracefully below the algorithms' natural minimum sizes."""
    res = make_optimiser(name, pop_size=pop, update=update).run(sphere(3), 200, np.random.default_rng(0))
    assert res.evaluations == 200 and math.isfinite(res.cost) and not np.isnan(res.history).any()


def test_hloa_distinct_indices_bounded_when_rejection_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    """k = m leaves rejection a tiny chance per round; with no rounds at all the fallback still gives distinct rows."""
    monkeypatch.setattr(hloa_mod, "_REDRAW_ROUNDS", 0)
    r = hloa_mod.distinct_indices(2000, 4, 4, np.random.default_rng(1))
    assert np.all(np.sort(r, axis=1) == np.arange(4))
