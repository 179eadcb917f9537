"""Mission export: QGroundControl .plan (schema from QGC's format doc), WPL through pymavlink, GeoJSON, KML, CSV,
the real-world round trip on paper:3, and one-line errors that leave no file."""

from __future__ import annotations

import csv
import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from test_cli_cost import run_main  # the in-process CLI runner the CLI tests share

from uavplan.errors import ExportError, GeoreferenceError, OutputPathError
from uavplan.files import write_text_atomic
from uavplan.planner import plan_path, write_plan
from uavplan.resultfile import read_plan_file
from uavplan.scenario import Scenario, default_scenario, paper_scenario
from uavplan.trajectory import Smoothing
from uavplan.world.georef import georef_from_record

pytest.importorskip("pyproj")
pytest.importorskip("pymap3d")

from uavplan.export import FORMATS, csv_text, export_plan
from uavplan.export.mission import build_mission, resample_curve
from uavplan.export.qgc import FRAMES, plan_document, read_plan
from uavplan.export.wpl import read_wpl

SCHEMA = Path(__file__).parent / "data" / "qgc_plan.schema.json"
ORIGIN = (47.397742, 8.545594, 400.0)  # somewhere near Zürich: the default map has no CRS
CELL_M = 5.0  # ChrismasTerrain.tif: 5 m pixels


def _plan(tmp: Path, name: str, scenario: Scenario, smoothing: Smoothing = "auto") -> Path:
    # The first of a few seeds whose plan is feasible and, when smoothing is asked for, flies the smoothed
    # curve (at this small budget some optima pass too close to an obstacle for the curve to be offered).
    for seed in range(1, 6):
        plan = plan_path(scenario, "acosrar", pop_size=50, iterations=20, seed=seed, smoothing=smoothing)
        if plan.result.feasible and (smoothing == "none" or plan.flight.chosen == "smoothed"):
            break
    assert plan.result.feasible
    write_plan(plan, tmp / name, figures=False)
    return tmp / name / "result.json"


@pytest.fixture(scope="module")
def default_result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _plan(tmp_path_factory.mktemp("default"), "plan", default_scenario())


@pytest.fixture(scope="module")
def paper3_results(tmp_path_factory: pytest.TempPathFactory, paper_dem: Path) -> dict[str, Path]:
    """paper:3 at a small budget: the smoothed flight path, and the polyline (smoothing off)."""
    tmp = tmp_path_factory.mktemp("paper3")
    sc = paper_scenario(3, dem=paper_dem)
    return {"smoothed": _plan(tmp, "smoothed", sc), "polyline": _plan(tmp, "polyline", sc, "none")}


# ------------------------------------------------------------------------------------------------
# QGroundControl .plan


def test_plan_has_every_field_qgc_requires(default_result: Path, tmp_path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for frame in ("amsl", "relative", "terrain"):
        out = export_plan(default_result, "qgc", tmp_path / f"{frame}.plan", origin=ORIGIN, altitude=frame).path
        doc = json.loads(out.read_text(encoding="utf-8"))
        validator.validate(doc)
        items = doc["mission"]["items"]
        # takeoff, the vehicle's cruise speed (ground speed 10 m/s, throttle unchanged), then the waypoints
        assert items[0]["command"] == 22 and items[1]["command"] == 178 and {it["command"] for it in items[2:]} == {16}
        assert items[1]["frame"] == 2 and items[1]["params"][:4] == [1, 10.0, -1, 0]
        assert doc["mission"]["cruiseSpeed"] == doc["mission"]["hoverSpeed"] == 10.0
        placed = [items[0], *items[2:]]
        assert {(it["frame"], it["AltitudeMode"]) for it in placed} == {FRAMES[frame]}
        # an acceptance radius on every waypoint: 1 m at a polyline's corners, else half the spacing (<= 17.7 m)
        accept = {it["params"][1] for it in items[2:]}
        assert len(accept) == 1 and 1.0 <= accept.pop() <= 10.0
        assert doc["mission"]["globalPlanAltitudeMode"] == FRAMES[frame][1]
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))


