"""CMA-ES with IPOP or BIPOP restarts (Hansen & Ostermeier 2001; Auger & Hansen 2005; Hansen 2009), batched.

The search runs in the box scaled to [0, 1]^D (x = lb + u ⊙ (ub - lb)). The first run starts from
the best member of the initial population.

- ``restarts = "ipop"``: the first run uses λ = ``cma_popsize`` (default: the population size, 500
  at the paper budget, the same number of samples per generation as every other algorithm);
  whenever the termination criteria fire, it restarts with ``ipop_factor`` times the population
  size while budget remains.
- ``restarts = "bipop"`` (Hansen 2009; the regime logic of cma's ``fmin(bipop=True)``): the first
  run uses cma's default λ = 4 + ⌊3 ln D⌋ and is accounted as "small"; afterwards the restarts
  alternate between a large regime (λ from ``bipop_large0``, default the population size, times
  ``ipop_factor`` per large run) and a small regime (random λ and σ₀, at most half the large
  regime's evaluations per run), whichever has spent less.

A run ends when cma's termination criteria fire, or when the costs of a generation of feasible
solutions agree to about four significant digits (``tolfun_rel``: range < 1e-4 × |median|). cma's
tolerances are absolute (tolfun = 1e-11) and never fire on path costs of about 5,000 within the
paper budget; with the relative one, a small run that has converged hands the rest of the budget to
a large one, as BIPOP intends. ``bipop_first_share`` can cap the first run instead (the default
before, 1/4, with ``tolfun_rel = 0``).

Each generation is evaluated through the budget-keeping run; a last generation larger than what
is left is evaluated partially and the search stops there. Every CMA-ES run (regime, λ, σ₀,
evaluations) is listed in the result's ``info["cma_runs"]``.

Two engines:

- ``batch`` (default): the (μ/μ_w, λ)-CMA-ES of Hansen's tutorial (arXiv:1604.00772, Table 1 and
  its default parameters; rank-one and rank-μ updates, cumulative step-size adaptation, an
  eigendecomposition whenever cma's lazy-update gap has passed) written with whole-population
  numpy operations, with cma's termination criteria (tolx, tolfun, tolfunhist, tolstagnation,
  noeffectaxis, noeffectcoord, tolconditioncov, tolflatfitness, maxiter) and ``tolfun_rel``.
  pycma spends about 40 µs of Python per solution in ask/tell, i.e. 8 ms per generation of 500
  even with its archive and boundary repair off, which alone is 1.6 s per paper-budget run; this
  engine needs well under 1 ms per generation.
- ``pycma``: the ``cma`` package's ask/tell (its default active CMA), for cross-checking.

Both sample unbounded genotypes and map them into [0, 1] with cma's own periodic lin-quad
transformation (``BoxConstraintsLinQuadTransformation``, what ``bounds=[0, 1]`` does inside cma),
applied to the whole generation at once.

Infinite costs: CMA-ES ranks solutions, so +inf values are ranked as finite penalties after
every finite cost of the generation, ordered by distance (in the scaled box) to the best point
found so far; a generation is therefore never flat and the distribution is pulled back towards
the feasible region.

BLAS is limited to one thread while the search runs (``threadpoolctl``): on a busy machine a
multi-threaded OpenBLAS made each small eigendecomposition about 100 times slower. ``cma`` is
imported on first use: it pulls in scipy.stats, which takes seconds to load.
"""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from .._optional import numba_module
from ..errors import ParameterError
from ..problem import Problem
from ._stochastic import standard_normal
from .base import InitialPopulation, Optimiser, OptimiseResult, PopSize, Positive, Run, register

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CmaesParams:
    """Parameters of IPOP-/BIPOP-CMA-ES (the cma package's defaults unless stated)."""

    pop_size: PopSize = 500  # size of the shared initial population (the first start point is its best)
    # λ of the first run; None: pop_size under IPOP, cma's default 4 + ⌊3 ln D⌋ under BIPOP
    cma_popsize: Annotated[int, Field(ge=2)] | None = None
    sigma0: Positive = 0.25  # initial step size in the [0, 1]-scaled box
    ipop_factor: Annotated[float, Field(ge=1)] = 2.0  # λ multiplier at each (large-regime) restart
    restart_x0: Literal["uniform", "best"] = "uniform"  # restart mean: uniform in the box (IPOP) or best-so-far
    engine: Literal["batch", "pycma"] = "batch"  # whole-population numpy CMA-ES, or the cma package (slower)
    # restart regime: alternating large/small λ (default: the fairest across n = 10-30, docs/algorithms.md) or IPOP
    restarts: Literal["ipop", "bipop"] = "bipop"
    # BIPOP: λ of the first large-regime run (then × ipop_factor each); None: pop_size
    bipop_large0: Annotated[int, Field(ge=2)] | None = None
    # BIPOP: share of the remaining budget the first (small-λ) run may spend before the regimes alternate
    # (1: uncapped, as in cma; 0.25 was the default before tolfun_rel)
    bipop_first_share: Annotated[float, Field(gt=0, le=1)] = 1.0
    # a run also stops when the costs of a generation of feasible solutions span less than this share
    # of their median's magnitude (0: cma's absolute tolerances only); docs/algorithms.md for the choice
    tolfun_rel: Annotated[float, Field(ge=0)] = 1e-4

    def __post_init__(self) -> None:
        if not self.sigma0 > 0.0:
            raise ParameterError(f"sigma0 must be positive, got {self.sigma0}")
        if self.cma_popsize is not None and self.cma_popsize < 2:
            raise ParameterError(f"cma_popsize must be at least 2, got {self.cma_popsize}")
        if self.bipop_large0 is not None and self.bipop_large0 < 2:
            raise ParameterError(f"bipop_large0 must be at least 2, got {self.bipop_large0}")
        if not self.tolfun_rel >= 0.0:
            raise ParameterError(f"tolfun_rel must be non-negative, got {self.tolfun_rel}")
        if self.ipop_factor < 1.0:
            raise ParameterError(f"ipop_factor must be at least 1, got {self.ipop_factor}")
        if self.restart_x0 not in ("uniform", "best"):
            raise ParameterError(f"restart_x0 must be 'uniform' or 'best', got {self.restart_x0!r}")
        if self.engine not in ("batch", "pycma"):
            raise ParameterError(f"engine must be 'batch' or 'pycma', got {self.engine!r}")
        if self.restarts not in ("ipop", "bipop"):
            raise ParameterError(f"restarts must be 'ipop' or 'bipop', got {self.restarts!r}")


