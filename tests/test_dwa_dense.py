"""The DWA on dense maps (issue 23): the static solids' numba kernels against their numpy references, the same
flights as the numpy computation over every solid in reach, with the index and without, and the flight record's
static clearances without the steps x obstacles table."""

from __future__ import annotations

import numpy as np
import pytest
from dense_helpers import footprint  # squares, Ls and holed squares, turned

from uavplan import spatial_index
from uavplan.geometry import Cylinders, Prisms, cylinder_gaps, footprint_distance, prism_gaps
from uavplan.local import GlobalPath, MovingObstacles, MovingSphere, simulate
from uavplan.local import dwa as dwa_module
from uavplan.local._solids_numba import CYLINDER
from uavplan.local.simulate import static_clearances
from uavplan.local.statics import NearSet, StaticSolids, reference_violations
from uavplan.scenario import Scenario
from uavplan.trajectory import obstacle_clearance
from uavplan.world.terrain import Terrain

W, H = 360, 160


def _terrain() -> Terrain:
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    return Terrain(20.0 + 15.0 * np.sin(x / 31.0) * np.cos(y / 19.0), source="hills")


TERRAIN = _terrain()


def _dense(k: int, seed: int, top: float = 150.0) -> Scenario:
    """k cylinders and k prisms (squares, Ls, holed squares, padded) at random, heights 2 to ``top`` m above
    the ground: many under the flight (checked, not in the way), some up to and through it."""
    rng = np.random.default_rng(seed)
    sc = Scenario(
        name=f"dense-{k}",
        terrain=TERRAIN,
        start=np.array([10.0, 80.0, 120.0]),
        goal=np.array([350.0, 80.0, 120.0]),
    )
    cx, cy = rng.uniform(30.0, W - 30.0, k), rng.uniform(0.0, H, k)
    base = TERRAIN.height_at(cx, np.clip(cy, 1, H), check=False)
    rows = np.stack([cx, cy, base, rng.uniform(0.5, 4.0, k), rng.uniform(2.0, top, k)], axis=1)
    px, py = rng.uniform(30.0, W - 30.0, k), rng.uniform(0.0, H, k)
    fps = [footprint(px[i], py[i], rng.uniform(0.5, 4.0), rng.uniform(0.0, np.pi), i % 3) for i in range(k)]
    pbase = TERRAIN.height_at(px, np.clip(py, 1, H), check=False)
    prisms = Prisms.from_footprints(fps, pbase, rng.uniform(2.0, top, k), pad=rng.uniform(0.0, 1.5, k))
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(rows))
    object.__setattr__(sc, "prisms", prisms)
    return sc


def _path(sc: Scenario) -> GlobalPath:
    """A path weaving across the map, 125 m above the ground at its corners (the band is 100-200 m)."""
    xy = np.array([[10.0, 80.0], [120.0, 40.0], [240.0, 120.0], [350.0, 80.0]])
    z = TERRAIN.height_at(xy[:, 0], xy[:, 1]) + np.array([120.0, 125.0, 125.0, 120.0])
    return GlobalPath(np.column_stack([xy, z]))


