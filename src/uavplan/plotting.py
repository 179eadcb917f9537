"""Figures of a planned path: 3-D view (paper Fig. 9), top view (Fig. 10) and convergence (Fig. 8)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LightSource
from matplotlib.figure import Figure  # not pyplot: the figures are only saved, and pyplot takes long to import
from matplotlib.patches import Circle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from numpy.typing import NDArray

from .scenario import Scenario

FloatArray = NDArray[np.float64]
TERRAIN_CMAP = "RdYlGn"  # low ground red, high ground green, as in the paper's figures
OBSTACLE_COLOUR = "#7b3fa0"


#: Cells per side of the 3-D terrain surface. Every cell is one polygon that mplot3d sorts and draws
#: in Python; 64 x 64 draws in a fraction of the time of 160 x 160 and looks the same at figure size.
SURFACE_CELLS = 64
#: Cells per side of the top view's contour grid.
CONTOUR_CELLS = 200
#: savefig settings of the PNGs: zlib level 3 encodes in about half the time of PIL's 6, files ~6 % larger.
PNG: dict[str, Any] = {"dpi": 110, "pil_kwargs": {"compress_level": 3}}


def draw_terrain_3d(ax: Any, scenario: Scenario, max_cells: int = SURFACE_CELLS) -> None:
    """Shaded terrain surface coloured by altitude, from a downsampled grid."""
    gx, gy, gz = scenario.terrain.grid(max_cells)
    cmap = colormaps[TERRAIN_CMAP]
    shade = LightSource(azdeg=315, altdeg=45).shade(gz, cmap=cmap, vert_exag=2.0, blend_mode="soft")
    # The quads plot_surface(facecolors=shade, rstride=1, cstride=1) makes, built in numpy: plot_surface
    # makes them one by one in Python and converts each colour separately, which costs more than drawing them.
    quads = np.stack(
        [np.stack([a[:-1, :-1], a[:-1, 1:], a[1:, 1:], a[1:, :-1]], axis=-1) for a in (gx, gy, gz)], axis=-1
    ).reshape(-1, 4, 3)
    colours = shade[:-1, :-1].reshape(-1, 4)
    surface = Poly3DCollection(
        quads, facecolors=colours, edgecolors=colours, linewidth=0, antialiased=False, shade=False, zorder=1
    )
    ax.add_collection3d(surface)


def draw_cylinders_3d(ax: Any, scenario: Scenario, alpha: float = 0.55) -> None:
    """The obstacles as closed cylinders from their base to their top."""
    o = scenario.obstacles
    theta = np.linspace(0, 2 * np.pi, 25)
    for k in range(o.count):
        xs = o.cx[k] + o.radius[k] * np.cos(theta)
        ys = o.cy[k] + o.radius[k] * np.sin(theta)
        zz = np.array([o.base[k], o.top[k]])
        ax.plot_surface(
            np.tile(xs, (2, 1)),
            np.tile(ys, (2, 1)),
            np.repeat(zz[:, None], theta.size, axis=1),
            color=OBSTACLE_COLOUR,
            alpha=alpha,
            linewidth=0,
            shade=True,
            zorder=2,
        )
        ax.plot(xs, ys, np.full_like(xs, o.top[k]), color=OBSTACLE_COLOUR, lw=0.8, zorder=2)


def finish_3d(ax: Any, scenario: Scenario, zmax: float) -> None:
    """Map extent, altitude range, axis labels and the paper's viewing angle of a 3-D axes."""
    ax.set_xlim(*scenario.terrain.x_range)
    ax.set_ylim(*scenario.terrain.y_range)
    ax.set_zlim(0, zmax)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("altitude (m)")
    ax.view_init(elev=38, azim=-125)


def plot_3d(
    scenario: Scenario,
    waypoints_abs: FloatArray,
    flight: FloatArray | None,
    path: str | os.PathLike[str],
    title: str = "",
) -> None:
    """Paper Fig. 9: terrain, cylinders, the flight path and its coloured waypoints."""
    fig = Figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    # Layers in zorder (terrain, cylinders, path, markers), as in the flight figures: mplot3d's own depth order
    # of whole artists would hide most of the path under the terrain surface.
    ax.computed_zorder = False
    draw_terrain_3d(ax, scenario)
    draw_cylinders_3d(ax, scenario)
    curve = flight if flight is not None else waypoints_abs
    ax.plot(curve[:, 0], curve[:, 1], curve[:, 2], color="#1f4fd1", lw=2.2, label="flight path", zorder=10)
    inner = waypoints_abs[1:-1]
    ax.scatter(
        inner[:, 0],
        inner[:, 1],
        inner[:, 2],
        c=np.arange(inner.shape[0]),
        cmap="plasma",
        s=28,
        depthshade=False,
        label="waypoints",
        zorder=11,
    )
    ax.scatter(*waypoints_abs[0], marker="s", color="k", s=60, label="start", zorder=12)
    ax.scatter(*waypoints_abs[-1], marker="o", color="k", s=60, label="goal", zorder=12)
    top = max(float(scenario.obstacles.top.max()) if scenario.obstacles.count else 0.0, float(curve[:, 2].max()))
    finish_3d(ax, scenario, top * 1.05)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    # What tight_layout finds for a 3-D axes with a one-line title, without its extra layout pass.
    fig.subplots_adjust(left=0.017, right=0.983, bottom=0.021, top=0.948)
    fig.savefig(path, **PNG)


