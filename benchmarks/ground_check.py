"""Whole-path ground clearance against the paper's waypoint-only check (issue 23's terrain targets), one run.

Near-optimal paths: ACOSRA_R's best path on paper:3 (pop 50, 60 iterations, seed 1), copied ``--paths`` times
with each waypoint jittered by N(0, 1 cell) sideways and N(0, 3 m) in height. They are scored by the numba
kernel with the paper's model (waypoint-only band check) and with a ground clearance of 100 m along every
segment (every DEM cell under it), and the ratio of the two throughputs printed. Then the same on the map in
metres, at its own 5 m cells and resampled (bilinear) to 1 m cells, without the obstacles: the 1 m map's
whole-path throughput over the 5 m map's.

A second set: the last ``--paths`` paths a flight-mode ACOSRA_R run (the whole-path clearance in its cost)
evaluates on paper:3, scored the same two ways.

``--baseline-src DIR`` runs the same in a child process with another checkout's package (e.g. main's src/,
whose ground check has only the chunk-envelope pre-test), so both ratios are seen side by side.

    UAVPLAN_DATA_DIR=/work/shared/data .venv/bin/python benchmarks/ground_check.py [--paths 20000]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.cost import evaluate_paths  # noqa: E402
from uavplan.geometry import Cylinders  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario  # noqa: E402

try:
    from uavplan.world.terrain import Terrain
except ImportError:  # a baseline from before world/ (--baseline-src)
    from uavplan.terrain import Terrain  # type: ignore[no-redef]

CLEARANCE = 100.0


def _best_rates(pairs: list[tuple[Scenario, np.ndarray]], repeat: int) -> list[float]:
    """paths/s of each (scenario, waypoints), best of ``repeat`` rounds that alternate them."""
    for sc, w in pairs:
        evaluate_paths(sc, w[:10], backend="numba", check=False)  # compile, pyramid
    best = [np.inf] * len(pairs)
    for _ in range(repeat):
        for i, (sc, w) in enumerate(pairs):
            t0 = time.perf_counter()
            evaluate_paths(sc, w, backend="numba", check=False)
            best[i] = min(best[i], time.perf_counter() - t0)
    return [w.shape[0] / b for (_, w), b in zip(pairs, best, strict=True)]


def _near_optimal(sc: Scenario, m: int, rng: np.random.Generator) -> np.ndarray:
    from uavplan.planner import plan_path

    res = plan_path(sc, "acosrar", pop_size=50, iterations=60, seed=1)
    inner = np.asarray(res.points)[1:-1]
    w = np.broadcast_to(inner, (m, *inner.shape)).copy()
    w[..., :2] += rng.normal(0.0, sc.terrain.cell, w[..., :2].shape)
    w[..., 2] += rng.normal(0.0, 3.0, w[..., 2].shape)
    (x0, x1), (y0, y1) = sc.terrain.x_range, sc.terrain.y_range
    w[..., 0] = np.clip(w[..., 0], x0, x1)
    w[..., 1] = np.clip(w[..., 1], y0, y1)
    w[..., 2] = np.clip(w[..., 2], *sc.altitude)
    return w


def _search_paths(sc: Scenario, m: int) -> np.ndarray:
    """The other near-optimal set: the last ``m`` paths ACOSRA_R evaluates on ``sc`` (flight mode, the whole-path
    clearance in its cost; population 100, 100 iterations, seed 1), as the optimiser meets them late in a run."""
    from uavplan.optimisers import make_optimiser
    from uavplan.problem import PathProblem

    seen: list[np.ndarray] = []

    class Recording(PathProblem):
        def _evaluate(self, population: np.ndarray) -> np.ndarray:
            seen.append(self.encoding.decode(population))
            return super()._evaluate(population)

    make_optimiser("acosrar", pop_size=100).run(Recording(sc), 100 * 100, np.random.default_rng(1))
    return np.concatenate(seen)[-m:]


def _segment_ends(sc: Scenario, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every segment of the paths ``w`` (start, waypoints, goal) as (first ends, last ends), (N, 3) each, with
    altitudes above sea level as the cost kernel makes them."""
    t = sc.terrain
    pts = np.concatenate([np.broadcast_to(sc.start, (len(w), 1, 3)), w, np.broadcast_to(sc.goal, (len(w), 1, 3))], 1)
    pts = pts.copy()
    pts[..., 2] += t.height_at(pts[..., 0], pts[..., 1])
    return pts[:, :-1].reshape(-1, 3), pts[:, 1:].reshape(-1, 3)


