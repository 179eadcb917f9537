"""docs/reproduction.md from a report: our Tables 2, 6 and 7 beside the paper's, how they were made, the figures.

The document is generated and regenerates byte for byte from the store: what the runs cannot tell
(the commands, the machine, the dates) comes from a committed provenance file beside the store
(``provenance.toml``), the grid's times from the store itself, and the hand-written discussion,
pulled in from its own Markdown file, takes every number through ``{{fact|arg|...}}`` fields that
:class:`Facts` computes from the report.
"""

from __future__ import annotations

import os
import platform
import re
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..errors import StudyConfigError
from ..tomlspec import read_toml, validate
from . import paper_data
from . import stats as st
from . import tables as tb
from .records import RunRecord
from .report import Report, cells_short, gap_lines

if TYPE_CHECKING:
    from .store import Store

DISCUSSION_PLACEHOLDER = (
    "_No discussion yet: write it in `{name}` next to this file (where ACOSRA_R is or is not the best, "
    "and how the ranking compares with the paper's); it is pulled in here when the document is rendered._"
)
#: Name of the provenance file the report command reads beside the store.
PROVENANCE_NAME = "provenance.toml"
#: Folder beside the document that holds the figures it shows (committed, so the links work in the repository).
FIGURE_DIR = "reproduction"
#: Width in pixels of the committed figures (downscaled from the report's, to keep the repository small).
FIGURE_WIDTH = 900


@dataclass
class RunMetadata:
    """What the records cannot tell: the commands run, the machine, when, the store's file, the base seed."""

    commands: list[str] = field(default_factory=list)
    machine: str | None = None  # default: this machine (describe_machine)
    wall_time_s: float | None = None  # wall-clock time of the whole grid, when known (else from the store's times)
    base_seed: int | None = None  # default: the runs' own
    notes: list[str] = field(default_factory=list)
    made_on: str | None = None  # e.g. "2026-12-14/15 on a 2-core machine shared with other work"
    store: str | None = None  # where the committed store is and how to unpack it


class _Provenance(BaseModel):
    model_config = ConfigDict(extra="forbid")
    commands: list[str] = []
    machine: str | None = None
    made_on: str | None = None
    store: str | None = None
    notes: list[str] = []


def read_provenance(path: str | Path) -> RunMetadata:
    """The metadata of a committed provenance file (TOML: commands, machine, made_on, store, notes)."""
    raw = validate(_Provenance, read_toml(path, StudyConfigError, "provenance"), StudyConfigError, str(path))
    return RunMetadata(
        commands=list(raw.commands), machine=raw.machine, made_on=raw.made_on, store=raw.store, notes=list(raw.notes)
    )


def describe_machine() -> str:
    """CPU, core count, OS, Python and numpy of this machine, one line."""
    cpu = platform.processor() or platform.machine()
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def _num(value: float, digits: int = 0) -> str:
    """A number as the discussion writes it: thousands separated by commas."""
    return f"{value:,.{digits}f}"


def _and(items: Sequence[object]) -> str:
    """'1', '1 and 2', '1, 2 and 3'; 'none' for nothing."""
    words = [str(i) for i in items]
    if not words:
        return "none"
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


@dataclass(frozen=True)
class BestCount:
    """In how many rows of one waypoint count a label has the best mean among the paper's algorithms."""

    label: str
    waypoints: int
    best: int
    starred: int  # best and significantly different from every other (the * rule)
    rows: int
    wins: tuple[tb.Row, ...] = ()  # the rows where it is best


def paper_best_counts() -> dict[int, int]:
    """Rows of the paper's Table 6 where ACOSRA_R has the lowest mean, per waypoint count."""
    out: dict[int, int] = {}
    for n in (10, 20, 30):
        count = 0
        for case in range(1, 10):
            means = {a: paper_data.table6()[(n, case, a)].mean for a in paper_data.TABLE6_ALGORITHMS}
            count += min(means, key=lambda a: means[a]) == "acosrar"
        out[n] = count
    return out


