"""Prisms downstream of the cost: result.json, the figures, the HTML view, export, the flight-path checks, the DWA
and OMPL validity treat ``scenario.prisms`` as they treat the cylinders.

The map is the default scenario's synthetic hills without its cylinders: a tall wall prism stands across the
straight start-goal line, and a concave L-shaped building with a courtyard (a hole) stands off it.
"""

from __future__ import annotations

import json
from dataclasses import replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavplan.resultfile import read_plan_file
from uavplan.scenario import Cylinders, Prisms, Scenario, default_scenario, prisms_from_list, prisms_to_list

# A wall 160 long and 10 thick across the start-goal line at its middle, from below the lowest ground to far above
# the band (no path can climb over it); its corners are not round numbers so that their floats must read back.
_DIR = np.array([340.0, 280.0]) / np.hypot(340.0, 280.0)
_NORMAL = np.array([-_DIR[1], _DIR[0]])
_MID = np.array([200.0, 170.0])
WALL = [_MID + a * 80.0 * _NORMAL + b * 5.0 * _DIR for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
# An L-shaped (concave) building with a square courtyard, off the straight line.
L_SHAPE = [(300.0, 40.0), (380.0, 40.0), (380.0, 70.0), (330.0, 70.0), (330.0, 120.0), (300.0, 120.0)]
COURTYARD = [(305.0, 45.0), (320.0, 45.0), (320.0, 60.0), (305.0, 60.0)]


def wall_prisms() -> Prisms:
    """The wall (to the sky) and the L building with its courtyard."""
    return Prisms.from_footprints(
        [[np.array(WALL)], [np.array(L_SHAPE), np.array(COURTYARD)]],
        base=np.array([0.0, 50.0]),
        height=np.array([1000.0, 150.5]),
        names=["the wall", "L block"],
    )


@cache
def wall_scenario() -> Scenario:
    """The default scenario's hills and mission with the two prisms in place of its cylinders."""
    return replace(default_scenario(), obstacles=Cylinders.from_rows([]), prisms=wall_prisms())


def _same_prisms(a: Prisms, b: Prisms) -> bool:
    """Bit-identical prisms (every array and name)."""
    return a.names == b.names and all(
        np.array_equal(getattr(a, k), getattr(b, k))
        for k in ("vertices", "ring_start", "prism_ring", "base", "height", "pad")
    )


# ----------------------------------------------------------------------------------------------
# result.json


def test_prism_records_round_trip_exactly_through_json() -> None:
    prisms = wall_prisms().inflated(0.1, 0.0)  # a pad that is not a round number either
    text = json.dumps(prisms_to_list(prisms))
    assert _same_prisms(prisms_from_list(json.loads(text)), prisms)
    assert prisms_from_list([]).count == 0


def test_describe_names_prisms_only_when_there_are_some() -> None:
    assert "prisms" not in default_scenario().describe()  # cylinder-only descriptions (and study hashes) unchanged
    rec = wall_scenario().describe()["prisms"]
    assert [r["name"] for r in rec] == ["the wall", "L block"]
    assert len(rec[1]["rings"]) == 2 and rec[1]["height"] == 150.5


@cache
def _planned(out: Path) -> Path:
    """A small plan of the wall scenario written to ``out``; its result.json."""
    from uavplan.planner import plan_path, write_plan

    plan = plan_path(wall_scenario(), "acosrar", pop_size=20, iterations=3, seed=2)
    write_plan(plan, out, figures=False)
    return out / "result.json"


@pytest.fixture(scope="module")
def result_json(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _planned(tmp_path_factory.mktemp("wallplan"))


def test_result_json_reads_back_the_prisms(result_json: Path) -> None:
    back = read_plan_file(result_json)
    assert _same_prisms(back.scenario.prisms, wall_scenario().prisms)


def test_result_json_without_prisms_still_loads(result_json: Path, tmp_path: Path) -> None:
    doc = json.loads(result_json.read_text(encoding="utf-8"))
    del doc["scenario"]["prisms"]
    old = tmp_path / "result.json"
    old.write_text(json.dumps(doc), encoding="utf-8")
    assert read_plan_file(old).scenario.prisms.count == 0


@pytest.mark.parametrize(
    ("damage", "says"),
    [
        (lambda r: r[0]["rings"][0][1].__setitem__(0, float("nan")), "rings"),
        (lambda r: r[0]["rings"][0].__setitem__(slice(2, None), []), "rings"),
        (lambda r: r[1].__setitem__("height", -1.0), "height"),
        (lambda r: r[1].pop("base"), "base"),
        (lambda r: r[0].__setitem__("name", 3), "name"),
    ],
)
def test_damaged_prism_records_are_refused(result_json: Path, tmp_path: Path, damage, says: str) -> None:  # type: ignore[no-untyped-def]
    from uavplan.errors import ExportError

    doc = json.loads(result_json.read_text(encoding="utf-8"))
    damage(doc["scenario"]["prisms"])
    bad = tmp_path / "result.json"
    bad.write_text(json.dumps(doc, allow_nan=True), encoding="utf-8")
    with pytest.raises(ExportError, match=says):
        read_plan_file(bad)


# ----------------------------------------------------------------------------------------------
# drawing: the meshes, the PNG figures, fly.png, the HTML view


def _triangle_areas(tri: np.ndarray) -> np.ndarray:
    """Signed areas of (T, 3, 2) triangles."""
    u, v = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def _star(rng: np.random.Generator, n: int, centre: tuple[float, float], scale: float) -> np.ndarray:
    """A random star-shaped (generally concave) ring of n vertices."""
    angle = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
    radius = scale * rng.uniform(0.4, 1.0, n)
    return np.column_stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)])


