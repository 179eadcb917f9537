"""The numba repair with prisms (issue 23): the kernels give the numpy prism repair's waypoints bit for bit and draw
the same stream, with the spatial index and without it, on random maps of 10 to 10,000 prisms (convex, concave,
holed footprints, pads, with and without cylinders) and on waypoints whose lines run along footprint edges, through
vertices and tangent to the pads; a plan on a prism map is the same with either repair."""

from __future__ import annotations

import numpy as np
import pytest
from dense_helpers import TERRAIN, H, W, dense_scenario, random_rows
from test_prism_repair import _footprints

from uavplan import repair, spatial_index
from uavplan.encoding import path_kernels
from uavplan.geometry import Prisms
from uavplan.repair import infeasible_waypoints, repair_waypoints
from uavplan.scenario import Scenario

pytestmark = pytest.mark.skipif(path_kernels() is None, reason="numba not importable")


def _prisms(count: int, rng: np.random.Generator) -> Prisms:
    """``count`` random footprints (star-shaped and often concave, some holed, some with a repeated vertex, every
    fourth an axis-aligned box) standing on the ground, with pads 0-3 and a few tall ones; smaller on denser maps."""
    scale = float(np.clip(np.sqrt(W * H / count) / 25.0, 0.08, 1.0))
    centres = np.stack([rng.uniform(5.0, W - 5.0, count), rng.uniform(5.0, H - 5.0, count)], axis=1)
    fps = [
        [scale * (ring - fp[0].mean(axis=0)) + c for ring in fp]  # holes move with their exterior
        for fp, c in zip(_footprints(rng, count, 0.0, 1.0), centres, strict=True)
    ]
    base = TERRAIN.height_at(np.clip(centres[:, 0], 1, W), np.clip(centres[:, 1], 1, H), check=False) - 5.0
    height = np.where(rng.random(count) < 0.1, rng.uniform(150.0, 400.0, count), rng.uniform(10.0, 120.0, count))
    pad = np.where(rng.random(count) < 0.3, 0.0, rng.uniform(0.0, 3.0, count))
    return Prisms.from_footprints(fps, base, height, pad=pad)


def _waypoints(sc: Scenario, m: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 6, 3) waypoints: uniform ones, and ones whose x or y line runs through a vertex (along an axis-aligned
    edge), tangent to a vertex's pad disc, or at a vertex itself, at heights across the prisms' bands."""
    n = 6
    pr = sc.keep_out_prisms()
    w = np.stack([rng.uniform(1.0, W, (m, n)), rng.uniform(1.0, H, (m, n)), rng.uniform(0.0, 250.0, (m, n))], axis=2)
    pick = rng.integers(0, pr.vertices.shape[0], (m, n))
    owner = np.searchsorted(pr.ring_start, pick, side="right") - 1
    prism = np.searchsorted(pr.prism_ring, owner, side="right") - 1
    vx, vy = pr.vertices[pick, 0], pr.vertices[pick, 1]
    kind = rng.integers(0, 6, (m, n))
    shift = np.where(kind == 2, pr.pad[prism], np.where(kind == 3, -pr.pad[prism], 0.0))
    w[..., 1] = np.where(kind % 2 == 0, vy + shift, w[..., 1])  # x lines through (or tangent at) the vertex
    w[..., 0] = np.where(kind % 2 == 1, vx + shift, w[..., 0])  # y lines
    w[..., 0] = np.where(kind == 4, vx, w[..., 0])  # the vertex itself
    w[..., 0] = np.clip(w[..., 0], 1.0, W)
    w[..., 1] = np.clip(w[..., 1], 1.0, H)
    return w


def _agree(sc: Scenario, w: np.ndarray, operator: str, seed: int) -> None:
    """numba and numpy repairs give the same bits and use the same number of draws."""
    r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
    fast = repair_waypoints(sc, w, operator, r1)
    ref = repair_waypoints(sc, w, operator, r2, backend="numpy")
    np.testing.assert_array_equal(fast, ref)
    assert r1.random() == r2.random()


def _agree_everywhere(sc: Scenario, w: np.ndarray, seed: int) -> None:
    """:func:`_agree` for every operator, on the spatial index and by brute force."""
    for mode in ("auto", "none"):
        previous = spatial_index.set_index_mode(mode)
        try:
            for operator in ("x", "y", "z"):
                _agree(sc, w, operator, seed)
        finally:
            spatial_index.set_index_mode(previous)


@pytest.mark.parametrize("count", [10, 40, 300, 2_000, 10_000])
@pytest.mark.parametrize("cylinders", [0, 200])
def test_numba_repair_equals_the_numpy_prism_repair(count: int, cylinders: int) -> None:
    rng = np.random.default_rng(count + cylinders)
    rows = random_rows(cylinders, rng) if cylinders else None
    sc = dense_scenario(rows, _prisms(count, rng), margin=2.0)
    w = _waypoints(sc, 300 if count < 10_000 else 120, rng)
    bad = infeasible_waypoints(sc, w)
    assert 0.05 < bad.mean() < 0.95  # something to repair, and something left alone
    _agree_everywhere(sc, w, 17)


@pytest.mark.parametrize("heights", [(2.0, 25.0), (5.0, 150.0)])
def test_dense_cylinders_alone_are_unchanged(heights: tuple[float, float]) -> None:
    """The cylinders' kernels now skip a cell whose band the waypoint is above or below (the map's ground range, then
    its own ground): the same bits as the numpy repair on 3,000 low or mixed cylinders."""
    rng = np.random.default_rng(int(heights[1]))
    rows = random_rows(3_000, rng)
    rows[:, 4] = rng.uniform(*heights, rows.shape[0])
    sc = dense_scenario(rows, margin=1.0)
    w = _waypoints(dense_scenario(prisms=_prisms(50, rng)), 300, rng)
    assert infeasible_waypoints(sc, w).any()
    _agree_everywhere(sc, w, 23)


def test_the_index_is_used_and_lists_every_prism_a_line_meets() -> None:
    """On a dense map the per-band lists hold a small share of the prisms, yet every prism whose grown bbox spans
    a line is listed in that line's band (the kernel then measures it as the numpy repair does)."""
    rng = np.random.default_rng(4)
    sc = dense_scenario(prisms=_prisms(3_000, rng), margin=1.0)
    pr = sc.keep_out_prisms()
    b = pr.bounds()
    assert spatial_index.prism_index(sc).enabled
    for axis in (0, 1):
        meta, start, items = spatial_index.keep_out_prism_lines(sc, axis)
        assert meta[2] > 0 and np.diff(start).max() < pr.count / 4
        q = np.concatenate([rng.uniform(0.0, (W, H)[1 - axis], 400), b[:200, 1 - axis] - pr.pad[:200]])
        band = np.floor((q - meta[0]) / meta[1]).astype(np.int64)
        for qi, bi in zip(q, band, strict=True):
            spans = np.flatnonzero((qi >= b[:, 1 - axis] - pr.pad) & (qi <= b[:, 3 - axis] + pr.pad))
            listed = items[start[bi] : start[bi + 1]] if 0 <= bi < meta[2] else np.zeros(0, dtype=np.int64)
            assert np.isin(spans, listed).all()