def best_counts(cells: tb.Cells, algorithm: str = "acosrar", *, paper_rivals_only: bool = True) -> list[BestCount]:
    """For each label of ``algorithm``: its wins per waypoint count against the other algorithms' standard labels.

    Each variant (e.g. the code profile) is judged as if it were the only ACOSRA_R in the table. The
    rivals are the paper's other seven algorithms, or with ``paper_rivals_only=False`` every other
    algorithm of the store (the modern baselines CMA-ES and L-SHADE too).
    """
    paper_algorithms = set(paper_data.TABLE6_ALGORITHMS)
    rivals = [
        lb
        for lb in cells.labels
        if cells.algorithm[lb] != algorithm
        and cells.is_primary(lb)
        and (not paper_rivals_only or cells.algorithm[lb] in paper_algorithms)
    ]
    out = []
    for focus in (lb for lb in cells.labels if cells.algorithm[lb] == algorithm):
        for n in cells.dims:
            best = starred = rows = 0
            wins: list[tb.Row] = []
            for row in cells.rows:
                costs = {lb: c for lb in [focus, *rivals] if (c := cells.costs(lb, n, row)).size}
                if focus not in costs or len(costs) < 2:
                    continue
                verdict = st.row_verdict(costs)
                rows += 1
                best += verdict.best == focus
                starred += verdict.best == focus and verdict.best_differs_from_all
                if verdict.best == focus:
                    wins.append(row)
            out.append(BestCount(focus, n, best, starred, rows, tuple(wins)))
    return out


def headline(report: Report) -> list[str]:
    """The result in a few sentences: how often each ACOSRA_R variant is best, and the paper's count."""
    grid = report.cells.get(tb.GRID)
    if grid is None:
        return ["No Table 6 runs in the store yet."]
    paper = paper_best_counts()
    lines = []
    extra = {lb for lb in grid.labels if grid.algorithm[lb] not in paper_data.TABLE6_ALGORITHMS}
    with_all = {(c.label, c.waypoints): c for c in best_counts(grid, paper_rivals_only=False)}
    for c in best_counts(grid):
        if c.rows == 0:
            continue
        ref = f" (the paper: {paper[c.waypoints]} of 9)" if c.waypoints in paper else ""
        text = (
            f"- {c.label}, {c.waypoints} waypoints: best mean among the paper's algorithms in {c.best} of {c.rows} "
            f"cases{ref}, significantly best (the * rule) in {c.starred}"
        )
        also = with_all.get((c.label, c.waypoints))
        if extra and also is not None and also.rows:
            text += f"; with the modern baselines as rivals too, best in {also.best} of {also.rows}"
        lines.append(text + ".")
    return lines or ["No ACOSRA_R runs in the Table 6 study."]


# --- what the store says about how it was made --------------------------------------------------------------


def report_runs(report: Report) -> list[RunRecord]:
    """Every run of the report's studies once (studies share runs: the ablation's ACO_R is Table 6's)."""
    runs = {r.run_id: r for cells in report.cells.values() for group in cells.groups.values() for r in group}
    return list(runs.values())


def _study_runs(cells: tb.Cells) -> list[RunRecord]:
    return [r for group in cells.groups.values() for r in group]


def base_seeds(runs: Sequence[RunRecord]) -> list[int]:
    """The base seeds of the runs' generators (``SeedSequence([base_seed, run_index])``)."""
    return sorted({int(r.config.get("seeding", {}).get("base_seed", r.seed)) for r in runs})


def budget_text(pop_size: int, budget: int) -> str:
    """How a budget comes from the population: '100500 = 500 × (1 + 200)', the initial population plus iterations."""
    iterations, rest = divmod(budget, pop_size) if pop_size else (0, budget)
    if rest or iterations < 2:
        return f"{budget} evaluations (population {pop_size})"
    return f"{budget} = {pop_size} × (1 + {iterations - 1})"


@dataclass(frozen=True)
class GridTime:
    """When the runs of a store ran: first start to last finish, and how long at least one run was in progress."""

    first_start: datetime
    last_finish: datetime
    busy_s: float
    #: (start, end) of each stretch of work, split where no run was in progress for over SESSION_GAP_S
    sessions: tuple[tuple[datetime, datetime], ...] = ()

    @property
    def span_s(self) -> float:
        """Seconds from the first run's start to the last run's end."""
        return (self.last_finish - self.first_start).total_seconds()


#: An idle stretch longer than this separates two sessions of a store's runs (a column added days later).
SESSION_GAP_S = 6 * 3600.0


def grid_time(runs: Sequence[RunRecord], finished: Mapping[str, datetime]) -> GridTime | None:
    """The grid's wall time from the runs' finish times less their optimiser times (None without times)."""
    spans = sorted(
        (finished[r.run_id].timestamp() - r.wall_time_s, finished[r.run_id].timestamp())
        for r in runs
        if r.run_id in finished
    )
    if not spans:
        return None
    busy, (lo, hi) = 0.0, spans[0]
    sessions, (s_lo, s_hi) = [], spans[0]
    for a, b in spans[1:]:  # the union of the intervals: idle gaps (a pause, a rerun later) are not counted
        if a > hi:
            busy, lo, hi = busy + hi - lo, a, b
        else:
            hi = max(hi, b)
        if a > s_hi + SESSION_GAP_S:
            sessions.append((s_lo, s_hi))
            s_lo, s_hi = a, b
        else:
            s_hi = max(s_hi, b)
    busy += hi - lo
    sessions.append((s_lo, s_hi))
    first = min(spans)[0]
    last = max(b for _, b in spans)
    tz = next(iter(finished.values())).tzinfo
    return GridTime(
        datetime.fromtimestamp(first, tz),
        datetime.fromtimestamp(last, tz),
        busy,
        tuple((datetime.fromtimestamp(a, tz), datetime.fromtimestamp(b, tz)) for a, b in sessions),
    )


