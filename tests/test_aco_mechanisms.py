"""ACOSRA_R's mechanisms observed through the real optimiser loop (spy problems and wrapped methods).

The helper tests in test_aco.py check ``_guides``, ``_steps`` and ``_Experience`` one call at a time;
these check that the loop actually uses them: repair runs (only) when A is on, the operator that
improved the best is the one credited, q0 follows Eq. 19 over the run's own budget, p_r follows
Eq. 21 by guide rank, and every profile switch changes the run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from uavplan.optimisers import InitialPopulation, make_optimiser
from uavplan.optimisers import aco as aco_mod
from uavplan.optimisers.aco import CODE_PROFILE, AcoFamily, rank_weights
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.repair import infeasible_waypoints
from uavplan.scenario import default_scenario
from uavplan.testfunctions import sphere

FloatArray = np.ndarray


class SpyPathProblem(PathProblem):
    """The default scenario, recording every repair call and the share of collision-free ants before and after it."""

    def __init__(self) -> None:
        super().__init__(default_scenario(), init_repair=None)  # only the loop's repairs are recorded
        self.repairs: list[str] = []
        self.free: list[tuple[float, float]] = []

    def _free_share(self, population: FloatArray) -> float:
        """Share of ants with every waypoint outside every inflated cylinder band."""
        return float((~infeasible_waypoints(self.scenario, self.encoding.decode(population)).any(axis=1)).mean())

    def repair(self, population: FloatArray, operator: str, rng: np.random.Generator) -> FloatArray:
        out = super().repair(population, operator, rng)
        self.repairs.append(operator)
        self.free.append((self._free_share(population), self._free_share(out)))
        return out


def test_repair_runs_in_the_loop_only_with_a_and_raises_the_feasible_fraction() -> None:
    counts = {}
    for name in ("acor", "acor-s", "acor-r", "acor-a", "acosrar"):
        prob = SpyPathProblem()
        res = make_optimiser(name, pop_size=40).run(prob, 40 * 11, np.random.default_rng(0))
        counts[name] = (len(prob.repairs), res.iterations)
    assert {n: c for n, (c, _) in counts.items() if n in ("acor", "acor-s", "acor-r")} == dict.fromkeys(
        ("acor", "acor-s", "acor-r"), 0
    )
    assert counts["acor-a"] == counts["acosrar"] == (10, 10)  # one operator per iteration
    # The default scenario's cylinders catch many sampled ants. Calibration (seeds 0-5): 0.60-0.72 of the
    # sampled ants are collision-free at their waypoints before repair, 0.78-0.91 after it (mean gain
    # 0.18-0.24; not 1, because re-encoding clips the spherical coordinates of the waypoints after a moved one).
    prob = SpyPathProblem()
    make_optimiser("acosrar", pop_size=40).run(prob, 40 * 11, np.random.default_rng(0))
    before, after = np.array(prob.free).T
    assert set(prob.repairs) <= {"x", "y", "z"}
    assert before.mean() < 0.8
    assert after.mean() - before.mean() > 0.1


class OperatorProblem(FunctionProblem):
    """A 3-D sphere whose repair operator 'y' halves every solution towards the optimum while 'x' and
    'z' throw it to a corner; costs below a floor all read as the floor, so improvement stops once the
    best reaches it. Scaled by 1e30 so that 'y''s gains (a quarter of the best cost per use) dwarf the
    initial experience of 1 for the whole run."""

    repair_operators = ("x", "y", "z")

    def __init__(self, floor: float = 0.0) -> None:
        super().__init__(lambda x: np.maximum(1e30 * np.sum(x * x, axis=1), floor), -np.ones(3), np.ones(3), "ops")
        self.calls: list[str] = []

    def repair(self, population: FloatArray, operator: str, rng: np.random.Generator) -> FloatArray:
        self.calls.append(operator)
        return 0.5 * population if operator == "y" else np.ones_like(population)


def test_the_improving_operator_is_credited_and_then_preferred() -> None:
    prob = OperatorProblem()
    make_optimiser("acosrar", pop_size=20).run(prob, 20 + 20 * 40, np.random.default_rng(1))
    calls = np.array(prob.calls)
    assert calls.shape == (40,)
    first, later = calls[:10], calls[10:]
    # Window 1: uniform probabilities. From window 2 on they follow the experience, which only 'y' earned
    # (the others never improve the best). Crediting any other operator would make it the favourite.
    assert (first == "y").sum() < 10
    assert (later == "y").mean() > 0.9


def test_probabilities_follow_each_windows_experience() -> None:
    # A floor reached after about ten 'y' repairs (halving 1e30·|x|² ≈ 1e29 to 1e23): 'y' is the favourite
    # while it improves the best, and the first window after the improvements stop earns nothing, so
    # the next window's probabilities are uniform again.
    prob = OperatorProblem(floor=1e23)
    make_optimiser("acosrar", pop_size=20).run(prob, 20 + 20 * 120, np.random.default_rng(2))
    is_y = np.array(prob.calls) == "y"
    assert is_y[10:20].mean() > 0.8
    # Binomial(90, 1/3) for the last 90 iterations: mean 30, sd 4.5. Kept favourite, 'y' would be near 90.
    tail = is_y[30:]
    assert abs(tail.sum() - tail.size / 3) < 4.5 * math.sqrt(tail.size * 2 / 9)


def test_a_stall_longer_than_n_win_windows_resets_the_experience(monkeypatch: pytest.MonkeyPatch) -> None:
    # The loop feeds the experience the archive's best before and after each iteration: its stall count
    # is the run's own count of iterations without improvement, and past n_win windows (20 iterations)
    # experience and probabilities are back to uniform. (With n_win = 2 such a stall always spans a whole
    # window without gains, whose refresh is uniform already, so this state is the only place to see it.)
    states: list[tuple[int, np.ndarray, np.ndarray]] = []

    class Recording(aco_mod._Experience):
        def credit(self, op: int, before: float, after: float) -> None:
            super().credit(op, before, after)
            states.append((self.stall, self.exp.copy(), self.prob.copy()))

    monkeypatch.setattr(aco_mod, "_Experience", Recording)
    res = make_optimiser("acosrar", pop_size=20).run(
        OperatorProblem(floor=1e23), 20 + 20 * 60, np.random.default_rng(2)
    )
    stall = [s for s, _, _ in states]
    improved = np.diff(res.history) < 0
    expected, run_len = [], 0
    for imp in improved:
        run_len = 0 if imp else run_len + 1
        expected.append(run_len)
    assert stall == expected
    assert max(stall) > 20
    for s, exp, prob in states:
        if s > 20:
            np.testing.assert_array_equal(exp, np.ones(3))
            np.testing.assert_array_equal(prob, np.full(3, 1 / 3))


def test_credit_goes_to_the_operator_that_was_drawn(monkeypatch: pytest.MonkeyPatch) -> None:
    drawn: list[int] = []
    credited: list[int] = []

    class Recording(aco_mod._Experience):
        def choose(self, t: int, rng: np.random.Generator) -> int:
            op = super().choose(t, rng)
            drawn.append(op)
            return op

        def credit(self, op: int, before: float, after: float) -> None:
            credited.append(op)
            super().credit(op, before, after)

    monkeypatch.setattr(aco_mod, "_Experience", Recording)
    prob = OperatorProblem()
    make_optimiser("acosrar", pop_size=20).run(prob, 20 + 20 * 25, np.random.default_rng(3))
    assert len(drawn) == 25 and credited == drawn
    assert [("x", "y", "z")[i] for i in drawn] == prob.calls


# ----------------------------------------------------------------------------- guides and steps


def _record(monkeypatch: pytest.MonkeyPatch, method: str) -> list[Any]:
    """Wrap an AcoFamily method so that every call made by the loop is recorded (args, result)."""
    calls: list[Any] = []
    original = getattr(AcoFamily, method)

    def spy(self: AcoFamily, *args: Any) -> Any:
        out = original(self, *args)
        calls.append((args, out))
        return out

    monkeypatch.setattr(AcoFamily, method, spy)
    return calls


def _rank0_fraction_check(fractions: np.ndarray, expected: np.ndarray, n: int) -> None:
    """Every group of 10 iterations within 4.5 binomial sd of Eq. 19's expectation."""
    for lo in range(0, fractions.size, 10):
        got, exp = fractions[lo : lo + 10].mean(), expected[lo : lo + 10].mean()
        sd = math.sqrt(exp * (1 - exp) / (n * min(10, fractions.size - lo)))
        assert abs(got - exp) < 4.5 * sd, (lo, got, exp)


