"""The report's figures: Figs. 5, 6 (q0 and p_r), 8 (convergence), 9-10 (best paths), box plots and CD diagrams.

matplotlib's Figure API only (no pyplot), each figure saved as PNG and PDF (or the formats asked for).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from .. import plotting
from ..geometry import absolute
from ..optimisers.aco import AcoParams, gaussian_step_probability, greedy_threshold
from ..scenario import Scenario
from . import paper_data
from . import stats as st
from .tables import Cells, Row, row_text

FORMATS: tuple[str, ...] = ("png", "pdf")
#: Cells per side of the terrain in the best-path panels (many panels per figure: keep them light).
PANEL_TERRAIN_CELLS = 32
PANEL_CONTOUR_CELLS = 100


def save(fig: Figure, base: Path, formats: Sequence[str] = FORMATS, dpi: int = 110) -> list[Path]:
    """Write ``fig`` as ``base.<fmt>`` for each format."""
    base.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in formats:
        path = base.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=dpi)
        out.append(path)
    return out


def _colours(labels: Sequence[str]) -> dict[str, Any]:
    cmap = colormaps["tab10" if len(labels) <= 10 else "tab20"]
    return {lb: cmap(i % cmap.N) for i, lb in enumerate(labels)}


def _panel_grid(count: int) -> tuple[int, int]:
    cols = min(3, count) if count <= 9 else 4
    return math.ceil(count / cols), cols


def _schedule_figure(
    base: Path,
    formats: Sequence[str],
    x: np.ndarray,
    curves: dict[float, np.ndarray],
    tuned: float,
    symbol: str,
    labels: tuple[str, str, str],
) -> list[Path]:
    """One curve per parameter value, the tuned one bold; ``labels`` are the x label, y label and title."""
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for value, y in sorted(curves.items()):
        bold = value == tuned
        ax.plot(
            x,
            y,
            lw=2.2 if bold else 1.0,
            alpha=1.0 if bold else 0.6,
            label=f"{symbol} = {value:g}" + (" (tuned)" if bold else ""),
        )
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(labels[2])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, base, formats)


def fig_q0(
    base: Path, params: AcoParams | None = None, iterations: int = 200, formats: Sequence[str] = FORMATS
) -> list[Path]:
    """Fig. 5: q0 of Eq. 19 over the iterations, for the tuned λ (bold) and the other λ of Table 4."""
    p = params or AcoParams()
    t = np.arange(1, iterations + 1)
    curves = {}
    for lam in {lam for _mu, lam in paper_data.table4()} | {p.q0_lambda}:
        q = replace(p, q0_mode="eq19", q0_lambda=lam)
        curves[lam] = np.array([greedy_threshold(q, int(k), iterations) for k in t])
    title = f"Fig. 5: q0 = m·exp(-λ k/K), m = {p.q0_m:g}, K = {iterations}"
    return _schedule_figure(base, formats, t, curves, p.q0_lambda, "λ", ("iteration k", "q0", title))


def fig_pr(
    base: Path, params: AcoParams | None = None, ranks: int | None = None, formats: Sequence[str] = FORMATS
) -> list[Path]:
    """Fig. 6: p_r of Eq. 21 against the archive rank, for the tuned μ (bold) and the other μ of Table 4."""
    p = params or AcoParams()
    k = np.arange(1, (ranks or p.pop_size) + 1, dtype=np.float64)
    curves = {
        mu: gaussian_step_probability(replace(p, mu=mu), k) for mu in {mu for mu, _lam in paper_data.table4()} | {p.mu}
    }
    title = f"Fig. 6: p_r = pf + (p0 - pf)·exp(-μ k), p0 = {p.p0:g}, pf = {p.pf:g}"
    return _schedule_figure(
        base, formats, k, curves, p.mu, "μ", ("archive rank", "p_r (probability of a Gaussian step)", title)
    )


def _case_panels(cells: Cells, n: int, panel_size: tuple[float, float]) -> tuple[Figure, Any, list[Row]] | None:
    """A figure with one axes per row (case) that has runs at ``n`` waypoints (None without any); spare axes hidden."""
    rows = [row for row in cells.rows if any(cells.runs(lb, n, row) for lb in cells.labels)]
    if not rows:
        return None
    nr, nc = _panel_grid(len(rows))
    fig = Figure(figsize=(panel_size[0] * nc, panel_size[1] * nr))
    axes = np.atleast_1d(fig.subplots(nr, nc, squeeze=False)).ravel()
    for ax in axes[len(rows) :]:
        ax.set_visible(False)
    return fig, axes, rows


def fig_convergence(cells: Cells, n: int, base: Path, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Fig. 8: median best-so-far with its IQR band against evaluations, one panel per case, one line per algorithm."""
    panels = _case_panels(cells, n, (4.2, 3.3))
    if panels is None:
        return []
    fig, axes, rows = panels
    colours = _colours(cells.labels)
    drawn = 0
    for ax, row in zip(axes, rows, strict=False):
        for lb in cells.labels:
            h = st.histories(cells.runs(lb, n, row))
            if h is None:
                continue
            grid, hist = h
            q1, med, q3 = st.quantiles(hist, [0.25, 0.5, 0.75])
            ok = np.isfinite(med)
            ax.plot(grid[ok], med[ok], color=colours[lb], lw=1.4, label=lb)
            band = np.isfinite(q1) & np.isfinite(q3)
            ax.fill_between(grid[band], q1[band], q3[band], color=colours[lb], alpha=0.18, lw=0)
            drawn += 1
        ax.set_title(f"case {row_text(row)}", fontsize=10)
        ax.set_xlabel("evaluations", fontsize=8)
        ax.set_ylabel("best cost", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    if not drawn:
        return []  # no run of this study kept its best-so-far history
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(6, max(1, len(names))), fontsize=8)
    fig.suptitle(f"Fig. 8: convergence, {n} waypoints (median and IQR over runs)")
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    return save(fig, base, formats)