def _studies_table(report: Report) -> tb.Table:
    rows = []
    for study, cells in report.cells.items():
        runs = _study_runs(cells)
        rows.append(
            [
                study,
                f"{len(runs)}",
                ", ".join(cells.labels),
                ", ".join(map(str, cells.dims)),
                ", ".join(tb.row_text(r) for r in cells.rows),
                ", ".join(sorted({f"{r.pop_size}" for r in runs})),
                ", ".join(sorted({f"{r.budget}" for r in runs})),
                ", ".join(sorted({r.profile for r in runs})),
                f"{min(r.run_index for r in runs)}–{max(r.run_index for r in runs)}",
                ", ".join(sorted({r.version for r in runs if r.version})),
            ]
        )
    return tb.Table(
        "studies",
        "The studies in the store.",
        [
            "study",
            "runs",
            "labels",
            "waypoints",
            "cases",
            "population",
            "evaluations",
            "profiles",
            "run index",
            "version",
        ],
        rows,
    )


def made_lines(
    report: Report, meta: RunMetadata, grid: GridTime | None, superseded: Sequence[RunRecord] = ()
) -> list[str]:
    """The bullets of 'How these numbers were made': seeds, budgets, machine, times, notes."""
    runs = report_runs(report)
    no_start = {r.run_id for r in report.no_start}
    finished = [r for r in runs if r.run_id not in no_start]
    listed = sum(len(_study_runs(c)) for c in report.cells.values())
    seeds = [meta.base_seed] if meta.base_seed is not None else base_seeds(runs)
    seed_text = f"base seed {', '.join(map(str, seeds))}" if seeds else "base seed"
    lines = [
        f"- Seeds: numpy.random.SeedSequence({seed_text}, run index); every algorithm of a cell starts "
        "from the same seed of each run index."
    ]
    tables = {tb.GRID: "Table 6", tb.ABLATION: "Tables 2–3", tb.TUNING: "Table 4", tb.TIME: "Table 7"}
    used: dict[tuple[int, int], list[str]] = {}
    for study, cells in report.cells.items():
        for pb in sorted({(r.pop_size, r.budget) for r in _study_runs(cells) if r.run_id not in no_start}):
            used.setdefault(pb, []).append(tables.get(study, study))
    if used:
        lines.append(
            "- Budgets: "
            + "; ".join(f"{budget_text(p, b)} evaluations ({', '.join(used[(p, b)])})" for p, b in sorted(used))
            + ". A population of p evaluated once at the start and then in each of k iterations spends p × (1 + k)."
        )
    lines.append(f"- Machine: {meta.machine or describe_machine()}.")
    if meta.made_on:
        lines.append(f"- Made on {meta.made_on}.")
    if meta.wall_time_s is not None:
        lines.append(f"- Wall time of the grid: {_hours(meta.wall_time_s)}.")
    elif grid is not None:
        if len(grid.sessions) > 1:
            when = "; ".join(
                f"{a:%Y-%m-%d %H:%M} to {b:%Y-%m-%d %H:%M} ({_hours((b - a).total_seconds())})"
                for a, b in grid.sessions
            )
            lines.append(
                f"- Wall time of the grid (from the store's finish times): the runs ran in {len(grid.sessions)} "
                f"sessions, {when} UTC; at least one run was in progress during {_hours(grid.busy_s)} of them."
            )
        else:
            lines.append(
                f"- Wall time of the grid (from the store's finish times): the runs ran from "
                f"{grid.first_start:%Y-%m-%d %H:%M} to {grid.last_finish:%Y-%m-%d %H:%M} UTC "
                f"({_hours(grid.span_s)}); at least one run was in progress during {_hours(grid.busy_s)} of it."
            )
    shared = listed - len(runs)
    text = (
        f"- Optimiser time summed over the {len(finished)} distinct finished runs: "
        f"{_hours(sum(r.wall_time_s for r in finished))}"
    )
    if shared:
        text += f" (the studies list {listed} runs; {shared} are shared between studies and counted once here)"
    lines.append(text + ".")
    if no_start:
        lines.append(
            f"- {len(no_start)} runs found no feasible initial path (the scenario's search space under their "
            "encoding): they are infeasible runs of their cells (cost inf, no optimiser time), not missing ones."
        )
    lines += [f"- {note}" for note in meta.notes]
    if meta.store:
        lines.append(f"- The store is {meta.store}.")
    if superseded:
        kinds: dict[str, int] = {}
        for r in superseded:
            kinds[paper_data.paper_name(r.algorithm)] = kinds.get(paper_data.paper_name(r.algorithm), 0) + 1
        lines.append(
            f"- The store also keeps {len(superseded)} superseded runs of older settings, which the tables ignore ("
            + ", ".join(f"{name}: {k}" for name, k in sorted(kinds.items()))
            + ")."
        )
    return lines


