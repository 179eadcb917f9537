"""Issue 20: the flight path a pilot can fly (cleaning, verification, fallbacks) and the vehicle it is flown by."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import flat_terrain
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.errors import ParameterError, ScenarioError
from uavplan.geometry import Cylinders, absolute
from uavplan.local.dynamics import UavLimits, sample_window
from uavplan.planner import plan_path
from uavplan.scenario import Scenario, default_scenario, load_scenario_file, paper_scenario, user_safety
from uavplan.trajectory import (
    FlightLimits,
    clean_polyline,
    curve_shape,
    densify_polyline,
    flight_path,
    round_corners,
)
from uavplan.vehicle import GRAVITY, Vehicle

START, GOAL = (20.0, 150.0, 150.0), (280.0, 150.0, 150.0)


def _flat_scenario(margin: float = 5.0, vehicle: Vehicle | None = None) -> Scenario:
    """Flat ground, one tall cylinder beside the start-goal line, the user scenarios' margins."""
    return Scenario(
        name="flat",
        terrain=flat_terrain(300, 300),
        start=np.array(START),
        goal=np.array(GOAL),
        obstacles=Cylinders.from_rows([(150.0, 200.0, 0.0, 20.0, 1000.0)]),
        safety=user_safety((100.0, 200.0), obstacle_margin=margin),
        vehicle=vehicle or Vehicle(),
    )


# ----------------------------------------------------------------------------------------------
# the vehicle


def test_turn_radius_from_the_bank_angle() -> None:
    v = Vehicle(cruise_speed=12.0, bank_angle_deg=25.0)
    assert v.min_turn_radius == pytest.approx(144.0 / (GRAVITY * math.tan(math.radians(25.0))))
    assert Vehicle().min_turn_radius == pytest.approx(17.662, abs=1e-3)  # the README's default multirotor
    assert Vehicle(turn_radius=4.0).min_turn_radius == 4.0
    # a bank angle replaces a given radius, and the flags keep what they do not set
    w = Vehicle(turn_radius=4.0).with_options(bank_angle=45.0, speed=5.0)
    assert w.turn_radius is None and w.min_turn_radius == pytest.approx(25.0 / GRAVITY)
    assert Vehicle.from_dict(w.to_dict()) == w and Vehicle.from_dict(None) == Vehicle()


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"cruise_speed": 0.0}, "vehicle.cruise_speed"),
        ({"climb_rate": math.nan}, "vehicle.climb_rate"),
        ({"descent_rate": -1.0}, "vehicle.descent_rate"),
        ({"turn_radius": -2.0}, "vehicle.turn_radius"),
        ({"bank_angle_deg": 90.0}, "vehicle.bank_angle_deg"),
    ],
)
def test_bad_vehicle_is_one_line(kwargs: dict[str, float], needle: str) -> None:
    with pytest.raises(ParameterError, match=needle):
        Vehicle(**kwargs)


def test_terrain_metres_per_unit(paper_dem: Path) -> None:
    assert flat_terrain().metres_per_unit == 1.0  # scale unknown: units are taken as metres
    assert paper_scenario(3, dem=paper_dem).terrain.metres_per_unit == 5.0  # the paper's 5 m cells
    assert paper_scenario(3, dem=paper_dem).to_metric().terrain.metres_per_unit == 1.0


def test_toml_vehicle_table(tmp_path: Path) -> None:
    base = (
        "[terrain]\nsynthetic = { seed = 1, width = 80, height = 60 }\n"
        "[mission]\nstart = [5, 5, 150]\ngoal = [70, 50, 150]\n"
    )
    path = tmp_path / "v.toml"
    path.write_text(base + "[vehicle]\ncruise_speed = 8\nclimb_rate = 2\ndescent_rate = 1.5\nbank_angle = 20\n")
    v = load_scenario_file(path).vehicle
    assert (v.cruise_speed, v.climb_rate, v.descent_rate, v.turn_radius, v.bank_angle_deg) == (8, 2, 1.5, None, 20)
    path.write_text(base)
    assert load_scenario_file(path).vehicle == Vehicle()
    for bad, needle in (
        ("turn_radius = 5\nbank_angle = 20\n", "not both"),
        ("cruise_speed = -1\n", "vehicle.cruise_speed"),
        ("wingspan = 2\n", "vehicle.wingspan: unknown key"),
    ):
        path.write_text(base + "[vehicle]\n" + bad)
        with pytest.raises(ScenarioError, match=needle) as err:
            load_scenario_file(path)
        assert "\n" not in str(err.value)


