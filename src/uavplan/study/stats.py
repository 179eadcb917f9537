"""Statistics of a study: summaries, the paper's rank-sum marks, Holm, Friedman with Nemenyi, time to 1 %.

Infeasible runs have cost ``inf``. They are the worst values in every rank-based statistic (the
rank-sum test, Friedman ranks, medians and quartiles, where an ``inf`` quartile stays ``inf``).
Means and standard deviations are over the feasible runs only and always shown with the count of
feasible runs, so they are never read alone; the best entry of a row is the one with the most
feasible runs, then the lowest such mean (:func:`order_key`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sps

from .paper_data import NO_DIFFERENCE
from .records import RunRecord, history_grid

FloatArray = NDArray[np.float64]
#: Significance level of every test (the paper's 5 %).
ALPHA = 0.05


def costs_of(records: Sequence[RunRecord]) -> FloatArray:
    """Best cost of each run, ``inf`` for an infeasible one."""
    return np.array([r.cost if r.feasible else math.inf for r in records], dtype=np.float64)


def quantiles(costs: ArrayLike, qs: ArrayLike) -> FloatArray:
    """Linear-interpolation quantiles along axis 0 in which ``inf`` is the largest value.

    numpy gives NaN between two infs; here a quantile that reaches into the infeasible runs is inf.
    The result has shape ``qs.shape + costs.shape[1:]``.
    """
    s = np.sort(np.asarray(costs, dtype=np.float64), axis=0)
    q = np.asarray(qs, dtype=np.float64)
    if s.shape[0] == 0:
        return np.full(q.shape + s.shape[1:], math.nan)
    h = (s.shape[0] - 1) * q
    lo = np.floor(h).astype(np.intp)
    hi = np.minimum(lo + 1, s.shape[0] - 1)
    frac = (h - lo).reshape(q.shape + (1,) * (s.ndim - 1))
    a, b = s[lo], s[hi]
    with np.errstate(invalid="ignore"):
        val = a + frac * (b - a)
    return np.where(np.isinf(b) & (frac > 0), math.inf, np.where(frac > 0, val, a))


@dataclass(frozen=True)
class CostSummary:
    """Mean ± std over feasible runs, with the counts, median and quartiles over all runs."""

    runs: int
    feasible: int
    mean: float  # over feasible runs (inf when none)
    std: float  # sample std (n - 1, as MATLAB's std) over feasible runs; 0 with fewer than two
    median: float
    q1: float
    q3: float
    best: float

    @property
    def feasible_rate(self) -> float:
        """Share of feasible runs (NaN without runs)."""
        return self.feasible / self.runs if self.runs else math.nan


def summarise(costs: ArrayLike) -> CostSummary:
    """Summary of one cell's costs."""
    c = np.asarray(costs, dtype=np.float64)
    fin = c[np.isfinite(c)]
    q1, med, q3 = quantiles(c, [0.25, 0.5, 0.75]) if c.size else (math.nan, math.nan, math.nan)
    return CostSummary(
        runs=int(c.size),
        feasible=int(fin.size),
        mean=float(fin.mean()) if fin.size else math.inf,
        std=float(fin.std(ddof=1)) if fin.size > 1 else 0.0,
        median=float(med),
        q1=float(q1),
        q3=float(q3),
        best=float(c.min()) if c.size else math.inf,
    )


def order_key(summary: CostSummary) -> tuple[float, float]:
    """Sort key of a cell, smaller is better: share of infeasible runs first, then the feasible mean."""
    if summary.runs == 0:
        return (math.inf, math.inf)
    return (1.0 - summary.feasible / summary.runs, summary.mean)


@dataclass(frozen=True)
class RankSum:
    """Two-sided Wilcoxon rank-sum (Mann-Whitney U) test of B against A."""

    p_value: float
    b_smaller: bool  # B's costs tend to be lower (B's mean rank below A's)


