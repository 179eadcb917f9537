"""Monte-Carlo check of the DWA on `default` and the paper cases with random moving spheres, before and after.

For each case one global path is planned with the current ACOSRA_R defaults (N = 500, T = 200, seed 1), as
`uavplan fly` does. Flight 0 of a case has no moving sphere; each further flight adds 1-4 spheres (radius
10-40 m, speed up to 8 m/s, back-and-forth or straight-line motion) placed so that each would sit on the
global path at the moment the unobstructed UAV gets there, give or take a few seconds. The same paths and
spheres are flown by two versions of the package in the same run, each in its own subprocess: the baseline
(``--baseline-src``, e.g. main's src) and this checkout. Reported per case and in all: flights
that reached the goal, flights with a contact (inside a cylinder, a sphere or the ground), the minimum
clearance to the spheres and the ms per control step; the exit status is 0 when every flight of this checkout
reaches the goal without contact.

    UAVPLAN_DATA_DIR=/work/shared/data nice -n 5 .venv/bin/python benchmarks/dwa_monte_carlo.py \
        --baseline-src /work/main/src --runs 4 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _versions import importable_src

PAPER_CASES = ",".join(["default"] + [f"paper:{i}" for i in range(1, 10)])
_STATE: dict[str, Any] = {}


# ------------------------------------------------------------------------------------------ the encounters
def arrival_times(scenario: Any, path: Any) -> tuple[np.ndarray, np.ndarray]:
    """(arc length, time) at which the UAV, flying without moving obstacles, passes each point of the path."""
    from uavplan.local import simulate

    log = simulate(scenario, path).log
    d = np.linalg.norm(log.pos[:, None, :] - path.points[None], axis=-1)
    s = np.maximum.accumulate(path.s[np.argmin(d, axis=1)])
    return s, log.t


def random_spheres(rng: np.random.Generator, path: Any, s_of_t: tuple[np.ndarray, np.ndarray]) -> list[dict[str, Any]]:
    """1-4 spheres, each on the global path (within a third of its radius) when the UAV is there ± 3 s."""
    s_log, t_log = s_of_t
    start = path.start
    spheres: list[dict[str, Any]] = []
    for i in range(int(rng.integers(1, 5))):
        for _ in range(100):
            radius = float(rng.uniform(10.0, 40.0))
            s_star = float(rng.uniform(0.08, 0.95) * path.length)
            t_star = float(np.interp(s_star, s_log, t_log) + rng.uniform(-3.0, 3.0))
            q = path.point_at(s_star) + rng.uniform(-1.0, 1.0, 3) * radius / 3.0
            direction = rng.normal(size=3) * np.array([1.0, 1.0, 0.5])
            direction /= np.linalg.norm(direction)
            vel = direction * float(rng.uniform(1.0, 8.0))
            if rng.random() < 0.5:
                period: float | None = float(rng.uniform(30.0, 120.0))
                w = 2.0 * math.pi / period
                centre = q - vel * (1.0 - math.cos(w * t_star)) / w
            else:
                period = None
                centre = q - vel * t_star
            # Not on top of the UAV at the start (it has to be able to take off).
            if np.linalg.norm(centre - start) > radius + 30.0:
                break
        spheres.append(
            {
                "center": centre.tolist(),
                "radius": radius,
                "velocity": vel.tolist(),
                "period": period,
                "name": f"M{i + 1}",
            }
        )
    return spheres


def encounters(cases: list[str], runs: int, seed: int, plan_seed: int, plan: str | None) -> list[dict[str, Any]]:
    """Every flight to fly: case, run, the global path's vertices and the spheres."""
    from uavplan.local import global_path_for
    from uavplan.scenario import resolve_scenario

    flights = []
    for c, name in enumerate(cases):
        tic = time.perf_counter()
        sc = resolve_scenario(name)
        path = global_path_for(sc, plan, seed=plan_seed)
        s_of_t = arrival_times(sc, path)
        print(
            f"{name}: global path {path.length:.0f} m, unobstructed flight {s_of_t[1][-1]:.0f} s "
            f"({time.perf_counter() - tic:.1f} s)",
            flush=True,
        )
        vertices = path.vertices.tolist()
        for run in range(runs + 1):
            rng = np.random.default_rng([seed, c, run])
            spheres = random_spheres(rng, path, s_of_t) if run else []
            flights.append({"case": name, "run": run, "vertices": vertices, "spheres": spheres})
    return flights


