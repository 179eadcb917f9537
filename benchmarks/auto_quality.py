"""Quality and time per run of ``auto`` (or any optimiser) on the paper cells, against results/best_known.csv.

For every paper case and n it runs ``--runs`` seeds at the paper budget (500 × (1 + 200) = 100,500
evaluations) and prints the median and worst gap to the best-known cost, the median CPU seconds per
run, then the count of cells whose median is within 1 % and 2 % and the mean of the medians per n.
Every run is appended to ``--out`` (JSON lines, one run each, floats by repr) as it finishes, and a
run already there is not run again, so a long measurement resumes where it stopped.

Baseline measured in the same run: ``--baseline`` (default ``acosrar``, the paper's planner) on the
first ``--baseline-runs`` seeds of every cell, the same budget; the script prints its gaps and the
time ratio auto / baseline.

``--long`` instead runs generated long missions (synthetic terrain 3 × longer than wide, obstacles
along the way) at n = 50 and 100, and gaps to a reference: the best of ``--reference`` (default ``auto``
and L-SHADE) runs at 10 × the budget on each mission (also stored in ``--out``).

    taskset -c 1 python benchmarks/auto_quality.py [--cases 1-9] [--n 10,20,30] [--runs 30]
        [--algorithm auto] [--params '{"polish_share": 0}'] [--label auto] [--out auto_runs.jsonl]
    taskset -c 1 python benchmarks/auto_quality.py --long [--missions 3] [--runs 5] [--out long.jsonl]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.errors import InfeasibleScenarioError  # noqa: E402
from uavplan.geometry import Cylinders  # noqa: E402
from uavplan.planner import plan_path  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario, user_safety  # noqa: E402
from uavplan.world.terrain import synthetic_terrain  # noqa: E402

PAPER_POP, PAPER_ITERS = 500, 200
ROOT = Path(__file__).resolve().parents[1]


def _int_list(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def best_known(path: Path) -> dict[tuple[int, int], float]:
    """(case, n) -> best-known cost."""
    with path.open(newline="", encoding="utf-8") as fh:
        return {(int(r["case"]), int(r["n"])): float(r["cost"]) for r in csv.DictReader(fh)}


def load_runs(path: Path) -> dict[tuple[str, str, int, int], dict[str, Any]]:
    """The runs already in ``path``, by (label, scenario, n, seed)."""
    runs: dict[tuple[str, str, int, int], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                rec = json.loads(line)
                runs[(rec["label"], rec["scenario"], rec["n"], rec["seed"])] = rec
    return runs


def one_run(
    sc: Scenario, algorithm: str, params: dict[str, Any], seed: int, label: str, iterations: int = PAPER_ITERS
) -> dict[str, Any]:
    """One plan at ``iterations`` (the paper budget by default), timed on this process's CPU clock."""
    cpu, wall = time.process_time(), time.perf_counter()
    plan = plan_path(
        sc, algorithm, pop_size=PAPER_POP, iterations=iterations, seed=seed, params=params, smoothing="none"
    )
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    res = plan.result
    return {
        "label": label,
        "algorithm": algorithm,
        "params": params,
        "scenario": sc.name,
        "n": sc.n_waypoints,
        "seed": seed,
        "cost": res.cost if math.isfinite(res.cost) else None,
        "evaluations": res.evaluations,
        "cpu_s": cpu,
        "wall_s": wall,
        "path": plan.points.tolist(),
    }


def _gap(cost: float | None, ref: float) -> float:
    return math.inf if cost is None else 100.0 * (cost / ref - 1.0)


def _fmt(g: float) -> str:
    if math.isnan(g):
        return "      -"
    return f"{g:7.2f}" if math.isfinite(g) else "    inf"


def run_paper(args: argparse.Namespace) -> None:
    """The per-cell gaps of ``args.algorithm`` and of the baseline on the paper cells."""
    params = json.loads(args.params)
    label = args.label or args.algorithm
    best = best_known(args.best)
    out = Path(args.out)
    done = load_runs(out)
    plan_path(paper_scenario(1, 10), args.algorithm, pop_size=50, iterations=3, params=params)  # compile first
    rows = []
    with out.open("a", encoding="utf-8") as fh:

        def get(sc: Scenario, algorithm: str, prm: dict[str, Any], seed: int, lab: str) -> dict[str, Any]:
            key = (lab, sc.name, sc.n_waypoints, seed)
            if key not in done:
                done[key] = one_run(sc, algorithm, prm, seed, lab)
                fh.write(json.dumps(done[key]) + "\n")
                fh.flush()
            return done[key]

        print(f"{label}: {json.dumps(params)}; baseline {args.baseline} ({args.baseline_runs} runs per cell)")
        print(" case   n   median gap %   worst gap %   CPU s/run   base gap %   base s/run")
        for n in args.n:
            for case in args.cases:
                sc = paper_scenario(case, n)
                recs = [get(sc, args.algorithm, params, s, label) for s in range(1, args.runs + 1)]
                base = (
                    [get(sc, args.baseline, {}, s, args.baseline) for s in range(1, args.baseline_runs + 1)]
                    if args.baseline
                    else []
                )
                gaps = [_gap(r["cost"], best[(case, n)]) for r in recs]
                row = {
                    "case": case,
                    "n": n,
                    "median": float(np.median(gaps)),
                    "worst": max(gaps),
                    "cpu": float(np.median([r["cpu_s"] for r in recs])),
                    "base_gap": float(np.median([_gap(r["cost"], best[(case, n)]) for r in base]))
                    if base
                    else math.nan,
                    "base_cpu": float(np.median([r["cpu_s"] for r in base])) if base else math.nan,
                }
                rows.append(row)
                print(
                    f"{case:5d} {n:3d}  {_fmt(row['median'])}       {_fmt(row['worst'])}      {row['cpu']:6.2f}"
                    f"     {_fmt(row['base_gap'])}      {_fmt(row['base_cpu'])}",
                    flush=True,
                )
    med = np.array([r["median"] for r in rows])
    print(
        f"cells with the median within 1 %: {int((med <= 1.0).sum())} of {len(rows)}; within 2 %: "
        f"{int((med <= 2.0).sum())} of {len(rows)}"
    )
    for n in args.n:
        sel = [r for r in rows if r["n"] == n]
        cpu = float(np.median([r["cpu"] for r in sel]))
        line = (
            f"n = {n}: mean of the median gaps {np.mean([r['median'] for r in sel]):.2f} %, median {cpu:.2f} CPU s/run"
        )
        if args.baseline:
            base_cpu = float(np.median([r["base_cpu"] for r in sel]))
            line += (
                f"; {args.baseline}: {np.mean([r['base_gap'] for r in sel]):.2f} %, {base_cpu:.2f} s/run "
                f"(time ratio {label} / {args.baseline} = {cpu / base_cpu:.2f})"
            )
        print(line)


