"""Internals of the compared optimisers observed through their real loops: L-SHADE's linear population
reduction, archive and success memory; AVOA's elites against a sequential oracle; CCO-AVOA's add-ons one
by one; HLOA's ``crypsis = "split"``; EEFO's ``levy_abs = False``."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from uavplan.optimisers import avoa as avoa_mod
from uavplan.optimisers import de as de_mod
from uavplan.optimisers import eefo as eefo_mod
from uavplan.optimisers import hloa as hloa_mod
from uavplan.optimisers import make_optimiser
from uavplan.problem import FunctionProblem
from uavplan.testfunctions import shifted_rastrigin


class Batches(FunctionProblem):
    """Shifted Rastrigin on ±5.12 that keeps every evaluated batch and its costs."""

    def __init__(self, dim: int = 5, func: Any = None) -> None:
        base = shifted_rastrigin(dim, seed=1)
        super().__init__(func or base.func, base.lower, base.upper, "batches")
        self.x: list[np.ndarray] = []
        self.f: list[np.ndarray] = []

    def _evaluate(self, population: np.ndarray) -> np.ndarray:
        f = super()._evaluate(population)
        self.x.append(population.copy())
        self.f.append(np.asarray(f, dtype=np.float64).copy())
        return f


def _spy(monkeypatch: pytest.MonkeyPatch, owner: Any, name: str, calls: list[Any]) -> None:
    """Record (args, result) of every call the loop makes to owner.name."""
    original = getattr(owner, name)

    def spy(*args: Any, **kwargs: Any) -> Any:
        out = original(*args, **kwargs)
        calls.append((args, out))
        return out

    monkeypatch.setattr(owner, name, spy)


# ----------------------------------------------------------------------------------------------- L-SHADE


def test_lshade_population_shrinks_linearly_to_n_min() -> None:
    # Tanabe & Fukunaga (2014): N_{g+1} = round((N_min - N_init)/MAX_NFE · NFE + N_init), N_min = 4.
    prob = Batches()
    n0, budget = 60, 6000
    make_optimiser("de", pop_size=n0).run(prob, budget, np.random.default_rng(0))
    sizes = [b.shape[0] for b in prob.x]
    assert sizes[0] == n0 and sum(sizes) == budget
    used = np.cumsum(sizes)
    for k in range(1, len(sizes) - 2):  # the last batch is whatever budget is left
        expected = max(4, min(sizes[k], round((4 - n0) / budget * used[k] + n0)))
        assert sizes[k + 1] == expected, k
    assert sizes[-2] == 4  # the last full generation runs at N_min
    # Linear in the evaluations spent: at half the budget the population is halfway down.
    half = sizes[int(np.searchsorted(used, budget / 2))]
    assert abs(half - (n0 + 4) / 2) <= 1


def test_lshade_archive_collects_replaced_parents_and_is_capped(monkeypatch: pytest.MonkeyPatch) -> None:
    # r2 is drawn from population ∪ archive: the pool size of that draw reveals the archive size.
    calls: list[Any] = []
    _spy(monkeypatch, de_mod, "distinct_indices", calls)
    prob = Batches()
    make_optimiser("de", pop_size=40).run(prob, 4000, np.random.default_rng(2))
    pools = [(args[0], args[1]) for args, _ in calls if len(args[2]) == 2]  # the r2 draws (avoid rows and r1)
    archive = [pool - n for n, pool in pools]
    assert archive[0] == 0
    # Generation 1: parents are the initial population sorted by cost; strict improvements enter the archive.
    parents = np.sort(prob.f[0], kind="stable")[:40]
    assert archive[1] == int((prob.f[1] < parents).sum()) > 0
    for (n, _), a in zip(pools, archive, strict=True):
        assert a <= round(2.6 * n)
    assert max(archive) == round(2.6 * 40) or max(archive) > 40  # it fills up before the population shrinks


def test_lshade_memory_takes_the_lehmer_mean_of_successful_f(monkeypatch: pytest.MonkeyPatch) -> None:
    lehmer: list[Any] = []
    draws: list[Any] = []
    _spy(monkeypatch, de_mod, "lehmer_mean", lehmer)
    original_draw = de_mod.Lshade._draw_f

    def draw_f(loc: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = original_draw(loc, rng)
        draws.append(((loc.copy(),), out))
        return out

    monkeypatch.setattr(de_mod.Lshade, "_draw_f", staticmethod(draw_f))
    make_optimiser("de", pop_size=40, memory_size=3).run(Batches(), 40 + 40 * 8, np.random.default_rng(3))
    locs = [np.unique(args[0]) for args, _ in draws]  # M_F of the slot each individual drew
    assert locs[0].tolist() == [0.5]  # M_F starts at 0.5 in every slot
    # Each successful generation writes M_CR then M_F (two Lehmer means) into the next slot in turn.
    f_means = [out for _, out in lehmer[1::2]]
    assert len(f_means) >= 3
    for (values, gains), _ in lehmer[1::2]:
        assert np.all(values > 0) and np.all(values <= 1) and np.all(gains > 0)
    # Generation 2 draws from slots {M_F[0] = first mean, 0.5, 0.5}; after three successes all slots are new.
    assert set(locs[1].tolist()) <= {0.5, f_means[0]} and f_means[0] in locs[1]
    later = set(locs[3].tolist())
    assert later <= set(f_means[:3]) and 0.5 not in later


# ----------------------------------------------------------------------------------------------- AVOA


def _spy_moves(monkeypatch: pytest.MonkeyPatch) -> list[tuple[np.ndarray, float, float]]:
    """(population, f_B1, f_B2) as each AVOA move starts (the elites object is updated in place, so copied)."""
    seen: list[tuple[np.ndarray, float, float]] = []
    original = avoa_mod.AvoaFamily._move

    def move(self: Any, problem: Any, x: np.ndarray, elites: Any, *rest: Any) -> np.ndarray:
        seen.append((x.copy(), elites.f1, elites.f2))
        return original(self, problem, x, elites, *rest)

    monkeypatch.setattr(avoa_mod.AvoaFamily, "_move", move)
    return seen


def _sequential_elites(xs: list[np.ndarray], fs: list[np.ndarray]) -> list[tuple[float, float]]:
    """The authors' rule, row by row (algorithms.md §9): if f < f1: B1 = x elif f1 < f < f2: B2 = x."""
    f1 = f2 = math.inf
    out = []
    for f in fs:
        for v in f:
            if v < f1:
                f1 = v
            elif f1 < v < f2:
                f2 = v
        out.append((f1, f2))
    return out


