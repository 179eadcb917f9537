"""Safety margins: obstacle margin, ground clearance along segments, maximum altitude (issue 9)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import flat_terrain, make_scenario

from uavplan import cli, geometry
from uavplan._optional import numba_module
from uavplan.cost import Backend, evaluate_paths
from uavplan.errors import ScenarioError
from uavplan.problem import PathProblem
from uavplan.repair import infeasible_waypoints, repair_waypoints
from uavplan.scenario import SafetyParams, default_scenario, load_scenario_file
from uavplan.trajectory import curve_safety, flight_path
from uavplan.world.terrain import Terrain

BACKENDS: list[Backend] = ["numpy"]
if numba_module("_cost_numba") is not None:
    BACKENDS.append("numba")

# One cylinder of radius 20 (R + D = 21) at (100, 100) from 0 to 300 m; the path passes at y = 100 + gap.
CYL = (100.0, 100.0, 0.0, 20.0, 300.0)


def _passing(gap: float, margin: float, **safety: float | None) -> tuple[float, float]:
    """(numpy, numba) total of start -> waypoint -> goal passing ``gap`` beyond R + D beside the cylinder."""
    y = 100.0 + 21.0 + gap
    sc = make_scenario((20, y, 150), (180, y, 150), obstacles=[CYL]).with_safety(obstacle_margin=margin, **safety)
    w = np.array([[[100.0, y, 150.0]]])
    return tuple(float(evaluate_paths(sc, w, backend=b).total[0]) for b in BACKENDS)  # type: ignore[return-value]


def test_obstacle_margin_is_a_hard_constraint_sideways() -> None:
    assert np.all(np.isfinite(_passing(3.0, 0.0)))
    assert np.all(np.isinf(_passing(3.0, 5.0)))
    assert np.all(np.isfinite(_passing(5.5, 5.0)))
    # the threat term is the paper's (ring R + D + L), unchanged by the margin
    assert len(set(_passing(5.5, 5.0) + _passing(5.5, 0.0))) == 1


@pytest.mark.parametrize("backend", BACKENDS)
def test_obstacle_margin_above_the_top_face(backend: Backend) -> None:
    low = (100.0, 100.0, 0.0, 20.0, 147.0)  # top at 147 m; the path flies level at 150 m over its centre
    sc = make_scenario((20, 100, 150), (180, 100, 150), obstacles=[low])
    w = np.array([[[100.0, 100.0, 150.0]]])
    assert np.isfinite(evaluate_paths(sc, w, backend=backend).total[0])
    assert np.isinf(evaluate_paths(sc.with_safety(obstacle_margin=5.0), w, backend=backend).threat[0])
    assert np.isfinite(evaluate_paths(sc.with_safety(obstacle_margin=2.0), w, backend=backend).total[0])


def _ridge(height: float) -> Terrain:
    """Flat ground with a one-column ridge at map x = 100."""
    elev = np.zeros((200, 200))
    elev[:, 99] = height
    return Terrain(elev, source="ridge")


@pytest.mark.parametrize("backend", BACKENDS)
def test_ground_clearance_is_checked_on_every_cell_between_waypoints(backend: Backend) -> None:
    # Waypoints at x = 60 and 140 are 120 m above flat ground; the ridge between them comes to 30 m below.
    sc = make_scenario((20, 50, 120), (180, 50, 120), terrain=_ridge(30.0), n_waypoints=2)
    w = np.array([[[60.0, 50.0, 120.0], [140.0, 50.0, 120.0]]])
    assert np.isfinite(evaluate_paths(sc, w, backend=backend).total[0])  # the paper: waypoints only
    strict = sc.with_safety(ground_clearance=100.0)
    assert np.isinf(evaluate_paths(strict, w, backend=backend).altitude[0])
    assert np.isfinite(evaluate_paths(sc.with_safety(ground_clearance=90.0), w, backend=backend).total[0])
    # a waypoint exactly at the clearance is feasible (no float noise from z + ground - ground)
    flat = make_scenario((20, 50, 100), (180, 50, 100), terrain=flat_terrain(200, 200, 37.3), n_waypoints=2)
    w2 = np.array([[[60.0, 50.0, 100.0], [140.0, 50.0, 100.0]]])
    assert np.isfinite(evaluate_paths(flat.with_safety(ground_clearance=100.0), w2, backend=backend).total[0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_max_altitude_along_segments(backend: Backend) -> None:
    valley = np.full((200, 200), 50.0)
    valley[:, 99] = 0.0
    sc = make_scenario((20, 50, 120), (180, 50, 120), terrain=Terrain(valley), n_waypoints=2)
    w = np.array([[[60.0, 50.0, 120.0], [140.0, 50.0, 120.0]]])
    assert np.isinf(evaluate_paths(sc.with_safety(max_altitude=150.0), w, backend=backend).total[0])
    assert np.isfinite(evaluate_paths(sc.with_safety(max_altitude=175.0), w, backend=backend).total[0])


def test_backends_agree_with_margins_on_random_paths() -> None:
    if len(BACKENDS) < 2:
        pytest.skip("numba not importable")
    sc = default_scenario().with_safety(max_altitude=250.0)
    problem = PathProblem(sc.with_waypoints(6))
    w = problem.encoding.decode(problem.sample_initial(400, np.random.default_rng(4)))  # repaired random paths
    a, b = evaluate_paths(sc, w, backend="numpy"), evaluate_paths(sc, w, backend="numba")
    np.testing.assert_array_equal(a.feasible, b.feasible)
    for term in ("total", "length", "threat", "altitude", "smoothness"):  # sums in another order: ulps apart
        np.testing.assert_allclose(getattr(a, term), getattr(b, term), rtol=1e-12)
    paper = evaluate_paths(sc.with_safety(obstacle_margin=0.0, ground_clearance=None, max_altitude=None), w)
    # the margins only remove paths, never change a feasible one's cost
    assert np.all(paper.feasible[a.feasible]) and 0 < a.feasible.sum() < paper.feasible.sum()
    np.testing.assert_array_equal(a.total[a.feasible], paper.total[a.feasible])


@pytest.mark.parametrize("operator", ["x", "y", "z"])
def test_repair_moves_waypoints_out_of_the_margin(operator: str) -> None:
    sc = default_scenario()
    assert sc.safety.obstacle_margin == 5.0
    k = sc.keep_out()
    rng = np.random.default_rng(7)
    # waypoints in the 5 m shell around each cylinder: outside R + D, inside R + D + 5
    idx = rng.integers(0, k.count, 600)
    ang = rng.uniform(0, 2 * np.pi, 600)
    rad = k.radius[idx] - rng.uniform(0.1, 4.9, 600)
    w = np.stack([k.cx[idx] + rad * np.cos(ang), k.cy[idx] + rad * np.sin(ang), np.full(600, 150.0)], axis=1)
    w = w[sc.terrain.contains(w[:, 0], w[:, 1])][:, None, :]
    bad = infeasible_waypoints(sc, w)
    assert bad.mean() > 0.5
    for backend in ("auto", "numpy"):
        out = repair_waypoints(sc, w, operator, np.random.default_rng(1), backend=backend)
        still = infeasible_waypoints(sc, out)
        assert still.mean() < 0.02  # only where no free position exists on the line (or no room to lift)


def test_start_or_goal_inside_the_margin_is_refused_by_name() -> None:
    sc = make_scenario((100, 124, 150), (180, 50, 150), obstacles=[CYL])  # 3 m beyond R + D
    with pytest.raises(ScenarioError, match=r"mission\.start.*inside obstacles\[0\].*obstacle margin 5"):
        sc.with_safety(obstacle_margin=5.0)
    with pytest.raises(ScenarioError, match=r"mission\.goal: 150 m above ground is below the ground clearance 160"):
        make_scenario((20, 50, 170), (180, 50, 150)).with_safety(ground_clearance=160.0)
    with pytest.raises(ScenarioError, match=r"safety\.obstacle_margin"):
        sc.with_safety(obstacle_margin=-1.0)
    with pytest.raises(ScenarioError, match=r"safety\.max_altitude"):
        sc.with_safety(ground_clearance=120.0, max_altitude=110.0)


def test_defaults_paper_none_default_and_toml_five_metres(tmp_path: Path) -> None:
    assert make_scenario((20, 50, 150), (180, 50, 150)).safety == SafetyParams()
    assert default_scenario().safety == SafetyParams(5.0, 100.0, None)
    toml = tmp_path / "s.toml"
    toml.write_text(
        "[terrain]\nsynthetic = { seed = 1, width = 100, height = 100 }\n"
        "[mission]\nstart = [10, 10, 150]\ngoal = [90, 90, 150]\naltitude = [80, 200]\n"
    )
    assert load_scenario_file(toml).safety == SafetyParams(5.0, 80.0, None)
    toml.write_text(toml.read_text() + "[safety]\nobstacle_margin = 2\nground_clearance = 60\nmax_altitude = 300\n")
    sc = load_scenario_file(toml)
    assert sc.safety == SafetyParams(2.0, 60.0, 300.0)
    assert sc.describe()["safety"] == {"obstacle_margin": 2.0, "ground_clearance": 60.0, "max_altitude": 300.0}


def test_flight_path_keeps_the_margins() -> None:
    sc = make_scenario((20, 100, 150), (180, 100, 150), obstacles=[(100, 160, 0, 20, 300)], n_waypoints=3)
    sc = sc.with_safety(obstacle_margin=5.0, ground_clearance=100.0)
    # a corner 28 m from the cylinder's axis (R + D + 5 = 26): the polyline keeps the margin
    pts = np.array([[20, 100, 150], [70, 100, 150], [100, 132, 150], [130, 100, 150], [180, 100, 150]], float)
    fp = flight_path(sc, pts)
    assert not fp.polyline_safety.violates_margin and not fp.polyline_safety.below_clearance
    flown = curve_safety(sc, fp.points)
    assert not flown.violates_margin and not flown.below_clearance
    assert flown.min_obstacle_clearance >= 1.0 + 5.0 - 1e-9
    inside = curve_safety(sc, geometry.absolute(sc.terrain, np.array([[100.0, 136.0, 150.0], [100.0, 137.0, 150.0]])))
    assert inside.violates_margin and not inside.collides


def _run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out = capsys.readouterr()
    return (0 if info.value.code is None else int(info.value.code)), out.out, out.err


def test_cli_margin_options_and_clearance_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fast = ["plan", "--pop", "30", "--iters", "5", "--no-figures"]
    code, out, _ = _run(monkeypatch, capsys, *fast, "--margin", "8", "--ground-clearance", "110", "-o", str(tmp_path))
    assert code == 0
    assert "flown curve: min clearance to obstacles" in out
    assert "required 9.0 cells sideways (8.0 m above a top) and 110.0 m" in out  # default: a map in cell units
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["scenario"]["safety"] == {"obstacle_margin": 8.0, "ground_clearance": 110.0, "max_altitude": None}
    clear = data["safety"]["clearance"]
    assert clear["required"] == {"obstacle": 9.0, "above_top": 8.0, "ground": 110.0}
    for curve in ("polyline", "flown"):
        assert clear[curve]["obstacle"] >= 8.0 - 1e-9 and clear[curve]["ground"] >= 110.0 - 1e-9
    code, out, _ = _run(monkeypatch, capsys, *fast, "--margin", "0", "--ground-clearance", "waypoints")
    assert code == 0 and "the band at the waypoints" in out
    for bad, words in (
        (["--margin", "-1"], "--margin must be"),
        (["--ground-clearance", "low"], "--ground-clearance must be"),
        (["--metric"], "--metric converts the paper"),
        (["--margin", "200"], "mission.start"),
    ):
        code, _, err = _run(monkeypatch, capsys, *fast, *bad)
        assert code == 2 and err.startswith("error: ") and words in err and len(err.splitlines()) == 1


def test_the_dwa_keeps_the_scenario_margin_to_static_cylinders() -> None:
    from uavplan.local import DwaParams, GlobalPath, simulate

    # The global path passes 5 m inside a tall cylinder; the DWA's own margin is 2 m, the scenario's 8 m.
    sc = make_scenario((20, 100, 150), (580, 100, 150), obstacles=[(300, 115, 0, 20, 400)], terrain=flat_terrain(600))
    path = GlobalPath(np.array([[20.0, 100.0, 150.0], [580.0, 100.0, 150.0]]))
    flight = simulate(sc.with_safety(obstacle_margin=8.0), path, params=DwaParams(w_static=0.0))
    assert flight.metrics["reached_goal"] and flight.metrics["collisions"] == 0
    assert flight.log.clear_static.min() >= 1.0 + 8.0 - 1e-6
