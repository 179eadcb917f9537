"""docs/reproduction.md rendered from a report, and the report command's checks before it reads a store."""

from __future__ import annotations

import math
from dataclasses import replace
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from test_study_report import cell_runs
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.errors import StudyConfigError
from uavplan.study import tables as tb
from uavplan.study.report import no_start_records, write_report
from uavplan.study.reproduction import (
    Facts,
    RunMetadata,
    best_counts,
    budget_text,
    grid_time,
    paper_best_counts,
    read_provenance,
    render_reproduction,
    write_reproduction,
)
from uavplan.study.stats import vargha_delaney
from uavplan.study.store import Store
from uavplan.study.tables import Cells


def _grid() -> list:
    rng = np.random.default_rng(7)
    recs = []
    for case in (1, 2, 3):
        base = 5000 + 10 * rng.standard_normal(8)
        recs += cell_runs("PSO", base, case=case)
        recs += cell_runs("ACO_R", base + 100, case=case)
        # ACOSRA_R best in case 1 only; its code profile best in cases 1 and 2
        recs += cell_runs("ACOSRA_R", base + (-400 if case == 1 else 300), case=case)
        recs += cell_runs(
            "ACOSRA_R (code)", base + (-300 if case < 3 else 500), case=case, profile="code", algorithm="acosrar"
        )
    return recs


def test_paper_counts_acosrar_best_in_8_8_9_cases() -> None:
    # Table 6: PSO best in 10D case 9, ACOPA_R in 20D case 4, ACOSRA_R everywhere in 30D
    assert paper_best_counts() == {10: 8, 20: 8, 30: 9}


def test_each_variant_is_judged_against_the_other_algorithms() -> None:
    counts = {c.label: (c.best, c.starred, c.rows) for c in best_counts(Cells.of(_grid()))}
    assert counts == {"ACOSRA_R": (1, 1, 3), "ACOSRA_R (code)": (2, 2, 3)}


def test_modern_baselines_are_counted_apart_from_the_paper_rivals() -> None:
    """The paper's claim is against its seven algorithms; L-SHADE beating ACOSRA_R shows only in the second count."""
    recs = _grid() + cell_runs("L-SHADE", 4000 + np.arange(8.0), case=1, algorithm="de")
    paper_only = {c.label: c.best for c in best_counts(Cells.of(recs))}
    with_all = {c.label: c.best for c in best_counts(Cells.of(recs), paper_rivals_only=False)}
    assert paper_only == {"ACOSRA_R": 1, "ACOSRA_R (code)": 2}
    assert with_all == {"ACOSRA_R": 0, "ACOSRA_R (code)": 1}


def test_document_from_a_report(tmp_path: Path) -> None:
    recs = _grid()[:-3]  # one cell short
    rep = write_report(recs, tmp_path / "report", formats=("png",))
    docs = tmp_path / "docs"
    meta = RunMetadata(commands=["uavplan experiment examples/paper_grid.toml"], wall_time_s=5400.0, base_seed=1)
    doc = write_reproduction(rep, docs / "reproduction.md", meta)
    text = doc.read_text(encoding="utf-8")
    head = "- ACOSRA_R, 10 waypoints: best mean among the paper's algorithms in 1 of 3 cases (the paper: 8 of 9)"
    assert head in text
    assert "- ACOSRA_R (code), 10 waypoints: best mean among the paper's algorithms in 2 of 3 cases" in text
    assert "uavplan experiment examples/paper_grid.toml" in text
    assert "Wall time of the grid: 1.50 h" in text and "SeedSequence(base seed 1, run index)" in text
    assert "ACOSRA_R (code), case 3, 10 waypoints: 5 of 8 runs" in text
    assert "**Table 6 beside the paper's.**" in text and "| ACOSRA_R (paper) |" in text
    assert "fig8_convergence" not in text  # no history, and not at 30 waypoints
    assert "](reproduction/cd_table6_n10.png)" in text and "../report" not in text
    assert (docs / "reproduction" / "cd_table6_n10.png").is_file()  # committed beside the document
    assert "No discussion yet" in text
    (docs / "reproduction_discussion.md").write_text("ACOSRA_R loses on case 4 because ...\n", encoding="utf-8")
    cluster = docs / "cluster.md"
    cluster.write_text("## Running on a cluster\n\nStart a scheduler ...\n", encoding="utf-8")
    text = write_reproduction(rep, doc, meta, appendix_paths=[cluster]).read_text(encoding="utf-8")
    assert "ACOSRA_R loses on case 4 because" in text and "No discussion yet" not in text
    assert text.rstrip().endswith("Start a scheduler ...")


