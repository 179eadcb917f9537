"""The batched CMA-ES engine: cma's bound transformation, its defaults, and agreement with the pycma engine."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import record_batch_sizes

from uavplan.optimisers import make_optimiser
from uavplan.optimisers.cmaes import _BatchCma, _PycmaEngine, linquad_unit
from uavplan.problem import FunctionProblem


def test_linquad_unit_is_cmas_transformation() -> None:
    from cma.transformations import BoxConstraintsLinQuadTransformation

    y = np.random.default_rng(0).normal(0.5, 2.0, 20_000)
    y[:12] = [0.0, 1.0, 0.05, 0.95, -0.05, 1.05, -0.6, 1.6, 2.2, -2.2, 1e6, -1e6]
    expected = BoxConstraintsLinQuadTransformation([[0.0, 1.0]])(y.copy())
    np.testing.assert_array_equal(linquad_unit(y.reshape(100, 200)).ravel(), expected)
    assert np.all((linquad_unit(y) >= 0.0) & (linquad_unit(y) <= 1.0))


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