# --- the figures the document shows --------------------------------------------------------------------------


@dataclass(frozen=True)
class DocFigure:
    """A figure of the report that the document shows, from a committed copy beside it."""

    name: str  # the report's figure name (Report.figures)
    stem: str  # its file stem under figures/
    caption: str
    shown: Callable[[Report], bool]


def _has(study: str, n: int, row: tb.Row | None = None) -> Callable[[Report], bool]:
    def shown(report: Report) -> bool:
        cells = report.cells.get(study)
        return cells is not None and n in cells.dims and (row is None or row in cells.rows)

    return shown


def _has_history(study: str, n: int) -> Callable[[Report], bool]:
    def shown(report: Report) -> bool:
        cells = report.cells.get(study)
        return (
            cells is not None
            and n in cells.dims
            and any(st.histories(cells.runs(lb, n, row)) is not None for lb in cells.labels for row in cells.rows)
        )

    return shown


def _has_friedman(study: str, n: int) -> Callable[[Report], bool]:
    def shown(report: Report) -> bool:
        cells = report.cells.get(study)
        return cells is not None and tb.friedman_results(cells).get(n) is not None

    return shown


#: The document's figures; the rest stay in the report folder. Whether one shows depends on the store only.
DOC_FIGURES: tuple[DocFigure, ...] = (
    *(
        DocFigure(f"cd_table6_n{n}", f"cd_table6_n{n}", f"Critical-difference diagram, Table 6, {n} waypoints.", s)
        for n, s in ((n, _has_friedman(tb.GRID, n)) for n in (10, 20, 30))
    ),
    DocFigure(
        "boxplot_table6_n30", "boxplot_table6_n30", "Costs of Table 6's runs at 30 waypoints.", _has(tb.GRID, 30)
    ),
    DocFigure(
        "fig8_convergence_table6_n30",
        "fig8_convergence_table6_n30",
        "Fig. 8: median best-so-far (IQR band) at 30 waypoints.",
        _has_history(tb.GRID, 30),
    ),
    DocFigure("boxplot_table2_n10", "boxplot_table2_n10", "Costs of the ablation (Table 2).", _has(tb.ABLATION, 10)),
    DocFigure(
        "fig9_10_case6_n10",
        "fig10_top_case6_n10",
        "Fig. 10: the best path of each algorithm, case 6, 10 waypoints, from above.",
        _has(tb.GRID, 10, 6),
    ),
)


def _figure_lines(report: Report) -> list[str]:
    return [f"![{f.caption}]({FIGURE_DIR}/{f.stem}.png)" for f in DOC_FIGURES if f.shown(report)]


def copy_figures(report: Report, doc_dir: Path, width: int = FIGURE_WIDTH) -> list[Path]:
    """Copy the document's figures that the report drew beside the document, downscaled to ``width`` pixels."""
    from PIL import Image

    out = []
    for f in DOC_FIGURES:
        png = next((p for p in report.figures.get(f.name, []) if p.name == f"{f.stem}.png"), None)
        if png is None or not f.shown(report):
            continue
        target = doc_dir / FIGURE_DIR / png.name
        target.parent.mkdir(parents=True, exist_ok=True)
        with Image.open(png) as im:
            if im.width <= width:
                shutil.copyfile(png, target)
            else:
                small = im.convert("RGB").resize((width, round(im.height * width / im.width)), Image.Resampling.LANCZOS)
                small.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(target, optimize=True)
        out.append(target)
    return out


# --- the discussion's numbers ---------------------------------------------------------------------------------

_FIELD = re.compile(r"\{\{([^{}]*)\}\}")


