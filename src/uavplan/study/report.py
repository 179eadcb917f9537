"""``uavplan report``: the paper's tables and figures, beside the published ones, from a study's run records.

:func:`write_report` takes records (``Store(path).records()``), picks each table's runs by experiment
name (falling back to algorithms, budgets and sweeps when a store names them otherwise), writes every
table as Markdown, CSV and LaTeX under ``tables/``, the figures under ``figures/`` and an overview,
``report.md``, that lists the cells missing or short of runs and renders the rest.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UavplanError
from ..files import prepare_output_dir, try_write
from ..optimisers.aco import AcoParams
from ..scenario import Scenario, resolve_scenario
from . import figures as fg
from . import paper_data
from . import stats as st
from . import tables as tb
from .records import RunRecord

if TYPE_CHECKING:
    from .store import FailedRun, PlannedRun, Store

#: Names a store may give each study (compared lower-case, '-' read as '_').
STUDY_NAMES: dict[str, tuple[str, ...]] = {
    tb.GRID: (tb.GRID, "grid", "table6"),
    tb.ABLATION: (tb.ABLATION, "ablation", "table2", "table3"),
    tb.TUNING: (tb.TUNING, "tuning", "table4"),
    tb.TIME: (tb.TIME, "time", "table7"),
}
#: Table 7's budget in the paper.
TIME_BUDGET = 10_000


def _norm(name: str) -> str:
    return name.strip().lower().replace("-", "_")


def study_of(record: RunRecord) -> str | None:
    """The paper study a run's experiment name stands for, if any."""
    name = _norm(record.experiment)
    return next((study for study, names in STUDY_NAMES.items() if name in names), None)


def _fallback(study: str) -> Callable[[RunRecord], bool]:
    known = {
        tb.GRID: lambda r: study_of(r) is None and not r.sweep and r.budget != TIME_BUDGET,
        tb.ABLATION: lambda r: (
            r.algorithm in paper_data.ABLATION_ALGORITHMS
            and r.waypoints == 10
            and study_of(r) in (None, tb.GRID)
            and not r.sweep
        ),
        tb.TUNING: lambda r: r.algorithm == "acosrar" and bool(r.sweep),
        tb.TIME: lambda r: study_of(r) in (None, tb.GRID) and r.budget == TIME_BUDGET,
    }
    return known[study]


def select(records: Sequence[RunRecord], study: str) -> list[RunRecord]:
    """The runs of one study: by experiment name, else by what the study's runs look like.

    Without a named ablation study, the ablation algorithms' 10-waypoint runs stand in for it, but
    only when at least one single-strategy variant (ACO_R-S, -R or -A) is among them.
    """
    named = [r for r in records if study_of(r) == study]
    if named:
        return named
    found = [r for r in records if _fallback(study)(r)]
    if study == tb.ABLATION and not any(r.algorithm in ("acor-s", "acor-r", "acor-a") for r in found):
        return []
    return found


@dataclass
class Report:
    """What :func:`write_report` made: tables by name, figure files, gaps, warnings."""

    out_dir: Path
    tables: dict[str, tb.Table] = field(default_factory=dict)
    figures: dict[str, list[Path]] = field(default_factory=dict)
    gaps: list[tb.Gap] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    cells: dict[str, tb.Cells] = field(default_factory=dict)  # study -> its runs grouped
    files: list[Path] = field(default_factory=list)
    no_start: list[RunRecord] = field(default_factory=list)  # runs that found no feasible start (in the cells)

    def table_path(self, name: str, ext: str = "md") -> Path:
        """Where a table was written."""
        return self.out_dir / "tables" / f"{name}.{ext}"


def found_no_start(failure: FailedRun) -> bool:
    """True when a failed run's scenario had no feasible start: a result of its cell, not a run to retry."""
    return "InfeasibleScenarioError" in failure.detail