def draw_top(ax: Any, scenario: Scenario, threat_ring: bool = True, max_cells: int = CONTOUR_CELLS) -> Any:
    """Terrain contours and obstacle discs (with the R + D + L threat ring, and the keep-out ring R + D + margin
    when the scenario has a margin) in map coordinates."""
    gx, gy, gz = scenario.terrain.grid(max_cells)
    cs = ax.contourf(gx, gy, gz, levels=16, cmap=TERRAIN_CMAP, alpha=0.85)
    ax.contour(gx, gy, gz, levels=16, colors="k", linewidths=0.25, alpha=0.5)
    o, c = scenario.obstacles, scenario.cost
    keep_out = scenario.keep_out() if scenario.safety.obstacle_margin > 0 else None
    for k in range(o.count):
        ax.add_patch(Circle((o.cx[k], o.cy[k]), o.radius[k], color=OBSTACLE_COLOUR, alpha=0.6, lw=0))
        if threat_ring:
            ring = o.radius[k] + c.uav_size + c.danger_distance
            ax.add_patch(Circle((o.cx[k], o.cy[k]), ring, fill=False, ls="--", color=OBSTACLE_COLOUR, lw=0.9))
        if keep_out is not None:
            ax.add_patch(Circle((o.cx[k], o.cy[k]), keep_out.radius[k], fill=False, ls=":", color="k", lw=0.8))
        ax.annotate(f"{o.height[k]:g}", (o.cx[k], o.cy[k]), ha="center", va="center", fontsize=7, color="w")
    ax.set_xlim(*scenario.terrain.x_range)
    ax.set_ylim(*scenario.terrain.y_range)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return cs


def plot_top(
    scenario: Scenario,
    waypoints_abs: FloatArray,
    flight: FloatArray | None,
    path: str | os.PathLike[str],
    title: str = "",
) -> None:
    """Paper Fig. 10: contours, obstacle discs with the threat ring (label: height), the path."""
    fig = Figure(figsize=(8, 7))
    ax = fig.subplots()
    cs = draw_top(ax, scenario)
    fig.colorbar(cs, ax=ax, label="ground elevation (m)", shrink=0.8)
    ax.plot(waypoints_abs[:, 0], waypoints_abs[:, 1], color="#333", lw=1.0, ls=":", label="waypoint polyline")
    if flight is not None:
        ax.plot(flight[:, 0], flight[:, 1], color="#1f4fd1", lw=2.0, label="flight path")
    ax.scatter(waypoints_abs[1:-1, 0], waypoints_abs[1:-1, 1], c="#1f4fd1", s=18, zorder=5)
    ax.scatter(waypoints_abs[0, 0], waypoints_abs[0, 1], marker="s", color="k", s=50, label="start", zorder=6)
    ax.scatter(waypoints_abs[-1, 0], waypoints_abs[-1, 1], marker="o", color="k", s=50, label="goal", zorder=6)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    # Margins as tight_layout leaves them (with room for 5-digit tick labels), without its layout pass.
    fig.subplots_adjust(left=0.11, right=0.981, bottom=0.021, top=0.979)
    fig.savefig(path, **PNG)


def plot_convergence(
    curves: Sequence[tuple[str, FloatArray, FloatArray]], path: str | os.PathLike[str], title: str = ""
) -> None:
    """Paper Fig. 8: best-so-far cost against iterations (and evaluations on the top axis)."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for label, _evals, best in curves:
        finite = np.isfinite(best)
        ax.plot(np.arange(best.size)[finite], best[finite], lw=1.6, label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best cost")
    ax.grid(alpha=0.3)
    if len(curves) == 1:
        evals = np.asarray(curves[0][1], dtype=np.float64)
        iters = np.arange(evals.size, dtype=np.float64)
        sec = ax.secondary_xaxis(
            "top",
            functions=(
                lambda it: np.interp(np.asarray(it, dtype=np.float64), iters, evals),
                lambda ev: np.interp(np.asarray(ev, dtype=np.float64), evals, iters),
            ),
        )
        sec.set_xlabel("fitness evaluations")
    ax.legend()
    ax.set_title(title)
    # tight_layout's margins for tick labels of up to 6 digits on both x axes, without its layout pass.
    fig.subplots_adjust(left=0.15, right=0.94, bottom=0.13, top=0.83)
    fig.savefig(path, **PNG)
