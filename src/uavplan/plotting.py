"""Figures of a planned path: 3-D view (paper Fig. 9), top view (Fig. 10) and convergence (Fig. 8)."""

from __future__ import annotations

import math
import os
import struct
import weakref
import zlib
from collections.abc import Callable, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection, QuadMesh
from matplotlib.colors import LightSource
from matplotlib.figure import Figure  # not pyplot: the figures are only saved, and pyplot takes long to import
from matplotlib.patches import Circle
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from numpy.typing import NDArray

from . import geometry
from .prism_mesh import face_outline, triangulate, walls
from .scenario import Scenario
from .world.obstacles import Cylinders, Prisms

FloatArray = NDArray[np.float64]
TERRAIN_CMAP = "RdYlGn"  # low ground red, high ground green, as in the paper's figures
OBSTACLE_COLOUR = "#7b3fa0"


#: Cells per side of the 3-D terrain surface. The surface is one quad mesh that Agg draws in a single call,
#: so the cost hardly depends on it; 100 shows the DEM's relief where 64 showed visible facets.
SURFACE_CELLS = 100
#: Cells per side of the top view's contour grid.
CONTOUR_CELLS = 200
#: Resolution of the PNGs.
DPI = 110
#: zlib level of the PNGs: 3 is the knee of time against size for these flat-coloured images.
PNG_COMPRESSION = 3


def write_png(rgba: NDArray[np.uint8], path: str | os.PathLike[str], dpi: float) -> None:
    """An (h, w, 4) 8-bit image as a PNG: RGB when it is opaque (as figures are), else RGBA; dpi in pHYs.

    Rows are left unfiltered: for these flat-coloured figures zlib alone encodes about twice as fast as PIL's
    adaptive row filters, into files of about the same size (plan's three figures: 222/158/33 kB against PIL's
    227/186/26 kB).
    """
    height, width = rgba.shape[:2]
    opaque = bool((rgba[..., 3] == 255).all())
    pixels = rgba[..., :3] if opaque else rgba
    rows = np.empty((height, 1 + width * pixels.shape[2]), dtype=np.uint8)
    rows[:, 0] = 0  # PNG filter type 0 (None) on every row
    rows[:, 1:] = pixels.reshape(height, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    per_metre = int(dpi / 0.0254 + 0.5)
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"  # as savefig writes it
    png = b"".join(
        (
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2 if opaque else 6, 0, 0, 0)),
            chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
            chunk(b"IDAT", zlib.compress(rows.data, PNG_COMPRESSION)),
            chunk(b"IEND", b""),
        )
    )
    with open(path, "wb") as fh:
        fh.write(png)


