"""CMA-ES with IPOP restarts (Hansen & Ostermeier 2001; Auger & Hansen 2005) through the ``cma`` package.

The search runs in the box scaled to [0, 1]^D (x = lb + u ⊙ (ub - lb)) with cma's own bound handling.
The first run starts from the best member of the initial population; whenever cma's termination
criteria fire, it restarts with twice the population size while budget remains. Each generation
is evaluated through the budget-keeping run; a last generation larger than what is left is
evaluated partially (cma cannot be told a partial generation) and the search stops there.

Infinite costs: cma ranks solutions, so +inf values are told as finite penalties that rank after
every finite cost of the generation, ordered by distance (in the scaled box) to the best point
found so far; a generation is therefore never flat and the distribution is pulled back towards
the feasible region.

Speed: cma eigen-decomposes the D × D covariance almost every generation. A multi-threaded
OpenBLAS on a busy machine can make that 100 times slower than one thread (34 ms against 0.3 ms
for D = 30 measured here), so the search limits BLAS to one thread when ``threadpoolctl`` is
installed (or set OPENBLAS_NUM_THREADS=1). ``cma`` itself is imported on first use: it pulls in
scipy.stats, which takes seconds to load.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..errors import ParameterError
from ..problem import Problem
from .base import InitialPopulation, Optimiser, PopSize, Positive, Run, register

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CmaesParams:
    """Parameters of IPOP-CMA-ES (the cma package's defaults unless stated)."""

    pop_size: PopSize = 500  # size of the shared initial population (the first start point is its best)
    cma_popsize: Annotated[int, Field(ge=2)] | None = None  # λ of the first run; None: cma's default 4 + ⌊3 ln D⌋
    sigma0: Positive = 0.25  # initial step size in the [0, 1]-scaled box
    ipop_factor: Annotated[float, Field(ge=1)] = 2.0  # λ multiplier at each restart
    restart_x0: Literal["uniform", "best"] = "uniform"  # restart mean: uniform in the box (IPOP) or best-so-far

    def __post_init__(self) -> None:
        if not self.sigma0 > 0.0:
            raise ParameterError(f"sigma0 must be positive, got {self.sigma0}")
        if self.cma_popsize is not None and self.cma_popsize < 2:
            raise ParameterError(f"cma_popsize must be at least 2, got {self.cma_popsize}")
        if self.ipop_factor < 1.0:
            raise ParameterError(f"ipop_factor must be at least 1, got {self.ipop_factor}")
        if self.restart_x0 not in ("uniform", "best"):
            raise ParameterError(f"restart_x0 must be 'uniform' or 'best', got {self.restart_x0!r}")


def penalised(f: FloatArray, u: FloatArray, u_best: FloatArray) -> FloatArray:
    """Finite values for cma's ranking: +inf becomes (worst finite of the batch) + 1 + distance to ``u_best``."""
    bad = ~np.isfinite(f)
    if not bad.any():
        return f
    finite = f[~bad]
    base = float(finite.max()) if finite.size else 0.0
    dist = np.sqrt(np.sum((u - u_best) ** 2, axis=1))
    return np.where(bad, base + 1.0 + abs(base) * 1e-9 + dist, f)


def _single_thread_blas() -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS/LAPACK to one thread while cma runs, if threadpoolctl is available."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


class Cmaes(Optimiser):
    """IPOP-CMA-ES on the common protocol."""

    name = "cmaes"
    Params = CmaesParams
    params: CmaesParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        with _single_thread_blas():
            self._ipop(problem, run, rng, initial)

    def _ipop(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        lb, ub = problem.lower, problem.upper
        width = ub - lb
        span = np.where(width > 0.0, width, 1.0)
        dim = problem.dim

        def to_unit(x: FloatArray) -> FloatArray:
            return np.asarray(np.clip((x - lb) / span, 0.0, 1.0))

        best_i = int(np.argmin(initial.f))
        u_best = to_unit(initial.x[best_i])
        f_best = float(initial.f[best_i])
        x0 = u_best.copy()
        popsize = p.cma_popsize if p.cma_popsize is not None else 4 + int(3 * math.log(dim))
        while not run.exhausted:
            es = self._strategy(x0, popsize, rng)
            generations = 0
            while not run.exhausted and (generations == 0 or not es.stop()):
                generations += 1
                u = np.asarray(es.ask(), dtype=np.float64)
                x = lb + np.clip(u, 0.0, 1.0) * width
                if x.shape[0] > run.remaining:  # last, partial generation: evaluate what is left and stop
                    run.evaluate(run.take(x))
                    run.end_iteration()
                    return
                f = run.evaluate(x)
                i = int(np.argmin(f))
                if f[i] < f_best:
                    f_best, u_best = float(f[i]), np.clip(u[i], 0.0, 1.0)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    es.tell(list(u), list(penalised(f, u, u_best)))
                run.end_iteration()
            popsize = max(popsize + 1, round(popsize * p.ipop_factor))
            x0 = rng.random(dim) if p.restart_x0 == "uniform" else u_best.copy()

    def _strategy(self, x0: FloatArray, popsize: int, rng: np.random.Generator) -> Any:
        """A silent cma.CMAEvolutionStrategy on [0, 1]^D, seeded from ``rng`` through a private generator."""
        import cma

        gen = np.random.default_rng(int(rng.integers(2**31 - 1)))

        def randn(*shape: int) -> FloatArray:
            return gen.standard_normal(shape)

        opts = {
            "bounds": [0.0, 1.0],
            "popsize": popsize,
            "seed": math.nan,  # do not touch numpy's global state: cma draws through ``randn``
            "randn": randn,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_filenameprefix": "",
        }
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cma.CMAEvolutionStrategy(list(x0), self.params.sigma0, opts)


register(
    "cmaes",
    summary="IPOP-CMA-ES (cma package) in the [0, 1]-scaled box, restarts with doubling population",
    reference=(
        "Hansen & Ostermeier (2001), Evol. Comput. 9:159-195; Auger & Hansen (2005), A restart CMA evolution "
        "strategy with increasing population size, IEEE CEC; implementation: the cma package (Hansen et al.)"
    ),
)(Cmaes)
