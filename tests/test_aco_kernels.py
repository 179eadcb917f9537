"""The ACO_R loop's numba kernels (merge, column orders, sampling) give the numpy reference's bits.

Also pins a few runs to the values the code gave before these kernels existed (recorded with the
numpy-only loop), on the platform those values were recorded on.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
import pytest
from scipy.special import gamma

from uavplan.encoding import SphericalEncoding, path_kernels
from uavplan.optimisers import aco as aco_mod
from uavplan.optimisers import make_optimiser
from uavplan.optimisers._stochastic import levy_steps_code, mantegna_sigma, standard_normal
from uavplan.optimisers.aco import (
    archive_deviations,
    archive_deviations_numpy,
    merge_archive,
    merge_archive_numpy,
    sample_ants,
)
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.scenario import default_scenario, paper_scenario
from uavplan.testfunctions import sphere

pytestmark = pytest.mark.skipif(path_kernels() is None, reason="numba not importable")


def _digest(res: Any) -> str:
    return hashlib.sha256(res.x.tobytes() + res.history.tobytes()).hexdigest()[:16]


def _numerics_fingerprint() -> str:
    """Bits of the transcendental functions a run uses (numpy's SIMD builds differ in the last ulp)."""
    rng = np.random.default_rng(0)
    a, b = np.abs(rng.standard_normal(4096)), 1.0 / rng.uniform(0.1, 2.0, 4096)
    parts = [np.power(a, b), np.exp(-a), np.arctan2(a - 1.0, b), np.hypot(a, b), np.sin(a), gamma(b)]
    enc = SphericalEncoding.for_scenario(default_scenario())
    parts.append(enc.decode(rng.uniform(enc.lower, enc.upper, (64, enc.dim))))  # numba's libm
    return hashlib.sha256(b"".join(p.tobytes() for p in parts)).hexdigest()[:16]


#: (scenario, algorithm, seed, cost.hex(), digest of x and history), recorded before the kernels on this
#: fingerprint (numpy 2.4 with AVX-512, glibc); pop 60 x 16 on the default scenario, 500 x 21 on paper:1 n=10.
PINNED_FINGERPRINT = "6faac5e2429a4b57"
PINS = [
    ("default", "acosrar", 1, "0x1.f232342294756p+11", "dd53d550a95a640d"),
    ("default", "acosrar", 2, "0x1.fcd9ea3ea9ec4p+11", "d32ebb008468e580"),
    ("default", "acor-r", 1, "0x1.32856703ee395p+12", "eac578a5708f89bf"),
    ("default", "acor-r", 2, "0x1.0cce7b12516f1p+12", "6516a36bd50ee72f"),
    ("default", "acor-a", 1, "0x1.be915b596a0a9p+11", "dbc7d63c91e72ec8"),
    ("default", "acor-a", 2, "0x1.eca77bd944bb1p+11", "9ad28639b2fd35ab"),
    ("default", "acor", 1, "0x1.28117305f7d5dp+12", "c6fa9e44e5e25343"),
    ("default", "acor", 2, "0x1.fcab45f040e17p+11", "a049d3035826780f"),
    ("paper1", "acosrar", 1, "0x1.43d55ab5c6fc6p+12", "250e00437bfa5baf"),
    ("paper1", "acor-r", 1, "0x1.b9a56106df718p+12", "5c1a0283f78f37ee"),
    ("paper1", "acor-a", 1, "0x1.512dbaef3f308p+12", "d2609392e4a1903b"),
]


@pytest.mark.parametrize(("where", "name", "seed", "cost", "digest"), PINS)
def test_runs_equal_the_values_before_the_kernels(
    where: str, name: str, seed: int, cost: str, digest: str, request: pytest.FixtureRequest
) -> None:
    if _numerics_fingerprint() != PINNED_FINGERPRINT:
        pytest.skip("pins recorded with other last-ulp transcendental functions (the reference test below still runs)")
    if where == "paper1":
        prob, k, iters = PathProblem(paper_scenario(1, 10, request.getfixturevalue("paper_dem"))), 500, 20
    else:
        # recorded with the paper's semantics (+inf for an infeasible path), which the default map kept before it
        # became flight mode (issue 20: ranked by the feasibility rules, tested in test_feasibility_rules.py)
        prob, k, iters = PathProblem(default_scenario(), feasibility_rules=False), 60, 15
    res = make_optimiser(name, pop_size=k).run(prob, k * (iters + 1), np.random.default_rng(seed))
    assert (res.cost.hex(), _digest(res)) == (cost, digest)


VARIANTS: list[tuple[str, dict[str, Any]]] = [
    ("acosrar", {}),
    ("acor", {}),
    ("acor-s", {}),
    ("acor-r", {}),
    ("acor-a", {}),
    ("acosrar", {"repair_choice": "waypoint"}),
    ("acosrar", {"levy": "mantegna"}),
    ("acosrar", {"step_mode": "block_coin", "guide_granularity": "block", "q0_mode": "const"}),
    ("acosrar", {"step_mode": "rank_ant", "guide_granularity": "dim"}),
    ("acosrar", {"pop_size": 7}),
]


@pytest.mark.parametrize(("name", "params"), VARIANTS)
@pytest.mark.parametrize("problem", ["path", "sphere"])
def test_loop_with_kernels_equals_the_numpy_loop(
    name: str, params: dict[str, Any], problem: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def run() -> Any:
        prob = PathProblem(default_scenario()) if problem == "path" else sphere(7)
        # a budget that is not a whole number of iterations: the last one is partial
        return make_optimiser(name, **{"pop_size": 40, **params}).run(prob, 40 * 12 + 13, np.random.default_rng(5))

    fast = run()
    monkeypatch.setattr(aco_mod, "path_kernels", lambda: None)
    ref = run()
    assert np.array_equal(fast.x, ref.x) and fast.cost == ref.cost
    np.testing.assert_array_equal(fast.history, ref.history)


def _costs(rng: np.random.Generator, m: int) -> np.ndarray:
    f = np.round(rng.random(m) * 8.0)  # many ties
    f[rng.random(m) < 0.2] = np.inf
    return f


@pytest.mark.parametrize(("k_old", "n_new", "k"), [(50, 50, 50), (10, 30, 25), (30, 5, 30), (1, 1, 1), (20, 7, 40)])
def test_merge_equals_the_stable_argsort(k_old: int, n_new: int, k: int) -> None:
    rng = np.random.default_rng(k_old + n_new)
    dim = 6
    for trial in range(20):
        archive = np.round(rng.random((k_old, dim)), 1)  # ties within columns
        fitness = np.sort(_costs(rng, k_old))
        if trial == 0:
            fitness[-1] = np.nan  # a caller's initial population may hold NaN costs: sorted last
        new, f_new = np.round(rng.random((n_new, dim)), 1), _costs(rng, n_new)
        order = np.argsort(archive.T, axis=1)
        x, f, keep, new_order = merge_archive(archive, fitness, new, f_new, k, order)
        rx, rf, rkeep = merge_archive_numpy(archive, fitness, new, f_new, k)
        np.testing.assert_array_equal(keep, rkeep)
        np.testing.assert_array_equal(x, rx)
        np.testing.assert_array_equal(f, rf)
        assert new_order is not None
        for d in range(dim):  # a permutation, ascending by value
            assert sorted(new_order[d].tolist()) == list(range(x.shape[0]))
            assert np.all(np.diff(x[new_order[d], d]) >= 0)


def test_kept_orders_give_the_reference_deviations_over_many_merges() -> None:
    rng = np.random.default_rng(3)
    k, dim = 40, 9
    archive = np.round(rng.random((k, dim)), 1)
    archive[:, 0] = 0.0  # a whole column tied
    archive[:5, 1] = -0.0  # signed zeros tie with +0.0
    archive[5:10, 1] = 0.0
    fitness = np.sort(rng.random(k))
    order = np.argsort(archive.T, axis=1)
    for _ in range(30):
        np.testing.assert_array_equal(archive_deviations(archive, order), archive_deviations_numpy(archive))
        new = np.round(rng.random((k, dim)), 1)
        new[:, 0] = 0.0
        new[: k // 2, 1] = rng.choice([0.0, -0.0], k // 2)
        archive, fitness, _, order = merge_archive(archive, fitness, new, rng.random(k) * 1.2, k, order)


def test_entrant_nan_goes_last_in_the_column_order() -> None:
    archive = np.array([[0.1], [0.5], [0.9]])
    new = np.array([[np.nan], [0.3]])
    fitness, f_new = np.array([1.0, 2.0, 3.0]), np.array([0.5, 1.5])
    x, _, _, order = merge_archive(archive, fitness, new, f_new, 4, np.array([[0, 1, 2]]))
    assert order is not None
    assert x[order[0], 0][:3].tolist() == [0.1, 0.3, 0.5] and np.isnan(x[order[0][3], 0])


class _OwnClip(FunctionProblem):
    """A problem with its own clip (a coarser box): sampling must use it, not the box kernel."""

    def clip(self, population: np.ndarray) -> np.ndarray:
        return np.clip(population, 0.5 * self.lower, 0.5 * self.upper)


@pytest.mark.parametrize("own_clip", [False, True])
@pytest.mark.parametrize("one_guide_per_ant", [False, True])
def test_sampling_kernel_equals_numpy(own_clip: bool, one_guide_per_ant: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(0)
    k, dim, m = 30, 12, 50
    base = sphere(dim)
    prob = (_OwnClip if own_clip else FunctionProblem)(base.func, base.lower, base.upper, "s")
    archive = rng.uniform(prob.lower, prob.upper, (k, dim))
    archive[:4] = prob.upper  # on the bound: exact clip ties
    archive[4, 0] = -0.0
    dev = archive_deviations(archive)
    guides = rng.integers(0, k, (m, dim))
    if one_guide_per_ant:  # the kernel's contiguous rows; one ant with two guides takes the general loop
        guides = np.repeat(guides[:, :1], dim, axis=1)
        guides[7, -1] = (guides[7, 0] + 1) % k
    steps = rng.standard_normal((m, dim)) * 3.0
    steps[0, :3] = [np.inf, -np.inf, np.nan]
    steps[1, :2] = [0.0, -0.0]
    fast = sample_ants(prob, archive, dev, 0.6, guides, steps)
    monkeypatch.setattr(aco_mod, "path_kernels", lambda: None)
    ref = sample_ants(prob, archive, dev, 0.6, guides, steps)
    np.testing.assert_array_equal(fast, ref)
    assert np.array_equal(np.signbit(fast), np.signbit(ref))


def test_levy_code_in_place_gives_the_plain_expression() -> None:
    got = levy_steps_code(300, 30, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    beta = rng.uniform(0.1, 2.0, size=(300, 1))
    u = rng.normal(0.0, 1.0, (300, 30)) * mantegna_sigma(beta) ** 2
    v = rng.normal(0.0, 1.0, (300, 30))
    np.testing.assert_array_equal(got, u / np.abs(v) ** (1.0 / beta))


@pytest.mark.parametrize("size", [1, 2, 3, 9, 24, 150, 1000])
def test_tie_run_sort_equals_numpy_sort(size: int) -> None:
    """The hand-written sort of archive_deviations' tie runs (by index) is np.sort on any slice."""
    from uavplan import _path_numba

    rng = np.random.default_rng(size)
    for _ in range(10):
        a = rng.permutation(3 * size)[:size].astype(np.intp)
        start = int(rng.integers(0, size))
        stop = int(rng.integers(start, size + 1))
        got, want = a.copy(), a.copy()
        want[start:stop] = np.sort(a[start:stop])
        _path_numba._sort_ints(got, start, stop)
        assert np.array_equal(got, want)


@pytest.mark.parametrize(("n_ants", "dim", "n_blocks"), [(500, 90, 3), (40, 7, 1), (3, 9, 3), (1, 3, 3)])
def test_rank_code_steps_kernels_equal_numpy(
    n_ants: int, dim: int, n_blocks: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The rank rule's Gaussian/Lévy steps by _random_numba: numpy's bits, and the stream left where numpy leaves it."""
    rng = np.random.default_rng(dim)
    guides = np.repeat(np.minimum(rng.geometric(0.01, (n_ants, 1)) - 1, 499), dim, axis=1).astype(np.intp)
    guides[0] = 0
    opt = make_optimiser("acor-r")
    fast_rng, ref_rng = np.random.default_rng(3), np.random.default_rng(3)
    fast = opt._steps(guides, n_blocks, fast_rng)
    monkeypatch.setattr(aco_mod, "path_kernels", lambda: None)
    ref = opt._steps(guides, n_blocks, ref_rng)
    assert fast.tobytes() == ref.tobytes()
    if fast.size > 100:  # both kinds of step occur
        assert 0 < np.count_nonzero(fast == standard_normal(np.random.default_rng(3), guides.shape)) < fast.size
    assert fast_rng.integers(1 << 62) == ref_rng.integers(1 << 62)