def test_schema_rejects_what_qgc_rejects(default_result: Path) -> None:
    """The schema is not vacuous: each key QGC's loader requires, removed, fails validation."""
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text(encoding="utf-8")))
    plan = read_plan_file(default_result)
    doc = plan_document(build_mission(plan, georef_from_record(plan.doc["terrain_record"], ORIGIN)))
    validator.validate(doc)
    broken = [
        lambda d: d.pop("groundStation"),
        lambda d: d["mission"].pop("plannedHomePosition"),
        lambda d: d["mission"].pop("firmwareType"),
        lambda d: d["mission"]["items"][2]["params"].pop(),  # items[1] is DO_CHANGE_SPEED
        lambda d: d["mission"]["items"][2].pop("AMSLAltAboveTerrain"),
        lambda d: d["mission"].update(items=[]),
        lambda d: d["geoFence"].pop("circles"),
        lambda d: d["rallyPoints"].update(version=3),
        lambda d: d.update(fileType="Mission"),
    ]
    for k, breaker in enumerate(broken):
        bad = json.loads(json.dumps(doc))
        breaker(bad)
        assert not validator.is_valid(bad), f"breaker {k} went unnoticed"


def test_geofence_fences_what_the_path_does_not_fly_over(paper3_results: dict[str, Path], tmp_path: Path) -> None:
    plan = read_plan_file(paper3_results["smoothed"])
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"]))
    doc = plan_document(mission)
    fenced = [z for z in mission.obstacles if not z.flown_over]
    circles = doc["geoFence"]["circles"]
    assert len(circles) == len(fenced) and all(c["inclusion"] is False for c in circles)
    o = plan.scenario.obstacles
    for c, z in zip(circles, fenced, strict=True):
        assert c["circle"]["radius"] == pytest.approx((o.radius[z.index] + 1.0) * CELL_M, rel=2e-3)
    # A fenced obstacle is one the exported legs never enter horizontally.
    legs = mission.points
    for z in fenced:
        assert (np.hypot(legs[:, 0] - o.cx[z.index], legs[:, 1] - o.cy[z.index]) > o.radius[z.index] + 1).all()
    assert doc["rallyPoints"]["points"][0][:2] == [float(mission.lat[-1]), float(mission.lon[-1])]


# ------------------------------------------------------------------------------------------------
# MAVLink WPL


def test_wpl_round_trips_through_pymavlink_and_our_reader(default_result: Path, tmp_path: Path) -> None:
    mavwp = pytest.importorskip("pymavlink.mavwp")
    out = export_plan(default_result, "wpl", tmp_path / "m.waypoints", origin=ORIGIN, altitude="relative").path
    text = out.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and all(len(line.split("\t")) == 12 for line in lines[1:])
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out)) == len(lines) - 1
    ours = read_wpl(out)
    plan = read_plan_file(default_result)
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"], ORIGIN), "relative")
    assert len(ours) == mission.lat.shape[0] + 2  # home, takeoff, DO_CHANGE_SPEED, the waypoints
    for k, item in enumerate(ours):
        wp = loader.wp(k)
        assert (wp.seq, wp.frame, wp.command, wp.x, wp.y, wp.z) == (
            item.seq,
            item.frame,
            item.command,
            item.lat,
            item.lon,
            item.alt,
        )
    home = ours[0]
    assert (home.frame, home.command, home.current) == (0, 16, 1)
    assert (home.lat, home.lon, home.alt) == mission.home
    speed = ours[2]
    assert (speed.command, speed.frame, speed.params) == (178, 2, (1.0, mission.speed, -1.0, 0.0))
    placed = [ours[1], *ours[3:]]
    assert placed[0].command == 22 and {i.command for i in placed[1:]} == {16} and {i.frame for i in placed} == {3}
    assert {i.params[1] for i in placed[1:]} == {mission.acceptance_radius}
    # repr floats: the file reads back to the very doubles that were written
    assert [i.lat for i in placed] == mission.lat.tolist() and [i.alt for i in placed] == mission.altitude.tolist()


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("QGC WPL 120\n", "line 1"),
        ("QGC WPL 110\n0\t1\t0\t16\n", "4 tab-separated fields, expected 12"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tx\t2\t3\t1\n", "not a number"),
        ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "sequence"),
        ("QGC WPL 110\n", "no items"),
    ],
)
def test_wpl_reader_names_the_problem(tmp_path: Path, body: str, message: str) -> None:
    from uavplan.errors import MissionFileError

    path = tmp_path / "bad.waypoints"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(MissionFileError, match=message):
        read_wpl(path)