@pytest.mark.parametrize("mode", ["persistent", "current_pop"])
def test_avoa_elites_follow_the_rule(mode: str, monkeypatch: pytest.MonkeyPatch) -> None:
    moves = _spy_moves(monkeypatch)
    prob = Batches()
    make_optimiser("avoa", pop_size=30, avoa_elites=mode).run(prob, 30 * 12, np.random.default_rng(4))
    seen = [(f1, f2) for _, f1, f2 in moves]  # the elites each move used
    if mode == "persistent":
        expected = _sequential_elites(prob.x, prob.f)[: len(seen)]
    else:  # the two best of the current population (all of it is re-evaluated every iteration)
        expected = [tuple(np.sort(f)[:2]) for f in prob.f[: len(seen)]]
    assert seen == expected
    if mode == "persistent":  # the best is kept across iterations even though positions are overwritten
        assert all(b[0] <= a[0] for a, b in itertools.pairwise(seen))


def test_ccoavoa_addons_one_by_one(monkeypatch: pytest.MonkeyPatch) -> None:
    n, iters = 20, 6
    pattern = {"": [n], "chaos": [n], "cauchy": [n, 1], "qobl": [n, 1], "chaos+cauchy+qobl": [n, 1, 1]}
    results = {}
    for addons, per_iter in pattern.items():
        prob = Batches()
        budget = n + sum(per_iter) * iters + (len(per_iter) - 1)  # the add-ons also run after the initial population
        res = make_optimiser("avoa", pop_size=n, cco_addons=addons).run(prob, budget, np.random.default_rng(5))
        sizes = [b.shape[0] for b in prob.x]
        assert sizes == [n, *per_iter[1:]] + per_iter * iters, addons
        results[addons] = (res, prob)
    # chaos: no extra evaluation, but P's draw comes from the logistic map, so the run differs from AVOA's.
    assert not np.array_equal(results[""][0].x, results["chaos"][0].x)
    # qobl: each candidate lies between the box centre and the opposite of the B1 it was made from.
    prob = results["qobl"][1]
    centre = 0.5 * (prob.lower + prob.upper)
    best_so_far = np.inf
    b1 = None
    for x, f in zip(prob.x, prob.f, strict=True):
        if x.shape[0] == 1 and b1 is not None:
            opposite = prob.lower + prob.upper - b1
            lo, hi = np.minimum(centre, opposite), np.maximum(centre, opposite)
            assert np.all(x[0] >= lo - 1e-12) and np.all(x[0] <= hi + 1e-12)
        i = int(np.argmin(f))
        if f[i] < best_so_far:
            best_so_far, b1 = f[i], x[i]


