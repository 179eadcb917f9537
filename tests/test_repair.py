"""Waypoint repair: repaired waypoints are never inside a cylinder whose band holds them."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import UAV_SIZE
from hypothesis import given, settings
from hypothesis import strategies as st
from test_cost import oracle_distance

from uavplan.problem import PathProblem
from uavplan.repair import RepairParams, infeasible_waypoints, repair_waypoints
from uavplan.scenario import Cylinders, Scenario, default_scenario
from uavplan.world.terrain import Terrain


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


def oracle_inside(sc: Scenario, w: np.ndarray) -> np.ndarray:
    """(m, n) mask, independent of the repair module: a waypoint is inside when the cost tests' sampling
    oracle puts it (as a zero-length segment at its absolute altitude) within R + D of a cylinder's axis
    inside that cylinder's height band (D = 1 from the spec, not from the scenario)."""
    m, n = w.shape[:2]
    out = np.zeros((m, n), dtype=bool)
    ground = sc.terrain.height_at(w[..., 0], w[..., 1], check=False)
    for i in range(m):
        for j in range(n):
            p = np.array([w[i, j, 0], w[i, j, 1], w[i, j, 2] + ground[i, j]])
            for cx, cy, base, radius, height in sc.obstacles.rows():
                if oracle_distance(p, p, (cx, cy, base, radius, height), samples=1) <= radius + UAV_SIZE:
                    out[i, j] = True
                    break
    return out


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
    m, n = 20, 5
    # Put half the waypoints inside obstacles or within the UAV size D of their wall, so that repair has
    # work to do and the predicate's R + D boundary is exercised.
    w = np.empty((m, n, 3))
    w[..., 0] = rng.uniform(1, sc.terrain.width, (m, n))
    w[..., 1] = rng.uniform(1, sc.terrain.height, (m, n))
    w[..., 2] = rng.uniform(100, 200, (m, n))
    k = rng.integers(0, len(obstacles), (m, n))
    o = sc.obstacles
    inside = rng.random((m, n)) < 0.5
    ang, rad = rng.uniform(0, 2 * np.pi, (m, n)), rng.uniform(0, 1, (m, n)) * (o.radius[k] + 1.5 * UAV_SIZE)
    w[..., 0] = np.where(inside, np.clip(o.cx[k] + rad * np.cos(ang), 1, sc.terrain.width), w[..., 0])
    w[..., 1] = np.where(inside, np.clip(o.cy[k] + rad * np.sin(ang), 1, sc.terrain.height), w[..., 1])
    before = oracle_inside(sc, w)
    np.testing.assert_array_equal(infeasible_waypoints(sc, w), before)
    fixed = repair_waypoints(sc, w, op, rng)
    assert not oracle_inside(sc, fixed).any()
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


def test_path_problem_repair_is_the_waypoint_repair_where_encoding_allows() -> None:
    # PathProblem.repair decodes, repairs and re-encodes (clipped). Wherever the repaired waypoints need no
    # clipping, decoding the result gives back exactly the repaired waypoints; paths with nothing to
    # repair come back unchanged. (Bounds alone cannot fail: encode clips to them.) Calibration (seed 0):
    # 239 of the 300 random paths need repair, and for each operator only 5 of them re-encode unclipped:
    # a waypoint moved along its line or lifted usually leaves the spherical step's bounds.
    # The paper's safety (no margin): the oracle below tests the R + D solids.
    prob = PathProblem(default_scenario().with_safety(obstacle_margin=0.0, ground_clearance=None))
    x = prob.sample_uniform(300, np.random.default_rng(0))
    wps = prob.encoding.decode(x)
    bad_rows = oracle_inside(prob.scenario, wps).any(axis=1)
    assert 0.1 < bad_rows.mean() < 0.9
    for op in ("x", "y", "z"):
        y = prob.repair(x, op, np.random.default_rng(1))
        fixed = repair_waypoints(prob.scenario, wps, op, np.random.default_rng(1))
        raw = prob.encoding.encode(fixed, clip=False)
        exact = np.all((raw >= prob.lower) & (raw <= prob.upper), axis=1)
        assert exact[bad_rows].sum() >= 3
        np.testing.assert_allclose(prob.encoding.decode(y[exact]), fixed[exact], atol=1e-9)
        assert not oracle_inside(prob.scenario, prob.encoding.decode(y[exact])).any()
        # Compared as paths, and only where the decoded path re-encodes unclipped: a path the decoder clipped
        # to the map does not come back (13 % of the
        # coordinates of the feasible rows move, seed 0).
        raw0 = prob.encoding.encode(wps, clip=False)
        same = ~bad_rows & np.all((raw0 >= prob.lower) & (raw0 <= prob.upper), axis=1)
        assert same.sum() >= 10  # 14 of the 61 feasible rows (seed 0)
        np.testing.assert_allclose(prob.encoding.decode(y[same]), wps[same], atol=1e-9)


