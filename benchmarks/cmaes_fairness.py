"""CMA-ES restart settings side by side at the paper budget: final cost per seed and seconds per run, one core.

Settings (``--settings``):

- ``bipop``: the default (cma's BIPOP: first run at cma's λ, uncapped; large regime from the
  population size; runs also end when a feasible generation agrees to tolfun_rel = 1e-4);
  ``bipop-rel3`` / ``bipop-rel5``: the same with tolfun_rel 1e-3 / 1e-5.
- ``bipop-quarter``: the default before (first run capped at 1/4 of the budget, tolfun_rel off);
  ``bipop-half`` / ``bipop-tenth`` / ``bipop-full``: the cap at 1/2, 1/10 or none (cma's BIPOP with
  its absolute tolerances only); ``bipop-def``: large regime from 2 λ_def as in cma
  (``bipop-def-rel``: with tolfun_rel).
- ``ipop500``: IPOP with λ₀ = the population size (the default before BIPOP), ``ipop500-rel`` with
  tolfun_rel; ``ipop-def``: IPOP with cma's λ₀ = 4 + ⌊3 ln D⌋ (5-11 s per run); ``pycma500``: the
  pycma engine, IPOP, λ₀ = 500.

Settings with tolfun_rel off give the numbers of the code before it for a fixed seed, except
small-λ runs at n = 30 (cma's lazy eigendecomposition). For every seed the CMA-ES runs (regime, λ,
evaluations, best cost) are printed. Seconds per run are wall time and, robust to the other users of
a shared machine, the process's CPU time.

    taskset -c 1 python benchmarks/cmaes_fairness.py [--case 1] [--seeds 3] [--n 10,20,30] [--settings ...]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import cma  # noqa: E402, F401  (imported up front: its import takes seconds and is not part of a run)
import numpy as np  # noqa: E402

from uavplan.optimisers import make_optimiser  # noqa: E402
from uavplan.optimisers.cmaes import default_popsize  # noqa: E402
from uavplan.problem import PathProblem  # noqa: E402
from uavplan.scenario import paper_scenario  # noqa: E402


def lam_default(n: int) -> int:
    """cma's default λ for n waypoints (D = 3n)."""
    return default_popsize(3 * n)


# named settings: label -> overrides of make_optimiser("cmaes", ...), given n
OFF = {"tolfun_rel": 0.0}  # cma's absolute tolerances only (every default before tolfun_rel)
SETTINGS = {
    "ipop500": lambda n: {"restarts": "ipop", **OFF},
    "ipop500-rel": lambda n: {"restarts": "ipop"},
    "ipop-def": lambda n: {"restarts": "ipop", "cma_popsize": lam_default(n), **OFF},
    "bipop": lambda n: {"restarts": "bipop"},
    "bipop-rel3": lambda n: {"restarts": "bipop", "tolfun_rel": 1e-3},
    "bipop-rel5": lambda n: {"restarts": "bipop", "tolfun_rel": 1e-5},
    "bipop-quarter": lambda n: {"restarts": "bipop", "bipop_first_share": 0.25, **OFF},
    "bipop-def": lambda n: {"restarts": "bipop", "bipop_large0": 2 * lam_default(n), **OFF},
    "bipop-def-rel": lambda n: {"restarts": "bipop", "bipop_large0": 2 * lam_default(n)},
    "bipop-half": lambda n: {"restarts": "bipop", "bipop_first_share": 0.5, **OFF},
    "bipop-full": lambda n: {"restarts": "bipop", **OFF},
    "bipop-tenth": lambda n: {"restarts": "bipop", "bipop_first_share": 0.1, **OFF},
    "pycma500": lambda n: {"restarts": "ipop", "engine": "pycma", **OFF},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--dem", default=None)
    ap.add_argument("--case", type=int, default=1)
    ap.add_argument("--n", default="10", help="waypoint counts, comma-separated (e.g. 10,20,30)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument(
        "--settings",
        default="ipop500,bipop-quarter,bipop",
        help=f"comma-separated, from {', '.join(SETTINGS)} (ipop-def: cma's λ₀ = 4 + ⌊3 ln D⌋, about 5-25 s/run)",
    )
    args = ap.parse_args()
    make_optimiser("cmaes", pop_size=20).run(  # warm-up (numba, cma import)
        PathProblem(paper_scenario(args.case, 10, args.dem)), 400, np.random.default_rng(0)
    )
    for n in (int(v) for v in args.n.split(",")):
        sc = paper_scenario(args.case, n, args.dem)
        print(f"paper:{args.case}, n = {n} (D = {3 * n}), budget 100500, seeds 1..{args.seeds}", flush=True)
        for label in args.settings.split(","):
            params = SETTINGS[label](n)
            costs, secs, cpu, runs = [], [], [], []
            for seed in range(1, args.seeds + 1):
                t0 = time.process_time()
                res = make_optimiser("cmaes", **params).run(PathProblem(sc), 100_500, np.random.default_rng(seed))
                cpu.append(time.process_time() - t0)
                costs.append(res.cost)
                secs.append(res.wall_time)
                runs.append(res.info.get("cma_runs", []))
            print(
                f"  {label:<13} mean(1-3) {np.mean(costs[:3]):8.1f}  mean(all) {np.mean(costs):8.1f}  "
                f"std {np.std(costs, ddof=1) if len(costs) > 1 else 0.0:7.1f}  "
                f"median {np.median(costs):8.1f}  median s/run {np.median(secs):6.3f} (CPU {np.median(cpu):6.3f})",
                flush=True,
            )
            print("      costs: " + " ".join(f"{c:.1f}" for c in costs))
            for seed, rr in enumerate(runs, 1):
                desc = " ".join(f"{r['regime'][0]}{r['popsize']}:{r['evaluations']}>{r['best']:.0f}" for r in rr)
                print(f"      seed {seed} runs (regime λ:evaluations>best): {desc}")


if __name__ == "__main__":
    main()