def no_start_record(planned: PlannedRun, failure: FailedRun) -> RunRecord:
    """A run that found no feasible start, as an infeasible run of its cell (cost inf, no path, no time)."""
    c = failure.config
    return RunRecord(
        run_id=planned.run_id,
        experiment=planned.experiment,
        label=planned.label,
        algorithm=planned.algorithm,
        params=dict(c.get("params", {})),
        scenario=planned.scenario,
        case=planned.case,
        scenario_hash=str(c.get("scenario_hash", "")),
        waypoints=planned.waypoints,
        run_index=planned.run_index,
        seed=int(c.get("seeding", {}).get("base_seed", 0)),
        pop_size=int(c.get("pop_size", 0)),
        budget=int(c.get("budget", 0)),
        profile=str(c.get("profile", "")),
        encoding=dict(c.get("encoding", {})),
        version=str(c.get("version", "")),
        cost=math.inf,
        feasible=False,
        terms={},
        evaluations=0,
        wall_time_s=0.0,
        path=[],
        sweep=planned.sweep,
        repair_style=str(c.get("repair_style", "")),
        config=c,
    )


def no_start_records(store: Store) -> list[RunRecord]:
    """Every run of the store's experiments whose scenario had no feasible start, as infeasible runs of its cell."""
    failed = {f.run_id: f for f in store.failures() if found_no_start(f)}
    planned = store.planned()
    return [no_start_record(p, failed[p.run_id]) for p in planned if p.status == "failed" and p.run_id in failed]


def tuned_params(tuning: Sequence[RunRecord]) -> AcoParams:
    """ACOSRA_R's parameters with the best (μ, λ) of a tuning study (the paper's 0.05, 0.15 without one)."""
    base = AcoParams()
    groups: dict[tuple[float | None, float | None], list[RunRecord]] = {}
    for r in tuning:
        groups.setdefault(tb.mu_lambda(r), []).append(r)
    scored = [(st.order_key(st.summarise(st.costs_of(v))), k) for k, v in groups.items() if None not in k]
    if not scored:
        return base
    mu, lam = min(scored)[1]
    assert mu is not None and lam is not None
    return replace(base, mu=mu, q0_lambda=lam)


def _scenario_loader(dem: str | None, warn: list[str]) -> Callable[[str, int], Scenario | None]:
    cache: dict[tuple[str, int], Scenario | None] = {}

    def load(ref: str, n: int) -> Scenario | None:
        if (ref, n) not in cache:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # a DEM checksum warning was already given by the runs
                    cache[(ref, n)] = resolve_scenario(ref, n, dem)
            except UavplanError as exc:
                warn.append(f"no path figure for {ref}: {exc}")
                cache[(ref, n)] = None
        return cache[(ref, n)]

    return load


def _write_table(report: Report, table: tb.Table) -> None:
    folder = report.out_dir / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    report.tables[table.name] = table
    for ext, text in (("md", table.to_markdown()), ("csv", table.to_csv()), ("tex", table.to_latex())):
        path = folder / f"{table.name}.{ext}"
        path.write_text(text, encoding="utf-8")
        report.files.append(path)


def _stats_tables(cells: tb.Cells, tag: str, what: str) -> list[tb.Table]:
    return [
        tb.feasible_table(cells, f"stats_feasible_{tag}", f"Feasible-run rate, {what}."),
        tb.median_table(cells, f"stats_median_{tag}", f"Median and IQR of the total cost, {what}."),
        tb.evals_to_best_table(cells, f"stats_evals_to_1pct_{tag}", f"Evaluations to within 1 % of the best, {what}."),
        tb.friedman_table(cells, f"stats_friedman_{tag}", f"Friedman mean ranks per waypoint count, {what}."),
    ]


