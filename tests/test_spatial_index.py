"""The spatial index (issue 23): the cost and the violation with and without it, bit for bit, on random maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from dense_helpers import (
    TERRAIN,
    H,
    W,
    assert_index_same,
    dense_paths,
    dense_scenario,
    random_rows,
)

from uavplan import spatial_index
from uavplan.cost import evaluate_paths
from uavplan.world.terrain import Terrain


@pytest.mark.parametrize("k", [10, 100, 1000, 10_000])
@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_index_matches_brute_force_on_random_maps(k: int, margin: float, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 0)  # the index even for 10 cylinders
    rng = np.random.default_rng(k + int(margin))
    sc = dense_scenario(random_rows(k, rng, huge=3), margin=margin, clearance=5.0 if margin else None)
    assert spatial_index.cost_index(sc).enabled
    w = dense_paths(400 if k < 10_000 else 120, rng)
    res = evaluate_paths(sc, w, backend="numba", check=False)
    # The comparison means something: finite threats (sums of many terms) and hits both occur.
    assert np.isfinite(res.total).any() and not np.isfinite(res.total).all()
    assert (res.threat[np.isfinite(res.threat)] > 0.0).any()
    assert_index_same(sc, w)


def test_obstacles_on_cell_borders_and_segments_along_grid_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Boxes ending exactly on grid lines, and segments running along grid lines and through grid corners."""
    monkeypatch.setattr(spatial_index, "choose_cell", lambda *args: 20.0)
    rng = np.random.default_rng(7)
    k = 400
    reach_extra = 1.0 + 10.0  # D + L: a box is centre ± (R + 11)
    radius = rng.choice([4.0, 9.0, 14.0], k)
    # Two corner cylinders fix the grid's extent (hence its lines); the others put box edges on those lines.
    corners = [[-5.0, -5.0, 0.0, 4.0, 100.0], [W + 5.0, H + 5.0, 0.0, 4.0, 100.0]]
    probe = dense_scenario(np.array(corners * 9))
    ox, oy, h = spatial_index.cost_index(probe).header[:3]
    cols = rng.integers(3, int(W / h) - 2, k)
    rows_ = rng.integers(3, int(H / h) - 2, k)
    cx = ox + cols * h - (radius + reach_extra) * rng.choice([-1.0, 1.0], k)
    cy = oy + rows_ * h - (radius + reach_extra) * rng.choice([-1.0, 1.0], k)
    height = rng.uniform(20.0, 140.0, k)
    rows = np.concatenate([corners, np.stack([cx, cy, np.zeros(k), radius, height], axis=1)])
    sc = dense_scenario(rows)
    np.testing.assert_array_equal(spatial_index.cost_index(sc).header[:3], [ox, oy, h])
    m = 300
    w = np.empty((m, 4, 3))
    line_x = ox + rng.integers(1, int(W / h), (m, 1)) * h
    line_y = oy + rng.integers(1, int(H / h), (m, 1)) * h
    # Alternate waypoints on a vertical and on a horizontal grid line; a third of the paths along one line.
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


def test_candidates_hold_every_obstacle_within_reach() -> None:
    """Every cylinder whose box of influence a segment meets inside the height band is listed for it."""
    from uavplan import _index_numba, geometry

    rng = np.random.default_rng(3)
    rows = random_rows(2000, rng, huge=5)
    sc = dense_scenario(rows)
    idx = spatial_index.cost_index(sc)
    reach = rows[:, 3] + sc.cost.uav_size + sc.cost.danger_distance
    top = rows[:, 2] + rows[:, 4]
    n_seg = 500
    p0 = np.stack([rng.uniform(0, W, n_seg), rng.uniform(0, H, n_seg), rng.uniform(0, 200, n_seg)], axis=1)
    p1 = np.stack([rng.uniform(0, W, n_seg), rng.uniform(0, H, n_seg), rng.uniform(0, 200, n_seg)], axis=1)
    p1[:100, 0] = p0[:100, 0]  # north-south lines
    p1[100:150, :2] = p0[100:150, :2]  # vertical lines
    s = p1 - p0
    in_band, d = geometry.segment_band_approach(
        *(p0[:, i, None] for i in range(3)), *(s[:, i, None] for i in range(3)), rows[:, 0], rows[:, 1], rows[:, 2], top
    )
    need = in_band & (d < reach)
    assert need.any(axis=1).mean() > 0.5
    stamp = np.full(rows.shape[0], -1, dtype=np.int64)
    cand = np.empty(rows.shape[0], dtype=np.int64)
    for i in range(n_seg):
        n = _index_numba.segment_candidates(*idx.kernel_args(), *p0[i], *p1[i], stamp, i, cand)
        listed = cand[:n].tolist()
        assert len(set(listed)) == n  # each listed once
        assert set(np.flatnonzero(need[i]).tolist()) <= set(listed)


