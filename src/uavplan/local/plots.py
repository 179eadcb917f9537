"""Figures of a flight: Fig. 11 style panels (five 3-D moments and a top view) and an animated GIF."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.patches import Circle
from numpy.typing import NDArray

from ..plotting import draw_cylinders_3d, draw_cylinders_top, draw_prisms_3d, draw_prisms_top, obstacles_top
from .globalpath import absolute_point
from .simulate import Flight

FloatArray = NDArray[np.float64]
_MOVING_COLOURS = ("tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
_LABELS = "abcdefghij"


def choose_moments(flight: Flight, count: int = 5) -> list[float]:
    """Times for the panels: each close encounter with a moving sphere, gaps filled evenly, and the end."""
    log = flight.log
    end = float(log.t[-1])
    events: list[float] = []
    for i in range(log.clear_moving.shape[1]):
        k = int(np.argmin(log.clear_moving[:, i]))
        if log.clear_moving[k, i] <= flight.params.sense and 0 < log.t[k] < end:
            events.append(float(log.t[k]))
    events = sorted(events)[: count - 1]
    kept: list[float] = []
    for e in events:  # encounters closer than 3 s apart share a panel
        if not kept or e - kept[-1] >= 3.0:
            kept.append(e)
    moments = [*kept, end]
    while len(moments) < count:
        bounds = [0.0, *moments]
        gaps = np.diff(bounds)
        g = int(np.argmax(gaps))
        moments.insert(g, float(bounds[g] + gaps[g] / 2.0))
    return [round(m / flight.limits.dt) * flight.limits.dt for m in moments]


def _sphere_mesh(centre: FloatArray, radius: float, n: int = 14) -> tuple[FloatArray, FloatArray, FloatArray]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    return (
        centre[0] + radius * np.cos(u) * np.sin(v),
        centre[1] + radius * np.sin(u) * np.sin(v),
        centre[2] + radius * np.cos(v),
    )


def _draw_static_3d(ax: Any, flight: Flight, terrain: tuple[FloatArray, FloatArray, FloatArray]) -> None:
    # Draw in the order given (terrain, cylinders, paths, spheres): mplot3d's depth sort hides the paths otherwise.
    ax.computed_zorder = False
    x, y, z = terrain
    ax.plot_surface(x, y, z, cmap="terrain", linewidth=0, antialiased=False, alpha=0.9, rstride=1, cstride=1, zorder=1)
    draw_cylinders_3d(ax, flight.scenario, alpha=0.3, colour="tab:gray")
    draw_prisms_3d(ax, flight.scenario.prisms, colour="tab:gray", alpha=0.3)
    gp = flight.path.points
    ax.plot(gp[:, 0], gp[:, 1], gp[:, 2], "k--", lw=1.2, zorder=3)
    start = absolute_point(flight.scenario, flight.scenario.start)
    goal = absolute_point(flight.scenario, flight.scenario.goal)
    ax.scatter(*start, color="green", s=25, depthshade=False, zorder=6)
    ax.scatter(*goal, color="magenta", marker="*", s=60, depthshade=False, zorder=6)
    sc = flight.scenario
    ax.set_xlim(*sc.terrain.x_range)
    ax.set_ylim(*sc.terrain.y_range)
    ax.set_zlim(float(z.min()), _z_top(flight))
    ax.set_xlabel(f"x ({sc.terrain.unit})", fontsize=7, labelpad=-4)
    ax.set_ylabel(f"y ({sc.terrain.unit}, +y south)", fontsize=7, labelpad=-4)
    ax.set_zlabel("altitude (m)", fontsize=7, labelpad=-4)
    ax.tick_params(labelsize=6, pad=-2)
    ax.view_init(elev=42, azim=-60)


def _z_top(flight: Flight) -> float:
    tops = [float(flight.log.pos[:, 2].max()), float(flight.path.points[:, 2].max())]
    return max(*tops, obstacles_top(flight.scenario)) + 20.0


def _draw_top(ax: Any, flight: Flight, moments: list[float]) -> None:
    sc, log = flight.scenario, flight.log
    elev = sc.terrain.elevation
    ax.imshow(elev, cmap="terrain", origin="lower", extent=sc.terrain.raster_extent())
    draw_cylinders_top(ax, sc.obstacles, colour="tab:gray", alpha=0.55, edge="k", lw=1.0)
    draw_prisms_top(ax, sc.prisms, colour="tab:gray", alpha=0.55, label=False, edge="k")
    gp = flight.path.points
    ax.plot(gp[:, 0], gp[:, 1], "k--", lw=1.3, label="global path (ACOSRA$_R$)")
    ax.plot(log.pos[:, 0], log.pos[:, 1], "b-", lw=1.6, label="flown (DWA)")
    tracks = flight.moving.positions(log.t)  # (N, M, 3)
    for i, name in enumerate(flight.moving.names):
        col = _MOVING_COLOURS[i % len(_MOVING_COLOURS)]
        label = "moving sphere track (circle: closest approach)" if i == 0 else None
        ax.plot(tracks[:, i, 0], tracks[:, i, 1], ":", color=col, lw=1.2, label=label)
        k = int(np.argmin(log.clear_moving[:, i]))
        ax.add_patch(Circle(tuple(tracks[k, i, :2]), flight.moving.radius[i], fill=False, edgecolor=col, lw=1.5))
        ax.plot(*log.pos[k, :2], "o", color=col, ms=4)
        ax.annotate(
            f"{name} closest {log.clear_moving[k, i]:.1f} m @ {log.t[k]:.1f} s",
            tracks[k, i, :2],
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=6,
            color=col,
        )
    for j, m in enumerate(moments):
        k = min(round(m / flight.limits.dt), log.t.shape[0] - 1)
        ax.plot(*log.pos[k, :2], "wo", ms=5, mec="b")
        ax.annotate(f"T{_LABELS[j]}", log.pos[k, :2], xytext=(-10, -10), textcoords="offset points", fontsize=7)
    start = absolute_point(sc, sc.start)
    goal = absolute_point(sc, sc.goal)
    ax.plot(*start[:2], "s", color="green", ms=6, label="start")
    ax.plot(*goal[:2], "*", color="magenta", ms=10, label="goal")
    ax.set_xlim(*sc.terrain.x_range)
    ax.set_ylim(*sc.terrain.y_range[::-1])  # north up, as plotting.plot_top
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({sc.terrain.unit})", fontsize=8)
    ax.set_ylabel(f"y ({sc.terrain.unit}, +y south)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="lower right")


def plot_flight(flight: Flight, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """fly.png: the flight at five moments Ta..Te in 3-D, and a top view of the whole flight."""
    moments = choose_moments(flight)
    log = flight.log
    terrain = flight.scenario.terrain.grid(70)
    fig = plt.figure(figsize=(15, 9.5))
    m = flight.metrics
    unit = flight.scenario.terrain.unit
    fig.suptitle(
        f"{flight.scenario.name}: ACOSRA$_R$ global path + DWA  |  reached {m['reached_goal']}, "
        f"{m['time_s']:.1f} s, {m['flown_length_m']:.0f} {unit}, "
        f"min clearance {m['min_clearance_m']['overall']:.1f} {unit}, "
        f"max deviation {m['max_deviation_m']:.1f} {unit}, collisions {m['collisions']}",
        fontsize=10,
    )
    for j, moment in enumerate(moments):
        ax = fig.add_subplot(2, 3, j + 1, projection="3d")
        _draw_static_3d(ax, flight, terrain)
        k = min(round(moment / flight.limits.dt), log.t.shape[0] - 1)
        ax.plot(log.pos[: k + 1, 0], log.pos[: k + 1, 1], log.pos[: k + 1, 2], "b-", lw=2.0, zorder=5)
        ax.scatter(*log.pos[k], color="blue", s=18, depthshade=False, zorder=6)
        centres = flight.moving.positions(log.t[k])
        for i in range(flight.moving.count):
            ax.plot_surface(
                *_sphere_mesh(centres[i], float(flight.moving.radius[i])),
                color=_MOVING_COLOURS[i % len(_MOVING_COLOURS)],
                alpha=0.8,
                linewidth=0,
                zorder=4,
            )
        near = float(log.clearance[k])
        ax.set_title(f"T{_LABELS[j]} = {log.t[k]:.1f} s   (nearest clearance {near:.1f} {unit})", fontsize=9)
    ax = fig.add_subplot(2, 3, 6)
    _draw_top(ax, flight, moments)
    ax.set_title("top view", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.05, top=0.92, wspace=0.05, hspace=0.12)
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def animate_flight(flight: Flight, path: str | os.PathLike[str], frames: int = 50, dpi: int = 70) -> Path:
    """fly.gif: 3-D view and top view, ``frames`` frames evenly spread over the flight (PillowWriter)."""
    log = flight.log
    idx = np.unique(np.linspace(0, log.t.shape[0] - 1, max(2, frames)).round().astype(int))
    fig = plt.figure(figsize=(10, 4.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    _draw_static_3d(ax3, flight, flight.scenario.terrain.grid(35))
    ax2 = fig.add_subplot(1, 2, 2)
    sc = flight.scenario
    ax2.imshow(
        sc.terrain.elevation,
        cmap="terrain",
        origin="lower",
        extent=sc.terrain.raster_extent(),
    )
    draw_cylinders_top(ax2, sc.obstacles, colour="tab:gray", alpha=0.55, edge="k", lw=1.0)
    draw_prisms_top(ax2, sc.prisms, colour="tab:gray", alpha=0.55, label=False, edge="k")
    ax2.plot(flight.path.points[:, 0], flight.path.points[:, 1], "k--", lw=1)
    ax2.set_xlim(*sc.terrain.x_range)
    ax2.set_ylim(*sc.terrain.y_range)
    ax2.set_aspect("equal")
    ax2.tick_params(labelsize=6)
    (line3,) = ax3.plot([], [], [], "b-", lw=2, zorder=5)
    (line2,) = ax2.plot([], [], "b-", lw=1.5)
    (dot2,) = ax2.plot([], [], "bo", ms=4)
    discs = [
        Circle((0, 0), r, fill=False, edgecolor=_MOVING_COLOURS[i % 6], lw=1.5)
        for i, r in enumerate(flight.moving.radius)
    ]
    for disc in discs:
        ax2.add_patch(disc)
    spheres: list[Any] = []
    title = fig.suptitle("", fontsize=9)

    def update(k: int) -> list[Any]:
        line3.set_data_3d(log.pos[: k + 1, 0], log.pos[: k + 1, 1], log.pos[: k + 1, 2])
        line2.set_data(log.pos[: k + 1, 0], log.pos[: k + 1, 1])
        dot2.set_data([log.pos[k, 0]], [log.pos[k, 1]])
        while spheres:
            spheres.pop().remove()
        centres = flight.moving.positions(log.t[k])
        for i in range(flight.moving.count):
            discs[i].center = (float(centres[i, 0]), float(centres[i, 1]))
            spheres.append(
                ax3.plot_surface(
                    *_sphere_mesh(centres[i], float(flight.moving.radius[i]), 10),
                    color=_MOVING_COLOURS[i % 6],
                    alpha=0.85,
                    linewidth=0,
                    zorder=4,
                )
            )
        title.set_text(
            f"{flight.scenario.name}   t = {log.t[k]:.1f} s   clearance {log.clearance[k]:.1f} "
            f"{flight.scenario.terrain.unit}"
        )
        return [line3, line2, dot2, *discs, *spheres, title]

    anim = FuncAnimation(fig, update, frames=[int(i) for i in idx], blit=False)
    out = Path(path)
    anim.save(out, writer=PillowWriter(fps=8), dpi=dpi)
    plt.close(fig)
    return out
