"""The paper's tables and figures from run records: the rules, incomplete stores, and a small real study."""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavplan.planner import PlanResult, plan_path
from uavplan.scenario import resolve_scenario
from uavplan.study import paper_data
from uavplan.study import tables as tb
from uavplan.study.records import RunRecord, history_grid, history_on_grid
from uavplan.study.report import select, tuned_params, write_report

INF = math.inf


def record(
    label: str,
    cost: float,
    *,
    algorithm: str | None = None,
    case: int | None = 1,
    n: int = 10,
    run: int = 0,
    experiment: str = "paper_grid",
    budget: int = 1000,
    history: Sequence[float] = (),
    wall: float = 1.0,
    sweep: dict[str, Any] | None = None,
    profile: str = "paper",
    encoding: dict[str, Any] | None = None,
) -> RunRecord:
    """A synthetic run record (the fields the report reads)."""
    alg = algorithm or {v: k for k, v in paper_data.PAPER_NAMES.items()}.get(label, "acosrar")
    sw = sweep or {}
    return RunRecord(
        run_id=f"{experiment}|{label}|{case}|{n}|{run}|{sorted(sw.items())}",
        experiment=experiment,
        label=label,
        algorithm=alg,
        params={},
        scenario=f"paper:{case}" if case is not None else "default",
        case=case,
        scenario_hash="x",
        waypoints=n,
        run_index=run,
        seed=run,
        pop_size=10,
        budget=budget,
        profile=profile,
        encoding=encoding or {},
        version="0",
        cost=cost,
        feasible=math.isfinite(cost),
        terms={},
        evaluations=budget,
        wall_time_s=wall,
        path=[],
        history=tuple(history),
        sweep=sw,
    )


def cell_runs(label: str, costs: Iterable[float], **kw: Any) -> list[RunRecord]:
    return [record(label, c, run=i, **kw) for i, c in enumerate(costs)]


def by_column(table: tb.Table, row: int, column: str) -> str:
    return table.rows[row][table.columns.index(column)]


def bold_columns(table: tb.Table, row: int) -> set[str]:
    return {table.columns[j] for i, j in table.bold if i == row}


RNG = np.random.default_rng(42)


def _noise(k: int = 12) -> np.ndarray:
    return RNG.standard_normal(k)


def test_table6_bold_and_star_rule() -> None:
    recs = [
        # case 1: ACOSRA_R far below both others -> bold and *; the others starred (differ from the best)
        *cell_runs("ACOSRA_R", 4000 + 10 * _noise()),
        *cell_runs("PSO", 5000 + 10 * _noise()),
        *cell_runs("ACO_R", 5100 + 10 * _noise()),
        # case 2: PSO best, ACO_R indistinguishable from it -> PSO bold without *, ACO_R without *
        *cell_runs("PSO", (pso2 := 4500 + 10 * _noise()), case=2),
        *cell_runs("ACO_R", pso2[::-1] + 0.5, case=2),
        *cell_runs("ACOSRA_R", 6000 + 10 * _noise(), case=2),
    ]
    ours, beside = tb.table6(tb.Cells.of(recs))
    assert ours.columns == ["n", "case", "PSO", "ACO_R", "ACOSRA_R"]  # the paper's column order
    assert by_column(ours, 0, "ACOSRA_R").endswith("*") and bold_columns(ours, 0) == {"ACOSRA_R"}
    assert by_column(ours, 0, "PSO").endswith("*")
    assert bold_columns(ours, 1) == {"PSO"}
    assert not by_column(ours, 1, "PSO").endswith("*")
    assert not by_column(ours, 1, "ACO_R").endswith("*")
    assert by_column(ours, 1, "ACOSRA_R").endswith("*")
    # beside the paper: each of ours followed by the published value
    assert beside.columns[2:6] == ["PSO", "PSO (paper)", "ACO_R", "ACO_R (paper)"]
    assert by_column(beside, 0, "ACOSRA_R (paper)") == "5322 ± 389"
    assert by_column(beside, 1, "PSO (paper)") == "6131 ± 750*"
    assert "ACOSRA_R (paper)" in bold_columns(beside, 0)  # the paper's best of case 1
    assert "ACOSRA_R" in bold_columns(beside, 0)