def write_report(
    records: Sequence[RunRecord],
    out_dir: str | Path,
    *,
    dem: str | None = None,
    expected_runs: int | None = None,
    figures: bool = True,
    formats: Sequence[str] = fg.FORMATS,
    path_waypoints: int | None = None,
    terrain_cells: int = fg.PANEL_TERRAIN_CELLS,
    best_known: Mapping[tuple[int, int], float] | None = None,
    no_start: Sequence[RunRecord] = (),
) -> Report:
    """Write the tables, figures and ``report.md`` of a study's runs to ``out_dir``.

    ``expected_runs`` is the number of runs a complete cell has (default: the most any cell of the
    study has); ``path_waypoints`` the waypoint count of Figs. 9-10 (default: the smallest in the
    grid, 10 in the paper); ``dem`` the DEM of the paper's scenarios for the path figures; ``best_known``
    the best-known cost per (case, n) (:func:`read_best_known`) for a table of gaps to it; ``no_start``
    the runs that found no feasible start (:func:`no_start_records`), infeasible runs of their cells.
    """
    out = prepare_output_dir(out_dir)
    report = Report(out, no_start=list(no_start))
    records = [*records, *no_start]
    studies = {s: select(records, s) for s in (tb.GRID, tb.ABLATION, tb.TUNING, tb.TIME)}
    if not records:
        report.warnings.append("the store holds no runs")
    grid = tb.Cells.of(studies[tb.GRID], expected_runs) if studies[tb.GRID] else None
    ablation = tb.Cells.of(studies[tb.ABLATION], expected_runs) if studies[tb.ABLATION] else None
    timing = tb.Cells.of(studies[tb.TIME], expected_runs) if studies[tb.TIME] else None
    made: list[tb.Table] = []
    if grid is not None:
        report.cells[tb.GRID] = grid
        made += tb.table6(grid)
        made.append(
            tb.holm_best_table(grid, "stats_holm_table6", "Table 6's tests against each row's best, Holm-corrected.")
        )
        made += _stats_tables(grid, "table6", "Table 6's runs")
        if best_known:
            made.append(
                tb.best_known_table(grid, best_known, "stats_best_known_table6", "Gap to the best-known cost, Table 6.")
            )
        anytime = tb.anytime_table(
            grid, best_known, "stats_anytime_table6", "Anytime: median best cost at budget shares and at seconds."
        )
        if anytime is not None:  # only runs that kept their time axis (the committed paper store's did not)
            made.append(anytime)
        report.gaps += tb.gaps(tb.GRID, grid)
    if ablation is not None:
        report.cells[tb.ABLATION] = ablation
        made += tb.table2(ablation)
        made += tb.table3(ablation)
        made.append(tb.holm_table3(ablation))
        made += _stats_tables(ablation, "table2", "Table 2's runs")
        report.gaps += tb.gaps(tb.ABLATION, ablation)
    if studies[tb.TUNING]:
        made += tb.table4(studies[tb.TUNING], expected_runs)
        tuning_cells = tb.Cells.of(studies[tb.TUNING], expected_runs)
        report.cells[tb.TUNING] = tuning_cells
    if timing is not None:
        report.cells[tb.TIME] = timing
        made += tb.time_tables(timing)
        report.gaps += tb.gaps(tb.TIME, timing)
    for name, study in studies.items():
        if not study:
            report.warnings.append(f"no runs of {name}: its tables are not made")
    if report.gaps:
        made.append(tb.gaps_table(report.gaps))
    for table in made:
        _write_table(report, table)
    if figures:
        _write_figures(report, grid, ablation, studies[tb.TUNING], dem, formats, path_waypoints, terrain_cells)
    overview = out / "report.md"
    overview.write_text(render_overview(report), encoding="utf-8")
    report.files.append(overview)
    return report


def read_best_known(path: str | Path) -> dict[tuple[int, int], float]:
    """The best-known cost per (case, n) from a ``best_known.csv`` (columns case, n, cost, ...)."""
    import csv

    out: dict[tuple[int, int], float] = {}
    with Path(path).open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            key = (int(row["case"]), int(row["n"]))
            out[key] = min(out.get(key, math.inf), float(row["cost"]))
    return out


def _figure(report: Report, name: str, make: Callable[[], list[Path]]) -> None:
    """Make one figure; a figure that fails is a warning, never a lost report."""
    made: list[Path] = []
    failure = try_write(lambda: made.extend(make()))
    if failure is not None:
        report.warnings.append(f"figure {name} was not written: {failure}")
    elif made:
        report.figures[name] = made


