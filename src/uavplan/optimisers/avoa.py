"""African vultures optimisation: AVOA (Abdollahzadeh et al. 2021) and CCO-AVOA (Ait-Saadi et al. 2023).

One core with an add-on switch, as ``aco.py`` does for ACOSRA_R. Plain AVOA follows the authors'
MATLAB (algorithms.md §9): two elite vultures B1/B2 kept across iterations, a satiation rate
P = (2r + 1)(1 - t/T) + a drawn once per iteration, per-vulture F = P(2r - 1) choosing between two
exploration moves (|F| >= 1), two moves of the first exploitation stage (0.5 <= |F| < 1) and two of
the second (|F| < 0.5, one with Lévy flights). Positions are overwritten (no greedy selection) and
clipped to the box.

CCO-AVOA could not be checked against its paper or code; ``cco_addons`` switches on the pieces of
the reconstruction in algorithms.md §10, each independently:

- ``chaos``: the U(0,1) draw in P's (2r + 1) factor comes from the logistic map c <- 4c(1 - c), c0 = L0;
- ``cauchy``: each iteration B1 + B1 ⊙ Cauchy(0, 1) is evaluated (1 FE) and replaces B1 and the worst
  vulture when better;
- ``qobl``: the quasi-opposite point of B1 (uniform between the box centre and lb + ub - B1) is
  evaluated (1 FE) under the same rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..problem import Problem
from ._stochastic import levy_steps
from .base import InitialPopulation, LevyIndex, NonNegative, Optimiser, PopSize, Positive, Probability, Run, register

FloatArray = NDArray[np.float64]

CCO_ADDONS = ("chaos", "cauchy", "qobl")
_EPS = 1e-12  # floor of |B - x²| in the second exploitation stage (only where it would vanish)


def parse_addons(spec: str) -> frozenset[str]:
    """The add-ons named in ``spec`` ('+' or ',' separated subset of chaos, cauchy, qobl; '' for none)."""
    names = {s.strip().lower() for s in spec.replace(",", "+").split("+") if s.strip()}
    unknown = sorted(names - set(CCO_ADDONS))
    if unknown:
        raise ParameterError(f"cco_addons: unknown add-on {', '.join(unknown)}; choose from {'+'.join(CCO_ADDONS)}")
    return frozenset(names)


@dataclass(frozen=True)
class AvoaParams:
    """Parameters of AVOA / CCO-AVOA (defaults: the paper's Table 5 and algorithms.md §9-10, §13)."""

    pop_size: PopSize = 500  # number of vultures N
    p1: Probability = 0.6  # exploration: probability of the first move
    p2: Probability = 0.4  # |F| < 0.5 stage: probability of the A/B (accumulation) move
    p3: Probability = 0.6  # 0.5 <= |F| < 1 stage: probability of the competition move
    alpha: NonNegative = 0.8  # L1: weight of B1 when choosing the guide R
    beta: NonNegative = 0.2  # L2: weight of B2
    gamma: Positive = 2.5  # w: exponent of the disturbance term a
    levy_beta: LevyIndex = 1.5  # Lévy index of the |F| < 0.5 flight
    avoa_elites: Literal["persistent", "current_pop"] = "persistent"
    cco_addons: str = ""  # subset of "chaos+cauchy+qobl"; the ccoavoa preset switches on all three
    l0: Probability = 0.7  # L0: seed of the logistic map (CCO-AVOA)

    def __post_init__(self) -> None:
        parse_addons(self.cco_addons)
        if self.avoa_elites not in ("persistent", "current_pop"):
            raise ParameterError(f"avoa_elites must be 'persistent' or 'current_pop', got {self.avoa_elites!r}")
        if not 0.0 < self.l0 < 1.0:
            raise ParameterError(f"l0 must lie in (0, 1), got {self.l0}")
        if self.alpha + self.beta <= 0.0:
            raise ParameterError("alpha + beta must be positive")


class _Logistic:
    """The logistic map c <- 4c(1 - c), advanced once per use; re-seeded if it lands on a fixed point."""

    def __init__(self, c0: float) -> None:
        self.c0 = c0
        self.c = c0

    def next(self) -> float:
        self.c = 4.0 * self.c * (1.0 - self.c)
        if not 0.0 < self.c < 1.0 or abs(self.c - 0.75) < 1e-15:
            self.c = self.c0
        return self.c


class _Elites:
    """B1 and B2 with the authors' sequential rule (no demotion of the old B1), computed without a loop."""

    def __init__(self, x0: FloatArray) -> None:
        self.x1 = x0.copy()
        self.f1 = math.inf
        self.x2 = x0.copy()
        self.f2 = math.inf

    def update_sequential(self, x: FloatArray, f: FloatArray) -> None:
        """Exactly the result of visiting rows in order with 'if f < f1: B1 = x elif f1 < f < f2: B2 = x'."""
        if f.size == 0:
            return
        # B1 before row j (the running minimum including the elite carried in)
        before = np.minimum.accumulate(np.concatenate([[self.f1], f]))[:-1]
        cand = f > before  # rows that did not improve B1 but beat it strictly: candidates for B2
        if cand.any():
            fc = np.where(cand, f, np.inf)
            j = int(np.argmin(fc))  # first occurrence of the smallest candidate (strict '<' sequentially)
            if fc[j] < self.f2:
                self.f2, self.x2 = float(fc[j]), x[j].copy()
        i = int(np.argmin(f))
        if f[i] < self.f1:
            self.f1, self.x1 = float(f[i]), x[i].copy()

    def update_current(self, x: FloatArray, f: FloatArray) -> None:
        """mealpy's variant: the two best of the current population."""
        order = np.argsort(f, kind="stable")
        self.f1, self.x1 = float(f[order[0]]), x[order[0]].copy()
        j = order[1] if order.size > 1 else order[0]
        self.f2, self.x2 = float(f[j]), x[j].copy()

    def offer(self, x: FloatArray, f: float) -> bool:
        """A single candidate (CCO add-ons): replaces B1 if strictly better."""
        if f < self.f1:
            self.f1, self.x1 = f, x.copy()
            return True
        return False

    @property
    def second(self) -> FloatArray:
        """B2, or B1 while no second elite has been found (the MATLAB would use the zero vector)."""
        return self.x2 if math.isfinite(self.f2) else self.x1


class AvoaFamily(Optimiser):
    """AVOA with the CCO-AVOA add-ons behind the ``cco_addons`` switch."""

    name = "avoa"
    Params = AvoaParams
    params: AvoaParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        addons = parse_addons(p.cco_addons)
        x, f = initial.x, initial.f
        if x.shape[0] > p.pop_size:  # keep the best pop_size rows, in their original order
            keep = np.sort(np.argsort(f, kind="stable")[: p.pop_size])
            x, f = x[keep], f[keep]
        x, f = x.copy(), f.copy()
        n = x.shape[0]
        extra = int("cauchy" in addons) + int("qobl" in addons)
        # the initial costs are step 1 of t = 0; each further iteration evaluates the n vultures + extras
        total_iters = 1 + max(1, math.ceil(run.remaining / (n + extra)))
        chaos = _Logistic(p.l0) if "chaos" in addons else None
        elites = _Elites(x[0])
        t = 0
        self._update_elites(elites, x, f)
        self._addons(problem, run, rng, addons, elites, f, x)
        if run.exhausted:  # the add-ons of t = 0 spent the last evaluations
            run.end_iteration()
            return
        while not run.exhausted:
            x = self._move(problem, x, elites, t, total_iters, chaos, rng)
            t += 1
            xe = run.take(x)
            fe = run.evaluate(xe)
            m = xe.shape[0]
            x[:m], f[:m] = xe, fe
            self._update_elites(elites, xe, fe)
            if m == n:
                self._addons(problem, run, rng, addons, elites, f, x)
            run.end_iteration()

    def _update_elites(self, elites: _Elites, x: FloatArray, f: FloatArray) -> None:
        if self.params.avoa_elites == "persistent":
            elites.update_sequential(x, f)
        else:
            elites.update_current(x, f)

    def _addons(
        self,
        problem: Problem,
        run: Run,
        rng: np.random.Generator,
        addons: frozenset[str],
        elites: _Elites,
        f: FloatArray,
        x: FloatArray,
    ) -> None:
        """CCO-AVOA's Cauchy mutation and quasi-opposition of B1 (1 FE each, within budget)."""
        lb, ub = problem.lower, problem.upper
        cands: list[FloatArray] = []
        if "cauchy" in addons:
            cands.append(elites.x1 + elites.x1 * rng.standard_cauchy(problem.dim))
        if "qobl" in addons:
            centre = 0.5 * (lb + ub)
            opposite = lb + ub - elites.x1
            cands.append(centre + (opposite - centre) * rng.random(problem.dim))
        for cand in cands:  # sequential: the second add-on sees the B1 the first may have set
            if run.exhausted:
                return
            c = problem.clip(np.where(np.isfinite(cand), cand, elites.x1))
            fc = float(run.evaluate(c[None])[0])
            if elites.offer(c, fc):
                worst = int(np.argmax(f))
                x[worst], f[worst] = c, fc

    def _move(
        self,
        problem: Problem,
        x: FloatArray,
        elites: _Elites,
        t: int,
        total_iters: int,
        chaos: _Logistic | None,
        rng: np.random.Generator,
    ) -> FloatArray:
        """AVOA steps 2-4 for the whole population (one branch per vulture, chosen by masks)."""
        p = self.params
        n, dim = x.shape
        lb, ub = problem.lower, problem.upper
        b1, b2 = elites.x1, elites.second
        s = t / total_iters
        h = rng.uniform(-2.0, 2.0)
        a = h * (math.sin(0.5 * math.pi * s) ** p.gamma + math.cos(0.5 * math.pi * s) - 1.0)
        r0 = chaos.next() if chaos is not None else float(rng.random())
        big_p = (2.0 * r0 + 1.0) * (1.0 - s) + a
        F = big_p * (2.0 * rng.random((n,)) - 1.0)
        use_b1 = rng.random((n,)) < p.alpha / (p.alpha + p.beta)
        R = np.where(use_b1[:, None], b1, b2)
        pick = rng.random((n,))  # which of the two moves of the vulture's stage
        r = rng.random((4, n, 1))  # the scalar U(0,1) draws of each move, one set per vulture
        Fc = F[:, None]
        abs_f = np.abs(F)

        # exploration, |F| >= 1
        explore_1 = R - np.abs(2.0 * r[0] * R - x) * Fc
        explore_2 = R - Fc + r[1] * ((ub - lb) * r[2] + lb)
        # first exploitation stage, 0.5 <= |F| < 1: competition for food, rotating flight
        compete = np.abs(2.0 * r[0] * R - x) * (Fc + r[1]) - (R - x)
        s1 = R * (r[2] * x / (2.0 * math.pi)) * np.cos(x)
        s2 = R * (r[3] * x / (2.0 * math.pi)) * np.sin(x)
        rotate = R - (s1 + s2)
        # second exploitation stage, |F| < 0.5: accumulation around both elites, aggressive Lévy flight
        accumulate = 0.5 * (self._approach(b1, x, Fc) + self._approach(b2, x, Fc))
        flight = R - np.abs(R - x) * Fc * levy_steps((n, dim), p.levy_beta, rng)

        explore = abs_f >= 1.0
        stage1 = (abs_f >= 0.5) & ~explore
        new = np.where(
            explore[:, None],
            np.where((pick < p.p1)[:, None], explore_1, explore_2),
            np.where(
                stage1[:, None],
                np.where((pick < p.p3)[:, None], compete, rotate),
                np.where((pick < p.p2)[:, None], accumulate, flight),
            ),
        )
        new = np.where(np.isfinite(new), new, R)  # overflow guard; clipping handles the rest
        return problem.clip(new)

    @staticmethod
    def _approach(b: FloatArray, x: FloatArray, Fc: FloatArray) -> FloatArray:
        """b - (b ⊙ x) / (b - x²) · F, with the denominator kept away from zero."""
        den = b - x * x
        den = np.where(np.abs(den) < _EPS, np.where(den < 0.0, -_EPS, _EPS), den)
        return np.asarray(b - (b * x) / den * Fc)


_REF_AVOA = (
    "Abdollahzadeh, Gharehchopogh & Mirjalili (2021), African vultures optimization algorithm: a new "
    "nature-inspired metaheuristic algorithm for global optimization problems, Comput. Ind. Eng. 158:107408"
)
_REF_CCOAVOA = (
    "Ait-Saadi et al. (2023), Comput. Electr. Eng. 110:108802 (CCO-AVOA for UAV path planning); "
    "reconstruction, see docs"
)

register("avoa", summary="AVOA: African vultures with two elites, satiation-driven phases", reference=_REF_AVOA)(
    AvoaFamily
)
register(
    "ccoavoa",
    summary="CCO-AVOA (reconstruction): AVOA + logistic chaos, Cauchy mutation and quasi-opposition of the elite",
    reference=_REF_CCOAVOA,
    preset={"cco_addons": "chaos+cauchy+qobl"},
)(AvoaFamily)