# ------------------------------------------------------------------------------------------------
# GeoJSON, KML, CSV


def test_geojson_validates(default_result: Path, tmp_path: Path) -> None:
    geojson = pytest.importorskip("geojson")
    out = export_plan(default_result, "geojson", tmp_path / "m.geojson", origin=ORIGIN, altitude="terrain").path
    text = out.read_text(encoding="utf-8")
    assert geojson.loads(text).is_valid, geojson.loads(text).errors()
    obj = json.loads(text)  # the geojson package rounds coordinates to 6 decimals; the file itself is exact
    kinds = [f["properties"]["kind"] for f in obj["features"]]
    plan = read_plan_file(default_result)
    n_obst = plan.scenario.obstacles.count
    assert kinds.count("path") == 1 and kinds.count("obstacle") == n_obst
    line = obj["features"][0]["geometry"]
    assert line["type"] == "LineString" and all(len(c) == 3 for c in line["coordinates"])
    obstacle = next(f for f in obj["features"] if f["properties"]["kind"] == "obstacle")
    assert {"base", "height", "top"} <= set(obstacle["properties"])
    ring = np.array(obstacle["geometry"]["coordinates"][0])
    signed_area = 0.5 * np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1])
    assert signed_area > 0  # counter-clockwise exterior ring (RFC 7946 right-hand rule)
    points = [f for f in obj["features"] if f["properties"]["kind"] in ("takeoff", "waypoint")]
    assert [p["geometry"]["coordinates"][2] for p in points] == [p["properties"]["height_above_ground"] for p in points]


def test_kml_is_absolute_and_parses(default_result: Path, tmp_path: Path) -> None:
    out = export_plan(default_result, "kml", tmp_path / "m.kml", origin=ORIGIN).path
    root = ET.parse(out).getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    modes = {e.text for e in root.iter("{http://www.opengis.net/kml/2.2}altitudeMode")}
    assert modes == {"absolute"}
    line = root.find(".//k:LineString/k:coordinates", ns)
    assert line is not None and line.text is not None
    coords = [tuple(float(v) for v in c.split(",")) for c in line.text.split()]
    plan = read_plan_file(default_result)
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"], ORIGIN))
    assert [c[2] for c in coords] == mission.amsl.tolist()
    with pytest.raises(ExportError, match="AMSL"):
        export_plan(default_result, "kml", tmp_path / "t.kml", origin=ORIGIN, altitude="terrain")


def test_csv_reads_back_exactly(default_result: Path) -> None:
    plan = read_plan_file(default_result)
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"], ORIGIN))
    rows = list(csv.DictReader(csv_text(mission).splitlines()))
    assert [float(r["lat"]) for r in rows] == mission.lat.tolist()
    assert [float(r["x"]) for r in rows] == mission.points[:, 0].tolist()
    assert [float(r["height_above_ground"]) for r in rows] == mission.above_ground.tolist()


# ------------------------------------------------------------------------------------------------
# Which path, altitude frames, and the real-world round trip


def test_smoothed_curve_is_resampled_on_the_curve(paper3_results: dict[str, Path]) -> None:
    plan = read_plan_file(paper3_results["smoothed"])
    assert plan.flight_choice == "smoothed"
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"]), spacing=25.0)
    assert mission.source == "smoothed" and mission.spacing is not None and mission.spacing <= 25.0
    gaps = np.linalg.norm(np.diff(mission.points, axis=0), axis=1)
    assert gaps.max() <= mission.spacing + 1e-9
    curve = plan.flight_path
    nearest = np.min(np.linalg.norm(mission.points[:, None, :] - curve[None, :, :], axis=2), axis=1)
    assert nearest.max() < 1.0  # every waypoint lies on the verified curve (its dense samples are <= 1 apart)
    assert np.array_equal(mission.points[[0, -1]], curve[[0, -1]])
    assert not mission.safety.collides and mission.safety.off_map == 0


