"""``auto``, the recommended planner: its stages, its budget, its determinism and its place as the default."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavplan.errors import ParameterError
from uavplan.geometry import absolute
from uavplan.optimisers import available, make_optimiser
from uavplan.optimisers.auto import (
    AutoParams,
    corner_waypoints,
    insert_waypoints,
    lift,
    lift_corners,
    pruned_paths,
    stage_levels,
    waypoint_levels,
)
from uavplan.planner import default_algorithm, plan_path
from uavplan.problem import PathProblem
from uavplan.scenario import default_scenario, resolve_scenario
from uavplan.testfunctions import shifted_rastrigin


def test_auto_is_registered_with_an_evaluation_budget() -> None:
    assert "auto" in available(evaluation_budget=True)


@pytest.mark.parametrize(
    ("coarse", "n", "levels"),
    [(3, 1, [1]), (3, 3, [3]), (3, 10, [3, 5, 10]), (3, 30, [3, 6, 14, 30]), (3, 100, [3, 7, 17, 42, 100])],
)
def test_waypoint_levels_grow_by_at_most_three(coarse: int, n: int, levels: list[int]) -> None:
    got = waypoint_levels(coarse, n)
    assert got == levels
    assert all(b / a <= 3.0 for a, b in itertools.pairwise(got))


def test_long_missions_start_from_a_tenth_of_the_waypoints_and_paper_sizes_do_not() -> None:
    """The first stage has max(3, round(n / 10)) waypoints: 3 at every n up to 34 (the paper's n are 10-30)."""
    p = AutoParams()
    for n in range(1, 35):
        assert stage_levels(p, n) == waypoint_levels(3, n)
    assert stage_levels(p, 50) == [5, 11, 23, 50]
    assert stage_levels(p, 100) == [10, 22, 46, 100]
    sc = default_scenario(30)
    a = plan_path(sc, "auto", pop_size=40, iterations=30, seed=3, smoothing="none").result
    b = plan_path(sc, "auto", pop_size=40, iterations=30, seed=3, smoothing="none", params={"coarse_fraction": 0.0})
    assert a.cost == b.result.cost and np.array_equal(a.x, b.result.x)


def _distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of every point to the nearest segment of ``poly``."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None] - a, ab) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    near = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - near, axis=2).min(axis=1)


def test_inserted_waypoints_lie_on_the_path_and_drop_repeats() -> None:
    poly = np.array([[0.0, 0, 10], [10, 0, 10], [10, 0, 10], [10, 20, 30], [40, 20, 30]])
    inner = insert_waypoints(poly, 9)
    assert inner.shape == (9, 3)
    assert _distance_to_polyline(inner, poly).max() < 1e-9
    full = np.vstack([poly[:1], inner, poly[-1:]])
    # the corners are kept, and the pieces are as even as the corners allow (the longest split first)
    for corner in poly[1:4]:
        assert np.linalg.norm(full - corner, axis=1).min() < 1e-12
    steps = np.linalg.norm(np.diff(full, axis=0), axis=1)
    assert steps.min() > 0.0 and steps.max() <= 10.0 + 1e-9


def test_lift_keeps_the_path_of_a_coarse_solution() -> None:
    sc = default_scenario(4)
    coarse, fine = PathProblem(sc), PathProblem(sc.with_waypoints(13))
    # a path bent twice inside the encoding's window, one waypoint repeated, the last segment free
    wps = np.array([[120.0, 60, 140], [200, 200, 160], [200, 200, 160], [300, 230, 150]])
    x = coarse.encoding.encode(wps[None])
    pc = coarse.path_points(x[0])
    assert np.allclose(pc[1:-1], wps)
    up = lift(coarse, fine, x)
    assert up.shape == (1, fine.dim)
    pf = fine.path_points(up[0])
    assert np.allclose(pf[[0, -1]], pc[[0, -1]])
    assert _distance_to_polyline(pf[1:-1], pc).max() < 1e-6  # height above ground interpolated along the path
    assert np.isfinite(absolute(sc.terrain, pf)).all()
    # a last segment pointing back (outside the window): the waypoints go on the other segments only
    back = np.array([[150.0, 150, 150], [300, 300, 150], [390, 330, 150], [380, 330, 150]])
    pb = coarse.path_points(coarse.encoding.encode(back[None])[0])
    pfb = fine.path_points(lift(coarse, fine, coarse.encoding.encode(back[None]))[0])
    assert _distance_to_polyline(pfb[1:-1], pb).max() < 1e-6


def test_corner_waypoints_split_segments_only_as_far_as_the_step_bound_needs() -> None:
    poly = np.array([[0.0, 0, 10], [10, 0, 10], [10, 0, 10], [10, 25, 10], [40, 25, 10], [90, 25, 10]])
    inner = corner_waypoints(poly, 9, 10.5)
    assert inner is not None and inner.shape == (9, 3)
    assert _distance_to_polyline(inner, poly).max() < 1e-9
    full = np.vstack([poly[:1], inner])  # the segment to the goal is not encoded, so not split
    steps = np.linalg.norm(np.diff(full, axis=0), axis=1)
    assert steps.max() <= 10.5
    # 10 → 1 piece, 25 → 3, 30 → 3: 7 distinct waypoints, the 2 others repeat the first two corners
    assert np.unique(inner, axis=0).shape[0] == 7 and (steps == 0.0).sum() == 2
    assert np.array_equal(inner[1], poly[1]) and np.array_equal(inner[-1], poly[4])
    assert corner_waypoints(poly, 6, 10.5) is None  # 7 pieces do not fit in 6 waypoints


def test_lift_corners_keeps_the_path_and_its_corners() -> None:
    sc = default_scenario(4)
    coarse, fine = PathProblem(sc), PathProblem(sc.with_waypoints(13))
    wps = np.array([[120.0, 60, 140], [200, 200, 160], [300, 230, 150], [420, 300, 150]])
    x = coarse.encoding.encode(wps[None])
    pc = coarse.path_points(x[0])
    up = lift_corners(coarse, fine, x)
    assert up.shape == (1, fine.dim)
    pf = fine.path_points(up[0])
    assert _distance_to_polyline(pf[1:-1], pc).max() < 1e-6
    for corner in pc[1:-1]:  # every corner is a waypoint, and some are repeated
        assert np.linalg.norm(pf - corner, axis=1).min() < 1e-6
    distinct = np.unique(np.round(pf[1:-1], 6), axis=0).shape[0]
    assert distinct < 13
    # the same length: no waypoint leaves the coarse path, and none is added on the segment to the goal
    length = np.linalg.norm(np.diff(absolute(sc.terrain, pc), axis=0), axis=1).sum()
    assert length <= np.linalg.norm(np.diff(absolute(sc.terrain, pf), axis=0), axis=1).sum() + 1e-6


def test_stages_below_lift_from_keep_the_spread_lift() -> None:
    def once(n: int, params: dict[str, object]) -> list[float]:
        plan = plan_path(default_scenario(n), "auto", pop_size=40, evaluations=3000, seed=2, params=params)
        return plan.result.x.tolist()

    # at n = 10 every stage (3, 5, 10) is below 11 waypoints: the default is the spread lift exactly
    assert once(10, {}) == once(10, {"lift": "spread"})
    assert once(12, {}) != once(12, {"lift": "spread"})


def test_auto_with_each_lift_spends_exactly_its_budget() -> None:
    for mode in ("corners", "both"):
        plan = plan_path(
            default_scenario(12), "auto", pop_size=40, evaluations=3000, seed=4, params={"lift": mode}, smoothing="none"
        )
        assert plan.result.evaluations == 3000 and plan.result.feasible


@pytest.mark.parametrize(("pop", "evals"), [(30, 180), (30, 75), (50, 3000)])
def test_auto_spends_exactly_its_budget(pop: int, evals: int) -> None:
    plan = plan_path(default_scenario(10), "auto", pop_size=pop, evaluations=evals, seed=5, smoothing="none")
    assert plan.result.evaluations == evals == plan.result.budget
    assert plan.result.feasible
    hist = plan.result.history
    assert np.all(hist[1:] <= hist[:-1])  # the best-so-far never gets worse across the stages (inf while infeasible)
    assert plan.result.history_evaluations[-1] == evals


def test_auto_same_seed_same_path_other_seed_other_path() -> None:
    def once(seed: int) -> tuple[float, list[float]]:
        plan = plan_path(default_scenario(12), "auto", pop_size=50, evaluations=4000, seed=seed, smoothing="none")
        return plan.result.cost, plan.result.x.tolist()

    assert once(7) == once(7)
    assert once(7) != once(8)


def test_auto_beats_its_own_initial_population_by_far_on_a_path() -> None:
    plan = plan_path(default_scenario(10), "auto", pop_size=100, evaluations=20_000, seed=2, smoothing="none")
    assert plan.result.cost < 0.8 * plan.result.history[0]


def test_auto_on_a_problem_without_waypoints() -> None:
    problem = shifted_rastrigin(10, seed=0)
    res = make_optimiser("auto", pop_size=50).run(problem, 20_000, np.random.default_rng(0))
    assert res.evaluations == 20_000
    assert res.cost < 10.0  # the random start is ~70 (tests/test_optimisers_other.py's calibration)


def test_user_scenarios_default_to_auto_and_paper_cases_to_acosrar(paper_dem: object) -> None:
    assert default_algorithm(default_scenario()) == "auto"
    assert default_algorithm(resolve_scenario("paper:3", 10, str(paper_dem))) == "acosrar"
    plan = plan_path(default_scenario(6), pop_size=20, iterations=3, seed=1, smoothing="none")
    assert plan.result.algorithm == "auto"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"coarse_share": 1.5}, "coarse_share"),
        ({"coarse_search": "pso"}, "coarse_search"),
        ({"stage_pop": 2}, "stage_pop"),
    ],
)
def test_bad_settings_are_parameter_errors(override: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        make_optimiser("auto", **override)


def test_a_polish_stage_still_spends_exactly_the_budget() -> None:
    plan = plan_path(
        default_scenario(8),
        "auto",
        pop_size=40,
        evaluations=3000,
        seed=3,
        params={"polish_share": 0.3},
        smoothing="none",
    )
    assert plan.result.evaluations == 3000 and plan.result.feasible


def test_the_cli_plans_user_scenarios_with_auto_and_paper_cases_with_acosrar(paper_dem: object) -> None:
    from typer.testing import CliRunner

    from uavplan.cli import app

    fast = ["--pop", "20", "--iters", "3", "--no-figures"]
    user = CliRunner().invoke(app, ["plan", "-s", "default", *fast])
    assert user.exit_code == 0 and ", auto, seed 1" in user.stdout
    paper = CliRunner().invoke(app, ["plan", "-s", "paper:1", "--dem", str(paper_dem), "--pop", "200", *fast[2:]])
    assert paper.exit_code == 0 and ", acosrar, seed 1" in paper.stdout
    named = CliRunner().invoke(app, ["plan", "-s", "default", "-a", "de", *fast])
    assert named.exit_code == 0 and ", de, seed 1" in named.stdout


def test_pruning_is_off_up_to_n_34_and_on_at_long_missions() -> None:
    """The paper's n (10-30) run exactly as without pruning (bit-identical); n = 40 is pruned."""

    def once(n: int, params: dict[str, object]) -> tuple[float, list[float]]:
        plan = plan_path(default_scenario(n), "auto", pop_size=40, evaluations=3000, seed=2, params=params)
        return plan.result.cost, plan.result.x.tolist()

    off = {"prune_from": 10**6}
    for n in (10, 20, 30):
        assert once(n, {}) == once(n, off)
    assert once(40, {}) != once(40, off)


def test_pruned_paths_drop_runs_of_corners_and_keep_the_others() -> None:
    sc = default_scenario(4).with_waypoints(12)
    problem = PathProblem(sc)
    corners = np.array([[100.0, 60, 150], [180, 160, 150], [260, 200, 150], [330, 260, 150]])
    pts = corner_waypoints(np.vstack([sc.start, corners, sc.goal]), 12, problem.encoding.r_max)
    assert pts is not None
    x = problem.encoding.encode(pts)
    assert np.allclose(problem.encoding.decode(x[None])[0], pts, rtol=0.0, atol=1e-6)
    full = np.vstack([sc.start, pts, sc.goal])
    poly = full[np.r_[True, np.linalg.norm(np.diff(full, axis=0), axis=1) > 0.0]]  # start, distinct points, goal
    m = poly.shape[0] - 2
    one, two = pruned_paths(problem, x), pruned_paths(problem, x, span=2)
    assert one.shape == (m, problem.dim) and two.shape == (2 * m - 1, problem.dim)
    assert np.array_equal(two[:m], one)
    for i, row in enumerate(one):  # row i is the path without point i, through the other points
        kept = np.delete(poly, i + 1, axis=0)
        path = np.vstack([sc.start, problem.encoding.decode(row[None])[0], sc.goal])
        assert _distance_to_polyline(path, kept).max() < 1e-6
        for c in kept:
            assert np.linalg.norm(path - c, axis=1).min() < 1e-6
    for c in corners:  # dropping a true corner takes the path off it
        row = one[np.flatnonzero(np.all(poly[1:-1] == c, axis=1))[0]]
        path = np.vstack([sc.start, problem.encoding.decode(row[None])[0], sc.goal])
        assert np.linalg.norm(path - c, axis=1).min() > 1.0


def test_a_pruned_long_mission_spends_exactly_the_budget() -> None:
    plan = plan_path(default_scenario(40), "auto", pop_size=40, evaluations=4000, seed=1, smoothing="none")
    assert plan.result.evaluations == 4000 and plan.result.feasible
    hist = plan.result.history
    assert np.all(hist[1:] <= hist[:-1])