def test_dwa_window_keeps_the_vertical_rates() -> None:
    limits = UavLimits(max_speed=10.0, max_accel=5.0, dt=0.1, max_climb=3.0, max_descent=2.0)
    for v in (np.zeros(3), np.array([9.0, 0.0, 2.9]), np.array([0.0, 5.0, -1.95])):
        u = sample_window(v, limits)
        assert u[:, 2].max() <= 3.0 + 1e-12 and u[:, 2].min() >= -2.0 - 1e-12
        assert np.linalg.norm(u - v, axis=1).max() <= limits.dv + 1e-12  # the acceleration limit still holds
        assert np.linalg.norm(u, axis=1).max() <= 10.0 + 1e-12
    free = sample_window(np.zeros(3), UavLimits())
    assert free[:, 2].max() == pytest.approx(UavLimits().dv)  # without vertical limits: as before


# ----------------------------------------------------------------------------------------------
# cleaning, shape, rounding


def test_cleaning_merges_repeats_and_drops_what_costs_nothing() -> None:
    sc = _flat_scenario()
    pts = np.array([START, [60.0, 140.0, 150.0], [60.0, 140.0, 150.0], [60.3, 140.2, 150.0], [150, 140, 150], GOAL])
    cleaned = clean_polyline(sc, pts)
    assert cleaned.shape[0] < pts.shape[0] and np.array_equal(cleaned[[0, -1]], pts[[0, -1]])
    assert (np.linalg.norm(np.diff(cleaned, axis=0), axis=1) >= 1.0).all()
    from uavplan.cost import evaluate_paths

    before, after = (evaluate_paths(sc, p[None, 1:-1]).total[0] for p in (pts, cleaned))
    assert math.isfinite(after) and after <= before
    # a waypoint that keeps the path out of the keep-out solid stays: the straight line would cut it
    detour = np.array([START, [150.0, 150.0 + 60.0, 150.0], GOAL])
    sc2 = Scenario(
        name="block",
        terrain=flat_terrain(300, 300),
        start=np.array(START),
        goal=np.array(GOAL),
        obstacles=Cylinders.from_rows([(150.0, 150.0, 0.0, 20.0, 1000.0)]),
        safety=user_safety((100.0, 200.0)),
    )
    assert clean_polyline(sc2, np.array([START, [150.0, 150.0 - 60.0, 150.0], GOAL])).shape[0] == 3
    assert clean_polyline(sc2, detour).shape[0] == 3


def test_curve_shape_measures_circles_corners_and_slopes() -> None:
    t = np.linspace(0.0, math.pi, 2000)
    circle = np.stack([50 * np.cos(t), 50 * np.sin(t), np.full_like(t, 100.0)], axis=1)
    shape = curve_shape(circle)
    assert shape.min_turn_radius == pytest.approx(50.0, rel=1e-3) and shape.max_heading_change_deg < 2.0
    corner = densify_polyline(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 50.0]]))
    shape = curve_shape(corner, scale=5.0)  # 5 m per unit: the second leg climbs 50 m over 500 m
    assert shape.max_heading_change_deg == pytest.approx(90.0) and shape.min_turn_radius < 5.0
    assert shape.max_climb_deg == pytest.approx(math.degrees(math.atan(0.1)), rel=1e-6)
    assert shape.max_descent_deg == 0.0


def test_rounded_corners_are_tangent_arcs_of_the_radius() -> None:
    poly = np.array([[0.0, 0.0, 100.0], [100.0, 0.0, 100.0], [100.0, 100.0, 120.0], [200.0, 150.0, 120.0]])
    rc = round_corners(poly, 10.0)
    assert rc.curve is not None and not rc.problems and len(rc.arcs) == 2
    shape = curve_shape(rc.curve)
    assert shape.min_turn_radius == pytest.approx(10.0, rel=1e-3)
    assert np.array_equal(rc.curve[[0, -1]], poly[[0, -1]])
    # a leg too short for both arcs is named
    tight = round_corners(np.array([[0.0, 0.0, 0], [100.0, 0, 0], [100.0, 5.0, 0], [0.0, 5.0, 0]]), 10.0)
    assert tight.curve is None and any("leg 2-3" in p or "leg 1-2" in p for p in tight.problems)


# ----------------------------------------------------------------------------------------------
# hypothesis: coincident points, zig-zags, U-turns


