"""Files that carry coordinates read back to the plan they came from (issue 9, "Exact files")."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan import cli
from uavplan.errors import WaypointFileError
from uavplan.pathio import read_waypoint_table
from uavplan.planner import plan_path, write_plan
from uavplan.scenario import default_scenario, paper_scenario


def _cost_json(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    """``uavplan cost ... --json`` run in-process; the one JSON line it prints."""
    monkeypatch.setattr(sys, "argv", ["uavplan", "cost", *args, "--json"])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out = capsys.readouterr()
    assert info.value.code in (0, None), out.err
    lines = out.out.splitlines()
    assert len(lines) == 1
    return dict(json.loads(lines[0]))


@pytest.mark.parametrize("case", range(1, 10))
def test_path_csv_scores_exactly_as_planned_on_every_paper_case(
    case: int, paper_dem: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    sc = paper_scenario(case, 10, paper_dem)
    plan = plan_path(sc, "acosrar", pop_size=50, iterations=3, seed=1, smoothing="none")
    write_plan(plan, tmp_path, figures=False)
    csv_file = str(tmp_path / "path.csv")
    row = _cost_json(monkeypatch, capsys, "--scenario", f"paper:{case}", "--dem", str(paper_dem), "-w", csv_file)
    terms = plan.result.info["terms"]
    assert row["feasible"] == terms["feasible"]
    # Identical doubles, not approximately equal ones (json writes repr).
    assert row["total"] == terms["total"] and row["threat"] == terms["threat"]
    saved = json.loads((tmp_path / "result.json").read_text())
    np.testing.assert_array_equal(np.array(saved["path"]), plan.points)
    assert saved["cost"] == (plan.result.cost if terms["feasible"] else None)


def test_a_path_csv_of_another_scenario_is_refused(tmp_path: Path) -> None:
    sc = default_scenario()
    plan = plan_path(sc, "acor", pop_size=10, iterations=2, seed=2, smoothing="none")
    write_plan(plan, tmp_path, figures=False)
    table = read_waypoint_table(tmp_path / "path.csv", sc.terrain, start=sc.start, goal=sc.goal)
    np.testing.assert_array_equal(table.points, plan.points[1:-1])
    moved = sc.start + np.array([1.0, 0.0, 0.0])
    with pytest.raises(WaypointFileError, match=r"first row .* not the scenario's start"):
        read_waypoint_table(tmp_path / "path.csv", sc.terrain, start=moved, goal=sc.goal)


def test_trajectory_csv_positions_read_back_exactly(tmp_path: Path) -> None:
    from conftest import flat_terrain, make_scenario

    from uavplan.local import GlobalPath, simulate, write_trajectory_csv

    sc = make_scenario((20, 100, 150), (120, 100, 150), terrain=flat_terrain(200))
    flight = simulate(sc, GlobalPath(np.array([[20.0, 100.0, 150.0], [120.0, 100.0, 150.0]])))
    rows = (write_trajectory_csv(flight, tmp_path / "trajectory.csv")).read_text().splitlines()
    values = np.array([[float(v) for v in line.split(",")[1:7]] for line in rows[1:]])
    np.testing.assert_array_equal(values, np.hstack([flight.log.pos, flight.log.vel]))


def test_path_csv_of_a_plan_with_margins_scores_the_same_with_the_same_options(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    sc = default_scenario().with_safety(obstacle_margin=8.0, ground_clearance=110.0)
    plan = plan_path(sc, "acosrar", pop_size=40, iterations=5, seed=4, smoothing="none")
    write_plan(plan, tmp_path, figures=False)
    csv_file = str(tmp_path / "path.csv")
    row = _cost_json(monkeypatch, capsys, "-w", csv_file, "--margin", "8", "--ground-clearance", "110")
    terms = plan.result.info["terms"]
    assert row["feasible"] == terms["feasible"] and row["total"] == terms["total"]


def test_readable_json_reads_back_exactly_with_a_point_per_line() -> None:
    from uavplan.files import readable_json

    rng = np.random.default_rng(7)
    points = (rng.standard_normal((50, 3)) * 10.0 ** rng.integers(-300, 300, (50, 3))).tolist()
    doc = {
        "name": "x",
        "n": 3,
        "flag": True,
        "nothing": None,
        "start": [0.1, 1e-320, -2.5e300],
        "path": points,
        "mixed": [1, "a", {"k": [1.5]}],
        "empty": [],
        "rows": [[], [1]],
        "nested": {"deep": {"p": [[1, 2.0]]}},
        7: "int key",
    }
    text = readable_json(doc)
    back = json.loads(text)
    want = json.loads(json.dumps(doc))  # json's own reading, int keys as strings
    assert back == want
    assert back["path"] == points  # every float bit for bit
    lines = text.splitlines()
    assert sum(line.strip().startswith("[") and line.strip().rstrip(",").endswith("]") for line in lines) >= 50
    assert f"  {json.dumps(points[0])}," in lines  # one point per line, indented inside its list
    for bad in ({"a": float("nan")}, {"p": [[1.0, float("inf")]]}, [float("-inf")]):
        with pytest.raises(ValueError):
            readable_json(bad)


def test_result_json_lists_the_flight_path_a_sample_per_line(tmp_path: Path) -> None:
    plan = plan_path(default_scenario(), "acosrar", pop_size=20, iterations=3, seed=1)
    write_plan(plan, tmp_path, figures=False)
    text = (tmp_path / "result.json").read_text()
    saved = json.loads(text)
    samples = saved["flight_path"]
    assert len(samples) > 100
    assert text.count("\n") < 2 * len(samples) + 400  # not a number per line
    assert np.array_equal(np.asarray(samples), np.asarray(plan.flight_path))


def test_cylinder_names_read_back_from_result_json(tmp_path: Path) -> None:
    """Named cylinders (zones) keep their names in result.json, so fly and export name them as plan did."""
    import dataclasses

    from uavplan.errors import ExportError
    from uavplan.resultfile import planned_scenario

    sc = default_scenario()
    names = tuple(f"zone {k}" for k in range(sc.obstacles.count))
    named = dataclasses.replace(sc, obstacles=dataclasses.replace(sc.obstacles, names=names))
    write_plan(plan_path(named, "acor", pop_size=10, iterations=2, seed=2, smoothing="none"), tmp_path, figures=False)
    back = planned_scenario(tmp_path / "result.json")
    assert back is not None and back.obstacles.names == names
    np.testing.assert_array_equal(back.obstacles.rows(), sc.obstacles.rows())
    # Unnamed (paper) cylinders write no names: the description is what it was before names existed.
    assert "obstacle_names" not in sc.describe() and named.describe()["obstacle_names"] == list(names)
    pytest.importorskip("pymap3d")
    from uavplan.export import export_plan

    export_plan(tmp_path / "result.json", "geojson", tmp_path / "m.geojson", origin=(60.0, 25.0, 0.0))
    features = json.loads((tmp_path / "m.geojson").read_text())["features"]
    assert [f["properties"]["name"] for f in features if f["properties"].get("kind") == "obstacle"] == list(names)
    export_plan(tmp_path / "result.json", "kml", tmp_path / "m.kml", origin=(60.0, 25.0, 0.0))
    assert all(f"<name>{n}</name>" in (tmp_path / "m.kml").read_text() for n in names)
    doc = json.loads((tmp_path / "result.json").read_text())
    doc["scenario"]["obstacle_names"] = names[:-1]
    (tmp_path / "result.json").write_text(json.dumps(doc))
    with pytest.raises(ExportError, match="obstacle_names"):
        planned_scenario(tmp_path / "result.json")
