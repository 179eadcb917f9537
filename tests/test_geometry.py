"""geometry.py against independent oracles, and the numba kernels' copies against geometry."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uavplan import geometry
from uavplan._optional import numba_module
from uavplan.geometry import Cylinders
from uavplan.world.terrain import Terrain

numba_cost: Any = numba_module("_cost_numba")


def _random_dem(rng: np.random.Generator, width: int = 23, height: int = 17) -> Terrain:
    return Terrain(rng.uniform(0.0, 50.0, (height, width)), source="random")


def _random_segments(rng: np.random.Generator, terrain: Terrain, count: int) -> tuple[np.ndarray, np.ndarray]:
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range

    def points() -> np.ndarray:
        return np.stack([rng.uniform(x0, x1, count), rng.uniform(y0, y1, count), rng.uniform(60, 120, count)], axis=1)

    a, b = points(), points()
    b[: count // 8, :2] = a[: count // 8, :2]  # vertical segments
    b[count // 8 : count // 4, 0] = a[count // 8 : count // 4, 0]  # along y only
    b[count // 4 : count // 4 + 5, 1] = a[count // 4 : count // 4 + 5, 1]  # along x only
    a[-5:, :2] = np.floor(a[-5:, :2]) + 0.5  # starting on a cell edge (cell units) or corner
    return a, b


def _oracle_profile(terrain: Terrain, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Clip the segment to every cell's square (Liang–Barsky); the extremes over the pieces of positive
    length and at both ends (each end in the cell the look-up gives it)."""
    ends = np.stack([a, b])
    h = geometry.above_ground(terrain, ends)
    low, high = float(h.min()), float(h.max())
    ga = np.array(terrain.cell_coordinates(a[0], a[1]))
    gb = np.array(terrain.cell_coordinates(b[0], b[1]))
    d = gb - ga
    for row in range(terrain.height):
        for col in range(terrain.width):
            t0, t1 = 0.0, 1.0
            for k, (lo, hi) in enumerate(((col, col + 1), (row, row + 1))):
                if d[k] == 0.0:
                    if not lo <= ga[k] < hi:
                        t0, t1 = 1.0, 0.0
                    continue
                ta, tb = (lo - ga[k]) / d[k], (hi - ga[k]) / d[k]
                t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
            if t0 > t1 or (t0 == t1 and not (d == 0.0).all()):
                continue
            za, zb = a[2] + t0 * (b[2] - a[2]), a[2] + t1 * (b[2] - a[2])
            ground = terrain.elevation[row, col]
            low, high = min(low, min(za, zb) - ground), max(high, max(za, zb) - ground)
    return low, high


@pytest.mark.parametrize("metric", [False, True])
def test_ground_profile_is_exact_over_every_cell_the_segment_crosses(metric: bool) -> None:
    rng = np.random.default_rng(5)
    terrain = _random_dem(rng)
    if metric:
        terrain = terrain.as_metric(2.5)
    a, b = _random_segments(rng, terrain, 80)
    low, high = geometry.segment_ground_profile(terrain, a, b)
    for i in range(a.shape[0]):
        want_low, want_high = _oracle_profile(terrain, a[i], b[i])
        assert low[i] == pytest.approx(want_low, abs=1e-9)
        assert high[i] == pytest.approx(want_high, abs=1e-9)
    # at least as low as any point sample, and exact at the ends
    t = np.linspace(0.0, 1.0, 401)
    pts = a[:, None, :] + t[:, None] * (b - a)[:, None, :]
    sampled = geometry.above_ground(terrain, pts)
    assert np.all(low <= sampled.min(axis=1) + 1e-9) and np.all(high >= sampled.max(axis=1) - 1e-9)


def test_ground_profile_of_a_polyline_and_degenerate_input() -> None:
    terrain = Terrain(np.zeros((5, 5)))
    bump = Terrain(np.where(np.arange(5)[None, :] == 2, 40.0, 0.0) * np.ones((5, 1)))
    line = np.array([[1.0, 1.0, 100.0], [5.0, 1.0, 100.0]])
    assert geometry.polyline_ground_profile(terrain, line) == (100.0, 100.0)
    # a one-cell ridge between two waypoints that both clear it: seen only by the traversal
    assert geometry.polyline_ground_profile(bump, line) == (60.0, 100.0)
    assert geometry.segment_ground_profile(terrain, np.empty((0, 3)), np.empty((0, 3)))[0].shape == (0,)


