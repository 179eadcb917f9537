"""Continuous ant colony optimisation: ACO_R (Socha & Dorigo 2008), ACOSRA_R (Niu et al.) and its ablations.

One core with three switches, as the paper's ablation study reads:

- ``state_transition`` (S, Eqs. 18-19): with probability q0(t) = m·exp(-λ t/T) an ant follows the
  best solution instead of a roulette-chosen guide;
- ``random_walk`` (R, Eqs. 20-21): each coordinate takes a Gaussian step with probability
  p_r(i) = pf + (p0 - pf)·exp(-μ i) (i the guide's archive rank), else a Lévy step;
- ``adaptive_repair`` (A, Alg. 1, Eqs. 22-23): after sampling, the population's infeasible
  waypoints are repaired with an operator (x, y or z) drawn from experience-based probabilities,
  one per iteration (``repair_choice="iteration"``, the authors' code) or one per waypoint
  (``"waypoint"``, Algorithm 1's loop read literally).

The ``code`` profile switches reproduce the authors' MATLAB (constant q0, a guide and a
Gaussian/Lévy coin per coordinate block, their Lévy generator). Their Lévy generator is also the
default, which the factor study (docs/factor_study.md) supports; Mantegna's is ``levy="mantegna"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._optional import numba_module
from ..encoding import path_kernels
from ..problem import Problem
from ._stochastic import levy_steps, levy_steps_code, mantegna_sigma, roulette, standard_normal
from .base import (
    InitialPopulation,
    LevyIndex,
    NonNegative,
    Optimiser,
    PopSize,
    Positive,
    PositiveInt,
    Probability,
    Run,
    register,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class AcoParams:
    """Parameters of the ACO_R family (defaults: the paper's Table 5, algorithms.md's proposals, the factor study)."""

    pop_size: PopSize = 500  # archive size k = ants per iteration N
    q: Positive = 0.2  # locality l of Eq. 14
    xi: Positive = 0.6  # ξ of Eq. 17
    state_transition: bool = False
    random_walk: bool = False
    adaptive_repair: bool = False
    q0_mode: Literal["eq19", "const"] = "eq19"
    q0_m: Probability = 0.5
    q0_lambda: NonNegative = 0.15
    q0_const: Probability = 0.5
    #: Gaussian-or-Lévy test: per coordinate with p_r (Alg. 2), per ant with p_r (§4.2.2's text: "a random
    #: number to each solution ... each dimension"), or a fair coin per coordinate block (the authors' code).
    step_mode: Literal["rank", "rank_ant", "block_coin"] = "rank"
    p0: Probability = 0.9
    pf: Probability = 0.5
    mu: NonNegative = 0.05
    #: Lévy generator. The paper gives only "levy(α)", α "typically in [0, 2]". The default is the authors'
    #: levy.m (a fresh β ~ U(0.1, 2) per block, u with std σ_u²), which the factor study found better than
    #: Mantegna with β = 1.5 at 30 runs (docs/factor_study.md); "mantegna" uses ``levy_beta``.
    levy: Literal["mantegna", "code"] = "code"
    levy_beta: LevyIndex = 1.5
    guide_granularity: Literal["ant", "block", "dim"] = "ant"
    exp_window: PositiveInt = 10
    exp_nwin: PositiveInt = 2
    #: one repair operator drawn per iteration for every ant (the authors' code) or one per waypoint
    #: of every ant (Algorithm 1 read literally); see algorithms.md §3.6 item 4.
    repair_choice: Literal["iteration", "waypoint"] = "iteration"


#: The authors' MATLAB behaviour (algorithms.md §3.6, §13).
CODE_PROFILE: dict[str, object] = {
    "q0_mode": "const",
    "step_mode": "block_coin",
    "levy": "code",
    "guide_granularity": "block",
}


def rank_weights(k: int, q: float) -> FloatArray:
    """Selection probabilities of ranks 1..k (Eqs. 14-15)."""
    i = np.arange(k, dtype=np.float64)
    w = np.exp(-(i**2) / (2.0 * (q * k) ** 2)) / (q * k * math.sqrt(2.0 * math.pi))
    return w / w.sum()


def greedy_threshold(params: AcoParams, t: int, total_iters: int) -> float:
    """q0 of iteration t of total_iters: Eq. 19, m·exp(-λ t/T), or the constant of the ``const`` mode."""
    if params.q0_mode == "const":
        return params.q0_const
    return params.q0_m * math.exp(-params.q0_lambda * t / total_iters)


def gaussian_step_probability(params: AcoParams, rank: FloatArray) -> FloatArray:
    """p_r of Eq. 21 for 1-based archive ranks: pf + (p0 - pf)·exp(-μ·rank)."""
    return params.pf + (params.p0 - params.pf) * np.exp(-params.mu * rank)


def rank_step_table(params: AcoParams, guides: IntArray) -> FloatArray:
    """p_r by 0-based archive index up to the largest guide: the rank rule looks each guide's up."""
    return gaussian_step_probability(params, np.arange(int(guides.max()) + 1, dtype=np.float64) + 1.0)