def fig_anytime(cells: Cells, n: int, base: Path, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Anytime curves: median best-so-far against evaluations (top) and against wall seconds (bottom), per case."""
    rows = [r for r in cells.rows if any(st.timed(cells.runs(lb, n, r)) for lb in cells.labels)]
    if not rows:
        return []
    fig = Figure(figsize=(4.2 * len(rows), 6.4))
    axes = np.atleast_2d(fig.subplots(2, len(rows), squeeze=False))
    colours = _colours(cells.labels)
    for j, row in enumerate(rows):
        top, bottom = axes[0, j], axes[1, j]
        floor = math.inf
        for lb in cells.labels:
            runs = cells.runs(lb, n, row)
            h = st.histories(runs)
            if h is None or not st.timed(runs):
                continue
            grid, hist = h
            med = st.quantiles(hist, [0.5])[0]
            ok = np.isfinite(med)
            top.plot(grid[ok], med[ok], color=colours[lb], lw=1.4, label=lb)
            # the time axis: every run's recorded times, the median best-so-far over runs at each
            when = np.unique(np.concatenate([np.asarray(r.history_seconds) for r in runs]))
            when = when[np.isfinite(when) & (when > 0)]
            at = st.quantiles(st.best_at_seconds(runs, when), [0.5])[0]
            ok = np.isfinite(at)
            bottom.plot(when[ok], at[ok], color=colours[lb], lw=1.4, label=lb)
            floor = min(floor, float(np.min(med[np.isfinite(med)], initial=math.inf)))
        if math.isfinite(floor):  # the first costs are many times the final ones: show the last 50 %
            for ax in (top, bottom):
                ax.set_ylim(0.99 * floor, 1.5 * floor)
        top.set_title(f"case {row_text(row)}", fontsize=10)
        top.set_xlabel("evaluations", fontsize=8)
        bottom.set_xlabel("wall seconds", fontsize=8)
        bottom.set_xscale("log")
        for ax in (top, bottom):
            ax.set_ylabel("median best cost", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(4, max(1, len(names))), fontsize=8)
    fig.suptitle(f"Anytime curves, {n} waypoints (median over runs; costs up to 1.5 × the lowest median)")
    fig.tight_layout(rect=(0, 0.07, 1, 0.96))
    return save(fig, base, formats)


def fig_boxplots(cells: Cells, n: int, base: Path, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Box plots of the feasible runs' costs per case (the count of infeasible runs under each box)."""
    panels = _case_panels(cells, n, (4.6, 3.6))
    if panels is None:
        return []
    fig, axes, rows = panels
    colours = _colours(cells.labels)
    for ax, row in zip(axes, rows, strict=False):
        labels = [lb for lb in cells.labels if cells.runs(lb, n, row)]
        data = [cells.costs(lb, n, row) for lb in labels]
        finite = [d[np.isfinite(d)] for d in data]
        pos = [i + 1 for i, f in enumerate(finite) if f.size]
        if pos:
            parts = ax.boxplot([finite[i - 1] for i in pos], positions=pos, widths=0.6, patch_artist=True)
            for patch, i in zip(parts["boxes"], pos, strict=True):
                patch.set_facecolor(colours[labels[i - 1]])
                patch.set_alpha(0.6)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(
            [
                f"{lb}\n({int(np.sum(~np.isfinite(d)))} inf)" if np.any(~np.isfinite(d)) else lb
                for lb, d in zip(labels, data, strict=True)
            ],
            rotation=60,
            ha="right",
            fontsize=7,
        )
        ax.set_title(f"case {row_text(row)}", fontsize=10)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"Cost per case, {n} waypoints (feasible runs)")
    fig.tight_layout()
    return save(fig, base, formats)


