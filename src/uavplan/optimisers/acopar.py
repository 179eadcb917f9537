"""ACOPA_R (Liu et al. 2022): continuous ACO with rank-dependent Gaussian/Cauchy steps, adaptive repair,
duplicate handling and restarts; the 3D adaptation of algorithms.md §4.

Per iteration: one repair operator is drawn from experience (window 30, reset after 2 windows
without improvement, as in ``aco._Experience``); a rank × dimension flag matrix decides, for every
archive rank i and dimension d, whether a guide of rank i steps with N(0, 1) (probability
P_c(i) = 0.5 + 0.4 (e^{10(k-i)/(k-1)} - 1)/(e^{10} - 1)) or a standard Cauchy draw; every ant picks a
rank-weighted guide (Eqs. 14-15), steps by σ_ℓ ⊙ step (Eq. 17), is clipped, repaired and evaluated.
Archive and ants are merged and sorted; exact duplicates of the previous entry are perturbed with
N(0, (2 √((ub - lb)/M))²) and re-evaluated (1 FE each); the best k are kept. At every 10 % of the
budget, an archive whose best is still infeasible is re-initialised (repaired uniform samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..problem import Problem
from ._stochastic import roulette, standard_cauchy, standard_normal
from .aco import _Experience, archive_deviations, rank_weights
from .base import InitialPopulation, Optimiser, PopSize, Positive, PositiveInt, Probability, Run, register

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AcoparParams:
    """Parameters of ACOPA_R (Table 5: ξ = 0.6, l = 0.2; the rest from the authors' ACOPA code, §4)."""

    pop_size: PopSize = 500  # archive size k = ants per iteration
    q: Positive = 0.2  # locality l of Eq. 14
    xi: Positive = 0.6  # ξ of Eq. 17
    pc_best: Probability = 0.9  # P_c of rank 1 (probability of a Gaussian step)
    pc_worst: Probability = 0.5  # P_c of rank k
    pc_rate: Positive = 10.0  # curvature of P_c over the ranks
    adaptive_repair: bool = True  # used only when the problem has repair operators
    exp_window: PositiveInt = 30
    exp_nwin: PositiveInt = 2
    duplicates: bool = True
    restart: bool = True
    restart_checks: PositiveInt = 10  # milestones j·budget/restart_checks

    def __post_init__(self) -> None:
        if self.pop_size < 2:
            raise ParameterError(f"pop_size must be at least 2, got {self.pop_size}")
        if self.exp_window < 1 or self.exp_nwin < 1 or self.restart_checks < 1:
            raise ParameterError("exp_window, exp_nwin and restart_checks must be positive")


def gaussian_probability(k: int, best: float = 0.9, worst: float = 0.5, rate: float = 10.0) -> FloatArray:
    """P_c(i) for ranks i = 1..k: ``best`` at rank 1 falling exponentially to ``worst`` at rank k."""
    if k == 1:
        return np.array([best])
    i = np.arange(1, k + 1, dtype=np.float64)
    return np.asarray(worst + (best - worst) * np.expm1(rate * (k - i) / (k - 1)) / math.expm1(rate))


class Acopar(Optimiser):
    """ACOPA_R on the common protocol."""

    name = "acopar"
    Params = AcoparParams
    params: AcoparParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        k = p.pop_size
        archive, fitness = initial.best(k)
        dim = problem.dim
        ops = problem.repair_operators if p.adaptive_repair else ()
        experience = _Experience(len(ops), p.exp_window, p.exp_nwin) if ops else None
        milestone = 1
        t = 0
        while not run.exhausted:
            t += 1
            size = archive.shape[0]
            cum = np.cumsum(rank_weights(size, p.q))
            pc = gaussian_probability(size, p.pc_best, p.pc_worst, p.pc_rate)
            op = experience.choose(t, rng) if experience is not None else -1
            cauchy_flag = rng.random((size, dim)) > pc[:, None]  # drawn once per iteration, rank × dimension
            n_ants = min(k, run.remaining)
            guides = roulette(cum, n_ants, rng)
            sigma = p.xi * archive_deviations(archive) / max(size - 1, 1)
            steps = np.where(
                cauchy_flag[guides], standard_cauchy(rng, (n_ants, dim)), standard_normal(rng, (n_ants, dim))
            )
            new = problem.clip(archive[guides] + sigma[guides] * steps)
            if experience is not None:
                new = problem.repair(new, ops[op], rng)
            f_new = run.evaluate(new)
            before = float(fitness[0])
            merged_x = np.vstack([archive, new])
            merged_f = np.concatenate([fitness, f_new])
            srt = np.argsort(merged_f, kind="stable")
            merged_x, merged_f = merged_x[srt], merged_f[srt]
            if p.duplicates:
                merged_x, merged_f = self._handle_duplicates(problem, run, rng, merged_x, merged_f)
            archive, fitness = merged_x[:k], merged_f[:k]
            if experience is not None:
                experience.credit(op, before, float(fitness[0]))
            # as in the authors' code: at most one restart per iteration, and the milestone moves on only
            # when a restart fires (a feasible best stays feasible, so later checks never fire again)
            if (
                p.restart
                and not math.isfinite(fitness[0])
                and not run.exhausted
                and run.used >= milestone * run.budget / p.restart_checks
            ):
                milestone += 1
                archive, fitness = self._restart(problem, run, rng, k)
            run.end_iteration()

    @staticmethod
    def _handle_duplicates(
        problem: Problem, run: Run, rng: np.random.Generator, x: FloatArray, f: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Perturb and re-evaluate entries identical to their predecessor in the sorted list (1 FE each)."""
        m = x.shape[0]
        if m < 2 or run.exhausted:
            return x, f
        same = np.all(x[1:] == x[:-1], axis=1) & (f[1:] <= f[:-1])
        dup = np.flatnonzero(same) + 1
        dup = dup[: run.remaining]
        if dup.size == 0:
            return x, f
        std = 2.0 * np.sqrt((problem.upper - problem.lower) / m)
        moved = problem.clip(x[dup] + std * standard_normal(rng, (dup.size, x.shape[1])))
        x, f = x.copy(), f.copy()
        x[dup] = moved
        f[dup] = run.evaluate(moved)
        srt = np.argsort(f, kind="stable")
        return x[srt], f[srt]

    @staticmethod
    def _restart(problem: Problem, run: Run, rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray]:
        """A fresh archive: repaired uniform samples, evaluated within the budget, sorted."""
        x = run.take(problem.sample_initial(k, rng))
        f = run.evaluate(x)
        srt = np.argsort(f, kind="stable")
        return x[srt], f[srt]


register(
    "acopar",
    summary="ACOPA_R: ACO_R with rank-based Gaussian/Cauchy steps, adaptive repair, duplicate handling, restarts",
    reference=(
        "Liu, Anavatti, Garratt & Abbass (2022), Modified continuous ant colony optimisation for multiple "
        "unmanned ground vehicle path planning, Expert Syst. Appl.; 3D adaptation, see docs"
    ),
)(Acopar)