@pytest.mark.parametrize("lam", [0.15, 3.0])
def test_q0_follows_eq19_over_the_runs_own_budget(lam: float, monkeypatch: pytest.MonkeyPatch) -> None:
    # T is the number of iterations the budget pays for after the initial population (algorithms.md §3.2).
    # λ = 0.15 is the paper's (q0 falls from 0.50 to 0.43); λ = 3 makes the decay visible (0.50 to 0.025).
    # A wrong horizon (T = 1) drives q0 to ~0 within 20 iterations with either λ.
    calls = _record(monkeypatch, "_guides")
    k, iters = 200, 40
    make_optimiser("acor-s", pop_size=k, q0_lambda=lam).run(sphere(6), k * (iters + 1), np.random.default_rng(0))
    assert len(calls) == iters
    t = np.arange(1, iters + 1)
    assert [c[0][3] for c in calls] == t.tolist() and {c[0][4] for c in calls} == {iters}
    w0 = rank_weights(k, 0.2)[0]
    q0 = 0.5 * np.exp(-lam * t / iters)
    expected = q0 + (1 - q0) * w0  # greedy ants plus roulette ants that draw rank 1
    fractions = np.array([(g[:, 0] == 0).mean() for _, g in calls])
    _rank0_fraction_check(fractions, expected, k)
    assert fractions[-10:].mean() > (0.35 if lam == 0.15 else 0.0)


