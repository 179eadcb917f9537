"""The paper's tables from run records (ours, and ours beside the published values), as Markdown, CSV and LaTeX.

Every builder takes a :class:`Cells` (runs grouped by label, waypoint count and case) and returns
:class:`Table` objects; the report writes them. A cell with fewer runs than expected says so, a
missing cell is a dash, and :func:`gaps` lists both.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import paper_data
from . import stats as st
from .records import HISTORY_POINTS, RunRecord

Row = int | str  # a paper case number, or a scenario reference for other scenarios
MISSING = "—"

#: Experiment names of the shipped study configs.
GRID, ABLATION, TUNING, TIME = "paper_grid", "paper_ablation", "paper_tuning", "paper_time"
#: Column order: the paper's algorithms, then the ablations, then the rest.
_ORDER = (*paper_data.TABLE6_ALGORITHMS, "acor-s", "acor-r", "acor-a", "cmaes", "de", "avoa", "auto")

MARK_RULE = (
    "Bold: the lowest mean of the row (most feasible runs first). `*` on the bold entry: it differs "
    "significantly (Wilcoxon rank-sum, 5 %) from every other entry of the row; `*` on another entry: "
    "it differs significantly from the bold one (the paper's tables mark only these)."
)
MEAN_RULE = (
    "Mean ± sample std over the feasible runs; `(k/n feasible)` when some runs found no feasible path "
    "(cost inf; ranked worst in every test); `[n=k]` when a cell has fewer runs than expected."
)


@dataclass
class Table:
    """A rendered table: column names, text rows, bold cells and notes."""

    name: str  # file stem
    title: str
    columns: list[str]
    rows: list[list[str]]
    bold: set[tuple[int, int]] = field(default_factory=set)
    notes: list[str] = field(default_factory=list)

    def to_markdown(self) -> str:
        """GitHub Markdown with the title above and the notes below."""

        def cell(i: int, j: int, text: str) -> str:
            text = text.replace("|", "\\|")
            return f"**{text}**" if (i, j) in self.bold and text not in ("", MISSING) else text

        lines = [f"**{self.title}**", "", "| " + " | ".join(self.columns) + " |"]
        lines.append("|" + "|".join("---" for _ in self.columns) + "|")
        lines += ["| " + " | ".join(cell(i, j, t) for j, t in enumerate(row)) + " |" for i, row in enumerate(self.rows)]
        if self.notes:
            lines += ["", *self.notes]
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """The cells as displayed (bold as a ``**`` prefix-free text; see the Markdown for emphasis)."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(self.rows)
        return buf.getvalue()

    def to_latex(self) -> str:
        """A booktabs ``table`` with ``\\textbf`` for bold cells."""

        def cell(i: int, j: int, text: str) -> str:
            t = latex_escape(text)
            return f"\\textbf{{{t}}}" if (i, j) in self.bold and text not in ("", MISSING) else t

        out = [
            "\\begin{table}[htbp]",
            "\\centering",
            f"\\caption{{{latex_escape(self.title)}}}",
            "\\begin{tabular}{" + "l" * len(self.columns) + "}",
            "\\toprule",
            " & ".join(latex_escape(c) for c in self.columns) + " \\\\",
            "\\midrule",
        ]
        out += [" & ".join(cell(i, j, t) for j, t in enumerate(row)) + " \\\\" for i, row in enumerate(self.rows)]
        out += ["\\bottomrule", "\\end{tabular}", "\\end{table}"]
        return "\n".join(out) + "\n"


def latex_escape(text: str) -> str:
    """Text safe in a LaTeX table cell (±, – and the special characters)."""
    repl = {
        "\\": "\\textbackslash{}",
        "&": "\\&",
        "%": "\\%",
        "$": "\\$",
        "#": "\\#",
        "_": "\\_",
        "{": "\\{",
        "}": "\\}",
        "~": "\\textasciitilde{}",
        "^": "\\textasciicircum{}",
        "±": "$\\pm$",
        "–": "--",
        "—": "---",
        "μ": "$\\mu$",
        "λ": "$\\lambda$",
        "≤": "$\\le$",
        "χ": "$\\chi$",
        "²": "$^2$",
    }
    return "".join(repl.get(ch, ch) for ch in text)


