"""The experiment command's summary: mean ± std per cell and the rank-sum p-value against a reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import ranksums

from uavplan.study.records import RunRecord
from uavplan.study.summary import summarise


def _records(label: str, costs: list[float], algorithm: str = "acor") -> list[RunRecord]:
    return [
        RunRecord(
            run_id=f"{label}{i}",
            experiment="e",
            label=label,
            algorithm=algorithm,
            params={},
            scenario="s",
            case=None,
            scenario_hash="h",
            waypoints=3,
            run_index=i,
            seed=1,
            pop_size=8,
            budget=24,
            profile="paper",
            encoding={},
            version="v",
            cost=c,
            feasible=math.isfinite(c),
            terms={},
            evaluations=24,
            wall_time_s=0.1,
            path=[],
        )
        for i, c in enumerate(costs)
    ]


def _hand_ranksum(ranks_x: list[float], n_x: int, n_y: int) -> float:
    """Two-sided p of the rank-sum statistic by the normal approximation (no tie correction, as scipy's)."""
    mean = n_x * (n_x + n_y + 1) / 2
    sd = math.sqrt(n_x * n_y * (n_x + n_y + 1) / 12)
    return math.erfc(abs(sum(ranks_x) - mean) / sd / math.sqrt(2))


def test_mean_std_and_rank_sum_against_hand_and_scipy() -> None:
    # x = 1, 2, 3, 9 against y = 4, 5, 6, 7, 8: x's ranks 1, 2, 3, 9; R = 15, E = 20, sd = sqrt(50/3).
    x, y = [1.0, 2.0, 3.0, 9.0], [4.0, 5.0, 6.0, 7.0, 8.0]
    rows = {r.label: r for r in summarise(_records("x", x) + _records("ref", y, "pso"), reference="pso")}
    expected = _hand_ranksum([1, 2, 3, 9], 4, 5)
    assert expected == pytest.approx(0.2207, abs=1e-4)
    assert rows["x"].p_value == pytest.approx(expected, rel=1e-12) == ranksums(x, y).pvalue
    assert rows["ref"].p_value is None
    assert rows["x"].mean == np.mean(x) and rows["x"].std == np.std(x, ddof=1) and "±" in rows["x"].cell()
    # Infeasible runs (cost inf) rank above every feasible cost, tied with each other: x = 1, 2, inf, inf
    # against y = 3, 4, 5, inf gives x ranks 1, 2, 7, 7 (the three infinities share ranks 6-8).
    inf = math.inf
    rows = {r.label: r for r in summarise(_records("x", [1, 2, inf, inf]) + _records("ref", [3, 4, 5, inf]), "ref")}
    assert rows["x"].p_value == pytest.approx(_hand_ranksum([1, 2, 7, 7], 4, 4), rel=1e-12)
    assert rows["x"].feasible == 2 and rows["x"].mean == 1.5 and rows["x"].cell().startswith("inf (2/4")
    better = summarise(_records("x", list(range(1, 11))) + _records("ref", list(range(21, 31))), "ref")
    p_better = next(r for r in better if r.label == "x").p_value
    assert p_better is not None and p_better < 0.05