def rank_sum(a: ArrayLike, b: ArrayLike) -> RankSum | None:
    """The test of sample B against sample A (None when either is empty).

    scipy's Mann-Whitney U: exact for small samples without ties, else the normal approximation with
    tie and continuity corrections (MATLAB's ``ranksum`` does the same for the paper's 30 runs). Two
    identical samples (e.g. all infeasible) give p = 1.
    """
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        return None
    res = sps.mannwhitneyu(y, x, alternative="two-sided")
    p = float(res.pvalue)
    return RankSum(1.0 if math.isnan(p) else p, float(res.statistic) < x.size * y.size / 2.0)


def vargha_delaney(a: ArrayLike, b: ArrayLike) -> float:
    """Vargha-Delaney A: the chance that a run of A costs less than a run of B, ties counted half (NaN if empty).

    0.5 is no effect; 0.56, 0.64 and 0.71 are the conventional small, medium and large effects in A's
    favour. It is the rank-sum test's U statistic over the number of pairs, so infeasible runs are the worst.
    """
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        return math.nan
    return float(sps.mannwhitneyu(y, x, alternative="two-sided").statistic) / (x.size * y.size)


def pairwise_mark(a: ArrayLike, b: ArrayLike, alpha: float = ALPHA) -> str:
    """Table 3's mark of 'A vs B': ``s*`` if B is significantly lower (superior) than A, ``i*`` higher, else ``–``."""
    test = rank_sum(a, b)
    if test is None or test.p_value >= alpha:
        return NO_DIFFERENCE
    return "s*" if test.b_smaller else "i*"


def mark_from(test: RankSum | None, alpha: float = ALPHA, p_value: float | None = None) -> str:
    """The mark of a test already made, optionally with an adjusted p-value in place of its own."""
    if test is None:
        return NO_DIFFERENCE
    p = test.p_value if p_value is None else p_value
    if p >= alpha:
        return NO_DIFFERENCE
    return "s*" if test.b_smaller else "i*"


@dataclass(frozen=True)
class RowVerdict:
    """Table 6's rule on one row: the best entry, each other entry's test against it, and the best's star."""

    best: str | None
    tests: dict[str, RankSum]  # other entry -> its test against the best (B = the other entry)
    best_differs_from_all: bool  # the best's *: significantly different from every other entry

    def differs(self, label: str, alpha: float = ALPHA) -> bool:
        """True when entry ``label`` (not the best) differs significantly from the best."""
        t = self.tests.get(label)
        return t is not None and t.p_value < alpha


def row_verdict(costs: Mapping[str, ArrayLike], alpha: float = ALPHA) -> RowVerdict:
    """Bold and * of a row: the best by :func:`order_key`, starred when it differs at ``alpha`` from every other.

    The paper's own tables put the * on the entries that differ from the best instead; both readings
    come from the same tests (``tests``).
    """
    samples = {k: np.asarray(v, dtype=np.float64) for k, v in costs.items() if np.asarray(v).size}
    if not samples:
        return RowVerdict(None, {}, False)
    best = min(samples, key=lambda k: order_key(summarise(samples[k])))
    tests = {}
    for label, sample in samples.items():
        if label != best:
            test = rank_sum(samples[best], sample)
            if test is not None:
                tests[label] = test
    differs_all = bool(tests) and all(t.p_value < alpha for t in tests.values())
    return RowVerdict(best, tests, differs_all)