def row_of(record: RunRecord) -> Row:
    """The table row of a run: its paper case, or its scenario for other scenarios."""
    return record.case if record.case is not None else record.scenario


def _row_sort(row: Row) -> tuple[int, int, str]:
    return (0, row, "") if isinstance(row, int) else (1, 0, row)


def row_text(row: Row) -> str:
    """A row's label in a table: the case number, or a scenario file's name."""
    return row if isinstance(row, str) and "/" not in row else Path(str(row)).name


def _alg_rank(algorithm: str) -> int:
    return _ORDER.index(algorithm) if algorithm in _ORDER else len(_ORDER)


@dataclass
class Cells:
    """The runs of one study grouped by (label, waypoints, row), with the expected runs per cell."""

    groups: dict[tuple[str, int, Row], list[RunRecord]]
    labels: list[str]
    dims: list[int]
    rows: list[Row]
    expected: int
    algorithm: dict[str, str]  # label -> registry name
    primary: dict[str, str]  # registry name -> the label that stands for it beside the paper

    @classmethod
    def of(cls, records: Sequence[RunRecord], expected: int | None = None) -> Cells:
        """Group runs; ``expected`` defaults to the most runs any cell has."""
        unique = list({r.run_id: r for r in records}.values())
        groups: dict[tuple[str, int, Row], list[RunRecord]] = defaultdict(list)
        for r in unique:
            groups[(r.label, r.waypoints, row_of(r))].append(r)
        for runs in groups.values():
            runs.sort(key=lambda r: r.run_index)
        algorithm = {r.label: r.algorithm for r in unique}
        standard = {r.label for r in unique if r.profile == "paper" and not r.encoding}
        labels = sorted(
            algorithm,
            key=lambda lb: (
                _alg_rank(algorithm[lb]),
                lb not in standard,
                lb != paper_data.paper_name(algorithm[lb]),
                lb,
            ),
        )
        primary: dict[str, str] = {}
        for lb in labels:
            primary.setdefault(algorithm[lb], lb)
        return cls(
            groups=dict(groups),
            labels=labels,
            dims=sorted({r.waypoints for r in unique}),
            rows=sorted({row_of(r) for r in unique}, key=_row_sort),
            expected=expected or max((len(v) for v in groups.values()), default=0),
            algorithm=algorithm,
            primary=primary,
        )

    def runs(self, label: str, n: int, row: Row) -> list[RunRecord]:
        """The runs of one cell (empty when missing)."""
        return self.groups.get((label, n, row), [])

    def costs(self, label: str, n: int, row: Row) -> np.ndarray:
        """The costs of one cell, inf for infeasible runs."""
        return st.costs_of(self.runs(label, n, row))

    def row_costs(self, n: int, row: Row) -> dict[str, np.ndarray]:
        """Costs of every label present in a row."""
        return {lb: c for lb in self.labels if (c := self.costs(lb, n, row)).size}

    def keys(self) -> Iterable[tuple[int, Row]]:
        """(waypoints, row) pairs in table order, only those with runs."""
        for n in self.dims:
            for row in self.rows:
                if any((lb, n, row) in self.groups for lb in self.labels):
                    yield n, row

    def is_primary(self, label: str) -> bool:
        """True when ``label`` stands for its algorithm beside the paper's column."""
        return self.primary.get(self.algorithm[label]) == label


@dataclass(frozen=True)
class Gap:
    """A cell with fewer runs than expected (``runs = 0``: missing)."""

    study: str
    label: str
    waypoints: int
    row: Row
    runs: int
    expected: int


def gaps(study: str, cells: Cells) -> list[Gap]:
    """Cells of the full label × waypoints × row grid of a study that are missing or short of runs."""
    out = []
    for n in cells.dims:
        for row in cells.rows:
            for lb in cells.labels:
                k = len(cells.runs(lb, n, row))
                if k < cells.expected:
                    out.append(Gap(study, lb, n, row, k, cells.expected))
    return out