def save_png(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Draw ``fig`` with Agg at its own dpi and write it with :func:`write_png` (the pixels ``savefig`` makes)."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    write_png(np.asarray(canvas.buffer_rgba()), path, fig.dpi)


class TerrainMesh(QuadMesh):
    """A height field in a 3-D axes as one flat-shaded quad mesh, projected at draw time.

    Agg draws a quad mesh in one call, where a Poly3DCollection of the same quads makes and depth-sorts
    one path per quad in Python. Drawn in grid order, rows and columns each running from the far side to
    the near one: along any line of sight the nearer cell of a height field seen from above comes later
    in both, so the painter's order is right without a sort.
    """

    def __init__(self, gx: FloatArray, gy: FloatArray, gz: FloatArray, colours: FloatArray, **kwargs: Any) -> None:
        self._shape = gz.shape
        self._xyz = np.stack([gx.ravel(), gy.ravel(), gz.ravel()])
        self._colours = np.asarray(colours, dtype=np.float64)  # (rows - 1, cols - 1, 4), one per quad
        super().__init__(np.zeros((*gz.shape, 2)), antialiased=False, linewidth=0, edgecolor="none", **kwargs)

    def do_3d_projection(self) -> float:
        """Project the vertices with the axes' current view and order the grid far to near (mplot3d calls this)."""
        axes: Any = self.axes
        px, py, pz = (v.reshape(self._shape) for v in proj3d.proj_transform(*self._xyz, axes.M))
        # Larger projected z is farther (mplot3d draws the largest first); the far side goes first.
        rows = slice(None, None, -1) if pz[0].mean() < pz[-1].mean() else slice(None)
        cols = slice(None, None, -1) if pz[:, 0].mean() < pz[:, -1].mean() else slice(None)
        self._coordinates = np.stack([px[rows, cols], py[rows, cols]], axis=-1)
        self.set_facecolor(self._colours[rows, cols].reshape(-1, 4))  # type: ignore[arg-type]
        return float(pz.min())


def draw_terrain_3d(ax: Any, scenario: Scenario, max_cells: int = SURFACE_CELLS) -> None:
    """Shaded terrain surface coloured by altitude, from a downsampled grid."""
    gx, gy, gz = scenario.terrain.grid(max_cells)
    cmap = colormaps[TERRAIN_CMAP]
    shade = LightSource(azdeg=315, altdeg=45).shade(gz, cmap=cmap, vert_exag=2.0, blend_mode="soft")
    # Each quad takes the colour of its first corner, as plot_surface(facecolors=shade) colours them.
    ax.add_collection(TerrainMesh(gx, gy, gz, shade[:-1, :-1], zorder=1), autolim=False)


#: Side quads of all cylinders in a 3-D view at most, down to 8 facets a cylinder: a map of thousands draws each one
#: a few pixels wide, and mplot3d sorts and draws every quad of every panel in Python.
CYLINDER_QUADS = 20_000


def draw_cylinders_3d(
    ax: Any, scenario: Scenario, alpha: float = 0.55, colour: str = OBSTACLE_COLOUR, facets: int | None = None
) -> None:
    """The obstacles as cylinders from their base to their top: shaded sides and the top rim; ``facets`` per cylinder
    (None: 24, fewer on maps of many cylinders, see :data:`CYLINDER_QUADS`).

    One collection of side quads and one of rims for all cylinders (thousands of artists otherwise, and
    mplot3d then depth-sorts the quads of neighbouring cylinders against each other), as for the prisms.
    """
    o = scenario.obstacles
    if not o.count:
        return
    if facets is None:
        facets = min(24, max(8, CYLINDER_QUADS // o.count))
    theta = np.linspace(0, 2 * np.pi, facets + 1)
    xs = o.cx[:, None] + o.radius[:, None] * np.cos(theta)
    ys = o.cy[:, None] + o.radius[:, None] * np.sin(theta)
    bottom = np.stack([xs, ys, np.broadcast_to(o.base[:, None], xs.shape)], axis=2)
    top = np.stack([xs, ys, np.broadcast_to(o.top[:, None], xs.shape)], axis=2)
    # The side quads plot_surface makes of the two rings (same corner order, so the same normals and shading),
    # without its Python polygon loop and its rescaling of the view (the callers set the limits).
    sides = np.stack([bottom[:, :-1], bottom[:, 1:], top[:, 1:], top[:, :-1]], axis=2).reshape(-1, 4, 3)
    body = Poly3DCollection(sides, facecolors=colour, alpha=alpha, linewidth=0, shade=True, zorder=2)
    ax.add_collection3d(body, autolim=False)
    ax.add_collection3d(Line3DCollection(top, colors=colour, linewidths=0.8, zorder=2), autolim=False)


def draw_cylinders_top(
    ax: Any,
    cylinders: Cylinders,
    radii: FloatArray | None = None,
    *,
    fill: bool = True,
    colour: str = OBSTACLE_COLOUR,
    alpha: float = 0.6,
    edge: str = "none",
    lw: float = 0.0,
    ls: str = "-",
) -> None:
    """Discs (or, ``fill=False``, rings) of ``radii`` (the cylinders' own by default) around the cylinders' axes in
    a top view: one collection, not an artist per cylinder, and no growth of the data limits (the caller sets them)."""
    if not cylinders.count:
        return
    r = cylinders.radius if radii is None else radii
    circles = [
        Circle((x, y), rad) for x, y, rad in zip(cylinders.cx.tolist(), cylinders.cy.tolist(), r.tolist(), strict=True)
    ]
    face = colour if fill else "none"
    edgecolor = (colour if edge == "none" else edge) if (lw > 0 or not fill) else "none"
    ax.add_artist(
        PatchCollection(circles, facecolors=face, edgecolors=edgecolor, alpha=alpha, linewidths=lw, linestyles=ls)
    )


#: The 3-D faces and rims of each Prisms drawn so far (a figure of several panels draws the same ones in each).
_PRISM_MESHES: weakref.WeakKeyDictionary[Prisms, tuple[list[FloatArray], list[FloatArray]]] = (
    weakref.WeakKeyDictionary()
)


def _prism_mesh(prisms: Prisms) -> tuple[list[FloatArray], list[FloatArray]]:
    """The walls and top faces (holes open) of the prisms, and the rims of their top faces; built once per Prisms."""
    cached = _PRISM_MESHES.get(prisms)
    if cached is not None:
        return cached
    faces: list[FloatArray] = []
    rims: list[FloatArray] = []
    for p in range(prisms.count):
        top = float(prisms.top[p])
        faces.extend(walls(prisms, p))
        outline = face_outline(prisms, p)
        faces.append(np.hstack([outline, np.full((outline.shape[0], 1), top)]))
        for ring in prisms.rings(p):
            closed = np.vstack([ring, ring[:1]])
            rims.append(np.hstack([closed, np.full((closed.shape[0], 1), top)]))
    _PRISM_MESHES[prisms] = faces, rims
    return faces, rims


def draw_prisms_3d(
    ax: Any, prisms: Prisms, colour: str = OBSTACLE_COLOUR, alpha: float = 0.55, zorder: int = 2
) -> None:
    """The prisms extruded from their base to their top: shaded walls, the top face (holes open) and its rims.

    One collection of faces and one of rims for all prisms (a city's buildings are thousands of artists
    otherwise), so mplot3d also depth-sorts the faces of neighbouring prisms against each other.
    """
    if not prisms.count:
        return
    faces, rims = _prism_mesh(prisms)
    body = Poly3DCollection(faces, facecolors=colour, alpha=alpha, linewidth=0, shade=True, zorder=zorder)
    ax.add_collection3d(body, autolim=False)
    ax.add_collection3d(Line3DCollection(rims, colors=colour, linewidths=0.8, zorder=zorder), autolim=False)


def obstacles_top(scenario: Scenario) -> float:
    """The highest top face of the scenario's cylinders and prisms (0 with none)."""
    tops = [float(o.top.max()) for o in (scenario.obstacles, scenario.prisms) if o.count]
    return max(tops, default=0.0)


#: Prisms labelled with their height in a top view at most (more labels only cover each other).
MAX_LABELLED = 60


def draw_prisms_top(
    ax: Any, prisms: Prisms, colour: str = OBSTACLE_COLOUR, alpha: float = 0.6, label: bool = True, edge: str = "none"
) -> None:
    """The prisms' footprints seen from above: filled (holes open), outlined, each labelled with its height
    (up to :data:`MAX_LABELLED` prisms); one collection of fills and one of outlines."""
    if not prisms.count:
        return
    outlines = [face_outline(prisms, p) for p in range(prisms.count)]
    rings = [np.vstack([r, r[:1]]) for p in range(prisms.count) for r in prisms.rings(p)]
    # add_artist, not add_collection: the limits are the map's, set by the caller.
    ax.add_artist(PolyCollection(outlines, facecolors=colour, alpha=alpha, linewidths=0))
    ax.add_artist(LineCollection(rings, colors=colour if edge == "none" else edge, linewidths=0.9))
    if not label or prisms.count > MAX_LABELLED:
        return
    for p, outline in enumerate(outlines):
        # At the centroid of the face's largest triangle: inside the footprint even when it is concave.
        tri = outline[triangulate(outline)]
        if tri.shape[0]:
            u, v = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
            area = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
            cx, cy = tri[int(np.argmax(area))].mean(axis=0)
            ax.text(cx, cy, f"{prisms.height[p]:g}", ha="center", va="center", fontsize=7, color="w")


#: Point-edge pairs the top view's prism rings may cost; beyond it they are drawn on a coarser grid.
RING_BUDGET = 5_000_000


def _prism_rings_top(ax: Any, scenario: Scenario, gx: FloatArray, gy: FloatArray, threat_ring: bool) -> None:
    """The prisms' threat ring (D + L beyond the footprint) and keep-out ring (D + margin), as contours of the
    horizontal distance to the nearest footprint on the top view's grid."""
    c, margin = scenario.cost, scenario.safety.obstacle_margin
    levels = [(c.uav_size + c.danger_distance, "--", OBSTACLE_COLOUR, 0.9)] if threat_ring else []
    if margin > 0:
        levels.append((c.uav_size + margin, ":", "k", 0.8))
    if not levels or not scenario.prisms.count:
        return
    pr = scenario.prisms
    edges = pr.edges()[0].shape[0]
    if gx.size * edges > RING_BUDGET:
        # The distance field costs cells x edges: a city's buildings get the rings on a coarser grid.
        cells = int(math.sqrt(RING_BUDGET / edges))
        if cells < 20:
            return
        gx, gy, _ = scenario.terrain.grid(cells)
    gap = (geometry.footprint_distance(pr, gx, gy) - pr.pad).min(axis=-1)
    for level, style, colour, lw in levels:
        ax.contour(gx, gy, gap, levels=[level], colors=colour, linestyles=style, linewidths=lw)


def finish_3d(ax: Any, scenario: Scenario, zmax: float) -> None:
    """Map extent, altitude range, axis labels and the paper's viewing angle of a 3-D axes."""
    ax.set_xlim(*scenario.terrain.x_range)
    ax.set_ylim(*scenario.terrain.y_range)
    ax.set_zlim(0, zmax)
    unit = scenario.terrain.unit
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit}, +y south)")
    ax.set_zlabel("altitude (m)")
    ax.view_init(elev=38, azim=-125)


def plot_3d(
    scenario: Scenario,
    waypoints_abs: FloatArray,
    flight: FloatArray | None,
    path: str | os.PathLike[str],
    title: str = "",
) -> None:
    """Paper Fig. 9: terrain, cylinders and prisms, the flight path and its coloured waypoints."""
    fig = Figure(figsize=(9, 7), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    # Layers in zorder (terrain, cylinders, path, markers), as in the flight figures: mplot3d's own depth order
    # of whole artists would hide most of the path under the terrain surface.
    ax.computed_zorder = False
    draw_terrain_3d(ax, scenario)
    draw_cylinders_3d(ax, scenario)
    draw_prisms_3d(ax, scenario.prisms)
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
    top = max(obstacles_top(scenario), float(curve[:, 2].max()))
    finish_3d(ax, scenario, top * 1.05)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    # What tight_layout finds for a 3-D axes with a one-line title, without its extra layout pass.
    fig.subplots_adjust(left=0.017, right=0.983, bottom=0.021, top=0.948)
    save_png(fig, path)


def draw_top(ax: Any, scenario: Scenario, threat_ring: bool = True, max_cells: int = CONTOUR_CELLS) -> Any:
    """Terrain contours and obstacle discs (with the R + D + L threat ring, and the keep-out ring R + D + margin
    when the scenario has a margin) and prism footprints (with the same rings around them) in map coordinates."""
    gx, gy, gz = scenario.terrain.grid(max_cells)
    cs = ax.contourf(gx, gy, gz, levels=16, cmap=TERRAIN_CMAP, alpha=0.85)
    ax.contour(gx, gy, gz, levels=16, colors="k", linewidths=0.25, alpha=0.5)
    o, c = scenario.obstacles, scenario.cost
    keep_out = scenario.keep_out() if scenario.safety.obstacle_margin > 0 else None
    draw_cylinders_top(ax, o)
    if threat_ring:
        ring = o.radius + c.uav_size + c.danger_distance
        draw_cylinders_top(ax, o, ring, fill=False, alpha=1.0, lw=0.9, ls="--")
    if keep_out is not None:
        draw_cylinders_top(ax, o, keep_out.radius, fill=False, colour="k", alpha=1.0, lw=0.8, ls=":")
    if o.count <= MAX_LABELLED:  # more labels only cover each other
        for k in range(o.count):
            ax.text(o.cx[k], o.cy[k], f"{o.height[k]:g}", ha="center", va="center", fontsize=7, color="w")
    draw_prisms_top(ax, scenario.prisms)
    _prism_rings_top(ax, scenario, gx, gy, threat_ring)
    ax.set_xlim(*scenario.terrain.x_range)
    # Reversed, as in the HTML view: map +y runs south (DEM rows), so north is up and a real map is not mirrored.
    ax.set_ylim(*scenario.terrain.y_range[::-1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({scenario.terrain.unit})")
    ax.set_ylabel(f"y ({scenario.terrain.unit}, +y south)")
    return cs


def plot_top(
    scenario: Scenario,
    waypoints_abs: FloatArray,
    flight: FloatArray | None,
    path: str | os.PathLike[str],
    title: str = "",
) -> None:
    """Paper Fig. 10: contours, obstacle discs with the threat ring (label: height), the path."""
    fig = Figure(figsize=(8, 7), dpi=DPI)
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
    save_png(fig, path)


def extrapolating(xp: FloatArray, fp: FloatArray) -> Callable[[Any], FloatArray]:
    """``np.interp(x, xp, fp)`` for increasing ``xp``, continued beyond both ends along the line through the end points.

    A secondary axis maps every tick of the view, margins included: clamped at the ends, the evaluation
    ticks beyond the last iteration all land on it, one label over the other.
    """
    slope = (fp[-1] - fp[0]) / (xp[-1] - xp[0])

    def f(x: Any) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        inside = np.interp(x, xp, fp)
        below = fp[0] + (x - xp[0]) * slope
        above = fp[-1] + (x - xp[-1]) * slope
        return np.where(x < xp[0], below, np.where(x > xp[-1], above, inside))

    return f


def figure_convergence(curves: Sequence[tuple[str, FloatArray, FloatArray]], title: str = "") -> Figure:
    """Paper Fig. 8: best-so-far cost against iterations (and evaluations on the top axis)."""
    fig = Figure(figsize=(7, 4.5), dpi=DPI)
    ax = fig.subplots()
    for label, _evals, best in curves:
        finite = np.isfinite(best)
        ax.plot(np.arange(best.size)[finite], best[finite], lw=1.6, label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best cost")
    ax.grid(alpha=0.3)
    evals = np.asarray(curves[0][1], dtype=np.float64) if len(curves) == 1 else np.zeros(0)
    if evals.size > 1 and evals[-1] > evals[0]:
        iters = np.arange(evals.size, dtype=np.float64)
        sec = ax.secondary_xaxis("top", functions=(extrapolating(iters, evals), extrapolating(evals, iters)))
        sec.set_xlabel("fitness evaluations")
    ax.legend()
    ax.set_title(title)
    # tight_layout's margins for tick labels of up to 6 digits on both x axes, without its layout pass.
    fig.subplots_adjust(left=0.15, right=0.94, bottom=0.13, top=0.83)
    return fig


def plot_convergence(
    curves: Sequence[tuple[str, FloatArray, FloatArray]], path: str | os.PathLike[str], title: str = ""
) -> None:
    """convergence.png: :func:`figure_convergence` as a PNG."""
    save_png(figure_convergence(curves, title), path)
