"""Horned lizard optimisation algorithm, HLOA (Peraza-Vázquez et al. 2024, AI Review 57:59).

Every iteration each lizard proposes a move: with probability 1/2 *crypsis* (a colour-weighted
mix of sines and cosines of four random lizards added to the best, shrinking with t/T), otherwise
*shooting blood* on odd iterations (a projectile-like blend of the best and itself) or a Cauchy
*random walk* around the best on even ones. *Skin darkening or lightening* overwrites the worst
lizard with a point near the best, without evaluating it. A lizard whose melanophore index
α = (f_max - f)/(f_max - f_min) is at most 0.3 instead *moves to escape* ("blood flow"), to the best
plus half a signed difference of two random lizards. Candidates are clipped to the box and kept
when not worse (≤). No parameters (paper Table 5); the constants are the authors' MATLAB
(algorithms.md §8).

``update="synchronous"`` (default) applies skin darkening once, then builds every lizard's
candidate from that population and the same best and evaluates them as one batch.
``update="sequential"`` is the authors' sweep (lizards in index order, the skin step repeated
before every lizard's escape test, the best updated immediately); it evaluates one lizard per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem
from .base import InitialPopulation, Optimiser, PopSize, Run, register

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: The 30 crypsis colours of the authors' ``mimicry.m``.
PALETTE = np.array(
    [
        0.0, 0.00015992, 0.001571596, 0.001945436, 0.002349794, 0.00353364, 0.0038906191, 0.003906191,
        0.199218762, 0.19999693, 0.247058824, 0.39999392, 0.401556397, 0.401559436, 0.498039216, 0.498046845,
        0.499992341, 0.49999997, 0.601556397, 0.8, 0.900000447, 0.996093809, 0.996109009, 0.996872008,
        0.998039245, 0.998046875, 0.998431444, 0.999984801, 0.999992371, 1.0,
    ]
)  # fmt: skip
DELTA = 2.0  # crypsis step Δ
V0, GRAVITY, EPS = 1.0, 0.009807, 1e-6  # shooting blood: initial speed, g in km/s², ε
DARKENING = (0.0, 0.4046661)
LIGHTENING = (0.5440510, 1.0)
ESCAPE_ALPHA = 0.3  # α-MSH threshold of the move-to-escape rule


@dataclass(frozen=True)
class HloaParams:
    """HLOA has no tunable parameters; these are the switches of algorithms.md §13 and two of ours."""

    pop_size: PopSize = 500
    update: Literal["synchronous", "sequential"] = "synchronous"
    nan: Literal["robust", "faithful"] = "robust"  # §13 hloa_nan: melanophore index with infinite costs
    crypsis: Literal["code", "split"] = "code"  # c1 scales the whole bracket (MATLAB) or only its 1st term


#: Rejection rounds before the remaining repeating rows are drawn as permutations.
_REDRAW_ROUNDS = 64


def distinct_indices(count: int, m: int, k: int, rng: np.random.Generator) -> IntArray:
    """``count`` rows of ``k`` pairwise distinct indices in [0, m) (repeats allowed only when m < k)."""
    r = rng.integers(0, m, (count, k))
    if m < k:
        return r
    for _ in range(_REDRAW_ROUNDS):
        s = np.sort(r, axis=1)
        bad = (s[:, 1:] == s[:, :-1]).any(axis=1)
        if not bad.any():
            return r
        r[bad] = rng.integers(0, m, (int(bad.sum()), k))
    # Rows still repeating after every redraw get k distinct indices directly (the leading k of a random
    # permutation); rejection keeps the stream of the usual case, this bound keeps a tiny m from looping long.
    s = np.sort(r, axis=1)
    bad = (s[:, 1:] == s[:, :-1]).any(axis=1)
    if bad.any():
        r[bad] = np.argsort(rng.random((int(bad.sum()), m)), axis=1)[:, :k]
    return r


def signs(count: int, rng: np.random.Generator) -> FloatArray:
    """(-1)^σ for a fair binary σ, as a column."""
    return np.where(rng.random(count) < 0.5, 1.0, -1.0)[:, None]


def escape_mask(fit: FloatArray, f_min: float, mode: str) -> BoolArray:
    """Which lizards move to escape: melanophore index α ≤ 0.3.

    ``robust``: the extremes are taken over finite costs (f_min is the best so far), infinite costs
    get α = 0 (they escape) and a zero spread leaves everybody in place. ``faithful``: the MATLAB
    arithmetic, where any infinite cost (or a zero spread) makes every α NaN, so nobody escapes.
    """
    finite = np.isfinite(fit)
    if mode == "faithful":
        f_max = float(fit.max())
        if not finite.all() or not math.isfinite(f_min) or f_max == f_min:
            return np.zeros(fit.shape, dtype=bool)
        return np.asarray((f_max - fit) / (f_max - f_min) <= ESCAPE_ALPHA)
    if not finite.any():
        return np.ones(fit.shape, dtype=bool)
    f_max = float(fit[finite].max())
    lo = min(f_min, float(fit[finite].min())) if math.isfinite(f_min) else float(fit[finite].min())
    alpha = np.zeros(fit.shape)
    if f_max > lo:
        alpha[finite] = (f_max - fit[finite]) / (f_max - lo)
    else:
        alpha[finite] = 1.0
    return np.asarray(alpha <= ESCAPE_ALPHA)


class Hloa(Optimiser):
    """Horned lizard optimisation algorithm."""

    name = "hloa"
    Params = HloaParams
    params: HloaParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        pop = np.array(initial.x, dtype=np.float64)
        fit = np.array(initial.f, dtype=np.float64)
        m = pop.shape[0]
        b = int(np.argmin(fit))
        best_x, best_f = pop[b].copy(), float(fit[b])
        worst = int(np.argmax(fit))
        escape = escape_mask(fit, best_f, p.nan)
        total = max(1, math.ceil(run.remaining / m))
        t = 0
        while not run.exhausted:
            t += 1
            k = min(m, run.remaining)
            if p.update == "sequential":
                for i in range(k):
                    new = self._move(np.array([i]), pop, best_x, t, total, rng)
                    pop[worst] = self._skin(pop, best_x, rng)  # not evaluated: fit[worst] goes stale
                    if escape[i]:
                        new = self._escape(1, pop, best_x, rng)
                    new = problem.clip(new)
                    f_new = run.evaluate(new)
                    if f_new[0] <= fit[i]:
                        pop[i], fit[i] = new[0], f_new[0]
                    if f_new[0] <= best_f:
                        best_x, best_f = new[0].copy(), float(f_new[0])
            else:
                pop[worst] = self._skin(pop, best_x, rng)
                new = self._move(np.arange(k), pop, best_x, t, total, rng)
                esc = np.flatnonzero(escape[:k])
                if esc.size:
                    new[esc] = self._escape(esc.size, pop, best_x, rng)
                new = problem.clip(new)
                f_new = run.evaluate(new)
                keep = np.flatnonzero(f_new <= fit[:k])
                pop[keep], fit[keep] = new[keep], f_new[keep]
                j = int(np.argmin(f_new))
                if f_new[j] <= best_f:
                    best_x, best_f = new[j].copy(), float(f_new[j])
            worst = int(np.argmax(fit))
            escape = escape_mask(fit, best_f, p.nan)
            run.end_iteration()

    def _move(
        self, idx: IntArray, pop: FloatArray, best: FloatArray, t: int, total: int, rng: np.random.Generator
    ) -> FloatArray:
        """Crypsis (probability 1/2), else shooting blood (odd t) or a Cauchy random walk (even t)."""
        m, dim = pop.shape
        k = idx.shape[0]
        new = np.empty((k, dim))
        cryp = rng.random(k) > 0.5
        a = np.flatnonzero(cryp)
        if a.size:
            r = distinct_indices(a.size, m, 4, rng)
            ci = rng.integers(0, PALETTE.size, a.size)
            cj = (ci + rng.integers(1, PALETTE.size, a.size)) % PALETTE.size  # c1 ≠ c2
            c1, c2 = PALETTE[ci][:, None], PALETTE[cj][:, None]
            sign = signs(a.size, rng)
            first = np.sin(pop[r[:, 0]]) - np.cos(pop[r[:, 1]])
            rest = -sign * c2 * np.cos(pop[r[:, 2]]) - np.sin(pop[r[:, 3]])
            bracket = c1 * (first + rest) if self.params.crypsis == "code" else c1 * first + rest
            new[a] = best + (DELTA - DELTA * t / total) * bracket
        o = np.flatnonzero(~cryp)
        if o.size:
            x = pop[idx[o]]
            if t % 2 == 1:
                angle = math.pi / 2.0 * t / total
                new[o] = (V0 * math.cos(angle) + EPS) * best + (
                    V0 * math.sin(math.pi / 2.0 - angle) - GRAVITY + EPS
                ) * x
            else:
                walk = rng.uniform(-1.0, 1.0, o.size)
                cauchy = np.tan(math.pi * (rng.random(o.size) - 0.5))
                new[o] = best + (walk * (0.5 - cauchy))[:, None] * x
        return new

    @staticmethod
    def _skin(pop: FloatArray, best: FloatArray, rng: np.random.Generator) -> FloatArray:
        """Skin lightening or darkening: a point near the best (replaces the worst lizard, unclipped)."""
        r = distinct_indices(1, pop.shape[0], 4, rng)[0]
        lo, hi = LIGHTENING if rng.random() >= 0.5 else DARKENING
        a1, a2 = rng.uniform(lo, hi, 2)
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return np.asarray(
            best + a1 * np.sin((pop[r[0]] - pop[r[1]]) / 2.0) - sign * a2 * np.sin((pop[r[2]] - pop[r[3]]) / 2.0)
        )

    @staticmethod
    def _escape(count: int, pop: FloatArray, best: FloatArray, rng: np.random.Generator) -> FloatArray:
        """Move to escape ("blood flow"): the best plus half a signed difference of two random lizards."""
        r = distinct_indices(count, pop.shape[0], 2, rng)
        return np.asarray(best + (pop[r[:, 0]] - signs(count, rng) * pop[r[:, 1]]) / 2.0)


register(
    "hloa",
    summary="Horned lizard: crypsis, blood shooting, random walk, skin darkening, move to escape",
    reference=(
        "Peraza-Vázquez, Peña-Delgado, Merino-Treviño, Morales-Cepeda & Sinha (2024), A novel metaheuristic "
        "inspired by horned lizard defense tactics, Artificial Intelligence Review 57:59"
    ),
)(Hloa)
