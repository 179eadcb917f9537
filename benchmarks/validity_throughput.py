"""Validity checks per second: the numpy batch reference, the compiled batch loop, one call per check from
Python (what OMPL's callbacks do) and inside OMPL planners (checks counted in the callbacks over planner time).

    nice -n 10 python benchmarks/validity_throughput.py [--scenario paper:3] [--metric] [--checks 20000] [--time 1.0]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from uavplan.sampling.validity import ValidityModel
from uavplan.scenario import resolve_scenario


def _rate(fn: Callable[[], object], count: int) -> float:
    tic = time.perf_counter()
    fn()
    return count / (time.perf_counter() - tic)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper:3")
    ap.add_argument("--metric", action="store_true", help="a paper case in metres")
    ap.add_argument("--checks", type=int, default=20000)
    ap.add_argument("--time", type=float, default=1.0)
    ap.add_argument("--dem", default=None)
    args = ap.parse_args()
    sc = resolve_scenario(args.scenario, 10, args.dem, metric=args.metric)
    model = ValidityModel.of(sc)
    rng = np.random.default_rng(0)
    m = args.checks
    t = sc.terrain
    ranges = (t.x_range, t.y_range, model.z_bounds())
    a = np.column_stack([rng.uniform(lo, hi, m) for lo, hi in ranges])
    b = a + rng.normal(0, 50, a.shape) * [t.cell, t.cell, 1.0]  # motions of about 70 cells, as a tree's edges
    b[:, 0], b[:, 1] = t.clamp(b[:, 0], b[:, 1])
    model.motions_valid(a[:2], b[:2])
    model.state_valid(*a[0])
    model.motion_valid(*a[0], *b[0])
    print(f"{sc.name}{' (metric)' if t.metric else ''}, {m} random states / motions of ~70 cells")
    print(f"states, numpy batch:            {_rate(lambda: model.states_valid(a), m):>12,.0f} /s")
    print(f"states, one Python call each:   {_rate(lambda: [model.state_valid(*p) for p in a], m):>12,.0f} /s")
    print(f"motions, numpy batch reference: {_rate(lambda: model.segments_valid(a, b), m):>12,.0f} /s")
    print(f"motions, compiled batch:        {_rate(lambda: model.motions_valid(a, b), m):>12,.0f} /s")
    pairs = list(zip(a, b, strict=True))
    per_call = _rate(lambda: [model.motion_valid(*p, *q) for p, q in pairs], m)
    print(f"motions, one Python call each:  {per_call:>12,.0f} /s")
    try:
        from uavplan.sampling.ompl_planner import PLANNERS, OmplUnavailableError, planner_class, solve
    except ImportError:
        return
    for key in PLANNERS:
        try:
            planner_class(key)
        except OmplUnavailableError as exc:
            print(f"ompl-{key}: {exc}")
            continue
        sol = solve(sc, key, time_s=args.time, seed=1, model=model)
        print(
            f"inside OMPL {key:<16} {sol.checks_per_s:>12,.0f} checks/s "
            f"({sol.state_checks} states + {sol.motion_checks} motions in {sol.solve_s + sol.simplify_s:.2f} s)"
        )


if __name__ == "__main__":
    main()