def mean_std_text(summary: st.CostSummary, expected: int, mark: str = "", digits: int = 0) -> str:
    """``mean ± std`` and its mark, with the feasible count if some runs are infeasible and the run count if short."""
    if summary.runs == 0:
        return MISSING
    if summary.feasible == 0:
        text = f"inf{mark} (0/{summary.runs} feasible)"
    else:
        text = f"{summary.mean:.{digits}f} ± {summary.std:.{digits}f}{mark}"
        if summary.feasible < summary.runs:
            text += f" ({summary.feasible}/{summary.runs} feasible)"
    if summary.runs < expected:
        text += f" [n={summary.runs}]"
    return text


def _mark(verdict: st.RowVerdict, label: str) -> str:
    if label == verdict.best:
        return "*" if verdict.best_differs_from_all else ""
    return "*" if verdict.differs(label) else ""


PaperLookup = Callable[[str, int, Row], "paper_data.PaperCell | None"]


def mean_std_tables(
    cells: Cells, name: str, title: str, paper: PaperLookup, paper_title: str, extra_notes: Sequence[str] = ()
) -> list[Table]:
    """A mean ± std table with the bold/* rule, and the same beside the paper's published values."""
    cols = ["n", "case", *cells.labels]
    rows, bold = [], set()
    side_cols = ["n", "case"]
    side_of: list[tuple[str, bool]] = []  # (label, is the paper's column)
    for lb in cells.labels:
        side_of.append((lb, False))
        alg = cells.algorithm[lb]
        if cells.is_primary(lb) and any(paper(alg, n, row) for n, row in cells.keys()):
            side_of.append((lb, True))
    side_cols += [f"{paper_data.paper_name(cells.algorithm[lb])} (paper)" if is_p else lb for lb, is_p in side_of]
    side_rows, side_bold = [], set()
    for i, (n, row) in enumerate(cells.keys()):
        verdict = st.row_verdict(cells.row_costs(n, row))
        line = [f"{n}", row_text(row)]
        side = [f"{n}", row_text(row)]
        for j, lb in enumerate(cells.labels):
            line.append(mean_std_text(st.summarise(cells.costs(lb, n, row)), cells.expected, _mark(verdict, lb)))
            if lb == verdict.best:
                bold.add((i, j + 2))
        # beside the paper: our cell, then the paper's; bold our best and the paper's best
        published = {lb: p for lb, is_p in side_of if is_p and (p := paper(cells.algorithm[lb], n, row)) is not None}
        paper_best = min(published, key=lambda lb: published[lb].mean) if published else None
        for j, (lb, is_p) in enumerate(side_of):
            if is_p:
                cell = published.get(lb)
                side.append(cell.text() if cell else MISSING)
                if lb == paper_best:
                    side_bold.add((i, j + 2))
            else:
                side.append(line[2 + cells.labels.index(lb)])
                if lb == verdict.best:
                    side_bold.add((i, j + 2))
        rows.append(line)
        side_rows.append(side)
    notes = [MEAN_RULE, MARK_RULE, *extra_notes]
    return [
        Table(name, title, cols, rows, bold, notes),
        Table(
            f"{name}_vs_paper",
            paper_title,
            side_cols,
            side_rows,
            side_bold,
            [*notes, "Columns marked (paper) are the published values, bold on the published best."],
        ),
    ]


def table6(cells: Cells) -> list[Table]:
    """Table 6: mean ± std of the total cost per algorithm × case × waypoint count."""

    def paper(alg: str, n: int, row: Row) -> paper_data.PaperCell | None:
        return paper_data.table6().get((n, row, alg)) if isinstance(row, int) else None

    return mean_std_tables(
        cells,
        "table6",
        "Table 6. Total cost (lower is better) per algorithm, case and waypoint count.",
        paper,
        "Table 6 beside the paper's.",
    )


def table2(cells: Cells) -> list[Table]:
    """Table 2: the ablations, mean ± std."""

    def paper(alg: str, n: int, row: Row) -> paper_data.PaperCell | None:
        return paper_data.table2().get((row, alg)) if isinstance(row, int) and n == 10 else None

    return mean_std_tables(
        cells,
        "table2",
        "Table 2. Total cost (lower is better) of ACO_R, its single-strategy variants and ACOSRA_R.",
        paper,
        "Table 2 beside the paper's (the paper's is 10 waypoints).",
    )


def reference_label(cells: Cells, algorithm: str = "acor") -> str | None:
    """The label Table 3 compares against: the primary label of ACO_R, else the first label."""
    return cells.primary.get(algorithm) or (cells.labels[0] if cells.labels else None)