def default_popsize(dim: int) -> int:
    """cma's default λ, 4 + ⌊3 ln D⌋ (14 at D = 30, 16 at D = 60, 17 at D = 90)."""
    return 4 + int(3.0 * math.log(dim))


def penalised(f: FloatArray, u: FloatArray, u_best: FloatArray, floor: float = 0.0) -> FloatArray:
    """Finite values for cma's ranking: +inf becomes (worst finite of the batch) + 1 + distance to ``u_best``.

    A batch without any finite cost uses ``floor`` (the best cost found so far, when finite) as its
    worst finite cost, so that its values stay above every good value in the run's histories.
    """
    bad = ~np.isfinite(f)
    if not bad.any():
        return f
    finite = f[~bad]
    base = float(finite.max()) if finite.size else (floor if math.isfinite(floor) else 0.0)
    dist = np.sqrt(np.sum((u - u_best) ** 2, axis=1))
    return np.where(bad, base + 1.0 + abs(base) * 1e-9 + dist, f)


def linquad_unit_numpy(y: FloatArray, margin: float = 0.05) -> FloatArray:
    """cma's ``BoxConstraintsLinQuadTransformation`` for the bounds [0, 1], elementwise on any array.

    The identity on [m, 1 - m], quadratic towards the bounds and periodic beyond (m = 0.05, cma's
    margin for these bounds); cma's own implementation works on one vector at a time. The numpy
    reference of the numba kernel ``_cmaes_numba.linquad_unit``.
    """
    lb, ub, al, au = 0.0, 1.0, margin, margin
    y = np.array(y, dtype=np.float64, copy=True)
    period = 2.0 * (ub - lb + al + au)
    start = lb - 2.0 * al - (ub - lb) / 2.0
    far = (y < start) | (y > ub + 2.0 * au + (ub - lb) / 2.0)
    y = np.where(far, y - period * ((y - start) // period), y)
    y = np.where(y > ub + au, y - 2.0 * (y - ub - au), y)
    y = np.where(y < lb - al, y + 2.0 * (lb - al - y), y)
    y = np.where(y < lb + al, lb + (y - (lb - al)) ** 2 / 4.0 / al, y)
    return np.asarray(np.where(y > ub - au, ub - (y - (ub + au)) ** 2 / 4.0 / au, y))


def linquad_unit(y: FloatArray, margin: float = 0.05) -> FloatArray:
    """:func:`linquad_unit_numpy` through the numba kernel when numba is available (the same numbers)."""
    kernels = numba_module("_cmaes_numba")
    y = np.asarray(y, dtype=np.float64)
    if kernels is None or y.ndim != 2:
        return linquad_unit_numpy(y, margin)
    y = np.ascontiguousarray(y)
    out: FloatArray = kernels.linquad_unit(y, float(margin), np.empty_like(y))
    return out


@dataclass(frozen=True)
class _StrategyParams:
    """cma's default strategy parameters for one (dimension, λ)."""

    weights: FloatArray  # recombination weights, cma's negative weights included (read-only)
    mu: int
    mueff: float
    c1: float
    cmu: float
    cc: float
    cs: float
    ds: float
    eigen_gap: float  # cma's lazy_update_gap: generations between eigendecompositions, 1 / (c1 + cμ) / D / 10


@functools.lru_cache(maxsize=64)
def strategy_params(dim: int, popsize: int) -> _StrategyParams:
    """Read cma's strategy parameters from a ``cma.CMAEvolutionStrategy`` of this dimension and λ.

    Cached: building one takes milliseconds, and BIPOP's small regime restarts with the same λ
    many times. The values depend on the dimension and λ only, not on the start point or σ₀.
    """
    import cma

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = cma.CMAEvolutionStrategy([0.5] * dim, 0.25, {"popsize": popsize, "verbose": -9, "seed": math.nan})
    sp = ref.sp
    sp.weights.finalize_negative_weights(dim, sp.c1, sp.cmu, pos_def=True)
    ref.adapt_sigma.initialize(ref)
    weights = np.asarray(sp.weights, dtype=np.float64).copy()
    weights.flags.writeable = False
    return _StrategyParams(
        weights=weights,
        mu=int(sp.weights.mu),
        mueff=float(sp.weights.mueff),
        c1=float(sp.c1),
        cmu=float(sp.cmu),
        cc=float(sp.cc),
        cs=float(ref.adapt_sigma.cs),
        ds=float(ref.adapt_sigma.damps),
        eigen_gap=float(ref.sm.lazy_update_gap),
    )


def _single_thread_blas() -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS/LAPACK to one thread while cma runs, if threadpoolctl is available."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def converged(f: FloatArray, tolfun_rel: float) -> bool:
    """``tolfun_rel``'s stop (ours, not cma's): a generation without penalties whose costs span less than
    ``tolfun_rel`` × |their median|."""
    if tolfun_rel <= 0.0 or not np.isfinite(f).all():
        return False
    lo, hi = float(f.min()), float(f.max())
    # |median| <= max |f| (also as rounded): most generations fail this cheaper test, and np.median costs
    # more than the rest of a small-λ generation's bookkeeping
    if hi - lo >= tolfun_rel * max(abs(lo), abs(hi)):
        return False
    return hi - lo < tolfun_rel * abs(float(np.median(f)))


class _BatchCma:
    """Active (μ/μ_w, λ)-CMA-ES on unbounded genotypes, one generation at a time, vectorised over λ.

    The strategy parameters (recombination weights with cma's negative weights, c1, cμ, cc, cσ,
    dσ) are read from a ``cma.CMAEvolutionStrategy`` of the same dimension and λ, and the updates
    are cma's default ones (rank-one and active rank-μ covariance update, CSA, an
    eigendecomposition after cma's lazy-update gap), written for the whole population at once.
    """

    def __init__(
        self, x0: FloatArray, sigma0: float, popsize: int, gen: np.random.Generator, maxiter: float = math.inf
    ) -> None:
        n = x0.shape[0]
        sp = strategy_params(n, popsize)
        self.n, self.lam, self.gen = n, popsize, gen
        self.maxiter = min(maxiter, 100 + 150 * (n + 3) ** 2 / math.sqrt(popsize))  # cma's default, or BIPOP's cap
        self.weights = sp.weights
        self.mu, self.mueff = sp.mu, sp.mueff
        self.c1, self.cmu, self.cc = sp.c1, sp.cmu, sp.cc
        self.cs, self.ds = sp.cs, sp.ds
        self.eigen_gap = sp.eigen_gap
        self.eigen_iter = 0  # generation of the last eigendecomposition
        # constants of the update, computed once exactly as the update would compute them
        self.w_mu = self.weights[: sp.mu]
        self.cmu_w = self.cmu * self.weights
        self.neg = self.cmu_w < 0.0
        self.cmu_w_sum = float(np.sum(self.cmu_w))
        self.sqrt_mueff = math.sqrt(self.mueff)
        self.ps_norm = math.sqrt(self.cs * (2.0 - self.cs))
        self.pc_norm = math.sqrt(self.cc * (2.0 - self.cc) * self.mueff)
        self.chi_n = math.sqrt(n) * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n))
        self.mean = x0.astype(np.float64).copy()
        self.sigma0 = self.sigma = float(sigma0)
        self.C = np.eye(n)
        self.B = np.eye(n)
        self.D = np.ones(n)  # square roots of the eigenvalues of C
        self.ps = np.zeros(n)
        self.pc = np.zeros(n)
        self.countiter = 0
        self.hist: list[float] = []  # best value per generation, most recent first (cma's fit.hist)
        self.histbest: list[float] = []
        self.histmedian: list[float] = []
        self.best_f = math.inf
        self.best_iter = 0
        self.flat = 0
        self.frange = math.inf
        self.z = np.empty((0, n))

    def ask(self) -> FloatArray:
        """λ genotypes, m + σ B D z with z ~ N(0, I) from the private generator."""
        self.z = standard_normal(self.gen, (self.lam, self.n))
        return np.asarray(self.mean + self.sigma * (self.z * self.D) @ self.B.T)

    def tell(self, f: FloatArray) -> None:
        """Update from the (finite) values of the last :meth:`ask`."""
        n, mu = self.n, self.mu
        order = np.argsort(f, kind="stable")
        fs = f[order]
        z = self.z[order]  # standard normal coordinates, best first
        y = (z * self.D) @ self.B.T  # (x - m) / σ
        step = self.w_mu @ y[:mu]  # (m_new - m) / σ
        self.mean = self.mean + self.sigma * step
        self.countiter += 1
        # isotropic mean shift C^(-1/2) (m_new - m) / σ · sqrt(μ_eff)
        iso = self.B @ (self.w_mu @ z[:mu]) * self.sqrt_mueff
        self.ps = (1.0 - self.cs) * self.ps + self.ps_norm * iso
        sq = float(self.ps @ self.ps)
        hsig = sq / n / (1.0 - (1.0 - self.cs) ** (2 * self.countiter)) < 2.0 + 4.0 / (n + 1)
        self.pc = (1.0 - self.cc) * self.pc + (self.pc_norm * step if hsig else 0.0)
        c1a = self.c1 * (1.0 - (0.0 if hsig else 1.0) * self.cc * (2.0 - self.cc))
        w = self.cmu_w.copy()
        neg = self.neg
        # negative weights act on vectors rescaled to the length sqrt(n) in the metric of C (cma's rule)
        w[neg] *= n / (np.sqrt(np.sum(z[neg] ** 2, axis=1)) + 1e-9) ** 2
        self.C *= 1.0 - c1a - self.cmu_w_sum
        self.C += self.c1 * np.outer(self.pc, self.pc) + (y.T * w) @ y
        self.sigma *= math.exp(min(1.0, (self.cs / self.ds) * (math.sqrt(sq) / self.chi_n - 1.0)))
        self.C = (self.C + self.C.T) / 2.0
        # cma's lazy update: B and D are refreshed once gap generations have passed since the last
        # refresh (the gap is below 1, i.e. every generation, except for small λ at D ≳ 90)
        if self.countiter >= self.eigen_iter + self.eigen_gap:
            eig, self.B = np.linalg.eigh(self.C)
            self.D = np.sqrt(np.maximum(eig, 0.0))
            self.eigen_iter = self.countiter
        # histories for the stop tests
        self.hist.insert(0, float(fs[0]))
        del self.hist[10 + math.ceil(30.0 * n / self.lam) :]
        self.histbest.insert(0, float(fs[0]))
        half = fs.shape[0] // 2  # fs is sorted: its median without np.median's overhead (same value)
        self.histmedian.insert(0, float(fs[half] if fs.shape[0] % 2 else (fs[half - 1] + fs[half]) / 2.0))
        if fs[0] < self.best_f:
            self.best_f, self.best_iter = float(fs[0]), self.countiter
        self.flat = 0 if fs[0] < fs[int(0.75 * fs.shape[0])] else self.flat + 1
        self.frange = float(fs[-1] - fs[0])

    def stop(self) -> bool:
        """cma's termination criteria with its default tolerances."""
        n, lam, it = self.n, self.lam, self.countiter
        if it == 0:
            return False
        # cheapest tests first; the result is the same as testing all of them
        if it >= self.maxiter or self.flat > 1:  # maxiter, tolflatfitness
            return True
        hrange = max(self.hist) - min(self.hist)
        if (self.frange < 1e-11 and hrange < 1e-11) or (len(self.hist) > 9 and hrange < 1e-12):  # tolfun, tolfunhist
            return True
        # (array methods rather than np.all / np.any: the same booleans without their dispatch overhead)
        if float(self.D.max()) > 1e7 * max(float(self.D.min()), 1e-300):  # tolconditioncov 1e14
            return True
        sd = self.sigma * np.sqrt(np.diag(self.C))
        if (
            bool((sd < 1e-11).all() and (self.sigma * self.pc < 1e-11).all())  # tolx
            or bool((sd > self.sigma0 * 1e3).any())  # tolfacupx
            or bool((self.mean == self.mean + 0.2 * sd).any())  # noeffectcoord
        ):
            return True
        axis = it % n
        if bool((self.mean == self.mean + 0.1 * self.sigma * self.D[axis] * self.B[:, axis]).all()):  # noeffectaxis
            return True
        stagnation = int(100 + 100 * n**1.5 / lam)
        half = int(max(stagnation / 10.0, len(self.histbest) / 10.0))
        return bool(  # tolstagnation
            it > n * (5 + 100 / lam)
            and it - self.best_iter > stagnation / 2
            and len(self.histbest) > 100
            and 2 * half < len(self.histbest)
            and np.median(self.histmedian[:half]) >= np.median(self.histmedian[half : 2 * half])
            and np.median(self.histbest[:half]) >= np.median(self.histbest[half : 2 * half])
        )


