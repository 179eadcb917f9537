"""The planner, the flight-path verification and `uavplan plan`."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan.planner import budget_for, plan_path, write_plan
from uavplan.scenario import Cylinders, Scenario, default_scenario
from uavplan.trajectory import curve_safety, densify_polyline, flight_path, obstacle_clearance, smooth_polyline
from uavplan.vehicle import Vehicle
from uavplan.world.terrain import Terrain


@pytest.fixture(scope="module")
def quick_plan():
    return plan_path(default_scenario(), "acosrar", pop_size=60, iterations=40, seed=3)


def test_planner_finds_a_feasible_path_on_the_embedded_scenario(quick_plan) -> None:
    res = quick_plan.result
    assert res.feasible and math.isfinite(res.cost)
    assert res.evaluations == budget_for(60, 40, None) == 60 * 41
    assert quick_plan.points.shape == (12, 3)
    np.testing.assert_array_equal(quick_plan.points[0], default_scenario().start)
    np.testing.assert_array_equal(quick_plan.points[-1], default_scenario().goal)
    terms = res.info["terms"]
    assert terms["total"] == pytest.approx(
        5 * terms["length"] + terms["threat"] + 10 * terms["altitude"] + terms["smoothness"]
    )
    fp = quick_plan.flight_path
    assert np.linalg.norm(np.diff(fp, axis=0), axis=1).max() <= 1.0 + 1e-9
    assert not quick_plan.flight.polyline_safety.collides


def test_plan_is_reproducible() -> None:
    a = plan_path(default_scenario(), "acor", pop_size=30, iterations=10, seed=9)
    b = plan_path(default_scenario(), "acor", pop_size=30, iterations=10, seed=9)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.result.cost == b.result.cost


def test_write_plan_files(quick_plan, tmp_path: Path) -> None:
    written = write_plan(quick_plan, tmp_path)
    assert written.failed == {}
    files = written.files
    for name in ("path.csv", "result.json", "view3d.png", "top.png", "convergence.png"):
        assert (tmp_path / name).is_file() and (tmp_path / name).stat().st_size > 0
    lines = (tmp_path / "path.csv").read_text().splitlines()
    assert lines[0] == "x,y,z,z_abs" and len(lines) == 13
    # Every coordinate reads back to the very double that was planned (no rounding to 6 decimals).
    read_back = np.array([[float(v) for v in line.split(",")[:3]] for line in lines[1:]])
    np.testing.assert_array_equal(read_back, quick_plan.points)
    data = json.loads(files["result"].read_text())
    assert data["algorithm"] == "acosrar" and data["seed"] == 3
    assert data["evaluations"] == quick_plan.result.evaluations
    assert len(data["history"]["best_cost"]) == quick_plan.result.iterations + 1
    for key in ("polyline", "smoothed"):
        assert data["safety"][key]["min_obstacle_clearance"] is not None
        assert data["safety"][key]["min_ground_clearance"] is not None
    assert data["safety"]["flight_path"] in ("smoothed", "polyline")
    # A reason is given exactly when the polyline is flown instead of the smoothed curve.
    assert (data["safety"]["why_polyline"] is None) == (data["safety"]["flight_path"] == "smoothed")


def _flat(obstacles) -> Scenario:
    return Scenario(
        name="flat",
        terrain=Terrain(np.zeros((200, 300))),
        start=np.array([10.0, 100.0, 150.0]),
        goal=np.array([290.0, 100.0, 150.0]),
        obstacles=Cylinders.from_rows(obstacles),
    )


def test_obstacle_clearance_is_the_euclidean_distance_to_the_solid() -> None:
    sc = _flat([(100.0, 100.0, 0.0, 10.0, 50.0)])
    pts = np.array([[130.0, 100.0, 20.0], [100.0, 100.0, 80.0], [120.0, 100.0, 80.0], [105.0, 100.0, 25.0]])
    d = obstacle_clearance(sc, pts)[:, 0]
    np.testing.assert_allclose(d, [20.0, 30.0, math.hypot(10.0, 30.0), -5.0])


def test_smoothing_keeps_endpoints_and_spacing() -> None:
    pts = np.array([[10.0, 10.0, 100.0], [60.0, 80.0, 120.0], [120.0, 20.0, 110.0], [200.0, 90.0, 150.0]])
    for method in ("csaps", "bspline"):
        curve = smooth_polyline(pts, method)  # type: ignore[arg-type]
        np.testing.assert_array_equal(curve[0], pts[0])
        np.testing.assert_array_equal(curve[-1], pts[-1])
        assert np.linalg.norm(np.diff(curve, axis=0), axis=1).max() <= 1.0
    dense = densify_polyline(pts)
    assert np.linalg.norm(np.diff(dense, axis=0), axis=1).max() <= 1.0 + 1e-12


def test_unsafe_smoothing_falls_back_to_the_polyline() -> None:
    # A right-angle corner with an obstacle inside the turn, 5 m from both legs: cutting the corner
    # at p = 0.95 comes closer to it than the polyline ever does.
    sc = _flat([(120.0, 80.0, 0.0, 10.0, 1000.0)])
    points = np.array([[10.0, 95.0, 150.0], [135.0, 95.0, 150.0], [135.0, 20.0, 150.0], [290.0, 20.0, 150.0]])
    fp = flight_path(sc, points, "csaps", 0.95, retries=0)
    assert fp.chosen != "smoothed"
    assert any("meets an obstacle" in r for r in fp.reasons)
    assert fp.smoothed_safety is not None
    assert fp.smoothed_safety.min_obstacle_clearance < fp.polyline_safety.min_obstacle_clearance == pytest.approx(5.0)
    with_margin = sc.with_safety(obstacle_margin=3.5)
    fp = flight_path(with_margin, points, "csaps", 0.95, retries=0)
    assert fp.chosen == "polyline"
    np.testing.assert_array_equal(fp.points, fp.polyline)
    # The arcs of the default vehicle's 17.7 m radius cut 1.1 m into the corner: outside R + D, so the
    # rounded polyline is flown (judged by the hard constraints, not the polyline's closest approach).
    fp = flight_path(sc, points, "csaps", 0.95, retries=4)
    assert fp.chosen == "rounded" and fp.rounded_safety is not None and not fp.warnings
    assert sc.cost.uav_size < fp.rounded_safety.min_obstacle_clearance < fp.polyline_safety.min_obstacle_clearance
    assert fp.shape is not None and fp.shape.min_turn_radius >= sc.vehicle.min_turn_radius * (1 - 1e-3)
    # With a 3.5 m margin (keep-out 4.5 m beyond R) no arc fits: the polyline is flown, and the warnings
    # name both right-angle corners and the limits they break.
    fp = flight_path(sc.with_safety(obstacle_margin=3.5), points, "csaps", 0.95, retries=4)
    assert fp.chosen == "polyline"
    assert any("the arc at corner 1 passes 3.90 m" in r for r in fp.reasons)
    assert any("corner 1 (135, 95) turns 90°" in w for w in fp.warnings)
    assert any("no radius; vehicle minimum 17.7 m" in w for w in fp.warnings)
    # A vehicle turning on 2 m gets its corners rounded there too, each arc clear of the keep-out solid.
    fp = flight_path(
        sc.with_safety(obstacle_margin=3.5).with_vehicle(Vehicle(turn_radius=2.0)), points, "csaps", 0.95, retries=4
    )
    assert fp.chosen == "rounded" and fp.rounded_safety is not None and not fp.rounded_safety.violates_margin
    assert fp.shape is not None and fp.shape.min_turn_radius >= 2.0 * (1 - 1e-3)


def test_curve_safety_reports_collisions_and_band() -> None:
    sc = _flat([(150.0, 100.0, 0.0, 20.0, 120.0)])
    through = densify_polyline(np.array([[10.0, 100.0, 100.0], [290.0, 100.0, 100.0]]))
    s = curve_safety(sc, through)
    assert s.collides and s.min_obstacle_clearance < 0
    over = densify_polyline(np.array([[10.0, 100.0, 150.0], [290.0, 100.0, 150.0]]))
    s = curve_safety(sc, over)
    assert not s.collides and s.min_obstacle_clearance == pytest.approx(30.0)
    low = densify_polyline(np.array([[10.0, 150.0, 150.0], [290.0, 150.0, 50.0]]))
    assert curve_safety(sc, low).band_violations > 0


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavplan.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_cli_plan_writes_outputs(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = _cli("plan", "--pop", "40", "--iters", "15", "--seed", "2", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "best cost" in r.stdout and "evaluations 640 / 640" in r.stdout
    assert (out / "result.json").is_file() and (out / "view3d.png").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan", "--algorithm", "nope"], "unknown algorithm 'nope'"),
        (["plan", "--param", "bogus=1"], "has no parameter bogus"),
        (["plan", "--profile", "matlab"], "unknown profile"),
        (["plan", "--evals", "0"], "greater than or equal to 1"),
    ],
)
def test_cli_plan_bad_input(tmp_path: Path, args: list[str], message: str) -> None:
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode != 0
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_cli_algorithms_lists_registry(tmp_path: Path) -> None:
    r = _cli("algorithms", cwd=tmp_path)
    assert r.returncode == 0
    from uavplan.optimisers import available

    for name in available():
        assert f"{name}:" in r.stdout
    assert r.stdout.count("reference:") == r.stdout.count("parameters:") == len(available())


def test_every_registered_algorithm_plans_and_shares_the_initial_population() -> None:
    from uavplan.optimisers import available

    # The OMPL planners spend planner time, not evaluations (tests/test_sampling.py covers them).
    names = available(evaluation_budget=True)
    assert {"pso", "spso", "acopar", "eefo", "hloa", "avoa", "ccoavoa", "cmaes", "de", "acosrar"} <= set(names)
    first_best = {}
    for name in names:
        plan = plan_path(default_scenario(), name, pop_size=30, iterations=5, seed=11)
        assert plan.result.evaluations == 30 * 6
        assert plan.result.algorithm == name
        first_best[name] = plan.result.history[0]
    # Same seed: every algorithm starts from the same repaired random population (paper §5.2.2).
    assert len(set(first_best.values())) == 1
