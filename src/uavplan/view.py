"""The interactive 3-D view: a self-contained HTML page (plotly, its JavaScript embedded, no network needed).

Terrain surface (downsampled), the cylinders and their R + D shells, the prisms extruded, the start and goal, and per
plan its waypoints and flown path with hover read-outs of height above ground and clearance to
the nearest obstacle. Several plans of one scenario share a page, to compare algorithms. The y
axis is reversed so that north is up (map y runs south, as DEM rows do). plotly is the optional
extra ``view``.

The figure is built as plain dicts and written by ``plotly.io.to_html`` without validation: the dicts
are exactly what plotly's validation would make of them (a test checks that), but building and
validating ``plotly.graph_objects`` costs more than the rest of ``plan --out`` put together.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ExportError
from .files import write_text_atomic
from .prism_mesh import MAX_TRIANGULATED, face_outline, triangulate
from .scenario import Scenario, prisms_to_list
from .trajectory import nearest_obstacle
from .world.georef import elevation_sha256

FloatArray = NDArray[np.float64]
VIEW_HINT = "pip install 'uavplan[view]'"
SURFACE_CELLS = 150
CYLINDER_SIDES = 40
PRISM_COLOUR = "#6b4c9a"
COLOURS = ("#1f4fd1", "#d1371f", "#1fa34a", "#9b1fd1", "#d18a1f", "#1fb8c9", "#7a7a7a", "#c91f8c")
#: Set on <body> once plotly has drawn the page: the number of traces (the browser test reads it).
DRAWN_ATTRIBUTE = "data-uavplan-traces"
PAGE_CONFIG = {"displaylogo": False, "responsive": True}
PLOT_ID = "uavplan-view"


@dataclass(frozen=True)
class Curve:
    """One polyline to draw: its legend name, points (absolute altitude), whether to mark vertices, colour."""

    name: str
    points: FloatArray
    markers: bool
    colour: str
    group: str


def _plotly_package() -> Path:
    """The installed plotly package's folder (found without importing it), or a one-line error."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise ExportError(f"the interactive view needs plotly ({VIEW_HINT})")
    return Path(next(iter(spec.submodule_search_locations)))


def plotly_template() -> dict[str, Any]:
    """plotly's default template ("plotly"), which a validated figure carries in its layout."""
    path = _plotly_package() / "package_data" / "templates" / "plotly.json"
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise ExportError(f"cannot read plotly's template {path}: {exc} ({VIEW_HINT})") from None


def _cylinder_mesh(scenario: Scenario, extra: float) -> tuple[FloatArray, NDArray[np.int64], list[str]]:
    """Vertices, triangles and per-vertex hover text of every cylinder (radius R + extra), side and top."""
    o = scenario.obstacles
    theta = np.linspace(0.0, 2.0 * math.pi, CYLINDER_SIDES, endpoint=False)
    verts, tris, text = [], [], []
    base_index = 0
    for k in range(o.count):
        r = float(o.radius[k] + extra)
        ring_x = o.cx[k] + r * np.cos(theta)
        ring_y = o.cy[k] + r * np.sin(theta)
        bottom = np.stack([ring_x, ring_y, np.full_like(theta, o.base[k])], axis=1)
        top = np.stack([ring_x, ring_y, np.full_like(theta, o.top[k])], axis=1)
        centre = np.array([[o.cx[k], o.cy[k], o.top[k]]])
        verts.append(np.vstack([bottom, top, centre]))
        n = CYLINDER_SIDES
        i = np.arange(n)
        j = (i + 1) % n
        b, t, c = base_index + i, base_index + n + i, base_index + 2 * n
        bj, tj = base_index + j, base_index + n + j
        tris += [np.stack([b, bj, t], 1), np.stack([bj, tj, t], 1), np.stack([t, tj, np.full(n, c)], 1)]
        label = (
            f"obstacle {k}: radius {o.radius[k]:g}{f' (+{extra:g})' if extra else ''}, "
            f"base {o.base[k]:g} m, top {o.top[k]:g} m"
        )
        text += [label] * (2 * n + 1)
        base_index += 2 * n + 1
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), []
    return np.vstack(verts), np.vstack(tris).astype(np.int64), text


