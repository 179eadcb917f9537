"""Particle swarm optimisation: PSO (Kennedy & Eberhart 1995) and SPSO (Phung & Ha 2021).

Both share one engine. A particle keeps a position x, a velocity v and its personal best; the
swarm keeps a global best. Per iteration every particle moves by

    v <- w·v + c1·r1 ⊙ (pbest - x) + c2·r2 ⊙ (gbest - x),   r1, r2 ~ U(0, 1)^D,
    v <- clamp(v, ±vmax_frac·(ub - lb)),  x <- x + v,
    v <- -v on the components that left the box ("velocity mirroring"), x <- clip(x),

then is evaluated and its personal best (and the global best) updated. PSO uses the paper's
constants (w = 0.729, c1 = c2 = 1.496, no damping) with SPSO's mechanics (algorithms.md §5
DEFAULT ``spso_like``; ``mechanics="plain"`` keeps only the final clip). SPSO starts at w = 1 and
damps it by 0.98 after every iteration, c1 = c2 = 1.5 (algorithms.md §6, Phung's ``SPSO_MAIN.m``).
SPSO clamps the velocity per block (r, ψ, φ) to half the block's range; since the bounds are the
same within a block of the spherical encoding, that is the per-component clamp used here.

``update="synchronous"`` (default) moves the whole swarm at once against the global best of the
previous iteration and evaluates it as one batch. ``update="sequential"`` is the published
asynchronous form (particles in index order, the global best updated right after each
evaluation, so later particles of the same sweep see it); it evaluates one particle per call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem
from .base import InitialPopulation, NonNegative, Optimiser, PopSize, Positive, Run, register

FloatArray = NDArray[np.float64]

Update = Literal["synchronous", "sequential"]


@dataclass(frozen=True)
class PsoParams:
    """PSO parameters (defaults: the paper's Table 5 and algorithms.md §5, §13)."""

    pop_size: PopSize = 500
    w: NonNegative = 0.729  # inertia weight (constant: w_damp = 1)
    w_damp: Positive = 1.0  # w <- w·w_damp after every iteration
    c1: NonNegative = 1.496  # cognitive coefficient
    c2: NonNegative = 1.496  # social coefficient
    vmax_frac: Positive = 0.5  # |v| <= vmax_frac·(ub - lb) (spso_like mechanics only)
    mechanics: Literal["spso_like", "plain"] = "spso_like"  # §13 pso_mechanics; plain = clip x only
    update: Update = "synchronous"  # "sequential" = asynchronous gbest, one evaluation per call


@dataclass(frozen=True)
class SpsoParams:
    """SPSO parameters (defaults: the paper's Table 5 = Phung's SPSO_MAIN.m, algorithms.md §6)."""

    pop_size: PopSize = 500
    w: NonNegative = 1.0  # initial inertia weight w(0)
    w_damp: Positive = 0.98  # w(t) = w(t-1)·damp, applied after each iteration
    c1: NonNegative = 1.5
    c2: NonNegative = 1.5
    vmax_frac: Positive = 0.5  # velocity limit per block: ±0.5·(ub_b - lb_b)
    update: Update = "synchronous"


class _Swarm:
    """State of a swarm: positions, velocities, personal and global bests."""

    def __init__(self, x: FloatArray, f: FloatArray) -> None:
        self.x = np.array(x, dtype=np.float64)
        self.v = np.zeros_like(self.x)  # v0 = 0 [S]
        self.pbest_x = self.x.copy()
        self.pbest_f = np.array(f, dtype=np.float64)
        g = int(np.argmin(self.pbest_f))  # +inf ranks last; argmin takes the first of ties
        self.gbest_x = self.pbest_x[g].copy()
        self.gbest_f = float(self.pbest_f[g])

    def move(
        self,
        rows: slice,
        w: float,
        p: PsoParams | SpsoParams,
        mechanics: str,
        problem: Problem,
        vmax: FloatArray,
        rng: np.random.Generator,
    ) -> FloatArray:
        """New positions of ``rows`` (velocities updated in place); returns the positions to evaluate."""
        x, v = self.x[rows], self.v[rows]
        r1 = rng.random(x.shape)
        r2 = rng.random(x.shape)
        v = w * v + p.c1 * r1 * (self.pbest_x[rows] - x) + p.c2 * r2 * (self.gbest_x - x)
        if mechanics == "spso_like":
            v = np.clip(v, -vmax, vmax)
        x = x + v
        if mechanics == "spso_like":
            out = (x < problem.lower) | (x > problem.upper)
            v = np.where(out, -v, v)
        x = problem.clip(x)
        self.x[rows], self.v[rows] = x, v
        return x

    def settle(self, rows: slice, f: FloatArray) -> None:
        """Personal-best update of ``rows`` (strict improvement) and global-best update."""
        better = f < self.pbest_f[rows]
        idx = np.arange(self.x.shape[0])[rows][better]
        self.pbest_x[idx] = self.x[idx]
        self.pbest_f[idx] = f[better]
        if f.size:
            i = int(np.argmin(f))
            if f[i] < self.gbest_f:
                self.gbest_f = float(f[i])
                self.gbest_x = self.x[rows][i].copy()


class _SwarmOptimiser(Optimiser):
    """Engine shared by PSO and SPSO: pbest/gbest, optional velocity clamp and mirroring."""

    params: PsoParams | SpsoParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        mechanics = getattr(p, "mechanics", "spso_like")
        swarm = _Swarm(initial.x, initial.f)
        m = swarm.x.shape[0]
        vmax = p.vmax_frac * (problem.upper - problem.lower)
        w = p.w
        while not run.exhausted:
            k = min(m, run.remaining)
            if p.update == "sequential":
                for i in range(k):
                    rows = slice(i, i + 1)
                    f = run.evaluate(swarm.move(rows, w, p, mechanics, problem, vmax, rng))
                    swarm.settle(rows, f)
            else:
                rows = slice(0, k)
                f = run.evaluate(swarm.move(rows, w, p, mechanics, problem, vmax, rng))
                swarm.settle(rows, f)
            w *= p.w_damp
            run.end_iteration()


class Pso(_SwarmOptimiser):
    """PSO (Kennedy & Eberhart) with the paper's constants and SPSO-like velocity handling."""

    name = "pso"
    Params = PsoParams


class Spso(_SwarmOptimiser):
    """SPSO: PSO with a damped inertia weight, clamped and mirrored velocities in the spherical space."""

    name = "spso"
    Params = SpsoParams


register(
    "pso",
    summary="PSO: constriction constants, velocity clamp and mirroring, pbest/gbest",
    reference="Kennedy & Eberhart (1995), Particle swarm optimization, Proc. ICNN'95 4:1942-1948",
)(Pso)
register(
    "spso",
    summary="Spherical-vector PSO: damped inertia, velocity clamp per block, mirroring",
    reference=(
        "Phung & Ha (2021), Safety-enhanced UAV path planning with spherical vector-based particle swarm "
        "optimization, Applied Soft Computing 107:107376"
    ),
)(Spso)
