"""Validity checks per second: the numpy batch reference, the compiled batch loop, one call per check from
Python (what OMPL's callbacks do) and inside OMPL planners (checks counted in the callbacks over planner time).

    nice -n 10 python benchmarks/validity_throughput.py [--case 3] [--checks 20000] [--time 1.0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uavplan.sampling.validity import ValidityModel
from uavplan.scenario import paper_scenario


def _rate(fn, count: int) -> float:  # type: ignore[no-untyped-def]
    tic = time.perf_counter()
    fn()
    return count / (time.perf_counter() - tic)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=3)
    ap.add_argument("--checks", type=int, default=20000)
    ap.add_argument("--time", type=float, default=1.0)
    ap.add_argument("--dem", default=None)
    args = ap.parse_args()
    sc = paper_scenario(args.case, 10, args.dem)
    model = ValidityModel.of(sc)
    rng = np.random.default_rng(0)
    m = args.checks
    zlo, zhi = model.z_bounds()
    a = np.column_stack([rng.uniform(1, model.width, m), rng.uniform(1, model.height, m), rng.uniform(zlo, zhi, m)])
    b = a + rng.normal(0, 50, a.shape)  # motions of about 70 map units, as a tree planner's edges
    b[:, :2] = np.clip(b[:, :2], 1, [model.width, model.height])
    model.motions_valid(a[:2], b[:2])
    model.state_valid(*a[0])
    model.motion_valid(*a[0], *b[0])
    print(f"paper:{args.case}, {m} random states / motions of ~70 units")
    print(f"states, numpy batch:            {_rate(lambda: model.states_valid(a), m):>12,.0f} /s")
    print(f"states, one Python call each:   {_rate(lambda: [model.state_valid(*p) for p in a], m):>12,.0f} /s")
    sub = min(m, 2000)  # the numpy band test loops over segments in Python
    print(f"motions, numpy batch reference: {_rate(lambda: model.segments_valid(a[:sub], b[:sub]), sub):>12,.0f} /s")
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