# ------------------------------------------------------------------------------------------ the worker
def _init(state: dict[str, Any]) -> None:
    _STATE.update(state)


def fly_one(i: int) -> dict[str, Any]:
    """Fly flight number i of the worker's list with the package on this process's path."""
    from uavplan.local import GlobalPath, MovingObstacles, MovingSphere, simulate
    from uavplan.scenario import resolve_scenario

    job = _STATE["flights"][i]
    sc = resolve_scenario(job["case"])
    spheres = [
        MovingSphere(tuple(s["center"]), s["radius"], tuple(s["velocity"]), s["period"], s["name"])
        for s in job["spheres"]
    ]
    flight = simulate(sc, GlobalPath(np.asarray(job["vertices"])), MovingObstacles(spheres))
    m = flight.metrics
    moving = [v for v in m["min_clearance_m"]["moving"].values() if v is not None]
    return {
        "case": job["case"],
        "run": job["run"],
        "spheres": len(spheres),
        "reached": m["reached_goal"],
        "final_distance": m["final_distance_to_goal_m"],
        "collisions": m["collisions"],
        "min_moving_clearance": min(moving) if moving else None,
        "min_clearance": m["min_clearance_m"]["overall"],
        "time_s": m["time_s"],
        "steps": m["steps"],
        "ms_mean": m["ms_per_step"]["mean"],
    }


def worker(flights_file: str, jobs: int, out: str) -> int:
    """Fly every flight of ``flights_file`` and write the records to ``out`` (JSON)."""
    from uavplan.local import dwa

    flights = json.loads(Path(flights_file).read_text(encoding="utf-8"))
    state = {"flights": flights}
    if jobs > 1:
        with mp.get_context("fork").Pool(jobs, initializer=_init, initargs=(state,)) as pool:
            rows = pool.map(fly_one, range(len(flights)), chunksize=1)
    else:
        _init(state)
        rows = [fly_one(i) for i in range(len(flights))]
    Path(out).write_text(json.dumps({"package": dwa.__file__, "rows": rows}), encoding="utf-8")
    return 0


# ------------------------------------------------------------------------------------------ the report
def run_version(src: str, flights_file: str, jobs: int, tmp: str, label: str) -> tuple[list[dict[str, Any]], float]:
    """Fly the flights with the package under ``src`` in a subprocess; its records and wall time."""
    out = os.path.join(tmp, f"{label}.json")
    env = {**os.environ, "PYTHONPATH": importable_src(src), "OPENBLAS_NUM_THREADS": "1"}
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", flights_file, "--jobs", str(jobs), "--out", out]
    tic = time.perf_counter()
    subprocess.run(cmd, env=env, check=True)
    wall = time.perf_counter() - tic
    data = json.loads(Path(out).read_text(encoding="utf-8"))
    package = os.path.realpath(data["package"])
    if not package.startswith(os.path.realpath(src)):
        raise SystemExit(f"{label}: the subprocess imported {package}, not the DWA under {src}")
    return data["rows"], wall


def summary(rows: list[dict[str, Any]]) -> str:
    """'reached r/n, contact c' of a group of flights."""
    reached = sum(r["reached"] for r in rows)
    contact = sum(r["collisions"] > 0 for r in rows)
    return f"{reached:3d}/{len(rows):<3d} {contact:3d}"


