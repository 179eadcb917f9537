"""BIPOP restarts of CMA-ES: exact budget, both regimes in Hansen's ranges, reproducibility, parameter checks."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from conftest import record_batch_sizes

from uavplan.errors import ParameterError
from uavplan.optimisers import make_optimiser
from uavplan.optimisers.cmaes import default_popsize
from uavplan.testfunctions import shifted_rastrigin

DIM, POP = 5, 20


def _bipop(budget: int, seed: int, **params: Any) -> tuple[Any, list[int]]:
    """A BIPOP run on the 5-D shifted Rastrigin, and the size of every batch it evaluated (a spy)."""
    problem = shifted_rastrigin(DIM)
    sizes = record_batch_sizes(problem)
    opt = make_optimiser("cmaes", pop_size=POP, restarts="bipop", **params)
    return opt.run(problem, budget, np.random.default_rng(seed)), sizes


@pytest.mark.parametrize("budget", [1, 25, 3001, 9_999])
def test_bipop_spends_exactly_the_budget(budget: int) -> None:
    res, sizes = _bipop(budget, 3)
    assert res.evaluations == budget == sum(sizes)
    assert sum(r["evaluations"] for r in res.info.get("cma_runs", [])) == budget - min(budget, POP)


def test_bipop_runs_both_regimes_in_hansens_ranges() -> None:
    sigma0 = 0.25
    res, _ = _bipop(12_000, 1, sigma0=sigma0)
    runs = res.info["cma_runs"]
    lam_def = default_popsize(DIM)
    # the first run: cma's default λ and σ₀, accounted as small (cma's fmin)
    assert runs[0]["regime"] == "small" and runs[0]["popsize"] == lam_def and runs[0]["sigma0"] == sigma0
    large = [r for r in runs if r["regime"] == "large"]
    small = [r for r in runs[1:] if r["regime"] == "small"]
    assert large and small, [(r["regime"], r["popsize"]) for r in runs]
    # large regime: from the population size, × ipop_factor = 2 per large run
    assert [r["popsize"] for r in large] == [POP * 2**k for k in range(len(large))]
    spent_large = 0
    last_large = lam_def
    for r in runs[1:-1]:  # the last run may be cut by the budget
        if r["regime"] == "large":
            spent_large += r["evaluations"]
            last_large = r["popsize"]
        else:  # λ_def ≤ λ ≤ latest large λ, σ₀/100 ≤ σ ≤ σ₀, at most half the large-regime evaluations (+1 generation)
            assert lam_def <= r["popsize"] <= last_large
            assert sigma0 / 100 <= r["sigma0"] <= sigma0
            assert r["evaluations"] <= 0.5 * spent_large + r["popsize"]
    # the regimes alternate by spent budget: the small one never runs far ahead of the large one
    assert (
        sum(r["evaluations"] for r in small)
        <= sum(r["evaluations"] for r in large) + max(r["popsize"] for r in runs) + runs[0]["evaluations"]
    )


def test_bipop_is_reproducible() -> None:
    a, _ = _bipop(4_000, 7)
    b, _ = _bipop(4_000, 7)
    c, _ = _bipop(4_000, 8)
    assert a.cost == b.cost and np.array_equal(a.x, b.x) and a.info["cma_runs"] == b.info["cma_runs"]
    assert not np.array_equal(a.x, c.x)


def test_bipop_first_share_caps_the_first_run() -> None:
    res, _ = _bipop(10_020, 2, bipop_first_share=0.2, tolfun_rel=0.0)
    first = res.info["cma_runs"][0]
    lam = default_popsize(DIM)
    assert first["evaluations"] <= 0.2 * 10_000 + lam


def test_default_is_uncapped_bipop_whose_first_run_ends_by_tolfun_rel() -> None:
    """The default: cma's BIPOP (first run at cma's λ, uncapped) with tolfun_rel = 1e-4, which ends the
    converged first run earlier than cma's absolute tolerances would and hands the budget to the large regime."""
    problem = shifted_rastrigin(DIM)
    res = make_optimiser("cmaes", pop_size=POP).run(problem, 12_020, np.random.default_rng(4))
    off = make_optimiser("cmaes", pop_size=POP, tolfun_rel=0.0).run(problem, 12_020, np.random.default_rng(4))
    first, first_off = res.info["cma_runs"][0], off.info["cma_runs"][0]
    assert (first["regime"], first["popsize"]) == ("small", default_popsize(DIM))
    assert first["evaluations"] < 0.75 * first_off["evaluations"]
    assert (res.info["cma_runs"][1]["regime"], res.info["cma_runs"][1]["popsize"]) == ("large", POP)


def test_bipop_uncapped_first_run_follows_cma() -> None:
    """bipop_first_share = 1 and tolfun_rel off: the first run stops only by cma's criteria (it converges early)."""
    res, _ = _bipop(12_000, 1, bipop_first_share=1.0, tolfun_rel=0.0)
    runs = res.info["cma_runs"]
    assert runs[0]["popsize"] == default_popsize(DIM) and len(runs) > 2
    assert {r["regime"] for r in runs} == {"small", "large"}


def test_ipop_is_still_available() -> None:
    problem = shifted_rastrigin(DIM)
    res = make_optimiser("cmaes", pop_size=POP, restarts="ipop").run(problem, 6_000, np.random.default_rng(1))
    runs = res.info["cma_runs"]
    assert {r["regime"] for r in runs} == {"large"} and runs[0]["popsize"] == POP
    assert [r["popsize"] for r in runs] == sorted(r["popsize"] for r in runs)


@pytest.mark.parametrize(
    "params",
    [
        {"restarts": "xpop"},
        {"restarts": 1},
        {"bipop_large0": 1},
        {"bipop_large0": 20.0},
        {"bipop_first_share": 0.0},
        {"bipop_first_share": 1.5},
        {"bipop_first_share": "half"},
        {"tolfun_rel": -1e-4},
        {"tolfun_rel": "1e-4x"},
    ],
)
def test_bipop_parameters_are_checked(params: dict[str, Any]) -> None:
    with pytest.raises(ParameterError):
        make_optimiser("cmaes", **params)