def test_few_obstacles_or_none_keep_the_brute_force() -> None:
    rng = np.random.default_rng(5)
    few = dense_scenario(random_rows(spatial_index.BRUTE_FORCE_MAX, rng))
    assert not spatial_index.cost_index(few).enabled
    many = dense_scenario(random_rows(spatial_index.BRUTE_FORCE_MAX + 1, rng))
    assert spatial_index.cost_index(many).enabled
    assert spatial_index.cost_index(many) is spatial_index.cost_index(many)  # built once per scenario
    assert not spatial_index.cost_index(many, "none").enabled


def test_index_layout_and_memory() -> None:
    rng = np.random.default_rng(11)
    rows = random_rows(10_000, rng)
    sc = dense_scenario(rows)
    idx = spatial_index.cost_index(sc)
    ny, nx = idx.shape
    assert idx.start.shape == (nx * ny + 1,) and idx.start[-1] == idx.items.shape[0]
    assert idx.zband.shape == (nx * ny + idx.items.shape[0], 2)
    assert idx.nbytes == idx.header.nbytes + idx.start.nbytes + idx.items.nbytes + idx.zband.nbytes
    for c in rng.integers(0, nx * ny, 50).tolist():
        ids = idx.items[idx.start[c] : idx.start[c + 1]]
        assert np.all(np.diff(ids) > 0)  # ascending, each once
        if ids.size:  # the cell's band holds every listed cylinder's band, and so does each listing's own row
            assert idx.zband[c, 0] <= rows[ids, 2].min()
            assert idx.zband[c, 1] >= (rows[ids, 2] + rows[ids, 4]).max()
            own = nx * ny + np.arange(idx.start[c], idx.start[c + 1])
            assert np.all(idx.zband[own, 0] <= rows[ids, 2])
            assert np.all(idx.zband[own, 1] >= rows[ids, 2] + rows[ids, 4])
        else:
            assert math.isinf(idx.zband[c, 0]) and math.isinf(idx.zband[c, 1])


# ----------------------------------------------------------------------------------------------
# the terrain pyramid


def _rough(rng: np.random.Generator, rows: int, cols: int, cell: float | None) -> Terrain:
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    elev = 40.0 * np.sin(x / 31.0) * np.cos(y / 23.0) + rng.uniform(0.0, 8.0, (rows, cols)) + 0.1 * x
    if cell is None:
        return Terrain(elev, source="rough cells")
    return Terrain(elev, source="rough metric", cell_size_m=cell, metric=True)