class Facts:
    """The numbers the discussion cites, computed from the report: ``{{name|arg|...}}`` renders ``name(*args)``.

    Studies are named as in tables (``table6``, ``table2``); labels as the table columns; rows by case.
    """

    STUDIES: ClassVar[dict[str, str]] = {
        "table6": tb.GRID,
        "table2": tb.ABLATION,
        "table4": tb.TUNING,
        "table7": tb.TIME,
    }

    def __init__(
        self,
        report: Report,
        superseded: Sequence[RunRecord] = (),
        finished: Mapping[str, datetime] | None = None,
    ) -> None:
        self.report = report
        self.superseded = list(superseded)
        self.finished = dict(finished or {})

    def render(self, text: str) -> str:
        """``text`` with every field replaced; an unknown fact or a bad argument is an error naming the field."""

        def value(match: re.Match[str]) -> str:
            name, *args = [a.strip() for a in match.group(1).split("|")]
            fn = getattr(self, f"fact_{name}", None)
            if fn is None:
                raise StudyConfigError(f"discussion field {match.group(0)}: no fact named {name!r}")
            try:
                return str(fn(*args))
            except (KeyError, ValueError, TypeError, IndexError) as exc:
                raise StudyConfigError(f"discussion field {match.group(0)}: {exc}") from None

        return _FIELD.sub(value, text)

    # helpers

    def _cells(self, study: str) -> tb.Cells:
        cells = self.report.cells.get(self.STUDIES.get(study, study))
        if cells is None:
            raise KeyError(f"the store has no {study} study")
        return cells

    def _costs(self, study: str, label: str, n: str, case: str) -> np.ndarray:
        cells = self._cells(study)
        if label not in cells.labels:
            raise KeyError(f"no label {label!r} in {study}")
        c = cells.costs(label, int(n), int(case))
        if not c.size:
            raise ValueError(f"no runs of {label} at n = {n}, case {case}")
        return c

    def _label(self, cells: tb.Cells, label: str) -> str:
        if label not in cells.labels:
            raise KeyError(f"no label {label!r}")
        return label

    # cell statistics

    def fact_mean(self, study: str, label: str, n: str, case: str) -> str:
        """Mean over the feasible runs of a cell."""
        return _num(st.summarise(self._costs(study, label, n, case)).mean)

    def fact_median(self, study: str, label: str, n: str, case: str) -> str:
        """Median over all runs of a cell."""
        return _num(st.summarise(self._costs(study, label, n, case)).median)

    def fact_feasible(self, study: str, label: str, n: str, case: str) -> str:
        """Feasible runs of a cell over its runs, 'k/m'."""
        s = st.summarise(self._costs(study, label, n, case))
        return f"{s.feasible}/{s.runs}"

    def fact_p(self, study: str, a: str, b: str, n: str, case: str) -> str:
        """Two-sided rank-sum p-value of B against A in one row."""
        test = st.rank_sum(self._costs(study, a, n, case), self._costs(study, b, n, case))
        assert test is not None
        return f"{test.p_value:.3f}" if test.p_value >= 1e-3 else f"{test.p_value:.1e}"

    def fact_a12(self, study: str, a: str, b: str, n: str, case: str) -> str:
        """Vargha-Delaney A: the chance that a run of A costs less than one of B."""
        return f"{st.vargha_delaney(self._costs(study, a, n, case), self._costs(study, b, n, case)):.2f}"

    def fact_above(self, study: str, label: str, n: str, case: str, threshold: str) -> str:
        """How many runs of a cell end above a cost, and their range: '6 of 30 runs (5,620–5,750)'."""
        c = self._costs(study, label, n, case)
        hi = c[c > float(threshold)]
        rng = f" ({_num(float(hi.min()))}–{_num(float(hi.max()))})" if hi.size else ""
        return f"{hi.size} of {c.size} runs{rng}"

    def fact_paper(self, label: str, n: str, case: str) -> str:
        """The paper's Table 6 mean of a cell."""
        cells = self._cells("table6")
        return _num(paper_data.table6()[(int(n), int(case), cells.algorithm[self._label(cells, label)])].mean)

    # Table 6 over the cases

    def fact_best(self, label: str, n: str, rivals: str = "paper") -> str:
        """Cases where an ACOSRA_R label has the best mean (rivals: 'paper' or 'all')."""
        return str(self._count(label, n, rivals).best)

    def fact_starred(self, label: str, n: str) -> str:
        """Cases where an ACOSRA_R label is best and significantly different from every paper rival."""
        return str(self._count(label, n, "paper").starred)

    def fact_paper_best(self, n: str) -> str:
        """Cases where the paper's ACOSRA_R has the best mean."""
        return str(paper_best_counts()[int(n)])

    def _count(self, label: str, n: str, rivals: str) -> BestCount:
        if rivals not in ("paper", "all"):
            raise ValueError("rivals is 'paper' or 'all'")
        grid = self._cells("table6")
        counts = best_counts(grid, grid.algorithm[self._label(grid, label)], paper_rivals_only=rivals == "paper")
        return next(c for c in counts if c.label == label and c.waypoints == int(n))

    def fact_wins(self, label: str, n: str) -> str:
        """The cases where a label (one of the paper's algorithms) has the best mean among the paper's."""
        grid = self._cells("table6")
        paper_labels = [grid.primary[a] for a in paper_data.TABLE6_ALGORITHMS if a in grid.primary]
        self._label(grid, label)
        wins = []
        for row in grid.rows:
            costs = {lb: c for lb in paper_labels if (c := grid.costs(lb, int(n), row)).size}
            if costs and st.row_verdict(costs).best == label:
                wins.append(row)
        return _and(wins)

    def _friedman(self, n: str) -> st.Friedman:
        res = tb.friedman_results(self._cells("table6")).get(int(n))
        if res is None:
            raise ValueError(f"no Friedman test at n = {n}")
        return res

    def fact_rank(self, label: str, n: str) -> str:
        """Friedman mean rank of a label among every label of Table 6."""
        res = self._friedman(n)
        return f"{res.mean_ranks[res.labels.index(label)]:.2f}"

    def fact_place(self, label: str, n: str) -> str:
        """A label's place by Friedman mean rank among the paper's algorithms: 'first', 'second', ..."""
        res = self._friedman(n)
        grid = self._cells("table6")
        ranks = {lb: res.mean_ranks[res.labels.index(lb)] for lb in res.labels}
        paper = [grid.primary[a] for a in paper_data.TABLE6_ALGORITHMS if a in grid.primary]
        place = sorted(paper, key=lambda lb: ranks[lb]).index(label)
        return ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth")[place]

    def _against_paper(self, label: str) -> list[tuple[float, float]]:
        grid = self._cells("table6")
        alg = grid.algorithm[self._label(grid, label)]
        out = []
        for n in grid.dims:
            for row in grid.rows:
                pub = paper_data.table6().get((n, row, alg)) if isinstance(row, int) else None
                ours = st.summarise(grid.costs(label, n, row))
                if pub is not None and ours.feasible:
                    out.append((ours.mean, pub.mean))
        return out

    def fact_below_paper(self, label: str) -> str:
        """In how many Table 6 cells our mean is below the published one: '23 of 27'."""
        pairs = self._against_paper(label)
        return f"{sum(ours < pub for ours, pub in pairs)} of {len(pairs)}"

    def fact_gain(self, label: str) -> str:
        """Mean over Table 6's cells of how much lower our mean is than the published one, in %."""
        pairs = self._against_paper(label)
        return f"{100.0 * float(np.mean([(pub - ours) / pub for ours, pub in pairs])):.1f} %"

    # the ablation (Table 3)

    def fact_table3(self, label: str, mark: str, source: str = "ours") -> str:
        """In how many cases Table 3 marks 'ACO_R vs label' with ``mark`` (s*, i*, or - for no difference)."""
        cells = self._cells("table2")
        mark = paper_data.NO_DIFFERENCE if mark in ("-", "–") else mark
        if source == "paper":
            alg = cells.algorithm[self._label(cells, label)]
            marks = [paper_data.table3().get((int(row), alg)) for row in cells.rows if isinstance(row, int)]
        else:
            marks = [st.mark_from(c.test) for c in tb.table3_comparisons(cells) if c.b == label and c.n == 10]
        return f"{sum(m == mark for m in marks)} of {len(marks)}"

    # Table 4 and Table 7

    def fact_tuning_range(self, source: str = "ours") -> str:
        """The range of Table 4's means: 'lowest–highest'."""
        if source == "paper":
            means = [c.mean for c in paper_data.table4().values()]
        else:
            cells = self._cells("table4")
            means = [st.summarise(cells.costs(lb, n, row)).mean for lb, n, row in cells.groups]
        return f"{_num(min(means))}–{_num(max(means))}"

    def fact_time_ratio(self, a: str, b: str, source: str = "ours") -> str:
        """The range over waypoint counts of Table 7's time of A over B (means over the cases): 'lo–hi'."""
        cells = self._cells("table7")
        ratios = []
        for n in cells.dims:
            if source == "paper":
                alg_a, alg_b = (cells.algorithm[self._label(cells, x)] for x in (a, b))
                t7 = paper_data.table7()
                cases = [int(row) for row in cells.rows]
                ta = np.mean([t7[(n, case, alg_a)] for case in cases])
                tb_ = np.mean([t7[(n, case, alg_b)] for case in cases])
            else:
                ta, tb_ = (
                    np.mean([np.mean([r.wall_time_s for r in cells.runs(x, n, row)]) for row in cells.rows])
                    for x in (a, b)
                )
            ratios.append(float(ta / tb_))
        return f"{min(ratios):.2f}–{max(ratios):.2f}"

    def fact_runs_per_cell(self, study: str) -> str:
        """The runs of a complete cell of a study."""
        return str(self._cells(study).expected)

    def fact_window(self, study: str) -> str:
        """When a study's runs ran (UTC, from the store's finish times): '2026-12-15 07:15–07:16 UTC'."""
        span = grid_time(_study_runs(self._cells(study)), self.finished)
        if span is None:
            raise ValueError("the store has no finish times")
        return f"{span.first_start:%Y-%m-%d %H:%M}–{span.last_finish:%H:%M} UTC"

    def fact_beside(self, study: str) -> str:
        """How many runs of the other studies finished while a study ran (it shared the machine with them)."""
        own = _study_runs(self._cells(study))
        span = grid_time(own, self.finished)
        if span is None:
            raise ValueError("the store has no finish times")
        ids = {r.run_id for r in own}
        others = {r.run_id for r in report_runs(self.report)} - ids
        return str(
            sum(
                1
                for rid in others
                if rid in self.finished and span.first_start <= self.finished[rid] <= span.last_finish
            )
        )

    # the choice of the Lévy generator

    def _old_default(self, n: str, key: str) -> tuple[tb.Cells, str, list[RunRecord]]:
        """Table 6's runs, ACOSRA_R's label, and the superseded ACOSRA_R runs that differ from it in ``key``."""
        grid = self._cells("table6")
        current = grid.primary["acosrar"]
        ref = grid.runs(current, int(n), grid.rows[0])
        now = {str(r.params.get(key)) for r in ref}
        settings = {(r.budget, r.pop_size) for r in ref}
        old = [
            r
            for r in self.superseded
            if r.algorithm == "acosrar"
            and r.profile == "paper"
            and not r.encoding
            and r.waypoints == int(n)
            and (r.budget, r.pop_size) in settings
            and str(r.params.get(key)) not in now
        ]
        if not old:
            raise ValueError(f"the store keeps no superseded ACOSRA_R runs at n = {n}")
        return grid, current, old

    def fact_old_default_best(self, n: str, key: str = "levy") -> str:
        """Cases where the superseded ACOSRA_R runs (the ``key`` the factor study changed) would have the best mean.

        The store keeps the runs of ACOSRA_R's former default; each replaces the current run of its cell.
        """
        grid, current, old = self._old_default(n, key)
        runs = [r for (lb, m, _), g in grid.groups.items() if m == int(n) and lb != current for r in g]
        runs += [_relabel(r, current) for r in old]
        counts = best_counts(tb.Cells.of(runs, grid.expected))
        return str(next(c for c in counts if c.label == current and c.waypoints == int(n)).best)

    def fact_old_above(self, n: str, case: str, threshold: str, key: str = "levy") -> str:
        """How many superseded ACOSRA_R runs of a case end above a cost: '22 of 30'."""
        _, _, old = self._old_default(n, key)
        c = st.costs_of([r for r in old if r.case == int(case)])
        return f"{int(np.sum(c > float(threshold)))} of {c.size}"

    def fact_count_above(self, study: str, label: str, n: str, case: str, threshold: str) -> str:
        """How many runs of a cell end above a cost: '3 of 30'."""
        c = self._costs(study, label, n, case)
        return f"{int(np.sum(c > float(threshold)))} of {c.size}"

    def fact_old_default(self, key: str = "levy") -> str:
        """The value of ``key`` in the superseded ACOSRA_R runs."""
        values = sorted({str(r.params.get(key)) for r in self.superseded if r.algorithm == "acosrar"})
        if not values:
            raise ValueError("the store keeps no superseded ACOSRA_R runs")
        return _and(values)


