"""Dense maps (issue 23): the checks after the search (the flight path's obstacle figures, the per-point nearest
obstacle, the worst breach) found on the spatial indexes equal the whole (points x obstacles) tables; the cost
kernels' grids listed by top give the same candidates, and the same cost and violation as brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from dense_helpers import dense_scenario

from uavplan import _index_numba, geometry, spatial_index
from uavplan.cost import evaluate_paths, path_violation, worst_violation
from uavplan.geometry import Cylinders, Prisms
from uavplan.scenario import Scenario
from uavplan.trajectory import curve_safety, nearest_obstacle, obstacle_clearance
from uavplan.world.terrain import Terrain

W, H = 400, 320


def _terrain() -> Terrain:
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    return Terrain(40.0 + 25.0 * np.sin(x / 29.0) * np.cos(y / 21.0), source="hills")


TERRAIN = _terrain()


def _cylinders(k: int, rng: np.random.Generator) -> np.ndarray:
    cx, cy = rng.uniform(0.0, W, k), rng.uniform(0.0, H, k)
    base = TERRAIN.height_at(np.clip(cx, 1, W), np.clip(cy, 1, H), check=False) - rng.uniform(0.0, 3.0, k)
    height = rng.uniform(3.0, 40.0, k)
    height[:: max(1, k // 10)] = rng.uniform(60.0, 150.0, height[:: max(1, k // 10)].shape)  # a few towers
    rows = np.stack([cx, cy, base, rng.uniform(0.5, 4.0, k), height], axis=1)
    rows[:2, 3] = (40.0, 25.0)  # two wide ones, over many grid cells
    return rows


def _prisms(p: int, rng: np.random.Generator) -> Prisms:
    corner = rng.uniform([0.0, 0.0], [W - 8.0, H - 8.0], (p, 2))
    size = rng.uniform(1.0, 8.0, (p, 2))
    squares = [
        [np.array([c, c + s * (1.0, 0.0), c + s, c + s * (0.0, 1.0)])] for c, s in zip(corner, size, strict=True)
    ]
    base = TERRAIN.height_at(corner[:, 0] + 1.0, corner[:, 1] + 1.0, check=False) - 2.0
    height = np.where(np.arange(p) % 10 == 3, rng.uniform(60.0, 150.0, p), rng.uniform(3.0, 40.0, p))
    return Prisms.from_footprints(squares, base, height, pad=rng.uniform(0.0, 1.5, p))


def _scenario(rows: np.ndarray, prisms: Prisms, margin: float, clearance: float | None = None) -> Scenario:
    return dense_scenario(
        rows, prisms, margin=margin, clearance=clearance, terrain=TERRAIN, corner=2.0, height=100.0,
        altitude=(0.0, 300.0), name="dense-checks",
    )  # fmt: skip


def _curves(rng: np.random.Generator, samples: int, inside: np.ndarray) -> list[np.ndarray]:
    """Lines across the map low (through the obstacles), near their tops and far above them, one through the point
    ``inside`` (an obstacle's), and a far point."""
    out = [inside + np.linspace(-30.0, 30.0, samples)[:, None] * rng.normal(size=3)]
    for low, high in ((30.0, 80.0), (70.0, 130.0), (250.0, 400.0)):
        for _ in range(2):
            a, b = rng.uniform([1.0, 1.0, low], [W, H, high], (2, 3))
            out.append(a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a))
    out.append(np.array([[W - 1.0, 1.0, 900.0]]))
    return out


def _whole_table(sc: Scenario, pts: np.ndarray) -> tuple[np.ndarray, float, int | None, bool, bool]:
    """The brute force: per-point least, least of all, its column, meets R + D, meets the keep-out solids."""
    table = obstacle_clearance(sc, pts)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    collides = bool(geometry.inside_cylinders(sc.keep_out_paper(), x, y, z).any())
    violates = bool(geometry.inside_cylinders(sc.keep_out(), x, y, z).any())
    if sc.prisms.count:
        a, b = (pts, pts) if pts.shape[0] == 1 else (pts[:-1], pts[1:])
        collides = collides or bool(geometry.segments_hit_prisms(sc.keep_out_prisms_paper(), a, b).any())
        violates = violates or bool(geometry.segments_hit_prisms(sc.keep_out_prisms(), a, b).any())
    if table.shape[1] == 0:
        return np.full(pts.shape[0], np.inf), math.inf, None, collides, violates
    return table.min(axis=1), float(table.min()), int(np.argmin(table.min(axis=0))), collides, violates


