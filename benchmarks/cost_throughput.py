"""Throughput of the batched flight cost on paper case 1, against a plain per-path Python loop.

For n = 10, 20 and 30 waypoints, ``--paths`` random genomes (uniform in the encoding bounds) are
decoded and scored by ``evaluate_paths`` with the numba and the numpy backend. The baseline is a
straightforward per-path, per-segment, per-cylinder Python/``math`` implementation of the cost
written here from the spec; it is timed on a subset (``--loop-paths``), its rate extrapolated, and
its numbers checked against the batched cost on that subset.

Everything runs on one core: the thread-count variables are set before numpy is imported.

    UAVPLAN_DATA_DIR=../shared/data .venv/bin/python benchmarks/cost_throughput.py [--paths N] [--dem PATH]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _timing import best_time  # noqa: E402  (benchmarks/, on the path of a script run from there)

from uavplan.cost import evaluate_paths  # noqa: E402
from uavplan.encoding import SphericalEncoding  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario  # noqa: E402
from uavplan.world.terrain import DATA_DIR_ENV, PAPER_DEM_NAME  # noqa: E402

INF = math.inf


# ------------------------------------------------------------------------------------------------
# the baseline: one path at a time, plain Python floats and math


class LoopCost:
    """The flight cost of the spec, evaluated path by path in pure Python."""

    def __init__(self, sc: Scenario) -> None:
        self.elev = sc.terrain.elevation.tolist()
        self.width, self.height = sc.terrain.width, sc.terrain.height
        self.start = tuple(float(v) for v in sc.start)
        self.goal = tuple(float(v) for v in sc.goal)
        self.zmin, self.zmax = sc.altitude
        c = sc.cost
        self.weights = c.weights
        self.turn_max, self.climb_max = c.turn_max_deg, c.climb_max_deg
        o = sc.obstacles
        self.cyl = [
            (
                float(x),
                float(y),
                float(b),
                float(b + h),
                float(r + c.uav_size),
                float(r + c.uav_size + c.danger_distance),
            )
            for x, y, b, r, h in zip(o.cx, o.cy, o.base, o.radius, o.height, strict=True)
        ]

    def ground(self, x: float, y: float) -> float:
        col = min(max(math.floor(x + 0.5) - 1, 0), self.width - 1)
        row = min(max(math.floor(y + 0.5) - 1, 0), self.height - 1)
        return self.elev[row][col]

    def segment_threat(self, x0: float, y0: float, z0: float, dx: float, dy: float, dz: float) -> float:
        """Σ over cylinders for one segment; inf when it meets a solid cylinder of radius R + D."""
        total = 0.0
        for cx, cy, base, top, r_hit, r_ring in self.cyl:
            # Part of the segment (parameter t in [lo, hi]) inside the height band.
            if dz == 0.0:
                if z0 < base or z0 > top:
                    continue
                lo, hi = 0.0, 1.0
            else:
                ta, tb = (base - z0) / dz, (top - z0) / dz
                lo, hi = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
                if lo > hi:
                    continue
            # Closest horizontal approach to the axis on [lo, hi].
            wx, wy = x0 - cx, y0 - cy
            a = dx * dx + dy * dy
            t = -(wx * dx + wy * dy) / a if a > 0.0 else lo
            t = min(max(t, lo), hi)
            d = math.hypot(wx + t * dx, wy + t * dy)
            if d <= r_hit:
                return INF
            if d < r_ring:
                total += r_ring - d
        return total

    def __call__(self, waypoints: list[list[float]]) -> tuple[float, float, float, float, float]:
        pts = [self.start, *waypoints, self.goal]
        xs = [p[0] for p in pts]
        ys = [p[1] for p in pts]
        zs = [p[2] + self.ground(p[0], p[1]) for p in pts]
        nseg = len(pts) - 1
        seg = [(xs[i + 1] - xs[i], ys[i + 1] - ys[i], zs[i + 1] - zs[i]) for i in range(nseg)]

        length = 0.0
        for dx, dy, dz in seg:
            length += math.sqrt(dx * dx + dy * dy + dz * dz)

        threat = 0.0
        for i, (dx, dy, dz) in enumerate(seg):
            threat += self.segment_threat(xs[i], ys[i], zs[i], dx, dy, dz)
            if threat == INF:
                break

        altitude = 0.0
        mid = 0.5 * (self.zmin + self.zmax)
        for w in waypoints:
            z = w[2]
            altitude += abs(z - mid) if self.zmin <= z <= self.zmax else INF

        smooth = 0.0
        for i in range(nseg - 1):
            # Horizontal projections; a zero one borrows the nearest non-zero one before / after.
            j = i
            while j > 0 and seg[j][0] == 0.0 and seg[j][1] == 0.0:
                j -= 1
            k = i + 1
            while k < nseg - 1 and seg[k][0] == 0.0 and seg[k][1] == 0.0:
                k += 1
            ax, ay = seg[j][0], seg[j][1]
            bx, by = seg[k][0], seg[k][1]
            turn = math.degrees(math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by))
            if turn > self.turn_max:
                smooth += turn
            # Climb angles: each segment's own rise over its (possibly borrowed) projection length.
            c1 = math.degrees(math.atan2(seg[i][2], math.hypot(ax, ay)))
            c2 = math.degrees(math.atan2(seg[i + 1][2], math.hypot(bx, by)))
            if abs(c2 - c1) > self.climb_max:
                smooth += abs(c2 - c1)

        b1, b2, b3, b4 = self.weights
        total = INF if INF in (threat, altitude) else b1 * length + b2 * threat + b3 * altitude + b4 * smooth
        return total, length, threat, altitude, smooth


# ------------------------------------------------------------------------------------------------


def _agreement(batched, loop_terms: np.ndarray, w: np.ndarray, sc: Scenario) -> tuple[int, int, int]:
    """Compare the loop with the batched cost: (paths compared, mismatches, smoothness-only
    differences on paths with a zero-length horizontal projection)."""
    names = ("total", "length", "threat", "altitude", "smoothness")
    pts = np.concatenate([np.broadcast_to(sc.start, (len(w), 1, 3)), w, np.broadcast_to(sc.goal, (len(w), 1, 3))], 1)
    has_zero = np.any(np.all(np.diff(pts[..., :2], axis=1) == 0.0, axis=2), axis=1)

    def same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        both_inf = np.isinf(a) & np.isinf(b)
        with np.errstate(invalid="ignore"):
            close = np.isclose(a, b, rtol=1e-9, atol=1e-9)
        return both_inf | close

    ok = {k: same(np.asarray(getattr(batched, k)), loop_terms[:, i]) for i, k in enumerate(names)}
    core = ok["length"] & ok["threat"] & ok["altitude"]
    full = core & ok["smoothness"] & ok["total"]
    # A smoothness difference (and the total difference it causes) on a path with a vertical
    # segment is the known climb-rule mismatch; anything else is a real disagreement.
    explained = core & ~ok["smoothness"] & has_zero
    return len(w), int((~full & ~explained).sum()), int(explained.sum())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=100_000, help="random paths per waypoint count (default 100000)")
    ap.add_argument("--loop-paths", type=int, default=2000, help="paths timed with the Python loop (default 2000)")
    ap.add_argument("--dem", type=Path, default=None, help=f"{PAPER_DEM_NAME} or its folder (default ${DATA_DIR_ENV})")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--waypoints", type=int, nargs="+", default=[10, 20, 30])
    args = ap.parse_args(argv)

    dem = args.dem
    if dem is None and os.environ.get(DATA_DIR_ENV):
        dem = Path(os.environ[DATA_DIR_ENV])
    if dem is not None and dem.is_dir():
        dem = dem / PAPER_DEM_NAME
    try:
        base = paper_scenario(1, 10, dem)
    except Exception as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    m, m_loop = args.paths, min(args.loop_paths, args.paths)
    rng = np.random.default_rng(args.seed)
    print(
        f"flight cost throughput on {base.name} ({base.terrain.width}x{base.terrain.height} DEM, "
        f"{base.obstacles.count} cylinders), {m} random decoded paths per n, one core"
    )
    print("numba warm-up (compile or load the cache): ", end="", flush=True)
    t0 = time.perf_counter()
    evaluate_paths(base, SphericalEncoding.for_scenario(base).decode(np.zeros((2, 30))), backend="numba")
    print(f"{time.perf_counter() - t0:.2f} s")
    header = (
        f"{'n':>3}  {'numba paths/s':>14}  {'numpy paths/s':>14}  {'loop paths/s':>13}  "
        f"{'numba/loop':>10}  {'numpy/loop':>10}  {'numba/numpy':>11}  {'feasible':>8}"
    )
    print(header)
    print("-" * len(header))
    checks = []
    for n in args.waypoints:
        sc = base.with_waypoints(n)
        enc = SphericalEncoding.for_scenario(sc)
        w = enc.decode(rng.uniform(enc.lower, enc.upper, size=(m, enc.dim)))
        evaluate_paths(sc, w[:64], backend="numba", check=False)
        t_numba = best_time(lambda sc=sc, w=w: evaluate_paths(sc, w, backend="numba", check=False), 3)
        t_numpy = best_time(lambda sc=sc, w=w: evaluate_paths(sc, w, backend="numpy", check=False), 1)
        res = evaluate_paths(sc, w, backend="numba", check=False)
        res_np = evaluate_paths(sc, w, backend="numpy", check=False)
        if not np.array_equal(np.isinf(res.total), np.isinf(res_np.total)) or not np.allclose(
            res.total[res.feasible], res_np.total[res.feasible], rtol=1e-12, atol=0
        ):
            print(f"n = {n}: numba and numpy backends DISAGREE", file=sys.stderr)
            return 1
        loop = LoopCost(sc)
        sub = w[:m_loop]
        sub_list = sub.tolist()
        t0 = time.perf_counter()
        loop_terms = np.array([loop(p) for p in sub_list])
        t_loop = time.perf_counter() - t0
        checks.append((n, *_agreement(evaluate_paths(sc, sub, backend="numba"), loop_terms, sub, sc)))
        r_numba, r_numpy, r_loop = m / t_numba, m / t_numpy, m_loop / t_loop
        print(
            f"{n:>3}  {r_numba:>14,.0f}  {r_numpy:>14,.0f}  {r_loop:>13,.0f}  {r_numba / r_loop:>9.0f}x  "
            f"{r_numpy / r_loop:>9.1f}x  {r_numba / r_numpy:>10.1f}x  {res.feasible.mean():>8.2%}"
        )
    print(f"(loop rate measured on {m_loop} paths per n and extrapolated; numba best of 3 runs, numpy 1 run)")
    status = 0
    for n, compared, bad, explained in checks:
        line = f"n = {n}: loop vs batched on {compared} paths: {compared - bad - explained} agree (rtol 1e-9)"
        if explained:
            line += (
                f", {explained} differ only in smoothness, all on paths with a zero-length horizontal projection "
                "(climb-angle rule for vertical segments, see tests/test_cost.py xfail)"
            )
        if bad:
            line += f", {bad} UNEXPLAINED mismatches"
            status = 1
        print(line)
    return status


if __name__ == "__main__":
    sys.exit(main())