def _relabel(record: RunRecord, label: str) -> RunRecord:
    return replace(record, label=label, experiment=tb.GRID)


# --- the document ---------------------------------------------------------------------------------------------


def effect_table(cells: tb.Cells, name: str, title: str, algorithm: str = "acosrar") -> tb.Table | None:
    """Vargha-Delaney A of ``algorithm``'s primary label against every other primary label, per row."""
    focus = cells.primary.get(algorithm)
    if focus is None:
        return None
    rivals = [lb for lb in cells.labels if lb != focus and cells.is_primary(lb)]
    rows = []
    for n, row in cells.keys():
        mine = cells.costs(focus, n, row)
        line = [f"{n}", tb.row_text(row)]
        for lb in rivals:
            other = cells.costs(lb, n, row)
            line.append(tb.MISSING if not (mine.size and other.size) else f"{st.vargha_delaney(mine, other):.2f}")
        rows.append(line)
    return tb.Table(
        name,
        title,
        ["n", "case", *[f"vs {lb}" for lb in rivals]],
        rows,
        notes=[
            f"Vargha–Delaney A: the chance that a run of {focus} costs less than a run of the column's algorithm "
            "(ties count half; an infeasible run is the worst). 0.5 is no effect; 0.56, 0.64 and 0.71 (or 0.44, "
            f"0.36 and 0.29) are the conventional small, medium and large effects for (against) {focus}."
        ],
    )


