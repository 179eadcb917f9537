"""Prisms in the flight cost: threat and collision against shapely's segment-polygon distance, the margin
solids, the violation measure, and agreement of the numpy and numba backends on random maps with prisms."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_cost import _assert_backends_agree, _random_paths

from uavplan import geometry
from uavplan._optional import numba_module
from uavplan.cost import evaluate_paths, path_violation, worst_violation
from uavplan.geometry import Prisms
from uavplan.scenario import CostParams, SafetyParams, Scenario, default_scenario
from uavplan.world.terrain import Terrain

D, L = 1.0, 10.0
SQUARE = [[[40.0, 40.0], [60.0, 40.0], [60.0, 60.0], [40.0, 60.0]]]
# a U-shaped (concave) block with a courtyard hole in its base
U_SHAPE = [
    [[20.0, 110.0], [70.0, 110.0], [70.0, 160.0], [55.0, 160.0], [55.0, 125.0], [35.0, 125.0], [35.0, 160.0]],
    [[25.0, 113.0], [65.0, 113.0], [65.0, 120.0], [25.0, 120.0]],
]


def _scenario(prisms: Prisms, margin: float = 0.0, terrain: Terrain | None = None) -> Scenario:
    sc = Scenario(
        "prisms",
        terrain if terrain is not None else Terrain(np.zeros((200, 200)), source="flat"),
        np.array([5.0, 5.0, 150.0]),
        np.array([195.0, 195.0, 150.0]),
        n_waypoints=1,
        cost=CostParams(uav_size=D, danger_distance=L),
        safety=SafetyParams(obstacle_margin=margin),
    )
    # attached after validation: the segments scored below may start inside a solid
    object.__setattr__(sc, "prisms", prisms)
    return sc


def _threat_of_segment(sc: Scenario, p: np.ndarray, q: np.ndarray, backend: str) -> float:
    """Threat of the path p -> q -> q (start p, one waypoint and the goal at q)."""
    object.__setattr__(sc, "start", p)
    object.__setattr__(sc, "goal", q)
    return float(evaluate_paths(sc, q[None, None, :], backend=backend, check=False).threat[0])  # type: ignore[arg-type]


BACKENDS = ["numpy"] + (["numba"] if numba_module("_cost_numba") is not None else [])


@pytest.mark.parametrize("backend", BACKENDS)
def test_threat_and_collision_match_shapely(backend: str) -> None:
    shapely = pytest.importorskip("shapely")
    from shapely.geometry import LineString, Point

    pr = Prisms.from_footprints([SQUARE, U_SHAPE], base=[100.0, 80.0], height=[100.0, 90.0], names=["sq", "u"])
    sc = _scenario(pr)
    polys = [shapely.Polygon(fp[0], fp[1:]) for fp in (SQUARE, U_SHAPE)]
    rng = np.random.default_rng(22)
    checked = {"hit": 0, "ring": 0, "free": 0}
    for _ in range(300):
        p = np.array([*rng.uniform(10, 100, 2), rng.uniform(60, 220)])
        q = np.array([*(p[:2] + rng.normal(0, 30, 2)), rng.uniform(60, 220)])
        q[:2] = np.clip(q[:2], 2, 198)
        if rng.random() < 0.3:
            q[2] = p[2]
        expect, hit = 0.0, False
        for a0, a1 in ((p, q), (q, q)):  # the path p -> q -> q: the segment and the zero-length one at q
            for k, poly in enumerate(polys):
                base, top = pr.base[k], pr.top[k]
                dz = a1[2] - a0[2]
                if dz == 0.0:
                    part = (0.0, 1.0) if base <= a0[2] <= top else None
                else:
                    t0, t1 = sorted(((base - a0[2]) / dz, (top - a0[2]) / dz))
                    part = (max(t0, 0.0), min(t1, 1.0)) if max(t0, 0.0) <= min(t1, 1.0) else None
                if part is None:
                    continue
                a, b = a0[:2] + part[0] * (a1[:2] - a0[:2]), a0[:2] + part[1] * (a1[:2] - a0[:2])
                d = (Point(a) if np.array_equal(a, b) else LineString([a, b])).distance(poly)
                hit |= d <= D
                expect += max(D + L - d, 0.0)
        got = _threat_of_segment(sc, p, q, backend)
        if hit:
            assert got == np.inf
            checked["hit"] += 1
        else:
            assert abs(got - expect) <= 1e-9, (p, q, got, expect)
            checked["ring" if expect > 0 else "free"] += 1
    assert min(checked.values()) >= 10, checked


@pytest.mark.parametrize("backend", BACKENDS)
def test_margin_grows_the_collision_solid_not_the_ring(backend: str) -> None:
    pr = Prisms.from_footprints([SQUARE], base=100.0, height=100.0)
    # level at 150 m, passing 3 m south of the square's edge y = 40 (map y grows southwards: y = 37)
    p, q = np.array([20.0, 37.0, 150.0]), np.array([80.0, 37.0, 150.0])
    assert _threat_of_segment(_scenario(pr), p, q, backend) == pytest.approx(D + L - 3.0, abs=1e-12)
    assert _threat_of_segment(_scenario(pr, margin=2.5), p, q, backend) == np.inf
    assert _threat_of_segment(_scenario(pr, margin=1.5), p, q, backend) == pytest.approx(D + L - 3.0, abs=1e-12)
    # the margin also grows the band: 2 m above the top is inside a 2.5 m margin, outside a 1.5 m one
    low = Prisms.from_footprints([SQUARE], base=100.0, height=50.0)
    over = np.array([50.0, 50.0, 152.0])  # in the altitude band (the margin is checked on paths inside it)
    west, east = over - np.array([30.0, 0, 0]), over + np.array([30.0, 0, 0])
    assert _threat_of_segment(_scenario(low, margin=2.5), west, east, backend) == np.inf
    assert _threat_of_segment(_scenario(low, margin=1.5), west, east, backend) == 0.0


def test_far_prisms_leave_a_cylinder_scenario_bit_identical() -> None:
    sc = default_scenario(10)
    w = _random_paths(sc, 3000, seed=4)
    x0, y0 = sc.terrain.x_range[0], sc.terrain.y_range[0]
    far = Prisms.from_footprints([[[[x0, y0], [x0 + 1, y0], [x0, y0 + 1]]]], base=-1e6, height=1.0)
    with_far = replace(sc, prisms=far)
    for backend in BACKENDS:
        a = evaluate_paths(sc, w, backend=backend)  # type: ignore[arg-type]
        b = evaluate_paths(with_far, w, backend=backend)  # type: ignore[arg-type]
        for term in ("total", "length", "threat", "altitude", "smoothness"):
            np.testing.assert_array_equal(getattr(a, term), getattr(b, term), err_msg=f"{backend} {term}")
        va = path_violation(sc, w[:200], backend=backend)  # type: ignore[arg-type]
        vb = path_violation(with_far, w[:200], backend=backend)  # type: ignore[arg-type]
        np.testing.assert_array_equal(va.total, vb.total)


def _random_prism_scenario(seed: int, margin: float, clearance: bool) -> Scenario:
    """The default map with random convex, concave and holed prisms between its cylinders."""
    sc = default_scenario(10)
    rng = np.random.default_rng(seed)
    fps, base, height = [], [], []
    for _ in range(25):
        cx, cy = rng.uniform(40, 360), rng.uniform(40, 300)
        n = int(rng.integers(3, 9))
        ang = (np.arange(n) + rng.uniform(0, 0.8, n)) * 2 * np.pi / n
        rad = rng.uniform(5, 25, n)
        ring = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=1)
        fp = [ring]
        if rng.random() < 0.3:
            fp.append(np.stack([cx + 2 * np.cos(ang[:3]), cy + 2 * np.sin(ang[:3])], axis=1))
        if rng.random() < 0.2:
            fp[0] = np.concatenate([ring[:2], ring[1:]])  # a repeated vertex
        fps.append(fp)
        ground = float(sc.terrain.height_at(cx, cy))
        base.append(ground + rng.uniform(-50, 150))
        height.append(rng.uniform(10, 300))
    pr = Prisms.from_footprints(fps, base, height)
    safety = SafetyParams(obstacle_margin=margin, ground_clearance=90.0 if clearance else None)
    out = replace(sc, safety=safety, mode="flight")
    object.__setattr__(out, "prisms", pr)  # start and goal may be inside a random prism
    return out


@pytest.mark.skipif(numba_module("_cost_numba") is None, reason="numba not importable")
@pytest.mark.parametrize(("seed", "margin", "clearance"), [(1, 0.0, False), (2, 4.0, False), (3, 2.0, True)])
def test_backends_agree_with_prisms(seed: int, margin: float, clearance: bool) -> None:
    sc = _random_prism_scenario(seed, margin, clearance)
    w = _random_paths(sc, 1000, seed=seed)
    _assert_backends_agree(sc, w)
    res = evaluate_paths(sc, w)
    assert 0 < res.feasible.sum() < len(res)
    a = path_violation(sc, w, backend="numpy")
    b = path_violation(sc, w, backend="numba")
    for term in ("keep_out", "below", "above"):
        np.testing.assert_allclose(getattr(a, term), getattr(b, term), rtol=1e-12, atol=0, err_msg=term)
    assert np.array_equal(a.total == 0.0, res.feasible)


def test_violation_and_worst_name_the_prism() -> None:
    pr = Prisms.from_footprints([SQUARE], base=100.0, height=100.0, names=["hangar"])
    sc = _scenario(pr, margin=2.0)
    object.__setattr__(sc, "mode", "flight")
    w = np.array([[[50.0, 50.0, 150.0]]])  # the waypoint at the centre of the square: 10 + pad 3 deep
    for backend in BACKENDS:
        v = path_violation(sc, w, backend=backend)  # type: ignore[arg-type]
        assert v.keep_out[0] == pytest.approx(2 * 13.0, abs=1e-6)  # both legs reach the centre
    pts = np.concatenate([sc.start[None], w[0], sc.goal[None]])
    worst = worst_violation(sc, pts)
    assert worst is not None and worst.constraint == "keep_out_prism"
    msg = worst.message(sc)
    assert "hangar" in msg and "\n" not in msg
    # the depth agrees with the geometry's
    absolute = geometry.absolute(sc.terrain, pts)
    depth = geometry.segments_prism_depth(sc.keep_out_prisms(), absolute[:-1], absolute[1:])
    assert worst.amount == pytest.approx(float(depth.max()))


def test_feasibility_rules_rank_by_the_prisms_depth() -> None:
    from uavplan.problem import PathProblem, cost_bound

    sc = _random_prism_scenario(4, 3.0, False)
    pb = PathProblem(sc)
    assert pb.ranks_by_violation and pb.infeasible_from == cost_bound(sc)
    x = pb.sample_initial(2000, np.random.default_rng(8))
    f = pb.evaluate(x)
    ev = pb.evaluate_paths(x)
    feasible = ev.cost.feasible
    assert feasible.any() and (~feasible).any()
    assert f[feasible].max() < pb.infeasible_from <= f[~feasible].min()
    v = path_violation(sc, ev.waypoints[~feasible], check=False)
    np.testing.assert_allclose(f[~feasible] - pb.infeasible_from, v.total, rtol=1e-6, atol=1e-6)
    # some infeasible paths are infeasible only by the prisms: the cylinders alone would pass them
    no_prisms = replace(sc, prisms=Prisms.empty())
    only_prisms = ~feasible & evaluate_paths(no_prisms, ev.waypoints, check=False).feasible
    assert only_prisms.any() and np.all(v.keep_out[only_prisms[~feasible]] > 0.0)
