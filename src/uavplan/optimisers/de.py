"""L-SHADE differential evolution (Tanabe & Fukunaga 2014), vectorised and budget-exact.

Success-history adaptation: H memory slots hold M_F and M_CR (0.5 at first). Every individual draws
a slot, CR ~ N(M_CR, 0.1) clipped to [0, 1] (0 when the slot is terminal) and F ~ Cauchy(M_F, 0.1)
(redrawn while <= 0, cut at 1). Mutation current-to-pbest/1 with an external archive:
v = x + F (x_pbest - x) + F (x_r1 - x̃_r2), x_pbest among the best max(2, round(p N)), x_r1 from the
population, x̃_r2 from population ∪ archive, all distinct; a component outside the box is set to the
midpoint between the parent's value and the violated bound; binomial crossover. A trial replaces
its parent when not worse; strictly better trials send the parent to the archive and feed
(F, CR, |Δf|) into the Lehmer means that update one memory slot. The population shrinks linearly
from N_init to N_min = 4 as the budget is spent (worst members removed); the archive holds at most
round(2.6 N) members (random removals).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..errors import ParameterError
from ..problem import Problem
from .base import InitialPopulation, NonNegative, Optimiser, PopSize, PositiveInt, Probability, Run, register

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_TERMINAL = -1.0  # M_CR = ⊥: the slot only ever yields CR = 0


@dataclass(frozen=True)
class DeParams:
    """L-SHADE parameters (Tanabe & Fukunaga 2014 defaults; N_init is the initial population size)."""

    pop_size: PopSize = 500  # N_init (L-SHADE recommends 18·D, i.e. 540 at D = 30)
    n_min: Annotated[int, Field(ge=4)] = 4
    memory_size: PositiveInt = 6  # H
    p_best: Annotated[float, Field(gt=0, le=1)] = 0.11
    arc_rate: NonNegative = 2.6
    f_init: Probability = 0.5
    cr_init: Probability = 0.5

    def __post_init__(self) -> None:
        if self.n_min < 4:
            raise ParameterError(
                f"n_min must be at least 4 (current-to-pbest/1 needs distinct members), got {self.n_min}"
            )
        if self.memory_size < 1:
            raise ParameterError(f"memory_size must be positive, got {self.memory_size}")
        if not 0.0 < self.p_best <= 1.0:
            raise ParameterError(f"p_best must lie in (0, 1], got {self.p_best}")
        if self.arc_rate < 0.0:
            raise ParameterError(f"arc_rate must be non-negative, got {self.arc_rate}")


def lehmer_mean(values: FloatArray, gains: FloatArray) -> float:
    """Σ w s² / Σ w s with w ∝ the improvements; infinite improvements (from +inf parents) take all the weight."""
    inf = ~np.isfinite(gains)
    w = inf.astype(np.float64) if inf.any() else gains
    den = float(np.sum(w * values))
    if not den > 0.0:
        return float(np.mean(values))
    return float(np.sum(w * values * values) / den)


def distinct_indices(
    n_rows: int, pool: int, avoid: list[IntArray], rng: np.random.Generator, tries: int = 64
) -> IntArray:
    """One index in [0, pool) per row, different from the row's indices in ``avoid`` (when pool allows)."""
    idx = rng.integers(pool, size=n_rows)
    for _ in range(tries):
        clash = np.zeros(n_rows, dtype=bool)
        for a in avoid:
            clash |= idx == a
        if not clash.any():
            break
        idx[clash] = rng.integers(pool, size=int(clash.sum()))
    return idx


class Lshade(Optimiser):
    """L-SHADE on the common protocol."""

    name = "de"
    Params = DeParams
    params: DeParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        lb, ub = problem.lower, problem.upper
        dim = problem.dim
        order = np.argsort(initial.f, kind="stable")[: p.pop_size]
        pop, fit = initial.x[order].copy(), initial.f[order].copy()
        n_init = pop.shape[0]
        n_min = min(p.n_min, n_init)
        archive = np.empty((0, dim))
        m_f = np.full(p.memory_size, p.f_init)
        m_cr = np.full(p.memory_size, p.cr_init)
        slot = 0
        while not run.exhausted:
            n = pop.shape[0]
            r = rng.integers(p.memory_size, size=n)
            cr = np.where(m_cr[r] == _TERMINAL, 0.0, np.clip(rng.normal(m_cr[r], 0.1), 0.0, 1.0))
            f_scale = self._draw_f(m_f[r], rng)

            ranked = np.argsort(fit, kind="stable")
            n_p = min(n, max(2, round(p.p_best * n)))
            pbest = ranked[rng.integers(n_p, size=n)]
            rows = np.arange(n)
            r1 = distinct_indices(n, n, [rows], rng)
            union = np.vstack([pop, archive])
            r2 = distinct_indices(n, union.shape[0], [rows, r1], rng)
            fc = f_scale[:, None]
            mutant = pop + fc * (pop[pbest] - pop) + fc * (pop[r1] - union[r2])
            mutant = np.where(mutant < lb, 0.5 * (lb + pop), mutant)
            mutant = np.where(mutant > ub, 0.5 * (ub + pop), mutant)
            cross = rng.random((n, dim)) < cr[:, None]
            cross[rows, rng.integers(dim, size=n)] = True
            trial = np.where(cross, mutant, pop)

            trial = run.take(trial)
            m = trial.shape[0]
            f_trial = run.evaluate(trial)
            parent_f = fit[:m]
            better = f_trial < parent_f
            replace = f_trial <= parent_f
            if better.any():
                archive = np.vstack([archive, pop[:m][better]])
                gains = np.abs(parent_f[better] - f_trial[better])
                s_cr, s_f = cr[:m][better], f_scale[:m][better]
                if m_cr[slot] == _TERMINAL or float(s_cr.max()) == 0.0:
                    m_cr[slot] = _TERMINAL
                else:
                    m_cr[slot] = lehmer_mean(s_cr, gains)
                m_f[slot] = lehmer_mean(s_f, gains)
                slot = (slot + 1) % p.memory_size
            idx = np.flatnonzero(replace)
            pop[idx], fit[idx] = trial[idx], f_trial[idx]

            # linear population size reduction, then the archive bound
            n_next = round((n_min - n_init) / run.budget * run.used + n_init)
            n_next = max(n_min, min(n, n_next))
            if n_next < n:
                keep = np.argsort(fit, kind="stable")[:n_next]
                pop, fit = pop[keep], fit[keep]
            cap = round(p.arc_rate * pop.shape[0])
            if archive.shape[0] > cap:
                archive = archive[rng.permutation(archive.shape[0])[:cap]]
            run.end_iteration()

    @staticmethod
    def _draw_f(loc: FloatArray, rng: np.random.Generator, tries: int = 64) -> FloatArray:
        """F ~ Cauchy(loc, 0.1), redrawn where <= 0 and cut at 1."""
        f = loc + 0.1 * rng.standard_cauchy(loc.shape[0])
        for _ in range(tries):
            bad = f <= 0.0
            if not bad.any():
                break
            f[bad] = loc[bad] + 0.1 * rng.standard_cauchy(int(bad.sum()))
        f = np.where(f <= 0.0, 1e-3, f)  # only if 64 redraws failed (a memory slot far below zero)
        return np.minimum(f, 1.0)


register(
    "de",
    summary="L-SHADE: success-history adaptive DE, current-to-pbest/1 with archive, linear population reduction",
    reference=(
        "Tanabe & Fukunaga (2014), Improving the search performance of SHADE using linear population size "
        "reduction, IEEE CEC 2014, pp. 1658-1665"
    ),
)(Lshade)