def test_polyline_exports_the_cleaned_polyline(paper3_results: dict[str, Path]) -> None:
    plan = read_plan_file(paper3_results["polyline"])
    assert plan.flight_choice == "polyline"
    mission = build_mission(plan, georef_from_record(plan.doc["terrain_record"]), "terrain")
    path = np.asarray(plan.doc["cleaned_path"])
    assert path.shape[0] < np.asarray(plan.doc["path"]).shape[0]  # paper:3 seed 1 parks waypoints on one point
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    assert np.array_equal(mission.above_ground, path[keep, 2])
    assert np.array_equal(mission.altitude, path[keep, 2])


def test_resample_curve_keeps_ends_and_spacing() -> None:
    curve = np.stack([np.linspace(0, 100, 1001), np.zeros(1001), np.full(1001, 5.0)], axis=1)
    pts = resample_curve(curve, 30.0)
    assert pts.shape[0] == 5 and np.allclose(np.diff(pts[:, 0]), 25.0)
    assert np.array_equal(pts[[0, -1]], curve[[0, -1]])


@pytest.mark.parametrize("which", ["smoothed", "polyline"])
def test_real_world_round_trip_paper3(paper3_results: dict[str, Path], tmp_path: Path, which: str) -> None:
    """paper:3 on its GeoTIFF georeference: export .plan and WPL, parse both back, every waypoint within 0.1 m."""
    result = paper3_results[which]
    plan = read_plan_file(result)
    georef = georef_from_record(plan.doc["terrain_record"])
    mission = build_mission(plan, georef)
    expected = mission.points
    if which == "polyline":
        path_abs = plan.cleaned_abs
        keep = np.concatenate([[True], np.linalg.norm(np.diff(path_abs, axis=0), axis=1) > 1e-9])
        assert np.array_equal(expected, path_abs[keep])  # the plan's cleaned polyline
    plan_file = export_plan(result, "qgc", tmp_path / "m.plan").path
    wpl_file = export_plan(result, "wpl", tmp_path / "m.waypoints").path
    home, items = read_plan(plan_file)
    wpl = read_wpl(wpl_file)
    placed = [i for i in wpl[1:] if i.command != 178]  # not DO_CHANGE_SPEED
    assert all(it.frame == 0 for it in items) and all(i.frame == 0 for i in placed)
    parsed = {
        "plan": np.array([[it.lat, it.lon, it.alt] for it in items]),
        "wpl": np.array([[i.lat, i.lon, i.alt] for i in placed]),
    }
    for name, geo in parsed.items():
        assert geo.shape == (expected.shape[0], 3), name
        x, y, z = georef.from_geodetic(geo[:, 0], geo[:, 1], geo[:, 2])
        horizontal_m = np.hypot(x - expected[:, 0], y - expected[:, 1]) * CELL_M
        vertical_m = np.abs(z - expected[:, 2])
        assert horizontal_m.max() < 0.1 and vertical_m.max() < 0.1, name
    # Independently of georef.py: pyproj straight to the file's CRS, and the tiepoint arithmetic by hand.
    import pyproj

    to_utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:28348", always_xy=True)
    east, north = to_utm.transform(parsed["wpl"][:, 1], parsed["wpl"][:, 0])
    assert np.abs(east - (566710.0 + (expected[:, 0] - 0.5) * CELL_M)).max() < 0.1
    assert np.abs(north - (8842640.0 - (expected[:, 1] - 0.5) * CELL_M)).max() < 0.1
    ground = plan.scenario.terrain.height_at(expected[0, 0], expected[0, 1])
    assert home == (wpl[0].lat, wpl[0].lon, wpl[0].alt) and home[2] == float(ground)


# ------------------------------------------------------------------------------------------------
# The command line: one-line errors, exit code 2, no partial file


