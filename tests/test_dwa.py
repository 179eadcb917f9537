"""The local planner: dynamic window limits, avoidance of a sphere on the path, corridor, determinism,
moving-obstacle motion, TOML validation, the plan file and the ``fly`` command."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.geometry import above_ground, cylinder_clearance
from uavplan.local import (
    DwaParams,
    DwaPlanner,
    GlobalPath,
    MovingObstacleError,
    MovingObstacles,
    MovingSphere,
    PlanFileError,
    UavLimits,
    absolute_point,
    brake_command,
    global_path_for,
    load_moving_file,
    load_plan_json,
    parse_moving,
    parse_obstacle_flag,
    sample_window,
    simulate,
    vehicle_limits,
)
from uavplan.local.plots import animate_flight, choose_moments
from uavplan.planner import plan_path, write_plan
from uavplan.scenario import Scenario, default_scenario, resolve_scenario
from uavplan.world.terrain import Terrain

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "moving_case3.toml"
TOL = 1e-9


def corridor_scenario() -> tuple[Scenario, GlobalPath]:
    """Flat 600 x 200 map, straight global path along y = 100 at 150 m."""
    sc = Scenario(
        name="flat-corridor",
        terrain=Terrain(np.zeros((200, 600)), source="flat"),
        start=np.array([20.0, 100.0, 150.0]),
        goal=np.array([580.0, 100.0, 150.0]),
    )
    return sc, GlobalPath(np.array([[20.0, 100.0, 150.0], [580.0, 100.0, 150.0]]))


@pytest.fixture(scope="module")
def sphere_flight():
    """A still sphere of radius 20 m sitting on the global path halfway."""
    sc, path = corridor_scenario()
    moving = MovingObstacles([MovingSphere((300.0, 100.0, 150.0), 20.0, (0.0, 0.0, 0.0), None, "S")])
    return simulate(sc, path, moving)


@pytest.fixture(scope="module")
def default_flight(tmp_path_factory: pytest.TempPathFactory):
    """The default synthetic scenario, global path by ACOSRA_R with its default settings, no moving obstacle."""
    sc = default_scenario()
    plan = plan_path(sc, "acosrar", pop_size=500, iterations=200, seed=1)
    out = tmp_path_factory.mktemp("default_flight")
    write_plan(plan, out, figures=False)
    return simulate(sc, global_path_for(sc, plan_json=out / "result.json"))


# The ACOSRA_R polyline of ``default`` seed 1 at 6ce0195 (cost 2932; the paper's model then checked the band at
# the waypoints only). Its long leg crosses a hill 53 m above the ground, 47 m under the band's floor, and passes
# 1 m from obstacle 5, inside the DWA's 6 m margin. Following it as it is, the DWA stalled 283 m short of the goal:
# the UAV climbed to the floor, 50 m off the path, where the corridor and the band left nothing but creeping.
UNDER_THE_BAND = [
    (30.0, 30.0, 226.33),
    (30.06, 30.01, 226.33),
    (33.27, 29.49, 227.38),
    (34.25, 29.47, 227.92),
    (35.31, 29.35, 228.44),
    (135.56, 21.01, 238.6),
    (135.67, 21.01, 238.6),
    (208.21, 9.33, 248.43),
    (208.21, 9.33, 248.43),
    (208.46, 9.33, 248.43),
    (357.51, 97.51, 264.74),
    (370.0, 310.0, 228.28),
]


# ----------------------------------------------------------------------------- limits


@pytest.mark.parametrize(
    "v",
    [(0, 0, 0), (10, 0, 0), (0, 0, -10), (6, 8, 0), (5.77, -5.77, 5.77), (9.9, 0.5, -0.3), (0.2, 0.1, 0)],
)
def test_window_samples_respect_speed_and_acceleration(v):
    lim = UavLimits()
    v = np.asarray(v, dtype=np.float64)
    u = sample_window(v, lim)
    assert u.shape[0] >= 200
    assert np.all(np.linalg.norm(u, axis=1) <= lim.max_speed + TOL)
    assert np.all(np.linalg.norm(u - v, axis=1) <= lim.max_accel * lim.dt + TOL)
    if np.linalg.norm(v) <= lim.max_speed:
        assert np.any(np.all(u == v, axis=1)), "holding the velocity is always a sample"
    assert np.any(np.all(np.isclose(u, brake_command(v, lim)), axis=1)), "full braking is always a sample"


def test_window_reaches_the_full_acceleration():
    lim = UavLimits()
    u = sample_window(np.zeros(3), lim)
    assert np.linalg.norm(u, axis=1).max() == pytest.approx(lim.max_accel * lim.dt)


def test_executed_steps_respect_limits(sphere_flight, default_flight):
    for flight in (sphere_flight, default_flight):
        lim = flight.limits
        speed = np.linalg.norm(flight.log.vel, axis=1)
        accel = np.linalg.norm(np.diff(flight.log.vel, axis=0), axis=1) / lim.dt
        assert speed.max() <= lim.max_speed + TOL
        assert accel.max() <= lim.max_accel + 1e-6
        assert speed.max() > 0.99 * lim.max_speed  # it does fly at full speed


# ----------------------------------------------------------------------------- behaviour


def test_sphere_on_the_path_is_avoided_and_the_path_regained(sphere_flight):
    m = sphere_flight.metrics
    log = sphere_flight.log
    assert m["reached_goal"]
    assert m["collisions"] == 0
    assert m["min_clearance_m"]["moving"]["S"] > 2.0  # beyond UAV size + the 2 m margin's share
    assert m["max_deviation_m"] > 20.0  # it went around the 20 m sphere
    assert m["max_deviation_m"] <= sphere_flight.params.corridor
    after = log.pos[:, 0] > 440.0  # well past the sphere (x = 300 + 20)
    assert log.deviation[after].max() < 3.0
    assert log.deviation[-1] < 1.0


def test_no_moving_obstacles_stays_in_corridor_and_band(default_flight):
    m = default_flight.metrics
    sc = default_flight.scenario
    assert m["reached_goal"]
    assert m["collisions"] == 0
    assert m["max_deviation_m"] <= default_flight.params.corridor
    assert m["brake_steps"] == 0
    h = default_flight.log.clear_ground
    assert h.min() >= sc.altitude[0] - 1e-6 and h.max() <= sc.altitude[1] + 1e-6
    assert min(v for v in m["min_clearance_m"]["static"] if v is not None) > sc.cost.uav_size
    goal = absolute_point(sc, sc.goal)
    assert np.linalg.norm(default_flight.log.pos[-1] - goal) <= default_flight.params.goal_tolerance


def test_a_global_path_under_the_band_is_flown_to_the_goal():
    # The DWA follows the path moved into the band and out of the grown cylinders: it reaches the goal with
    # every hard constraint kept, and stays within the corridor of that reference.
    sc = default_scenario()
    flight = simulate(sc, GlobalPath(np.array(UNDER_THE_BAND)))
    m = flight.metrics
    assert m["reached_goal"] and m["collisions"] == 0 and m["brake_steps"] == 0
    h = flight.log.clear_ground
    assert h.min() >= sc.altitude[0] - 1e-6 and h.max() <= sc.altitude[1] + 1e-6
    assert flight.log.clear_static.min() > sc.cost.uav_size + sc.safety.obstacle_margin
    assert flight.reference is not None and m["reference_shift_m"] > 40.0  # lifted over the hill
    assert flight.reference.exact_distances(flight.log.pos).max() <= flight.params.corridor
    ref = flight.reference.points
    assert above_ground(sc.terrain, ref).min() >= sc.altitude[0] + flight.params.reference_slack - 1e-6
    assert cylinder_clearance(ref, sc.obstacles).min() >= sc.cost.uav_size + sc.safety.obstacle_margin


def test_table8_flight_on_paper3(paper_dem: Path):
    # README's Table 8 / Fig. 11 run (uavplan fly --scenario paper:3 --moving examples/moving_case3.toml), pinned so
    # that a change to the DWA's paper-case output shows. The paper-mode path rises to 212 m above the ground
    # between waypoints (the paper checks the band at the waypoints only); the DWA follows it lowered into the band
    # (16.2 m at most). Before that (f7b0584) the flight took 110.1 s with 172 steps lacking a feasible sample; with
    # the reference alone (before the flight path was cleaned and smoothed over chord length, issue 20) 103.4 s, 17.
    sc = resolve_scenario("paper:3", dem=paper_dem)
    flight = simulate(sc, global_path_for(sc, seed=1), load_moving_file(EXAMPLE))
    m = flight.metrics
    assert m["reached_goal"] and m["collisions"] == 0 and m["brake_steps"] == 0
    assert m["steps"] == 989
    assert m["steps_without_feasible_sample"] == 25
    assert m["reference_shift_m"] == pytest.approx(16.16, abs=0.01)
    assert min(m["min_clearance_m"]["moving"].values()) > 100.0  # the spheres never come near this path


def test_a_path_the_dwa_can_hold_is_followed_as_it_is():
    sc, path = corridor_scenario()
    assert DwaPlanner(sc, path).path is path
    assert simulate(sc, path, time_limit=5.0).metrics["reference_shift_m"] == 0.0


@pytest.mark.parametrize(
    "vertices",
    [
        [(20, 100), (400, 100), (100, 100), (580, 100)],  # doubles back over itself twice
        [(20, 100), (300, 100), (300, 100), (300, 170), (306, 100), (306, 100), (580, 100)],  # a spur, repeated points
        [(20, 100), (300, 100), (200, 104), (300, 108), (580, 100)],  # a hairpin back and forth
    ],
)
def test_hairpins_in_the_global_path_are_flown_through(vertices):
    # Where the path comes back along itself, the nearest path point is ambiguous; progress along the path never
    # goes back, so the UAV does not turn round at the hairpin's tip again and again.
    sc, _ = corridor_scenario()
    path = GlobalPath(np.array([(x, y, 150.0) for x, y in vertices]))
    flight = simulate(sc, path)
    assert flight.metrics["reached_goal"], flight.metrics["final_distance_to_goal_m"]
    assert flight.metrics["collisions"] == 0


def test_deterministic(sphere_flight):
    sc, path = corridor_scenario()
    again = simulate(sc, path, sphere_flight.moving)
    assert np.array_equal(again.log.pos, sphere_flight.log.pos)
    assert np.array_equal(again.log.vel, sphere_flight.log.vel)


def test_brakes_when_nothing_is_admissible():
    sc, path = corridor_scenario()
    # A sphere rushing at the UAV at 40 m/s: every rollout is hit within the horizon.
    moving = MovingObstacles([MovingSphere((75.0, 100.0, 150.0), 20.0, (-40.0, 0.0, 0.0), None, "fast")])
    planner = DwaPlanner(sc, path, moving=moving)
    v = np.array([5.0, 0.0, 0.0])
    d = planner.control(np.array([20.0, 100.0, 150.0]), v, 0.0)
    assert d.braked and d.admissible == 0 and d.stopping == 0
    np.testing.assert_allclose(d.u, brake_command(v, planner.limits))
    assert np.linalg.norm(d.u) == pytest.approx(4.5)
    flight = simulate(sc, path, moving, time_limit=1.0)
    assert flight.metrics["brake_steps"] >= 1
    assert flight.metrics["brake_steps"] == int(flight.log.braked.sum())


def test_emergency_tier_relaxes_the_corridor_only_for_a_sphere():
    sc, path = corridor_scenario()
    p, v = np.array([100.0, 109.9, 150.0]), np.array([0.0, 2.5, 0.0])  # at the edge of a 10 m corridor
    sphere = MovingObstacles([MovingSphere((100.0, 69.9, 150.0), 20.0, (0.0, 3.0, 0.0), None, "M")])
    planner = DwaPlanner(sc, path, params=DwaParams(corridor=10.0), moving=sphere)
    planner.s = 80.0
    d = planner.control(p, v, 0.0)
    assert d.tier == 3 and not d.braked
    assert d.u[1] > 0.0  # it keeps moving away from the sphere, out of the corridor
    alone = DwaPlanner(sc, path, params=DwaParams(corridor=10.0))
    alone.s = 80.0
    d = alone.control(p, v, 0.0)
    assert d.tier == 0 and d.braked  # without a threat the corridor stays hard: brake


def test_sensing_range_hides_far_spheres():
    sc, path = corridor_scenario()
    moving = MovingObstacles([MovingSphere((300.0, 100.0, 150.0), 20.0, (0.0, 0.0, 0.0), None, "S")])
    p, v = np.array([20.0, 100.0, 150.0]), np.array([10.0, 0.0, 0.0])
    assert DwaPlanner(sc, path, params=DwaParams(sense=100.0), moving=moving).control(p, v, 0.0).visible == 0
    assert DwaPlanner(sc, path, params=DwaParams(sense=300.0), moving=moving).control(p, v, 0.0).visible == 1


# ----------------------------------------------------------------------------- moving obstacles


def test_closed_form_motion_of_table8():
    mv = load_moving_file(EXAMPLE)
    assert mv.names == ["O1", "O2"]
    np.testing.assert_allclose(mv.positions(0.0), [[400, 300, 350], [510, 540, 375]])
    o1_35 = mv.positions(35.0)[0]
    np.testing.assert_allclose(o1_35, [266.4, 433.6, 350.0], atol=0.1)
    np.testing.assert_allclose(mv.velocities(35.0)[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(mv.positions(70.0)[0], [400, 300, 350], atol=1e-9)
    assert mv.positions(25.0)[1, 2] == pytest.approx(375.0 + 6.0 * 50.0 / math.pi)  # O2 peaks 95.5 m up
    # Vectorised over times: (N, M, 3).
    assert mv.positions(np.array([0.0, 35.0, 70.0])).shape == (3, 2, 3)


def test_closed_form_matches_the_per_step_rule():
    mv = load_moving_file(EXAMPLE)
    dt, o, t = 0.01, mv.center.copy(), 0.0
    for _ in range(3500):
        t += dt
        o += mv.velocity * dt * np.sin(2 * np.pi * t / mv.period)[:, None]
    np.testing.assert_allclose(o, mv.positions(35.0), atol=0.05)


def test_straight_line_motion_without_period():
    s = parse_obstacle_flag("0,0,100,5,1,2,0")
    mv = MovingObstacles([s])
    np.testing.assert_allclose(mv.positions(10.0)[0], [10, 20, 100])
    assert parse_obstacle_flag("0,0,100,5,1,2,0,40").period == 40.0


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[[moving]]\ncenter = [1, 2, 3]\nradius = -1\n", r"moving\[0\]\.radius: .*greater than 0"),
        ("[[moving]]\nradius = 5\n", r"moving\[0\]\.center: Field required"),
        ("[[moving]]\ncenter = [1, 2]\nradius = 5\n", r"moving\[0\]\.center"),
        ("[[moving]]\ncenter = [1, 2, 3]\nradius = 5\nspeed = 3\n", r"moving\[0\]\.speed: unknown key"),
        ("[[moving]]\ncenter = [1, 2, 3]\nradius = 5\nperiod = 0\n", r"moving\[0\]\.period"),
        ("[[moving]]\ncenter = [1, 2, 3]\nradius = 5\nvelocity = 'fast'\n", r"moving\[0\]\.velocity"),
        ("[moving\n", r"not valid TOML"),
        ("[[obstacle]]\ncenter = [1, 2, 3]\n", r"obstacle: unknown key"),
    ],
)
def test_moving_file_validation(tmp_path, text, pattern):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(MovingObstacleError, match=pattern) as err:
        load_moving_file(f)
    assert "\n" not in str(err.value)
    assert str(f) in str(err.value)


def test_moving_file_missing_and_flags(tmp_path):
    with pytest.raises(MovingObstacleError, match="does not exist"):
        load_moving_file(tmp_path / "none.toml")
    with pytest.raises(MovingObstacleError, match="7 or 8 numbers"):
        parse_obstacle_flag("1,2,3")
    with pytest.raises(MovingObstacleError, match="every field must be a number"):
        parse_obstacle_flag("1,2,3,4,5,6,x")
    with pytest.raises(MovingObstacleError, match="radius must be > 0"):
        parse_obstacle_flag("1,2,3,0,5,6,7")
    assert parse_moving({}).count == 0


# ----------------------------------------------------------------------------- global path input


def test_plan_file_errors(tmp_path):
    sc, _ = corridor_scenario()
    bad = tmp_path / "r.json"
    bad.write_text("{}")
    with pytest.raises(PlanFileError, match="no 'flight_path' or 'path_abs'"):
        load_plan_json(bad)
    bad.write_text(json.dumps({"flight_path": [[1, 2], [3, 4]]}))
    with pytest.raises(PlanFileError, match=r"flight_path\[0\]\[2\]: Field required"):
        load_plan_json(bad)
    bad.write_text(json.dumps({"flight_path": [[1, 2, "3"], [3, 4, float("nan")]]}))
    with pytest.raises(PlanFileError, match=r"flight_path\[1\]\[2\]: Input should be a finite number"):
        load_plan_json(bad)
    bad.write_text("not json")
    with pytest.raises(PlanFileError, match="not valid JSON"):
        load_plan_json(bad)
    with pytest.raises(PlanFileError, match="does not exist"):
        load_plan_json(tmp_path / "missing.json")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"flight_path": [[100, 100, 150], [580, 100, 150]]}))
    with pytest.raises(PlanFileError, match=r"first point .* from the scenario's start"):
        global_path_for(sc, other)
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"path_abs": [[20, 100, 150], [300, 120, 150], [300, 120, 150], [580, 100, 150]]}))
    gp = global_path_for(sc, good)
    assert gp.length == pytest.approx(math.hypot(280, 20) * 2)
    assert gp.vertices.shape == (3, 3)  # the repeated point is dropped


def test_global_path_distances():
    gp = GlobalPath(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0]]))
    pts = np.array([[50.0, 10.0, 0.0], [110.0, 50.0, 0.0], [50.0, 0.0, 5.0]])
    np.testing.assert_allclose(gp.distances(pts, 0.0, gp.length), [10.0, 10.0, 5.0])
    np.testing.assert_allclose(gp.exact_distances(pts), [10.0, 10.0, 5.0])
    s, d = gp.closest(np.array([100.0, 40.0, 0.0]), 0.0, gp.length)
    assert s == pytest.approx(140.0) and d == pytest.approx(0.0)


# ----------------------------------------------------------------------------- plots and the command


def test_moments_and_gif(sphere_flight, tmp_path):
    moments = choose_moments(sphere_flight)
    assert len(moments) == 5
    assert moments == sorted(moments)
    assert moments[-1] == pytest.approx(sphere_flight.log.t[-1])
    gif = animate_flight(sphere_flight, tmp_path / "fly.gif", frames=3, dpi=30)
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == 3


def test_fly_command(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(
        'name = "strip"\n[terrain]\nsynthetic = { seed = 3, width = 320, height = 120 }\n'
        "[mission]\nstart = [20, 60, 150]\ngoal = [300, 60, 150]\n"
    )
    from uavplan.scenario import load_scenario_file

    sc = load_scenario_file(scen)
    start, goal = absolute_point(sc, sc.start), absolute_point(sc, sc.goal)
    plan = tmp_path / "result.json"
    plan.write_text(json.dumps({"flight_path": [start.tolist(), goal.tolist()]}))
    mid = (start + goal) / 2
    moving = tmp_path / "m.toml"
    moving.write_text(f"[[moving]]\ncenter = [{mid[0]}, 100, {mid[2]}]\nradius = 12\nvelocity = [0, -3, 0]\n")
    out = tmp_path / "out"
    runner = CliRunner()
    args = ["fly", "-s", str(scen), "--plan", str(plan), "--moving", str(moving), "--out", str(out), "--no-gif"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output + repr(res.exception)
    assert "reached the goal" in res.output
    assert (out / "fly.png").stat().st_size > 10_000
    assert not (out / "fly.gif").exists()
    record = json.loads((out / "flight.json").read_text())
    assert record["metrics"]["reached_goal"] and record["metrics"]["collisions"] == 0
    assert record["moving_obstacles"][0]["name"] == "O1"
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:8] == ["t", "x", "y", "z", "vx", "vy", "vz", "clearance"]
    assert len(rows) - 2 == record["metrics"]["steps"]

    res = runner.invoke(app, ["fly", "-s", str(scen), "--plan", str(plan), "--dt", "0", "--out", str(out)])
    assert res.exit_code == 2 and res.stderr.startswith("error: --dt must be"), res.output
    moving.write_text("[[moving]]\nradius = 3\n")
    res = runner.invoke(app, ["fly", "-s", str(scen), "--plan", str(plan), "--moving", str(moving), "-o", str(out)])
    assert res.exit_code == 2 and "moving" in res.stderr and len(res.stderr.splitlines()) == 1, res.output


def test_a_climb_limited_uav_slows_to_hold_a_steep_path():
    # A 1:2 climb at 10 m/s needs 4.5 m/s upwards; with 1.5 m/s the DWA slows along the path instead of flying on
    # level and drifting under it to the corridor's edge (default seed 1 flew 831 cells for a 544-cell path).
    sc = dataclasses.replace(corridor_scenario()[0], altitude=(20.0, 400.0), goal=np.array([580.0, 100.0, 290.0]))
    path = GlobalPath(np.array([[20.0, 100.0, 150.0], [300.0, 100.0, 290.0], [580.0, 100.0, 290.0]]))
    limits = UavLimits(max_speed=10.0, max_accel=5.0, dt=0.1, max_climb=1.5, max_descent=1.5)
    m = simulate(sc, path, limits=limits).metrics
    assert m["reached_goal"] and m["collisions"] == 0
    assert m["max_deviation_m"] < 5.0
    assert m["flown_length_m"] < 1.02 * path.length


def test_vehicle_limits_are_the_papers_in_paper_mode(paper_dem: Path):
    paper = vehicle_limits(resolve_scenario("paper:3", dem=paper_dem))
    assert (paper.max_speed, paper.max_climb, paper.max_descent) == (10.0, None, None)  # §5.2.4, Table 8 unchanged
    sc = default_scenario()
    flight = vehicle_limits(sc)
    v = sc.vehicle
    speed = v.cruise_speed / sc.terrain.metres_per_unit
    assert (flight.max_speed, flight.max_climb, flight.max_descent) == (speed, v.climb_rate, v.descent_rate)
    assert vehicle_limits(sc, max_speed=4.0).max_speed == 4.0


def test_fly_follows_a_plan_over_the_scenario_it_was_planned_on(tmp_path: Path) -> None:
    """``fly --plan result.json`` without --scenario flies over the plan's own scenario (here paper:3), not default."""
    runner = CliRunner()
    plan_dir = tmp_path / "plan"
    res = runner.invoke(
        app, ["plan", "-s", "paper:3", "--pop", "20", "--iters", "5", "--out", str(plan_dir), "--no-figures"]
    )
    assert res.exit_code == 0, res.output
    out = tmp_path / "fly"
    args = ["fly", "--plan", str(plan_dir / "result.json"), "--out", str(out), "--no-figures", "--time-limit", "3"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output + repr(res.exception)
    record = json.loads((out / "flight.json").read_text())
    assert record["scenario"] == "paper:3"


def test_a_flight_that_compiles_says_its_step_times_include_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The first ``fly`` after installing spends its first steps compiling numba's DWA kernels: the summary says so
    beside the step time (once, as ``plan`` does); a warm flight does not."""
    import uavplan.warmup

    runner = CliRunner()
    plan_dir = tmp_path / "plan"
    res = runner.invoke(app, ["plan", "--pop", "20", "--iters", "5", "--out", str(plan_dir), "--no-figures"])
    assert res.exit_code == 0, res.output
    args = ["fly", "--plan", str(plan_dir / "result.json"), "--no-figures", "--time-limit", "2", "--out"]
    warm = runner.invoke(app, [*args, str(tmp_path / "warm")])
    assert warm.exit_code == 0, warm.output
    assert "ms per control step" in warm.output and "compiling" not in warm.output
    counts = iter([3, 10])  # before and after the flight: 7 signatures compiled during it
    monkeypatch.setattr(uavplan.warmup, "compiled_here", lambda: next(counts))
    cold = runner.invoke(app, [*args, str(tmp_path / "cold")])
    assert cold.exit_code == 0, cold.output
    assert "the step times include numba compiling 7 kernel signatures" in cold.output