@dataclass(frozen=True)
class Comparison:
    """One 'A vs B' test of a row of Table 3."""

    n: int
    row: Row
    a: str
    b: str
    test: st.RankSum | None


def table3_comparisons(cells: Cells) -> list[Comparison]:
    """Every 'reference vs B' rank-sum test of Table 3, in table order."""
    ref = reference_label(cells)
    out = []
    for n, row in cells.keys():
        a = cells.costs(ref, n, row) if ref else np.array([])
        for lb in cells.labels:
            if lb != ref:
                out.append(Comparison(n, row, ref or "", lb, st.rank_sum(a, cells.costs(lb, n, row))))
    return out


def table3(cells: Cells) -> list[Table]:
    """Table 3: 'ACO_R vs B' rank-sum marks (s*: B significantly superior, i*: inferior, –: neither)."""
    ref = reference_label(cells)
    others = [lb for lb in cells.labels if lb != ref]
    comps = {(c.n, c.row, c.b): c for c in table3_comparisons(cells)}
    cols = ["n", "case", *[f"{ref} vs {lb}" for lb in others]]
    side_cols = ["n", "case"]
    for lb in others:
        side_cols.append(f"{ref} vs {lb}")
        if cells.is_primary(lb):
            side_cols.append(f"{ref} vs {lb} (paper)")
    rows, side_rows = [], []
    for n, row in cells.keys():
        line, side = [f"{n}", row_text(row)], [f"{n}", row_text(row)]
        for lb in others:
            c = comps[(n, row, lb)]
            missing = c.test is None
            text = MISSING if missing else st.mark_from(c.test)
            line.append(text)
            side.append(text)
            if cells.is_primary(lb):
                published = (
                    paper_data.table3().get((row, cells.algorithm[lb])) if isinstance(row, int) and n == 10 else None
                )
                side.append(published or MISSING)
        rows.append(line)
        side_rows.append(side)
    notes = [
        "'A vs B': s* when B is significantly superior (lower cost) to A, i* when significantly inferior, "
        "– when the two-sided Wilcoxon rank-sum test finds no difference at 5 % (the paper's definition).",
        "The direction of s* and i* is the test's (whose runs rank lower), not the means': a row can read s* "
        "although B's mean is the higher one (a few poor runs raise a mean more than they move the ranks).",
        "See stats_holm_table3 for the same tests with Holm-corrected p-values.",
    ]
    return [
        Table("table3", "Table 3. Pairwise Wilcoxon rank-sum tests against ACO_R.", cols, rows, notes=notes),
        Table(
            "table3_vs_paper",
            "Table 3 beside the paper's (the paper's is 10 waypoints).",
            side_cols,
            side_rows,
            notes=notes,
        ),
    ]


def _fmt_p(p: float) -> str:
    return "—" if math.isnan(p) else f"{p:.2e}" if p < 1e-3 else f"{p:.3f}"


def holm_table3(cells: Cells) -> Table:
    """Table 3's tests with raw and Holm-corrected p-values (over all comparisons of the table)."""
    comps = [c for c in table3_comparisons(cells) if c.test is not None]
    raw = np.array([c.test.p_value for c in comps if c.test is not None])
    adj = st.holm(raw)
    rows = [
        [
            f"{c.n}",
            row_text(c.row),
            f"{c.a} vs {c.b}",
            _fmt_p(p),
            _fmt_p(h),
            st.mark_from(c.test),
            st.mark_from(c.test, p_value=h),
        ]
        for c, p, h in zip(comps, raw, adj, strict=True)
    ]
    return Table(
        "stats_holm_table3",
        "Table 3's tests with Holm-corrected p-values.",
        ["n", "case", "comparison", "p", "p (Holm)", "mark", "mark (Holm)"],
        rows,
        notes=[f"Holm's step-down correction over the {len(comps)} comparisons of the table."],
    )