def test_ccoavoa_chaos_follows_the_logistic_map(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[Any] = []
    _spy(monkeypatch, avoa_mod._Logistic, "next", calls)
    res = make_optimiser("avoa", pop_size=20, cco_addons="chaos").run(Batches(), 20 * 8, np.random.default_rng(6))
    values = [out for _, out in calls]
    assert len(values) == res.iterations == 7  # one draw per iteration, for P
    c = 0.7  # L0
    for v in values:
        c = 4 * c * (1 - c)
        assert v == pytest.approx(c, rel=1e-12)


def test_ccoavoa_improving_candidate_replaces_b1_and_the_worst(monkeypatch: pytest.MonkeyPatch) -> None:
    # Cauchy add-on only: batches n, 1, n, 1, ... A candidate better than every cost so far becomes B1 and
    # takes the worst vulture's place, so the next move starts from a population that contains it. On a
    # 2-D sphere B1·(1 + C) improves on B1 whenever both C_d fall in (-2, 0), about one draw in eight.
    moves = _spy_moves(monkeypatch)
    prob = Batches(2, lambda x: np.sum(x * x, axis=1))
    n = 20
    make_optimiser("avoa", pop_size=n, cco_addons="cauchy").run(prob, n + 1 + (n + 1) * 30, np.random.default_rng(7))
    improving = 0
    for k, (pop, f1, _) in enumerate(moves):
        single = 2 * k + 1  # the candidate evaluated just before move k
        cand, fc = prob.x[single][0], prob.f[single][0]
        if fc < min(float(f.min()) for f in prob.f[:single]):
            improving += 1
            assert f1 == fc
            assert any(np.array_equal(cand, row) for row in pop)
            worst = int(np.argmax(prob.f[single - 1]))  # the population's costs when the candidate came
            np.testing.assert_array_equal(pop[worst], cand)
    assert improving >= 1


# ----------------------------------------------------------------------------------------------- HLOA, EEFO


def test_hloa_split_crypsis_leaves_the_second_term_unscaled(monkeypatch: pytest.MonkeyPatch) -> None:
    # The crypsis bracket is c1·(first + rest) in the MATLAB ("code") and c1·first + rest in "split", where
    # rest = -sign·c2·cos(·) - sin(·). With a constant palette c (c1 = c2 = c) and the same draws, the first
    # move's crypsis deviation D = (new - best)/(Δ(1 - t/T)) is c·F + c²·A + c·B ("code": D/c linear in c)
    # or c·F + c·A + B ("split": D linear in c).
    first_moves: dict[tuple[str, float], np.ndarray] = {}
    for mode in ("code", "split"):
        for c in (1.0, 2.0, 3.0):
            calls: list[Any] = []
            monkeypatch.setattr(hloa_mod, "PALETTE", np.full(30, c))
            _spy(monkeypatch, hloa_mod.Hloa, "_move", calls)
            make_optimiser("hloa", pop_size=20, crypsis=mode).run(Batches(), 100, np.random.default_rng(8))
            (_, _, _pop, best, t, total, _), new = calls[0]
            first_moves[(mode, c)] = (new - best) / (hloa_mod.DELTA * (1 - t / total))
            monkeypatch.undo()
    code = {c: first_moves[("code", c)] for c in (1.0, 2.0, 3.0)}
    split = {c: first_moves[("split", c)] for c in (1.0, 2.0, 3.0)}
    np.testing.assert_array_equal(code[1.0], split[1.0])  # c = 1: the two readings agree
    np.testing.assert_allclose(code[1.0], split[1.0], rtol=1e-12, atol=1e-12)  # c = 1: both readings agree
    cryp = np.any(code[2.0] != code[1.0], axis=1)  # the other moves do not read the palette
    assert 3 <= cryp.sum() <= 17  # about half the lizards
    np.testing.assert_array_equal(split[3.0][~cryp], code[1.0][~cryp])
    second = {
        "code/c": code[3.0] / 3 - 2 * code[2.0] / 2 + code[1.0],
        "code": code[3.0] - 2 * code[2.0] + code[1.0],
        "split": split[3.0] - 2 * split[2.0] + split[1.0],
    }
    np.testing.assert_allclose(second["code/c"][cryp], 0.0, atol=1e-9)
    np.testing.assert_allclose(second["split"][cryp], 0.0, atol=1e-9)
    assert np.abs(second["code"][cryp]).max() > 0.1  # so the two readings really differ


def test_eefo_levy_abs_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    # A fixed Lévy draw of -0.7 everywhere: with levy_abs its magnitude 0.7 is used, which is what the
    # signed variant does with +0.7. Identical runs then prove the switch applies |·| and nothing else.
    def run(value: float, levy_abs: bool) -> np.ndarray:
        monkeypatch.setattr(eefo_mod, "levy_steps", lambda shape, beta, rng: np.full(shape, value))
        return make_optimiser("eefo", pop_size=20, levy_abs=levy_abs).run(Batches(), 600, np.random.default_rng(9)).x

    np.testing.assert_array_equal(run(-0.7, True), run(0.7, False))
    assert not np.array_equal(run(-0.7, True), run(-0.7, False))