def _write_figures(
    report: Report,
    grid: tb.Cells | None,
    ablation: tb.Cells | None,
    tuning: Sequence[RunRecord],
    dem: str | None,
    formats: Sequence[str],
    path_waypoints: int | None,
    terrain_cells: int,
) -> None:
    figs = report.out_dir / "figures"
    params = tuned_params(tuning)
    _figure(report, "fig5_q0", lambda: fg.fig_q0(figs / "fig5_q0", params, formats=formats))
    _figure(report, "fig6_pr", lambda: fg.fig_pr(figs / "fig6_pr", params, formats=formats))
    for tag, cells in (("table6", grid), ("table2", ablation)):
        if cells is None:
            continue
        for n in cells.dims:
            name = f"fig8_convergence_{tag}_n{n}"
            _figure(report, name, partial(fg.fig_convergence, cells, n, figs / name, formats))
            name = f"boxplot_{tag}_n{n}"
            _figure(report, name, partial(fg.fig_boxplots, cells, n, figs / name, formats))
            if tag == "table6":
                name = f"anytime_{tag}_n{n}"
                _figure(report, name, partial(fg.fig_anytime, cells, n, figs / name, formats))
        for n, res in tb.friedman_results(cells).items():
            if res is not None:
                name = f"cd_{tag}_n{n}"
                _figure(report, name, partial(fg.fig_cd, res, figs / name, f"{n} waypoints", formats))
    if grid is None:
        return
    n = path_waypoints if path_waypoints is not None else grid.dims[0]
    load = _scenario_loader(dem, report.warnings)
    for row in grid.rows:
        runs = [r for lb in grid.labels for r in grid.runs(lb, n, row)]
        scenario = load(runs[0].scenario, n) if runs else None
        if scenario is None:
            continue
        tag = f"case{row}" if isinstance(row, int) else f"row{grid.rows.index(row)}"
        _figure(
            report,
            f"fig9_10_{tag}_n{n}",
            partial(
                fg.fig_best_paths,
                grid,
                n,
                row,
                scenario,
                figs / f"fig9_paths3d_{tag}_n{n}",
                figs / f"fig10_top_{tag}_n{n}",
                formats,
                terrain_cells=terrain_cells,
            ),
        )


def gap_lines(found: Sequence[tb.Gap], limit: int = 40) -> list[str]:
    """One Markdown bullet per missing or short cell (at most ``limit``, then a count)."""
    lines = []
    for g in found[:limit]:
        state = "missing" if g.runs == 0 else f"{g.runs} of {g.expected} runs"
        lines.append(f"- {g.study}: {g.label}, case {tb.row_text(g.row)}, {g.waypoints} waypoints: {state}")
    if len(found) > limit:
        lines.append(f"- … and {len(found) - limit} more (tables/missing.md)")
    return lines


def cells_short(count: int) -> str:
    """'3 cells are missing or short of runs', singular for one."""
    return f"{count} cell{'s are' if count != 1 else ' is'} missing or short of runs"


def render_overview(report: Report) -> str:
    """report.md: what is missing, every table in Markdown and links to the figures."""
    lines = ["# uavplan report", ""]
    if report.gaps:
        lines += [f"**Incomplete:** {cells_short(len(report.gaps))}; the rest is rendered.", ""]
        lines += gap_lines(report.gaps)
        lines.append("")
    for w in report.warnings:
        lines.append(f"- note: {w}")
    if report.warnings:
        lines.append("")
    for name in sorted(report.tables, key=_table_order):
        lines += [report.tables[name].to_markdown(), ""]
    if report.figures:
        lines += ["## Figures", ""]
        for name, files in report.figures.items():
            png = next((f for f in files if f.suffix == ".png"), files[0] if files else None)
            if png is not None:
                for f in files:
                    if f.suffix == ".png":
                        lines.append(f"![{name}]({f.relative_to(report.out_dir).as_posix()})")
                lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _table_order(name: str) -> tuple[int, str]:
    return (0 if name.startswith("table") else 1 if name.startswith("stats") else 2, name)