@pytest.mark.parametrize("seed", range(8))
def test_faces_triangulate_into_the_footprint(seed: int) -> None:
    # A concave star with a small square hole at its centre (inside the star's inner radius), and the L block.
    from uavplan.geometry import footprint_distance
    from uavplan.prism_mesh import face_outline, triangulate

    rng = np.random.default_rng(seed)
    star = _star(rng, int(rng.integers(5, 30)), (0.0, 0.0), 10.0)
    hole = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])[:: 1 if seed % 2 else -1]
    prisms = Prisms.from_footprints([[star, hole], [np.array(L_SHAPE), np.array(COURTYARD)]], 0.0, 10.0)
    for p in range(prisms.count):
        outline = face_outline(prisms, p)
        tri = outline[triangulate(outline)]
        areas = _triangle_areas(tri)
        rings = prisms.rings(p)
        want = abs(_shoelace(rings[0])) - abs(_shoelace(rings[1]))
        assert np.all(areas > 0) and np.isclose(areas.sum(), want, rtol=1e-9)
        centres = tri.mean(axis=1)
        assert np.all(footprint_distance(prisms.subset(np.array([p])), centres[:, 0], centres[:, 1]) < 0)


def _shoelace(ring: np.ndarray) -> float:
    """Signed area of a ring."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def test_top_view_fills_footprints_with_their_holes_open() -> None:
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure

    from uavplan.plotting import draw_prisms_top

    ax = Figure().subplots()
    draw_prisms_top(ax, wall_prisms())
    (fills,) = [a for a in ax.get_children() if isinstance(a, PolyCollection)]
    wall, l_face = fills.get_paths()
    assert l_face.contains_point((350.0, 55.0)) and l_face.contains_point((315.0, 100.0))  # both arms
    assert not l_face.contains_point((312.5, 52.5)) and not l_face.contains_point((350.0, 100.0))  # yard, notch
    assert wall.contains_point(tuple(_MID))
    (outlines,) = [a for a in ax.get_children() if isinstance(a, LineCollection)]
    assert len(outlines.get_segments()) == 1 + 2  # one outline per ring
    assert sorted(t.get_text() for t in ax.texts) == ["1000", "150.5"]


def test_3d_view_draws_walls_and_lids() -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from uavplan.plotting import draw_prisms_3d

    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    draw_prisms_3d(ax, wall_prisms())
    FigureCanvasAgg(fig).draw()  # the polygons are projected when drawn
    (faces,) = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    assert len(faces.get_paths()) == 4 + 1 + 10 + 1  # the wall's 4 walls and lid, the block's 6 + 4 and lid
    (rims,) = [c for c in ax.collections if isinstance(c, Line3DCollection)]
    assert len(rims.get_segments()) == 3


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def test_plan_figures_show_the_prisms(tmp_path: Path) -> None:
    from uavplan.plotting import plot_3d, plot_top

    sc = wall_scenario()
    bare = replace(sc, prisms=Prisms.empty())
    pts = _straight(sc)[::40]
    for name, draw in (("view3d", plot_3d), ("top", plot_top)):
        draw(sc, pts, None, tmp_path / f"{name}.png")
        draw(bare, pts, None, tmp_path / f"{name}-bare.png")
        changed = np.any(_pixels(tmp_path / f"{name}.png") != _pixels(tmp_path / f"{name}-bare.png"), axis=-1)
        assert changed.mean() > 0.005, name  # the prisms cover a visible part of the picture


def test_view_draws_the_prisms_extruded() -> None:
    pytest.importorskip("plotly")
    from uavplan.view import figure, figure_spec

    sc = wall_scenario()
    pts = _straight(sc)
    from uavplan.view import Curve

    spec = figure_spec(sc, [Curve("line", pts, False, "#000000", "line")])
    mesh = [t for t in spec["data"] if t.get("name") == "prisms (zones, buildings)"]
    assert len(mesh) == 1
    v = np.column_stack([mesh[0]["x"], mesh[0]["y"], mesh[0]["z"]])
    tri = np.column_stack([mesh[0]["i"], mesh[0]["j"], mesh[0]["k"]])
    assert len(mesh[0]["text"]) == v.shape[0] and "the wall" in mesh[0]["text"][0]
    # Walls: two triangles per ring edge (4 + 6 + 4); lids: the footprints' areas at their tops.
    flat = tri[np.all(v[tri, 2] == v[tri[:, :1], 2], axis=1)]
    lid_area = np.abs(_triangle_areas(v[flat][:, :, :2])).sum()
    assert tri.shape[0] - flat.shape[0] == 2 * 14
    assert np.isclose(lid_area, 1600.0 + 3675.0)
    assert spec["layout"]["scene"]["zaxis"]["range"][1] >= 1000.0  # the wall's top is in view
    figure(sc, [Curve("line", pts, False, "#000000", "line")])  # plotly validates the traces as written
    # Hover: the clearance read-out of the line counts the wall it crosses.
    line = spec["data"][-1]
    assert np.nanmin(line["customdata"][:, 1]) < 0.0


# ----------------------------------------------------------------------------------------------
# the flight-path checks


def _straight(sc: Scenario, height: float = 150.0) -> np.ndarray:
    """The straight start-goal line at ``height`` absolute metres above the start, sampled every 0.5."""
    from uavplan.trajectory import densify_polyline

    z = float(sc.terrain.height_at(*sc.start[:2])) + height
    return densify_polyline(np.array([[*sc.start[:2], z], [*sc.goal[:2], z]]), 0.5)


def test_curve_safety_sees_a_wall_across_the_line() -> None:
    from uavplan.trajectory import curve_safety, obstacle_clearance

    sc = wall_scenario()
    pts = _straight(sc)
    clear = obstacle_clearance(sc, pts)
    assert clear.shape == (pts.shape[0], 2)  # no cylinder, two prisms
    safety = curve_safety(sc, pts)
    assert safety.collides and safety.violates_margin
    assert safety.min_obstacle_clearance < 0 and safety.nearest_obstacle == 0  # column 0: the wall (no cylinder)
    # Without the prisms the same line is clear: the verdict is the prisms'.
    bare = replace(sc, prisms=Prisms.empty())
    assert not curve_safety(bare, pts).collides and obstacle_clearance(bare, pts).shape == (pts.shape[0], 0)


def test_a_wall_thinner_than_the_sample_step_is_still_met() -> None:
    # Samples 30 apart on either side of a 10-thick wall (pad 0 + D 1 + margin 5 = 22 across): no sample is
    # inside the grown solid, the piece between two of them crosses it.
    from uavplan.trajectory import curve_safety

    sc = wall_scenario()
    z = float(sc.terrain.height_at(200.0, 170.0)) + 150.0
    a, b = _MID - 15.0 * _DIR, _MID + 15.0 * _DIR
    pts = np.array([[*a, z], [*b, z]])
    assert curve_safety(sc, pts).collides


def test_required_clearances_count_prisms_as_obstacles() -> None:
    from uavplan.trajectory import required_clearances

    assert required_clearances(wall_scenario())["obstacle"] == 1.0 + 5.0
    assert required_clearances(replace(wall_scenario(), prisms=Prisms.empty()))["obstacle"] is None


def test_push_out_of_prisms_moves_a_close_run_to_the_gap() -> None:
    from uavplan.geometry import prism_gaps, push_out_of_prisms

    square = Prisms.from_footprints([[np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)])]], 0.0, 50.0)
    pts = np.stack([np.linspace(-5.0, 15.0, 41), np.full(41, -1.0), np.full(41, 20.0)], axis=1)
    before = pts.copy()
    assert push_out_of_prisms(pts, square, 3.0)
    horizontal, _ = prism_gaps(pts, square)
    assert horizontal.min() >= 3.0 - 1e-9
    assert np.all(pts[:, 1] <= before[:, 1])  # all moved away from the square, none through it
    tall = Prisms.from_footprints([[np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)])]], 0.0, 18.0)
    over = before.copy()
    assert push_out_of_prisms(over, tall, 3.0)  # 1 m up is shorter than 4 m aside: the run climbs
    assert np.allclose(over[:, :2], before[:, :2]) and over[:, 2].max() == 21.0
    assert not push_out_of_prisms(before.copy(), square.subset(np.array([], dtype=np.intp)), 3.0)


# ----------------------------------------------------------------------------------------------
# the DWA


@cache
def _dwa_flight() -> Any:
    """A DWA flight along y = 100 on a flat map past a tall square block whose near face lies 5 m across it."""
    from uavplan.local import DwaParams, GlobalPath, simulate
    from uavplan.world.terrain import Terrain

    block = Prisms.from_footprints(
        [[np.array([(280.0, 95.0), (320.0, 95.0), (320.0, 135.0), (280.0, 135.0)])]], 0.0, 400.0, names=["block"]
    )
    sc = Scenario(
        name="dwa-prism",
        terrain=Terrain(np.zeros((200, 600)), source="test"),
        start=np.array([20.0, 100.0, 150.0]),
        goal=np.array([580.0, 100.0, 150.0]),
        prisms=block,
    )
    path = GlobalPath(np.array([[20.0, 100.0, 150.0], [580.0, 100.0, 150.0]]))
    return simulate(sc, path, params=DwaParams(w_static=0.0))


def test_dwa_flies_around_a_prism_the_path_cuts() -> None:
    # The static proximity cost is off, so only the hard constraint (and the reference moved out) keeps the UAV
    # out of the block.
    flight = _dwa_flight()
    sc = flight.scenario
    assert flight.metrics["reached_goal"] and flight.metrics["collisions"] == 0
    assert flight.log.clear_static.shape[1] == 1 and flight.log.clear_static.min() >= sc.cost.uav_size
    assert flight.log.deviation.max() > 5.0  # it went round the block's face
    ref = flight.reference
    assert ref is not None and ref.points[:, 1].min() < 95.0 - sc.cost.uav_size - 2.0


# ----------------------------------------------------------------------------------------------
# OMPL validity


def test_validity_refuses_the_straight_line_through_the_wall() -> None:
    from uavplan.sampling.validity import ValidityModel

    sc = wall_scenario()
    model = ValidityModel.of(sc)
    z = float(sc.terrain.height_at(*sc.start[:2])) + 150.0
    a, b = np.array([[*sc.start[:2], z]]), np.array([[*sc.goal[:2], z]])
    assert not model.segments_clear(a, b)[0] and not model.motions_valid(a, b)[0]
    assert not model.motion_valid(*a[0], *b[0])
    bare = ValidityModel.of(replace(sc, prisms=Prisms.empty()))
    assert bare.segments_clear(a, b)[0]
    # A state in the wall (its middle, inside the band) is invalid by both the batch and the scalar test.
    zm = float(sc.terrain.height_at(*_MID)) + 150.0
    assert not model.states_valid(np.array([[*_MID, zm]]))[0] and not model.state_valid(*_MID, zm)
    assert bare.state_valid(*_MID, zm)


def test_validity_scalar_and_batch_tests_agree_with_prisms() -> None:
    from uavplan.sampling.validity import ValidityModel

    sc = wall_scenario()
    model = ValidityModel.of(sc)
    rng = np.random.default_rng(4)
    n = 300
    # Half anywhere on the map, half around the prisms (their bounding boxes grown by 10), so that many states
    # and motions lie near a footprint's edge.
    near = [rng.uniform(b[:2] - 10.0, b[2:] + 10.0, size=(n // 2, 2)) for b in sc.prisms.bounds()]
    xy = np.vstack([rng.uniform([1.0, 1.0], [400.0, 340.0], size=(n, 2)), *near])
    xy = xy[rng.permutation(xy.shape[0])]
    z = sc.terrain.height_at(xy[:, 0], xy[:, 1]) + rng.uniform(80.0, 220.0, 2 * n)
    pts = np.column_stack([xy, z])
    states = model.states_valid(pts)
    assert np.array_equal(states, [model.state_valid(*p) for p in pts])
    a, b = pts[:n], pts[n:]
    batch = model.segments_valid(a, b)
    assert np.array_equal(batch, model.motions_valid(a, b))
    assert np.array_equal(batch, [model.motion_valid(*p, *q) for p, q in zip(a, b, strict=True)])
    assert (~batch).sum() > 0 and batch.sum() > 0 and (~states).sum() > 20


def test_ompl_plans_around_the_wall() -> None:
    pytest.importorskip("ompl")
    from uavplan.sampling.ompl_planner import solve
    from uavplan.sampling.validity import ValidityModel

    sc = wall_scenario()
    model = ValidityModel.of(sc)
    sol = solve(sc, "rrtstar", time_s=0.5, seed=1, model=model)
    assert sol.exact and model.motions_valid(sol.polyline[:-1], sol.polyline[1:]).all()
    from uavplan.geometry import segments_hit_prisms

    assert not segments_hit_prisms(sc.keep_out_prisms(), sol.polyline[:-1], sol.polyline[1:]).any()


def test_fly_png_draws_the_prisms(tmp_path: Path) -> None:
    from uavplan.local.plots import plot_flight

    flight = _dwa_flight()
    plot_flight(flight, tmp_path / "fly.png", dpi=50)
    plot_flight(
        replace(flight, scenario=replace(flight.scenario, prisms=Prisms.empty())), tmp_path / "bare.png", dpi=50
    )
    changed = np.any(_pixels(tmp_path / "fly.png") != _pixels(tmp_path / "bare.png"), axis=-1)
    assert changed.mean() > 0.005


# ----------------------------------------------------------------------------------------------
# end to end: plan around the wall, verify, export the fences, draw the view

ORIGIN = (47.397742, 8.545594, 400.0)  # the default map has no CRS: placed near Zürich, as tests/test_export.py does
SCHEMA = Path(__file__).parent / "data" / "qgc_plan.schema.json"
SHED = [(20.0, 20.0), (40.0, 20.0), (40.0, 40.0), (20.0, 40.0)]  # low, under the start: always flown over


def e2e_scenario() -> Scenario:
    """The wall scenario with a low shed under the start (the path climbs away above it)."""
    sc = wall_scenario()
    pr = wall_prisms()
    shed = [[np.array(SHED)]]
    prisms = Prisms.from_footprints(
        [[np.array(WALL)], [np.array(L_SHAPE), np.array(COURTYARD)], *shed],
        base=np.array([*pr.base, 0.0]),
        height=np.array([*pr.height, 80.0]),
        names=[*pr.names, "shed"],
    )
    return replace(sc, prisms=prisms)


@pytest.fixture(scope="module")
def e2e_result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uavplan.planner import plan_path, write_plan

    out = tmp_path_factory.mktemp("e2e")
    for seed in range(1, 6):
        plan = plan_path(e2e_scenario(), "acosrar", pop_size=50, iterations=30, seed=seed)
        if plan.result.feasible and plan.flight.chosen == "smoothed":
            break
    assert plan.result.feasible
    write_plan(plan, out, figures=True)
    return out / "result.json"


def test_e2e_the_flown_path_clears_the_prisms(e2e_result: Path) -> None:
    from uavplan.geometry import segments_hit_prisms
    from uavplan.trajectory import curve_safety

    plan = read_plan_file(e2e_result)
    sc = plan.scenario
    assert _same_prisms(sc.prisms, e2e_scenario().prisms)
    flown = plan.flight_path
    # The straight line would cross the wall; the flown path keeps the keep-out distance from every prism on
    # every piece between its samples.
    assert segments_hit_prisms(sc.keep_out_prisms(), _straight(sc)[:-1], _straight(sc)[1:]).any()
    assert not segments_hit_prisms(sc.keep_out_prisms(), flown[:-1], flown[1:]).any()
    safety = curve_safety(sc, flown)
    assert not safety.collides and not safety.violates_margin
    assert safety.min_obstacle_clearance >= sc.cost.uav_size + sc.safety.obstacle_margin
    assert plan.doc["safety"]["clearance"]["required"]["obstacle"] == sc.cost.uav_size + sc.safety.obstacle_margin


def test_e2e_view_and_figures_show_the_prisms(e2e_result: Path) -> None:
    folder = e2e_result.parent
    assert (folder / "view3d.png").is_file() and (folder / "top.png").is_file()
    if (folder / "view.html").exists():
        html = (folder / "view.html").read_text(encoding="utf-8")
        assert "prisms (zones, buildings)" in html and "the wall: base 0 m, top 1000 m" in html


def _mission(result: Path) -> Any:
    from uavplan.export.mission import build_mission
    from uavplan.world.georef import georef_from_record

    plan = read_plan_file(result)
    georef = georef_from_record(plan.doc["terrain_record"], ORIGIN)
    return plan, georef, build_mission(plan, georef)


def test_e2e_qgc_fences_the_prisms_the_path_does_not_fly_over(e2e_result: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyproj")
    pytest.importorskip("pymap3d")
    jsonschema = pytest.importorskip("jsonschema")
    from uavplan.export import export_plan

    _, georef, mission = _mission(e2e_result)
    assert [z.name for z in mission.prisms] == ["the wall", "L block", "shed"]
    assert [z.flown_over for z in mission.prisms] == [False, False, True]
    assert any("prisms flown over" in n and "shed" in n for n in mission.notes)
    out = export_plan(e2e_result, "qgc", tmp_path / "m.plan", origin=ORIGIN).path
    doc = json.loads(out.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text(encoding="utf-8")))
    validator.validate(doc)
    # The schema checks the fence polygons' shape: each vertex a [lat, lon] pair, version 1.
    for breaker in (
        lambda d: d["geoFence"]["polygons"][0]["polygon"][0].append(0.0),
        lambda d: d["geoFence"]["polygons"][0]["polygon"][0].__setitem__(0, 91.0),
        lambda d: d["geoFence"]["polygons"][0].update(version=2),
        lambda d: d["geoFence"]["polygons"][0].update(polygon=d["geoFence"]["polygons"][0]["polygon"][:2]),
    ):
        bad = json.loads(json.dumps(doc))
        breaker(bad)
        assert not validator.is_valid(bad)
    polygons = doc["geoFence"]["polygons"]
    assert len(polygons) == 2 and all(p["inclusion"] is False and p["version"] == 1 for p in polygons)
    for fence, zone in zip(polygons, mission.prisms[:2], strict=True):
        # Exact floats: the file holds the mission's latitudes and longitudes bit for bit.
        assert fence["polygon"] == zone.exterior[:-1].tolist()
    # Back on the map, the wall's fence is the wall's footprint.
    lat, lon = np.array(polygons[0]["polygon"]).T
    x, y, _ = georef.from_geodetic(lat, lon, np.zeros_like(lat))
    back = np.column_stack([x, y])
    assert np.allclose(np.sort(back, axis=0), np.sort(np.array(WALL), axis=0), atol=1e-6)


def _signed_area(ring: np.ndarray) -> float:
    return 0.5 * float(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))


def test_e2e_geojson_polygons_carry_their_limits(e2e_result: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyproj")
    pytest.importorskip("pymap3d")
    geojson = pytest.importorskip("geojson")
    from uavplan.export import export_plan

    _, georef, mission = _mission(e2e_result)
    out = export_plan(e2e_result, "geojson", tmp_path / "m.geojson", origin=ORIGIN).path
    text = out.read_text(encoding="utf-8")
    assert geojson.loads(text).is_valid, geojson.loads(text).errors()
    prisms = [f for f in json.loads(text)["features"] if f["properties"]["kind"] == "prism"]
    assert [f["properties"]["name"] for f in prisms] == ["the wall", "L block", "shed"]
    block = prisms[1]
    rings = [np.array(r) for r in block["geometry"]["coordinates"]]
    assert len(rings) == 2 and _signed_area(rings[0]) > 0 > _signed_area(rings[1])  # RFC 7946 right-hand rule
    zone = mission.prisms[1]
    for ring, want in zip(rings, zone.rings, strict=True):
        assert ring.tolist() == want[:, ::-1].tolist()  # [lon, lat], exactly the mission's floats
    props = block["properties"]
    assert props["reference"] == "AMSL" and props["lower_limit"] == ORIGIN[2] + 50.0
    assert props["upper_limit"] == ORIGIN[2] + 50.0 + 150.5 and props["flown_over"] is False
    # Back on the map the courtyard is the courtyard.
    x, y, _ = georef.from_geodetic(rings[1][:, 1], rings[1][:, 0], np.zeros(rings[1].shape[0]))
    assert np.allclose(np.sort(np.column_stack([x, y])[:-1], axis=0), np.sort(np.array(COURTYARD), axis=0), atol=1e-6)


def test_e2e_kml_polygons_keep_holes_and_limits(e2e_result: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyproj")
    pytest.importorskip("pymap3d")
    import xml.etree.ElementTree as ET

    from uavplan.export import export_plan

    _, _, mission = _mission(e2e_result)
    out = export_plan(e2e_result, "kml", tmp_path / "m.kml", origin=ORIGIN).path
    k = "{http://www.opengis.net/kml/2.2}"
    root = ET.parse(out).getroot()
    marks = {m.findtext(f"{k}name"): m for m in root.iter(f"{k}Placemark")}
    block = marks["L block"]
    inner = block.findall(f".//{k}innerBoundaryIs//{k}coordinates")
    outer = block.findall(f".//{k}outerBoundaryIs//{k}coordinates")
    assert len(inner) == 1 and len(outer) == 1
    coords = [tuple(float(v) for v in c.split(",")) for c in (inner[0].text or "").split()]
    zone = mission.prisms[1]
    assert [(c[1], c[0]) for c in coords] == [tuple(v) for v in zone.rings[1].tolist()]
    assert {c[2] for c in coords} == {zone.top_amsl}
    data = {d.get("name"): d.findtext(f"{k}value") for d in block.iter(f"{k}Data")}
    assert float(data["lower_limit"] or "nan") == zone.base_amsl and data["reference"] == "AMSL"
    assert float(data["upper_limit"] or "nan") == zone.top_amsl


# ----------------------------------------------------------------------------------------------
# the block-wise prism checks equal the whole tables


@pytest.mark.parametrize("seed", range(4))
def test_blockwise_nearest_and_hits_equal_the_whole_table(seed: int) -> None:
    from uavplan import trajectory
    from uavplan.geometry import segments_hit_prisms
    from uavplan.trajectory import nearest_obstacle, obstacle_clearance

    rng = np.random.default_rng(seed)
    sc = default_scenario()
    count = 80
    corners = rng.uniform([5.0, 5.0], [380.0, 320.0], size=(count, 2))
    size = rng.uniform(1.0, 12.0, size=(count, 2))
    squares = [
        [np.array([c, c + s * (1.0, 0.0), c + s, c + s * (0.0, 1.0)])] for c, s in zip(corners, size, strict=True)
    ]
    base = rng.uniform(0.0, 250.0, count)
    prisms = Prisms.from_footprints(squares, base, rng.uniform(5.0, 200.0, count), pad=rng.uniform(0.0, 3.0, count))
    sc = replace(sc, prisms=prisms, safety=replace(sc.safety, obstacle_margin=0.0))
    # A random walk of 1000 samples (four blocks), absolute altitudes through the prisms' bands.
    steps = rng.normal(0.0, 1.0, size=(1000, 3)) * (1.0, 1.0, 0.5)
    pts = np.cumsum(steps, axis=0) + np.array([200.0, 170.0, 150.0])
    table = obstacle_clearance(sc, pts)
    per_point, least, nearest = nearest_obstacle(sc, pts)
    assert np.array_equal(per_point, table.min(axis=1))
    assert least == float(table.min()) and nearest == int(np.argmin(table.min(axis=0)))
    # Lines across the map, 700 samples each (three blocks), some through prisms and some clear of them.
    verdicts = []
    for _ in range(8):
        a, b = rng.uniform([1.0, 1.0, 100.0], [400.0, 340.0, 300.0], size=(2, 3))
        line = a + np.linspace(0.0, 1.0, 700)[:, None] * (b - a)
        whole = bool(segments_hit_prisms(sc.keep_out_prisms(), line[:-1], line[1:]).any())
        assert trajectory._segments_hit(sc.keep_out_prisms(), line) == whole
        verdicts.append(whole)
    assert any(verdicts) and not all(verdicts)
    # Far from every prism (a point alone, then a short line): the reach grows until the nearest is found.
    lone = np.array([[395.0, 335.0, 500.0]])
    assert nearest_obstacle(sc, lone)[1] == float(obstacle_clearance(sc, lone).min())


def test_view_refuses_plans_of_other_prisms(result_json: Path, tmp_path: Path) -> None:
    pytest.importorskip("plotly")
    from uavplan.errors import ExportError
    from uavplan.view import write_view_files

    doc = json.loads(result_json.read_text(encoding="utf-8"))
    doc["scenario"]["prisms"][1]["height"] = 151.0
    other = tmp_path / "other.json"
    other.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(ExportError, match="obstacle set"):
        write_view_files([result_json, other], tmp_path / "both.html")
    assert write_view_files([result_json, result_json], tmp_path / "same.html").is_file()