def test_repair_makes_initial_paths_feasible_more_often() -> None:
    prob = PathProblem(default_scenario())
    rng = np.random.default_rng(0)
    raw = prob.sample_uniform(2000, rng)
    fixed = prob.repair(raw, "y", rng)
    wraw = prob.encoding.decode(raw)
    wfix = prob.encoding.decode(fixed)
    assert infeasible_waypoints(prob.scenario, wfix).mean() < infeasible_waypoints(prob.scenario, wraw).mean()


@pytest.mark.parametrize(
    ("point", "inside"),
    [
        ((80.0 + 29.0 + 0.5, 60.0, 100.0), True),  # within R + D of the axis (D = 1)
        ((80.0 + 29.0 + 1.0, 60.0, 100.0), True),  # on the closed boundary
        ((80.0 + 29.0 + 1.5, 60.0, 100.0), False),
        ((80.0, 60.0 + 29.0 + 0.9, 100.0), True),
        ((80.0, 60.0, 9.0), False),  # absolute 49: below the base at 50
        ((80.0, 60.0, 10.0), True),  # absolute 50: the base itself
        ((80.0, 60.0, 160.0), True),  # absolute 200: the top itself
        ((80.0, 60.0, 160.5), False),
    ],
)
def test_predicate_on_hand_made_points(point: tuple[float, float, float], inside: bool) -> None:
    # One cylinder: axis (80, 60), R = 29, base 50, height 150 (top 200), flat ground at 40.
    sc = _scenario([(80.0, 60.0, 50.0, 29.0, 150.0)])
    w = np.array([[point]])
    assert bool(infeasible_waypoints(sc, w)[0, 0]) is inside
    assert bool(oracle_inside(sc, w)[0, 0]) is inside


def test_z_repair_uses_even_a_thin_gap_under_the_ceiling() -> None:
    # Ground 40 and zmax 200: the band ends at 240 absolute. A cylinder whose top is at 239.5 leaves half a
    # metre above it, which z-repair must use (strictly above the top, at most at the band's edge).
    sc = _scenario([(80.0, 60.0, 0.0, 20.0, 239.5)])
    w = np.tile(np.array([80.0, 60.0, 100.0]), (200, 1, 1))
    out = repair_waypoints(sc, w, "z", np.random.default_rng(2))
    zabs = out[:, 0, 2] + 40.0
    assert np.all(zabs > 239.5) and np.all(zabs <= 240.0)
    assert np.all(out[:, 0, :2] == w[:, 0, :2])
    assert not oracle_inside(sc, out).any()


def test_reference_style_moves_points_inside_r_and_ignores_the_uav_size() -> None:
    # The authors' repair_x triggers on a strict distance < R from the axis, without D and without the
    # height band (algorithms.md §1.6): (80, 40) lies 20 m from the axis of R = 29 and is moved to a grid
    # point outside the chord of its line; (80, 89.5) lies in the R..R+D ring and is left where it is.
    sc = _scenario([(80.0, 60.0, 0.0, 29.0, 1000.0)])
    w = np.array([[[80.0, 40.0, 150.0], [80.0, 89.5, 150.0]]] * 50)
    out = repair_waypoints(sc, w, "x", np.random.default_rng(3), RepairParams(style="reference"))
    half = np.sqrt(29.0**2 - 20.0**2)  # the chord of y = 40: |x - 80| <= 21
    assert np.all(np.abs(out[:, 0, 0] - 80.0) > half)
    np.testing.assert_array_equal(out[:, 0, 1:], w[:, 0, 1:])
    np.testing.assert_array_equal(out[:, 1], w[:, 1])