class _PycmaEngine:
    """The cma package's CMAEvolutionStrategy behind the same ask/tell/stop interface."""

    def __init__(
        self, x0: FloatArray, sigma0: float, popsize: int, gen: np.random.Generator, maxiter: float = math.inf
    ) -> None:
        import cma
        from cma.evolution_strategy import get_CMASolutionDict

        def randn(*shape: int) -> FloatArray:
            return standard_normal(gen, shape)

        opts = {
            "popsize": popsize,
            "seed": math.nan,  # do not touch numpy's global state: cma draws through ``randn``
            "randn": randn,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_filenameprefix": "",
        }
        if math.isfinite(maxiter):
            opts["maxiter"] = maxiter
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es = cma.CMAEvolutionStrategy(list(x0), sigma0, opts)
        # Genotypes are told as they were asked (no bounds, no transformation): cma's per-solution
        # archive and repair would only cost time.
        self.es.sent_solutions = get_CMASolutionDict(False)()
        self.x = np.empty((0, x0.shape[0]))

    def ask(self) -> FloatArray:
        self.x = np.asarray(self.es.ask(), dtype=np.float64)
        return self.x

    def tell(self, f: FloatArray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es.tell(self.x, list(f), check_points=False)

    def stop(self) -> bool:
        return bool(self.es.stop())


class Cmaes(Optimiser):
    """IPOP- or BIPOP-CMA-ES on the common protocol."""

    name = "cmaes"
    Params = CmaesParams
    params: CmaesParams

    def __init__(self, params: Any | None = None, **overrides: Any) -> None:
        super().__init__(params, **overrides)
        # one entry per CMA-ES run of the last search: regime, λ, σ₀, evaluations spent (also in the result's info)
        self.runs_log: list[dict[str, Any]] = []

    def run(self, *args: Any, **kwargs: Any) -> OptimiseResult:
        """As :meth:`Optimiser.run`, with the list of CMA-ES runs in ``info["cma_runs"]``."""
        self.runs_log = []
        res = super().run(*args, **kwargs)
        res.info["cma_runs"] = [dict(r) for r in self.runs_log]
        return res

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        with _single_thread_blas():
            self._restarts(problem, run, rng, initial)

    def _restarts(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        """Run CMA-ES and restart it while budget remains, λ and σ₀ chosen by the IPOP or BIPOP regime.

        BIPOP (Hansen 2009, GECCO BBOB workshop; the regime logic of cma's ``fmin(bipop=True)``): the
        first run uses cma's default λ and is accounted as "small". Afterwards a restart is small
        while the evaluations spent in small runs are below those spent in large runs, else large.
        Large runs use λ_large = ``bipop_large0`` (default: pop_size) times ``ipop_factor`` per earlier
        large run; small runs draw λ = ⌊λ_def (λ_last_large / λ_def)^(U²)⌋, σ₀ · 10^(-2U) and may spend
        at most half the large-regime evaluations (cma's ``maxiter`` cap). The first run of each regime
        starts from the shared start point, later ones as ``restart_x0`` says.
        """
        from cma.transformations import BoxConstraintsLinQuadTransformation

        p = self.params
        lb, ub = problem.lower, problem.upper
        width = ub - lb
        span = np.where(width > 0.0, width, 1.0)
        dim = problem.dim
        unit = BoxConstraintsLinQuadTransformation([[0.0, 1.0]])
        u_best = np.asarray(np.clip((initial.x[int(np.argmin(initial.f))] - lb) / span, 0.0, 1.0))
        f_best = float(np.min(initial.f))
        engine = _BatchCma if p.engine == "batch" else _PycmaEngine

        def cma_run(x0: FloatArray, sigma0: float, popsize: int, maxiter: float, regime: str) -> bool:
            """One CMA-ES run from ``x0`` (in [0, 1]^D) until it stops; False when the budget ran out."""
            nonlocal u_best, f_best
            gen = np.random.default_rng(int(rng.integers(2**31 - 1)))
            es = engine(np.asarray(unit.inverse(x0), dtype=np.float64), sigma0, popsize, gen, maxiter)
            start = run.used
            log: dict[str, Any] = {"regime": regime, "popsize": popsize, "sigma0": sigma0, "evaluations": 0}
            run_best = math.inf
            self.runs_log.append(log)
            generations, done = 0, False
            try:
                while not run.exhausted and (generations == 0 or not (done or es.stop())):
                    generations += 1
                    u = linquad_unit(es.ask())
                    x = lb + u * width
                    if x.shape[0] > run.remaining:  # last, partial generation: evaluate what is left and stop
                        run_best = min(run_best, float(np.min(run.evaluate(run.take(x)))))
                        run.end_iteration()
                        return False
                    f = run.evaluate(x)
                    i = int(np.argmin(f))
                    run_best = min(run_best, float(f[i]))
                    if f[i] < f_best:
                        f_best, u_best = float(f[i]), u[i].copy()
                    es.tell(penalised(f, u, u_best, f_best))
                    done = converged(f, p.tolfun_rel)
                    run.end_iteration()
            finally:
                log["evaluations"] = run.used - start
                log["best"] = run_best
            return not run.exhausted

        def restart_x0() -> FloatArray:
            return rng.random(dim) if p.restart_x0 == "uniform" else u_best.copy()

        x_start = u_best.copy()  # the shared start point: the best member of the initial population
        x0 = x_start.copy()
        if p.restarts == "ipop":
            popsize = p.cma_popsize if p.cma_popsize is not None else p.pop_size
            while cma_run(x0, p.sigma0, popsize, math.inf, "large"):
                popsize = max(popsize + 1, round(popsize * p.ipop_factor))
                x0 = restart_x0()
            return

        lam_def = p.cma_popsize if p.cma_popsize is not None else default_popsize(dim)
        lam_large = p.bipop_large0 if p.bipop_large0 is not None else p.pop_size
        large_runs = 0
        lam_last_large = lam_large  # the range of the small regime's λ: [λ_def, the latest large λ]
        spent = {"small": 0, "large": 0}
        first_cap = math.inf if p.bipop_first_share >= 1.0 else p.bipop_first_share * run.remaining / lam_def
        regime, sigma0, popsize, maxiter = "small", p.sigma0, lam_def, first_cap
        while True:
            before = run.used
            going = cma_run(x0, sigma0, popsize, maxiter, regime)
            spent[regime] += run.used - before
            if not going:
                return
            x0 = restart_x0()
            if spent["small"] < max(1, spent["large"]):
                regime = "small"
                a, b = rng.random(2)
                top = max(lam_last_large, lam_def)
                popsize = int(lam_def * (top / lam_def) ** (a * a))
                sigma0 = p.sigma0 * 10.0 ** (-2.0 * b)
                maxiter = 0.5 * spent["large"] / popsize
            else:
                regime = "large"
                if large_runs == 0:
                    # the first large run starts where IPOP would, from the shared start point (measured at n = 10:
                    # from a random point 75 % of the budget is too little for λ = 500, from the start point it is not)
                    x0 = x_start.copy()
                popsize = max(2, round(lam_large * p.ipop_factor**large_runs))
                lam_last_large = popsize
                large_runs += 1
                # a large run has no iteration cap: cma's criteria and tolfun_rel stop it
                sigma0, maxiter = p.sigma0, math.inf


register(
    "cmaes",
    summary="BIPOP-CMA-ES in the [0, 1]-scaled box (small runs at cma's λ, large runs from the population size); IPOP",
    reference=(
        "Hansen & Ostermeier (2001), Evol. Comput. 9:159-195; Auger & Hansen (2005), A restart CMA evolution "
        "strategy with increasing population size, IEEE CEC; Hansen (2009), Benchmarking a BI-population CMA-ES "
        "on the BBOB-2009 function testbed, GECCO workshops; Hansen (2016), The CMA evolution strategy: a tutorial, "
        "arXiv:1604.00772 (batched engine); the cma package (Hansen et al.; pycma engine)"
    ),
)(Cmaes)