def _prism_mesh(scenario: Scenario) -> tuple[FloatArray, NDArray[np.int64], list[str]]:
    """Vertices, triangles and per-vertex hover text of every prism: walls (two triangles per ring edge) and the
    top face (holes open; left open above :data:`MAX_TRIANGULATED` vertices)."""
    pr = scenario.prisms
    verts: list[FloatArray] = []
    tris: list[NDArray[np.int64]] = []
    text: list[str] = []
    first = 0
    for p in range(pr.count):
        base, top = float(pr.base[p]), float(pr.top[p])
        label = f"{pr.names[p]}: base {base:g} m, top {top:g} m" + (f", pad {pr.pad[p]:g}" if pr.pad[p] else "")
        for ring in pr.rings(p):
            n = ring.shape[0]
            verts += [np.column_stack([ring, np.full(n, base)]), np.column_stack([ring, np.full(n, top)])]
            i = np.arange(n)
            j = (i + 1) % n
            b, bj, t, tj = first + i, first + j, first + n + i, first + n + j
            tris += [np.stack([b, bj, t], 1), np.stack([bj, tj, t], 1)]
            first += 2 * n
        outline = face_outline(pr, p)
        if outline.shape[0] <= MAX_TRIANGULATED:
            verts.append(np.column_stack([outline, np.full(outline.shape[0], top)]))
            tris.append(first + triangulate(outline))
            first += outline.shape[0]
        text += [label] * (first - len(text))
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), []
    return np.vstack(verts), np.vstack(tris).astype(np.int64), text


def _mesh_trace(
    v: FloatArray, tri: NDArray[np.int64], text: list[str], colour: str, opacity: float, name: str
) -> dict[str, Any]:
    """A plotly mesh3d trace of vertices, triangles and per-vertex hover text."""
    return {
        "type": "mesh3d",
        "x": v[:, 0],
        "y": v[:, 1],
        "z": v[:, 2],
        "i": tri[:, 0],
        "j": tri[:, 1],
        "k": tri[:, 2],
        "color": colour,
        "opacity": opacity,
        "name": name,
        "showlegend": True,
        "text": text,
        "hovertemplate": "%{text}<extra></extra>",
        "flatshading": True,
    }


def _hover(scenario: Scenario, pts: FloatArray) -> FloatArray:
    """(n, 3) per point: height above ground, clearance to the nearest cylinder (R), to its R + D shell."""
    terrain = scenario.terrain
    x, y = terrain.clamp(pts[:, 0], pts[:, 1])
    above = pts[:, 2] - terrain.height_at(x, y, check=False)
    nearest, _, which = nearest_obstacle(scenario, pts)
    if which is None:
        nearest = np.full(pts.shape[0], np.nan)
    return np.stack([above, nearest, nearest - scenario.cost.uav_size], axis=1)