@st.composite
def polylines(draw: st.DrawFn) -> np.ndarray:
    kind = draw(st.sampled_from(["random", "zigzag", "uturn"]))
    n = draw(st.integers(1, 7))
    zs = st.floats(110.0, 190.0)
    if kind == "random":
        inner = [(draw(st.floats(10.0, 290.0)), draw(st.floats(10.0, 290.0)), draw(zs)) for _ in range(n)]
    elif kind == "zigzag":
        amp = draw(st.floats(2.0, 80.0))
        xs = np.linspace(START[0], GOAL[0], n + 2)[1:-1]
        inner = [(float(x), 150.0 + (amp if i % 2 else -amp), draw(zs)) for i, x in enumerate(xs)]
    else:  # out past a point and back: a U-turn (or a full reversal) in the middle of the path
        ahead = draw(st.floats(60.0, 260.0))
        back = draw(st.floats(10.0, ahead - 5.0))
        side = draw(st.floats(-40.0, 40.0))
        inner = [(ahead, 150.0, draw(zs)), (ahead, 150.0 + side, draw(zs)), (back, 150.0 + side, draw(zs))]
    pts = [START, *inner, GOAL]
    # repeat some points exactly or within a fraction of a unit (what r = 0 steps give)
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(1, len(pts) - 2)) if len(pts) > 2 else 1
        jitter = draw(st.sampled_from([0.0, 1e-3, 0.4]))
        x, y, z = pts[k]
        pts.insert(k + 1, (x + jitter, y, z))
    return np.array(pts, dtype=np.float64)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polylines(), st.sampled_from([1.0, 17.7, 40.0]))
# A repeated waypoint once hid the corner after it from the warnings (the exact repeat was kept).
@example(np.array([[20.0, 150.0, 150.0], [10.0, 199.0, 110.0], [10.0, 199.0, 110.0], [280.0, 150.0, 150.0]]), 40.0)
def test_flight_path_keeps_the_limits_or_says_which(pts: np.ndarray, radius: float) -> None:
    sc = _flat_scenario(vehicle=Vehicle(turn_radius=radius))
    fp = flight_path(sc, pts)
    event(f"flown: {fp.chosen}")
    limits = FlightLimits.of(sc)
    flown = fp.points
    ends = absolute(sc.terrain, pts[[0, -1]])
    np.testing.assert_allclose(flown[[0, -1]], ends, atol=1e-9)
    shape = curve_shape(flown, limits.scale)
    poly_s, flown_s = fp.polyline_safety, fp.flown_safety
    # the flight path never breaks a margin, the clearance or the map where the cleaned polyline keeps them
    assert not flown_s.violates_margin or poly_s.violates_margin
    assert not flown_s.below_clearance or poly_s.below_clearance
    assert flown_s.off_map <= poly_s.off_map
    if fp.chosen != "polyline":
        assert shape.breaches(limits) == [] and not fp.warnings
        return
    # the polyline: every corner sharper than the turn limit, and every turn at all (no radius), is named
    v = densify_polyline(absolute(sc.terrain, fp.cleaned))
    vertices = absolute(sc.terrain, fp.cleaned)
    d = np.diff(vertices[:, :2], axis=0)
    turn = np.degrees(np.arctan2(np.abs(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]), (d[:-1] * d[1:]).sum(axis=1)))
    for c in np.flatnonzero(turn > limits.turn_max_deg + 1e-6).tolist():
        assert any(w.startswith(f"corner {c + 1} (") and "turn limit" in w for w in fp.warnings)
    if (turn > 1e-6).any():
        assert any("no radius" in w for w in fp.warnings)
    steep = np.degrees(np.arctan2(np.abs(np.diff(vertices[:, 2])), np.hypot(d[:, 0], d[:, 1]) * limits.scale))
    for leg in np.flatnonzero(steep > limits.climb_max_deg + 1e-6).tolist():
        assert any(w.startswith(f"leg {leg}-{leg + 1} ") and "climb limit" in w for w in fp.warnings)
    if not fp.warnings:  # nothing named: then nothing is broken
        assert curve_shape(v, limits.scale).breaches(limits) == []


