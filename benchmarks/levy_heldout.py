"""A held-out check of ACOSRA_R's Lévy default: ``levy = "code"`` against the former ``"mantegna"`` on new cases.

The factor study chose ``levy = "code"`` on the paper's nine cases, the same cases Table 6 then
scores it on. This script draws new cases of the same kind (the paper's DEM, start and goal near
opposite corners at 150 above ground, 5 to 8 cylinders of the paper's sizes between them, from a
seeded generator), runs both generators with the paper's model and budget (population 500, 200
iterations, 10 waypoints) from the same seeds, and prints per case the means, medians, the rank-sum
p-value and Vargha-Delaney A (the chance a ``code`` run costs less than a ``mantegna`` run), then
the wins of each. Cases without a feasible start are drawn again.

    UAVPLAN_DATA_DIR=/work/shared/data nice -n 5 python benchmarks/levy_heldout.py [--cases 6] [--runs 10]
        [--seed 2027] [--jobs 1] [--iterations 200] [--out results/levy_heldout.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from uavplan.errors import InfeasibleScenarioError
from uavplan.geometry import Cylinders
from uavplan.planner import plan_path
from uavplan.scenario import Scenario, paper_scenario
from uavplan.study import stats as st

GENERATORS = ("code", "mantegna")  # the default the factor study chose, and the one before it


def draw_case(rng: np.random.Generator, index: int, n: int = 10) -> Scenario:
    """A new case like the paper's: its DEM, start and goal near opposite corners, 5-8 cylinders between."""
    base = paper_scenario(1, n)
    lo, hi = 80.0, 950.0
    start = np.array([rng.uniform(lo, 300.0), rng.uniform(lo, 200.0), 150.0])
    goal = np.array([rng.uniform(750.0, hi), rng.uniform(650.0, 850.0), 150.0])
    rows = []
    while len(rows) < int(rng.integers(5, 9)):
        t = rng.uniform(0.15, 0.85)
        centre = start[:2] + t * (goal[:2] - start[:2]) + rng.normal(0.0, 120.0, 2)
        radius = float(rng.uniform(70.0, 150.0))
        if min(np.hypot(*(centre - start[:2])), np.hypot(*(centre - goal[:2]))) < radius + 40.0:
            continue  # keep start and goal outside every cylinder
        rows.append(
            (float(centre[0]), float(centre[1]), 150.0, radius, float(rng.choice([100.0, 250.0, 350.0, 500.0])))
        )
    return dataclasses.replace(
        base, name=f"heldout:{index}", start=start, goal=goal, obstacles=Cylinders.from_rows(rows)
    )


def one_run(case: Scenario, levy: str, base_seed: int, run: int, iterations: int) -> float:
    """Best cost of one ACOSRA_R run (inf when infeasible); raises when the case has no feasible start."""
    res = plan_path(
        case,
        "acosrar",
        iterations=iterations,
        seed=np.random.SeedSequence([base_seed, run]),
        params={"levy": levy},
    )
    return float(res.result.cost)  # inf when infeasible, as the study's records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=6)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=2027, help="seed of the case generator; runs use 1")
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (Markdown)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cases: list[Scenario] = []
    index = 0
    while len(cases) < args.cases:
        index += 1
        case = draw_case(rng, index)
        try:
            one_run(case, GENERATORS[0], 1, 0, 1)  # a feasible start exists (one iteration)
        except InfeasibleScenarioError:
            continue
        cases.append(case)
    start = time.perf_counter()
    jobs = [(c, g, 1, i, args.iterations) for c in cases for g in GENERATORS for i in range(args.runs)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        costs = list(pool.map(one_run, *zip(*jobs, strict=True)))
    elapsed = time.perf_counter() - start
    by = {(c.name, g): [] for c in cases for g in GENERATORS}
    for (c, g, *_), cost in zip(jobs, costs, strict=True):
        by[(c.name, g)].append(cost)
    lines = [
        f"Held-out check of the Lévy default: {len(cases)} new cases (generator seed {args.seed}), "
        f"{args.runs} runs each, population 500, {args.iterations} iterations, 10 waypoints, paper model.",
        "",
        "| case | mean code | mean mantegna | median code | median mantegna | p (rank-sum) | A (code < mantegna) |",
        "|---|---|---|---|---|---|---|",
    ]
    wins = {"mean": [0, 0], "median": [0, 0], "significant": [0, 0]}
    for c in cases:
        a, b = (np.array(by[(c.name, g)]) for g in GENERATORS)
        sa, sb = st.summarise(a), st.summarise(b)
        test = st.rank_sum(b, a)
        assert test is not None
        wins["mean"][0 if st.order_key(sa) < st.order_key(sb) else 1] += 1
        wins["median"][0 if sa.median < sb.median else 1] += 1
        if test.p_value < st.ALPHA:
            wins["significant"][0 if test.b_smaller else 1] += 1
        lines.append(
            f"| {c.name} | {sa.mean:.0f} ({sa.feasible}/{sa.runs}) | {sb.mean:.0f} ({sb.feasible}/{sb.runs}) | "
            f"{sa.median:.0f} | {sb.median:.0f} | {test.p_value:.3f} | {st.vargha_delaney(a, b):.2f} |"
        )
    lines += [
        "",
        f"Lower mean: code {wins['mean'][0]}, mantegna {wins['mean'][1]}; lower median: code {wins['median'][0]}, "
        f"mantegna {wins['median'][1]}; significantly lower (rank-sum, 5 %): code {wins['significant'][0]}, "
        f"mantegna {wins['significant'][1]}. {len(jobs)} runs in {elapsed:.0f} s with {args.jobs} worker(s).",
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
