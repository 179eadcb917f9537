"""Throughput of the violation measure (issue 20) against its numpy reference and the flight cost, one core.

On ``default`` (margins, ground clearance) and a member of the hard family (rugged ground, every random path
infeasible), ``--paths`` repaired random paths are scored by ``path_violation`` with the numba kernel and the
numpy reference, and by ``evaluate_paths`` (the numba cost); each rate is the best of ``--repeats``, all measured
in the same run, and the two backends are checked equal to rounding. A third map, ``dense``, is paper:1 in flight
mode with 5,000 random cylinders up to 250 m tall (``dense_planner.py --top 250 --flight``): many in the way.
``--baseline-src DIR`` scores the same paths with this checkout's and another checkout's numba kernel, each in
child processes (twice, alternating; the best), and prints both rates and their ratio.

    nice -n 5 python benchmarks/violation_throughput.py [--paths 20000] [--repeats 3] [--baseline-src OTHER/src]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.cost import evaluate_paths, path_violation  # noqa: E402
from uavplan.hardmaps import hard_scenario  # noqa: E402
from uavplan.problem import PathProblem  # noqa: E402
from uavplan.scenario import Scenario, default_scenario  # noqa: E402


def best_rate(fn: Callable[[], object], paths: int, repeats: int) -> float:
    """Paths per second of the fastest of ``repeats`` calls."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return paths / best


def scenarios() -> list[Scenario]:
    """The maps of the table."""
    import dataclasses
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from dense_planner import dense_paper1

    dense = dataclasses.replace(dense_paper1(5000, 1, top=250.0), mode="flight", name="dense")
    return [default_scenario(), hard_scenario(0), dense]


def violation_rates(maps: list[Scenario], paths: dict[str, np.ndarray], repeats: int) -> dict[str, float]:
    """The numba violation measure's paths/s on each map's paths (for a baseline's child process too)."""
    out = {}
    for sc in maps:
        w = paths[sc.name]
        path_violation(sc, w[:4], check=False)  # compile (or load) the kernels before timing
        out[sc.name] = best_rate(lambda s=sc, p=w: path_violation(s, p, check=False, backend="numba"), len(w), repeats)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline-src", default=None)
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # the .npz of the paths
    args = ap.parse_args()
    if args.worker:
        with np.load(args.worker) as f:
            print(json.dumps(violation_rates(scenarios(), {k: f[k] for k in f.files}, args.repeats)))
        return
    maps = scenarios()
    paths = {}
    for sc in maps:
        pb = PathProblem(sc)
        paths[sc.name] = pb.encoding.decode(pb.sample_initial(args.paths, np.random.default_rng(1)))
    # In this process: the ratios to the numpy reference and to the cost, measured alike.
    here = violation_rates(maps, paths, args.repeats)
    child: dict[str, float] = {}
    base: dict[str, float] = {}
    if args.baseline_src:
        import subprocess
        import sys
        import tempfile
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).parent))
        from _versions import importable_src

        own = str(Path(__file__).resolve().parents[1] / "src")
        with tempfile.TemporaryDirectory() as tmp:
            np.savez(Path(tmp) / "paths.npz", **paths)
            cmd = [sys.executable, __file__, "--worker", str(Path(tmp) / "paths.npz"), "--repeats", str(args.repeats)]
            # Both versions in child processes alike (same paths, same state), twice each, alternating: the best.
            rates: dict[str, list[dict[str, float]]] = {"here": [], "base": []}
            for _ in range(2):
                for key, src in (("here", own), ("base", args.baseline_src)):
                    env = dict(os.environ, PYTHONPATH=importable_src(src))
                    done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
                    rates[key].append(json.loads(done.stdout.strip().splitlines()[-1]))
        child = {k: max(r[k] for r in rates["here"]) for k in here}
        base = {k: max(r[k] for r in rates["base"]) for k in here}
    head = f"{'scenario':<10} {'feasible':>8} {'violation numba':>16} {'numpy':>10} {'ratio':>7}"
    print(f"{head} {'cost numba':>11} {'ratio':>7}" + ("   child: this    baseline  speed-up" if base else ""))
    for sc in maps:
        w = paths[sc.name]
        small = w[: max(args.paths // 10, 1)]  # the reference is slow: a tenth of the paths
        evaluate_paths(sc, w[:4], check=False)
        fast = path_violation(sc, small, check=False, backend="numba")
        ref = path_violation(sc, small, check=False, backend="numpy")
        for name in ("keep_out", "below", "above"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-9)
        numba_rate = here[sc.name]
        numpy_rate = best_rate(
            lambda s=sc, p=small: path_violation(s, p, check=False, backend="numpy"), small.shape[0], 1
        )
        cost_rate = best_rate(lambda s=sc, p=w: evaluate_paths(s, p, check=False), args.paths, args.repeats)
        share = evaluate_paths(sc, w, check=False).feasible.mean()
        row = f"{sc.name:<10} {share:>8.1%} {numba_rate:>12,.0f} p/s {numpy_rate:>6,.0f} p/s"
        row += f" {numba_rate / numpy_rate:>6.1f}x {cost_rate:>7,.0f} p/s {numba_rate / cost_rate:>6.2f}x"
        if base:
            row += f"   {child[sc.name]:>8,.0f} {base[sc.name]:>8,.0f} p/s {child[sc.name] / base[sc.name]:>6.2f}x"
        print(row)


if __name__ == "__main__":
    main()