def figure_spec(scenario: Scenario, curves: Sequence[Curve], title: str = "") -> dict[str, Any]:
    """The plotly figure of a scenario and the curves drawn over it, as plain dicts (arrays as numpy arrays)."""
    # plotly's ColorBrewer "RdYlGn", the terrain colours of the PNG figures (plotting.TERRAIN_CMAP), spelled out
    # because the page is written unvalidated and plotly.js itself knows no such name.
    from _plotly_utils.colors.colorbrewer import RdYlGn

    gx, gy, gz = scenario.terrain.grid(SURFACE_CELLS)
    terrain_colours = [[i / (len(RdYlGn) - 1), c] for i, c in enumerate(RdYlGn)]
    traces: list[dict[str, Any]] = [
        {
            "type": "surface",
            "x": gx[0],
            "y": gy[:, 0],
            "z": gz,
            "colorscale": terrain_colours,
            "showscale": False,
            "opacity": 0.95,
            "name": "terrain",
            "hovertemplate": "x %{x:.0f}, y %{y:.0f}<br>ground %{z:.1f} m<extra>terrain</extra>",
        }
    ]
    if scenario.obstacles.count:
        shells = [
            (0.0, "#555555", 0.6, "obstacles (R)"),
            (scenario.cost.uav_size, "#e0a000", 0.15, f"R + D shell (D = {scenario.cost.uav_size:g})"),
        ]
        margin = scenario.safety.obstacle_margin
        if margin > 0:
            shells.append(
                (
                    scenario.cost.uav_size + margin,
                    "#d03030",
                    0.08,
                    f"R + D + margin shell (margin = {margin:g} {scenario.terrain.unit})",
                )
            )
        for extra, colour, opacity, name in shells:
            traces.append(_mesh_trace(*_cylinder_mesh(scenario, extra), colour, opacity, name))
    if scenario.prisms.count:
        traces.append(_mesh_trace(*_prism_mesh(scenario), PRISM_COLOUR, 0.6, "prisms (zones, buildings)"))
    ground = scenario.terrain.height_at(
        np.array([scenario.start[0], scenario.goal[0]]), np.array([scenario.start[1], scenario.goal[1]])
    )
    ends = np.array([scenario.start, scenario.goal], dtype=np.float64)
    ends[:, 2] += ground
    traces.append(
        {
            "type": "scatter3d",
            "x": ends[:, 0],
            "y": ends[:, 1],
            "z": ends[:, 2],
            "mode": "markers+text",
            "text": ["start", "goal"],
            "marker": {"size": 7, "color": "black", "symbol": ["square", "circle"]},
            "name": "start and goal",
            "hovertemplate": "%{text}: x %{x:.1f}, y %{y:.1f}, %{z:.1f} m<extra></extra>",
        }
    )
    hover = (
        "x %{x:.1f}, y %{y:.1f}, altitude %{z:.1f} m<br>above ground %{customdata[0]:.1f} m"
        "<br>clearance to obstacle %{customdata[1]:.1f} (to R + D %{customdata[2]:.1f})<extra>%{fullData.name}</extra>"
    )
    for c in curves:
        traces.append(
            {
                "type": "scatter3d",
                "x": c.points[:, 0],
                "y": c.points[:, 1],
                "z": c.points[:, 2],
                "mode": "lines+markers" if c.markers else "lines",
                "line": {"color": c.colour, "width": 3 if c.markers else 6, "dash": "dot" if c.markers else "solid"},
                "marker": {"size": 3.5, "color": c.colour},
                "customdata": _hover(scenario, c.points),
                "name": c.name,
                "legendgroup": c.group,
                "hovertemplate": hover,
            }
        )
    t = scenario.terrain
    top = max(float(t.max_elevation), *(float(c.points[:, 2].max()) for c in curves))
    for solids in (scenario.obstacles, scenario.prisms):
        if solids.count:
            top = max(top, float(solids.top.max()))
    layout = {
        "template": plotly_template(),
        "title": {"text": title},
        "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
        "legend": {"x": 0.01, "y": 0.98},
        "scene": {
            "xaxis": {"title": {"text": f"x ({t.unit}, east)"}, "range": [float(v) for v in t.x_range]},
            # Reversed: +y runs south, as DEM rows do, so north is at the top of the page.
            "yaxis": {"title": {"text": f"y ({t.unit}, +y south)"}, "range": [float(v) for v in t.y_range][::-1]},
            "zaxis": {"title": {"text": "altitude (m)"}, "range": [0, top * 1.05]},
            "aspectmode": "manual",
            "aspectratio": {"x": 1.0, "y": t.height / t.width, "z": 0.4},
            "camera": {"eye": {"x": -0.35, "y": -1.45, "z": 1.25}},  # from the south, above: paths over the cylinders
        },
    }
    return {"data": traces, "layout": layout}


