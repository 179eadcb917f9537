"""Can a pilot fly the flight path? Before and after issue 20's cleaning and verification, on the same plans.

ACOSRA_R plans every scenario (the paper's nine cases and ``default``) for every seed once; the optimiser's
path is the same before and after (the paper's numbers do not change), so only the flight path derived from
it is compared. "after" is this checkout's :func:`uavplan.trajectory.flight_path`; "before" is the one of
another checkout (``--baseline-src``, e.g. a clean main), run in a subprocess on the very same waypoints.
Both flight paths are measured here with the same yardstick, :func:`uavplan.trajectory.curve_shape`:

- coincident waypoints: consecutive polyline points closer than 1 map unit (before: the optimiser's path;
  after: the cleaned polyline the flight path is built from);
- the largest heading change of the flight path between chords of 1 map unit, and its least turn radius (m);
- the share of plans whose smoothed curve is offered (after: also the share of rounded polylines, and of
  plans that break a limit: turn, climb or the vehicle's turn radius), and the share whose offered path is
  flyable (heading change within the turn limit, radius at least the vehicle's, both measured as above);
- cost: the flight cost of the polyline flown (after: cleaned) against the raw polyline's, and the length
  of the flown curve against the raw polyline's;
- the time of ``flight_path`` per plan, after against before (a ratio measured in this run).

    nice -n 5 .venv/bin/python benchmarks/flyability.py --baseline-src /work/main/src --seeds 10
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections import defaultdict
from typing import Any

import numpy as np
from _versions import importable_src

SCENARIOS = [f"paper:{k}" for k in range(1, 10)] + ["default"]

# Run in the baseline's interpreter: read plans (scenario, waypoints) from stdin, write each flight path.
_BASELINE = """
import json, sys, time
import numpy as np
from uavplan.scenario import resolve_scenario
from uavplan.trajectory import flight_path

cache = {}
for line in sys.stdin:
    job = json.loads(line)
    sc = cache.get(job["scenario"]) or cache.setdefault(job["scenario"], resolve_scenario(job["scenario"]))
    tic = time.perf_counter()
    fp = flight_path(sc, np.asarray(job["points"], dtype=np.float64))
    seconds = time.perf_counter() - tic
    print(json.dumps({"chosen": fp.chosen, "points": fp.points.tolist(), "seconds": seconds}))
