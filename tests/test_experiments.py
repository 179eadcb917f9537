"""The experiment grid: records written as runs finish, resumed, summarised."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from uavplan.experiments import RunSpec, load_records, record_key, run_grid, summarise


def _specs() -> list[RunSpec]:
    return [RunSpec(a, "default", 6, seed, pop_size=20, iterations=4) for a in ("acor", "pso") for seed in (1, 2, 3)]


def test_grid_writes_resumes_and_summarises(tmp_path: Path) -> None:
    results = tmp_path / "results.jsonl"
    seen: list[dict] = []
    records = run_grid(_specs()[:4], results, on_record=seen.append)
    assert len(records) == len(seen) == 4
    # A run cut off mid-write leaves a partial line: it is ignored, and the finished runs are not redone.
    with results.open("a") as fh:
        fh.write('{"algorithm": "pso", "scen')
    seen.clear()
    records = run_grid(_specs(), results, on_record=seen.append)
    assert [record_key(r) for r in seen] == [s.key for s in _specs()[4:]]
    assert {record_key(r) for r in records} == {s.key for s in _specs()}
    for r in records:
        assert r["evaluations"] == 20 * 5 and r["feasible"] and len(r["path"]) == 8
    # Runs are seeded: the same spec gives the same record in a fresh file.
    again = run_grid(_specs()[:1], tmp_path / "again.jsonl")[0]
    first = next(r for r in records if record_key(r) == _specs()[0].key)
    assert again["cost"] == first["cost"] and again["history"] == first["history"]

    rows = {(s.algorithm, s.scenario): s for s in summarise(records, reference="acor")}
    costs = np.array([r["cost"] for r in records if r["algorithm"] == "pso"])
    pso = rows[("pso", "default")]
    assert pso.runs == pso.feasible == 3
    assert pso.mean == np.mean(costs) and pso.std == np.std(costs, ddof=1)
    from scipy.stats import ranksums

    acor_costs = [r["cost"] for r in records if r["algorithm"] == "acor"]
    assert pso.p_value == ranksums(costs, acor_costs).pvalue
    assert rows[("acor", "default")].p_value is None
    assert "±" in pso.cell()


def test_infeasible_runs_show_in_the_cell(tmp_path: Path) -> None:
    rec = {"algorithm": "x", "scenario": "s", "waypoints": 1, "wall_time_s": 0.1}
    records = [{**rec, "cost": 10.0}, {**rec, "cost": None}]
    (row,) = summarise(records)
    assert row.feasible == 1 and row.runs == 2 and row.cell().startswith("inf (1/2")
    path = tmp_path / "r.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in records) + "\n")
    assert load_records(path) == records


def _records(alg: str, costs: list[float | None]) -> list[dict]:
    return [
        {"algorithm": alg, "scenario": "s", "waypoints": 3, "wall_time_s": 0.1, "cost": c, "seed": i}
        for i, c in enumerate(costs)
    ]


def _hand_ranksum(ranks_x: list[float], n_x: int, n_y: int) -> float:
    """Two-sided p of the rank-sum statistic by the normal approximation (no tie correction, as scipy's)."""
    mean = n_x * (n_x + n_y + 1) / 2
    sd = math.sqrt(n_x * n_y * (n_x + n_y + 1) / 12)
    return math.erfc(abs(sum(ranks_x) - mean) / sd / math.sqrt(2))


def test_rank_sum_p_values_against_hand_and_scipy() -> None:
    from scipy.stats import ranksums

    # x = 1, 2, 3, 9 against y = 4, 5, 6, 7, 8: x's ranks 1, 2, 3, 9; R = 15, E = 20, sd = sqrt(50/3).
    x, y = [1.0, 2.0, 3.0, 9.0], [4.0, 5.0, 6.0, 7.0, 8.0]
    rows = {r.algorithm: r for r in summarise(_records("x", x) + _records("ref", y), reference="ref")}
    expected = _hand_ranksum([1, 2, 3, 9], 4, 5)
    assert expected == pytest.approx(0.2207, abs=1e-4)
    assert rows["x"].p_value == pytest.approx(expected, rel=1e-12)
    assert rows["x"].p_value == pytest.approx(ranksums(x, y).pvalue, rel=1e-12)
    assert rows["ref"].p_value is None
    # Infeasible runs (cost None) rank above every feasible cost, tied with each other: x = 1, 2, inf, inf
    # against y = 3, 4, 5, inf gives x ranks 1, 2, 7, 7 (the three infinities share ranks 6-8).
    rows = {
        r.algorithm: r
        for r in summarise(_records("x", [1.0, 2.0, None, None]) + _records("ref", [3.0, 4.0, 5.0, None]), "ref")
    }
    assert rows["x"].p_value == pytest.approx(_hand_ranksum([1, 2, 7, 7], 4, 4), rel=1e-12)
    assert rows["x"].feasible == 2 and rows["x"].mean == 1.5
    # A clearly better algorithm is significant at 5 % (the paper's star), a shuffled copy is not.
    better = summarise(_records("x", list(range(1, 11))) + _records("ref", list(range(21, 31))), "ref")
    assert next(r for r in better if r.algorithm == "x").p_value < 0.05
