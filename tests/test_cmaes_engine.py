"""The batched CMA-ES engine: cma's bound transformation, its defaults, and agreement with the pycma engine."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from conftest import record_batch_sizes

from uavplan._optional import numba_module
from uavplan.optimisers import make_optimiser
from uavplan.optimisers.cmaes import (
    _BatchCma,
    _PycmaEngine,
    converged,
    linquad_unit,
    linquad_unit_numpy,
    strategy_params,
)
from uavplan.problem import FunctionProblem


def _box_samples() -> np.ndarray:
    y = np.random.default_rng(0).normal(0.5, 2.0, 20_000)
    y[:16] = [0.0, 1.0, 0.05, 0.95, -0.05, 1.05, -0.6, 1.6, 2.2, -2.2, 1e6, -1e6, -0.55, 1.55, -1.2, 2.2 + 1e-12]
    return y


@pytest.mark.parametrize("impl", [linquad_unit, linquad_unit_numpy])
def test_linquad_unit_is_cmas_transformation(impl: Callable[..., np.ndarray]) -> None:
    from cma.transformations import BoxConstraintsLinQuadTransformation

    y = _box_samples()
    expected = BoxConstraintsLinQuadTransformation([[0.0, 1.0]])(y.copy())
    np.testing.assert_array_equal(impl(y.reshape(100, 200)).ravel(), expected)
    assert np.all((impl(y) >= 0.0) & (impl(y) <= 1.0))


def test_linquad_kernel_agrees_with_the_numpy_reference_bit_for_bit() -> None:
    kernels = numba_module("_cmaes_numba")
    if kernels is None:
        pytest.skip("numba is not available")
    y = np.concatenate([_box_samples(), np.random.default_rng(1).uniform(-50.0, 50.0, 20_000)]).reshape(200, 200)
    got = kernels.linquad_unit(y, 0.05, np.empty_like(y))
    assert np.array_equal(got, linquad_unit_numpy(y))
    assert np.array_equal(kernels.linquad_unit(y, 0.2, np.empty_like(y)), linquad_unit_numpy(y, 0.2))


def test_strategy_parameters_are_cmas_and_cached() -> None:
    import cma

    es = cma.CMAEvolutionStrategy([0.1] * 12, 0.7, {"popsize": 30, "verbose": -9, "seed": 3})
    es.sp.weights.finalize_negative_weights(12, es.sp.c1, es.sp.cmu, pos_def=True)
    sp = strategy_params(12, 30)
    assert strategy_params(12, 30) is sp  # built once per (dimension, λ)
    np.testing.assert_array_equal(sp.weights, np.asarray(es.sp.weights))
    assert (sp.mu, sp.mueff, sp.c1, sp.cmu, sp.cc) == (
        es.sp.weights.mu,
        es.sp.weights.mueff,
        es.sp.c1,
        es.sp.cmu,
        es.sp.cc,
    )
    assert (sp.cs, sp.ds) == (es.adapt_sigma.cs, es.adapt_sigma.damps)
    assert not sp.weights.flags.writeable


def test_first_generation_matches_pycma() -> None:
    """Same private generator, same first λ samples (cma perturbs its initial C by about 1e-5)."""
    x0 = np.full(8, 0.4)
    a = _BatchCma(x0, 0.25, 40, np.random.default_rng(5)).ask()
    b = _PycmaEngine(x0, 0.25, 40, np.random.default_rng(5)).ask()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-4)  # a different stream would differ by ~σ = 0.25


def test_ipop_first_population_is_the_population_size() -> None:
    problem = FunctionProblem(lambda x: np.sum(x**2, axis=1), np.full(5, -3.0), np.full(5, 3.0), "sphere")
    sizes = record_batch_sizes(problem)
    res = make_optimiser("cmaes", pop_size=40, restarts="ipop").run(problem, 4000, np.random.default_rng(1))
    assert sizes[0] == 40 and sizes[1] == 40  # initial population, then λ = pop_size
    assert res.cost < 1e-8


@pytest.mark.parametrize("engine", ["batch", "pycma"])
def test_engines_solve_an_ill_conditioned_ellipsoid(engine: str) -> None:
    scale = 10.0 ** np.linspace(0, 3, 10)
    problem = FunctionProblem(
        lambda x: np.sum((scale * (x - 0.5)) ** 2, axis=1), np.full(10, -5.0), np.full(10, 5.0), "ellipsoid"
    )
    res = make_optimiser("cmaes", pop_size=20, engine=engine).run(problem, 20_000, np.random.default_rng(2))
    assert res.cost < 1e-6


@pytest.mark.parametrize(("dim", "lam", "every"), [(30, 14, 1), (90, 17, 2), (90, 500, 1)])
def test_eigendecomposition_follows_cmas_lazy_update_gap(dim: int, lam: int, every: int) -> None:
    """B and D are refreshed once 1 / (c1 + cμ) / D / 10 generations have passed (cma's rule): every
    generation below a gap of 1, every second one for small λ at D = 90."""
    sp = strategy_params(dim, lam)
    assert (sp.eigen_gap < 1.0) == (every == 1)
    es = _BatchCma(np.full(dim, 0.5), 0.25, lam, np.random.default_rng(3))
    changed = []
    for _ in range(8):
        b_before = es.B.copy()
        y = es.ask()
        es.tell(np.sum((y - 0.3) ** 2, axis=1) + np.arange(lam) * 1e-9)
        changed.append(not np.array_equal(b_before, es.B))
    expected = [(g + 1) % every == 0 for g in range(8)]
    assert changed == expected


def test_tolfun_rel_stops_a_run_whose_costs_agree_to_four_digits() -> None:
    """tolfun_rel: stop once a feasible generation's costs span less than tolfun_rel × |median|."""

    def shifted_sphere(x: np.ndarray) -> np.ndarray:
        return np.asarray(5000.0 + 1000.0 * np.sum((x - 0.3) ** 2, axis=1))

    def run(tolfun_rel: float, feasible: bool = True) -> _BatchCma:
        """The driver's loop: cma's criteria or ``converged`` on the raw costs (one infinite when not feasible)."""
        es, done = _BatchCma(np.full(6, 0.9), 0.25, 10, np.random.default_rng(4)), False
        while (es.countiter == 0 or not (done or es.stop())) and es.countiter < 5000:
            f = shifted_sphere(es.ask())
            raw = f if feasible else np.append(f[:-1], np.inf)
            es.tell(f)
            done = converged(raw, tolfun_rel)
        return es

    es = run(1e-4)
    assert es.frange < 1e-4 * es.histmedian[0] <= es.frange * 10  # it stopped at this test, not much later
    assert es.best_f - 5000.0 < 1.0  # converged, not stuck
    assert run(0.0).countiter > 2 * es.countiter  # off: only cma's absolute tolerances end the run
    assert run(1e-4, feasible=False).countiter > 2 * es.countiter  # never on generations with penalties