def report(cases: list[str], before: list[dict[str, Any]], after: list[dict[str, Any]]) -> None:
    """Per case and in all: reached and contact counts before and after, and what failed."""
    print(f"\n{'case':10s} {'flights':>7s} | {'before: reached contact':>24s} | {'after: reached contact':>23s}")
    for name in [*cases, "all"]:
        b = [r for r in before if name in (r["case"], "all")]
        a = [r for r in after if name in (r["case"], "all")]
        print(f"{name:10s} {len(a):7d} | {summary(b):>24s} | {summary(a):>23s}")
    for label, rows in (("before", before), ("after", after)):
        bad = []
        for r in rows:
            why = (["contact"] if r["collisions"] else []) + (
                [] if r["reached"] else [f"{r['final_distance']:.0f} m short"]
            )
            if why:
                bad.append(f"{r['case']} #{r['run']} ({', '.join(why)})")
        print(f"{label}: failing flights: {', '.join(bad) or 'none'}")
    ms = {}
    for label, rows in (("before", before), ("after", after)):
        steps = np.array([r["steps"] for r in rows])
        ms[label] = float(np.average([r["ms_mean"] for r in rows], weights=np.maximum(steps, 1)))
    for label, rows in (("before", before), ("after", after)):
        clear = np.array([r["min_moving_clearance"] for r in rows if r["min_moving_clearance"] is not None])
        times = np.array([r["time_s"] for r in rows])
        pct = np.percentile(clear, [0, 5, 50]) if clear.size else [math.nan] * 3
        print(
            f"{label}: min clearance to moving spheres (m) min {pct[0]:.2f}, p5 {pct[1]:.2f}, median {pct[2]:.2f}; "
            f"flight time median {np.median(times):.1f} s, max {times.max():.1f} s; "
            f"ms per control step {ms[label]:.2f}"
        )
    # The two versions fly one after the other: on a busy machine the ratio carries the load's drift too.
    print(f"ms per control step, after / before: {ms['after'] / ms['before']:.2f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=4, help="flights with moving spheres per case (plus one without)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=2024, help="seed of the random obstacles")
    ap.add_argument("--plan-seed", type=int, default=1, help="seed of the global ACOSRA_R plans")
    ap.add_argument("--scenario", default=PAPER_CASES, help="comma-separated cases")
    ap.add_argument("--plan", default=None, help="result.json with the global path (one case only)")
    ap.add_argument("--baseline-src", help="src folder of the version to compare against (required)")
    ap.add_argument("--json", default=None, help="write every flight's records, before and after, to this file")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, args.jobs, args.out)

    if not args.baseline_src:
        ap.error("--baseline-src is required (e.g. main's src folder)")
    cases = [c.strip() for c in args.scenario.split(",") if c.strip()]
    if args.plan and len(cases) != 1:
        ap.error("--plan needs exactly one --scenario")
    here = str(Path(__file__).resolve().parents[1] / "src")
    tic = time.perf_counter()
    flights = encounters(cases, args.runs, args.seed, args.plan_seed, args.plan)
    print(
        f"{len(flights)} flights ({args.runs} with spheres + 1 without per case) in {time.perf_counter() - tic:.0f} s"
    )
    with tempfile.TemporaryDirectory() as tmp:
        flights_file = os.path.join(tmp, "flights.json")
        Path(flights_file).write_text(json.dumps(flights), encoding="utf-8")
        before, wall_b = run_version(args.baseline_src, flights_file, args.jobs, tmp, "before")
        after, wall_a = run_version(here, flights_file, args.jobs, tmp, "after")
    print(f"flown before ({args.baseline_src}) in {wall_b:.0f} s, after ({here}) in {wall_a:.0f} s, {args.jobs} job(s)")
    report(cases, before, after)
    if args.json:
        Path(args.json).write_text(json.dumps({"before": before, "after": after}, indent=1), encoding="utf-8")
    ok = all(r["reached"] and not r["collisions"] for r in after)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