def holm_best_table(cells: Cells, name: str, title: str) -> Table:
    """Each entry's test against its row's best, raw and Holm-corrected over the whole table."""
    found: list[tuple[int, Row, str, str, float]] = []
    for n, row in cells.keys():
        verdict = st.row_verdict(cells.row_costs(n, row))
        for lb, test in verdict.tests.items():
            found.append((n, row, verdict.best or "", lb, test.p_value))
    adj = st.holm([f[4] for f in found])
    rows = [
        [
            f"{n}",
            row_text(row),
            best,
            lb,
            _fmt_p(p),
            _fmt_p(h),
            "*" if p < st.ALPHA else "",
            "*" if h < st.ALPHA else "",
        ]
        for (n, row, best, lb, p), h in zip(found, adj, strict=True)
    ]
    raw_sig = sum(1 for f in found if f[4] < st.ALPHA)
    holm_sig = int(np.sum(adj < st.ALPHA))
    return Table(
        name,
        title,
        ["n", "case", "best", "other", "p", "p (Holm)", "* (raw)", "* (Holm)"],
        rows,
        notes=[
            f"Holm's correction over the {len(found)} best-vs-other comparisons of the table: "
            f"{raw_sig} significant at 5 % uncorrected, {holm_sig} after correction."
        ],
    )


def _per_cell_table(cells: Cells, name: str, title: str, fmt: Callable[[list[RunRecord]], str], note: str) -> Table:
    rows = []
    for n, row in cells.keys():
        rows.append([f"{n}", row_text(row), *[fmt(cells.runs(lb, n, row)) for lb in cells.labels]])
    return Table(name, title, ["n", "case", *cells.labels], rows, notes=[note])


def feasible_table(cells: Cells, name: str, title: str) -> Table:
    """Share of runs that found a feasible path, per cell."""

    def fmt(runs: list[RunRecord]) -> str:
        if not runs:
            return MISSING
        k = sum(r.feasible for r in runs)
        return f"{k}/{len(runs)} ({100.0 * k / len(runs):.0f} %)"

    return _per_cell_table(cells, name, title, fmt, "Feasible runs / runs.")


def median_table(cells: Cells, name: str, title: str) -> Table:
    """Median and interquartile range of the cost, per cell (infeasible runs count as inf)."""

    def fmt(runs: list[RunRecord]) -> str:
        if not runs:
            return MISSING
        s = st.summarise(st.costs_of(runs))
        return f"{s.median:.0f} [{s.q1:.0f}–{s.q3:.0f}]"

    return _per_cell_table(
        cells, name, title, fmt, "Median [first–third quartile] over all runs; an infeasible run counts as inf."
    )


def evals_to_best_table(cells: Cells, name: str, title: str, tolerance: float = 0.01) -> Table:
    """Evaluations each run needs to come within 1 % of the best cost any run of the row reached."""
    rows = []
    for n, row in cells.keys():
        present = [lb for lb in cells.labels if cells.runs(lb, n, row)]
        best = min((float(np.min(cells.costs(lb, n, row))) for lb in present), default=math.inf)
        target = st.within_target(best, tolerance)
        line = [f"{n}", row_text(row)]
        for lb in cells.labels:
            runs = cells.runs(lb, n, row)
            h = st.histories(runs) if runs else None
            if not runs:
                line.append(MISSING)
            elif h is None or not math.isfinite(best):
                line.append("no history")
            else:
                ev = st.evaluations_to_reach(h[1], h[0], target)
                hit = np.isfinite(ev)
                med = f"{np.median(ev[hit]):.0f}" if hit.any() else "never"
                line.append(f"{med} ({int(hit.sum())}/{len(runs)})")
        rows.append(line)
    return Table(
        name,
        title,
        ["n", "case", *cells.labels],
        rows,
        notes=[
            f"Median evaluations to reach within {100 * tolerance:g} % of the best cost seen in the row "
            "(over the runs that reach it; the history is recorded on a fixed grid of evaluation counts), "
            "and how many runs reach it."
        ],
    )