def test_infeasible_runs_are_counted_not_averaged() -> None:
    recs = [*cell_runs("PSO", [100.0, 110.0, INF, 120.0]), *cell_runs("ACO_R", [INF] * 4)]
    ours, _ = tb.table6(tb.Cells.of(recs))
    assert by_column(ours, 0, "PSO") == "110 ± 10 (3/4 feasible)"
    assert by_column(ours, 0, "ACO_R") == "inf (0/4 feasible)"
    feasible = tb.feasible_table(tb.Cells.of(recs), "f", "f")
    assert by_column(feasible, 0, "PSO") == "3/4 (75 %)"
    median = tb.median_table(tb.Cells.of(recs), "m", "m")
    assert by_column(median, 0, "PSO") == "115 [108–inf]"


def test_table3_marks_and_the_paper_beside() -> None:
    base = 5000 + 20 * _noise(15)
    recs = [
        *cell_runs("ACO_R", base, experiment="paper_ablation"),
        *cell_runs("ACO_R-S", base - 500, experiment="paper_ablation"),  # superior: s*
        *cell_runs("ACO_R-R", base + 500, experiment="paper_ablation"),  # inferior: i*
        *cell_runs("ACO_R-A", base[::-1] + 0.1, experiment="paper_ablation"),  # no difference
    ]
    ours, beside = tb.table3(tb.Cells.of(recs))
    assert ours.columns[2:] == ["ACO_R vs ACO_R-S", "ACO_R vs ACO_R-R", "ACO_R vs ACO_R-A"]
    assert ours.rows[0][2:] == ["s*", "i*", paper_data.NO_DIFFERENCE]
    # case 1 in the paper: s*, i*, s*
    assert by_column(beside, 0, "ACO_R vs ACO_R-S (paper)") == "s*"
    assert by_column(beside, 0, "ACO_R vs ACO_R-R (paper)") == "i*"
    assert by_column(beside, 0, "ACO_R vs ACO_R-A (paper)") == "s*"
    holm = tb.holm_table3(tb.Cells.of(recs))
    assert [r[5] for r in holm.rows] == ["s*", "i*", paper_data.NO_DIFFERENCE]
    p = [float(r[3]) for r in holm.rows]
    ph = [float(r[4]) for r in holm.rows]
    assert all(b >= a for a, b in zip(p, ph, strict=True))


def test_table4_groups_by_sweep_and_meets_the_paper() -> None:
    recs = []
    for mu, lam, centre in ((0.05, 0.15, 5000.0), (0.02, 0.05, 5600.0), (0.5, 0.5, 6000.0)):
        recs += cell_runs(
            "ACOSRA_R", centre + 30 * _noise(10), experiment="paper_tuning", sweep={"mu": mu, "q0_lambda": lam}
        )
    ours, beside = tb.table4(select(recs, tb.TUNING))
    assert [(r[3], r[4]) for r in ours.rows] == [("0.02", "0.05"), ("0.05", "0.15"), ("0.5", "0.5")]  # paper order
    assert bold_columns(ours, 1) == {"mean ± std"} and ours.rows[1][6].endswith("*")
    assert beside.rows[1][7] == "5322 ± 389" and beside.rows[0][7] == "5588 ± 338*"
    assert tuned_params(recs).mu == 0.05 and tuned_params(recs).q0_lambda == 0.15
    assert tuned_params([]).mu == 0.05
    # a store that swept q0_m as μ: read as μ, and said so
    as_m = [
        record("ACOSRA_R", 5000.0, run=i, experiment="tuning", sweep={"q0_m": 0.05, "q0_lambda": 0.15})
        for i in range(3)
    ]
    ours, beside = tb.table4(select(as_m, tb.TUNING))
    assert (ours.rows[0][3], beside.rows[0][7]) == ("0.05", "5322 ± 389")
    assert tb.Q0_M_AS_MU in ours.notes


def test_time_table_beside_the_paper() -> None:
    recs = [*cell_runs("PSO", [1, 2, 3], experiment="x", budget=10_000), *cell_runs("PSO", [1], experiment="y")]
    recs = [r.__class__(**{**r.__dict__, "wall_time_s": 2.0 + r.run_index}) for r in recs]
    timing = select(recs, tb.TIME)
    assert {r.experiment for r in timing} == {"x"}  # picked by the paper's 10,000 evaluations
    ours, beside = tb.time_tables(tb.Cells.of(timing))
    assert by_column(ours, 0, "PSO") == "3.00"
    assert by_column(beside, 0, "PSO (paper)") == "7.46"


