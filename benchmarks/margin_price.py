"""What the safety margins cost and buy on the paper's nine cases (issue 9).

For every case and seed, ACOSRA_R plans twice on the same budget: with the paper's model (obstacle margin 0,
the altitude band checked at the waypoints only) and with an obstacle margin and a ground clearance along the
whole path. Reported per case: how often the smoothed curve is offered for flight, the mean best cost of each,
and the price of the margin (mean of cost(margin) - cost(paper) over the seeds where both are feasible).

Run it once more on an older checkout to compare with the code before the margins (``--label today`` and
``PYTHONPATH=OLD/src``): the paper-mode costs must be identical, only the flight-path decision may differ.

    nice -n 10 .venv/bin/python benchmarks/margin_price.py --seeds 3 --pop 100 --iters 100 --out runs/margin
    PYTHONPATH=/tmp/base/src nice -n 10 .venv/bin/python benchmarks/margin_price.py --label today --only paper ...
    .venv/bin/python benchmarks/margin_price.py --summary runs/margin/margin_price.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from uavplan.errors import InfeasibleScenarioError
from uavplan.planner import plan_path
from uavplan.scenario import paper_scenario
from uavplan.trajectory import drop_repeated_points


def run_one(case: int, seed: int, config: str, args: argparse.Namespace) -> dict[str, Any]:
    sc = paper_scenario(case, args.waypoints)
    if args.r_min_factor:
        sc = sc.with_encoding(r_min_factor=args.r_min_factor)
    if config == "margin":
        sc = sc.with_safety(obstacle_margin=args.margin, ground_clearance=args.ground_clearance)
    tic = time.perf_counter()
    try:
        plan = plan_path(sc, "acosrar", pop_size=args.pop, iterations=args.iters, seed=seed)
    except InfeasibleScenarioError as exc:  # no feasible path among the repaired random starts
        return {"label": args.label, "config": config, "case": case, "seed": seed, "cost": None,
                "flight_path": None, "why_polyline": [str(exc)], "seconds": time.perf_counter() - tic}  # fmt: skip
    safety = plan.flight.report()
    flown = plan.flight.smoothed_safety if plan.flight.chosen == "smoothed" else plan.flight.polyline_safety
    assert flown is not None
    return {
        "label": args.label,
        "config": config,
        "case": case,
        "seed": seed,
        "cost": plan.result.cost if math.isfinite(plan.result.cost) else None,
        "flight_path": safety["flight_path"],
        "why_polyline": safety["why_polyline"],
        "flown_min_obstacle_clearance": flown.min_obstacle_clearance,
        "flown_min_ground_clearance": flown.min_ground_clearance,
        # waypoints within 1 m of the previous kept one: dropped before smoothing, wasted for the search
        "repeated_waypoints": int(plan.points.shape[0] - drop_repeated_points(plan.points_abs).shape[0]),
        "seconds": time.perf_counter() - tic,
    }


def summarise(rows: list[dict[str, Any]]) -> None:
    groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        groups[(r["label"], r["config"])][r["case"]].append(r)
    keys = sorted(groups)
    print("smoothed curve offered (runs), mean best cost and mean repeated waypoints, per case:")
    print(f"{'case':>4} " + " ".join(f"{f'{lab}/{cfg}':>26}" for lab, cfg in keys) + f" {'margin price':>14}")
    totals = defaultdict(lambda: [0, 0])
    prices: list[float] = []
    for case in range(1, 10):
        cells = []
        for key in keys:
            runs = groups[key].get(case, [])
            smooth = sum(r["flight_path"] == "smoothed" for r in runs)
            totals[key][0] += smooth
            totals[key][1] += len(runs)
            costs = [r["cost"] for r in runs if r["cost"] is not None]
            mean = sum(costs) / len(costs) if costs else math.nan
            repeated = [r["repeated_waypoints"] for r in runs if r.get("repeated_waypoints") is not None]
            wasted = f"{sum(repeated) / len(repeated):4.1f}" if repeated else "   -"
            cells.append(f"{smooth}/{len(runs)} sm, {mean:8.1f}, {wasted} rep")
        price = _price(groups, case)
        if price is not None:
            prices.append(price)
        shown = price if price is not None else math.nan
        print(f"{case:>4} " + " ".join(f"{c:>26}" for c in cells) + f" {shown:>+14.1f}")
    print("all  " + " ".join(f"{f'{s}/{n} smoothed':>26}" for s, n in (totals[k] for k in keys)))
    if prices:
        print(f"mean price of the margin over the cases: {sum(prices) / len(prices):+.1f}")


def _price(groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]], case: int) -> float | None:
    """Mean cost(margin) - cost(paper) over the seeds where both runs of the current code are feasible."""
    paper = {r["seed"]: r["cost"] for r in groups.get(("new", "paper"), {}).get(case, [])}
    margin = {r["seed"]: r["cost"] for r in groups.get(("new", "margin"), {}).get(case, [])}
    diffs = [margin[s] - paper[s] for s in paper if s in margin and paper[s] is not None and margin[s] is not None]
    return sum(diffs) / len(diffs) if diffs else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--pop", type=int, default=100)
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--waypoints", type=int, default=10)
    ap.add_argument("--margin", type=float, default=5.0)
    ap.add_argument("--ground-clearance", type=float, default=100.0)
    ap.add_argument("--label", default="new", help="'new' (this code) or 'today' (an older checkout)")
    ap.add_argument("--r-min-factor", type=float, default=0.0, help="encoding: least step length / (|ST| / n)")
    ap.add_argument("--only", choices=["paper", "margin"], default=None)
    ap.add_argument("--cases", default="1,2,3,4,5,6,7,8,9")
    ap.add_argument("--out", type=Path, default=Path("runs/margin"))
    ap.add_argument("--summary", type=Path, default=None, help="only print the summary of a results file")
    args = ap.parse_args()
    if args.summary is not None:
        summarise([json.loads(line) for line in args.summary.read_text().splitlines() if line.strip()])
        return
    args.out.mkdir(parents=True, exist_ok=True)
    target = args.out / "margin_price.jsonl"
    done = set()
    if target.exists():
        for line in target.read_text().splitlines():
            r = json.loads(line)
            done.add((r["label"], r["config"], r["case"], r["seed"]))
    configs = [args.only] if args.only else ["paper", "margin"]
    with target.open("a", encoding="utf-8") as fh:
        for case in (int(c) for c in args.cases.split(",")):
            for seed in range(1, args.seeds + 1):
                for config in configs:
                    if (args.label, config, case, seed) in done:
                        continue
                    row = run_one(case, seed, config, args)
                    fh.write(json.dumps(row) + "\n")
                    fh.flush()
                    print(
                        f"{args.label} {config} case {case} seed {seed}: cost {row['cost']}, "
                        f"{row['flight_path']}, {row['seconds']:.1f} s",
                        flush=True,
                    )
    summarise([json.loads(line) for line in target.read_text().splitlines() if line.strip()])


if __name__ == "__main__":
    main()
