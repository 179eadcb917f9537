"""docs/reproduction.md from a report: our Tables 2, 6 and 7 beside the paper's, how they were made, the figures.

The document is generated; its hand-written parts (the discussion, and e.g. how to run a cluster)
live in their own Markdown files that the renderer pulls in, so regenerating never loses them.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import paper_data
from . import stats as st
from . import tables as tb
from .report import Report, cells_short, gap_lines

DISCUSSION_PLACEHOLDER = (
    "_No discussion yet: write it in `{name}` next to this file (where ACOSRA_R is or is not the best, "
    "and how the ranking compares with the paper's); it is pulled in here when the document is rendered._"
)


@dataclass
class RunMetadata:
    """What the records cannot tell: the commands run, the machine, the grid's wall-clock time, the base seed."""

    commands: list[str] = field(default_factory=list)
    machine: str | None = None  # default: this machine (describe_machine)
    wall_time_s: float | None = None  # wall-clock time of the whole grid, when known
    base_seed: int | None = None
    notes: list[str] = field(default_factory=list)


def describe_machine() -> str:
    """CPU, core count, OS, Python and numpy of this machine, one line."""
    cpu = platform.processor() or platform.machine()
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


@dataclass(frozen=True)
class BestCount:
    """In how many rows of one waypoint count a label has the best mean among the paper's algorithms."""

    label: str
    waypoints: int
    best: int
    starred: int  # best and significantly different from every other (the * rule)
    rows: int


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
            for row in cells.rows:
                costs = {lb: c for lb in [focus, *rivals] if (c := cells.costs(lb, n, row)).size}
                if focus not in costs or len(costs) < 2:
                    continue
                verdict = st.row_verdict(costs)
                rows += 1
                best += verdict.best == focus
                starred += verdict.best == focus and verdict.best_differs_from_all
            out.append(BestCount(focus, n, best, starred, rows))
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


def _studies_table(report: Report) -> tb.Table:
    rows = []
    for study, cells in report.cells.items():
        runs = [r for group in cells.groups.values() for r in group]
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
                ", ".join(sorted({r.version for r in runs})),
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


def _figure_links(report: Report, doc_dir: Path) -> list[str]:
    lines = []
    for name, files in report.figures.items():
        png = next((f for f in files if f.suffix == ".png"), None)
        if png is not None:
            lines.append(f"![{name}]({Path(os.path.relpath(png, doc_dir)).as_posix()})")
    return lines


def render_reproduction(
    report: Report,
    meta: RunMetadata,
    *,
    doc_dir: Path,
    discussion: str | None = None,
    discussion_name: str = "reproduction_discussion.md",
    appendix: Sequence[str] = (),
) -> str:
    """The Markdown of docs/reproduction.md (figure links relative to ``doc_dir``)."""
    all_runs = [r for cells in report.cells.values() for group in cells.groups.values() for r in group]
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
    seeds = (
        f"numpy.random.SeedSequence(base seed {meta.base_seed}, run index)"
        if meta.base_seed is not None
        else "numpy.random.SeedSequence(base seed, run index)"
    )
    lines.append(f"- Seeds: {seeds}; every algorithm of a cell starts from the same seed of each run index.")
    lines.append(f"- Machine: {meta.machine or describe_machine()}.")
    optimiser_time = sum(r.wall_time_s for r in all_runs)
    if meta.wall_time_s is not None:
        lines.append(f"- Wall time of the grid: {_hours(meta.wall_time_s)}.")
    lines.append(f"- Optimiser time summed over the {len(all_runs)} runs: {_hours(optimiser_time)}.")
    lines += [f"- {note}" for note in meta.notes]
    lines.append("")
    if report.gaps:
        lines += ["## Missing runs", "", f"{cells_short(len(report.gaps))}:", ""]
        lines += [*gap_lines(report.gaps), ""]
    lines += ["## Tables beside the paper's", ""]
    for name in ("table2_vs_paper", "table3_vs_paper", "table4_vs_paper", "table6_vs_paper", "table7_vs_paper"):
        if name in report.tables:
            lines += [report.tables[name].to_markdown(), ""]
    for name in ("stats_friedman_table6", "stats_feasible_table6"):
        if name in report.tables:
            lines += [report.tables[name].to_markdown(), ""]
    lines.append(
        "Every other table (medians and IQR, Holm-corrected tests, evaluations to within 1 % of the best) "
        "is in the report folder as Markdown, CSV and LaTeX."
    )
    lines.append("")
    links = _figure_links(report, doc_dir)
    if links:
        lines += ["## Figures", "", *links, ""]
    lines += ["## Discussion", "", (discussion or DISCUSSION_PLACEHOLDER.format(name=discussion_name)).strip(), ""]
    for text in appendix:
        lines += [text.strip(), ""]
    return "\n".join(lines).rstrip() + "\n"


def write_reproduction(
    report: Report,
    doc_path: str | Path,
    meta: RunMetadata | None = None,
    *,
    discussion_path: str | Path | None = None,
    appendix_paths: Sequence[str | Path] = (),
) -> Path:
    """Write docs/reproduction.md from a report, pulling in the hand-written discussion if it exists.

    ``discussion_path`` defaults to ``reproduction_discussion.md`` beside the document.
    """
    doc = Path(doc_path)
    disc = Path(discussion_path) if discussion_path is not None else doc.with_name("reproduction_discussion.md")
    text = render_reproduction(
        report,
        meta or RunMetadata(),
        doc_dir=doc.parent.resolve(),
        discussion=disc.read_text(encoding="utf-8") if disc.is_file() else None,
        discussion_name=disc.name,
        appendix=[Path(p).read_text(encoding="utf-8") for p in appendix_paths if Path(p).is_file()],
    )
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text, encoding="utf-8")
    return doc
