"""Waypoint repair: repaired waypoints are never inside a cylinder whose band holds them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavplan.problem import PathProblem
from uavplan.repair import RepairParams, infeasible_waypoints, repair_waypoints
from uavplan.scenario import Cylinders, Scenario, default_scenario
from uavplan.terrain import Terrain


def _scenario(obstacles: list[tuple[float, float, float, float, float]], slope: float = 0.0) -> Scenario:
    h, w = 120, 160
    ys, xs = np.mgrid[1 : h + 1, 1 : w + 1]
    elev = 40.0 + slope * xs + 0.0 * ys
    return Scenario(
        name="repair-test",
        terrain=Terrain(elev.astype(float)),
        start=np.array([2.0, 2.0, 150.0]),
        goal=np.array([159.0, 119.0, 150.0]),
        obstacles=Cylinders.from_rows(obstacles),
    )


obstacle = st.tuples(  # centres at least R + D + 1 from the start (2, 2) and the goal (159, 119)
    st.floats(30, 130),  # x
    st.floats(30, 90),  # y
    st.floats(0, 250),  # base
    st.floats(3, 25),  # radius (small enough that no line is fully blocked)
    st.floats(10, 400),  # height
)


@settings(max_examples=150, deadline=None)
@given(
    obstacles=st.lists(obstacle, min_size=1, max_size=4),
    op=st.sampled_from(["x", "y", "z"]),
    slope=st.sampled_from([0.0, 0.5]),
    seed=st.integers(0, 2**32 - 1),
)
def test_repaired_waypoints_are_outside_every_obstacle(obstacles, op, slope, seed) -> None:
    sc = _scenario(obstacles, slope)
    rng = np.random.default_rng(seed)
    m, n = 30, 6
    # Put half the waypoints right inside obstacles so that repair has work to do.
    w = np.empty((m, n, 3))
    w[..., 0] = rng.uniform(1, sc.terrain.width, (m, n))
    w[..., 1] = rng.uniform(1, sc.terrain.height, (m, n))
    w[..., 2] = rng.uniform(100, 200, (m, n))
    k = rng.integers(0, len(obstacles), (m, n))
    o = sc.obstacles
    inside = rng.random((m, n)) < 0.5
    ang, rad = rng.uniform(0, 2 * np.pi, (m, n)), rng.uniform(0, 1, (m, n)) * o.radius[k]
    w[..., 0] = np.where(inside, np.clip(o.cx[k] + rad * np.cos(ang), 1, sc.terrain.width), w[..., 0])
    w[..., 1] = np.where(inside, np.clip(o.cy[k] + rad * np.sin(ang), 1, sc.terrain.height), w[..., 1])
    before = infeasible_waypoints(sc, w)
    fixed = repair_waypoints(sc, w, op, rng)
    assert not infeasible_waypoints(sc, fixed).any()
    # Feasible waypoints are left alone; infeasible ones move along one axis only (z may fall back to x or y).
    np.testing.assert_array_equal(fixed[~before], w[~before])
    moved = np.abs(fixed - w) > 0
    assert np.all(moved[before].sum(axis=-1) <= 1)
    if op in ("x", "y"):
        axis = 0 if op == "x" else 1
        assert not moved[..., [a for a in range(3) if a != axis]].any()
    # The moved waypoint stays on the map and in the altitude band.
    assert np.all(fixed[..., 0] >= 1) and np.all(fixed[..., 0] <= sc.terrain.width)
    assert np.all(fixed[..., 1] >= 1) and np.all(fixed[..., 1] <= sc.terrain.height)
    assert np.all(fixed[..., 2] <= sc.altitude[1] + 1e-9)


def test_line_repair_is_uniform_over_the_free_part() -> None:
    # One cylinder of radius 29 (+1 UAV size) centred at x = 80 on a 160-wide map: free x is [1, 50) ∪ (110, 160].
    sc = _scenario([(80.0, 60.0, 0.0, 29.0, 1000.0)])
    w = np.tile(np.array([80.0, 60.0, 150.0]), (20000, 1, 1))
    out = repair_waypoints(sc, w, "x", np.random.default_rng(0))
    x = out[:, 0, 0]
    assert np.all((x < 50.0) | (x > 110.0))
    # Free lengths 49 and 50: the two sides are hit in that proportion.
    assert (x < 50).mean() == pytest.approx(49 / 99, abs=0.015)
    assert np.all(out[:, 0, 1:] == w[:, 0, 1:])


def test_z_repair_lifts_over_a_low_obstacle_and_falls_back_for_a_tall_one() -> None:
    low = _scenario([(80.0, 60.0, 0.0, 20.0, 150.0)])  # top 150, ground 40 + 200 = 240 above it
    w = np.tile(np.array([80.0, 60.0, 100.0]), (500, 1, 1))  # absolute 140: inside
    out = repair_waypoints(low, w, "z", np.random.default_rng(1))
    zabs = out[:, 0, 2] + 40.0
    assert np.all(zabs > 150.0) and np.all(zabs <= 240.0)
    assert np.all(out[:, 0, :2] == w[:, 0, :2])
    tall = _scenario([(80.0, 60.0, 0.0, 20.0, 400.0)])  # cannot be overflown within the band
    out = repair_waypoints(tall, w, "z", np.random.default_rng(1))
    assert not infeasible_waypoints(tall, out).any()
    assert np.all(out[:, 0, 2] == 100.0)  # moved along x or y instead
    assert np.all((out[:, 0, 0] != 80.0) | (out[:, 0, 1] != 60.0))


def test_reference_style_reproduces_the_code_quirks() -> None:
    sc = _scenario([(80.0, 60.0, 0.0, 29.0, 1000.0)])
    w = np.tile(np.array([80.0, 60.0, 150.0]), (200, 1, 1))
    out = repair_waypoints(sc, w, "x", np.random.default_rng(0), RepairParams(style="reference"))
    grid = np.linspace(1.0, sc.terrain.width, 200)
    assert np.all(np.isin(out[:, 0, 0], grid))  # the 200-point candidate grid
    # repair_z failure case: ground + zmax below the top leaves the point below the top.
    tall = _scenario([(80.0, 60.0, 0.0, 20.0, 400.0)])
    out = repair_waypoints(tall, w, "z", np.random.default_rng(0), RepairParams(style="reference"))
    assert np.all(out[:, 0, 2] + 40.0 < 400.0)


def test_path_problem_repair_round_trip_keeps_bounds() -> None:
    prob = PathProblem(default_scenario())
    rng = np.random.default_rng(0)
    x = prob.sample_uniform(200, rng)
    for op in ("x", "y", "z"):
        y = prob.repair(x, op, rng)
        assert y.shape == x.shape
        assert np.all(y >= prob.lower - 1e-12) and np.all(y <= prob.upper + 1e-12)


def test_repair_makes_initial_paths_feasible_more_often() -> None:
    prob = PathProblem(default_scenario())
    rng = np.random.default_rng(0)
    raw = prob.sample_uniform(2000, rng)
    fixed = prob.repair(raw, "y", rng)
    wraw = prob.encoding.decode(raw)
    wfix = prob.encoding.decode(fixed)
    assert infeasible_waypoints(prob.scenario, wfix).mean() < infeasible_waypoints(prob.scenario, wraw).mean()
