"""OMPL peers: the validity model against the flight cost, the n-waypoint conversion, OMPL plans and the hybrid."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan.cost import evaluate_paths
from uavplan.repair import infeasible_waypoints
from uavplan.sampling.convert import pad_polyline, shortest_chord_chain, to_waypoints
from uavplan.sampling.validity import ValidityModel
from uavplan.scenario import Cylinders, Scenario, default_scenario


def _random_states(model: ValidityModel, m: int, rng: np.random.Generator) -> np.ndarray:
    ranges = (model.terrain.x_range, model.terrain.y_range, model.z_bounds())
    return np.column_stack([rng.uniform(lo, hi, m) for lo, hi in ranges])


def _valid_states(model: ValidityModel, m: int, rng: np.random.Generator) -> np.ndarray:
    pts = _random_states(model, 40 * m, rng)
    return pts[model.states_valid(pts)][:m]


def test_state_validity_is_the_costs_waypoint_feasibility() -> None:
    sc = default_scenario()
    model = ValidityModel.of(sc)
    pts = _random_states(model, 4000, np.random.default_rng(1))
    valid = model.states_valid(pts)
    assert 0.05 < valid.mean() < 0.95
    assert np.array_equal(valid, [model.state_valid(*p) for p in pts])
    rel = pts.copy()
    rel[:, 2] -= sc.terrain.height_at(rel[:, 0], rel[:, 1])
    # The cost: a waypoint is feasible in the band and outside every cylinder of radius R + UAV size.
    in_band = (rel[:, 2] >= sc.altitude[0]) & (rel[:, 2] <= sc.altitude[1])
    assert np.array_equal(valid, in_band & ~infeasible_waypoints(sc, rel[:, None, :])[:, 0])


def test_segment_validity_is_the_costs_feasibility() -> None:
    """A segment a -> b scored by the cost as start -> midpoint -> goal: its threat is finite exactly when the
    model clears it of the solids (R + D and the margin's), and it is feasible exactly when the model, in the
    cost's own rule (``band_along_segments=False``: the ground clearance along it), accepts it."""
    sc = default_scenario()
    assert sc.safety.obstacle_margin > 0 and sc.safety.ground_clearance is not None
    model = ValidityModel.of(sc, band_along_segments=False)
    rng = np.random.default_rng(2)
    a = _valid_states(model, 150, rng)
    b = _valid_states(model, 150, rng)
    clear = model.segments_clear(a, b)
    valid = model.motions_valid(a, b)
    assert 0.1 < clear.mean() < 0.9
    assert np.array_equal(valid, model.segments_valid(a, b))
    assert np.all(clear[valid]) and (clear & ~valid).any()  # the ground clearance rejects some clear segments
    for i in range(a.shape[0]):
        ga, gb = (float(sc.terrain.height_at(p[0], p[1])) for p in (a[i], b[i]))
        mid = 0.5 * (a[i] + b[i])
        mid[2] -= float(sc.terrain.height_at(mid[0], mid[1]))
        one = dataclasses.replace(
            sc, start=a[i] - [0, 0, ga], goal=b[i] - [0, 0, gb], n_waypoints=1, altitude=(-1e9, 1e9)
        )
        cost = evaluate_paths(one, mid[None, None, :])
        assert bool(np.isfinite(cost.threat[0])) == bool(clear[i])
        assert bool(np.isfinite(cost.total[0])) == bool(valid[i])


def test_band_along_segments_is_exact_on_cells_and_stricter() -> None:
    sc = default_scenario()
    model = ValidityModel.of(sc)
    rng = np.random.default_rng(3)
    a = _valid_states(model, 300, rng)
    b = a + rng.normal(0, 40, a.shape)
    b[:, 0], b[:, 1] = sc.terrain.clamp(b[:, 0], b[:, 1])
    kernel = model.motions_valid(a, b)
    assert np.array_equal(kernel, model.segments_valid(a, b))
    assert np.array_equal(kernel, [model.motion_valid(*p, *q) for p, q in zip(a, b, strict=True)])
    # Dense sampling never finds a point out of the band on a segment the exact test accepts.
    t = np.linspace(0, 1, 400)[:, None]
    for i in np.flatnonzero(kernel)[:50]:
        pts = a[i] + t * (b[i] - a[i])
        above = pts[:, 2] - sc.terrain.height_at(pts[:, 0], pts[:, 1])
        assert above.min() >= sc.altitude[0] and above.max() <= sc.altitude[1]
    # The cost's rule is looser (default: the 100 m clearance along segments, the ceiling at the ends only), and
    # the paper's (the band at the ends only) looser still.
    loose = ValidityModel.of(sc, band_along_segments=False).motions_valid(a, b)
    paper_rule = ValidityModel.of(sc.with_safety(ground_clearance=None), band_along_segments=False).motions_valid(a, b)
    assert np.all(loose[kernel]) and np.all(paper_rule[loose]) and paper_rule.sum() > loose.sum()


def _flat_open_scenario() -> Scenario:
    sc = default_scenario()
    flat = dataclasses.replace(sc.terrain, elevation=np.zeros_like(sc.terrain.elevation))
    return dataclasses.replace(sc, terrain=flat, obstacles=Cylinders.from_rows([]))


def test_conversion_pads_and_shortens_polylines() -> None:
    sc = _flat_open_scenario()
    model = ValidityModel.of(sc)
    start, goal = sc.start.copy(), sc.goal.copy()
    poly = np.vstack([start, 0.5 * (start + goal) + [0, 0, 20], goal])
    padded = pad_polyline(poly, 11)
    assert padded.shape == (12, 3) and np.array_equal(padded[[0, -1]], poly[[0, -1]])
    wps = to_waypoints(model, poly, 10)
    assert wps.waypoints.shape == (10, 3) and wps.valid and wps.method == "padded"
    long = np.vstack([start, start + (goal - start) * np.linspace(0, 1, 30)[1:-1, None], goal])
    assert shortest_chord_chain(model, long, 3) is not None
    short = to_waypoints(model, long, 2)
    assert short.waypoints.shape == (2, 3) and short.valid and short.method == "chords"
    assert np.isfinite(evaluate_paths(sc, short.waypoints[None]).total[0])


def test_conversion_falls_back_to_chords_the_cost_accepts() -> None:
    """Over a valley and a hill a path in the band along all its length needs many segments; the cost with the
    paper's waypoint-only band does not. With a ground clearance along the segments the cost needs them too."""
    sc = _flat_open_scenario().with_safety(ground_clearance=None)
    elev = np.zeros_like(sc.terrain.elevation)
    elev[:, 120:180] = -90.0  # valley: band in absolute altitude [10, 110]
    elev[:, 240:300] = 90.0  # hill: [190, 290]
    sc = dataclasses.replace(sc, terrain=dataclasses.replace(sc.terrain, elevation=elev))
    model = ValidityModel.of(sc)
    y = float(sc.start[1])
    goal = np.array([380.0, y, 150.0])
    sc = dataclasses.replace(sc, goal=goal)
    # x, absolute z: down to 105 before the valley, up to 195 before the hill, back to 150 after it.
    profile = [(30, 150), (100, 105), (200, 105), (225, 195), (310, 195), (380, 150)]
    poly = np.array([[x, y, z] for x, z in profile], dtype=np.float64)
    assert model.motions_valid(poly[:-1], poly[1:]).all()
    assert shortest_chord_chain(model, poly, 2) is None
    one = to_waypoints(model, poly, 1)
    assert one.method == "cost-chords" and one.valid
    assert np.isfinite(evaluate_paths(sc, one.waypoints[None]).total[0])
    # A 100 m clearance along the segments: no 2 chords over the hill keep it (the chord that clears the
    # hill's near edge ends too early to clear its far edge), so the conversion says the result is not valid.
    cleared = sc.with_safety(ground_clearance=100.0)
    strict = ValidityModel.of(cleared)
    assert strict.motions_valid(poly[:-1], poly[1:]).all()
    none = to_waypoints(strict, poly, 1)
    assert none.method == "resampled" and not none.valid
    assert not np.isfinite(evaluate_paths(cleared, none.waypoints[None]).total[0])


def _kernel_cases(paper_dem: Path) -> dict[str, Scenario]:
    from uavplan.scenario import paper_scenario

    paper = paper_scenario(3, 10, paper_dem)
    return {
        "paper:3": paper,
        "default": default_scenario(),
        "default, clearance 120 m to 180 m": default_scenario().with_safety(ground_clearance=120.0, max_altitude=180.0),
        "paper:3 metric": paper.to_metric(),
    }


@pytest.mark.parametrize("case", ["paper:3", "default", "default, clearance 120 m to 180 m", "paper:3 metric"])
@pytest.mark.parametrize("along", [True, False])
def test_numba_kernels_equal_the_numpy_reference(case: str, along: bool, paper_dem: Path) -> None:
    """The scalar kernels and the compiled batch decide as geometry.py does, on random states and motions of
    every length (some ends off the map), in cell units and in metres, with and without margins."""
    sc = _kernel_cases(paper_dem)[case]
    model = ValidityModel.of(sc, band_along_segments=along)
    rng = np.random.default_rng(11)
    cell = sc.terrain.cell
    a = np.vstack([_valid_states(model, 1500, rng), _random_states(model, 1500, rng)])
    b = a + rng.normal(0, 1, a.shape) * rng.choice([0.5, 5, 40, 150], (a.shape[0], 1)) * [cell, cell, 1.0]
    b[::50, 0] = sc.terrain.x_range[1] + cell  # off the map
    states = model.states_valid(a)
    assert 0.2 < states.mean() < 0.9
    assert np.array_equal(states, [model.state_valid(*p) for p in a])
    ref = model.segments_valid(a, b)
    assert ref.sum() > 200 and not ref.all()
    assert np.array_equal(model.motions_valid(a, b), ref)
    assert np.array_equal([model.motion_valid(*p, *q) for p, q in zip(a[:500], b[:500], strict=True)], ref[:500])
    # What the model adds to the paper's rule is in force: margins, clearance and the map's own extent.
    if sc.safety.obstacle_margin > 0:
        assert model.solids.count == sc.obstacles.count and np.all(model.solids.radius > sc.keep_out_paper().radius)
    if sc.terrain.metric:
        assert model.z_bounds()[0] == sc.terrain.elevation.min() + sc.altitude[0]
        assert states[a[:, 0] > sc.terrain.width].any()  # beyond x = width cells: metres, not cells


# ------------------------------------------------------------------------------------------ OMPL

ompl_required = pytest.mark.skipif(
    __import__("importlib").util.find_spec("ompl") is None, reason="needs the ompl extra"
)


@ompl_required
@pytest.mark.parametrize("n", [3, 10, 25])
def test_conversion_of_an_ompl_path_keeps_feasibility(n: int) -> None:
    from uavplan.sampling.ompl_planner import solve

    sc = default_scenario(n)
    model = ValidityModel.of(sc)
    sol = solve(sc, "rrtstar", time_s=0.2, seed=1, model=model)
    assert sol.exact and model.motions_valid(sol.polyline[:-1], sol.polyline[1:]).all()
    wps = to_waypoints(model, sol.polyline, n)
    assert wps.waypoints.shape == (n, 3)
    if wps.method != "resampled":
        assert wps.valid
    assert np.isfinite(evaluate_paths(sc, wps.waypoints[None]).total[0]) == wps.valid


@ompl_required
def test_ompl_searches_a_metric_map_in_metres(paper_dem: Path) -> None:
    """The state space is the map's extent (metres here, x up to 5225), not [1, width] in cells."""
    from uavplan.sampling.ompl_planner import solve
    from uavplan.scenario import paper_scenario

    sc = paper_scenario(3, 10, paper_dem).to_metric()
    assert sc.start[0] > sc.terrain.width  # the start lies beyond x = width: out of cell-unit bounds
    model = ValidityModel.of(sc)
    sol = solve(sc, "rrtstar", time_s=0.5, seed=1, model=model)
    assert sol.exact and model.motions_valid(sol.polyline[:-1], sol.polyline[1:]).all()
    assert np.all(sc.terrain.contains(sol.polyline[:, 0], sol.polyline[:, 1]))
    wps = to_waypoints(model, sol.polyline, sc.n_waypoints)
    assert np.isfinite(evaluate_paths(sc, wps.waypoints[None]).total[0]) == wps.valid


@ompl_required
def test_small_ompl_plan_on_default_is_feasible_and_scored(tmp_path: Path) -> None:
    from uavplan.planner import plan_path, write_plan

    plan = plan_path(default_scenario(), "ompl-bitstar", params={"time": 0.3}, seed=3)
    res = plan.result
    assert res.feasible and res.info["budget_kind"] == "time" and res.params["time"] == 0.3
    # A time budget: what BIT* has found by then depends on the machine. Flight mode scores the n waypoints when
    # they are valid, else the planner's polyline itself (sampling.planners): both are checked below.
    ompl = res.info["ompl"]
    if ompl["scored"] == "waypoints":
        assert plan.points.shape == (12, 3) and ompl["conversion_valid"]
    else:
        assert ompl["scored"] == "polyline" and not ompl["conversion_valid"]
        assert plan.points.shape == (len(ompl["polyline_abs"]), 3)
    scored = evaluate_paths(plan.scenario, plan.points[None, 1:-1])
    assert scored.total[0] == res.cost
    assert res.info["ompl"]["checks_per_s"] > 0
    # Its own polyline is the flight path (start and goal included).
    assert np.allclose(plan.flight.polyline[[0, -1]], plan.points_abs[[0, -1]])
    assert not plan.flight.polyline_safety.collides and plan.flight.polyline_safety.band_violations == 0
    write_plan(plan, tmp_path, figures=False)
    record = json.loads((tmp_path / "result.json").read_text())
    assert record["budget_kind"] == "time" and record["ompl"]["planner"] == "BITstar"


@ompl_required
def test_hybrid_starts_no_worse_than_its_ompl_seed() -> None:
    from uavplan.planner import plan_path

    plan = plan_path(
        default_scenario(), "acosrar", pop_size=30, iterations=3, seed=2, params={"init": "ompl", "init_time": 0.3}
    )
    seed = plan.result.info["init"]["seeds"][0]
    assert seed["encodable"]
    assert plan.result.history[0] <= seed["ompl_cost"] + 1e-9
    assert plan.result.cost <= plan.result.history[0]


@ompl_required
def test_a_plan_bounded_by_checks_is_reproducible_in_a_fresh_process() -> None:
    """OMPL seeds once per process: two fresh processes with the same seed give the same path, and no leak report."""
    code = (
        "from uavplan.scenario import default_scenario\n"
        "from uavplan.sampling.ompl_planner import solve\n"
        "print(solve(default_scenario(), 'rrtstar', time_s=30.0, checks=2000, seed=3).polyline.tolist())\n"
    )

    def polyline() -> str:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and r.stderr == "", r.stderr  # stderr would hold nanobind's leak report
        return r.stdout

    first = polyline()
    assert first.startswith("[[") and polyline() == first


@ompl_required
@pytest.mark.parametrize(
    "args",
    [
        ["--algorithm", "ompl-rrtstar", "--time", "0.3"],
        ["--algorithm", "acosrar", "--param", "init=ompl", "--param", "init_time=0.3", "--pop", "10", "--iters", "1"],
    ],
)
def test_the_uavplan_script_prints_no_nanobind_leak_report(args: list[str]) -> None:
    """The ``uavplan`` script (which freezes the collector at exit, except after OMPL) reports no leak."""
    script = Path(sys.executable).parent / "uavplan"
    if not script.is_file():
        pytest.skip("the uavplan script is not installed in this environment")
    r = subprocess.run(
        [str(script), "plan", "--scenario", "default", *args], capture_output=True, text=True, timeout=60, check=False
    )
    assert r.returncode == 0, r.stderr
    assert "leaked" not in r.stderr and "nanobind" not in r.stderr, r.stderr


def test_bad_init_parameters_are_one_line_errors() -> None:
    from uavplan.errors import ParameterError
    from uavplan.sampling.hybrid import split_init_params

    for bad in ({"init": "best"}, {"init": "ompl", "init_time": -1}, {"init_paths": 2}):
        with pytest.raises(ParameterError):
            split_init_params(bad)
    spec, rest = split_init_params({"init": "ompl", "q": 0.3})
    assert spec.source == "ompl" and rest == {"q": 0.3}
    from uavplan.planner import check_plan_request

    with pytest.raises(ParameterError, match="has none"):
        check_plan_request(default_scenario(), "ompl-rrtstar", params={"init": "ompl"})


def test_without_the_extra_an_ompl_name_names_the_install_command(tmp_path: Path) -> None:
    code = "import sys; sys.modules['ompl'] = None\nfrom uavplan.cli import main\nmain()\n"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run(
        [sys.executable, "-c", code, "plan", "-a", "ompl-bitstar", "--no-figures"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
        env=env,
    )
    assert r.returncode == 2
    assert r.stderr.strip() == "error: the OMPL planners need the optional extra: pip install 'uavplan[ompl]'"


def test_time_option_is_for_ompl_planners_only() -> None:
    from typer.testing import CliRunner

    from uavplan.cli import app

    res = CliRunner().invoke(app, ["plan", "-a", "acosrar", "--time", "1"])
    assert res.exit_code == 2 and res.stderr.startswith("error: --time is the budget of the ompl-* planners")


def test_best_known_keeps_the_lowest_rescored_cost(
    tmp_path: Path, paper_dem: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """benchmarks/best_known.py: the lowest re-scored cost per case and n, its path, a stale stated cost reported."""
    import runpy

    from uavplan.planner import plan_path
    from uavplan.scenario import paper_scenario

    plans = [plan_path(paper_scenario(4, 3, paper_dem), "acosrar", pop_size=20, iterations=3, seed=s) for s in (1, 2)]
    assert all(p.result.feasible for p in plans)
    lines = [
        json.dumps({"scenario": "paper:4", "algorithm": f"a{i}", "cost": p.result.cost, "path": p.points.tolist()})
        for i, p in enumerate(plans)
    ]
    lines.append(
        json.dumps({"scenario": "paper:4", "algorithm": "stale", "cost": 1.0, "path": plans[0].points.tolist()})
    )
    lines.append(json.dumps({"scenario": "default", "algorithm": "x", "cost": 0.5, "path": plans[0].points.tolist()}))
    (tmp_path / "runs.jsonl").write_text("\n".join(lines) + "\n{trunc", encoding="utf-8")
    script = Path(__file__).parent.parent / "benchmarks" / "best_known.py"
    mod = runpy.run_path(str(script))
    cands = list(mod["from_files"]([tmp_path]))
    assert len(cands) == 3  # the default-scenario record and the truncated line are not paper runs
    best = mod["best_known"](iter(cands), str(paper_dem))
    want = min(plans, key=lambda p: p.result.cost)
    cost, cand = best[(4, 3)]
    assert "stated cost 1.0, re-scored" in capsys.readouterr().err
    assert cost == want.result.cost and cand.path == want.points.tolist()
    out = tmp_path / "best_known.csv"
    mod["write_csv"](best, out)
    assert mod["read_best_known"](out) == {(4, 3): cost}
    # --previous: an earlier file's paths are candidates again, and the move of each cell is printed
    again = list(mod["from_previous"](out))
    assert [(c.case, c.n, c.cost, c.path) for c in again] == [(4, 3, cost, want.points.tolist())]
    mod["moved"]({(4, 3): cost * 1.01}, best)
    assert "-0.990" in capsys.readouterr().out