def test_selection_by_name_and_fallbacks() -> None:
    recs = [
        *cell_runs("ACO_R", [1, 2], experiment="my-grid"),
        *cell_runs("ACO_R-S", [1, 2], experiment="my-grid"),
        *cell_runs("ACOSRA_R", [1, 2], experiment="Paper-Ablation"),
    ]
    assert {r.experiment for r in select(recs, tb.ABLATION)} == {"Paper-Ablation"}
    assert {r.label for r in select(recs, tb.GRID)} == {"ACO_R", "ACO_R-S"}
    assert select(recs[:4], tb.ABLATION) == recs[:4]  # no ablation by name: the ablation algorithms at n = 10


def test_variant_columns_and_primary_label() -> None:
    recs = [
        *cell_runs("ACOSRA_R (code)", [10, 11], profile="code", algorithm="acosrar"),
        *cell_runs("ACOSRA_R", [12, 13]),
        *cell_runs("ACOSRA_R (phi ref)", [14, 15], encoding={"phi_axis": "reference"}, algorithm="acosrar"),
    ]
    cells = tb.Cells.of(recs)
    assert cells.labels == ["ACOSRA_R", "ACOSRA_R (code)", "ACOSRA_R (phi ref)"]
    _, beside = tb.table6(cells)
    assert beside.columns[2:] == ["ACOSRA_R", "ACOSRA_R (paper)", "ACOSRA_R (code)", "ACOSRA_R (phi ref)"]


def test_incomplete_store_states_the_gaps_and_renders_the_rest(tmp_path: Path) -> None:
    recs = [
        *cell_runs("PSO", [100, 101, 102, 103]),
        *cell_runs("ACO_R", [110, 111]),  # short
        *cell_runs("PSO", [200, 201, 202, 203], case=2),  # ACO_R case 2 missing
    ]
    rep = write_report(recs, tmp_path / "rep", figures=False)
    gaps = {(g.label, g.row, g.runs, g.expected) for g in rep.gaps}
    assert gaps == {("ACO_R", 1, 2, 4), ("ACO_R", 2, 0, 4)}
    t6 = rep.tables["table6"]
    assert by_column(t6, 0, "ACO_R").endswith("[n=2]")
    assert by_column(t6, 1, "ACO_R") == tb.MISSING and by_column(t6, 1, "PSO") == "202 ± 1"
    text = (tmp_path / "rep" / "report.md").read_text(encoding="utf-8")
    assert "2 cells are missing or short of runs" in text
    assert "ACO_R, case 2, 10 waypoints: missing" in text and "ACO_R, case 1, 10 waypoints: 2 of 4 runs" in text
    assert (tmp_path / "rep" / "tables" / "missing.csv").is_file()
    # an explicit expectation (the paper's 30 runs) counts every cell short
    rep30 = write_report(recs, tmp_path / "rep30", figures=False, expected_runs=30)
    assert len(rep30.gaps) == 4


def test_every_table_in_three_formats(tmp_path: Path) -> None:
    recs = [*cell_runs("PSO", [100.0, 102.0, 104.0]), *cell_runs("ACO_R_x", [90.0, 95.0, INF], algorithm="acor")]
    rep = write_report(recs, tmp_path, figures=False)
    for name, table in rep.tables.items():
        for ext in ("md", "csv", "tex"):
            assert rep.table_path(name, ext).is_file(), (name, ext)
        rows = list(csv.reader(io.StringIO(rep.table_path(name, "csv").read_text(encoding="utf-8"))))
        assert rows[0] == table.columns and len(rows) == len(table.rows) + 1
    tex = rep.table_path("table6", "tex").read_text(encoding="utf-8")
    assert "\\textbf{" in tex and "ACO\\_R\\_x" in tex and "$\\pm$" in tex and "\\begin{tabular}" in tex
    md = rep.table_path("table6", "md").read_text(encoding="utf-8")
    assert "**" in md and "| n | case | PSO | ACO_R_x |" in md


def _as_record(plan: PlanResult, label: str, run: int, scenario: str) -> RunRecord:
    """A RunRecord of a real plan, as a store would keep it."""
    res = plan.result
    grid = history_grid(res.budget)
    return RunRecord(
        run_id=f"{label}-{scenario}-{run}",
        experiment="paper_grid",
        label=label,
        algorithm=res.algorithm,
        params=dict(res.params),
        scenario=scenario,
        case=None,
        scenario_hash="h",
        waypoints=plan.scenario.n_waypoints,
        run_index=run,
        seed=run,
        pop_size=int(res.params.get("pop_size", 0)),
        budget=res.budget,
        profile=plan.profile,
        encoding={},
        version="test",
        cost=res.cost,
        feasible=res.feasible,
        terms=dict(res.info.get("terms", {})),
        evaluations=res.evaluations,
        wall_time_s=res.wall_time,
        path=plan.points.tolist(),
        history=tuple(history_on_grid(res.history, res.history_evaluations, grid).tolist()),
    )