def test_constant_q0_of_the_code_profile_is_flat(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _record(monkeypatch, "_guides")
    k, iters = 200, 40
    make_optimiser("acosrar", pop_size=k, q0_lambda=3.0, **CODE_PROFILE).run(
        sphere(6), k * (iters + 1), np.random.default_rng(0)
    )
    w0 = rank_weights(k, 0.2)[0]
    fractions = np.array([(g[:, 0] == 0).mean() for _, g in calls])
    _rank0_fraction_check(fractions, np.full(iters, 0.5 + 0.5 * w0), k)


def _levy_mask(monkeypatch: pytest.MonkeyPatch) -> tuple[list[Any], list[FloatArray]]:
    """Record the loop's _steps calls and the Lévy arrays it drew: a step equal to its Lévy draw is a Lévy step."""
    steps = _record(monkeypatch, "_steps")
    # The numpy steps: the rank rule's kernels (_rank_code_steps) give the same bits (test_aco_kernels.py)
    # but form the Lévy steps only where they are used, so there is no whole Lévy array to compare with.
    monkeypatch.setattr(aco_mod, "path_kernels", lambda: None)
    levy: list[FloatArray] = []
    for name in ("levy_steps", "levy_steps_code"):
        original = getattr(aco_mod, name)

        def spy(*args: Any, _original: Any = original) -> FloatArray:
            out = _original(*args)
            levy.append(out)
            return out

        monkeypatch.setattr(aco_mod, name, spy)
    return steps, levy


def test_gauss_or_levy_follows_p_r_by_guide_rank(monkeypatch: pytest.MonkeyPatch) -> None:
    steps, levy = _levy_mask(monkeypatch)
    k = 100
    # With S on, about half the guides are rank 1, so that bin is large enough to pin p_r(1) = 0.880.
    make_optimiser("acor-r", pop_size=k, state_transition=True).run(sphere(6), k * 21, np.random.default_rng(0))
    guides = np.concatenate([c[0][0] for c in steps]).ravel()
    # The default Lévy generator (the authors' levy.m) draws one row per coordinate block: reshape to the ants.
    gauss = np.concatenate([c[1] != lv.reshape(c[1].shape) for c, lv in zip(steps, levy, strict=True)]).ravel()
    p_r = 0.5 + 0.4 * np.exp(-0.05 * (guides + 1.0))  # Eq. 21, rank i = archive index + 1
    # Bins of guide rank; the Gaussian fraction in each within 4.5 sd of the mean of p_r there.
    # The rank-1 bin alone: p_r(1) = 0.880.
    for lo, hi in ((0, 1), (1, 10), (10, 30), (30, k)):
        sel = (guides >= lo) & (guides < hi)
        exp = p_r[sel].mean()
        sd = math.sqrt((p_r[sel] * (1 - p_r[sel])).sum()) / sel.sum()
        assert abs(gauss[sel].mean() - exp) < 4.5 * sd, (lo, gauss[sel].mean(), exp)
    assert gauss[guides == 0].mean() == pytest.approx(0.880, abs=0.01)  # sd 0.003
    assert gauss[guides >= 30].mean() < 0.75


def test_code_profile_flips_one_fair_coin_per_block(monkeypatch: pytest.MonkeyPatch) -> None:
    steps, levy = _levy_mask(monkeypatch)
    k = 100
    make_optimiser("acosrar", pop_size=k, **CODE_PROFILE).run(sphere(6), k * 21, np.random.default_rng(0))
    # (ants, 6): 3 blocks of 2; the code's Lévy generator draws one row per block.
    gauss = np.concatenate([c[1] != lv.reshape(c[1].shape) for c, lv in zip(steps, levy, strict=True)])
    guides = np.concatenate([c[0][0] for c in steps])
    blocks = gauss.reshape(gauss.shape[0], 3, 2)
    assert np.all(blocks[..., 0] == blocks[..., 1])  # one coin per block
    coins = blocks[..., 0].ravel()
    sd = math.sqrt(0.25 / coins.size)
    assert abs(coins.mean() - 0.5) < 4.5 * sd
    # Independent of the guide's rank (unlike Eq. 21).
    g = guides.reshape(guides.shape[0], 3, 2)[..., 0].ravel()
    assert abs(coins[g == 0].mean() - 0.5) < 4.5 * math.sqrt(0.25 / (g == 0).sum())


@pytest.mark.parametrize(("granularity", "per"), [("ant", 1), ("block", 3), ("dim", 6)])
def test_guide_granularity_in_the_loop(granularity: str, per: int, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _record(monkeypatch, "_guides")
    make_optimiser("acor", pop_size=50, guide_granularity=granularity).run(sphere(6), 50 * 3, np.random.default_rng(0))
    g = np.concatenate([c[1] for c in calls])
    distinct = g.reshape(g.shape[0], per, 6 // per)
    assert np.all(distinct == distinct[..., :1])  # one guide per ant, block or coordinate
    if per > 1:
        assert (distinct[..., 0] != distinct[:, :1, 0]).any(axis=1).mean() > 0.5  # and they do differ


def test_every_profile_switch_changes_the_run() -> None:
    prob = sphere(6)
    variants: dict[str, dict[str, Any]] = {
        "paper": {},
        "code": dict(CODE_PROFILE),
        "granularity=block": {"guide_granularity": "block"},
        "granularity=dim": {"guide_granularity": "dim"},
        "step_mode=block_coin": {"step_mode": "block_coin"},
        "levy=mantegna": {"levy": "mantegna"},  # the default is "code" (docs/factor_study.md)
        "q0_mode=const": {"q0_mode": "const"},
    }
    xs = {
        name: make_optimiser("acosrar", pop_size=30, **kw).run(prob, 30 * 6, np.random.default_rng(4)).x
        for name, kw in variants.items()
    }
    names = list(xs)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert not np.array_equal(xs[a], xs[b]), (a, b)


def test_leaving_an_infeasible_best_credits_no_infinite_experience() -> None:
    # A caller's initial population may be all infeasible (+inf): the first feasible ant is an improvement
    # of infinite size, which must not become infinite experience (NaN probabilities at the next window).
    prob = OperatorProblem()
    x = np.full((20, 3), 0.9)
    init = InitialPopulation(x, np.full(20, np.inf), evaluations=20)
    make_optimiser("acosrar", pop_size=20).run(prob, 20 + 20 * 15, np.random.default_rng(0), initial=init)
    assert len(prob.calls) == 15  # the run went on choosing operators past the first window
    exp = aco_mod._Experience(3, window=10, n_windows=2)
    exp.credit(1, math.inf, 3.0)
    assert exp.exp.tolist() == [1.0, 1.0, 1.0] and exp.stall == 0


def test_sampling_follows_eq16_17_in_the_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    # Every new ant coordinate is guide + σ·step with σ = ξ·Σ_e |x_e - x_guide| / (k - 1) (Eq. 17, ξ = 0.6),
    # rebuilt here from what the loop passed to and got from its helpers, and from what it evaluated.
    guides = _record(monkeypatch, "_guides")
    steps = _record(monkeypatch, "_steps")
    devs: list[Any] = []
    original = aco_mod.archive_deviations

    def spy(archive: FloatArray, order: Any = None) -> FloatArray:
        out = original(archive, order)
        devs.append((archive.copy(), out))
        return out

    monkeypatch.setattr(aco_mod, "archive_deviations", spy)
    batches: list[FloatArray] = []

    class Spy(FunctionProblem):
        def _evaluate(self, population: FloatArray) -> FloatArray:
            batches.append(population.copy())
            return super()._evaluate(population)

    base = sphere(6)
    prob = Spy(base.func, base.lower, base.upper, "sphere")
    k = 20
    make_optimiser("acor", pop_size=k).run(prob, k * 6, np.random.default_rng(0))
    assert len(devs) == len(guides) == len(steps) == 5
    cols = np.arange(6)
    for (archive, dev), (_, g), (_, st), new in zip(devs, guides, steps, batches[1:], strict=True):
        expected = archive[g, cols] + 0.6 * dev[g, cols] / (k - 1) * st
        inside = (expected > prob.lower) & (expected < prob.upper)
        assert inside.mean() > 0.7  # the first iterations spread widely: about 15 % are clipped (seed 0)
        np.testing.assert_allclose(new[inside], expected[inside], rtol=1e-12, atol=1e-12)
