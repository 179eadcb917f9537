"""Throughput of the violation measure (issue 20) against its numpy reference and the flight cost, one core.

On ``default`` (margins, ground clearance) and a member of the hard family (rugged ground, every random path
infeasible), ``--paths`` repaired random paths are scored by ``path_violation`` with the numba kernel and the
numpy reference, and by ``evaluate_paths`` (the numba cost); each rate is the best of ``--repeats``, all measured
in the same run, and the two backends are checked equal to rounding.

    nice -n 5 python benchmarks/violation_throughput.py [--paths 20000] [--repeats 3]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.cost import evaluate_paths, path_violation  # noqa: E402
from uavplan.hardmaps import hard_scenario  # noqa: E402
from uavplan.problem import PathProblem  # noqa: E402
from uavplan.scenario import default_scenario  # noqa: E402


def best_rate(fn: Callable[[], object], paths: int, repeats: int) -> float:
    """Paths per second of the fastest of ``repeats`` calls."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return paths / best


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    head = f"{'scenario':<10} {'feasible':>8} {'violation numba':>16} {'numpy':>10} {'ratio':>7}"
    print(f"{head} {'cost numba':>11} {'ratio':>7}")
    for sc in (default_scenario(), hard_scenario(0)):
        pb = PathProblem(sc)
        w = pb.encoding.decode(pb.sample_initial(args.paths, np.random.default_rng(1)))
        small = w[: max(args.paths // 10, 1)]  # the reference is slow: a tenth of the paths
        path_violation(sc, w[:4], check=False)  # compile (or load) the kernels before timing
        evaluate_paths(sc, w[:4], check=False)
        fast = path_violation(sc, small, check=False, backend="numba")
        ref = path_violation(sc, small, check=False, backend="numpy")
        for name in ("keep_out", "below", "above"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-9)
        numba_rate = best_rate(
            lambda s=sc, p=w: path_violation(s, p, check=False, backend="numba"), args.paths, args.repeats
        )
        numpy_rate = best_rate(
            lambda s=sc, p=small: path_violation(s, p, check=False, backend="numpy"), small.shape[0], 1
        )
        cost_rate = best_rate(lambda s=sc, p=w: evaluate_paths(s, p, check=False), args.paths, args.repeats)
        share = evaluate_paths(sc, w, check=False).feasible.mean()
        row = f"{sc.name:<10} {share:>8.1%} {numba_rate:>12,.0f} p/s {numpy_rate:>6,.0f} p/s"
        print(f"{row} {numba_rate / numpy_rate:>6.1f}x {cost_rate:>7,.0f} p/s {numba_rate / cost_rate:>6.2f}x")


if __name__ == "__main__":
    main()