def archive_deviations(archive: FloatArray, order: IntArray | None = None) -> FloatArray:
    """For every archive member ℓ and dimension d, Σ_e |x_e^d - x_ℓ^d| (Eq. 17 without ξ/(k-1)).

    Sorting each column and using prefix sums makes this O(k·D·log k) instead of O(k²·D). Runs as a
    numba kernel when numba is importable (the same stable order and arithmetic, so the same bits).
    ``order`` (dim, k), optional, is an ascending argsort of each column (ties in any order) that the
    caller keeps up to date (:func:`merge_archive`); the kernel puts its ties in index order, in place.
    """
    kernels = path_kernels()
    if kernels is not None and archive.shape[0] > 0:
        a = np.ascontiguousarray(archive, dtype=np.float64)
        out = np.empty(a.shape[::-1])
        if order is None:
            # numpy's default argsort is several times faster than its stable one; the kernel restores stability.
            order = np.argsort(a.T, axis=1)
        kernels.archive_deviations(a, order, out)
        # Row-major like the archive: sample_ants reads a guide's row (a copy of ~10 µs at 500 x 90).
        return np.ascontiguousarray(out.T)
    return archive_deviations_numpy(archive)


def archive_deviations_numpy(archive: FloatArray) -> FloatArray:
    """The numpy reference of :func:`archive_deviations`."""
    k = archive.shape[0]
    order = np.argsort(archive, axis=0, kind="stable")
    vals = np.take_along_axis(archive, order, axis=0)
    prefix = np.cumsum(vals, axis=0)
    total = prefix[-1]
    below = np.arange(1, k + 1, dtype=np.float64)[:, None]  # members at or below each sorted position
    sums = vals * below - prefix + (total - prefix) - vals * (k - below)
    out = np.empty_like(archive)
    np.put_along_axis(out, order, np.maximum(sums, 0.0), axis=0)
    return out


def merge_archive(
    archive: FloatArray, fitness: FloatArray, new: FloatArray, f_new: FloatArray, k: int, order: IntArray | None = None
) -> tuple[FloatArray, FloatArray, IntArray, IntArray | None]:
    """The ``k`` best of the sorted archive and the new ants, best first (ties: archive first, then ant order).

    Returns the new archive, its costs, the members' indices into ``[archive; new]`` and, when an
    ``order`` of the old archive's columns is given, the order of the new one's (see
    :func:`archive_deviations`): the survivors' order is kept and only the entrants are sorted.
    With numba, a merge of the archive with the sorted ants; otherwise :func:`merge_archive_numpy`.
    """
    kernels = path_kernels()
    if kernels is None:
        return (*merge_archive_numpy(archive, fitness, new, f_new, k), None)
    size = min(k, archive.shape[0] + new.shape[0])
    x = np.empty((size, archive.shape[1]))
    f = np.empty(size)
    keep = np.empty(size, dtype=np.intp)
    kernels.merge_archive(archive, fitness, new, f_new, np.argsort(f_new, kind="stable"), x, f, keep)
    if order is None:
        return x, f, keep, None
    new_order = np.empty((archive.shape[1], size), dtype=np.intp)
    entrants = x[keep >= archive.shape[0]]
    kernels.update_order(order, keep, archive.shape[0], x, np.argsort(entrants.T, axis=1), new_order)
    return x, f, keep, new_order