@pytest.mark.parametrize(
    ("cylinders", "prisms", "margin", "samples"),
    [
        (10, 0, 0.0, 700),
        (200, 0, 3.0, 700),
        (2000, 0, 0.0, 700),
        (10_000, 0, 3.0, 400),
        (0, 10, 3.0, 500),
        (0, 300, 0.0, 500),
        (0, 3000, 3.0, 300),
        (0, 10_000, 0.0, 120),
        (1500, 1500, 2.0, 300),
    ],
)
def test_flight_checks_on_the_index_equal_the_whole_tables(
    cylinders: int, prisms: int, margin: float, samples: int
) -> None:
    rng = np.random.default_rng(cylinders * 7 + prisms)
    rows = _cylinders(cylinders, rng) if cylinders else np.zeros((0, 5))
    sc = _scenario(rows, _prisms(prisms, rng) if prisms else Prisms.empty(), margin)
    assert spatial_index.cost_index(sc).enabled == (cylinders > spatial_index.BRUTE_FORCE_MAX)
    assert spatial_index.prism_index(sc).enabled == (prisms > spatial_index.BRUTE_FORCE_MAX)
    verdicts = []
    if cylinders:
        inside = rows[2, :3] + (0.0, 0.0, 0.5 * rows[2, 4])
    else:
        box = sc.prisms.bounds()[2]
        inside = np.array([0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3]), sc.prisms.base[2] + 1.0])
    for pts in _curves(rng, samples, inside):
        per_point, least, nearest, collides, violates = _whole_table(sc, pts)
        got_each, got_least, got_nearest = nearest_obstacle(sc, pts)
        np.testing.assert_array_equal(got_each, per_point)
        assert (got_least, got_nearest) == (least, nearest)
        safety = curve_safety(sc, pts)
        assert (safety.min_obstacle_clearance, safety.nearest_obstacle) == (least, nearest)
        assert (safety.collides, safety.violates_margin) == (collides, violates)
        verdicts.append(violates)
    assert any(verdicts) and not all(verdicts)  # curves through obstacles and clear of them