"""


def _turns(pts: np.ndarray, scale: float) -> tuple[float, float]:
    from uavplan.trajectory import curve_shape

    shape = curve_shape(pts, scale)
    return shape.max_heading_change_deg, shape.min_turn_radius


def _coincident(points_abs: np.ndarray) -> int:
    return int((np.linalg.norm(np.diff(points_abs, axis=0), axis=1) < 1.0).sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline-src", help="src/ of the checkout to compare with (e.g. /work/main/src)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--pop", type=int, default=500)
    ap.add_argument("--iters", type=int, default=200)
    ap.add_argument(
        "--algorithm",
        default="acosrar",
        help="the planner of every plan (auto-default: each scenario's default planner)",
    )
    ap.add_argument("--scenarios", nargs="*", default=SCENARIOS)
    ap.add_argument("--json", help="write every plan's figures to this JSON-lines file")
    args = ap.parse_args()

    from uavplan import geometry
    from uavplan.cost import evaluate_paths
    from uavplan.planner import plan_path
    from uavplan.scenario import resolve_scenario
    from uavplan.trajectory import flight_path

    rows: list[dict[str, Any]] = []
    jobs = []
    for spec in args.scenarios:
        sc = resolve_scenario(spec)
        scale = sc.terrain.metres_per_unit
        for seed in range(1, args.seeds + 1):
            algorithm = None if args.algorithm == "auto-default" else args.algorithm
            plan = plan_path(sc, algorithm, pop_size=args.pop, iterations=args.iters, seed=seed)
            tic = time.perf_counter()
            fp = flight_path(plan.scenario, plan.points)  # timed apart from the plan (which made one too)
            seconds = time.perf_counter() - tic
            raw_abs = plan.points_abs
            assert fp.cleaned is not None
            cleaned_cost = float(evaluate_paths(plan.scenario, fp.cleaned[None, 1:-1], check=False).total[0])
            turn, radius = _turns(fp.points, scale)
            raw_len = float(np.linalg.norm(np.diff(raw_abs, axis=0), axis=1).sum())
            rows.append(
                {
                    "scenario": spec,
                    "seed": seed,
                    "cost": plan.result.cost,
                    "coincident_before": _coincident(raw_abs),
                    "coincident_after": _coincident(geometry.absolute(sc.terrain, fp.cleaned)),
                    "dropped": plan.points.shape[0] - fp.cleaned.shape[0],
                    "kind_after": fp.chosen,
                    "breaks_limit_after": bool(fp.warnings),
                    "turn_after": turn,
                    "radius_after": radius,
                    "turn_limit": sc.cost.turn_max_deg,
                    "radius_limit": sc.vehicle.min_turn_radius,
                    "cost_ratio_after": cleaned_cost / plan.result.cost if math.isfinite(plan.result.cost) else None,
                    "length_ratio_after": float(np.linalg.norm(np.diff(fp.points, axis=0), axis=1).sum()) / raw_len,
                    "seconds_after": seconds,
                }
            )
            jobs.append({"scenario": spec, "points": plan.points.tolist()})
            print(f"{spec} seed {seed}: {fp.chosen}, turn {turn:.0f}°, radius {radius:.1f} m", file=sys.stderr)
    if args.baseline_src:
        env = {**os.environ, "PYTHONPATH": importable_src(args.baseline_src)}
        out = subprocess.run(
            [sys.executable, "-c", _BASELINE],
            input="".join(json.dumps(j) + "\n" for j in jobs),
            capture_output=True,
            text=True,
            env=env,
            check=True,
        ).stdout.splitlines()
        for row, job, line in zip(rows, jobs, out, strict=True):
            old = json.loads(line)
            pts = np.asarray(old["points"], dtype=np.float64)
            sc = resolve_scenario(row["scenario"])
            turn, radius = _turns(pts, sc.terrain.metres_per_unit)
            raw = geometry.absolute(sc.terrain, np.asarray(job["points"]))
            raw_len = float(np.linalg.norm(np.diff(raw, axis=0), axis=1).sum())
            row.update(
                kind_before=old["chosen"],
                turn_before=turn,
                radius_before=radius,
                cost_ratio_before=1.0,
                length_ratio_before=float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) / raw_len,
                seconds_before=old["seconds"],
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in rows)
    _tables(rows, bool(args.baseline_src))


def _tables(rows: list[dict[str, Any]], before: bool) -> None:
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["scenario"]].append(r)
    sides = ["before", "after"] if before else ["after"]
    print("\ncoincident consecutive waypoints (of n + 1 legs), summed over the seeds")
    print(f"{'scenario':<9} {'plans':>5} " + " ".join(f"{s:>8}" for s in sides) + f" {'dropped':>8}")
    for spec, rs in by.items():
        cells = " ".join(f"{sum(r[f'coincident_{s}'] for r in rs):>8}" for s in sides)
        print(f"{spec:<9} {len(rs):>5} {cells} {sum(r['dropped'] for r in rs):>8}")
    print("\nflight path: largest heading change (°, over 1-unit chords) and least turn radius (m); worst seed")
    head = " ".join(f"{'turn ' + s:>12} {'radius ' + s:>14}" for s in sides)
    print(f"{'scenario':<9} {head}")
    for spec, rs in by.items():
        cells = " ".join(
            f"{max(r[f'turn_{s}'] for r in rs):>12.1f} {min(r[f'radius_{s}'] for r in rs):>14.1f}" for s in sides
        )
        print(f"{spec:<9} {cells}")
    print("\nwhich flight path is offered (share of plans)")
    print(
        f"{'scenario':<9} "
        + (f"{'smoothed before':>16} " if before else "")
        + f"{'smoothed':>9} {'rounded':>8} {'polyline':>9} {'breaks a limit':>15}"
    )
    for spec, rs in by.items():
        n = len(rs)
        share = {k: sum(r["kind_after"] == k for r in rs) / n for k in ("smoothed", "rounded", "polyline")}
        old = f"{sum(r['kind_before'] == 'smoothed' for r in rs) / n:>16.0%} " if before else ""
        print(
            f"{spec:<9} {old}{share['smoothed']:>9.0%} {share['rounded']:>8.0%} {share['polyline']:>9.0%} "
            f"{sum(r['breaks_limit_after'] for r in rs) / n:>15.0%}"
        )
    print("\nflyable: the offered flight path within the turn limit and the vehicle's turn radius (share of plans)")
    print(f"{'scenario':<9} " + " ".join(f"{s:>8}" for s in sides))
    for spec, rs in by.items():
        cells = " ".join(f"{sum(_flyable(r, s) for r in rs) / len(rs):>8.0%}" for s in sides)
        print(f"{spec:<9} {cells}")
    print("\ncost of the flown polyline / raw polyline's, flown length / raw polyline's (mean over seeds)")
    print(f"{'scenario':<9} " + " ".join(f"{'cost ' + s:>12} {'length ' + s:>14}" for s in sides))
    for spec, rs in by.items():
        cells = []
        for s in sides:
            costs = [r[f"cost_ratio_{s}"] for r in rs if r.get(f"cost_ratio_{s}") is not None]
            lengths = np.mean([r[f"length_ratio_{s}"] for r in rs])
            cells.append(f"{(np.mean(costs) if costs else math.nan):>12.4f} {lengths:>14.4f}")
        print(f"{spec:<9} " + " ".join(cells))
    total = {s: sum(r[f"seconds_{s}"] for r in rows) for s in sides}
    print(f"\nflight_path time per plan: after {1e3 * total['after'] / len(rows):.1f} ms", end="")
    if before:
        print(
            f", before {1e3 * total['before'] / len(rows):.1f} ms, ratio after/before "
            f"{total['after'] / total['before']:.2f}"
        )
    else:
        print()
    all_n = len(rows)
    print(
        f"all {all_n} plans: coincident waypoints "
        + ", ".join(f"{s} {sum(r[f'coincident_{s}'] for r in rows)}" for s in sides)
        + "; max heading change "
        + ", ".join(f"{s} {max(r[f'turn_{s}'] for r in rows):.1f}°" for s in sides)
        + "; smoothed offered "
        + ", ".join(f"{s} {sum(r[f'kind_{s}'] == 'smoothed' for r in rows) / all_n:.0%}" for s in sides)
        + "; flyable "
        + ", ".join(f"{s} {sum(_flyable(r, s) for r in rows) / all_n:.0%}" for s in sides)
    )


def _flyable(row: dict[str, Any], side: str) -> bool:
    """Within the turn limit and, with the slack the verification allows, the vehicle's turn radius."""
    return row[f"turn_{side}"] <= row["turn_limit"] and row[f"radius_{side}"] >= row["radius_limit"] * (1 - 1e-3)


if __name__ == "__main__":
    main()