def test_lift_falls_back_to_x_and_y_under_a_low_ceiling() -> None:
    """Tall prisms under a low flight ceiling leave no room above: z falls back to x or y, the same way."""
    rng = np.random.default_rng(8)
    sc = dense_scenario(random_rows(50, rng), _prisms(400, rng), margin=2.0)
    object.__setattr__(sc, "altitude", (0.0, 60.0))  # after validation, as the helper attaches the obstacles
    w = _waypoints(sc, 300, rng)
    w[..., 2] = rng.uniform(0.0, 60.0, w.shape[:2])
    fixed = repair_waypoints(sc, w, "z", np.random.default_rng(2))
    assert (fixed[..., :2] != w[..., :2]).any() and (fixed[..., 2] != w[..., 2]).any()
    _agree(sc, w, "z", 2)


def test_repaired_waypoints_leave_every_solid() -> None:
    """The numba moves keep the numpy repair's guarantee: a waypoint moved along x or y lands outside every
    keep-out solid (one left in place had no free length on its line)."""
    rng = np.random.default_rng(12)
    sc = dense_scenario(random_rows(100, rng), _prisms(300, rng), margin=2.0)
    w = _waypoints(sc, 300, rng)
    bad = infeasible_waypoints(sc, w)
    for axis, operator in enumerate("xy"):
        fixed = repair_waypoints(sc, w, operator, np.random.default_rng(5))
        moved = fixed[..., axis] != w[..., axis]
        assert moved.sum() > 0.5 * bad.sum()
        assert not (infeasible_waypoints(sc, fixed) & (moved | ~bad)).any()


@pytest.mark.timeout(240)  # alone on an empty numba cache it compiles every kernel of a plan (>60 s under load)
def test_a_plan_on_a_prism_map_is_the_same_with_either_repair(monkeypatch: pytest.MonkeyPatch) -> None:
    """ACOSRA_R repairs every iteration: the numba repair leaves its whole run (best path, cost) unchanged."""
    from uavplan.planner import plan_path

    rng = np.random.default_rng(21)
    sc = dense_scenario(random_rows(100, rng), _prisms(600, rng), margin=2.0)
    fast = plan_path(sc, "acosrar", pop_size=30, iterations=8, seed=3, smoothing="none", on_infeasible="return")
    monkeypatch.setattr(repair, "path_kernels", lambda: None)  # the repair's numpy operators; other kernels stay
    ref = plan_path(sc, "acosrar", pop_size=30, iterations=8, seed=3, smoothing="none", on_infeasible="return")
    np.testing.assert_array_equal(fast.points, ref.points)
    np.testing.assert_array_equal(fast.result.history, ref.result.history)
    assert fast.result.cost == ref.result.cost and fast.result.evaluations == ref.result.evaluations