def best_known_table(cells: Cells, best_known: Mapping[tuple[int, int], float], name: str, title: str) -> Table:
    """Each label's mean gap (%) to the best-known cost of the case and n (``best_known[(case, n)]``).

    The best-known costs come from ``results/best_known.csv`` (``benchmarks/best_known.py``): the lowest
    cost any planner reached in any store or run, long runs included. Means are over feasible runs.
    """
    rows = []
    for n, row in cells.keys():
        ref = best_known.get((row, n)) if isinstance(row, int) else None
        line = [f"{n}", row_text(row), "—" if ref is None else f"{ref:.1f}"]
        for lb in cells.labels:
            c = cells.costs(lb, n, row)
            fin = c[np.isfinite(c)]
            if ref is None or not fin.size:
                line.append(MISSING)
            else:
                mean_gap, best_gap = (100.0 * (float(v) - ref) / ref for v in (fin.mean(), fin.min()))
                line.append(f"{mean_gap:+.1f} % (best {best_gap:+.1f} %)")
        rows.append(line)
    return Table(
        name,
        title,
        ["n", "case", "best known", *cells.labels],
        rows,
        notes=[
            "Gap of the mean (and of the best run) over the feasible runs to the best-known cost of the case, in %; "
            "best-known costs from results/best_known.csv (benchmarks/best_known.py: the lowest cost any planner "
            "reached in any store or run, long runs included)."
        ],
    )


#: Shares of the budget and wall seconds at which the anytime table gives the median best-so-far.
ANYTIME_SHARES = (0.1, 0.25, 0.5, 1.0)
ANYTIME_SECONDS = (0.25, 0.5, 1.0, 2.0, 5.0)


def anytime_table(
    cells: Cells, best_known: Mapping[tuple[int, int], float] | None, name: str, title: str
) -> Table | None:
    """Median best-so-far per cell and label at shares of the budget and at fixed seconds (runs with a time axis).

    None when no cell's runs all kept the wall time of their history points.
    """
    rows = []
    for n, row in cells.keys():
        ref = best_known.get((row, n)) if best_known and isinstance(row, int) else None
        for lb in cells.labels:
            runs = cells.runs(lb, n, row)
            h = st.histories(runs)
            if h is None or not st.timed(runs):
                continue
            grid, hist = h
            at_evals = [hist[:, max(round(share * grid.size) - 1, 0)] for share in ANYTIME_SHARES]
            at_time = st.best_at_seconds(runs, ANYTIME_SECONDS).T
            line = [f"{n}", row_text(row), lb]
            for values in [*at_evals, *at_time]:
                med = float(st.quantiles(values, [0.5])[0])
                if not math.isfinite(med):
                    line.append(MISSING)
                else:
                    line.append(f"{med:.1f}" + ("" if ref is None else f" ({100.0 * (med - ref) / ref:+.2f} %)"))
            rows.append(line)
    if not rows:
        return None
    share_cols = [f"{round(100 * s)} % of budget" for s in ANYTIME_SHARES]
    time_cols = [f"{t:g} s" for t in ANYTIME_SECONDS]
    note = (
        "Median over the runs of the best-so-far cost after a share of the evaluation budget and after a number "
        "of wall seconds (the time of the run's last history point at or before it; the history is kept on a grid "
        f"of {HISTORY_POINTS} evaluation counts, so a time is known to one grid step); — where the median run had "
        "no feasible path yet. Seconds are the optimiser's wall time on the machine that ran it (seeding included)."
    )
    if best_known:
        note += " In brackets: the gap to the best-known cost (results/best_known.csv)."
    return Table(name, title, ["n", "case", "algorithm", *share_cols, *time_cols], rows, notes=[note])


def friedman_results(cells: Cells) -> dict[int, st.Friedman | None]:
    """Per waypoint count: the Friedman test over cases, algorithms ranked per case as the tables order them."""
    out: dict[int, st.Friedman | None] = {}
    for n in cells.dims:
        rows = [row for row in cells.rows if all(cells.runs(lb, n, row) for lb in cells.labels)]
        if not rows or len(cells.labels) < 3:
            out[n] = None
            continue
        summaries = [[st.summarise(cells.costs(lb, n, row)) for lb in cells.labels] for row in rows]
        share = [[1.0 - s.feasible / s.runs for s in line] for line in summaries]
        mean = [[s.mean for s in line] for line in summaries]
        out[n] = st.friedman(cells.labels, st.row_ranks(share, mean))
    return out


