"""The PNG figures of `plan --out`: the PNG writer, the terrain mesh's drawing order, the convergence axes."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.colors import LightSource
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from PIL import Image

from uavplan import plotting
from uavplan.planner import plan_path
from uavplan.scenario import Cylinders, Scenario, default_scenario
from uavplan.world.terrain import Terrain


@pytest.fixture(scope="module")
def small_plan():
    return plan_path(default_scenario(), "acosrar", pop_size=30, iterations=12, seed=4)


@pytest.mark.parametrize("opaque", [True, False])
def test_write_png_round_trips_the_pixels(tmp_path: Path, opaque: bool) -> None:
    rgba = np.random.default_rng(1).integers(0, 256, (37, 53, 4), dtype=np.uint8)
    if opaque:
        rgba[..., 3] = 255
    plotting.write_png(rgba, tmp_path / "a.png", 110)
    with Image.open(tmp_path / "a.png") as im:
        assert im.mode == ("RGB" if opaque else "RGBA")
        assert im.info["dpi"] == pytest.approx((110, 110), abs=0.01)
        assert im.info["Software"].startswith("Matplotlib version")
        np.testing.assert_array_equal(np.asarray(im), rgba[..., :3] if opaque else rgba)


def test_save_png_writes_the_pixels_savefig_makes(tmp_path: Path, small_plan) -> None:
    res = small_plan.result
    curves = [(res.algorithm, res.history_evaluations.astype(float), res.history)]
    plotting.save_png(plotting.figure_convergence(curves, "t"), tmp_path / "ours.png")
    fig = plotting.figure_convergence(curves, "t")
    fig.savefig(tmp_path / "mpl.png", dpi=fig.dpi)
    with Image.open(tmp_path / "ours.png") as ours, Image.open(tmp_path / "mpl.png") as ref:
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(ref.convert("RGB")))


def test_plan_figures_are_whole_pictures(tmp_path: Path, small_plan) -> None:
    sc, res = small_plan.scenario, small_plan.result
    plotting.plot_3d(sc, small_plan.points_abs, small_plan.flight_path, tmp_path / "v.png", "t")
    plotting.plot_top(sc, small_plan.points_abs, small_plan.flight_path, tmp_path / "t.png", "t")
    plotting.plot_convergence([(res.algorithm, res.history_evaluations.astype(float), res.history)], tmp_path / "c.png")
    for name, size in (("v", (990, 770)), ("t", (880, 770)), ("c", (770, 495))):
        with Image.open(tmp_path / f"{name}.png") as im:
            px = np.asarray(im)
        assert im.size == size
        assert len(np.unique(px.reshape(-1, 3), axis=0)) > 200, name  # drawn, not a blank page
    with Image.open(tmp_path / "v.png") as im:
        centre = np.asarray(im)[250:600, 250:750].reshape(-1, 3).astype(int)
    # The terrain surface is drawn: much of the middle is coloured (not the white/grey panes).
    assert (np.ptp(centre, axis=1) > 40).mean() > 0.3


def _ridges() -> Scenario:
    """Hills and valleys that hide one another from every side."""
    yy, xx = np.mgrid[0:40, 0:50].astype(float)
    z = 150.0 * (1.0 + np.sin(xx / 3.0)) * (1.0 + np.cos(yy / 3.5)) / 2.0
    return Scenario(
        name="ridges",
        terrain=Terrain(z),
        start=np.array([2.0, 2.0, 50.0]),
        goal=np.array([40.0, 30.0, 50.0]),
        obstacles=Cylinders.from_rows(np.zeros((0, 4))),
    )


@pytest.mark.parametrize("azim", [-125, -30, 60, 150])
def test_terrain_mesh_is_drawn_from_its_far_corner_to_its_near_one(azim: float) -> None:
    """The painter's order of the one-call quad mesh: its first row and column are the farthest from the eye."""
    sc = _ridges()
    fig = Figure(figsize=(4, 3.5), dpi=80)
    ax: Any = fig.add_subplot(projection="3d")
    plotting.draw_terrain_3d(ax, sc)
    plotting.finish_3d(ax, sc, 320.0)
    ax.view_init(elev=38, azim=azim)
    FigureCanvasAgg(fig).draw()
    mesh = ax.collections[0]
    assert isinstance(mesh, plotting.TerrainMesh)
    gx, gy, gz = sc.terrain.grid(plotting.SURFACE_CELLS)
    px, py, _ = (v.reshape(gz.shape) for v in proj3d.proj_transform(gx.ravel(), gy.ravel(), gz.ravel(), ax.M))
    # How far the map's corners are, on the ground (the hills' heights aside).
    _, _, ground = (v.reshape(gz.shape) for v in proj3d.proj_transform(gx.ravel(), gy.ravel(), 0 * gz.ravel(), ax.M))
    drawn = mesh.get_coordinates()
    corners = [(0, 0), (0, -1), (-1, 0), (-1, -1)]

    def corner_of(xy: np.ndarray) -> tuple[int, int]:
        return next(c for c in corners if np.allclose((px[c], py[c]), xy))

    depth = {c: ground[c] for c in corners}
    assert corner_of(drawn[0, 0]) == max(depth, key=depth.__getitem__)  # far corner first
    assert corner_of(drawn[-1, -1]) == min(depth, key=depth.__getitem__)  # near corner last