def cliques(ranks: ArrayLike, cd: float) -> list[tuple[int, int]]:
    """Maximal runs (i, j) of the sorted ranks whose spread is below the critical difference (i < j)."""
    r = np.sort(np.asarray(ranks, dtype=np.float64))
    out: list[tuple[int, int]] = []
    for i in range(r.size):
        j = int(np.searchsorted(r, r[i] + cd, side="left")) - 1
        if j > i and not any(a <= i and j <= b for a, b in out):
            out.append((i, j))
    return out


def fig_cd(result: st.Friedman, base: Path, title: str, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Critical-difference diagram (Demšar 2006): mean ranks on an axis, the Nemenyi CD, and bars joining
    algorithms whose mean ranks differ by less than the CD."""
    k = len(result.labels)
    order = np.argsort(result.mean_ranks, kind="stable")
    ranks = result.mean_ranks[order]
    names = [result.labels[i] for i in order]
    fig = Figure(figsize=(8, 1.6 + 0.32 * k))
    ax = fig.subplots()
    ax.set_xlim(0.5, k + 0.5)
    ax.set_ylim(-(k // 2 + 2.5), 2.2)
    ax.axis("off")
    ax.hlines(0, 1, k, color="k", lw=1)
    for x in range(1, k + 1):
        ax.vlines(x, 0, 0.15, color="k", lw=1)
        ax.text(x, 0.3, str(x), ha="center", fontsize=8)
    cd = result.critical_difference
    ax.hlines(1.4, 1, 1 + cd, color="k", lw=2)
    ax.text(1 + cd / 2, 1.6, f"CD = {cd:.2f}", ha="center", fontsize=8)
    half = (k + 1) // 2
    for i, (r, name) in enumerate(zip(ranks, names, strict=True)):
        depth = -(i + 1) if i < half else -(k - i)
        side_x = 0.6 if i < half else k + 0.4
        ax.plot([r, r, side_x], [0, depth, depth], color="k", lw=0.8)
        ax.text(side_x, depth, f"{name} ({r:.2f})", ha="right" if i < half else "left", va="center", fontsize=8)
    for n_bar, (i, j) in enumerate(cliques(ranks, cd)):
        y = -0.35 - 0.22 * n_bar
        ax.hlines(y, ranks[i] - 0.03, ranks[j] + 0.03, color="#c0392b", lw=3)
    ax.set_title(
        f"{title}: Friedman χ² = {result.statistic:.1f}, p = {result.p_value:.2g}, {result.blocks} cases", fontsize=9
    )
    fig.tight_layout()
    return save(fig, base, formats)


ScenarioOf = Callable[[str, int], Scenario | None]


def best_runs(cells: Cells, n: int, row: Row) -> dict[str, Any]:
    """The lowest-cost run of each label in a cell (labels without a feasible run left out)."""
    out = {}
    for lb in cells.labels:
        runs = [r for r in cells.runs(lb, n, row) if r.feasible and r.path]
        if runs:
            out[lb] = min(runs, key=lambda r: r.cost)
    return out


def fig_best_paths(
    cells: Cells,
    n: int,
    row: Row,
    scenario: Scenario,
    base_3d: Path,
    base_top: Path,
    formats: Sequence[str] = FORMATS,
    terrain_cells: int = PANEL_TERRAIN_CELLS,
    contour_cells: int = PANEL_CONTOUR_CELLS,
) -> list[Path]:
    """Figs. 9 and 10: the best run of each algorithm on one case, in 3-D and in top view, one panel each."""
    best = best_runs(cells, n, row)
    if not best:
        return []
    nr, nc = _panel_grid(len(best))
    fig3 = Figure(figsize=(4.2 * nc, 3.6 * nr))
    figt = Figure(figsize=(3.8 * nc, 3.4 * nr))
    top_z = float(scenario.obstacles.top.max()) if scenario.obstacles.count else 0.0
    paths = {lb: absolute(scenario.terrain, np.asarray(r.path, dtype=np.float64)) for lb, r in best.items()}
    zmax = max([top_z, *[float(p[:, 2].max()) for p in paths.values()]]) * 1.05
    for i, (lb, pts) in enumerate(paths.items()):
        ax = fig3.add_subplot(nr, nc, i + 1, projection="3d")
        # draw in call order: mplot3d's depth sort would hide the path behind the terrain as a whole
        ax.computed_zorder = False
        plotting.draw_terrain_3d(ax, scenario, max_cells=terrain_cells)
        plotting.draw_cylinders_3d(ax, scenario)
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color="#1f4fd1", lw=1.8, zorder=10)
        ax.scatter(
            pts[1:-1, 0],
            pts[1:-1, 1],
            pts[1:-1, 2],
            c=np.arange(pts.shape[0] - 2),
            cmap="plasma",
            s=10,
            depthshade=False,
        )
        ax.scatter(*pts[0], marker="s", color="k", s=25)
        ax.scatter(*pts[-1], marker="o", color="k", s=25)
        plotting.finish_3d(ax, scenario, zmax)
        ax.set_title(f"{lb}: {best[lb].cost:.0f}", fontsize=9)
        ax.tick_params(labelsize=6)
        axt = figt.add_subplot(nr, nc, i + 1)
        plotting.draw_top(axt, scenario, threat_ring=False, max_cells=contour_cells)
        axt.plot(pts[:, 0], pts[:, 1], color="#1f4fd1", lw=1.6)
        axt.scatter(pts[1:-1, 0], pts[1:-1, 1], c="#1f4fd1", s=8, zorder=5)
        axt.scatter(pts[0, 0], pts[0, 1], marker="s", color="k", s=20, zorder=6)
        axt.scatter(pts[-1, 0], pts[-1, 1], marker="o", color="k", s=20, zorder=6)
        axt.set_title(f"{lb}: {best[lb].cost:.0f}", fontsize=9)
        axt.tick_params(labelsize=6)
    fig3.suptitle(f"Fig. 9: best 3-D paths, case {row_text(row)}, {n} waypoints")
    figt.suptitle(f"Fig. 10: best paths from above, case {row_text(row)}, {n} waypoints")
    # fixed margins: tight_layout draws each many-panel figure once more just to measure it
    fig3.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.9, wspace=0.05, hspace=0.15)
    figt.subplots_adjust(left=0.06, right=0.98, bottom=0.06, top=0.9, wspace=0.25, hspace=0.3)
    return save(fig3, base_3d, formats) + save(figt, base_top, formats)