def test_export_names_the_flight_path_and_writes_speed(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "p"
    res = runner.invoke(
        app, ["plan", "--pop", "60", "--iters", "20", "--seed", "1", "--out", str(out), "--no-figures", "--speed", "7"]
    )
    assert res.exit_code == 0, res.output
    assert "flown:" in res.output and "at 7 m/s" in res.output
    doc = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert doc["vehicle"]["cruise_speed"] == 7.0
    assert {"length_m", "flight_time_s", "max_curvature_per_m", "max_climb_deg", "max_descent_deg"} <= set(
        doc["flight"]
    )
    assert len(doc["cleaned_path"]) <= len(doc["path"])
    res = runner.invoke(
        app,
        ["export", str(out / "result.json"), "-o", str(tmp_path / "m.plan"), "--origin", "47,8,400", "--speed", "6"],
    )
    assert res.exit_code == 0, res.output
    kinds = {"smoothed": "smoothed curve", "rounded": "polyline with rounded corners", "polyline": "cleaned polyline"}
    assert f"verified flight path ({kinds[doc['safety']['flight_path']]})" in res.output
    assert "MAV_CMD_DO_CHANGE_SPEED" in res.output and "acceptance radius" in res.output
    plan = json.loads((tmp_path / "m.plan").read_text(encoding="utf-8"))
    assert plan["mission"]["items"][1]["params"][:2] == [1, 6.0]
    res = runner.invoke(app, ["plan", "--pop", "20", "--iters", "2", "--turn-radius", "3", "--bank-angle", "20"])
    assert res.exit_code == 2 and res.output.count("\n") == 1 and "not both" in res.output


def test_plan_without_smoothing_warns_of_the_corners() -> None:
    res = CliRunner().invoke(app, ["plan", "--pop", "60", "--iters", "20", "--seed", "1", "--smoothing", "none"])
    assert res.exit_code == 0, res.output
    assert "warning: the flown polyline breaks a limit: corner" in res.output and "no radius" in res.output


# ----------------------------------------------------------------------------------------------
# planning: the quick start and the README's paper:3


@pytest.mark.parametrize(
    ("spec", "algorithm", "parked"), [("default", "acosrar", 3), ("default", None, 2), ("paper:3", None, 3)]
)
def test_planned_flight_path_has_no_hairpin(spec: str, algorithm: str | None, parked: int, paper_dem: Path) -> None:
    """On f7b0584 both flight paths (ACOSRA_R, then the default planner of both) turned back on themselves
    (122-179° between successive legs); ``auto``, the default planner of ``default`` since, parks fewer waypoints."""
    sc = default_scenario() if spec == "default" else paper_scenario(3, dem=paper_dem)
    plan = plan_path(sc, algorithm, seed=1)
    fp = plan.flight
    assert fp.cleaned is not None
    raw = plan.points_abs
    assert (np.linalg.norm(np.diff(raw, axis=0), axis=1) < 1.0).sum() >= parked  # the optimum parks waypoints
    assert (np.linalg.norm(np.diff(absolute(sc.terrain, fp.cleaned), axis=0), axis=1) >= 1.0).all()
    shape = curve_shape(fp.points, sc.terrain.metres_per_unit)
    assert shape.max_heading_change_deg <= sc.cost.turn_max_deg
    assert fp.chosen in ("smoothed", "rounded") and not fp.warnings
    assert shape.min_turn_radius >= sc.vehicle.min_turn_radius * (1 - 1e-3)
    # the optimiser's path, and so its cost, is untouched
    assert plan.to_dict()["path"] == plan.points.tolist()


def test_fly_gives_the_dwa_the_vehicle_limits(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """`fly` builds the DWA's limits from the vehicle: its speed (unless --max-speed) and vertical rates."""
    import uavplan.local.dynamics as dynamics
    import uavplan.local.globalpath as globalpath

    made: list[dict[str, float | None]] = []

    class Recording(dynamics.UavLimits):
        def __post_init__(self) -> None:
            made.append({"speed": self.max_speed, "climb": self.max_climb, "descent": self.max_descent})
            super().__post_init__()

    def stop(*_: object, **__: object) -> None:
        raise ParameterError("stopped before planning")

    monkeypatch.setattr(dynamics, "UavLimits", Recording)
    monkeypatch.setattr(globalpath, "global_path_for", stop)
    args = ["fly", "--out", str(tmp_path / "f"), "--no-figures", "--speed", "7", "--climb-rate", "2.5"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "stopped before planning" in res.output
    assert made[-1] == {"speed": 7.0, "climb": 2.5, "descent": Vehicle().descent_rate}
    CliRunner().invoke(app, [*args, "--max-speed", "4"])
    assert made[-1]["speed"] == 4.0