def test_terrain_mesh_draws_what_depth_sorted_polygons_draw() -> None:
    """Same quads and colours as the Poly3DCollection it replaces (which sorts by mean depth): the same picture
    but for quad edges and the few cells the mean-depth sort gets wrong."""
    sc = _ridges()

    def picture(draw) -> np.ndarray:
        fig = Figure(figsize=(4, 3.5), dpi=80)
        ax: Any = fig.add_subplot(projection="3d")
        draw(ax, sc)
        plotting.finish_3d(ax, sc, 320.0)
        ax.set_axis_off()
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].astype(int)

    def polygons(ax: Any, scenario: Scenario) -> None:
        gx, gy, gz = scenario.terrain.grid(plotting.SURFACE_CELLS)
        shade = LightSource(azdeg=315, altdeg=45).shade(
            gz, cmap=colormaps[plotting.TERRAIN_CMAP], vert_exag=2.0, blend_mode="soft"
        )
        corners = [np.stack([a[:-1, :-1], a[:-1, 1:], a[1:, 1:], a[1:, :-1]], axis=-1) for a in (gx, gy, gz)]
        quads = np.stack(corners, axis=-1).reshape(-1, 4, 3)
        colours = shade[:-1, :-1].reshape(-1, 4)
        ax.add_collection3d(Poly3DCollection(quads, facecolors=colours, edgecolors=colours, lw=0, antialiased=False))

    differ = np.abs(picture(plotting.draw_terrain_3d) - picture(polygons)).max(axis=-1) > 40
    assert differ.mean() < 0.04  # drawn in reverse order, 9 % of the picture differs


def test_convergence_top_axis_ticks_sit_at_their_evaluations_and_do_not_overlap(small_plan) -> None:
    res = small_plan.result
    evals = res.history_evaluations.astype(float)
    fig = plotting.figure_convergence([(res.algorithm, evals, res.history)])
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    (sec,) = ax.child_axes
    lo, hi = ax.get_xlim()
    iters = np.arange(evals.size, dtype=float)
    labels = []
    for tick in sec.xaxis.get_major_ticks():
        ev = tick.get_loc()
        at = plotting.extrapolating(evals, iters)(ev)
        if not lo <= at <= hi:
            continue
        # Where the label is drawn is where the parent axis puts that evaluation's iteration.
        x_display = tick.label2.get_window_extent().x0 + tick.label2.get_window_extent().width / 2
        assert x_display == pytest.approx(ax.transData.transform((at, 0))[0], abs=1.0)
        labels.append(tick.label2.get_window_extent())
    assert len(labels) >= 3
    for a, b in itertools.pairwise(labels):
        assert a.x1 < b.x0  # no two labels overlap


