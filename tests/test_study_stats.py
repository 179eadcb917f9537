"""The report's statistics against hand-computed cases and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from uavplan.study import stats as st
from uavplan.study.paper_data import NO_DIFFERENCE

INF = math.inf


def test_rank_sum_matches_the_normal_approximation_by_hand() -> None:
    a = np.arange(1.0, 11.0)  # A: 1..10
    b = np.arange(11.0, 21.0)  # B: 11..20, every B above every A: U_B = 100
    test = st.rank_sum(a, b)
    assert test is not None
    sd = math.sqrt(10 * 10 * 21 / 12)
    z = (100 - 50 - 0.5) / sd  # continuity-corrected
    assert test.p_value == pytest.approx(math.erfc(z / math.sqrt(2)), rel=1e-9)
    assert not test.b_smaller


def test_the_paper_marks_b_against_a() -> None:
    rng = np.random.default_rng(3)
    a = 5000 + 50 * rng.standard_normal(30)
    assert st.pairwise_mark(a, a - 300) == "s*"  # B lower cost: superior to A
    assert st.pairwise_mark(a, a + 300) == "i*"
    assert st.pairwise_mark(a, rng.permutation(a) + 1e-9) == NO_DIFFERENCE
    assert st.pairwise_mark(a, []) == NO_DIFFERENCE


def test_infeasible_runs_rank_worst_in_the_test() -> None:
    a = np.array([5.0, 6.0, 7.0, INF, INF, 8.0, 9.0, 10.0, 11.0, 12.0])
    b = np.array([1.0, 2.0, 3.0, 4.0, 13.0, INF, 5.5, 6.5, 7.5, 8.5])
    big = lambda x: np.where(np.isinf(x), 1e300, x)  # noqa: E731 - the same order with a finite stand-in
    expected = sps.mannwhitneyu(big(b), big(a), alternative="two-sided")
    test = st.rank_sum(a, b)
    assert test is not None and test.p_value == pytest.approx(float(expected.pvalue), rel=1e-12)
    both_infeasible = st.rank_sum([INF] * 5, [INF] * 5)
    assert both_infeasible is not None and both_infeasible.p_value == 1.0


def test_row_verdict_bold_and_star() -> None:
    rng = np.random.default_rng(0)
    a = 100 + rng.standard_normal(20)
    far_b = 200 + rng.standard_normal(20)
    far_c = 300 + rng.standard_normal(20)
    v = st.row_verdict({"A": a, "B": far_b, "C": far_c})
    assert v.best == "A" and v.best_differs_from_all
    assert v.differs("B") and v.differs("C")
    close = a[::-1] + 0.01  # indistinguishable from A
    v = st.row_verdict({"A": a, "B": far_b, "C": close})
    assert v.best == "A" and not v.best_differs_from_all
    assert v.differs("B") and not v.differs("C")
    # more feasible runs win over a lower mean of fewer feasible runs
    v = st.row_verdict({"A": np.r_[a[:-1], INF], "B": far_b})
    assert v.best == "B"
    assert st.row_verdict({}).best is None


def test_holm_by_hand() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 -> 4*0.005, 3*0.01, 2*0.03, max(1*0.04, 0.06)
    got = st.holm([0.01, 0.04, 0.03, 0.005])
    np.testing.assert_allclose(got, [0.03, 0.06, 0.06, 0.02])
    got = st.holm([0.5, math.nan, 0.9])
    assert math.isnan(got[1])
    np.testing.assert_allclose(got[[0, 2]], [1.0, 1.0])  # 2·0.5, then max(1·0.9, 1.0)
    assert st.holm([]).size == 0


def test_holm_is_bonferroni_step_down() -> None:
    rng = np.random.default_rng(1)
    p = rng.random(12) ** 3
    got = st.holm(p)
    order = np.argsort(p)
    m = p.size
    # reference: the textbook loop
    ref = np.empty(m)
    running = 0.0
    for i, idx in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[idx]))
        ref[idx] = running
    np.testing.assert_allclose(got, ref)
    assert np.all(got >= p)


def test_row_ranks_order_by_feasible_share_then_mean_with_ties_averaged() -> None:
    ranks = st.row_ranks([[0, 0, 0.5, 0.5, 0]], [[3, 1, 2, 5, 3]])
    np.testing.assert_allclose(ranks, [[2.5, 1, 4, 5, 2.5]])


def test_friedman_by_hand_and_against_scipy() -> None:
    ranks = np.array([[1, 2, 3], [1, 3, 2], [1, 2, 3], [2, 1, 3]], dtype=float)
    f = st.friedman(["a", "b", "c"], ranks)
    assert f is not None
    np.testing.assert_allclose(f.mean_ranks, [1.25, 2.0, 2.75])
    # 12N/(k(k+1)) · (ΣR̄² − k(k+1)²/4) = 4 · (13.125 − 12)
    assert f.statistic == pytest.approx(4.5)
    assert f.p_value == pytest.approx(math.exp(-4.5 / 2))  # χ² with 2 degrees of freedom
    rng = np.random.default_rng(5)
    scores = rng.random((9, 6))
    g = st.friedman(list("abcdef"), scores)
    ref = sps.friedmanchisquare(*scores.T)
    assert g is not None and g.statistic == pytest.approx(ref.statistic) and g.p_value == pytest.approx(ref.pvalue)
    assert st.friedman(["a", "b"], ranks[:, :2]) is None


@pytest.mark.parametrize(("k", "q"), [(2, 1.960), (3, 2.343), (5, 2.728), (8, 3.031), (10, 3.164)])
def test_nemenyi_cd_matches_demsar_table(k: int, q: float) -> None:
    assert st.nemenyi_cd(k, 9) == pytest.approx(q * math.sqrt(k * (k + 1) / 54), abs=2e-3)


def test_quantiles_treat_inf_as_largest() -> None:
    x = np.array([4.0, 1.0, 3.0, 2.0])
    np.testing.assert_allclose(st.quantiles(x, [0.25, 0.5, 0.75]), np.quantile(x, [0.25, 0.5, 0.75]))
    got = st.quantiles([1.0, 2.0, INF, INF], [0.0, 0.25, 1 / 3, 0.5, 1.0])
    np.testing.assert_allclose(got, [1.0, 1.75, 2.0, INF, INF])
    cols = st.quantiles(np.array([[1.0, 5.0], [2.0, 6.0], [3.0, INF]]), [0.5, 1.0])
    np.testing.assert_allclose(cols, [[2.0, 6.0], [3.0, INF]])


def test_summary_means_over_feasible_runs() -> None:
    s = st.summarise([10.0, 12.0, 14.0, INF])
    assert (s.runs, s.feasible) == (4, 3)
    assert s.mean == 12.0 and s.std == pytest.approx(2.0)  # sample std (n - 1)
    assert s.median == 13.0 and s.best == 10.0 and s.q3 == INF
    assert s.feasible_rate == 0.75
    none = st.summarise([INF, INF])
    assert none.mean == INF and st.order_key(none) == (1.0, INF)


def test_evaluations_to_reach_a_target() -> None:
    grid = np.array([10, 20, 30])
    hist = np.array([[5.0, 3.0, 1.0], [9.0, 9.0, 9.0], [INF, 2.0, 2.0]])
    np.testing.assert_array_equal(st.evaluations_to_reach(hist, grid, 3.0), [20.0, INF, 20.0])
    assert st.within_target(1000.0) == pytest.approx(1010.0)


def test_best_at_seconds_reads_the_history_at_the_last_time_at_or_before() -> None:
    """A run's best-so-far at a time is the value of its last history point recorded by then (inf before)."""
    from dataclasses import replace

    from study_helpers import run, tiny_study

    from uavplan.study.tables import Cells, anytime_table
    from uavplan.study.tasks import expand

    base = run(expand(tiny_study(runs=1))[0])
    a = replace(base, history=(INF, 9.0, 7.0, 7.0), history_seconds=(0.1, 0.2, 0.4, 0.8), budget=4)
    b = replace(a, run_id="b" * 24, run_index=1, history=(8.0, 8.0, 6.0, 5.0), history_seconds=(0.3, 0.6, 0.9, INF))
    got = st.best_at_seconds([a, b], [0.05, 0.2, 0.5, 1.0])
    assert got.tolist() == [[INF, 9.0, 7.0, 7.0], [INF, INF, 8.0, 6.0]]
    assert st.timed([a, b]) and not st.timed([base, replace(b, history_seconds=())])
    table = anytime_table(Cells.of([a, b]), None, "t", "t")
    assert table is not None
    # 10 % and 25 % of a 4-point grid are its first point; the medians over the two runs (inf is largest)
    assert table.rows[0][3:7] == ["—", "—", "8.5", "6.0"]
    assert table.rows[0][7:] == ["—", "7.5", "6.5", "6.5", "6.5"]
    assert anytime_table(Cells.of([replace(a, history_seconds=())]), None, "t", "t") is None