def _hard_segments(sc: Scenario, w: np.ndarray) -> dict[str, float]:
    """Why the whole-path check costs what it does: per path, the segments whose root test (their cells'
    box on the terrain pyramid) fails, so that the pyramid's tree must look closer, and their exact least height
    above the ground clearance (m)."""
    from uavplan import _cost_numba, geometry

    if not hasattr(_cost_numba, "ground_bounds"):  # a baseline without a pyramid's bounds
        return {"hard_per_path": math.nan, "hard_margin_median": math.nan}
    from uavplan.spatial_index import terrain_pyramid

    def _root_fails(pyr: np.ndarray, meta: np.ndarray, q: int) -> bool:
        za, zb = a[q, 2], b[q, 2]
        if hasattr(_cost_numba, "root_clears"):  # this checkout: the box table, then the level tables
            return not _cost_numba.root_clears(pyr, meta, ra[q], rb[q], ca[q], cb[q], za, zb, clear - 1e-9, math.inf)
        # A baseline's: the level tables over the end cells' box grown by one cell (older ones take the width).
        r0, r1 = max(min(ra[q], rb[q]) - 1, 0), min(max(ra[q], rb[q]) + 1, t.height - 1)
        c0, c1 = max(min(ca[q], cb[q]) - 1, 0), min(max(ca[q], cb[q]) + 1, t.width - 1)
        try:
            ghi, _ = _cost_numba.ground_bounds(pyr, meta, r0, r1, c0, c1)
        except TypeError:
            ghi, _ = _cost_numba.ground_bounds(pyr, meta, t.width, r0, r1, c0, c1)
        return bool(min(za, zb) - ghi < clear + 1e-9)

    t = sc.terrain
    pyr, meta = terrain_pyramid(t)
    a, b = _segment_ends(sc, w)
    ra, ca = t.cell_index(a[:, 0], a[:, 1])
    rb, cb = t.cell_index(b[:, 0], b[:, 1])
    clear = float(sc.safety.ground_clearance or 0.0)
    hard = np.array([_root_fails(pyr, meta, q) for q in range(len(a))], dtype=bool)
    low, _ = geometry.segment_ground_profile(t, a[hard], b[hard])
    return {"hard_per_path": float(hard.sum() / len(w)), "hard_margin_median": float(np.median(low - clear))}


def _segment_costs(sc: Scenario, w: np.ndarray, repeat: int) -> dict[str, float]:
    """Where the whole-path check's time goes, per path of ``w``: its segments' root tests (ns a segment, one
    numba loop over all segments) and the closer look at those the root test does not clear (ns a hard segment,
    ``segment_clear_below_root`` in a numba loop), with how many hard segments a path has. NaN for a baseline
    without the split."""
    from uavplan import _cost_numba

    if not hasattr(_cost_numba, "segment_clear_below_root"):
        return {"root_ns": math.nan, "closer_ns": math.nan, "hard_segments": math.nan}
    from numba import njit

    from uavplan.spatial_index import terrain_pyramid

    t = sc.terrain
    pyr, meta = terrain_pyramid(t)
    seg = np.ascontiguousarray(np.concatenate(_segment_ends(sc, w), axis=1))
    clear = float(sc.safety.ground_clearance or 0.0) - 1e-9
    elev = t.elevation

    @njit(cache=False)
    def roots(seg, elev, pyr, meta, cell, shift, lo, hard):  # type: ignore[no-untyped-def]
        for q in range(seg.shape[0]):
            ra, ca = _cost_numba._cell_of(elev, seg[q, 0], seg[q, 1], cell, shift)
            rb, cb = _cost_numba._cell_of(elev, seg[q, 3], seg[q, 4], cell, shift)
            hard[q] = not _cost_numba.root_clears(pyr, meta, ra, rb, ca, cb, seg[q, 2], seg[q, 5], lo, math.inf)
        return hard

    @njit(cache=False)
    def closer(seg, elev, pyr, meta, cell, shift, lo):  # type: ignore[no-untyped-def]
        n = 0
        for q in range(seg.shape[0]):
            n += _cost_numba.segment_clear_below_root(
                elev, pyr, meta, seg[q, 0], seg[q, 1], seg[q, 2], seg[q, 3], seg[q, 4], seg[q, 5], cell, shift, lo,
                math.inf,
            )  # fmt: skip
        return n

    hard = np.zeros(len(seg), dtype=np.bool_)
    roots(seg, elev, pyr, meta, t.cell, t.cell_shift, clear, hard)
    tough = np.ascontiguousarray(seg[hard])
    closer(tough[:2], elev, pyr, meta, t.cell, t.cell_shift, clear)
    best_root = best_closer = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        roots(seg, elev, pyr, meta, t.cell, t.cell_shift, clear, hard)
        t1 = time.perf_counter()
        closer(tough, elev, pyr, meta, t.cell, t.cell_shift, clear)
        t2 = time.perf_counter()
        best_root, best_closer = min(best_root, t1 - t0), min(best_closer, t2 - t1)
    return {
        "root_ns": best_root / len(seg) * 1e9,
        "closer_ns": best_closer / max(len(tough), 1) * 1e9,
        "hard_segments": len(tough) / len(w),
    }


