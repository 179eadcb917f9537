"""ACOSRA_R at the paper budget on a dense map against paper:1 (issue 23's planner target), one process.

The dense map is paper:1 (its DEM, start, goal and cylinders) with ``--buildings`` extra cylinders at random
(radius 1-3 cells, 10-60 m tall: under the band, which starts 100 m above ground, so a path exists; none within
20 cells of the start or the goal). ACOSRA_R runs with the paper's budget (population 500, 200 iterations) on
both, with the spatial index, and, with ``--brute``, on the dense map without it (slow: every segment against
every cylinder). Printed: the optimiser's wall time, the whole plan_path time (with the flight-path checks) and
the ratios to paper:1.

    UAVPLAN_DATA_DIR=/work/shared/data .venv/bin/python benchmarks/dense_planner.py [--buildings 5000] [--brute]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"
# The batch limit guards the numpy backend's (m, segments, K) arrays; the numba kernels do not build them.
os.environ.setdefault("UAVPLAN_MAX_BATCH", str(10**9))

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.geometry import Cylinders  # noqa: E402
from uavplan.planner import plan_path  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario  # noqa: E402
from uavplan.spatial_index import cost_index, set_index_mode  # noqa: E402


def dense_paper1(count: int, seed: int) -> Scenario:
    """paper:1 with ``count`` random buildings (cylinders) added after its own."""
    base = paper_scenario(1)
    t = base.terrain
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1) = t.x_range, t.y_range
    xs: list[float] = []
    ys: list[float] = []
    while len(xs) < count:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if min(np.hypot(x - p[0], y - p[1]) for p in (base.start, base.goal)) > 20.0:
            xs.append(x)
            ys.append(y)
    cx, cy = np.array(xs), np.array(ys)
    top = 60.0
    rows = np.stack([cx, cy, t.height_at(cx, cy), rng.uniform(1.0, 3.0, count), rng.uniform(10.0, top, count)], axis=1)
    obstacles = Cylinders.from_rows(np.concatenate([base.obstacles.rows(), rows]))
    return dataclasses.replace(base, name=f"paper:1+{count}", obstacles=obstacles)


def _run(sc: Scenario, seed: int) -> tuple[float, float, float]:
    """(optimiser wall time, plan_path time, best cost)."""
    t0 = time.perf_counter()
    res = plan_path(sc, "acosrar", seed=seed)
    return res.result.wall_time, time.perf_counter() - t0, float(res.result.cost)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buildings", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--brute", action="store_true", help="also run the dense map without the index (once)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    paper = paper_scenario(1)
    dense = dense_paper1(args.buildings, args.seed)
    t0 = time.perf_counter()
    index = cost_index(dense)
    build = time.perf_counter() - t0
    print(
        f"{dense.name}: index {index.shape[0]}x{index.shape[1]} cells, {index.nbytes / 1e6:.2f} MB, "
        f"built in {build * 1e3:.1f} ms"
    )
    plan_path(paper, "acosrar", pop_size=20, iterations=2, seed=args.seed)  # compile
    plan_path(dense, "acosrar", pop_size=20, iterations=2, seed=args.seed)
    # Best of --repeat rounds alternating the two maps (the machine's load hits both alike).
    ref, idx = (np.inf, np.inf, np.nan), (np.inf, np.inf, np.nan)
    for _ in range(args.repeat):
        ref = min(ref, _run(paper, args.seed))
        idx = min(idx, _run(dense, args.seed))
    print(f"paper:1             optimiser {ref[0]:7.2f} s, plan_path {ref[1]:7.2f} s, cost {ref[2]:.2f}")
    runs = [("index", dense, idx)]
    if args.brute:
        previous = set_index_mode("none")
        try:
            runs.append(("brute force", dense, _run(dense, args.seed)))
        finally:
            set_index_mode(previous)
    for label, sc, got in runs:
        print(
            f"{sc.name} {label:<11} optimiser {got[0]:7.2f} s ({got[0] / ref[0]:.2f}x), plan_path {got[1]:7.2f} s "
            f"({got[1] / ref[1]:.2f}x), cost {got[2]:.2f}"
        )


if __name__ == "__main__":
    main()