def render_reproduction(
    report: Report,
    meta: RunMetadata,
    *,
    discussion: str | None = None,
    discussion_name: str = "reproduction_discussion.md",
    appendix: Sequence[str] = (),
    grid: GridTime | None = None,
    superseded: Sequence[RunRecord] = (),
    finished: Mapping[str, datetime] | None = None,
) -> str:
    """The Markdown of docs/reproduction.md; the figures are linked in ``FIGURE_DIR`` beside the document."""
    lines = [
        "# Reproducing the paper",
        "",
        "<!-- Generated by uavplan.study.reproduction from the results store: do not edit by hand. "
        f"The discussion lives in {discussion_name}. -->",
        "",
        "## Headline",
        "",
        *headline(report),
        "",
        "## How these numbers were made",
        "",
    ]
    if meta.commands:
        lines += ["```", *meta.commands, "```", ""]
    lines += [_studies_table(report).to_markdown(), ""]
    lines += [*made_lines(report, meta, grid, superseded), ""]
    if report.gaps:
        lines += ["## Missing runs", "", f"{cells_short(len(report.gaps))}:", ""]
        lines += [*gap_lines(report.gaps), ""]
    lines += ["## Tables beside the paper's", ""]
    for name in ("table2_vs_paper", "table3_vs_paper", "table4_vs_paper", "table6_vs_paper", "table7_vs_paper"):
        if name in report.tables:
            lines += [report.tables[name].to_markdown(), ""]
    lines += ["## Medians, effect sizes, ranks and feasible runs", ""]
    for name in ("stats_median_table6", "stats_median_table2"):
        if name in report.tables:
            lines += [report.tables[name].to_markdown(), ""]
    for study, tag, what in ((tb.GRID, "table6", "Table 6"), (tb.ABLATION, "table2", "Table 2")):
        cells = report.cells.get(study)
        effect = effect_table(cells, f"effect_{tag}", f"Effect size of ACOSRA_R, {what}.") if cells else None
        if effect is not None:
            lines += [effect.to_markdown(), ""]
    for name in ("stats_friedman_table6", "stats_feasible_table6"):
        if name in report.tables:
            lines += [report.tables[name].to_markdown(), ""]
    lines.append(
        "Every other table (Holm-corrected tests, evaluations to within 1 % of the best, gaps to the best-known "
        "costs) is in the report folder as Markdown, CSV and LaTeX."
    )
    lines.append("")
    figures = _figure_lines(report)
    if figures:
        lines += ["## Figures", "", *figures, "", "The other figures are in the report folder (`figures/`).", ""]
    text = discussion or DISCUSSION_PLACEHOLDER.format(name=discussion_name)
    lines += ["## Discussion", "", Facts(report, superseded, finished).render(text).strip(), ""]
    for extra in appendix:
        lines += [extra.strip(), ""]
    return "\n".join(lines).rstrip() + "\n"