def merge_archive_numpy(
    archive: FloatArray, fitness: FloatArray, new: FloatArray, f_new: FloatArray, k: int
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The numpy reference of :func:`merge_archive`: a stable argsort of all costs."""
    merged_x = np.vstack([archive, new])
    merged_f = np.concatenate([fitness, f_new])
    keep = np.argsort(merged_f, kind="stable")[:k]
    return merged_x[keep], merged_f[keep], keep


def sample_ants(
    problem: Problem, archive: FloatArray, dev: FloatArray, xi: float, guides: IntArray, steps: FloatArray
) -> FloatArray:
    """New ants guide + σ·step, σ = ξ·dev[guide]/(k - 1) (Eqs. 16-17), clipped to the problem's box.

    One numba pass when numba is importable (clipping as ``np.clip`` when the problem keeps
    :meth:`Problem.clip`), else numpy; the same arithmetic in the same order, so the same bits.
    """
    denom = max(archive.shape[0] - 1, 1)
    kernels = path_kernels()
    if kernels is None:
        sigma = xi * dev / denom
        cols = np.arange(archive.shape[1])
        return problem.clip(archive[guides, cols] + sigma[guides, cols] * steps)
    box = type(problem).clip is Problem.clip
    out = np.empty(guides.shape)
    kernels.sample_ants(archive, dev, xi, float(denom), guides, steps, problem.lower, problem.upper, box, out)
    return out if box else problem.clip(out)


class _Experience:
    """Adaptive choice of the repair operator (Eqs. 22-23 with the authors' window and reset)."""

    def __init__(self, n_ops: int, window: int, n_windows: int) -> None:
        self.window = window
        self.limit = n_windows * window
        self.exp = np.ones(n_ops)
        self.prob = np.full(n_ops, 1.0 / n_ops)
        self.stall = 0

    def choose(self, t: int, rng: np.random.Generator) -> int:
        """Refresh the probabilities at the start of each window, then draw an operator."""
        return int(self.choose_many(t, 1, rng)[0])

    def choose_many(self, t: int, size: tuple[int, ...] | int, rng: np.random.Generator) -> IntArray:
        """Refresh the probabilities at the start of each window, then draw ``size`` operators."""
        if (t - 1) % self.window == 0:
            self.prob = self.exp / self.exp.sum()
            self.exp = np.ones_like(self.exp)
        return roulette(np.cumsum(self.prob), size, rng)

    def credit(self, op: int, before: float, after: float) -> None:
        """Credit the operator used with the improvement of the best cost; reset after a long stall."""
        shares = np.zeros_like(self.exp)
        shares[op] = 1.0
        self.credit_shares(shares, before, after)

    def credit_shares(self, shares: FloatArray, before: float, after: float) -> None:
        """Split the improvement of the best cost over the operators by ``shares``; reset after a long stall."""
        self.stall = self.stall + 1 if before <= after else 0
        if self.stall <= self.limit:
            gain = abs(before - after) if math.isfinite(before) and math.isfinite(after) else 0.0
            self.exp += gain * shares
        else:
            self.exp = np.ones_like(self.exp)
            self.prob = np.full_like(self.prob, 1.0 / self.prob.shape[0])


class AcoFamily(Optimiser):
    """ACO_R with the S, R and A switches of ACOSRA_R."""

    name = "acor"
    Params = AcoParams
    params: AcoParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        k = p.pop_size
        archive, fitness = initial.best(k)
        dim = problem.dim
        n_blocks = 3 if dim % 3 == 0 else 1
        cum_weights = np.cumsum(rank_weights(archive.shape[0], p.q))
        total_iters = max(1, math.ceil(run.remaining / k))
        ops = problem.repair_operators if p.adaptive_repair else ()
        experience = _Experience(len(ops), p.exp_window, p.exp_nwin) if ops else None
        # Column orders of the archive, kept through the merges (numba only: the numpy path sorts afresh).
        order = np.argsort(archive.T, axis=1) if path_kernels() is not None and archive.shape[0] > 0 else None
        t = 0
        while not run.exhausted:
            t += 1
            if archive.shape[0] != cum_weights.shape[0]:
                cum_weights = np.cumsum(rank_weights(archive.shape[0], p.q))
            n_ants = min(k, run.remaining)
            guides = self._guides(n_ants, dim, n_blocks, t, total_iters, cum_weights, rng)
            dev = archive_deviations(archive, order)
            steps = self._steps(guides, n_blocks, rng)
            new = sample_ants(problem, archive, dev, p.xi, guides, steps)
            op, choice = -1, None
            if experience is not None and p.repair_choice == "waypoint":
                choice = experience.choose_many(t, (n_ants, problem.repair_units), rng)
                new = problem.repair_per_unit(new, choice, rng)
            elif experience is not None:
                op = experience.choose(t, rng)
                new = problem.repair(new, ops[op], rng)
            f_new = run.evaluate(new)
            before, k_before = float(fitness[0]), archive.shape[0]
            archive, fitness, keep, order = merge_archive(archive, fitness, new, f_new, k, order)
            if experience is not None and choice is not None:
                # Eq. 23 credits "the operator used": per waypoint, the operators of the ant that became the
                # best, in proportion to its waypoints each was drawn for (no gain when the best is old).
                shares = np.zeros(len(ops))
                if keep[0] >= k_before:
                    shares = np.bincount(choice[keep[0] - k_before], minlength=len(ops)) / choice.shape[1]
                experience.credit_shares(shares, before, float(fitness[0]))
            elif experience is not None:
                experience.credit(op, before, float(fitness[0]))
            run.end_iteration()

    def _guides(
        self, n_ants: int, dim: int, n_blocks: int, t: int, total_iters: int, cum: FloatArray, rng: np.random.Generator
    ) -> IntArray:
        """Archive rank (0 = best) of the guide of every coordinate of every ant, shape (n_ants, dim)."""
        p = self.params
        per = {"ant": 1, "block": n_blocks, "dim": dim}[p.guide_granularity]
        picks = roulette(cum, (n_ants, per), rng)
        if p.state_transition:
            q0 = greedy_threshold(p, t, total_iters)
            greedy = rng.random((n_ants, per)) < q0
            picks = np.where(greedy, 0, picks)
        return np.repeat(picks, dim // per, axis=1)

    def _steps(self, guides: IntArray, n_blocks: int, rng: np.random.Generator) -> FloatArray:
        """Standardised steps: Gaussian, or Gaussian/Lévy per the random-walk rule."""
        p = self.params
        shape = guides.shape
        if p.random_walk and p.step_mode == "rank" and p.levy == "code" and path_kernels() is not None:
            kernels = numba_module("_random_numba")
            if kernels is not None:
                return self._rank_code_steps(kernels, guides, n_blocks, rng)
        gauss = standard_normal(rng, shape)
        if not p.random_walk:
            return gauss
        if p.step_mode == "block_coin":
            block_len = shape[1] // n_blocks
            use_gauss = np.repeat(rng.random((shape[0], n_blocks)) < 0.5, block_len, axis=1)
        elif p.step_mode == "rank_ant":  # one test per ant, with p_r of its (first) guide's rank
            p_r = gaussian_step_probability(p, guides[:, 0].astype(np.float64) + 1.0)
            use_gauss = np.repeat((rng.random(shape[0]) < p_r)[:, None], shape[1], axis=1)
        else:
            # p_r depends on the guide's rank only: a table over ranks, then looked up.
            use_gauss = rng.random(shape) < rank_step_table(p, guides)[guides]
        return np.where(use_gauss, gauss, self._levy(shape, n_blocks, rng))

    def _rank_code_steps(self, kernels: Any, guides: IntArray, n_blocks: int, rng: np.random.Generator) -> FloatArray:
        """:meth:`_steps` for the rank rule with the code's Lévy generator, by the ``_random_numba`` kernels.

        The same draws in the same order and the same arithmetic (numpy's power included), so the same
        bits; but the Lévy step is computed only where the Gaussian test fails, with no temporaries.
        """
        p = self.params
        shape = guides.shape
        steps = standard_normal(rng, shape)
        table = rank_step_table(p, guides)
        use_gauss = np.empty(shape, dtype=np.bool_)
        positions = np.empty(use_gauss.size + 1, dtype=np.intp)  # of the Lévy steps (one spare slot)
        n_levy = kernels.coins_below(rng, table, guides, use_gauss, positions)
        beta = rng.uniform(0.1, 2.0, size=(shape[0] * n_blocks, 1))  # levy_steps_code's draws from here on
        sigma_sq = (mantegna_sigma(beta) ** 2).reshape(-1)
        u, v, e = np.empty(n_levy + 1), np.empty(n_levy + 1), np.empty(n_levy + 1)  # one spare slot each
        blocks = use_gauss.reshape(beta.shape[0], -1)
        kernels.levy_code_parts(rng, blocks, sigma_sq, (1.0 / beta).reshape(-1), u, v, e)
        powered = np.power(v[:n_levy], e[:n_levy], out=v[:n_levy])
        kernels.levy_merge(steps.reshape(-1), positions, u, powered)
        return steps

    def _levy(self, shape: tuple[int, ...], n_blocks: int, rng: np.random.Generator) -> FloatArray:
        """Lévy steps of ``shape`` from the configured generator (the code's: one β per coordinate block)."""
        p = self.params
        if p.levy == "code":
            block_len = shape[1] // n_blocks
            return levy_steps_code(shape[0] * n_blocks, block_len, rng).reshape(shape)
        return levy_steps(shape, p.levy_beta, rng)


_REF_ACOR = "Socha & Dorigo (2008), Ant colony optimization for continuous domains, EJOR 185:1155-1173"
_REF_ACOSRAR = (
    "Niu, Wang, Liu & Yue, Path planning for UAVs in complex environment based on an improved continuous "
    "ant colony optimisation, Computers & Electrical Engineering"
)

register("acor", summary="ACO_R: Gaussian kernel sampling around rank-weighted guides", reference=_REF_ACOR)(AcoFamily)
register(
    "acor-s",
    summary="ACO_R + improved state transition (ablation S)",
    reference=_REF_ACOSRAR,
    preset={"state_transition": True},
)(AcoFamily)
register(
    "acor-r",
    summary="ACO_R + Gaussian/Lévy random walk (ablation R)",
    reference=_REF_ACOSRAR,
    preset={"random_walk": True},
)(AcoFamily)
register(
    "acor-a",
    summary="ACO_R + adaptive waypoint repair (ablation A)",
    reference=_REF_ACOSRAR,
    preset={"adaptive_repair": True},
)(AcoFamily)
register(
    "acosrar",
    summary="ACOSRA_R: state transition + random walk + adaptive repair",
    reference=_REF_ACOSRAR,
    preset={"state_transition": True, "random_walk": True, "adaptive_repair": True},
)(AcoFamily)