@pytest.mark.parametrize(("cell", "shape"), [(None, (130, 170)), (5.0, (97, 131)), (1.0, (403, 517))])
def test_pyramid_check_decides_as_the_exact_profile(cell: float | None, shape: tuple[int, int]) -> None:
    """Same decisions as ``segment_ground_profile`` on random segments: cell-unit map, 5 m and 1 m metric DEMs."""
    from uavplan import _cost_numba, geometry

    rng = np.random.default_rng(int(cell or 0) + shape[0])
    terrain = _rough(rng, *shape, cell)
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    assert spatial_index.terrain_pyramid(terrain)[0] is pyr  # built once per terrain
    n = 3000
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    a = np.stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(30.0, 120.0, n)], axis=1)
    b = np.stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(30.0, 120.0, n)], axis=1)
    short = slice(0, n // 3)  # short segments, as the DWA and the smoothed path check
    b[short, :2] = np.clip(a[short, :2] + rng.normal(0.0, 6.0 * terrain.cell, (n // 3, 2)), [x0, y0], [x1, y1])
    b[n // 3 : n // 3 + 100, 0] = a[n // 3 : n // 3 + 100, 0]  # along y only
    b[n // 3 + 100 : n // 3 + 200, :2] = a[n // 3 + 100 : n // 3 + 200, :2]  # vertical
    a[-50:, :2] = np.floor(a[-50:, :2] / terrain.cell) * terrain.cell  # from a cell corner
    low, high = geometry.segment_ground_profile(terrain, a, b)
    # Bounds near the segment's own extremes, so that the decision is close: some exactly at them.
    lo_req = low + rng.normal(0.0, 3.0, n)
    lo_req[:200] = low[:200]
    lo_req[200:400] = -np.inf
    hi_req = np.where(rng.random(n) < 0.5, np.inf, high + rng.normal(0.0, 3.0, n))
    hi_req[400:500] = high[400:500]
    want = (low >= lo_req) & (high <= hi_req)
    got = np.array(
        [
            _cost_numba.segment_clear_pyramid(
                terrain.elevation, pyr, meta, *a[i], *b[i], terrain.cell, terrain.cell_shift, lo_req[i], hi_req[i]
            )
            for i in range(n)
        ]
    )
    np.testing.assert_array_equal(got, want)
    assert 0.2 < want.mean() < 0.8


@pytest.mark.parametrize(("cell", "shape"), [(None, (130, 170)), (5.0, (97, 131)), (1.0, (403, 517))])
def test_polyline_extremes_on_the_pyramid_equal_the_exact_walk(
    cell: float | None, shape: tuple[int, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The smoothed path's lowest and highest height above the ground, by branch and bound on the pyramid: the
    numbers of ``geometry.polyline_ground_profile`` (every cell walked), on curves, zigzags and grid-line runs."""
    from uavplan import _cost_numba, geometry, trajectory

    def no_walk(*args: object) -> None:
        raise AssertionError("the numpy walk answered")

    rng = np.random.default_rng(int(cell or 0) + shape[1])
    terrain = _rough(rng, *shape, cell)
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    step = terrain.cell
    for trial in range(60):
        m = int(rng.integers(2, 400))
        if trial % 3 == 0:  # a smooth curve of short pieces, as the flight path is sampled
            t = np.linspace(0.0, 1.0, m)
            xy = np.stack([x0 + (x1 - x0) * t, y0 + (y1 - y0) * (0.5 + 0.4 * np.sin(6.0 * t + trial))], axis=1)
        elif trial % 3 == 1:  # a zigzag of long segments
            xy = np.stack([rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)], axis=1)
        else:  # runs along grid lines, from cell corners (grid coordinate x / cell + shift - 1 a whole number)
            offset = terrain.cell_shift - 1.0
            xy = np.stack([rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)], axis=1)
            xy = (np.floor(xy / step + offset) - offset) * step
            xy[1::2, 0] = xy[:-1:2, 0]
        xy[:, 0], xy[:, 1] = np.clip(xy[:, 0], x0, x1), np.clip(xy[:, 1], y0, y1)
        z = terrain.height_at(xy[:, 0], xy[:, 1]) + rng.uniform(5.0, 60.0, m)
        if trial % 5 == 0:
            z[:] = z.mean()  # level flight: ties between segments
        pts = np.ascontiguousarray(np.column_stack([xy, z]))
        want = geometry.polyline_ground_profile(terrain, pts)
        got = _cost_numba.polyline_ground_extremes(terrain.elevation, pyr, meta, pts, terrain.cell, terrain.cell_shift)
        assert got == want
        with monkeypatch.context() as patch:  # the pyramid is built: the kernel answers
            patch.setattr(geometry, "polyline_ground_profile", no_walk)
            assert trajectory._ground_extremes(terrain, pts) == want
    none_pyr, none_meta = spatial_index.no_pyramid()
    got = _cost_numba.polyline_ground_extremes(
        terrain.elevation, none_pyr, none_meta, pts, terrain.cell, terrain.cell_shift
    )  # fmt: skip
    assert got == want


def test_pyramid_bounds_hold_below_a_float32_step() -> None:
    """Peaks closer than a float32 step (both round to the same float32 height): the pyramid's decisions and the
    flight path's extremes stay those of the exact walk (a pyramid rounded to nearest would lose the higher one)."""
    from uavplan import _cost_numba, geometry

    v = float(np.float32(500.0))
    step = float(np.spacing(np.float32(500.0)))
    elev = np.zeros((40, 40))
    elev[:, 18:] = 10.0
    elev[5, 5] = v + 0.2 * step  # the lower peak, under the first segment
    elev[5, 35] = v + 0.4 * step  # the higher, under the second
    terrain = Terrain(elev, source="near ties")
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    pts = np.array([[6.0, 6.0, 600.0], [21.0, 6.0, 600.0], [36.0, 6.0, 600.0]])
    want = geometry.polyline_ground_profile(terrain, pts)
    assert want[0] == 600.0 - elev[5, 35]
    args = (terrain.elevation, pyr, meta, pts, terrain.cell, terrain.cell_shift)
    assert _cost_numba.polyline_ground_extremes(*args) == want
    for required in (want[0], want[0] + 0.1 * step):  # exactly the least height, and just above it
        clear = _cost_numba.segment_clear_pyramid(
            terrain.elevation, pyr, meta, *pts[1], *pts[2], terrain.cell, terrain.cell_shift, required, np.inf
        )  # fmt: skip
        assert clear == (want[0] >= required)
    # Random maps of near-tied peaks, visited by separate segments of a level flight.
    rng = np.random.default_rng(1)
    for _ in range(40):
        shape = (int(rng.integers(20, 60)), int(rng.integers(20, 60)))
        elev = rng.uniform(0.0, 50.0, shape)
        rows, cols = rng.integers(0, shape[0], 12), rng.integers(0, shape[1], 12)
        elev[rows, cols] = 500.0 + rng.uniform(0.0, 3e-5, 12)
        terrain = Terrain(elev, source="near ties")
        pyr, meta = spatial_index.terrain_pyramid(terrain)
        order = rng.permutation(12)
        pts = np.ascontiguousarray(np.column_stack([cols[order] + 1.0, rows[order] + 1.0, np.full(12, 600.0)]))
        got = _cost_numba.polyline_ground_extremes(terrain.elevation, pyr, meta, pts, terrain.cell, terrain.cell_shift)
        assert got == geometry.polyline_ground_profile(terrain, pts)


@pytest.mark.parametrize("radius", [1, 3])
def test_ground_envelopes_hold_each_cells_window(radius: int) -> None:
    """The DWA's envelopes: the extremes over the cells within ``radius`` of each cell (cut at the edge), built
    once per terrain and radius, read-only."""
    rng = np.random.default_rng(radius)
    terrain = _rough(rng, 23, 31, None)
    hi, lo = spatial_index.ground_envelopes(terrain, radius)
    elev = terrain.elevation
    for r in range(elev.shape[0]):
        for c in range(elev.shape[1]):
            window = elev[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1]
            assert hi[r, c] == window.max() and lo[r, c] == window.min()
    again = spatial_index.ground_envelopes(terrain, radius)
    assert again[0] is hi and again[1] is lo and not hi.flags.writeable
    assert spatial_index.ground_envelopes(terrain, radius + 1)[0] is not hi


def test_curve_check_walks_exactly_without_a_pyramid() -> None:
    """A terrain whose pyramid nobody built: the flight path's check walks every cell (a build would cost more)."""
    from uavplan import geometry, trajectory

    rng = np.random.default_rng(5)
    terrain = _rough(rng, 60, 80, None)
    pts = np.array([[1.0, 1.0, 90.0], [40.0, 30.0, 120.0], [79.0, 59.0, 80.0]])
    assert spatial_index.built_pyramid(terrain) is None
    assert trajectory._ground_extremes(terrain, pts) == geometry.polyline_ground_profile(terrain, pts)
    assert spatial_index.built_pyramid(terrain) is None
    # With a pyramid, a point that is not finite still gets the numpy walk's answer (NaN), whatever was built.
    spatial_index.terrain_pyramid(terrain)
    pts[1, 2] = np.nan
    assert np.isnan(trajectory._ground_extremes(terrain, pts)).all()
    assert np.isnan(geometry.polyline_ground_profile(terrain, pts)).all()


@pytest.mark.parametrize("shape", [(70, 45), (3, 130), (2, 2)])
def test_pyramid_tables_hold_the_block_extremes(shape: tuple[int, int]) -> None:
    """Every table entry is the extreme over its block of strides grown by one cell; the top tables hold the whole
    map in one entry; the tables together hold about as many entries as the DEM has cells."""
    rng = np.random.default_rng(2)
    terrain = _rough(rng, *shape, None)
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    # The tables hold each cell's height rounded to float32 outwards (up for the highest, down for the lowest).
    up, down = spatial_index._float32_bounds(terrain.elevation)
    block, finest = spatial_index.PYRAMID_BLOCK, spatial_index.PYRAMID_FINEST
    from uavplan._cost_numba import PYRAMID_BLOCK, PYRAMID_FINEST, PYRAMID_HEADER

    assert (block, finest, spatial_index.PYRAMID_HEADER) == (PYRAMID_BLOCK, PYRAMID_FINEST, PYRAMID_HEADER)
    n_rows, n_cols = int(meta[0]), int(meta[1])
    assert meta.shape == (spatial_index.PYRAMID_HEADER + 3 * n_rows * n_cols,) and pyr.ndim == 1
    pairs = pyr[: meta[4]].reshape(-1, 2)
    for a in range(n_rows):
        for b in range(n_cols):
            at = spatial_index.PYRAMID_HEADER + 3 * (a * n_cols + b)
            off, rows, cols = meta[at : at + 3]
            sr, sc = 2 ** (a + finest), 2 ** (b + finest)
            assert rows == -(-shape[0] // sr) and cols == -(-shape[1] // sc)
            for r in range(rows):
                for c in range(cols):
                    # each entry holds its block grown by one cell (cut at the map's edge)
                    rows_in = slice(max(r * sr - 1, 0), (r + block) * sr + 1)
                    cols_in = slice(max(c * sc - 1, 0), (c + block) * sc + 1)
                    k = off + r * cols + c
                    assert pairs[k, 0] == up[rows_in, cols_in].max() and pairs[k, 1] == down[rows_in, cols_in].min()
    top = meta[spatial_index.PYRAMID_HEADER + 3 * (n_rows * n_cols - 1)]
    assert pairs[top, 0] == up.max() and pairs[top, 1] == down.min()
    assert pairs.shape[0] <= 1.2 * up.size + 16
    # One level less would not do: its first block misses the last row or column.
    assert n_rows == 1 or (shape[0] - 1) >> (n_rows - 2 + finest) > block - 1
    assert n_cols == 1 or (shape[1] - 1) >> (n_cols - 2 + finest) > block - 1


@pytest.mark.parametrize("shape", [(70, 45), (300, 2), (3, 129), (2, 2), (97, 131)])
def test_box_table_holds_every_range_of_blocks(shape: tuple[int, int]) -> None:
    """The box table: for every range of coarse blocks along each axis, the extremes over those blocks' cells
    grown by one cell; at most ``BOX_BLOCKS`` blocks along an axis, and as few cells a block as that allows."""
    from uavplan import _cost_numba

    rng = np.random.default_rng(3)
    terrain = _rough(rng, *shape, None)
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    up, down = spatial_index._float32_bounds(terrain.elevation)
    shift = int(meta[2])
    size = 1 << shift
    rows, cols = -(-shape[0] // size), -(-shape[1] // size)
    assert max(rows, cols) <= spatial_index.BOX_BLOCKS
    assert shift == 0 or max(-(-n // (size // 2)) for n in shape) > spatial_index.BOX_BLOCKS
    assert meta[3] == cols * (cols + 1) // 2 and meta[5] - meta[4] == meta[3] * rows * (rows + 1) // 2
    for r_lo in range(rows):
        for r_hi in range(r_lo, rows):
            for c_lo in range(cols):
                for c_hi in range(c_lo, cols):
                    blocks = (
                        slice(max(r_lo * size - 1, 0), (r_hi + 1) * size + 1),
                        slice(max(c_lo * size - 1, 0), (c_hi + 1) * size + 1),
                    )
                    # any box from a cell of the first blocks to one of the last reads the entry
                    r0, r1 = sorted(
                        rng.integers(
                            [r_lo * size, r_hi * size], np.minimum(np.array([r_lo + 1, r_hi + 1]) * size, shape[0])
                        )
                    )
                    c0, c1 = sorted(
                        rng.integers(
                            [c_lo * size, c_hi * size], np.minimum(np.array([c_lo + 1, c_hi + 1]) * size, shape[1])
                        )
                    )
                    assert _cost_numba.box_bounds(pyr, meta, r0, r1, c0, c1) == (up[blocks].max(), down[blocks].min())


def test_pyramid_rounds_heights_outwards_to_float32() -> None:
    """The pyramid's float32 heights: the highest never below a cell's exact height, the lowest never above, each
    within one float32 step of it (exact where float32 holds the height)."""
    rng = np.random.default_rng(11)
    elev = np.concatenate([rng.normal(100.0, 30.0, 4000), rng.uniform(-400.0, 8800.0, 4000), [0.0, 0.5, 1e-40, -3.25]])
    up, down = spatial_index._float32_bounds(elev.reshape(4, -1))
    up, down = up.ravel().astype(np.float64), down.ravel().astype(np.float64)
    assert (up >= elev).all() and (down <= elev).all()
    step = np.spacing(np.abs(elev).astype(np.float32)).astype(np.float64)
    assert (up - elev <= step).all() and (elev - down <= step).all()
    exact = elev.astype(np.float32).astype(np.float64) == elev
    assert exact[[-4, -3, -1]].all() and (up[exact] == elev[exact]).all() and (down[exact] == elev[exact]).all()
    terrain = Terrain(elev[:8000].reshape(80, 100), source="noise")
    assert spatial_index.terrain_pyramid(terrain)[0].dtype == np.float32


@pytest.mark.parametrize("shape", [(70, 45), (2, 300), (129, 3), (2, 2)])
def test_ground_bounds_hold_every_box(shape: tuple[int, int]) -> None:
    """Four reads of the level tables, or one of the box table, bound the ground over any box of cells grown by
    one cell: the highest at least, the lowest at most its extremes."""
    from uavplan import _cost_numba

    rng = np.random.default_rng(shape[0])
    terrain = Terrain(rng.normal(100.0, 30.0, shape), source="noise")
    pyr, meta = spatial_index.terrain_pyramid(terrain)
    elev = terrain.elevation
    rows, cols = shape
    for _ in range(3000):
        r0, r1 = np.sort(rng.integers(0, rows, 2))
        c0, c1 = np.sort(rng.integers(0, cols, 2))
        if rng.random() < 0.5:  # small boxes too: the finest levels
            r1, c1 = min(r0 + rng.integers(0, 14), rows - 1), min(c0 + rng.integers(0, 14), cols - 1)
        # The box grown by one cell (cut at the map's edge): the rounding margin the tables hold.
        box = elev[max(r0 - 1, 0) : r1 + 2, max(c0 - 1, 0) : c1 + 2]
        for hi, lo in (
            _cost_numba.ground_bounds(pyr, meta, r0, r1, c0, c1),
            _cost_numba.box_bounds(pyr, meta, r0, r1, c0, c1),
        ):
            assert hi >= box.max() and lo <= box.min()


@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_validity_with_the_index_matches_brute_force(margin: float) -> None:
    """OMPL's state and motion validity: the same answers with the index and without it."""
    import dataclasses

    from uavplan.sampling.validity import ValidityModel

    rng = np.random.default_rng(21)
    sc = dense_scenario(random_rows(3000, rng, huge=2), margin=margin, clearance=5.0)
    model = ValidityModel.of(sc)
    assert model.index.enabled
    brute = dataclasses.replace(model, index=spatial_index.empty_index())
    m = 3000
    a = np.stack([rng.uniform(1, W, m), rng.uniform(1, H, m), rng.uniform(20.0, 200.0, m)], axis=1)
    b = a + rng.normal(0.0, 15.0, a.shape)
    b[:, 0], b[:, 1] = TERRAIN.clamp(b[:, 0], b[:, 1])
    got = model.motions_valid(a, b)
    np.testing.assert_array_equal(got, brute.motions_valid(a, b))
    np.testing.assert_array_equal(got, model.segments_valid(a, b))  # the numpy reference
    assert 0.05 < got.mean() < 0.95
    states = [model.state_valid(*p) for p in a[:500]]
    assert states == [brute.state_valid(*p) for p in a[:500]]
    assert states == model.states_valid(a[:500]).tolist()


@pytest.mark.parametrize("operator", ["x", "y", "z"])
def test_repair_with_the_index_matches_brute_force(operator: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The exact repair's kernels (infeasible mask, free intervals along a line, lift): the same waypoints, bit
    for bit, and the same random draws, with the index and without it."""
    from uavplan.repair import infeasible_waypoints, repair_waypoints

    rng = np.random.default_rng(31)
    rows = random_rows(2500, rng, huge=2)
    sc = dense_scenario(rows, margin=3.0)
    w = np.stack([rng.uniform(1, W, (300, 8)), rng.uniform(1, H, (300, 8)), rng.uniform(0.0, 60.0, (300, 8))], axis=2)
    w[:, :4, 1] = np.round(w[:, :4, 1] / 10.0) * 10.0  # many waypoints on shared lines
    bad = infeasible_waypoints(sc, w)
    assert 0.1 < bad.mean() < 0.9
    fast = repair_waypoints(sc, w, operator, np.random.default_rng(5))
    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 10**9)  # the brute-force kernels
    slow = repair_waypoints(sc, w, operator, np.random.default_rng(5))
    np.testing.assert_array_equal(fast, slow)
    assert (fast != w).any()
    reference = repair_waypoints(sc, w, operator, np.random.default_rng(5), backend="numpy")
    np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-9)


def test_curve_safety_with_the_index_matches_brute_force(monkeypatch: pytest.MonkeyPatch) -> None:
    """The smoothed-path check: the same report (least clearance, nearest obstacle, collisions) either way,
    for curves near obstacles, through them and far from all of them."""
    from uavplan.trajectory import curve_safety

    rng = np.random.default_rng(41)
    rows = random_rows(1500, rng)
    rows[:, 0] = np.where(rows[:, 0] > W / 2, rows[:, 0], rows[:, 0] / 3)  # an empty band x in [W/6, W/2]
    sc = dense_scenario(rows, margin=4.0)
    curves = []
    for _ in range(30):
        a, b = rng.uniform([1, 1, 20], [W, H, 200], (2, 3))
        t = np.linspace(0.0, 1.0, 400)[:, None]
        curves.append(a + t * (b - a))
    far = np.stack([np.full(50, W / 3), np.linspace(1, H, 50), np.full(50, 300.0)], axis=1)
    curves.append(far)
    got = [curve_safety(sc, c).to_dict() for c in curves]
    monkeypatch.setattr(spatial_index, "BRUTE_FORCE_MAX", 10**9)
    want = [curve_safety(sc, c).to_dict() for c in curves]
    assert got == want
    assert any(g["collides"] for g in got) and not all(g["collides"] for g in got)


@pytest.mark.parametrize("shape", [(60, 80), (12, 13), (7, 9)])
def test_cost_kernel_ground_check_decides_as_the_exact_walk(shape: tuple[int, int]) -> None:
    """Whole-path clearance in the numba cost kernel (its root tests on the pyramid, then the closer look) keeps
    exactly the paths the numpy backend's cell-by-cell walk keeps: short and long segments near the clearance, on
    maps of one and two pyramid levels a side too."""
    rng = np.random.default_rng(shape[0] + shape[1])
    terrain = _rough(rng, *shape, None)
    sc = dense_scenario(terrain=terrain, corner=1.0, height=60.0, clearance=40.0, altitude=(0.0, 400.0))
    m, n = 3000, 12
    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    steps = rng.normal(0.0, 2.0, (m, n, 2))
    steps[rng.random((m, n)) < 0.2] *= 8.0  # some long segments among the short ones
    xy = np.cumsum(steps, axis=1) + rng.uniform([x0, y0], [x1, y1], (m, 1, 2))
    xy = np.clip(xy, [x0, y0], [x1, y1])
    w = np.concatenate([xy, rng.uniform(40.0, 62.0, (m, n, 1))], axis=2)
    exact = evaluate_paths(sc, w, backend="numpy", check=False)
    kernel = evaluate_paths(sc, w, backend="numba", check=False)
    np.testing.assert_array_equal(kernel.feasible, exact.feasible)
    assert 0.1 < exact.feasible.mean() < 0.9
