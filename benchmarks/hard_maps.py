"""Success rate and time per run on the hard-but-feasible family (issue 20), baseline against this version.

Every seed of :mod:`uavplan.hardmaps` (rugged terrain of about 840 m relief, obstacle margin 8 m, ground
clearance 100 m, one winding valley that holds a feasible path) is written as a TOML scenario with its .npy DEM,
so that both versions read the very same user scenario. Each version plans every seed in a fresh process
(``--baseline-src``: the ``src`` folder of another checkout, e.g. main; the other: the installed package) with
the planner's defaults; a run succeeds when it returns a path the flight cost calls feasible. The table gives
the share of seeds with a feasible path, the median seconds per run and the median cost of the feasible paths,
both versions measured in the same run, and how many of 10,000 repaired random candidates (the paper's start)
are feasible on each map.

    nice -n 5 python benchmarks/hard_maps.py --baseline-src /work/main/src [--seeds 20] [--algorithms acosrar]
        [--ompl]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _versions import importable_src

from uavplan.hardmaps import hard_scenario, write_scenario_files

SNIPPET = """
import json, sys, time
import numpy as np
from uavplan.cost import evaluate_paths
from uavplan.errors import UavplanError
from uavplan.planner import plan_path
from uavplan.problem import PathProblem
from uavplan.scenario import resolve_scenario

algorithm, files = sys.argv[1], sys.argv[2:]
out = []
for seed, path in enumerate(files):
    sc = resolve_scenario(path)
    random_feasible = None
    if algorithm == "acosrar":  # once per map: the paper's start, 10,000 repaired random candidates
        pb = PathProblem(sc)
        x = pb.sample_initial(10_000, np.random.default_rng(seed))
        random_feasible = int(np.isfinite(evaluate_paths(sc, pb.encoding.decode(x), check=False).total).sum())
    t0 = time.perf_counter()
    try:
        plan = plan_path(sc, algorithm, seed=seed + 1, smoothing="none")
        cost = float(evaluate_paths(sc, np.asarray(plan.points)[1:-1][None]).total[0])
        error = None
    except UavplanError as exc:
        cost, error = float("inf"), str(exc)
    out.append({"seconds": time.perf_counter() - t0, "cost": cost if np.isfinite(cost) else None, "error": error,
                "random_feasible": random_feasible})
print(json.dumps(out))
"""


def measure(src: str | None, algorithm: str, files: list[Path]) -> list[dict[str, object]]:
    """One record per map from a fresh process importing ``uavplan`` from ``src`` (None: the installed one)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    if src:
        env["PYTHONPATH"] = importable_src(src)
    else:
        env.pop("PYTHONPATH", None)
    proc = subprocess.run(
        [sys.executable, "-c", SNIPPET, algorithm, *map(str, files)], capture_output=True, text=True, env=env
    )
    if proc.returncode != 0:
        raise SystemExit(f"{src or 'installed'} {algorithm}: {proc.stderr.strip().splitlines()[-1]}")
    return list(json.loads(proc.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--baseline-src", required=True)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--algorithms", default="acosrar")
    ap.add_argument("--ompl", action="store_true", help="also BIT* (ompl-bitstar) with its default time")
    args = ap.parse_args()
    algorithms = [a for a in args.algorithms.split(",") if a] + (["ompl-bitstar"] if args.ompl else [])
    with tempfile.TemporaryDirectory() as tmp:
        files = [write_scenario_files(hard_scenario(seed), tmp) for seed in range(args.seeds)]
        relief = [float(np.ptp(hard_scenario(seed).terrain.elevation)) for seed in range(args.seeds)]
        print(f"{args.seeds} maps hard:0..hard:{args.seeds - 1}, relief {min(relief):.0f}-{max(relief):.0f} m")
        print(f"{'algorithm':<14} {'version':<9} {'feasible':>9} {'s/run':>7} {'median cost':>12}  first error")
        for algorithm in algorithms:
            rows = {}
            for label, src in (("baseline", args.baseline_src), ("this", None)):
                rows[label] = measure(src, algorithm, files)
            for label, recs in rows.items():
                ok = [r for r in recs if r["cost"] is not None]
                secs = float(np.median([float(r["seconds"]) for r in recs]))  # type: ignore[arg-type]
                cost = f"{np.median([float(r['cost']) for r in ok]):.1f}" if ok else "-"  # type: ignore[arg-type]
                err = next((str(r["error"]) for r in recs if r["error"]), "")
                if label == "baseline" and ok:
                    found = ", ".join(f"hard:{i}" for i, r in enumerate(recs) if r["cost"] is not None)
                    err = f"feasible on {found}; {err}"
                print(f"{algorithm:<14} {label:<9} {len(ok):>3}/{len(recs):<5} {secs:>7.2f} {cost:>12}  {err[:90]}")
            randoms = [r["random_feasible"] for r in rows["this"] if r["random_feasible"] is not None]
            if randoms:
                print(f"feasible among 10,000 repaired random candidates per map: max {max(randoms)}")  # type: ignore[type-var]
            base_ok = sum(r["cost"] is not None for r in rows["baseline"])
            new_ok = sum(r["cost"] is not None for r in rows["this"])
            print(f"{algorithm}: success {new_ok / len(files):.0%} against {base_ok / len(files):.0%} (baseline)")


if __name__ == "__main__":
    main()