def friedman_table(cells: Cells, name: str, title: str) -> Table:
    """Mean ranks per waypoint count (lower is better) with the Friedman test and the Nemenyi CD."""
    res = friedman_results(cells)
    dims = [n for n in cells.dims if res.get(n) is not None]
    rows = []
    for j, lb in enumerate(cells.labels):
        line = [lb]
        for n in dims:
            f = res[n]
            line.append(f"{f.mean_ranks[j]:.2f}" if f is not None else MISSING)
        rows.append(line)
    notes = []
    for n in dims:
        f = res[n]
        if f is not None:
            notes.append(
                f"n = {n}: Friedman χ² = {f.statistic:.2f}, p = {_fmt_p(f.p_value)} over {f.blocks} cases; "
                f"Nemenyi critical difference {f.critical_difference:.2f} (5 %)."
            )
    skipped = [n for n in cells.dims if res.get(n) is None]
    if skipped:
        notes.append(f"Not tested (fewer than 3 algorithms or 2 complete cases): n = {', '.join(map(str, skipped))}.")
    notes.append("Ranks per case by the feasible share, then the mean; only cases where every algorithm has runs.")
    return Table(name, title, ["algorithm", *[f"mean rank, n = {n}" for n in dims]], rows, notes=notes)


def time_tables(cells: Cells) -> list[Table]:
    """Table 7: mean optimiser time per run in seconds, and beside the paper's."""
    cols = ["n", "case", *cells.labels]
    side_cols = ["n", "case"]
    side_of: list[tuple[str, bool]] = []
    for lb in cells.labels:
        side_of.append((lb, False))
        if cells.is_primary(lb) and cells.algorithm[lb] in paper_data.TABLE6_ALGORITHMS:
            side_of.append((lb, True))
    side_cols += [f"{paper_data.paper_name(cells.algorithm[lb])} (paper)" if p else lb for lb, p in side_of]
    rows, side_rows = [], []
    for n, row in cells.keys():
        ours = {}
        for lb in cells.labels:
            runs = cells.runs(lb, n, row)
            ours[lb] = MISSING if not runs else f"{np.mean([r.wall_time_s for r in runs]):.2f}"
            if runs and len(runs) < cells.expected:
                ours[lb] += f" [n={len(runs)}]"
        rows.append([f"{n}", row_text(row), *[ours[lb] for lb in cells.labels]])
        side = [f"{n}", row_text(row)]
        for lb, is_p in side_of:
            if is_p:
                t = paper_data.table7().get((n, row, cells.algorithm[lb])) if isinstance(row, int) else None
                side.append(MISSING if t is None else f"{t:.2f}")
            else:
                side.append(ours[lb])
        side_rows.append(side)
    budgets = sorted({r.budget for runs in cells.groups.values() for r in runs})
    note = (
        f"Mean optimiser wall time per run in seconds (no JIT warm-up, no figures) over {cells.expected} runs per "
        f"cell at {', '.join(map(str, budgets))} evaluations; the paper's runs spent 10,000 evaluations. Times on a "
        "shared machine are inflated."
    )
    return [
        Table("table7", "Table 7. Computational time per run (s, lower is better).", cols, rows, notes=[note]),
        Table("table7_vs_paper", "Table 7 beside the paper's.", side_cols, side_rows, notes=[note]),
    ]


# --- Table 4: the (μ, λ) tuning grid ------------------------------------------------------------

MU_KEYS = ("mu", "u", "μ")
Q0_M_AS_MU = (
    "This store swept `q0_m` (m of Eq. 19) as μ; the paper's μ is the rate of Eq. 21 (`mu`, Table 5's u = 0.05): "
    "its Table 4 values 0.02 and 0.05 lie outside m's stated range [0.1, 0.5]."
)
LAMBDA_KEYS = ("q0_lambda", "lam", "lambda", "λ")


def _first(d: dict[str, Any], keys: Sequence[str]) -> Any:
    return next((d[k] for k in keys if k in d), None)


def mu_lambda(record: RunRecord) -> tuple[float | None, float | None]:
    """(μ of Eq. 21, λ of Eq. 19) of a tuning run: the swept values, else the resolved parameters.

    A sweep of ``q0_m`` without ``mu`` is read as the study's μ (see :data:`Q0_M_AS_MU`).
    """
    mu = _first(record.sweep, (*MU_KEYS, "q0_m"))
    lam = _first(record.sweep, LAMBDA_KEYS)
    mu = _first(record.params, MU_KEYS) if mu is None else mu
    lam = _first(record.params, LAMBDA_KEYS) if lam is None else lam
    return (None if mu is None else float(mu), None if lam is None else float(lam))


