"""The spatial index (issue 23) over prisms and mixed maps: cost, violation, validity and the DWA with and without
it, bit for bit; the ``--index`` switch of plan, fly and cost."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from dense_helpers import (
    TERRAIN,
    H,
    W,
    assert_index_same,
    dense_paths,
    dense_scenario,
    footprint,
    random_prisms,
    random_rows,
)

from uavplan import spatial_index
from uavplan.cost import evaluate_paths, path_violation
from uavplan.geometry import Cylinders, Prisms
from uavplan.scenario import Scenario
from uavplan.world.terrain import Terrain


@pytest.mark.parametrize("p", [10, 100, 1000, 10_000])
@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_prism_index_matches_brute_force_on_random_maps(p: int, margin: float, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 0)  # the index even for 10 prisms
    rng = np.random.default_rng(p + int(margin))
    rows = random_rows(p // 2, rng) if p >= 100 else None  # a mix of cylinders and prisms
    sc = dense_scenario(rows, random_prisms(p, rng, huge=3), margin=margin, clearance=5.0 if margin else None)
    assert spatial_index.prism_index(sc).enabled
    w = dense_paths(300 if p < 10_000 else 80, rng)
    res = evaluate_paths(sc, w, backend="numba", check=False)
    # The comparison means something: finite threats (sums of many terms) and hits both occur.
    assert np.isfinite(res.total).any() and not np.isfinite(res.total).all()
    assert (res.threat[np.isfinite(res.threat)] > 0.0).any()
    viol = path_violation(sc, w, backend="numba", check=False)
    assert (viol.keep_out > 0.0).any()
    assert_index_same(sc, w)
    # And the numpy reference agrees on feasibility.
    ref = evaluate_paths(sc, w, backend="numpy", check=False)
    np.testing.assert_array_equal(np.isfinite(res.total), np.isfinite(ref.total))


def test_prisms_on_cell_borders_and_segments_along_grid_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Prism boxes ending exactly on grid lines, and segments along grid lines and through grid corners."""
    monkeypatch.setattr(spatial_index, "choose_cell", lambda *args: 20.0)
    rng = np.random.default_rng(7)
    p = 300
    reach = 1.0 + 10.0  # D + L beyond the pad (0): a box is the footprint box ± 11
    # Two corner prisms fix the grid's extent (hence its lines); the others put box edges on those lines.
    ends = [footprint(-5.0, -5.0, 2.0, 0.0, 0), footprint(W + 5, H + 5, 2.0, 0.0, 0)]
    corners = Prisms.from_footprints(ends * 9, 0.0, 100.0)
    ox, oy, h = spatial_index.prism_index(dense_scenario(prisms=corners)).header[:3]
    half = rng.choice([3.0, 8.0, 13.0], p)
    sx, sy = rng.choice([-1.0, 1.0], p), rng.choice([-1.0, 1.0], p)
    cx = ox + rng.integers(3, int(W / h) - 2, p) * h - (half + reach) * sx
    cy = oy + rng.integers(3, int(H / h) - 2, p) * h - (half + reach) * sy
    fps = [footprint(cx[i], cy[i], half[i], 0.0, 0) for i in range(p)]
    fps = [*ends, *fps]
    sc = dense_scenario(prisms=Prisms.from_footprints(fps, 0.0, rng.uniform(20.0, 140.0, p + 2)))
    np.testing.assert_array_equal(spatial_index.prism_index(sc).header[:3], [ox, oy, h])
    m = 300
    w = np.empty((m, 4, 3))
    line_x = ox + rng.integers(1, int(W / h), (m, 1)) * h
    line_y = oy + rng.integers(1, int(H / h), (m, 1)) * h
    w[:, :, 0] = np.where(np.arange(4) % 2 == 0, line_x, rng.uniform(1, W, (m, 4)))
    w[:, :, 1] = np.where(np.arange(4) % 2 == 1, line_y, rng.uniform(1, H, (m, 4)))
    w[: m // 3, :, 1] = line_y[: m // 3]
    w[m // 3 : m // 2, :, 0] = ox + 7 * h
    w[..., 0] = np.clip(w[..., 0], 1.0, W)
    w[..., 1] = np.clip(w[..., 1], 1.0, H)
    w[:, :, 2] = rng.uniform(0.0, 250.0, (m, 4))
    w[m // 3 : m // 2, :, 2] = 130.0  # level: many threat terms
    res = evaluate_paths(sc, w, backend="numba", check=False)
    assert (res.threat[np.isfinite(res.threat)] > 0.0).any() and not np.isfinite(res.total).all()
    assert_index_same(sc, w)


@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_validity_with_the_prism_index_matches_brute_force(margin: float) -> None:
    """OMPL's state and motion validity with prisms: the same answers with the index, without it and in numpy."""
    from uavplan.sampling.validity import ValidityModel

    rng = np.random.default_rng(21)
    sc = dense_scenario(random_rows(500, rng), random_prisms(3000, rng, huge=2), margin=margin, clearance=5.0)
    model = ValidityModel.of(sc)
    assert model.prism_index.enabled
    brute = dataclasses.replace(model, index=spatial_index.empty_index(), prism_index=spatial_index.empty_index())
    m = 3000
    a = np.stack([rng.uniform(1, W, m), rng.uniform(1, H, m), rng.uniform(20.0, 200.0, m)], axis=1)
    b = a + rng.normal(0.0, 15.0, a.shape)
    b[:, 0], b[:, 1] = TERRAIN.clamp(b[:, 0], b[:, 1])
    got = model.motions_valid(a, b)
    np.testing.assert_array_equal(got, brute.motions_valid(a, b))
    np.testing.assert_array_equal(got, model.segments_valid(a, b))  # the numpy reference
    assert 0.05 < got.mean() < 0.95
    states = [model.state_valid(*q) for q in a[:500]]
    assert states == [brute.state_valid(*q) for q in a[:500]]
    assert states == model.states_valid(a[:500]).tolist()
    assert not all(states) and any(states)


def test_prism_index_cached_and_disabled_on_request() -> None:
    """Built once per scenario; ``index="none"``, the global mode and a few prisms give the disabled one."""
    rng = np.random.default_rng(3)
    sc = dense_scenario(prisms=random_prisms(200, rng))
    index = spatial_index.prism_index(sc)
    assert index.enabled and spatial_index.prism_index(sc) is index and index.count == 200
    assert not spatial_index.prism_index(sc, "none").enabled
    previous = spatial_index.set_index_mode("none")
    try:
        assert not spatial_index.prism_index(sc).enabled
    finally:
        spatial_index.set_index_mode(previous)
    assert not spatial_index.prism_index(
        dense_scenario(prisms=random_prisms(spatial_index.BRUTE_FORCE_MAX, rng))
    ).enabled


def test_plan_index_none_gives_the_same_plan_and_restores_the_mode(monkeypatch: pytest.MonkeyPatch) -> None:
    """``plan --index none`` (brute force) prints the plan ``--index auto`` prints; a bad value is a one-line error."""
    from typer.testing import CliRunner

    from uavplan.cli import app

    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 0)  # the default scenario's cylinders indexed
    fast = ["plan", "-s", "default", "--pop", "12", "--iters", "2", "--no-figures"]
    auto = CliRunner().invoke(app, [*fast, "--index", "auto"])
    none = CliRunner().invoke(app, [*fast, "--index", "none"])
    assert auto.exit_code == 0 and none.exit_code == 0, (auto.output, none.output)
    # The same plan, word for word, but for the timings (and the note on compiling that comes with them).
    keep = [line for line in auto.stdout.splitlines() if "best cost" in line or "path" in line]
    assert keep and keep == [line for line in none.stdout.splitlines() if "best cost" in line or "path" in line]
    assert spatial_index.set_index_mode("auto") == "auto"  # plan put the mode back
    bad = CliRunner().invoke(app, [*fast, "--index", "grid"])
    assert bad.exit_code != 0 and "--index must be auto or none" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_fly_and_cost_take_index_none_too(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """``fly --index none`` flies the ``--index auto`` flight step for step, and ``cost --index none`` prints the same
    costs; both put the mode back, and refuse a bad value in one line."""
    from typer.testing import CliRunner

    from uavplan.cli import app

    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 0)  # the default scenario's cylinders indexed
    runner = CliRunner()
    plan = runner.invoke(app, ["plan", "--pop", "12", "--iters", "2", "--no-figures", "--out", str(tmp_path / "p")])
    assert plan.exit_code == 0, plan.output
    fly = ["fly", "--plan", str(tmp_path / "p" / "result.json"), "--no-figures", "--time-limit", "4"]
    fly += ["--obstacle", "60,60,150,4,-1,0,0"]
    trajectories = []
    for mode in ("auto", "none"):
        res = runner.invoke(app, [*fly, "--out", str(tmp_path / mode), "--index", mode])
        assert res.exit_code == 0, res.output
        trajectories.append((tmp_path / mode / "trajectory.csv").read_text().splitlines())
        assert spatial_index.set_index_mode("auto") == "auto"
    assert trajectories[0] == trajectories[1] and len(trajectories[0]) > 10  # the same flight, to the last digit
    costs = []
    for mode in ("auto", "none"):
        res = runner.invoke(app, ["cost", "-w", str(tmp_path / "p" / "path.csv"), "--json", "--index", mode])
        assert res.exit_code == 0, res.output
        costs.append(res.stdout)
        assert spatial_index.set_index_mode("auto") == "auto"
    assert costs[0] == costs[1] and costs[0]
    for command in ([*fly, "--out", str(tmp_path / "bad")], ["cost", "-w", str(tmp_path / "p" / "path.csv")]):
        bad = runner.invoke(app, [*command, "--index", "grid"])
        assert bad.exit_code != 0 and "--index must be auto or none" in bad.stderr, bad.output
        assert len(bad.stderr.strip().splitlines()) == 1


def test_dwa_on_the_indexes_flies_as_brute_force() -> None:
    """The DWA's static constraint looks only at the obstacles the indexes list near the UAV: the same flight,
    step for step, as over every obstacle."""
    from uavplan.local import GlobalPath, simulate

    rng = np.random.default_rng(11)
    terrain = Terrain(np.zeros((200, 600)), source="flat")
    sc = Scenario(
        name="dense-corridor",
        terrain=terrain,
        start=np.array([20.0, 100.0, 150.0]),
        goal=np.array([580.0, 100.0, 150.0]),
    )
    k = 400
    cx, cy = rng.uniform(60.0, 540.0, k), rng.uniform(0.0, 200.0, k)
    rows = np.stack([cx, cy, np.zeros(k), rng.uniform(1.0, 4.0, k), rng.uniform(20.0, 130.0, k)], axis=1)
    px, py = rng.uniform(60.0, 540.0, k), rng.uniform(0.0, 200.0, k)
    fps = [footprint(px[i], py[i], rng.uniform(1.0, 4.0), rng.uniform(0.0, np.pi), i % 3) for i in range(k)]
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(rows))
    object.__setattr__(sc, "prisms", Prisms.from_footprints(fps, 0.0, rng.uniform(20.0, 130.0, k)))
    assert spatial_index.cost_index(sc).enabled and spatial_index.prism_index(sc).enabled
    path = GlobalPath(np.array([[20.0, 100.0, 150.0], [580.0, 100.0, 150.0]]))
    fast = simulate(sc, path, time_limit=12.0)
    previous = spatial_index.set_index_mode("none")
    try:
        slow = simulate(sc, path, time_limit=12.0)
    finally:
        spatial_index.set_index_mode(previous)
    np.testing.assert_array_equal(fast.log.pos, slow.log.pos)
    np.testing.assert_array_equal(fast.log.clear_static, slow.log.clear_static)
    timing = {"ms_per_step"}
    assert {k: v for k, v in fast.metrics.items() if k not in timing} == {
        k: v for k, v in slow.metrics.items() if k not in timing
    }
    assert np.isfinite(fast.log.clear_static).all() and fast.log.pos.shape[0] > 20


def test_the_batch_limit_counts_obstacles_only_where_the_arrays_grow_with_them() -> None:
    """Population 500 on a 5,000-cylinder map passes ``check_batch`` on the index (the numba kernels allocate
    nothing per obstacle); brute force still counts every cylinder."""
    from uavplan.errors import ResourceLimitError
    from uavplan.limits import check_batch

    rng = np.random.default_rng(5)
    sc = dense_scenario(random_rows(5000, rng))
    assert spatial_index.batch_obstacles(sc) == 1
    check_batch(500, 10, spatial_index.batch_obstacles(sc))
    previous = spatial_index.set_index_mode("none")
    try:
        assert spatial_index.batch_obstacles(sc) == 5000
        with pytest.raises(ResourceLimitError, match="population 500"):
            check_batch(500, 10, spatial_index.batch_obstacles(sc))
    finally:
        spatial_index.set_index_mode(previous)
    assert spatial_index.batch_obstacles(dense_scenario(random_rows(5000, rng), random_prisms(20, rng))) == 1


def test_the_batch_limit_counts_the_prisms_where_their_tables_grow(monkeypatch: pytest.MonkeyPatch) -> None:
    """Prisms count 1 on the numba kernels with their index (the repair's kernels know prisms); brute force counts
    them, and the numpy backends, whose (waypoints x prisms) tables grow with them, the larger count."""
    from uavplan import _optional, geometry
    from uavplan.errors import ResourceLimitError
    from uavplan.limits import check_batch
    from uavplan.repair import infeasible_waypoints

    rng = np.random.default_rng(6)
    many = dense_scenario(random_rows(20, rng), random_prisms(5000, rng))
    assert spatial_index.batch_obstacles(many) == 1
    check_batch(500, 10, spatial_index.batch_obstacles(many))
    previous = spatial_index.set_index_mode("none")
    try:
        assert spatial_index.batch_obstacles(many) == 5000
    finally:
        spatial_index.set_index_mode(previous)
    monkeypatch.setattr(_optional, "numba_module", lambda name: None)  # the numpy backends
    assert spatial_index.batch_obstacles(many) == 5000
    with pytest.raises(ResourceLimitError, match="5000 obstacle"):
        check_batch(500, 10, spatial_index.batch_obstacles(many))
    few = dense_scenario(prisms=random_prisms(300, rng))
    assert spatial_index.batch_obstacles(few) == 300
    check_batch(500, 10, spatial_index.batch_obstacles(few))
    # the table it sizes: one row per waypoint, one column per prism
    w = np.stack([rng.uniform(1, W, (4, 3)), rng.uniform(1, H, (4, 3)), rng.uniform(0.0, 60.0, (4, 3))], axis=2)
    assert geometry.inside_prisms(few.keep_out_prisms(), w[..., 0], w[..., 1], w[..., 2]).shape == (4, 3, 300)
    assert infeasible_waypoints(few, w).shape == (4, 3)


@pytest.mark.parametrize("axis", [0, 1])
def test_line_lists_hold_every_disc_a_line_cuts(axis: int) -> None:
    """The repair's line lists: a line through a band border or a disc's edge finds every disc it cuts."""
    rng = np.random.default_rng(13 + axis)
    rows = random_rows(3000, rng)
    rows[:5, 3] = rng.uniform(60.0, 120.0, 5)  # huge discs spanning many bands
    sc = dense_scenario(rows, margin=2.0)
    meta, start, items = spatial_index.keep_out_lines(sc, axis)
    assert meta[2] > 0 and spatial_index.keep_out_lines(sc, axis)[1] is start  # cached
    k = sc.keep_out()
    across = k.cy if axis == 0 else k.cx
    borders = meta[0] + meta[1] * np.arange(int(meta[2]) + 1)
    coords = np.concatenate([borders, np.nextafter(borders, -np.inf), across + k.radius, across - k.radius])
    coords = np.concatenate([coords, np.nextafter(across + k.radius, -np.inf), rng.uniform(-20, W + 20, 500)])
    for c in coords:
        b = int(np.floor((c - meta[0]) / meta[1]))
        listed = items[start[b] : start[b + 1]] if 0 <= b < meta[2] else np.zeros(0, dtype=np.int64)
        assert np.all(np.diff(listed) > 0)
        cut = np.flatnonzero(k.radius**2 - (c - across) ** 2 > 0.0)
        assert np.isin(cut, listed).all()
