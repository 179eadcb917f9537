"""A/B seconds per paper-budget run of two versions of the package, interleaved, one core.

On a shared machine the load changes within minutes, so two benchmark runs made one after the other
are not comparable. Here every (algorithm, n) cell runs the baseline version (``--baseline-src``, a
``src`` folder of another checkout) and the installed version in alternating fresh processes, each
doing a warm-up run and then seeds 1..S; the table gives both medians and their ratio, measured in
the same run, for wall and for CPU seconds (the process's own time: the steadier of the two when
other work shares the core).

    taskset -c 1 python benchmarks/ab_time.py --baseline-src /path/to/old/src [--seeds 3] [--n 10]
        [--algorithms acosrar,pso] [--rounds 2] [--scenario paper:1]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np
from _versions import importable_src

SNIPPET = """
import json, sys, time
import numpy as np
from uavplan.optimisers import make_optimiser
from uavplan.problem import PathProblem
from uavplan.scenario import resolve_scenario

name, n, seeds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
sc = resolve_scenario(sys.argv[4], n)
make_optimiser(name, pop_size=20).run(PathProblem(sc), 400, np.random.default_rng(0))
if name == "cmaes":
    import cma  # noqa: F401
out = []
for seed in range(1, seeds + 1):
    c0 = time.process_time()
    res = make_optimiser(name).run(PathProblem(sc), 100_500, np.random.default_rng(seed))
    out.append([res.wall_time, time.process_time() - c0, res.cost])
print(json.dumps(out))
"""


def measure(src: str | None, name: str, n: int, seeds: int, scenario: str = "paper:1") -> list[list[float]]:
    """[[wall s, CPU s, cost] per seed] from a fresh process importing ``uavplan`` from ``src`` (None: installed)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    if src:
        env["PYTHONPATH"] = importable_src(src)
    else:
        env.pop("PYTHONPATH", None)
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET, name, str(n), str(seeds), scenario],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return list(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--baseline-src", required=True)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--n", default="10")
    ap.add_argument("--rounds", type=int, default=2, help="alternations per cell")
    ap.add_argument("--algorithms", default="")
    ap.add_argument("--scenario", default="paper:1", help="paper:N, default or a TOML file (default paper:1)")
    args = ap.parse_args()
    if args.algorithms:
        names = args.algorithms.split(",")
    else:
        from uavplan.optimisers import available

        # OMPL's planners run on a time budget (benchmarks/vs_ompl.py).
        names = available(evaluation_budget=True)
    print(f"{args.scenario}, 100500 evaluations, seeds 1..{args.seeds}, {args.rounds} alternating rounds per cell")
    head = f"{'n':>3} {'algorithm':>9} {'baseline s':>10} {'new s':>8} {'new/baseline':>12}"
    print(head + f" {'base cpu s':>10} {'new cpu s':>9} {'cpu ratio':>9} {'same costs':>10}")
    for n in [int(v) for v in args.n.split(",")]:
        for name in names:
            old_runs, new_runs, same = [], [], True
            for _ in range(args.rounds):
                old = measure(args.baseline_src, name, n, args.seeds, args.scenario)
                new = measure(None, name, n, args.seeds, args.scenario)
                old_runs += old
                new_runs += new
                same = same and [c for *_, c in old] == [c for *_, c in new]
            (mo, co), (mn, cn) = (np.median(np.asarray(r)[:, :2], axis=0).tolist() for r in (old_runs, new_runs))
            print(
                f"{n:>3} {name:>9} {mo:>10.3f} {mn:>8.3f} {mn / mo:>12.2f} {co:>10.3f} {cn:>9.3f} {cn / co:>9.2f}"
                f" {'yes' if same else 'no':>10}",
                flush=True,
            )


if __name__ == "__main__":
    main()