def _sweep_text(record: RunRecord) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(record.sweep.items()))


def table4(records: Sequence[RunRecord], expected: int | None = None) -> list[Table]:
    """Table 4: ACOSRA_R's mean ± std per (μ, λ) setting, and beside the paper's."""
    groups: dict[tuple[int, Row, str, str], list[RunRecord]] = defaultdict(list)
    for r in {r.run_id: r for r in records}.values():
        groups[(r.waypoints, row_of(r), r.label, _sweep_text(r))].append(r)
    exp = expected or max((len(v) for v in groups.values()), default=0)
    paper_pairs = list(paper_data.table4())

    def key(k: tuple[int, Row, str, str]) -> tuple[Any, ...]:
        mu, lam = mu_lambda(groups[k][0])
        pair = (mu, lam)
        pos = paper_pairs.index(pair) if pair in paper_pairs else len(paper_pairs)
        return (k[0], _row_sort(k[1]), k[2], pos, mu or 0.0, lam or 0.0, k[3])

    ordered = sorted(groups, key=key)
    by_row: dict[tuple[int, Row], list[tuple[int, Row, str, str]]] = defaultdict(list)
    for k in ordered:
        by_row[(k[0], k[1])].append(k)
    cols = ["n", "case", "algorithm", "μ", "λ", "sweep", "mean ± std"]
    rows: list[list[str]] = []
    side_rows: list[list[str]] = []
    bold: set[tuple[int, int]] = set()
    side_bold: set[tuple[int, int]] = set()
    for (_n, _row), keys in by_row.items():
        verdict = st.row_verdict({k[2] + " | " + k[3]: st.costs_of(groups[k]) for k in keys})
        published: dict[tuple[int, Row, str, str], paper_data.PaperCell] = {}
        for k in keys:
            mu, lam = mu_lambda(groups[k][0])
            cell = paper_data.table4().get((mu, lam)) if mu is not None and lam is not None else None
            if k[0] == 10 and k[1] == 1 and cell is not None:
                published[k] = cell
        paper_best = min(published, key=lambda k: published[k].mean) if published else None
        for k in keys:
            mu, lam = mu_lambda(groups[k][0])
            name = k[2] + " | " + k[3]
            text = mean_std_text(st.summarise(st.costs_of(groups[k])), exp, _mark(verdict, name))
            head = [
                f"{k[0]}",
                row_text(k[1]),
                k[2],
                "" if mu is None else f"{mu:g}",
                "" if lam is None else f"{lam:g}",
                k[3],
            ]
            i = len(rows)
            rows.append([*head, text])
            side_rows.append([*head, text, published[k].text() if k in published else MISSING])
            if name == verdict.best:
                bold.add((i, 6))
                side_bold.add((i, 6))
            if k == paper_best:
                side_bold.add((i, 7))
    notes = [
        MEAN_RULE,
        MARK_RULE,
        "μ is the decay rate of Eq. 21 (p_r, parameter `mu`), λ the decay of q0 in Eq. 19 (`q0_lambda`); "
        "the paper tunes them on case 1 with 10 waypoints and keeps μ = 0.05, λ = 0.15.",
    ]
    if any("q0_m" in r.sweep and not any(k in r.sweep for k in MU_KEYS) for r in records):
        notes.append(Q0_M_AS_MU)
    return [
        Table("table4", "Table 4. Total cost of ACOSRA_R per (μ, λ).", cols, rows, bold, notes),
        Table("table4_vs_paper", "Table 4 beside the paper's.", [*cols, "paper"], side_rows, side_bold, notes),
    ]


def gaps_table(found: Sequence[Gap]) -> Table:
    """The cells that are missing or short of runs."""
    rows = [[g.study, g.label, f"{g.waypoints}", row_text(g.row), f"{g.runs}", f"{g.expected}"] for g in found]
    return Table(
        "missing",
        "Cells missing or short of runs.",
        ["study", "label", "n", "case", "runs", "expected"],
        rows,
        notes=["A cell with 0 runs is missing; the tables show it as —, and mark short cells [n=k]."],
    )