def _metric(sc: Scenario, cell: float, elev: np.ndarray) -> Scenario:
    """``sc`` on a metric map of ``cell``-metre cells, in metres, without obstacles."""
    terrain = Terrain(elev, source=f"paper DEM at {cell:g} m", cell_size_m=cell, metric=True)

    def metres(p: np.ndarray) -> np.ndarray:
        return np.array([(p[0] - 0.5) * 5.0, (p[1] - 0.5) * 5.0, p[2]])

    return dataclasses.replace(
        sc, name=f"{sc.name}@{cell:g}m", terrain=terrain, start=metres(sc.start), goal=metres(sc.goal),
        obstacles=Cylinders.from_rows([]),
    )  # fmt: skip


def path_sets(paths: int) -> tuple[np.ndarray, np.ndarray]:
    """The two near-optimal sets: the jittered best path, and the late paths of a flight-mode run."""
    base = paper_scenario(3)
    whole = base.with_safety(obstacle_margin=0.0, ground_clearance=CLEARANCE)
    return _near_optimal(base, paths, np.random.default_rng(2)), _search_paths(whole, paths)


def measure(sets: tuple[np.ndarray, np.ndarray], repeat: int) -> dict[str, float]:
    """The throughputs (paths/s) of the table, on the path sets of :func:`path_sets`."""
    from scipy import ndimage

    base = paper_scenario(3)
    w, late = sets
    paper = base.with_safety(obstacle_margin=0.0, ground_clearance=None)
    whole = base.with_safety(obstacle_margin=0.0, ground_clearance=CLEARANCE)
    out = dict(zip(("paper3_waypoints", "paper3_whole"), _best_rates([(paper, w), (whole, w)], repeat), strict=True))
    elev = base.terrain.elevation
    m5 = _metric(whole, 5.0, np.array(elev))
    m1 = _metric(whole, 1.0, ndimage.zoom(np.array(elev), 5, order=1, mode="nearest", grid_mode=True))
    wm = w.copy()
    wm[..., :2] = (wm[..., :2] - 0.5) * 5.0
    wm[..., 0] = np.clip(wm[..., 0], 0.0, m5.terrain.x_range[1])
    wm[..., 1] = np.clip(wm[..., 1], 0.0, m5.terrain.y_range[1])
    out["metric5_whole"], out["metric1_whole"] = _best_rates([(m5, wm), (m1, wm)], repeat)
    res5 = evaluate_paths(m5, wm, backend="numba", check=False)
    res1 = evaluate_paths(m1, wm, backend="numba", check=False)
    out["feasible_paper3_whole"] = float(evaluate_paths(whole, w, backend="numba", check=False).feasible.mean())
    out.update(_hard_segments(whole, w[:1000]))
    out["late_waypoints"], out["late_whole"] = _best_rates([(paper, late), (whole, late)], repeat)
    for name, paths in (("jittered", w), ("late", late)):
        out.update({f"{name}_{k}": v for k, v in _segment_costs(whole, paths, repeat).items()})
    out["feasible_late"] = float(evaluate_paths(whole, late, backend="numba", check=False).feasible.mean())
    out["feasible_metric5"], out["feasible_metric1"] = float(res5.feasible.mean()), float(res1.feasible.mean())
    out["pyramid5_s"], out["pyramid1_s"] = (
        _pyramid_seconds(m.terrain.elevation, m.terrain.cell, repeat) for m in (m5, m1)
    )
    return out


