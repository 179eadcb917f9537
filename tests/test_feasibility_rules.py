"""Issue 20 §3: the violation measure, the feasibility rules in flight mode and the hard-but-feasible family."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from uavplan.cost import evaluate_paths, path_violation, worst_violation
from uavplan.errors import InfeasibleScenarioError
from uavplan.hardmaps import hard_scenario, route_waypoints
from uavplan.optimisers import get_algorithm, initial_population
from uavplan.optimisers.base import REGISTRY
from uavplan.planner import plan_path
from uavplan.problem import PathProblem, cost_bound
from uavplan.scenario import default_scenario


def _scenarios() -> list:
    """Flight-mode maps with every kind of constraint: margins, ground clearance, a ceiling, rugged ground."""
    return [
        default_scenario(),
        default_scenario().with_safety(max_altitude=180.0),
        hard_scenario(0),
    ]


def _near_boundary(sc, rng: np.random.Generator, pairs: int = 60) -> np.ndarray:
    """Waypoint sets within about 1e-9 of the feasibility boundary: bisection between a feasible and an
    infeasible path, both ends kept."""
    pb = PathProblem(sc, feasibility_rules=False)
    w = pb.encoding.decode(pb.sample_initial(4000, rng))
    feasible = evaluate_paths(sc, w, check=False).feasible
    good, bad = w[feasible], w[~feasible]
    if not good.shape[0]:  # a hard map: its hidden route is the feasible end
        good = route_waypoints(0)[None]
    assert evaluate_paths(sc, good, check=False).feasible.all() and bad.shape[0]
    a = good[rng.integers(0, good.shape[0], pairs)]
    b = bad[rng.integers(0, bad.shape[0], pairs)]
    for _ in range(45):
        mid = 0.5 * (a + b)
        ok = evaluate_paths(sc, mid, check=False).feasible
        a = np.where(ok[:, None, None], mid, a)
        b = np.where(ok[:, None, None], b, mid)
    return np.concatenate([a, b])


@pytest.mark.parametrize("case", range(3))
def test_violation_is_zero_exactly_when_feasible(case: int) -> None:
    sc = _scenarios()[case]
    rng = np.random.default_rng(case)
    pb = PathProblem(sc)
    w = pb.encoding.decode(pb.sample_uniform(10_000, rng))
    w = np.concatenate([w, _near_boundary(sc, rng)])
    feasible = evaluate_paths(sc, w, check=False).feasible
    v = path_violation(sc, w, check=False)
    assert 0 < feasible.sum() < feasible.size or case == 2  # the hard map: random paths are all infeasible
    np.testing.assert_array_equal(v.total == 0.0, feasible)
    assert np.all(v.total >= 0.0)
    # the numpy reference agrees (on a share of the paths: it is the slow one)
    sub = np.concatenate([w[:800], w[-120:]])
    ref = path_violation(sc, sub, backend="numpy", check=False)
    fast = path_violation(sc, sub, backend="numba", check=False)
    for name in ("keep_out", "below", "above"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(ref.total == 0.0, evaluate_paths(sc, sub, check=False).feasible)


def test_violation_measures_depth_and_shortfall() -> None:
    sc = default_scenario()
    o = sc.obstacles
    # a path straight through the axis of obstacles[0], level: the depth is the whole keep-out radius
    k = sc.keep_out()
    z = float(o.base[0] + 50.0 - sc.terrain.height_at(o.cx[0], o.cy[0]))
    wps = np.array([[o.cx[0] - 80.0, o.cy[0], z], [o.cx[0], o.cy[0], z], [o.cx[0] + 80.0, o.cy[0], z]])
    v = path_violation(sc, wps[None])
    assert v.keep_out[0] >= k.radius[0] - 1e-6
    # waypoints under the band count by how far they are under it
    low = np.array([[100.0, 100.0, 90.0]])
    assert path_violation(sc, low[None]).below[0] >= 10.0 - 1e-9


def test_flight_mode_values_order_by_the_feasibility_rules() -> None:
    sc = default_scenario()
    pb = PathProblem(sc)
    assert pb.ranks_by_violation and pb.infeasible_from == cost_bound(sc)
    x = pb.sample_initial(3000, np.random.default_rng(5))
    f = pb.evaluate(x)
    ev = pb.evaluate_paths(x)
    feasible = ev.cost.feasible
    assert feasible.any() and (~feasible).any()
    assert f[feasible].max() < pb.infeasible_from <= f[~feasible].min()
    np.testing.assert_array_equal(f[feasible], ev.cost.total[feasible])
    v = path_violation(sc, ev.waypoints[~feasible], check=False).total
    np.testing.assert_allclose(f[~feasible] - pb.infeasible_from, v, rtol=1e-6, atol=1e-6)
    assert pb.cost_of(float(f[~feasible][0])) == math.inf and pb.violation_of(float(f[feasible][0])) == 0.0
    # paper semantics: the same paths cost +inf, as before
    paper = PathProblem(sc, feasibility_rules=False)
    np.testing.assert_array_equal(paper.evaluate(x), ev.cost.total)
    # the scenario's mode decides by default: a paper-mode scenario keeps +inf
    assert not PathProblem(dataclasses.replace(sc, mode="paper")).ranks_by_violation


def test_cost_bound_is_above_every_feasible_cost() -> None:
    sc = default_scenario()
    pb = PathProblem(sc, feasibility_rules=False)
    f = pb.evaluate(pb.sample_uniform(20_000, np.random.default_rng(2)))
    assert f[np.isfinite(f)].max() < cost_bound(sc)


def test_a_flight_mode_start_never_stops_on_infeasible_candidates() -> None:
    sc = hard_scenario(1)
    with pytest.raises(InfeasibleScenarioError, match="no feasible path among"):
        initial_population(PathProblem(sc, feasibility_rules=False), 100, np.random.default_rng(1), max_passes=3)
    start = initial_population(PathProblem(sc), 100, np.random.default_rng(1))
    assert start.x.shape == (100, PathProblem(sc).dim) and start.evaluations == 100


HARD_SEEDS = (0, 1, 2)


@pytest.mark.parametrize("seed", HARD_SEEDS)
def test_hard_family_random_start_finds_nothing_but_the_search_does(seed: int) -> None:
    sc = hard_scenario(seed)
    assert np.ptp(sc.terrain.elevation) > 700.0
    assert evaluate_paths(sc, route_waypoints(seed)[None]).feasible[0]  # feasible: the hidden route is a witness
    paper = PathProblem(sc, feasibility_rules=False)
    f = paper.evaluate(paper.sample_initial(10_000, np.random.default_rng(seed)))
    assert not np.isfinite(f).any()  # the paper's start: nothing feasible
    plan = plan_path(sc, "acosrar", pop_size=100, iterations=200, seed=seed, smoothing="none")
    assert plan.result.feasible
    cost = evaluate_paths(sc, plan.points[1:-1][None]).total[0]
    assert plan.result.cost == cost < cost_bound(sc)  # the report is the path's cost, never a ranking value
    hist = plan.result.history
    assert np.all(np.isinf(hist) | (hist < cost_bound(sc)))


def test_every_optimiser_runs_in_flight_mode_on_a_hard_map() -> None:
    sc = hard_scenario(2)
    get_algorithm("acosrar")  # loads the registry
    for name in sorted(n for n in REGISTRY if not n.startswith("ompl-")):
        try:
            plan = plan_path(sc, name, pop_size=30, iterations=30, seed=3, smoothing="none")
        except InfeasibleScenarioError as exc:
            assert "no path keeps" in str(exc), name  # a budget this small may end infeasible, and says why
            continue
        assert plan.result.cost < cost_bound(sc), name


def test_a_truly_infeasible_map_says_which_constraint_by_how_much_and_where() -> None:
    sc = hard_scenario(2).with_safety(ground_clearance=149.0, max_altitude=151.0)
    with pytest.raises(InfeasibleScenarioError) as err:
        plan_path(sc, "acosrar", pop_size=30, iterations=10, seed=1, smoothing="none")
    text = str(err.value)
    assert "\n" not in text
    # the rugged ground outside the valley breaks the ceiling, its floor the clearance: either is named, with
    # the amount and the place
    assert re.fullmatch(
        r"hard:2: no path (keeps 149 m above ground: the best found comes to [0-9.]+ m short over"
        r"|stays below 151 m above ground: the best found goes [0-9.]+ m over it at) \(\d+, \d+\)",
        text,
    ), text


def test_worst_violation_names_the_obstacle() -> None:
    sc = default_scenario().with_safety(ground_clearance=None)
    o = sc.obstacles
    z = 150.0  # in the band, below the cylinder's top
    pts = np.array([sc.start, [o.cx[1] - 60.0, o.cy[1], z], [o.cx[1] + 60.0, o.cy[1], z], sc.goal])
    worst = worst_violation(sc, pts)
    assert worst is not None and worst.constraint == "keep_out" and worst.index == 1
    assert abs(worst.y - o.cy[1]) < 1.0 and abs(worst.x - o.cx[1]) < 1.0
    assert "obstacles[1]" in worst.message(sc)


def test_a_sampling_planner_keeps_planning_for_a_first_solution_in_flight_mode() -> None:
    pytest.importorskip("ompl")
    sc = hard_scenario(1)
    params = {"time": 0.002, "first_solution_cap": 1500.0}  # at most 3 s
    plan = plan_path(sc, "ompl-bitstar", seed=4, params=params, smoothing="none")
    o = plan.result.info["ompl"]
    assert o["exact_solution"] and plan.result.feasible
    assert 0.0018 < o["solve_s"] < 3.5


def test_a_sampling_planner_scores_the_polyline_it_flies_when_no_waypoints_reproduce_it() -> None:
    pytest.importorskip("ompl")
    sc = hard_scenario(2, n_waypoints=1)  # one waypoint cannot follow the winding valley
    plan = plan_path(sc, "ompl-bitstar", seed=2, params={"time": 1.0}, smoothing="none")
    o = plan.result.info["ompl"]
    assert o["scored"] == "polyline" and plan.result.feasible
    poly = np.asarray(o["polyline_abs"])
    assert plan.points.shape == poly.shape
    np.testing.assert_allclose(plan.points[1:-1, :2], poly[1:-1, :2])
    assert plan.result.cost == evaluate_paths(sc, plan.points[1:-1][None]).total[0]
    # the flown polyline is the scored one
    np.testing.assert_array_equal(plan.result.info["flight_polyline"], plan.points)
    # in paper mode the n waypoints are scored, as before (the verdict the issue reported)
    paper = plan_path(dataclasses.replace(sc, mode="paper"), "ompl-bitstar", seed=2, params={"time": 1.0})
    assert paper.result.info["ompl"]["scored"] == "waypoints" and paper.points.shape == (3, 3)


def test_the_mode_is_owned_by_the_scenario_and_recorded_only_for_flight_mode(tmp_path) -> None:
    from uavplan.hardmaps import write_scenario_files
    from uavplan.resultfile import read_plan_file
    from uavplan.scenario import resolve_scenario

    assert default_scenario().flight_mode and default_scenario().describe()["mode"] == "flight"
    paper_like = dataclasses.replace(default_scenario(), mode="paper")
    assert not paper_like.flight_mode and "mode" not in paper_like.describe()  # paper descriptions (hashes) unchanged
    assert resolve_scenario(str(write_scenario_files(hard_scenario(0), tmp_path))).flight_mode  # TOML: flight
    plan = plan_path(default_scenario(), "acosrar", pop_size=20, iterations=3, seed=1, smoothing="none")
    from uavplan.planner import write_plan

    write_plan(plan, tmp_path / "out", figures=False)
    assert read_plan_file(tmp_path / "out" / "result.json").scenario.flight_mode


def test_an_infeasible_flight_mode_plan_can_be_returned_instead_of_raised() -> None:
    sc = hard_scenario(2).with_safety(ground_clearance=149.0, max_altitude=151.0)
    plan = plan_path(sc, "acosrar", pop_size=30, iterations=5, seed=1, smoothing="none", on_infeasible="return")
    assert not plan.result.feasible and plan.result.info["infeasible"].startswith("hard:2: no path ")
    assert plan.result.info["violation"]["below"] + plan.result.info["violation"]["above"] > 0.0
