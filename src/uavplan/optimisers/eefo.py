"""Electric eel foraging optimisation, EEFO (Zhao et al. 2024, ESWA 238:122200).

Each iteration t = 1..T every eel draws an energy E = 4·sin(1 - t/T)·ln(1/r). With E > 1 it
*interacts* with a random partner (a move along a random subset of dimensions, towards the
population mean or a random point); otherwise it *rests* (around a point built from one random
coordinate of a random eel, scaled to the box), *migrates* (between a resting point and the hunting
area, with a Lévy term) or *hunts* (curls around the hunting area near the best eel), a third each.
Out-of-box components are redrawn uniformly; an eel keeps the new position only if it is strictly
better. No parameters (paper Table 5); the constants are the authors' (algorithms.md §7).

``update="synchronous"`` (default) builds the whole population's candidates from the same
population mean and best eel and evaluates them as one batch, then applies the greedy replacement
(mealpy's form). ``update="sequential"`` is the authors' MATLAB: eels in index order, the mean
recomputed from the current population for each eel and the best updated immediately; it evaluates
one eel per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem
from ._stochastic import levy_steps
from .base import InitialPopulation, Optimiser, PopSize, Run, register

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class EefoParams:
    """EEFO has no tunable parameters; these are the switches of algorithms.md §13."""

    pop_size: PopSize = 500
    update: Literal["synchronous", "sequential"] = "synchronous"  # §13 eefo_update (see module doc)
    levy_abs: bool = True  # §13 eefo_levy_abs: |Lévy| as in the MATLAB; False keeps the sign (mealpy)


def direction_mask(k: int, dim: int, t: int, total: int, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Per eel, ⌈((T - t)/T)·r·(D - 2) + 2⌉ distinct dimensions set to True (all of them when D = 1)."""
    if dim == 1:
        return np.ones((k, 1), dtype=bool)
    count = np.ceil((total - t) / total * rng.random(k) * (dim - 2) + 2.0)
    count = np.clip(count, 2, dim)
    keys = rng.random((k, dim))
    rank = np.argsort(np.argsort(keys, axis=1), axis=1)  # a random permutation per row
    return np.asarray(rank < count[:, None])