def holm(p_values: ArrayLike) -> FloatArray:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, at most 1); NaNs stay NaN and are not counted."""
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(p.shape, math.nan)
    ok = ~np.isnan(p)
    vals = p[ok]
    m = vals.size
    if m == 0:
        return out
    order = np.argsort(vals, kind="stable")
    adjusted = np.minimum(np.maximum.accumulate((m - np.arange(m)) * vals[order]), 1.0)
    res = np.empty(m)
    res[order] = adjusted
    out[ok] = res
    return out


def row_ranks(infeasible_share: ArrayLike, mean: ArrayLike) -> FloatArray:
    """Ranks (1 = best, ties averaged) of the entries of each row, ordered as :func:`order_key` orders them.

    Both inputs are (rows, entries); the result has the same shape.
    """
    share = np.atleast_2d(np.asarray(infeasible_share, dtype=np.float64))
    mu = np.atleast_2d(np.asarray(mean, dtype=np.float64))
    k = share.shape[1]
    # dense ranks of the two keys combined lexicographically, then averaged ranks of the combination
    combined = sps.rankdata(share, axis=1, method="dense") * (k + 1) + sps.rankdata(mu, axis=1, method="dense")
    return np.asarray(sps.rankdata(combined, axis=1, method="average"), dtype=np.float64)


@dataclass(frozen=True)
class Friedman:
    """Friedman test over blocks (cases) × entries (algorithms), mean ranks and the Nemenyi critical difference."""

    labels: tuple[str, ...]
    blocks: int
    mean_ranks: FloatArray
    statistic: float
    p_value: float
    critical_difference: float


def nemenyi_cd(k: int, blocks: int, alpha: float = ALPHA) -> float:
    """Critical difference of mean ranks (Demšar 2006): q_α √(k(k+1)/(6N)), q_α from the studentized range."""
    q_alpha = float(sps.studentized_range.ppf(1.0 - alpha, k, math.inf)) / math.sqrt(2.0)
    return q_alpha * math.sqrt(k * (k + 1) / (6.0 * blocks))


def friedman(labels: Sequence[str], ranks: ArrayLike, alpha: float = ALPHA) -> Friedman | None:
    """Friedman test on a (blocks, entries) array of per-block ranks or scores (None below 3 entries or 2 blocks)."""
    r = np.asarray(ranks, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] < 3 or r.shape[0] < 2:
        return None
    within = sps.rankdata(r, axis=1, method="average")
    res = sps.friedmanchisquare(*within.T)
    p = float(res.pvalue)
    return Friedman(
        labels=tuple(labels),
        blocks=int(r.shape[0]),
        mean_ranks=within.mean(axis=0),
        statistic=float(res.statistic),
        p_value=1.0 if math.isnan(p) else p,
        critical_difference=nemenyi_cd(r.shape[1], r.shape[0], alpha),
    )


def histories(records: Sequence[RunRecord]) -> tuple[NDArray[np.int64], FloatArray] | None:
    """The shared evaluation grid and the (runs, points) best-so-far of runs of one budget (None if any lacks it)."""
    if not records or any(not r.history for r in records):
        return None
    budgets = {r.budget for r in records}
    lengths = {len(r.history) for r in records}
    if len(budgets) != 1 or len(lengths) != 1:
        return None
    grid = history_grid(budgets.pop(), lengths.pop())
    return grid, np.array([r.history for r in records], dtype=np.float64)


def timed(records: Sequence[RunRecord]) -> bool:
    """True when every run kept the wall time of its history points (the time axis of an anytime curve)."""
    return bool(records) and all(r.history and len(r.history_seconds) == len(r.history) for r in records)


def best_at_seconds(records: Sequence[RunRecord], seconds: ArrayLike) -> FloatArray:
    """(runs, times): each run's best-so-far recorded at or before each time (inf before its first record)."""
    t = np.asarray(seconds, dtype=np.float64)
    out = np.full((len(records), t.size), math.inf)
    for i, r in enumerate(records):
        when = np.asarray(r.history_seconds, dtype=np.float64)
        # the times grow along the grid; a point never reached (inf) sorts last and is never picked
        idx = np.searchsorted(when, t, side="right") - 1
        ok = idx >= 0
        out[i, ok] = np.asarray(r.history, dtype=np.float64)[idx[ok]]
    return out


def evaluations_to_reach(history: FloatArray, grid: NDArray[np.int64], target: float) -> FloatArray:
    """For each run (row of ``history``), the first grid count with best-so-far ≤ target; inf if never."""
    reached = np.asarray(history, dtype=np.float64) <= target
    first = np.argmax(reached, axis=1)
    return np.where(reached.any(axis=1), grid[first].astype(np.float64), math.inf)


def within_target(best: float, tolerance: float = 0.01) -> float:
    """The cost within ``tolerance`` (relative) of ``best``."""
    return best + tolerance * abs(best)
