"""The DWA's hard constraints, each in a flight or a decision that would break it if the constraint were off:
static cylinders, the altitude band, the ground envelope between check points, model prediction of the
spheres, the stopping-rollout tier and the side chosen when steering around a sphere."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from uavplan.local import DwaParams, DwaPlanner, GlobalPath, MovingObstacles, MovingSphere, simulate
from uavplan.local.simulate import step
from uavplan.scenario import Cylinders, Scenario
from uavplan.world.terrain import Terrain

UAV_SIZE = 1.0  # D of the spec


Row = tuple[float, float, float, float, float]


def _flat(obstacles: Sequence[Row] = (), elevation: np.ndarray | None = None) -> tuple[Scenario, GlobalPath]:
    """600 x 200 map, straight global path along y = 100 at 150 m absolute; cylinders attached unchecked."""
    elev = np.zeros((200, 600)) if elevation is None else elevation
    sc = Scenario(
        name="dwa-hard",
        terrain=Terrain(elev, source="test"),
        start=np.array([20.0, 100.0, 150.0]),
        goal=np.array([580.0, 100.0, 150.0]),
    )
    if obstacles:
        object.__setattr__(sc, "obstacles", Cylinders.from_rows(list(obstacles)))
    return sc, GlobalPath(np.array([[20.0, 100.0, 150.0], [580.0, 100.0, 150.0]]))


def test_a_path_cutting_a_cylinder_is_flown_around_it() -> None:
    # The global path passes 5 m inside a tall cylinder (axis 15 m off the path, R = 20). The static
    # proximity cost is off (w_static = 0) and the path term pulls straight on: only the hard constraint
    # keeps the UAV out. Calibration: with the constraint the nearest approach to the wall is 3.0 m (D + the
    # 2 m margin); without it the UAV flies 5 m deep into the cylinder.
    sc, path = _flat([(300.0, 115.0, 0.0, 20.0, 400.0)])
    flight = simulate(sc, path, params=DwaParams(w_static=0.0))
    assert flight.metrics["reached_goal"]
    assert flight.log.clear_static.min() >= UAV_SIZE
    assert flight.metrics["collisions"] == 0
    assert flight.log.deviation.max() > 5.0  # it really went around


def test_a_path_through_a_cylinders_axis_is_flown_around_it() -> None:
    # The path runs through the axis of a tall cylinder (R = 20). The reference goes round it on one side, in
    # order along the path (never back: x only grows), its vertices 3 m beyond the DWA's 3 m margin (the chords
    # between them at least outside it), and the UAV follows it.
    sc, path = _flat([(300.0, 100.0, 0.0, 20.0, 400.0)])
    flight = simulate(sc, path)
    ref = flight.reference
    assert ref is not None
    assert np.all(np.diff(ref.points[:, 0]) >= -1e-9)
    gap = np.hypot(ref.vertices[:, 0] - 300.0, ref.vertices[:, 1] - 100.0) - 20.0
    assert gap.min() >= UAV_SIZE + 2.0 + flight.params.reference_slack - 1e-6
    assert (np.hypot(ref.points[:, 0] - 300.0, ref.points[:, 1] - 100.0) - 20.0).min() > UAV_SIZE + 2.0
    assert np.all(ref.points[:, 1] >= 100.0 - 1e-9) or np.all(ref.points[:, 1] <= 100.0 + 1e-9)  # one side
    assert flight.metrics["reached_goal"] and flight.metrics["collisions"] == 0
    assert flight.log.clear_static.min() >= UAV_SIZE


def test_a_path_over_a_low_cylinder_is_lifted_over_its_top() -> None:
    # A wide cylinder 140 m tall under a path at 150 m: climbing 11 m over the top (1 m UAV, 2 m margin, 3 m
    # slack, 5 m short) is shorter than going 66 m round, so the reference climbs.
    sc, path = _flat([(300.0, 100.0, 0.0, 60.0, 145.0)])
    planner = DwaPlanner(sc, path)
    ref = planner.path.points
    over = np.hypot(ref[:, 0] - 300.0, ref[:, 1] - 100.0) < 60.0
    np.testing.assert_allclose(ref[over, 2], 145.0 + UAV_SIZE + 2.0 + planner.params.reference_slack)
    np.testing.assert_allclose(ref[:, 1], 100.0)


def test_a_path_under_the_band_over_a_ridge_is_flown_above_it() -> None:
    # A 60 m ridge across the map at x = 290..310: the global path at 150 m absolute is only 90 m above it,
    # below the 100 m floor of the band. The UAV must climb and never be under 100 m above the ground.
    elev = np.zeros((200, 600))
    elev[:, 289:310] = 60.0
    sc, path = _flat(elevation=elev)
    flight = simulate(sc, path)
    assert flight.metrics["reached_goal"]
    assert flight.log.clear_ground.min() >= sc.altitude[0] - 1e-6
    over = (flight.log.pos[:, 0] >= 290.0) & (flight.log.pos[:, 0] <= 310.0)
    assert over.any() and flight.log.pos[over, 2].min() >= 160.0 - 1e-6


def test_a_path_more_than_the_corridor_under_the_band_is_flown_over_the_hill() -> None:
    # A 120 m hill (x = 250..350, sloped sides): the path at 150 m absolute runs 30 m above its top, 70 m under
    # the band's floor, farther than the 60 m corridor allows the UAV to climb off the path. The DWA follows the
    # path lifted into the band (3 m inside it); followed as it is, the UAV stalled at the corridor's edge.
    x = np.arange(600.0)
    hill = np.clip(np.minimum(x - 200.0, 400.0 - x) * 2.4, 0.0, 120.0)
    sc, path = _flat(elevation=np.tile(hill, (200, 1)))
    flight = simulate(sc, path)
    assert flight.metrics["reached_goal"]
    assert flight.metrics["brake_steps"] == 0
    assert flight.log.clear_ground.min() >= sc.altitude[0] - 1e-6
    assert flight.log.clear_ground.max() <= sc.altitude[1] + 1e-6
    assert flight.metrics["reference_shift_m"] >= 70.0 + flight.params.reference_slack
    assert flight.reference is not None
    assert flight.reference.exact_distances(flight.log.pos).max() <= flight.params.corridor


def test_the_ground_envelope_covers_the_line_between_check_points() -> None:
    # One 60 m cell at map x = 104 (column index 103) between two check points of a straight rollout at
    # 10 m/s (x = 102.5 and 105 read columns 102 and 104). At 150 m absolute the line over the cell is
    # 90 m above ground: the band check with the envelope flags it; the DEM at the check points alone does not.
    elev = np.zeros((200, 600))
    elev[:, 103] = 60.0
    sc, path = _flat(elevation=elev)
    planner = DwaPlanner(sc, path)
    p, v = np.array([100.0, 100.0, 150.0]), np.array([10.0, 0.0, 0.0])
    pts = planner.rollout(p, v, v[None])
    xs = pts[0, :, 0]
    assert not np.any((xs >= 103.5) & (xs < 104.5))  # no check point reads that cell
    band = 1  # the families are map, band, cylinders, corridor
    with_envelope, _, _ = planner._static_violations(pts, p, planner._corridor_idx, True)
    at_points, _, _ = planner._static_violations(pts, p, planner._corridor_idx, False)
    assert with_envelope[band][0] > 0.0
    assert at_points[band][0] <= 0.0


def test_model_prediction_sees_a_sphere_turning_back() -> None:
    # An oscillating sphere (period 8 s) just about to reverse: it moves away at 3 m/s now, but over the
    # 3 s horizon it comes back 13 m towards the UAV flying at it at full speed. Constant-velocity
    # prediction lets the UAV fly on; the model's closed-form positions rule the forward samples out.
    sphere = MovingSphere((200.0, 100.0, 150.0), 10.0, (-8.0, 0.0, 0.0), 8.0, "osc")
    moving = MovingObstacles([sphere])
    sc, path = _flat()
    p, v, t = np.array([150.0, 100.0, 150.0]), np.array([10.0, 0.0, 0.0]), 7.5
    assert moving.velocities(t)[0, 0] > 2.5  # moving away now
    cv = DwaPlanner(sc, path, params=DwaParams(prediction="constant_velocity"), moving=moving)
    model = DwaPlanner(sc, path, params=DwaParams(prediction="model"), moving=moving)
    cv.s = model.s = 130.0
    d_cv, d_model = cv.control(p, v, t), model.control(p, v, t)
    assert d_cv.admissible > 0
    assert d_model.admissible < d_cv.admissible
    # What the model rules in is clear of the true future positions at every check point.
    u = d_model.u[None]
    rollout = model.rollout(p, v, u)[0]
    gap = np.linalg.norm(rollout - moving.positions(t + model.tau)[:, 0], axis=1) - sphere.radius
    if d_model.tier == 1:
        assert gap.min() > UAV_SIZE


def test_stopping_tier_brakes_before_a_wall_that_no_rollout_misses() -> None:
    # Full speed at a cylinder of radius 30 whose inflated wall is 22 m ahead: every sample runs >= 27 m
    # over the 3 s horizon, so tier 1 is empty; braking at 5 m/s² stops within about 11 m, so the
    # stopping rollouts (tier 2) admit samples. Flown on, the UAV never enters the wall and never has to
    # fall back to an unconditional brake.
    sc, path = _flat([(300.0, 100.0, 0.0, 30.0, 400.0)])
    planner = DwaPlanner(sc, path)
    p, v = np.array([245.0, 100.0, 150.0]), np.array([10.0, 0.0, 0.0])
    planner.s = 225.0
    d = planner.control(p, v, 0.0)
    assert d.admissible == 0 and d.tier == 2 and d.stopping > 0 and not d.braked
    for k in range(40):
        d = planner.control(p, v, 0.1 * k)
        assert d.tier in (1, 2), k
        p, v = step(p, v, d.u, planner.limits.dt)
        assert np.hypot(p[0] - 300.0, p[1] - 100.0) - 30.0 >= UAV_SIZE


def _steer(
    obstacles: Sequence[Row] = (),
    sphere_at: tuple[float, float, float] = (120.0, 100.0, 150.0),
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """The heading direction the planner steers to, at (100, 100, 150) with the sub-goal 30 m ahead (+x)."""
    sc, path = _flat(list(obstacles))
    planner = DwaPlanner(sc, path)
    planner.s = 80.0
    p, carrot = np.array([100.0, 100.0, 150.0]), np.array([130.0, 100.0, 150.0])
    return planner._steer(p, carrot, np.array([sphere_at]), np.array([5.0]), np.array([vel]))


def test_steering_side_choice() -> None:
    # Unit directions. Heading +x at a still sphere dead ahead: keep right (the -y side), level.
    d = _steer()
    assert d[1] < -0.3 and abs(d[2]) < 1e-9 and d[0] > 0
    # It grazes the inflated sphere: ρ = 5 (radius) + 1 (D) + 2 (margin) + 5 (steer buffer) = 13 m at 20 m,
    # so the heading is tangent, asin(13/20) off the line to the sphere's centre.
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-12)
    assert math.degrees(math.atan2(-d[1], d[0])) == pytest.approx(math.degrees(math.asin(13 / 20)), abs=1e-9)
    # A sphere crossing the line of sight is passed behind: moving +y, the UAV goes to -y, and vice versa.
    assert _steer(vel=(0.0, 3.0, 0.0))[1] < -0.3
    assert _steer(vel=(0.0, -3.0, 0.0))[1] > 0.3
    # A still sphere a little to the left (+y) of the line is passed on the sub-goal's side (-y).
    assert _steer(sphere_at=(120.0, 102.0, 150.0))[1] < -0.3
    # The preferred side blocked by a thin cylinder at 150 m: the nearest other side is taken (45° off,
    # still right but tilted down), not the blocked one and not the far side.
    blocked = _steer(obstacles=[(115.2, 87.0, 147.0, 2.0, 6.0)])
    assert blocked[1] < -0.1 and blocked[2] < -0.1
    assert not np.allclose(blocked, d)


@pytest.mark.parametrize("corner", [(0.0, 1.0), (0.0, -1.0)])
def test_static_cylinder_corner_on_either_side(corner: tuple[float, float]) -> None:
    # The same cut as above with the cylinder on the other side of the path: the side does not matter.
    sc, path = _flat([(300.0, 100.0 + 15.0 * corner[1], 0.0, 20.0, 400.0)])
    flight = simulate(sc, path, params=DwaParams(w_static=0.0), time_limit=40.0)
    assert flight.log.clear_static.min() >= UAV_SIZE


def test_rollout_is_constant_acceleration_then_constant_velocity() -> None:
    # Within the first step (dt = 0.1 s) the velocity goes linearly from v to u, then stays u: at t <= dt
    # the position is p + v t + (u - v) t²/(2 dt), after it p + (v + u) dt/2 + u (t - dt).
    sc, path = _flat()
    planner = DwaPlanner(sc, path)
    p, v, u = np.array([100.0, 100.0, 150.0]), np.array([4.0, 1.0, 0.0]), np.array([4.3, 1.2, 0.3])
    pts = planner.rollout(p, v, u[None])[0]
    dt = planner.limits.dt
    for tau, got in zip(planner.tau, pts, strict=True):
        if tau <= dt:
            expected = p + v * tau + (u - v) * tau * tau / (2 * dt)
        else:
            expected = p + (v + u) * dt / 2 + u * (tau - dt)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert planner.tau[0] == pytest.approx(dt)  # the state after this step is always checked


def test_moving_proximity_cost_keeps_more_than_the_hard_margin() -> None:
    # A still sphere (R = 20) on the path: the hard constraint alone allows passing at D + 2 m; the moving
    # proximity cost (w_moving = 3, influence 30 m) keeps the UAV well beyond that. Calibration: nearest
    # surface distance 3.1 m with w_moving = 0, 14.7 m with the default (seedless: the flight is deterministic).
    sc, path = _flat()
    moving = MovingObstacles([MovingSphere((300.0, 100.0, 150.0), 20.0, (0.0, 0.0, 0.0), None, "S")])
    near = {}
    for w in (0.0, 3.0):
        flight = simulate(sc, path, moving, params=DwaParams(w_moving=w), time_limit=45.0)
        near[w] = float(flight.log.clear_moving.min())
    assert near[0.0] >= UAV_SIZE
    assert near[3.0] > near[0.0] + 5.0


@pytest.mark.parametrize("bump", [60.0, -60.0])
@pytest.mark.parametrize(("x", "flagged"), [(104.0, True), (104.47, True), (104.5, False), (105.0, False)])
def test_ground_envelope_width(x: float, flagged: bool, bump: float) -> None:
    # Check points 2.5 m apart: the envelope takes the ground within floor(2.5) + 1 = 3 cells of a check
    # point's nearest cell (nearest: index floor(x + 0.5) - 1). A 60 m cell at index 100 is 3 cells from
    # the nearest cell of x = 104 and 104.47 (index 103), 4 cells from that of x = 104.5 and 105 (index 104).
    # A 60 m pit there puts 150 m absolute 210 m above that cell: over the band's ceiling.
    elev = np.zeros((200, 600))
    elev[:, 100] = bump
    sc, path = _flat(elevation=elev)
    planner = DwaPlanner(sc, path)
    p = np.array([x, 100.0, 150.0])
    fams, _, _ = planner._static_violations(p[None, None, :], p, np.array([0]), True)
    assert bool(fams[1][0] > 0.0) is flagged  # a 60 m cell: 150 m absolute is 90 m above it, under the band
