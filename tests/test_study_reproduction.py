"""docs/reproduction.md rendered from a report, and the report command's checks before it reads a store."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from test_study_report import cell_runs
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.study.report import write_report
from uavplan.study.reproduction import RunMetadata, best_counts, paper_best_counts, write_reproduction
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
    assert "![fig8_convergence_table6_n10](../report/figures/fig8_convergence_table6_n10.png)" not in text  # no history
    assert "![boxplot_table6_n10](../report/figures/boxplot_table6_n10.png)" in text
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