def test_nearest_ties_go_to_the_lowest_id() -> None:
    """Two equal cylinders side by side and a point straight above between them: the whole table's argmin."""
    rows = np.array([[50.0 + 30.0 * (i % 10), 50.0 + 30.0 * (i // 10), 40.0, 2.0, 20.0] for i in range(40)])
    rows[[7, 23]] = [[100.0, 100.0, 40.0, 2.0, 20.0], [104.0, 100.0, 40.0, 2.0, 20.0]]
    sc = _scenario(rows, Prisms.empty(), 0.0)
    pts = np.array([[102.0, 100.0, 90.0], [300.0, 250.0, 90.0]])
    per_point, least, nearest, _, _ = _whole_table(sc, pts)
    assert nearest == 7
    got = nearest_obstacle(sc, pts)
    np.testing.assert_array_equal(got[0], per_point)
    assert got[1:] == (least, 7)
    assert curve_safety(sc, pts).nearest_obstacle == 7


@pytest.mark.parametrize("count", [10, 500, 10_000])
def test_boxes_near_on_the_index_equals_the_box_test(count: int) -> None:
    rng = np.random.default_rng(count)
    rows = _cylinders(count, rng)
    sc = _scenario(rows, Prisms.empty(), 2.0)
    k = sc.keep_out()
    boxes = spatial_index.cylinder_solid_boxes(k.cx, k.cy, k.radius, k.base, k.top)
    index = spatial_index.cost_index(sc)
    for _ in range(60):
        a, b = rng.uniform([-20.0, -20.0, 0.0], [W + 20.0, H + 20.0, 200.0], (2, 3))
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        lo[:2] = hi[:2] - rng.uniform(0.0, 40.0, 2)  # boxes from a point to a few cells
        reach = float(rng.choice([0.0, 1.0, 15.0, 120.0]))
        got = spatial_index.boxes_near(boxes, lo, hi, reach, index)
        gap = np.maximum(np.maximum(boxes[:, :3] - hi, lo - boxes[:, 3:]), 0.0)
        distance = np.sqrt((gap**2).sum(axis=1))
        assert set(np.flatnonzero(distance <= reach)) <= set(got.tolist())
        assert set(got.tolist()) <= set(np.flatnonzero(distance <= reach + 1e-6))
        np.testing.assert_array_equal(got, spatial_index.boxes_near(boxes, lo, hi, reach))  # the same without it
        assert np.all(np.diff(got) > 0)


def test_worst_violation_on_the_index_equals_brute_force(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(3)
    sc = _scenario(_cylinders(5000, rng), Prisms.empty(), 2.0)
    found = []
    for _ in range(12):
        rel = np.column_stack([rng.uniform(1.0, W, 8), rng.uniform(1.0, H, 8), rng.uniform(5.0, 60.0, 8)])
        rel[0], rel[-1] = sc.start, sc.goal
        fast = worst_violation(sc, rel)
        monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 10**9)
        slow = worst_violation(sc, rel)
        monkeypatch.undo()
        # and against the whole (segments x solids) depth table
        pts = geometry.absolute(sc.terrain, rel)
        depth = geometry.segments_solid_depth(sc.keep_out(), pts[:-1], pts[1:])
        assert fast == slow
        if depth.max() > 0.0 and fast is not None and fast.constraint == "keep_out":
            seg, k = np.unravel_index(int(np.argmax(depth)), depth.shape)
            assert (fast.amount, fast.index) == (float(depth[seg, k]), int(k))
            found.append(fast.index)
    assert found


# ----------------------------------------------------------------------------------------------
# the cost kernels' grids listed by top


def test_by_top_lists_the_same_obstacles_by_top_and_finds_the_same_candidates() -> None:
    rng = np.random.default_rng(2)
    rows = _cylinders(3000, rng)
    rows[::50, 4] = 30.0  # equal heights on one base: ties keep ascending ids
    rows[::50, 2] = 40.0
    sc = _scenario(rows, Prisms.empty(), 0.0)
    idx = spatial_index.cost_index(sc)
    top = spatial_index.by_top(idx)
    assert idx.header[9] == 0.0 and top.header[9] == 1.0
    np.testing.assert_array_equal(top.start, idx.start)
    ncell = idx.start.shape[0] - 1
    for c in range(ncell):
        a, b = idx.start[c], idx.start[c + 1]
        assert sorted(top.items[a:b].tolist()) == idx.items[a:b].tolist()
        tops = top.zband[ncell + a : ncell + b, 1]
        assert np.all(np.diff(tops) <= 0.0)  # highest first
        ties = np.flatnonzero(np.diff(tops) == 0.0)
        assert np.all(top.items[a:b][ties] < top.items[a:b][ties + 1])  # ties by id
        np.testing.assert_array_equal(top.zband[ncell + a : ncell + b], idx.zband[ncell + idx_order(idx, top, a, b)])
    assert spatial_index.by_top(spatial_index.empty_index()) is spatial_index.empty_index()
    # The walk: the same set of candidates for every segment, levels above, among and under the obstacles.
    n = 2000
    p0 = np.stack([rng.uniform(0, W, n), rng.uniform(0, H, n), rng.uniform(0, 250, n)], axis=1)
    p1 = np.stack([rng.uniform(0, W, n), rng.uniform(0, H, n), rng.uniform(0, 250, n)], axis=1)
    p1[:300, 2] = p0[:300, 2]
    stamp = np.full(rows.shape[0], -1, dtype=np.int64)
    cand = np.empty(rows.shape[0], dtype=np.int64)
    listed = 0
    for i in range(n):
        k = _index_numba.segment_candidates(*idx.kernel_args(), *p0[i], *p1[i], stamp, 2 * i, cand)
        want = sorted(cand[:k].tolist())
        k = _index_numba.segment_candidates(*top.kernel_args(), *p0[i], *p1[i], stamp, 2 * i + 1, cand)
        assert sorted(cand[:k].tolist()) == want
        listed += len(want)
    assert listed > n


def idx_order(idx: spatial_index.GridIndex, top: spatial_index.GridIndex, a: int, b: int) -> np.ndarray:
    """Where each listing of ``top`` in [a, b) sits in ``idx``'s listing of the same cell."""
    where = {int(o): a + j for j, o in enumerate(idx.items[a:b])}
    return np.array([where[int(o)] for o in top.items[a:b]], dtype=np.int64)


@pytest.mark.parametrize(("k", "p", "margin"), [(40, 0, 0.0), (5000, 0, 4.0), (0, 3000, 0.0), (1000, 1000, 4.0)])
def test_cost_and_violation_on_the_scan_grids_equal_brute_force(k: int, p: int, margin: float) -> None:
    rng = np.random.default_rng(k + p)
    rows = _cylinders(k, rng) if k else np.zeros((0, 5))
    sc = _scenario(rows, _prisms(p, rng) if p else Prisms.empty(), margin, 5.0 if margin else None)
    assert spatial_index.cost_scan_index(sc).enabled == (k > spatial_index.BRUTE_FORCE_MAX)
    assert spatial_index.prism_scan_index(sc).enabled == (p > spatial_index.BRUTE_FORCE_MAX)
    m = 3000
    w = np.stack([rng.uniform(1, W, (m, 6)), rng.uniform(1, H, (m, 6)), rng.uniform(0.0, 250.0, (m, 6))], axis=2)
    near = np.linspace(3.0, W - 3.0, 6)[None, :] + rng.normal(0.0, 4.0, (m // 2, 6))
    w[: m // 2, :, 0] = np.clip(near, 1.0, W)
    w[: m // 2, :, 1] = np.clip(near * (H / W), 1.0, H)
    w[: m // 4, :, 2] = rng.uniform(20.0, 45.0, (m // 4, 6))
    w[m // 4 : m // 2, :, 2] = 130.0  # level paths over the low obstacles: the early stop
    a = evaluate_paths(sc, w, backend="numba", check=False, index="none")
    b = evaluate_paths(sc, w, backend="numba", check=False)
    for name in ("total", "length", "threat", "altitude", "smoothness"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert np.isfinite(b.total).any() and not np.isfinite(b.total).all()
    assert (b.threat[np.isfinite(b.threat)] > 0.0).any()
    va = path_violation(sc, w, backend="numba", check=False, index="none")
    vb = path_violation(sc, w, backend="numba", check=False)
    for name in ("keep_out", "below", "above"):
        np.testing.assert_array_equal(getattr(vb, name), getattr(va, name), err_msg=name)


def test_the_cost_models_solids_follow_the_scenarios_obstacles() -> None:
    """The kernels' obstacle rows are kept per scenario: swapping its obstacles or prisms rebuilds them."""
    rng = np.random.default_rng(9)
    sc = _scenario(np.zeros((0, 5)), Prisms.empty(), 0.0)
    w = np.array([[[W / 2, H / 2, 60.0]]])
    clear = evaluate_paths(sc, w, check=False).total[0]
    blocker = np.array([[W / 2, H / 2, 0.0, 10.0, 400.0]])
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(blocker))
    assert math.isfinite(clear) and not math.isfinite(evaluate_paths(sc, w, check=False).total[0])
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(np.zeros((0, 5))))
    assert evaluate_paths(sc, w, check=False).total[0] == clear
    object.__setattr__(sc, "prisms", _prisms(200, rng))
    np.testing.assert_array_equal(
        evaluate_paths(sc, w, check=False).total, evaluate_paths(sc, w, check=False, index="none").total
    )
    fresh = _scenario(np.zeros((0, 5)), sc.prisms, 0.0)
    assert evaluate_paths(sc, w, check=False).total[0] == evaluate_paths(fresh, w, check=False).total[0]
