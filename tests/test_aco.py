"""ACO_R family: kernels, switches, budgets and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan.optimisers import InitialPopulation, Run, make_optimiser
from uavplan.optimisers._stochastic import levy_steps, levy_steps_code, mantegna_sigma
from uavplan.optimisers.aco import AcoFamily, _Experience, archive_deviations, rank_weights
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.scenario import default_scenario
from uavplan.testfunctions import shifted_rastrigin, sphere


def test_rank_weights_match_eq14() -> None:
    p = rank_weights(500, 0.2)
    assert p.sum() == pytest.approx(1.0)
    assert np.all(np.diff(p) < 0)
    # qk = 100: the weight falls to 1/e at rank 1 + 100·√2 ≈ 142.
    assert p[0] / p[141] == pytest.approx(math.e, rel=0.01)


def test_archive_deviations_equal_brute_force() -> None:
    rng = np.random.default_rng(3)
    archive = rng.normal(size=(57, 9))
    archive[5] = archive[9]  # ties must not matter
    brute = np.abs(archive[None, :, :] - archive[:, None, :]).sum(axis=1)
    np.testing.assert_allclose(archive_deviations(archive), brute, rtol=1e-12, atol=1e-12)


def test_mantegna_sigma_known_values() -> None:
    # algorithms.md §1.5: β = 1.5 gives 0.6966, β = 1 gives 1, β = 0.1 gives 9.92.
    assert float(mantegna_sigma(1.5)) == pytest.approx(0.6966, abs=1e-4)
    assert float(mantegna_sigma(1.0)) == pytest.approx(1.0, abs=1e-9)
    assert float(mantegna_sigma(0.1)) == pytest.approx(9.92, abs=0.01)


def _problem():
    return sphere(12, 5.0)


def test_q0_one_makes_every_ant_follow_the_best() -> None:
    opt = AcoFamily(state_transition=True, q0_mode="const", q0_const=1.0)
    cum = np.cumsum(rank_weights(50, 0.2))
    guides = opt._guides(400, 12, 3, 1, 10, cum, np.random.default_rng(0))
    assert guides.shape == (400, 12)
    assert np.all(guides == 0)
    # Behaviourally too: with q0 = 1 every new ant is sampled around the best archive member.
    without = AcoFamily(state_transition=False)._guides(400, 12, 3, 1, 10, cum, np.random.default_rng(0))
    assert (without != 0).mean() > 0.5


def test_q0_zero_is_plain_roulette() -> None:
    cum = np.cumsum(rank_weights(50, 0.2))
    a = AcoFamily(state_transition=True, q0_mode="const", q0_const=0.0)._guides(
        300, 12, 3, 1, 10, cum, np.random.default_rng(5)
    )
    b = AcoFamily()._guides(300, 12, 3, 1, 10, cum, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert (a == 0).mean() < 0.15


def test_q0_schedule_eq19() -> None:
    # q0(t) = 0.5·exp(-0.15 t/T): 0.4996 at t = 1 and 0.4304 at t = T = 200 (algorithms.md §14).
    cum = np.cumsum(rank_weights(500, 0.2))
    opt = AcoFamily(state_transition=True)
    for t, q0 in ((1, 0.4996), (200, 0.4304)):
        g = opt._guides(200_000, 3, 3, t, 200, cum, np.random.default_rng(t))
        # Greedy ants plus roulette ants that happen to draw rank 0.
        expected = q0 + (1 - q0) * (cum[0] / cum[-1])
        assert (g[:, 0] == 0).mean() == pytest.approx(expected, abs=0.005)


def _tail_fraction(steps: np.ndarray) -> float:
    return float((np.abs(steps) > 6.0).mean())


@pytest.mark.parametrize("levy", ["mantegna", "code"])
def test_random_walk_probability_one_is_gaussian_zero_is_levy(levy: str) -> None:
    guides = np.zeros((20_000, 30), dtype=np.intp)
    gauss_only = AcoFamily(random_walk=True, p0=1.0, pf=1.0, levy=levy)._steps(guides, 3, np.random.default_rng(1))
    levy_only = AcoFamily(random_walk=True, p0=0.0, pf=0.0, levy=levy)._steps(guides, 3, np.random.default_rng(1))
    reference = np.random.default_rng(1).standard_normal(guides.shape)
    np.testing.assert_array_equal(gauss_only, reference)
    # P(|N(0,1)| > 6) ~ 2e-9, whereas Lévy-stable steps have a heavy tail.
    assert _tail_fraction(gauss_only) == 0.0
    assert _tail_fraction(levy_only) > 0.01
    assert not np.any(levy_only == reference)


def test_random_walk_rank_schedule() -> None:
    # p_r(i) = pf + (p0 - pf) e^{-μ i}: 0.88 at rank 1, about 0.53 at rank 50 (algorithms.md §14).
    n = 200_000
    for rank, p in ((0, 0.880), (49, 0.533)):
        guides = np.full((n, 3), rank, dtype=np.intp)
        steps = AcoFamily(random_walk=True)._steps(guides, 3, np.random.default_rng(rank))
        gauss = np.random.default_rng(rank).standard_normal(guides.shape)
        assert (steps == gauss).mean() == pytest.approx(p, abs=0.005)


def test_random_walk_per_ant_takes_one_rank_test_for_all_coordinates() -> None:
    # step_mode "rank_ant" (§4.2.2's text): an ant's coordinates are all Gaussian or all Lévy, Gaussian
    # with p_r of its guide's rank (0.88 at rank 1, 0.533 at rank 50).
    n = 100_000
    for rank, p in ((0, 0.880), (49, 0.533)):
        guides = np.full((n, 30), rank, dtype=np.intp)
        steps = AcoFamily(random_walk=True, step_mode="rank_ant")._steps(guides, 3, np.random.default_rng(rank))
        gauss = np.random.default_rng(rank).standard_normal(guides.shape)
        same = steps == gauss
        assert np.all(same.all(axis=1) | ~same.any(axis=1))  # whole rows
        assert same[:, 0].mean() == pytest.approx(p, abs=0.006)


def test_levy_generators_are_heavy_tailed_and_seeded() -> None:
    a = levy_steps((1000,), 1.5, np.random.default_rng(2))
    b = levy_steps((1000,), 1.5, np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    # A Lévy-stable tail falls as P(|X| > x) ~ x^-β: from 10 to 100 by 10^-1.5 = 0.0316 for β = 1.5 (a
    # Gaussian: P(|X| > 10) ~ 1e-23; Cauchy, β = 1: 0.1). Calibration (400,000 draws, seeds 0-3):
    # P(|X| > 10) = 0.0125-0.0128, ratio 0.0299-0.0318.
    x = np.abs(levy_steps((400_000,), 1.5, np.random.default_rng(0)))
    p10, p100 = (x > 10).mean(), (x > 100).mean()
    assert 0.011 < p10 < 0.0145
    assert 0.022 < p100 / p10 < 0.042
    # The authors' generator draws β ~ U(0.1, 2) per block: heavier still (0.157-0.162, ratio 0.46-0.49).
    c = levy_steps_code(4000, 100, np.random.default_rng(0))
    assert c.shape == (4000, 100) and np.all(np.isfinite(c))
    c = np.abs(c)
    p10, p100 = (c > 10).mean(), (c > 100).mean()
    assert 0.14 < p10 < 0.18 and 0.4 < p100 / p10 < 0.55


def test_experience_window_and_reset() -> None:
    exp = _Experience(3, window=10, n_windows=2)
    rng = np.random.default_rng(0)
    exp.choose(1, rng)
    exp.credit(1, 100.0, 60.0)
    assert exp.exp.tolist() == [1.0, 41.0, 1.0]
    for t in range(2, 11):
        exp.choose(t, rng)
        exp.credit(1, 60.0, 60.0)
    exp.choose(11, rng)  # a new window: probabilities from experience, experience back to ones
    assert exp.prob == pytest.approx(np.array([1.0, 41.0, 1.0]) / 43.0)
    assert exp.exp.tolist() == [1.0, 1.0, 1.0]
    for _ in range(11):  # 20 stalled iterations still credit...
        exp.credit(0, 60.0, 60.0)
    assert exp.stall == 20 and exp.prob[1] > 0.9
    exp.credit(0, 60.0, 60.0)  # ...the 21st resets to uniform
    assert exp.prob == pytest.approx(np.full(3, 1 / 3))


@pytest.mark.parametrize("name", ["acor", "acor-s", "acor-r", "acor-a", "acosrar"])
@pytest.mark.parametrize("budget", [1234, 333, 50])
def test_budget_is_exact(name: str, budget: int) -> None:
    prob = _problem()
    res = make_optimiser(name, pop_size=100).run(prob, budget, np.random.default_rng(0))
    assert res.evaluations == budget == prob.evaluations
    assert res.history_evaluations[-1] == budget


def test_same_seed_same_result_and_seed_matters() -> None:
    sc = default_scenario()
    runs = [
        make_optimiser("acosrar", pop_size=40).run(PathProblem(sc), 2000, np.random.default_rng(s)) for s in (4, 4, 5)
    ]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    assert runs[0].cost == runs[1].cost
    np.testing.assert_array_equal(runs[0].history, runs[1].history)
    assert not np.array_equal(runs[0].x, runs[2].x)


@pytest.mark.parametrize("name", ["acor", "acosrar"])
def test_converges_on_classic_functions(name: str) -> None:
    # Calibration (pop 50, 20,000 evaluations, seeds 0-9): acor reaches 1e-40 on the sphere and
    # 3-9 on shifted Rastrigin; acosrar 1e-7..1e-5 and 4-12. Random search with the same budget
    # stays above 20 (sphere) and 60 (Rastrigin).
    sph = make_optimiser(name, pop_size=50).run(sphere(10), 20_000, np.random.default_rng(0))
    ras = make_optimiser(name, pop_size=50).run(shifted_rastrigin(10), 20_000, np.random.default_rng(0))
    rand_s, rand_r = sphere(10), shifted_rastrigin(10)
    random_s = rand_s.evaluate(rand_s.sample_uniform(20_000, np.random.default_rng(0))).min()
    random_r = rand_r.evaluate(rand_r.sample_uniform(20_000, np.random.default_rng(0))).min()
    assert sph.cost < 1e-3 and sph.cost * 1e4 < random_s  # the optimiser, not random search, is judged
    assert ras.cost < 20.0 and ras.cost * 3 < random_r


def test_initial_population_is_charged_once() -> None:
    prob = _problem()
    rng = np.random.default_rng(0)
    x = prob.sample_uniform(100, rng)
    init = InitialPopulation(x, prob.evaluate(x), evaluations=100)
    res = make_optimiser("acor", pop_size=100).run(prob, 1000, rng, initial=init)
    assert res.evaluations == 1000
    assert prob.evaluations == 1000


def test_run_refuses_to_overspend() -> None:
    prob = _problem()
    run = Run(prob, 10)
    run.evaluate(prob.sample_uniform(8, np.random.default_rng(0)))
    from uavplan.errors import BudgetError

    with pytest.raises(BudgetError):
        run.evaluate(prob.sample_uniform(3, np.random.default_rng(0)))
    assert run.take(np.zeros((5, prob.dim))).shape[0] == 2


def test_no_feasible_start_is_a_clear_error() -> None:
    from uavplan.errors import InfeasibleScenarioError
    from uavplan.problem import FunctionProblem

    walled = FunctionProblem(lambda x: np.full(x.shape[0], np.inf), np.zeros(3), np.ones(3), name="walled")
    with pytest.raises(InfeasibleScenarioError, match="may have no feasible path"):
        make_optimiser("acosrar", pop_size=20).run(walled, 10_000, np.random.default_rng(0))
    assert walled.evaluations == 20 * 20  # 20 bounded redraws, all paid for


def test_a_loop_that_stops_spending_fails_instead_of_hanging() -> None:
    # Run.take paying for one row too few leaves a last row that no iteration can pay for; the loop
    # must hit the iteration cap (the budget) and raise instead of spinning forever.
    from uavplan.errors import BudgetError

    prob = _problem()
    run = Run(prob, 5)
    run.evaluate(prob.sample_uniform(4, np.random.default_rng(0)))
    run.end_iteration()
    with pytest.raises(BudgetError, match="without spending"):
        while not run.exhausted:
            run.evaluate(run.take(np.zeros((0, prob.dim))))
            run.end_iteration()
    assert run.iteration == run.max_iterations + 1 == 6


class _Recording(FunctionProblem):
    """A sphere that keeps every cost it returns, to check the run's bookkeeping from outside."""

    def __init__(self, dim: int) -> None:
        super().__init__(lambda x: np.sum(x * x, axis=1), np.full(dim, -5.0), np.full(dim, 5.0), "recording")
        self.seen: list[float] = []

    def _evaluate(self, population: np.ndarray) -> np.ndarray:
        f = super()._evaluate(population)
        self.seen.extend(f.tolist())
        return f


@pytest.mark.parametrize(
    "name", ["acor", "acosrar", "acopar", "avoa", "ccoavoa", "cmaes", "de", "pso", "spso", "eefo", "hloa"]
)
def test_history_is_the_running_best_of_what_was_evaluated(name: str) -> None:
    # Replaces checks that the history is monotone, which Run guarantees by construction: here every
    # history point must be the best of the costs the problem actually returned up to that evaluation
    # count, and the result's x must have that cost.
    prob = _Recording(4)
    params = {"cma_popsize": 8} if name == "cmaes" else {}
    res = make_optimiser(name, pop_size=20, **params).run(prob, 333, np.random.default_rng(1))
    seen = np.array(prob.seen)
    assert seen.size == res.evaluations == 333
    running = np.minimum.accumulate(seen)
    np.testing.assert_array_equal(res.history, running[res.history_evaluations - 1])
    assert res.cost == seen.min() and float(prob.func(res.x[None])[0]) == res.cost
    assert res.history[-1] < res.history[0]  # and it did improve on the initial population
