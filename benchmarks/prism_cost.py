"""Throughput of the flight cost with N square prisms against N cylinders of the same footprint area.

On paper case 1's map (its own cylinders removed), N obstacles are placed at the same random centres
(seeded), either as cylinders of radius r or as axis-aligned square prisms of side r·√π (the same area), with
the same base and height. The same random decoded paths are scored by both, in the same run, with the numba
backend (and, on fewer paths, the numpy one); the ratio prism time / cylinder time is printed per N. There is
no spatial index (each segment visits every obstacle's bbox test), so the ratio is the per-obstacle price.

Everything runs on one core: the thread-count variables are set before numpy is imported.

    UAVPLAN_DATA_DIR=../shared/data .venv/bin/python benchmarks/prism_cost.py [--paths M] [--counts 8 100 1000]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _timing import best_time  # noqa: E402  (benchmarks/, on the path of a script run from there)

from uavplan.cost import evaluate_paths  # noqa: E402
from uavplan.encoding import SphericalEncoding  # noqa: E402
from uavplan.geometry import Cylinders, Prisms  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario  # noqa: E402
from uavplan.world.terrain import DATA_DIR_ENV, PAPER_DEM_NAME  # noqa: E402


def obstacle_pair(base: Scenario, count: int, rng: np.random.Generator) -> tuple[Scenario, Scenario]:
    """The map with ``count`` cylinders, and with ``count`` square prisms of the same areas, centres and bands;
    obstacles whose keep-out solid would hold the start or the goal are moved elsewhere."""
    (x0, x1), (y0, y1) = base.terrain.x_range, base.terrain.y_range
    # about 3 % of the map covered whatever N (so that most paths are scored to their end)
    radius = 0.1 * min(x1 - x0, y1 - y0) / math.sqrt(count)
    half = 0.5 * radius * math.sqrt(math.pi)
    reach = radius + base.cost.uav_size + base.cost.danger_distance
    centres: list[tuple[float, float]] = []
    while len(centres) < count:
        cx, cy = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if min(math.hypot(cx - p[0], cy - p[1]) for p in (base.start, base.goal)) > 1.5 * reach:
            centres.append((cx, cy))
    xy = np.array(centres)
    ground = base.terrain.height_at(xy[:, 0], xy[:, 1])
    bottom, height = ground - 50.0, np.full(count, 400.0)
    cylinders = Cylinders.from_rows(np.column_stack([xy, bottom, np.full(count, radius), height]))
    squares = [
        [[[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half], [cx - half, cy + half]]]
        for cx, cy in centres
    ]
    prisms = Prisms.from_footprints(squares, bottom, height)
    return replace(base, obstacles=cylinders), replace(base, obstacles=Cylinders.from_rows([]), prisms=prisms)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000, help="random paths scored by numba (default 20000)")
    ap.add_argument("--numpy-paths", type=int, default=300, help="paths scored by numpy (default 300; 0: skip)")
    ap.add_argument("--counts", type=int, nargs="+", default=[8, 100, 1000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dem", type=Path, default=None, help=f"{PAPER_DEM_NAME} or its folder (default ${DATA_DIR_ENV})")
    args = ap.parse_args(argv)
    dem = args.dem
    if dem is None and os.environ.get(DATA_DIR_ENV):
        dem = Path(os.environ[DATA_DIR_ENV])
    if dem is not None and dem.is_dir():
        dem = dem / PAPER_DEM_NAME
    try:
        base = replace(paper_scenario(1, 10, dem), obstacles=Cylinders.from_rows([]))
    except Exception as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    enc = SphericalEncoding.for_scenario(base)
    rng = np.random.default_rng(args.seed)
    genomes = rng.uniform(enc.lower, enc.upper, size=(args.paths, enc.dim))
    w = np.ascontiguousarray(enc.decode(genomes))
    print(f"paper case 1 map, {args.paths} random paths of {base.n_waypoints} waypoints, numba backend, 1 core")
    print(f"{'N':>6} {'cylinders paths/s':>18} {'prisms paths/s':>15} {'ratio':>7} {'feasible cyl/prism':>19}", end="")
    print(f" {'numpy ratio':>12}" if args.numpy_paths else "")
    for count in args.counts:
        cyl, pri = obstacle_pair(base, count, np.random.default_rng(args.seed + count))
        for sc in (cyl, pri):
            evaluate_paths(sc, w[:10], backend="numba")  # compile / load the kernels outside the timing
        t_cyl = best_time(lambda sc=cyl: evaluate_paths(sc, w, backend="numba", check=False), args.repeat)
        t_pri = best_time(lambda sc=pri: evaluate_paths(sc, w, backend="numba", check=False), args.repeat)
        f_cyl = float(evaluate_paths(cyl, w, backend="numba", check=False).feasible.mean())
        f_pri = float(evaluate_paths(pri, w, backend="numba", check=False).feasible.mean())
        line = f"{count:>6} {args.paths / t_cyl:>18.0f} {args.paths / t_pri:>15.0f} {t_pri / t_cyl:>7.2f}"
        line += f" {f_cyl:>9.3f}/{f_pri:.3f}"
        if args.numpy_paths:
            sub = w[: args.numpy_paths]
            n_cyl = best_time(lambda sc=cyl, sub=sub: evaluate_paths(sc, sub, backend="numpy", check=False), 1)
            n_pri = best_time(lambda sc=pri, sub=sub: evaluate_paths(sc, sub, backend="numpy", check=False), 1)
            line += f" {n_pri / n_cyl:>12.1f}"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