def figure(scenario: Scenario, curves: Sequence[Curve], title: str = "") -> Any:
    """The same figure as a validated ``plotly.graph_objects.Figure`` (for a notebook; the page needs none)."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise ExportError(f"the interactive view needs plotly ({VIEW_HINT})") from None
    return go.Figure(figure_spec(scenario, curves, title))


def _typed_arrays(value: Any) -> Any:
    """``value`` with its numeric numpy arrays as plotly.js typed arrays, as plotly's validation makes them."""
    from _plotly_utils.utils import to_typed_array_spec  # plotly's own converter (installed with plotly)

    if isinstance(value, dict):
        return {k: _typed_arrays(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_typed_arrays(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_typed_array_spec(value) if value.dtype.kind in "iuf" and value.size else value.tolist()
    return value


def write_html(fig: Any, path: str | os.PathLike[str]) -> Path:
    """The figure (a :func:`figure_spec` dict or a plotly Figure) as one HTML file with plotly.js embedded
    (written atomically); <body> gets the trace count once plotly has drawn."""
    try:
        import plotly.io  # light: plotly's own page writer, without building plotly.graph_objects
    except ImportError:
        raise ExportError(f"the interactive view needs plotly ({VIEW_HINT})") from None

    spec = _typed_arrays(fig if isinstance(fig, dict) else fig.to_plotly_json())
    script = f"document.body.setAttribute('{DRAWN_ATTRIBUTE}', document.getElementById('{{plot_id}}').data.length);"
    html = plotly.io.to_html(
        spec,
        validate=False,  # the dicts are what validation would make of them (tests/test_view.py checks that)
        include_plotlyjs=True,
        full_html=True,
        config=PAGE_CONFIG,
        post_script=script,
        div_id=PLOT_ID,
    )
    return write_text_atomic(path, html)


def plan_curves(doc: dict[str, Any], label: str, colour: str) -> list[Curve]:
    """The waypoint polyline and the flown (verified) path of one result.json document."""
    which = str((doc.get("safety") or {}).get("flight_path", "polyline"))
    return [
        Curve(f"{label}: waypoints", np.asarray(doc["path_abs"], dtype=np.float64), True, colour, label),
        Curve(
            f"{label}: flight path ({which})", np.asarray(doc["flight_path"], dtype=np.float64), False, colour, label
        ),
    ]


def _signature(scenario: Scenario) -> str:
    prisms = json.dumps(prisms_to_list(scenario.prisms)).encode()
    return (
        elevation_sha256(scenario.terrain)
        + hashlib.sha256(scenario.obstacles.rows().tobytes()).hexdigest()
        + (hashlib.sha256(prisms).hexdigest() if scenario.prisms.count else "")
    )


def write_view_files(results: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str]) -> Path:
    """``uavplan view``: the plans of one or more result.json files on one page."""
    from .resultfile import read_plan_file

    _plotly_package()
    if not results:
        raise ExportError("give at least one result.json")
    plans = [read_plan_file(r) for r in results]
    first = plans[0]
    for p in plans[1:]:
        if _signature(p.scenario) != _signature(first.scenario):
            raise ExportError(
                f"{p.path} is a plan of another map or obstacle set than {first.path}; one page shows one scenario"
            )
    curves: list[Curve] = []
    for i, p in enumerate(plans):
        label = f"{i + 1}. {p.doc.get('algorithm', '?')}" + (
            f" (cost {p.doc['cost']:.1f})" if isinstance(p.doc.get("cost"), int | float) else " (infeasible)"
        )
        curves += plan_curves(p.doc, label, COLOURS[i % len(COLOURS)])
    return write_html(figure_spec(first.scenario, curves, f"{first.scenario.name}: {len(plans)} plan(s)"), out)


def write_plan_view(scenario: Scenario, doc: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """view.html of a plan (``plan --out``)."""
    label = str(doc.get("algorithm", "plan"))
    return write_html(figure_spec(scenario, plan_curves(doc, label, COLOURS[0]), f"{scenario.name} · {label}"), path)


def write_flight_view(flight: Any, path: str | os.PathLike[str]) -> Path:
    """view.html of a simulated flight (a ``uavplan.local.simulate.Flight``, ``fly --out``).

    The global path, the trajectory the DWA flew, and each moving sphere's centre over the flight.
    """
    curves = [
        Curve("global path", np.asarray(flight.path.points, dtype=np.float64), False, COLOURS[0], "global"),
        Curve("flown (DWA)", np.asarray(flight.log.pos, dtype=np.float64), False, COLOURS[1], "flown"),
    ]
    tracks = np.asarray(flight.moving.positions(flight.log.t), dtype=np.float64)  # (steps, spheres, 3)
    for i, name in enumerate(flight.moving.names):
        label = f"{name}: moving sphere centre (radius {flight.moving.radius[i]:g})"
        curves.append(Curve(label, tracks[:, i], False, COLOURS[(i + 2) % len(COLOURS)], f"moving {name}"))
    return write_html(figure_spec(flight.scenario, curves, f"{flight.scenario.name} · DWA flight"), path)


__all__ = [
    "DRAWN_ATTRIBUTE",
    "Curve",
    "figure",
    "figure_spec",
    "plan_curves",
    "write_flight_view",
    "write_html",
    "write_plan_view",
    "write_view_files",
]