def test_cli_export_writes_and_reports(
    default_result: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m.plan"
    code, stdout, err = run_main(
        monkeypatch,
        capsys,
        "export",
        str(default_result),
        "--format",
        "qgc",
        "--origin",
        "47.4,8.5,400",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert "wrote" in stdout and out.is_file() and json.loads(out.read_text(encoding="utf-8"))["fileType"] == "Plan"
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask  # the usual permissions, not mkstemp's private ones


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--format", "qgc"], "no georeference"),  # the default map has no CRS and no origin
        (["--format", "shp", "--origin", "1,2,3"], "unknown export format"),
        (["--format", "qgc", "--origin", "1,2,3", "--altitude", "agl"], "unknown altitude frame"),
        (["--format", "qgc", "--origin", "1,2"], "--origin"),
        (["--format", "qgc", "--origin", "95,2,3"], "latitude"),
        (["--format", "qgc", "--origin", "1,2,3", "--spacing", "0"], "--spacing"),
    ],
)
def test_cli_export_errors_are_one_line_and_leave_no_file(
    default_result: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    out = tmp_path / "m.out"
    code, _, err = run_main(monkeypatch, capsys, "export", str(default_result), *extra, "--out", str(out))
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []


def test_infeasible_plan_is_refused(
    default_result: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads(default_result.read_text(encoding="utf-8"))
    doc.update(feasible=False, cost=None)
    bad = tmp_path / "result.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    out = tmp_path / "m.plan"
    code, _, err = run_main(monkeypatch, capsys, "export", str(bad), "--origin", "1,2,3", "--out", str(out))
    assert code == 2 and "infeasible" in err and err.count("\n") == 1
    assert not out.exists()


def test_changed_dem_is_refused(paper3_results: dict[str, Path], tmp_path: Path) -> None:
    doc = json.loads(paper3_results["smoothed"].read_text(encoding="utf-8"))
    doc["terrain_record"]["elevation_sha256"] = "0" * 64
    bad = tmp_path / "result.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(ExportError, match="not the one the plan was made on"):
        export_plan(bad, "qgc", tmp_path / "m.plan")
    assert not (tmp_path / "m.plan").exists()


def test_not_a_result_file(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(ExportError, match=r"not a result\.json"):
        export_plan(bad, "qgc", tmp_path / "m.plan", origin=ORIGIN)
    with pytest.raises(GeoreferenceError):
        from uavplan.world.georef import parse_origin

        parse_origin("x")


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "m.plan"
    target.write_text("old", encoding="utf-8")

    def fail(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("uavplan.files.os.replace", fail)
    with pytest.raises(OSError, match="No space"):
        write_text_atomic(target, "new")
    assert target.read_text(encoding="utf-8") == "old" and [p.name for p in tmp_path.iterdir()] == ["m.plan"]
    with pytest.raises(OutputPathError, match="folder"):
        write_text_atomic(tmp_path, "x")


def test_every_format_writes(default_result: Path, tmp_path: Path) -> None:
    for fmt in FORMATS:
        path = export_plan(default_result, fmt, tmp_path / f"m.{fmt}", origin=ORIGIN).path
        assert path.stat().st_size > 0
    assert math.isfinite(float(read_wpl(tmp_path / "m.wpl")[1].alt))


def test_scenario_origin_places_a_map_without_crs(tmp_path: Path) -> None:
    """``[terrain] origin`` in a TOML scenario georeferences the export; --origin overrides it."""
    from uavplan.scenario import load_scenario_file
    from uavplan.world.georef import EnuGeoref

    toml = tmp_path / "field.toml"
    toml.write_text(
        "[terrain]\nsynthetic = { seed = 3, width = 120, height = 100 }\norigin = [52.0, 5.0, 10.0]\n"
        "[mission]\nstart = [10, 10, 120]\ngoal = [110, 90, 120]\nwaypoints = 3\n",
        encoding="utf-8",
    )
    sc = load_scenario_file(toml)
    assert sc.geo_origin == (52.0, 5.0, 10.0)
    result = _plan(tmp_path, "plan", sc)
    mission = export_plan(result, "csv", tmp_path / "m.csv").mission
    expected = EnuGeoref(52.0, 5.0, 10.0, 1.0).to_geodetic(10.0, 10.0, mission.points[0, 2])
    assert (float(mission.lat[0]), float(mission.lon[0]), float(mission.amsl[0])) == tuple(float(v) for v in expected)
    assert "52.0000000" in mission.georef
    moved = export_plan(result, "csv", tmp_path / "n.csv", origin=(-33.0, 151.0, 0.0)).mission
    assert float(moved.lat[0]) < -32.9
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.read_text(encoding="utf-8").replace("52.0, 5.0", "95.0, 5.0"), encoding="utf-8")
    from uavplan.errors import ScenarioError

    with pytest.raises(ScenarioError, match="origin"):
        load_scenario_file(bad)
