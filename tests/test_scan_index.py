"""The cost kernels' grids listed by top (issue 23): the same candidates as the grid listed by id, and the cost and
violation kernels on them equal to brute force, for cylinders and prisms."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import _index_numba, spatial_index
from uavplan.cost import evaluate_paths, path_violation
from uavplan.geometry import Cylinders, Prisms
from uavplan.scenario import SafetyParams, Scenario
from uavplan.world.terrain import Terrain

W, H = 300, 240
TERRAIN = Terrain(
    30.0 + 20.0 * np.sin(np.arange(W)[None, :] / 23.0) * np.cos(np.arange(H)[:, None] / 17.0), source="hills"
)


def _rows(k: int, rng: np.random.Generator) -> np.ndarray:
    cx, cy = rng.uniform(0.0, W, k), rng.uniform(0.0, H, k)
    base = TERRAIN.height_at(np.clip(cx, 1, W), np.clip(cy, 1, H), check=False) - rng.uniform(0.0, 5.0, k)
    height = np.where(np.arange(k) % 9 == 1, rng.uniform(5.0, 160.0, k), rng.uniform(2.0, 25.0, k))
    height[::50] = 30.0  # equal tops: ties keep ascending ids
    radius = rng.uniform(0.5, 4.0, k)
    radius[:2] = 60.0  # over many cells, low
    height[:2] = 5.0
    return np.stack([cx, cy, base, radius, height], axis=1)


def _prisms(p: int, rng: np.random.Generator) -> Prisms:
    corner = rng.uniform([0.0, 0.0], [W - 6.0, H - 6.0], (p, 2))
    size = rng.uniform(1.0, 6.0, (p, 2))
    squares = [
        [np.array([c, c + s * (1.0, 0.0), c + s, c + s * (0.0, 1.0)])] for c, s in zip(corner, size, strict=True)
    ]
    base = TERRAIN.height_at(corner[:, 0] + 1.0, corner[:, 1] + 1.0, check=False) - 2.0
    height = np.where(np.arange(p) % 9 == 4, rng.uniform(5.0, 160.0, p), rng.uniform(2.0, 25.0, p))
    return Prisms.from_footprints(squares, base, height, pad=rng.uniform(0.0, 1.0, p))


def _scenario(rows: np.ndarray, prisms: Prisms, margin: float) -> Scenario:
    sc = Scenario(
        name="scan",
        terrain=TERRAIN,
        start=np.array([3.0, 3.0, 120.0]),
        goal=np.array([W - 3.0, H - 3.0, 120.0]),
        altitude=(0.0, 250.0),
        safety=SafetyParams(obstacle_margin=margin, ground_clearance=5.0 if margin else None),
    )
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(rows))
    object.__setattr__(sc, "prisms", prisms)
    return sc


def test_by_top_lists_the_same_obstacles_by_top_and_finds_the_same_candidates() -> None:
    rng = np.random.default_rng(2)
    rows = _rows(3000, rng)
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
    sc = _scenario(_rows(k, rng) if k else np.zeros((0, 5)), _prisms(p, rng) if p else Prisms.empty(), margin)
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
