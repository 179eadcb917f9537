"""CMA-ES settings side by side at the paper budget: final cost per seed and seconds per run, one core.

Rows: the batched engine with λ₀ = the population size (the default), the pycma engine with the
same λ₀ (the baseline, measured in the same run: its time ratio is printed), and optionally cma's
own default λ₀ = 4 + ⌊3 ln D⌋ = 14 (``--old``; about 25 s per run).

    taskset -c 1 python benchmarks/cmaes_fairness.py [--case 1] [--seeds 10] [--n 10] [--old]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import cma  # noqa: E402, F401  (imported up front: its import takes seconds and is not part of a run)
import numpy as np  # noqa: E402

from uavplan.optimisers import make_optimiser  # noqa: E402
from uavplan.problem import PathProblem  # noqa: E402
from uavplan.scenario import paper_scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--dem", default=None)
    ap.add_argument("--case", type=int, default=1)
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--old", action="store_true", help="also run cma's default first λ (slow)")
    args = ap.parse_args()
    sc = paper_scenario(args.case, args.n, args.dem)
    settings = {"batch, λ₀ = 500": {}, "pycma, λ₀ = 500": {"engine": "pycma"}}
    if args.old:
        settings["pycma, λ₀ = 14"] = {"engine": "pycma", "cma_popsize": 14}
    make_optimiser("cmaes", pop_size=20).run(PathProblem(sc), 400, np.random.default_rng(0))  # warm-up
    print(f"paper:{args.case}, n = {args.n}, budget 100500, seeds 1..{args.seeds}")
    times: dict[str, float] = {}
    for label, params in settings.items():
        costs, secs = [], []
        for seed in range(1, args.seeds + 1):
            res = make_optimiser("cmaes", **params).run(PathProblem(sc), 100_500, np.random.default_rng(seed))
            costs.append(res.cost)
            secs.append(res.wall_time)
        times[label] = float(np.median(secs))
        print(
            f"{label:<16} mean(1-3) {np.mean(costs[:3]):8.1f}  mean(all) {np.mean(costs):8.1f}  "
            f"median {np.median(costs):8.1f}  median s/run {times[label]:6.3f}",
            flush=True,
        )
        print("    costs: " + " ".join(f"{c:.1f}" for c in costs))
    base = times["pycma, λ₀ = 500"]
    print(f"batch engine time / pycma engine time (same run): {times['batch, λ₀ = 500'] / base:.2f}")


if __name__ == "__main__":
    main()