def test_extrapolating_is_interp_inside_and_linear_outside() -> None:
    xp, fp = np.array([0.0, 1.0, 3.0]), np.array([10.0, 20.0, 50.0])
    f = plotting.extrapolating(xp, fp)
    np.testing.assert_allclose(f([0.0, 0.5, 2.0, 3.0]), [10.0, 15.0, 35.0, 50.0])
    np.testing.assert_allclose(f([-1.0, 4.0]), [10.0 - 40.0 / 3.0, 50.0 + 40.0 / 3.0])
    g = plotting.extrapolating(fp, xp)
    np.testing.assert_allclose(g(f(np.linspace(-5.0, 8.0, 27))), np.linspace(-5.0, 8.0, 27))


@pytest.mark.parametrize("which", [0, 3])
def test_cylinders_look_as_plot_surface_drew_them(which: int) -> None:
    """draw_cylinders_3d builds the side quads itself: a cylinder's sides are plot_surface's, pixel for pixel (its
    rim is a line collection in both)."""
    base = default_scenario()
    sc = dataclasses.replace(base, obstacles=base.obstacles.subset(np.array([which])))

    def picture(draw) -> np.ndarray:
        fig = Figure(figsize=(4, 3.5), dpi=80)
        ax: Any = fig.add_subplot(projection="3d")
        ax.computed_zorder = False
        draw(ax)
        plotting.finish_3d(ax, sc, float(sc.obstacles.top.max()) * 1.05)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())

    def surfaces(ax: Any) -> None:
        o = sc.obstacles
        theta = np.linspace(0, 2 * np.pi, 25)
        for k in range(o.count):
            xs = o.cx[k] + o.radius[k] * np.cos(theta)
            ys = o.cy[k] + o.radius[k] * np.sin(theta)
            zz = np.repeat(np.array([o.base[k], o.top[k]])[:, None], theta.size, axis=1)
            ax.plot_surface(
                *(np.tile(xs, (2, 1)), np.tile(ys, (2, 1)), zz),
                color=plotting.OBSTACLE_COLOUR,
                alpha=0.55,
                linewidth=0,
                shade=True,
                zorder=2,
            )
            rim = np.stack([xs, ys, np.full_like(xs, o.top[k])], axis=1)
            ax.add_collection3d(Line3DCollection([rim], colors=plotting.OBSTACLE_COLOUR, linewidths=0.8, zorder=2))

    np.testing.assert_array_equal(picture(lambda ax: plotting.draw_cylinders_3d(ax, sc)), picture(surfaces))


def test_cylinders_and_their_discs_are_one_collection_each_however_many() -> None:
    """A city's thousands of cylinders are two 3-D artists (sides, rims) and one top-view artist per ring kind, not
    artists per cylinder (fly.png took a minute for 5,000: benchmarks/dense_plots.py)."""
    rng = np.random.default_rng(3)
    k = 1500
    rows = np.stack(
        [rng.uniform(20, 380, k), rng.uniform(20, 320, k), np.zeros(k), rng.uniform(1, 3, k), rng.uniform(5, 60, k)], 1
    )
    base = default_scenario()
    sc = dataclasses.replace(base, obstacles=Cylinders.from_rows(rows), start=np.array([1.0, 1.0, 150.0]))
    sc = dataclasses.replace(sc, goal=np.array([399.0, 339.0, 150.0]))
    fig = Figure()
    ax: Any = fig.add_subplot(projection="3d")
    plotting.draw_cylinders_3d(ax, sc)
    assert len(ax.collections) == 2 and not ax.lines
    sides, rims = ax.collections
    FigureCanvasAgg(fig).draw()  # mplot3d projects the quads when it draws
    facets = plotting.CYLINDER_QUADS // k  # fewer facets on a map of many cylinders (pixels wide)
    assert 8 <= facets < 24 and len(sides.get_paths()) == facets * k and len(rims.get_segments()) == k
    top: Any = Figure().add_subplot()
    plotting.draw_top(top, sc)
    patches = [a for a in top.get_children() if isinstance(a, PatchCollection)]
    assert [len(p.get_paths()) for p in patches] == [k, k, k]  # discs, threat rings, keep-out rings
    assert not [t for t in top.texts if t.get_text()]  # heights of 1,500 discs would only cover each other