class _ReferenceSolids(StaticSolids):
    """The DWA's static solids computed as before the kernels: numpy gaps over subsets of the solids in reach."""

    def near(self, p: np.ndarray, reach: float) -> NearSet | None:
        src = self.source
        ids = np.arange(self.count)
        if self.index.enabled:
            box = (p[0] - reach, p[1] - reach, p[0] + reach, p[1] + reach)
            ids = spatial_index.listed_in_box(self.index, *box)
        if self.kind == CYLINDER:
            assert isinstance(src, Cylinders)
            keep = np.hypot(src.cx[ids] - p[0], src.cy[ids] - p[1]) - src.radius[ids] <= reach
            side, vertical = cylinder_gaps(p, src.subset(ids[keep]))
        else:
            assert isinstance(src, Prisms)
            listed = src.subset(ids)
            keep = footprint_distance(listed, p[0], p[1]) - listed.pad <= reach
            side, vertical = prism_gaps(p, src.subset(ids[keep]))
        return NearSet(ids[keep], side, vertical) if keep.any() else None

    def _gaps(self, pts: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        src = self.source
        return cylinder_gaps(pts, src.subset(ids)) if isinstance(src, Cylinders) else prism_gaps(pts, src.subset(ids))

    def violations(
        self, pts: np.ndarray, got: NearSet, inflate: float, far: float, influence: float = 1.0
    ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        fam, worst, clear = reference_violations(self._gaps(pts, got.ids), (got.side, got.vertical), inflate)
        return fam, worst, clear, dwa_module._proximity(clear - inflate, influence)

    def violated(self, pts: np.ndarray, p: np.ndarray, inflate: float) -> np.ndarray:
        if self.count == 0:
            return np.zeros(pts.shape[0], dtype=bool)
        side, vertical = self._gaps(pts, np.arange(self.count))
        return np.asarray(((side < inflate) & (vertical < inflate)).any(axis=(1, 2)))


def _random_solids(seed: int) -> tuple[Scenario, list[StaticSolids]]:
    sc = _dense(120, seed, top=60.0)
    return sc, [
        StaticSolids.of_cylinders(sc.obstacles, spatial_index.empty_index()),
        StaticSolids.of_prisms(sc.prisms, spatial_index.empty_index()),
    ]


def _rollouts(rng: np.random.Generator, s: int, k: int) -> np.ndarray:
    """Random straight rollouts (S, K, 3) from random points over the map, low enough to meet many solids."""
    start = np.stack([rng.uniform(0, W, s), rng.uniform(0, H, s), rng.uniform(15.0, 90.0, s)], axis=1)
    step = rng.normal(0.0, 3.0, (s, 3))
    # and bunches of 20 as the narrow dynamic window makes them: one start, steps a few per cent apart
    start[s // 2 :] = np.repeat(start[s // 2 :: 20], 20, axis=0)[: s - s // 2]
    step[s // 2 :] = np.repeat(step[s // 2 :: 20], 20, axis=0)[: s - s // 2] + rng.normal(0.0, 0.1, (s - s // 2, 3))
    return start[:, None, :] + np.arange(k)[None, :, None] * step[:, None, :]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_rollout_kernel_is_the_numpy_reference_where_it_decides(seed: int) -> None:
    """Violations exact where positive (else <= 0), clearances exact up to ``far`` (else beyond), the current
    violation exact: what the admissibility and the proximity cost read is the numpy reference bit for bit."""
    rng = np.random.default_rng(seed)
    _, kinds = _random_solids(seed)
    pts = _rollouts(rng, 300, 13)
    inflate, influence = 3.0, 15.0
    far = inflate + influence + 1e-6
    checked = hits = misses = bunched = 0
    for solids in kinds:
        got = solids.near(pts[0, 0], 1e9)  # every solid, with its gaps at the first point
        assert got is not None and got.ids.shape[0] == solids.count
        ref = _ReferenceSolids(solids.kind, solids.geo, solids.base, solids.top, solids.index, solids.source)
        want = ref.near(pts[0, 0], 1e9)
        assert want is not None
        np.testing.assert_array_equal(got.side, want.side)
        np.testing.assert_array_equal(got.vertical, want.vertical)
        # All the rollouts at once, and each bunch alone (the kernel then skips the points a bunch keeps far).
        sets = [pts] + [pts[i : i + 20] for i in range(150, 300, 20)]
        for which, sub in enumerate(sets):
            fam, worst, clear, prox = solids.violations(sub, got, inflate, far, influence)
            ref_fam, ref_worst, ref_clear, ref_prox = ref.violations(sub, want, inflate, far, influence)
            assert worst == ref_worst
            np.testing.assert_array_equal(prox, ref_prox)
            hot = ref_fam > 0.0
            np.testing.assert_array_equal(fam[hot], ref_fam[hot])
            assert (fam[~hot] <= 0.0).all()
            near = ref_clear <= far
            np.testing.assert_array_equal(clear[near], ref_clear[near])
            assert (clear[~near] > far).all()
            if which == 0:
                assert (prox > 0).any() and hot.any() and (~hot).any() and near.any() and (~near).any()
                checked += int(near.sum())
            else:
                bunched += int(near.sum())
        # Rows of points fanning out from beside a few solids: violated exactly where the reference (over every
        # solid) says so.
        centre = solids.geo[:3, :2] if solids.kind == CYLINDER else 0.5 * (solids.geo[:3, :2] + solids.geo[:3, 2:4])
        for c in range(3):
            p = np.array([*(centre[c] + 6.0), 0.5 * (solids.base[c] + solids.top[c])])
            rows = p + rng.normal(0.0, 10.0, (60, 1, 3)) * np.linspace(0.0, 1.0, 8)[None, :, None]
            want_v = ref.violated(rows, p, inflate)
            np.testing.assert_array_equal(solids.violated(rows, p, inflate), want_v)
            hits += int(want_v.sum())
            misses += int((~want_v).sum())
    assert checked > 1000 and bunched > 100 and hits > 10 and misses > 10


def test_record_clearances_are_the_tables_minima() -> None:
    """The flight record's per-step and per-obstacle least clearances are the row and column minima of the
    (N, K + P) table of ``obstacle_clearance``, bit for bit, inside solids (negative) included."""
    sc, _ = _random_solids(4)
    rng = np.random.default_rng(4)
    pos = np.cumsum(rng.normal(0.0, 2.0, (400, 3)), axis=0) + np.array([20.0, 80.0, 40.0])
    pos[::37, 2] = 25.0  # some points low, in the solids
    per_point, per_obstacle = static_clearances(sc, pos)
    table = obstacle_clearance(sc, pos)
    np.testing.assert_array_equal(per_point, table.min(axis=1))
    np.testing.assert_array_equal(per_obstacle, table.min(axis=0))
    assert (per_point < 0).any()
    empty = Scenario(name="bare", terrain=TERRAIN, start=sc.start, goal=sc.goal)
    none_point, none_obstacle = static_clearances(empty, pos)
    assert np.isinf(none_point).all() and none_obstacle.shape == (0,)


def _flights(sc: Scenario, moving: MovingObstacles, seconds: float) -> dict[str, object]:
    """The flight with the index, without it, and as the numpy reference computes it over subsets (index on)."""
    out: dict[str, object] = {"index": simulate(sc, _path(sc), moving, time_limit=seconds)}
    previous = spatial_index.set_index_mode("none")
    try:
        out["none"] = simulate(sc, _path(sc), moving, time_limit=seconds)
    finally:
        spatial_index.set_index_mode(previous)
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(dwa_module, "StaticSolids", _ReferenceSolids)
        out["reference"] = simulate(sc, _path(sc), moving, time_limit=seconds)
    finally:
        mp.undo()
    return out


@pytest.mark.parametrize("seed", [5])
def test_dense_flight_is_the_reference_step_for_step(seed: int) -> None:
    """On a dense random map (cylinders and prisms, some in the way, a sphere crossing to make the heading steer)
    the same flight, step for step and decision for decision, with the index, without it and as numpy computed it
    over every solid in reach; the same record."""
    sc = _dense(400, seed)
    assert spatial_index.cost_index(sc).enabled and spatial_index.prism_index(sc).enabled
    z = 125.0 + float(TERRAIN.height_at(120.0, 40.0))
    moving = MovingObstacles([MovingSphere((125.0, 0.0, z), 6.0, (0.0, 4.0, 0.0), name="S")])
    flights = _flights(sc, moving, 16.0)
    fast = flights["index"]
    timing = {"ms_per_step"}
    for name in ("none", "reference"):
        other = flights[name]
        for field in ("pos", "vel", "tier", "admissible", "feasible", "visible", "least_static", "static_min"):
            np.testing.assert_array_equal(
                getattr(fast.log, field), getattr(other.log, field), err_msg=f"{name} {field}"
            )  # type: ignore[attr-defined]
        drop = lambda m: {k: v for k, v in m.items() if k not in timing}  # noqa: E731
        assert drop(fast.metrics) == drop(other.metrics)  # type: ignore[attr-defined]
    log = fast.log  # type: ignore[attr-defined]
    assert log.pos.shape[0] > 150 and (log.visible > 0).any() and log.least_static.min() < 15.0  # solids in reach
    np.testing.assert_array_equal(log.least_static, log.clear_static.min(axis=1))
    assert fast.metrics["min_clearance_m"]["static"] == log.clear_static.min(axis=0).tolist()  # type: ignore[attr-defined]


@pytest.mark.parametrize("seed", [7, 8])
def test_reference_push_visits_only_the_touched_solids_and_moves_as_over_all(seed: int) -> None:
    """The DWA's reference path pushed out of the solids it comes near, one touched solid after another, lands
    exactly where the geometry's pushes over every solid put it (and says so alike)."""
    from uavplan.geometry import push_out_of_cylinders, push_out_of_prisms

    _, kinds = _random_solids(seed)
    rng = np.random.default_rng(seed)
    moved_any = 0
    for _ in range(8):
        pts = np.cumsum(rng.normal(0.0, 3.0, (300, 3)), axis=0) + np.array([20.0, 80.0, 40.0])
        for solids, push in zip(kinds, (push_out_of_cylinders, push_out_of_prisms), strict=True):
            want, got = pts.copy(), pts.copy()
            flag = push(want, solids.source, 6.0)  # type: ignore[arg-type]
            assert dwa_module._push_out(got, solids, push, 6.0) == flag
            np.testing.assert_array_equal(got, want)
            moved_any += int(flag)
    assert moved_any >= 4


def test_near_query_on_the_index_is_the_brute_force_anywhere_on_the_map() -> None:
    """The solids near the UAV from the grid (which covers only the obstacles' corner of the map) are those of
    the loop over all of them, with the same gaps, wherever the UAV is: over the cluster, at its edges, far off."""
    rng = np.random.default_rng(9)
    sc = _dense(60, 9, top=60.0)
    k = sc.obstacles.count
    rows = sc.obstacles.rows()
    rows[:, 0], rows[:, 1] = rng.uniform(0.0, 60.0, k), rng.uniform(0.0, 60.0, k)
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(rows))
    fps = [footprint(x, y, 2.0, 0.3, i % 3) for i, (x, y) in enumerate(rng.uniform(0.0, 60.0, (60, 2)))]
    object.__setattr__(sc, "prisms", Prisms.from_footprints(fps, 20.0, 30.0))
    none = spatial_index.empty_index()
    pairs = [
        (
            StaticSolids.of_cylinders(sc.obstacles, spatial_index.cost_index(sc)),
            StaticSolids.of_cylinders(sc.obstacles, none),
        ),
        (StaticSolids.of_prisms(sc.prisms, spatial_index.prism_index(sc)), StaticSolids.of_prisms(sc.prisms, none)),
    ]
    found = 0
    for fast, slow in pairs:
        assert fast.index.enabled
        for x, y in [*rng.uniform(-40.0, 120.0, (40, 2)), (350.0, 150.0), (-500.0, 30.0), (30.0, 900.0)]:
            p = np.array([x, y, 45.0])
            got, want = fast.near(p, 25.0), slow.near(p, 25.0)
            assert (got is None) == (want is None)
            if got is not None and want is not None:
                np.testing.assert_array_equal(got.ids, want.ids)
                np.testing.assert_array_equal(got.side, want.side)
                np.testing.assert_array_equal(got.vertical, want.vertical)
                found += got.ids.size
    assert found > 50
