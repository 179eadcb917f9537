"""Maps in metres: the cell size, map <-> cell conversion, and the paper's cases in real-world units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavplan import geometry
from uavplan._optional import numba_module
from uavplan.cost import evaluate_paths
from uavplan.encoding import SphericalEncoding
from uavplan.errors import ScenarioError, TerrainError
from uavplan.problem import PathProblem
from uavplan.repair import infeasible_waypoints, repair_waypoints
from uavplan.scenario import SafetyParams, default_scenario, load_scenario_file, paper_scenario, resolve_scenario
from uavplan.world.terrain import Terrain, synthetic_terrain


def test_metric_look_up_is_the_cell_unit_look_up_of_the_same_cells() -> None:
    cells = synthetic_terrain(2, 60, 40)
    metres = cells.as_metric(5.0)
    assert metres.x_range == (0.0, 300.0) and metres.y_range == (0.0, 200.0)
    assert (metres.cell, metres.cell_shift, cells.cell, cells.cell_shift) == (5.0, 1.0, 1.0, 0.5)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(1, 60, 5000), rng.uniform(1, 40, 5000)
    mx, my = metres.from_cells(x, y)
    np.testing.assert_array_equal(metres.height_at(mx, my), cells.height_at(x, y))
    np.testing.assert_allclose(np.stack(metres.to_cells(mx, my)), np.stack([x, y]), rtol=1e-15)
    # column k holds [5k, 5k + 5) metres; the far edge belongs to the last cell
    assert metres.cell_index(np.array([0.0, 4.999, 5.0, 300.0]), np.zeros(4))[1].tolist() == [0, 0, 1, 59]
    assert metres.raster_extent() == (0.0, 300.0, 0.0, 200.0)
    assert cells.raster_extent() == (0.5, 60.5, 0.5, 40.5)
    np.testing.assert_array_equal(metres.cell_centres()[0][:2], [2.5, 7.5])
    with pytest.raises(TerrainError, match="no cell size"):
        cells.as_metric()
    with pytest.raises(TerrainError, match="cell size > 0"):
        Terrain(np.zeros((3, 3)), cell_size_m=0.0, metric=True)


def test_a_scenario_in_metres_is_the_same_mission_scaled() -> None:
    sc = default_scenario()
    m = sc.to_metric(5.0)
    assert m.terrain.metric and m.to_metric() is m
    np.testing.assert_array_equal(m.start, [(30 - 0.5) * 5, (30 - 0.5) * 5, 150])
    np.testing.assert_array_equal(m.obstacles.radius, sc.obstacles.radius * 5)
    np.testing.assert_array_equal(m.obstacles.top, sc.obstacles.top)
    assert m.cost == sc.cost and m.safety == sc.safety  # metres already
    ground = [t.height_at(p[0], p[1]) for t, p in ((sc.terrain, sc.start), (m.terrain, m.start))]
    assert ground[0] == ground[1]
    enc = SphericalEncoding.for_scenario(m)
    assert enc.x_range == (0.0, 2000.0) and enc.r_max == pytest.approx(5 * SphericalEncoding.for_scenario(sc).r_max)
    assert m.describe()["map_units"] == "m" and sc.describe()["map_units"] == "cell"


@pytest.mark.parametrize("operator", ["x", "y", "z"])
def test_repair_and_backends_on_a_metric_map(operator: str) -> None:
    sc = default_scenario().to_metric(5.0)
    problem = PathProblem(sc)
    rng = np.random.default_rng(3)
    w = problem.encoding.decode(problem.sample_uniform(300, rng))
    bad = infeasible_waypoints(sc, w)
    assert bad.any()
    for backend in ("auto", "numpy"):
        out = repair_waypoints(sc, w, operator, np.random.default_rng(1), backend=backend)
        assert sc.terrain.contains(out[..., 0], out[..., 1]).all()
        assert infeasible_waypoints(sc, out).mean() < 0.25 * bad.mean()
    if numba_module("_cost_numba") is not None:
        a, b = evaluate_paths(sc, w, backend="numpy"), evaluate_paths(sc, w, backend="numba")
        np.testing.assert_array_equal(a.feasible, b.feasible)
        np.testing.assert_allclose(a.total[a.feasible], b.total[b.feasible], rtol=1e-12)


def test_toml_cell_size(tmp_path: Path) -> None:
    body = (
        "[mission]\nstart = [100, 100, 150]\ngoal = [1800, 1500, 150]\n"
        "[[obstacles]]\ncenter = [900, 800]\nbase = 0\nradius = 150\nheight = 500\n"
    )
    toml = tmp_path / "m.toml"
    toml.write_text("[terrain]\nsynthetic = { seed = 7, width = 400, height = 340 }\ncell_size = 5\n" + body)
    sc = load_scenario_file(toml)
    assert sc.terrain.metric and sc.terrain.cell == 5.0 and sc.terrain.x_range == (0.0, 2000.0)
    toml.write_text('[terrain]\nsynthetic = { seed = 7 }\ncell_size = "geotiff"\n' + body)
    with pytest.raises(ScenarioError, match=r"terrain\.cell_size: .*no cell size"):
        load_scenario_file(toml)
    with pytest.raises(ScenarioError, match="--metric converts the paper"):
        resolve_scenario("default", metric=True)


def test_paper_case_in_metres_uses_the_geotiff_cell_size(paper_dem: Path) -> None:
    paper = paper_scenario(3, 10, paper_dem)
    assert paper.terrain.cell_size_m == 5.0 and not paper.terrain.metric  # the paper: one unit per cell
    assert paper.safety == SafetyParams()  # and no margins: its numbers stay the paper's
    m = resolve_scenario("paper:3", dem=paper_dem, metric=True)
    np.testing.assert_array_equal(m.start, [219.5 * 5, 79.5 * 5, 150.0])
    assert m.terrain.x_range == (0.0, 1045 * 5.0)
    start_ground = geometry.absolute(m.terrain, m.start)[2] - m.start[2]
    assert start_ground == paper.terrain.height_at(220, 80)


def test_plan_a_paper_case_in_metres_from_the_command_line(
    paper_dem: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import json
    import sys

    from uavplan import cli

    args = ["plan", "-s", "paper:3", "--dem", str(paper_dem), "--metric", "--pop", "40", "--iters", "3"]
    monkeypatch.setattr(
        sys, "argv", ["uavplan", *args, "--margin", "5", "--ground-clearance", "100", "-o", str(tmp_path)]
    )
    with pytest.raises(SystemExit) as info:
        cli.main()
    out = capsys.readouterr()
    assert info.value.code in (0, None), out.err
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["scenario"]["map_units"] == "m" and data["scenario"]["cell_size_m"] == 5.0
    assert data["scenario"]["start"] == [1097.5, 397.5, 150.0]
    path = np.array(data["path"])
    assert path[:, 0].max() <= 5225.0 and data["safety"]["clearance"]["required"]["ground"] == 100.0