def long_mission(seed: int, n: int) -> Scenario:
    """A generated long mission: hills 1200 × 400 cells, start and goal 1100 cells apart, 14 cylinders between."""
    rng = np.random.default_rng(1000 + seed)
    terrain = synthetic_terrain(seed=100 + seed, width=1200, height=400)
    rows = []
    while len(rows) < 14:
        cx, cy = rng.uniform(150, 1050), rng.uniform(40, 360)
        r = rng.uniform(25, 60)
        if all(math.hypot(cx - a, cy - b) > r + rb + 15 for a, b, _, rb, _ in rows):
            rows.append((cx, cy, 100.0, r, float(rng.choice([130.0, 400.0]))))
    return Scenario(
        name=f"long:{seed}",
        terrain=terrain,
        start=np.array([50.0, 200.0 + rng.uniform(-100, 100), 150.0]),
        goal=np.array([1150.0, 200.0 + rng.uniform(-100, 100), 150.0]),
        n_waypoints=n,
        obstacles=Cylinders.from_rows(rows),
        safety=user_safety((100.0, 200.0)),
    )


def run_long(args: argparse.Namespace) -> None:
    """Gaps on generated long missions to a 10 × budget reference (the best of auto and L-SHADE)."""
    params = json.loads(args.params)
    label = args.label or args.algorithm
    out = Path(args.out)
    done = load_runs(out)
    with out.open("a", encoding="utf-8") as fh:

        def get(sc: Scenario, algorithm: str, prm: dict[str, Any], seed: int, lab: str, iters: int) -> dict[str, Any]:
            key = (lab, sc.name, sc.n_waypoints, seed)
            if key not in done:
                done[key] = one_run(sc, algorithm, prm, seed, lab, iters)
                fh.write(json.dumps(done[key]) + "\n")
                fh.flush()
            return done[key]

        print(" mission   n   reference   median gap %   worst gap %   CPU s/run")
        for n in args.long_n:
            meds = []
            for m in range(1, args.missions + 1):
                sc = long_mission(m, n)
                ten = 10 * (PAPER_ITERS + 1) - 1
                try:
                    refs = [get(sc, a, {}, 1, f"{a}@10x", ten)["cost"] for a in args.reference]
                    recs = [get(sc, args.algorithm, params, s, label, PAPER_ITERS) for s in range(1, args.runs + 1)]
                except InfeasibleScenarioError as exc:  # a generated mission whose random start finds no path
                    print(f"{sc.name:>8} {n:3d}  skipped: {exc}", flush=True)
                    continue
                ref = min((c for c in refs if c is not None), default=math.inf)
                gaps = [_gap(r["cost"], ref) for r in recs]
                meds.append(float(np.median(gaps)))
                cpu = float(np.median([r["cpu_s"] for r in recs]))
                print(
                    f"{sc.name:>8} {n:3d}  {ref:10.1f}     {_fmt(meds[-1])}       {_fmt(max(gaps))}      {cpu:6.2f}",
                    flush=True,
                )
            worst = f"{max(meds):.2f} %" if meds else "-"
            print(f"n = {n}: median gaps {', '.join(f'{g:.2f}' for g in meds)} %; worst median {worst}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=_int_list, default=list(range(1, 10)))
    ap.add_argument("--n", type=_int_list, default=[10, 20, 30])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--algorithm", default="auto")
    ap.add_argument("--params", default="{}", help="JSON object of parameter overrides (an ablation)")
    ap.add_argument("--label", default=None, help="name of this configuration in --out (default: the algorithm)")
    ap.add_argument("--baseline", default="acosrar", help="'' for none")
    ap.add_argument("--baseline-runs", type=int, default=1)
    ap.add_argument("--best", type=Path, default=ROOT / "results" / "best_known.csv")
    ap.add_argument("--out", default="auto_runs.jsonl")
    ap.add_argument("--long", action="store_true", help="generated long missions instead of the paper cells")
    ap.add_argument("--missions", type=int, default=3)
    ap.add_argument("--long-n", type=_int_list, default=[50, 100])
    ap.add_argument(
        "--reference", type=lambda t: t.split(","), default=["auto", "de"], help="--long: the 10 × budget planners"
    )
    args = ap.parse_args()
    run_long(args) if args.long else run_paper(args)


if __name__ == "__main__":
    main()