@pytest.mark.skipif(numba_cost is None, reason="numba not importable")
@pytest.mark.parametrize("metric", [False, True])
def test_numba_ground_profile_equals_geometry_bit_for_bit(metric: bool) -> None:
    rng = np.random.default_rng(11)
    terrain = _random_dem(rng, 40, 31)
    if metric:
        terrain = terrain.as_metric(5.0)
    a, b = _random_segments(rng, terrain, 400)
    low, high = geometry.segment_ground_profile(terrain, a, b)
    for i in range(a.shape[0]):
        got = numba_cost.segment_ground_profile(terrain.elevation, *a[i], *b[i], terrain.cell, terrain.cell_shift)
        assert got == (low[i], high[i])


def _oracle_segment_hits(cyl: Cylinders, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sample each segment densely: hit where a sample lies in a solid (misses only grazing contacts)."""
    t = np.linspace(0.0, 1.0, 1001)
    pts = a[:, None, :] + t[:, None] * (b - a)[:, None, :]
    return np.asarray(geometry.inside_cylinders(cyl, pts[..., 0], pts[..., 1], pts[..., 2]).any(axis=(1, 2)))


def test_segment_cylinder_intersection_agrees_with_sampling() -> None:
    rng = np.random.default_rng(2)
    cyl = Cylinders.from_rows([(50, 50, 20, 15, 40), (80, 30, 0, 10, 100), (20, 80, 50, 20, 5)])
    a = rng.uniform([0, 0, 0], [100, 100, 120], (1500, 3))
    b = rng.uniform([0, 0, 0], [100, 100, 120], (1500, 3))
    b[:300] = a[:300] + rng.normal(0, 3, (300, 3))  # short segments, some inside
    b[300:400, 2] = a[300:400, 2]  # level segments
    hit = geometry.segments_hit_cylinders(cyl, a, b)
    sampled = _oracle_segment_hits(cyl, a, b)
    assert np.all(hit[sampled])  # sampling finds no hit the exact test misses
    assert np.mean(hit != sampled) < 0.01  # and misses only a few grazing ones
    assert 0.1 < hit.mean() < 0.9


def test_cylinder_clearance_and_membership() -> None:
    cyl = Cylinders.from_rows([(0, 0, 10, 5, 20)])
    pts = np.array([[0, 0, 20], [8, 0, 20], [0, 0, 35], [8, 0, 34], [0, 0, 5], [4, 0, 29]], dtype=float)
    d = geometry.cylinder_clearance(pts, cyl)[:, 0]
    np.testing.assert_allclose(d, [-5.0, 3.0, 5.0, 5.0, 5.0, -1.0])
    inside = geometry.inside_cylinders(cyl, pts[:, 0], pts[:, 1], pts[:, 2])[:, 0]
    assert inside.tolist() == [True, False, False, False, False, True]
    grown = cyl.inflated(3.0, 2.0)
    assert (grown.radius[0], grown.base[0], grown.top[0]) == (8.0, 8.0, 32.0)
    assert cyl.inflated(0.0) is cyl
    assert geometry.first_cylinder_holding(grown, 8.0, 0.0, 31.0) == 0
    assert geometry.cylinder_clearance(pts, Cylinders.from_rows([])).shape == (6, 0)


def test_absolute_and_above_ground_are_inverse() -> None:
    rng = np.random.default_rng(3)
    terrain = _random_dem(rng)
    pts = np.stack([rng.uniform(1, 23, 50), rng.uniform(1, 17, 50), rng.uniform(0, 100, 50)], axis=1)
    np.testing.assert_allclose(geometry.above_ground(terrain, geometry.absolute(terrain, pts)), pts[:, 2])


@pytest.mark.skipif(numba_cost is None, reason="numba not importable")
def test_numba_pyramid_check_decides_as_the_exact_profile() -> None:
    from uavplan.spatial_index import terrain_pyramid

    rng = np.random.default_rng(12)
    terrain = Terrain(rng.uniform(0.0, 30.0, (120, 150)) + np.linspace(0, 80, 150), source="rough")
    pyr, meta = terrain_pyramid(terrain)
    a, b = _random_segments(rng, terrain, 3000)
    low, high = geometry.segment_ground_profile(terrain, a, b)
    lo_req = np.asarray(rng.uniform(-40.0, 60.0, a.shape[0]))
    hi_req = np.where(rng.random(a.shape[0]) < 0.5, np.inf, rng.uniform(60.0, 140.0, a.shape[0]))
    lo_req[:50] = low[:50]  # exactly at the bound: still clear
    want = (low >= lo_req) & (high <= hi_req)
    got = np.array(
        [
            numba_cost.segment_clear_pyramid(
                terrain.elevation, pyr, meta, *a[i], *b[i], terrain.cell, terrain.cell_shift, lo_req[i], hi_req[i]
            )
            for i in range(a.shape[0])
        ]
    )
    np.testing.assert_array_equal(got, want)
    assert 0.2 < want.mean() < 0.8


@pytest.mark.parametrize("seed", [0, 1])
def test_cylinder_depth_is_the_deepest_point_in_closed_form(seed: int) -> None:
    """A segment's depth into a solid cylinder is that of its deepest point: never beaten by 20,001 samples along
    it, within 1e-6 of their best (the samples' spacing bounds the gap), at least the old 40-step golden-section
    search's (``geometry._deepest``) less rounding; vertical, level and zero-length segments included; the numba
    kernel gives the same numbers bit for bit."""
    rng = np.random.default_rng(seed)
    k, m = 30, 600
    rows = np.stack(
        [
            rng.uniform(0, 100, k),
            rng.uniform(0, 100, k),
            rng.uniform(0, 50, k),
            rng.uniform(1, 15, k),
            rng.uniform(5, 100, k),
        ],
        axis=1,
    )
    cyl = Cylinders.from_rows(rows)
    p0 = np.column_stack([rng.uniform(-20, 120, (m, 2)), rng.uniform(0, 160, m)])
    p1 = np.column_stack([rng.uniform(-20, 120, (m, 2)), rng.uniform(0, 160, m)])
    p1[:60, :2] = p0[:60, :2]  # vertical
    p1[60:120, 2] = p0[60:120, 2]  # level
    p1[120:130] = p0[120:130]  # a point
    depth = geometry.segments_solid_depth(cyl, p0, p1)
    hit = depth > 0
    assert np.array_equal(hit.any(axis=1), geometry.segments_hit_cylinders(cyl, p0, p1)) and hit.sum() > 100
    t = np.linspace(0.0, 1.0, 20_001)
    rows_hit, cols_hit = np.nonzero(hit)
    for i, j in zip(rows_hit[::7], cols_hit[::7], strict=True):
        pts = p0[i] + t[:, None] * (p1[i] - p0[i])
        radial = cyl.radius[j] - np.hypot(pts[:, 0] - cyl.cx[j], pts[:, 1] - cyl.cy[j])
        sampled = np.minimum(radial, np.minimum(pts[:, 2] - cyl.base[j], cyl.top[j] - pts[:, 2])).max()
        step = float(np.linalg.norm(p1[i] - p0[i])) / 20_000
        assert sampled <= depth[i, j] + 1e-12
        assert depth[i, j] <= max(sampled, geometry.DEPTH_FLOOR) + 2.0 * step + 1e-12
    # against the golden-section search over the same band interval
    a, s = p0[:, None, :], (p1 - p0)[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(s[..., 2] == 0, 0.0, (cyl.base - a[..., 2]) / s[..., 2])
        tb = np.where(s[..., 2] == 0, 1.0, (cyl.top - a[..., 2]) / s[..., 2])
    lo = np.where(hit, np.maximum(0.0, np.minimum(ta, tb)), 0.0)
    hi = np.where(hit, np.minimum(1.0, np.maximum(ta, tb)), 0.0)

    def point_depth(tt: np.ndarray) -> np.ndarray:
        radial = cyl.radius - np.hypot(a[..., 0] + tt * s[..., 0] - cyl.cx, a[..., 1] + tt * s[..., 1] - cyl.cy)
        z = a[..., 2] + tt * s[..., 2]
        return np.minimum(radial, np.minimum(z - cyl.base, cyl.top - z))

    golden = np.maximum(geometry._deepest(point_depth, lo, hi), geometry.DEPTH_FLOOR)
    assert np.all(depth[hit] >= golden[hit] - 1e-12)
    kernel = numba_module("_cost_numba")
    if kernel is None:
        pytest.skip("numba not importable")
    for i in range(0, m, 5):
        d = p1[i] - p0[i]
        got = [
            kernel.solid_depth(*p0[i], *d, cyl.cx[j], cyl.cy[j], cyl.base[j], cyl.top[j], cyl.radius[j], 1e-9)
            for j in range(k)
        ]
        assert got == depth[i].tolist()