def test_report_command_refuses_a_missing_store(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["report", str(tmp_path / "results.db"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "error: results store" in res.output and "does not exist" in res.output
    assert not (tmp_path / "results.db").exists()


def test_the_text_does_not_depend_on_the_figures_or_the_folders(tmp_path: Path) -> None:
    """The document must regenerate without drawing figures (the regeneration test does not draw them)."""
    recs = _grid()
    meta = RunMetadata(commands=["uavplan report results.db --doc docs/reproduction.md"], machine="m", made_on="d")
    drawn = render_reproduction(write_report(recs, tmp_path / "a", formats=("png",)), meta)
    plain = render_reproduction(write_report(recs, tmp_path / "elsewhere" / "b", figures=False), meta)
    assert drawn == plain
    assert "- Machine: m." in plain and "- Made on d." in plain


def test_the_discussion_takes_its_numbers_from_the_store(tmp_path: Path) -> None:
    rep = write_report(_grid(), tmp_path / "r", figures=False)
    facts = Facts(rep)
    text = "best {{best|ACOSRA_R|10}} of 3, mean {{mean|table6|PSO|10|1}}, rank {{ rank | ACOSRA_R (code) | 10 }}"
    ranks = tb.friedman_results(rep.cells[tb.GRID])[10]
    assert ranks is not None
    code_rank = ranks.mean_ranks[ranks.labels.index("ACOSRA_R (code)")]
    pso = np.mean(rep.cells[tb.GRID].costs("PSO", 10, 1))
    assert facts.render(text) == f"best 1 of 3, mean {pso:,.0f}, rank {code_rank:.2f}"
    assert facts.render("{{best|ACOSRA_R (code)|10}} {{paper_best|30}}") == "2 9"
    with pytest.raises(StudyConfigError, match="no fact named 'nonsense'"):
        facts.render("{{nonsense|1}}")
    with pytest.raises(StudyConfigError, match="no label 'SPSO'"):
        facts.render("{{mean|table6|SPSO|10|1}}")
    with pytest.raises(StudyConfigError, match="no table2 study"):
        facts.render("{{mean|table2|ACO_R|10|1}}")
    # the discussion is rendered through them: a stale hand-typed number cannot stay
    doc = tmp_path / "docs" / "reproduction.md"
    doc.parent.mkdir()
    (doc.parent / "reproduction_discussion.md").write_text("Rank {{rank|ACOSRA_R|10}}.\n", encoding="utf-8")
    rank = ranks.mean_ranks[ranks.labels.index("ACOSRA_R")]
    assert f"Rank {rank:.2f}." in write_reproduction(rep, doc).read_text(encoding="utf-8")


def test_a_run_without_a_feasible_start_is_an_infeasible_run_of_its_cell(tmp_path: Path) -> None:
    """Not a missing run: the feasible-run rate counts it against the cell (6/30, not 6/6)."""
    from study_helpers import run, tiny_study

    from uavplan.study.tasks import expand
    from uavplan.study.worker import Failure

    tasks = expand(tiny_study(runs=3))
    with Store(tmp_path / "r.db") as store:
        store.plan(tasks)
        for t in tasks[:-1]:
            store.add(run(t))
        detail = "uavplan.errors.InfeasibleScenarioError: paper:9: no feasible path among 10000 candidates"
        store.add_failure(Failure(tasks[-1], "paper:9: no feasible path among 10000 candidates", detail))
        lost = no_start_records(store)
        assert [r.run_id for r in lost] == [tasks[-1].run_id]
        assert math.isinf(lost[0].cost) and not lost[0].feasible and lost[0].label == tasks[-1].label
        rep = write_report(store.records(), tmp_path / "report", figures=False, no_start=lost)
    assert rep.gaps == [] and rep.no_start == lost
    feasible = rep.tables["stats_feasible_table6"]
    label = tasks[-1].label
    assert feasible.rows[0][feasible.columns.index(label)] == "2/3 (67 %)"


def test_lost_runs_to_the_infrastructure_stay_missing(tmp_path: Path) -> None:
    from study_helpers import tiny_study

    from uavplan.study.tasks import expand
    from uavplan.study.worker import Failure

    tasks = expand(tiny_study(runs=1))
    with Store(tmp_path / "r.db") as store:
        store.plan(tasks)
        store.add_failure(Failure(tasks[0], "worker lost", "distributed.scheduler.KilledWorker: ..."))
        assert no_start_records(store) == []


def test_grid_time_counts_idle_gaps_out() -> None:
    t0 = datetime(2026, 12, 15, 5, 0, tzinfo=UTC)
    runs = [replace(_grid()[i], run_id=f"r{i}", wall_time_s=600.0) for i in range(3)]
    finished = {"r0": t0 + timedelta(minutes=10), "r1": t0 + timedelta(minutes=15), "r2": t0 + timedelta(hours=2)}
    g = grid_time(runs, finished)
    assert g is not None
    assert g.first_start == t0 and g.last_finish == t0 + timedelta(hours=2)
    assert g.busy_s == 15 * 60 + 10 * 60  # 05:00-05:15 and 06:50-07:00
    assert g.sessions == ((t0, t0 + timedelta(hours=2)),)  # a gap of 1.6 h is a pause, not a new session
    later = {**finished, "r2": t0 + timedelta(days=9)}  # a column added days later is a session of its own
    g2 = grid_time(runs, later)
    assert g2 is not None and len(g2.sessions) == 2
    assert g2.sessions[1] == (t0 + timedelta(days=9, minutes=-10), t0 + timedelta(days=9))
    assert grid_time(runs, {}) is None


def test_budget_and_effect_size() -> None:
    assert budget_text(500, 100_500) == "100500 = 500 × (1 + 200)"
    assert budget_text(7, 100) == "100 evaluations (population 7)"
    assert vargha_delaney([1.0, 2.0], [3.0, 4.0]) == 1.0
    assert vargha_delaney([1.0, math.inf], [math.inf, math.inf]) == 0.75  # an infeasible run is the worst
    assert math.isnan(vargha_delaney([], [1.0]))


def test_provenance_file(tmp_path: Path) -> None:
    path = tmp_path / "provenance.toml"
    path.write_text('commands = ["uavplan experiment a.toml"]\nmachine = "m"\nmade_on = "today"\n', encoding="utf-8")
    meta = read_provenance(path)
    assert meta.commands == ["uavplan experiment a.toml"] and meta.machine == "m" and meta.made_on == "today"
    path.write_text('comands = ["typo"]\n', encoding="utf-8")
    with pytest.raises(StudyConfigError, match="comands: unknown key"):
        read_provenance(path)


def test_report_command_reads_the_provenance_beside_the_store(tmp_path: Path) -> None:
    from study_helpers import run, tiny_study

    from uavplan.study.tasks import expand

    with Store(tmp_path / "results.db") as store:
        for t in expand(tiny_study(runs=2)):
            store.add(run(t))
    (tmp_path / "provenance.toml").write_text(
        'commands = ["uavplan experiment tiny.toml", "uavplan report results.db --doc doc.md"]\n'
        'made_on = "the day it was made"\nstore = "results.db"\n',
        encoding="utf-8",
    )
    doc = tmp_path / "docs" / "doc.md"
    args = ["report", str(tmp_path / "results.db"), "--out", str(tmp_path / "r"), "--no-figures", "--doc", str(doc)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    text = doc.read_text(encoding="utf-8")
    assert "uavplan experiment tiny.toml\nuavplan report results.db --doc doc.md\n```" in text
    assert "- Made on the day it was made." in text and "- The store is results.db." in text
    assert str(tmp_path) not in text  # nothing of where it ran
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and doc.read_text(encoding="utf-8") == text