def _pyramid_seconds(elev: np.ndarray, cell: float, repeat: int) -> float:
    """Best time (s) to build the terrain pyramid of a fresh map of ``elev`` (its envelopes included); NaN for a
    baseline without one."""
    try:
        from uavplan.spatial_index import terrain_pyramid
    except ImportError:
        return math.nan
    best = math.inf
    for _ in range(repeat):
        terrain = Terrain(np.array(elev), source="pyramid timing", cell_size_m=cell, metric=True)
        t0 = time.perf_counter()
        terrain_pyramid(terrain)
        best = min(best, time.perf_counter() - t0)
    return best


def _print(label: str, r: dict[str, float]) -> None:
    print(
        f"{label}: paper:3 waypoint-only {r['paper3_waypoints']:.4g}, whole-path {r['paper3_whole']:.4g} paths/s "
        f"-> {r['paper3_whole'] / r['paper3_waypoints']:.3f}x (feasible {r['feasible_paper3_whole']:.2f}); "
        f"metric 5 m {r['metric5_whole']:.4g}, 1 m {r['metric1_whole']:.4g} paths/s "
        f"-> {r['metric1_whole'] / r['metric5_whole']:.3f}x (feasible {r['feasible_metric5']:.2f} / "
        f"{r['feasible_metric1']:.2f})"
    )
    print(
        f"  late paths of a flight-mode ACOSRA_R run on paper:3: waypoint-only {r['late_waypoints']:.4g}, whole-path "
        f"{r['late_whole']:.4g} paths/s -> {r['late_whole'] / r['late_waypoints']:.3f}x "
        f"(feasible {r['feasible_late']:.2f})"
    )
    print(
        f"  {r['hard_per_path']:.2f} segments per jittered path fail the root test; their least height above "
        f"the clearance is {r['hard_margin_median']:.1f} m (median): the pyramid must look at them closely"
    )
    print(f"  terrain pyramid built in {r['pyramid5_s']:.3f} s (5 m map), {r['pyramid1_s']:.3f} s (1 m map)")
    for name in ("jittered", "late"):
        print(
            f"  {name}: root tests {r[f'{name}_root_ns']:.1f} ns a segment; {r[f'{name}_hard_segments']:.2f} hard "
            f"segments a path (all paths), {r[f'{name}_closer_ns']:.0f} ns each for the closer look"
        )


def main(argv: list[str] | None = None) -> int:
    """Print the ratios (and the baseline's)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-src", default=None)
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # the .npz of the path sets
    args = ap.parse_args(argv)
    if args.worker:
        with np.load(args.worker) as f:
            print(json.dumps(measure((f["jittered"], f["late"]), args.repeat)))
        return 0
    sets = path_sets(args.paths)
    _print("this checkout", measure(sets, args.repeat))
    if args.baseline_src:
        import tempfile

        sys.path.insert(0, str(Path(__file__).parent))
        from _versions import importable_src

        env = dict(os.environ, PYTHONPATH=importable_src(args.baseline_src))
        with tempfile.TemporaryDirectory() as tmp:
            # The same paths for both: a baseline's optimiser may find other late paths.
            np.savez(Path(tmp) / "sets.npz", jittered=sets[0], late=sets[1])
            cmd = [sys.executable, __file__, "--worker", str(Path(tmp) / "sets.npz"), "--repeat", str(args.repeat)]
            done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        _print("baseline", json.loads(done.stdout))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