def write_reproduction(
    report: Report,
    doc_path: str | Path,
    meta: RunMetadata | None = None,
    *,
    discussion_path: str | Path | None = None,
    appendix_paths: Sequence[str | Path] = (),
    store: Store | None = None,
) -> Path:
    """Write docs/reproduction.md from a report, pulling in the hand-written discussion if it exists.

    ``discussion_path`` defaults to ``reproduction_discussion.md`` beside the document; ``store`` (the
    report's) gives the grid's times and the superseded runs the discussion may cite. The figures the
    document shows that the report drew are copied beside it; the text never depends on them.
    """
    doc = Path(doc_path)
    disc = Path(discussion_path) if discussion_path is not None else doc.with_name("reproduction_discussion.md")
    finished = store.finish_times() if store is not None else {}
    grid = grid_time(report_runs(report), finished) if finished else None
    text = render_reproduction(
        report,
        meta or RunMetadata(),
        discussion=disc.read_text(encoding="utf-8") if disc.is_file() else None,
        discussion_name=disc.name,
        appendix=[Path(p).read_text(encoding="utf-8") for p in appendix_paths if Path(p).is_file()],
        grid=grid,
        superseded=store.superseded() if store is not None else (),
        finished=finished,
    )
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text, encoding="utf-8")
    copy_figures(report, doc.parent)
    return doc


def provenance_beside(store_path: str | Path) -> Path:
    """Where the report command looks for a store's provenance: ``provenance.toml`` in the store's folder."""
    return Path(store_path).with_name(PROVENANCE_NAME)