class Eefo(Optimiser):
    """Electric eel foraging optimisation."""

    name = "eefo"
    Params = EefoParams
    params: EefoParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        pop = np.array(initial.x, dtype=np.float64)
        fit = np.array(initial.f, dtype=np.float64)
        m = pop.shape[0]
        b = int(np.argmin(fit))
        best_x, best_f = pop[b].copy(), float(fit[b])
        total = max(1, math.ceil(run.remaining / m))
        t = 0
        while not run.exhausted:
            t += 1
            k = min(m, run.remaining)
            if self.params.update == "sequential":
                for i in range(k):
                    idx = np.array([i])
                    new = self._candidates(idx, pop, fit, pop.mean(axis=0), best_x, t, total, problem, rng)
                    f_new = run.evaluate(new)
                    if f_new[0] < fit[i]:
                        pop[i], fit[i] = new[0], f_new[0]
                        if f_new[0] <= best_f:
                            best_x, best_f = new[0].copy(), float(f_new[0])
            else:
                idx = np.arange(k)
                new = self._candidates(idx, pop, fit, pop.mean(axis=0), best_x, t, total, problem, rng)
                f_new = run.evaluate(new)
                better = np.flatnonzero(f_new < fit[:k])
                pop[better], fit[better] = new[better], f_new[better]
                if better.size:
                    j = int(better[np.argmin(f_new[better])])
                    if f_new[j] <= best_f:
                        best_x, best_f = new[j].copy(), float(f_new[j])
            run.end_iteration()

    def _candidates(
        self,
        idx: IntArray,
        pop: FloatArray,
        fit: FloatArray,
        mean: FloatArray,
        best: FloatArray,
        t: int,
        total: int,
        problem: Problem,
        rng: np.random.Generator,
    ) -> FloatArray:
        """New positions for the eels ``idx`` from the given population, mean and best."""
        m, dim = pop.shape
        lb, ub = problem.lower, problem.upper
        k = idx.shape[0]
        x = pop[idx]
        new = np.empty((k, dim))
        energy = 4.0 * math.sin(1.0 - t / total) * -np.log1p(-rng.random(k))  # ln(1/r), r in (0, 1]
        mask = direction_mask(k, dim, t, total, rng)
        decay = 2.0 * (math.e - math.exp(t / total))

        # Interaction (E > 1): move along the masked dimensions relative to a random partner.
        inter = np.flatnonzero(energy > 1.0)
        if inter.size:
            me = idx[inter]
            partner = (me + rng.integers(1, m, inter.size)) % m if m > 1 else me
            n = rng.standard_normal(inter.size)[:, None]
            to_mean = (rng.random(inter.size) > 0.5)[:, None]
            target = np.where(to_mean, mean, rng.uniform(lb, ub, (inter.size, dim)))
            partner_better = (fit[partner] < fit[me])[:, None]
            base = np.where(partner_better, pop[partner], pop[me])
            other = np.where(partner_better, pop[me], pop[partner])
            new[inter] = base + n * mask[inter] * (target - other)

        rest = np.flatnonzero(energy <= 1.0)
        r0 = rng.random(rest.size)
        resting, migrating = rest[r0 < 1.0 / 3.0], rest[r0 > 2.0 / 3.0]
        hunting = rest[(r0 >= 1.0 / 3.0) & (r0 <= 2.0 / 3.0)]

        def resting_area(count: int) -> FloatArray:
            alpha = decay * np.sin(2.0 * math.pi * rng.random(count))[:, None]
            src = rng.integers(0, m, count)
            d = rng.integers(0, dim, count)
            width = ub - lb
            z = np.divide(pop[src, d] - lb[d], width[d], out=np.zeros(count), where=width[d] > 0)
            area = lb + z[:, None] * width
            return np.asarray(area + alpha * np.abs(area - best))

        def hunting_area(count: int) -> FloatArray:
            beta = decay * np.sin(2.0 * math.pi * rng.random(count))[:, None]
            return np.asarray(best + beta * np.abs(mean - best))

        if resting.size:
            area = resting_area(resting.size)
            n = rng.standard_normal(resting.size)[:, None]
            coin = rng.integers(0, 2, resting.size)[:, None]  # round(rand)
            new[resting] = area + n * (area - coin * x[resting])
        if migrating.size:
            area = resting_area(migrating.size)
            prey = hunting_area(migrating.size)
            levy = levy_steps((migrating.size, dim), 1.5, rng)
            step = 0.01 * (np.abs(levy) if self.params.levy_abs else levy)
            r1 = rng.random(migrating.size)[:, None]
            r2 = rng.random(migrating.size)[:, None]
            new[migrating] = -r1 * area + r2 * prey - step * (prey - x[migrating])
        if hunting.size:
            prey = hunting_area(hunting.size)
            r4 = rng.random(hunting.size)
            eta = (np.exp(r4 * (1.0 - t) / total) * np.cos(2.0 * math.pi * r4))[:, None]
            coin = rng.integers(0, 2, hunting.size)[:, None]
            new[hunting] = prey + eta * (prey - coin * x[hunting])

        # SpaceBound: redraw every out-of-box (or non-finite, e.g. a Lévy overflow) component uniformly.
        out = ~((new >= lb) & (new <= ub))
        if out.any():
            new = np.where(out, rng.uniform(lb, ub, new.shape), new)
        return new


register(
    "eefo",
    summary="Electric eel foraging: interaction, resting, migrating and hunting moves, greedy replacement",
    reference=(
        "Zhao, Wang, Zhang, Fan, Zhang, Mirjalili, Khodadadi & Cao (2024), Electric eel foraging optimization: "
        "A new bio-inspired optimizer for engineering applications, Expert Systems with Applications 238:122200"
    ),
)(Eefo)