HILLS = """
[terrain]
synthetic = { seed = 3, width = 300, height = 240 }
[mission]
start = [20, 20, 150]
goal = [270, 210, 150]
altitude = [100, 200]
waypoints = 4
[[obstacles]]
center = [150, 120]
base = 0
radius = 30
height = 1000
"""


@pytest.fixture(scope="module")
def real_records(tmp_path_factory: pytest.TempPathFactory) -> list[RunRecord]:
    """Three optimisers × 3 runs on two small synthetic scenarios at a tiny budget."""
    hills = tmp_path_factory.mktemp("scenarios") / "hills.toml"
    hills.write_text(HILLS, encoding="utf-8")
    out = []
    for ref in ("default", str(hills)):
        sc = resolve_scenario(ref, 4)
        for alg, label in (("acosrar", "ACOSRA_R"), ("acor", "ACO_R"), ("pso", "PSO")):
            for run in range(3):
                plan = plan_path(sc, alg, pop_size=12, iterations=4, seed=run, smoothing="none")
                out.append(_as_record(plan, label, run, ref))
    return out


def test_report_renders_a_small_real_study(real_records: list[RunRecord], tmp_path: Path) -> None:
    t0 = time.perf_counter()
    rep = write_report(real_records, tmp_path / "report")
    elapsed = time.perf_counter() - t0
    assert not [w for w in rep.warnings if "not written" in w], rep.warnings
    for name in ("fig5_q0", "fig6_pr", "fig8_convergence_table6_n4", "boxplot_table6_n4", "cd_table6_n4"):
        assert {p.suffix for p in rep.figures[name]} == {".png", ".pdf"}, name
        assert all(p.stat().st_size > 1000 for p in rep.figures[name])
    for row in (0, 1):
        paths = rep.figures[f"fig9_10_row{row}_n4"]
        assert {p.name for p in paths} >= {f"fig9_paths3d_row{row}_n4.png", f"fig10_top_row{row}_n4.pdf"}
    assert "table6" in rep.tables and "stats_friedman_table6" in rep.tables
    evals = rep.tables["stats_evals_to_1pct_table6"]
    assert all("(" in c for c in evals.rows[0][2:])  # every algorithm has a history
    text = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "![fig8_convergence_table6_n4](figures/fig8_convergence_table6_n4.png)" in text
    assert elapsed < 20.0  # a few seconds alone; generous for a shared machine


def test_a_path_figure_without_its_dem_is_a_warning(tmp_path: Path) -> None:
    recs = [*cell_runs("PSO", [100.0, 101.0]), *cell_runs("ACO_R", [100.0, 101.0])]
    recs = [r.__class__(**{**r.__dict__, "path": [[0.0, 0.0, 100.0], [1.0, 1.0, 100.0]]}) for r in recs]
    rep = write_report(recs, tmp_path, dem=str(tmp_path / "absent.tif"), formats=("png",))
    assert any("no path figure for paper:1" in w for w in rep.warnings)
    assert "fig8_convergence_table6_n10" not in rep.figures  # the synthetic runs have no history
    assert "fig5_q0" in rep.figures


def test_gap_to_best_known(tmp_path: Path) -> None:
    """Each variant's mean and best gap to the best-known cost of its case and n, read from best_known.csv."""
    from uavplan.study.report import read_best_known

    csv_path = tmp_path / "best_known.csv"
    csv_path.write_text("case,n,cost,algorithm,source,path\n1,10,1000.0,x,y,[]\n1,10,990.0,x,y,[]\n", encoding="utf-8")
    known = read_best_known(csv_path)
    assert known == {(1, 10): 990.0}  # the lowest of repeated rows
    runs = cell_runs("ACOSRA_R", [1089.0, 1000.0, math.inf]) + cell_runs("PSO", [990.0, 1188.0])
    runs += cell_runs("PSO", [500.0], case=2)  # no best-known cost for case 2
    table = tb.best_known_table(tb.Cells.of(runs), known, "gap", "gap")
    assert by_column(table, 0, "best known") == "990.0"
    assert by_column(table, 0, "ACOSRA_R") == "+5.5 % (best +1.0 %)"  # mean of the feasible runs, 1044.5
    assert by_column(table, 0, "PSO") == "+10.0 % (best +0.0 %)"
    assert by_column(table, 1, "PSO") == tb.MISSING
    rep = write_report(runs, tmp_path / "rep", figures=False, best_known=known)
    assert "stats_best_known_table6" in rep.tables
