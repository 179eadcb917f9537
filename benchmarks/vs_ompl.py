"""ACOSRA_R against OMPL's optimal planners and the hybrid (ACOSRA_R seeded with a BIT* path), at equal wall time.

For every paper case, n and seed, ACOSRA_R runs first at L × the paper budget (500 × 201
evaluations, L = 1 or 10); its optimiser wall time T is then every other planner's budget in the
same (case, seed) cell, so machine load hits both alike:

- ``ompl-rrtstar``, ``ompl-informedrrtstar``, ``ompl-bitstar`` (and ``ompl-aitstar`` when the
  installed bindings expose it): planner time T, path converted to n waypoints, flight cost;
- ``hybrid``: BIT* for ``--hybrid-share`` × T, then ACOSRA_R with the rest of the evaluations
  ((1 - share) × the budget), so its total time is about T.

Prints, per level and planner, the mean ± std of the paper's cost over the feasible runs, the
feasible rate, the mean time and the Wilcoxon rank-sum p against ACOSRA_R (infeasible = worst),
per case and pooled. Records are appended to ``--out`` (JSON lines) as they finish; a rerun skips
what is there. OMPL runs are not reproducible (time budget; OMPL seeds once per process).

    nice -n 10 python benchmarks/vs_ompl.py [--cases 1-9] [--n 10] [--seeds 5] [--levels 1,10]
        [--level-cases '10:1,5,9'] [--out results/vs_ompl.jsonl] [--dem PATH]
    nice -n 10 python benchmarks/vs_ompl.py --acosrar-times 10,20,30 --cases 1,4,7 --seeds 1   # default OMPL time
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from uavplan.optimisers import make_optimiser  # noqa: E402
from uavplan.planner import make_problem  # noqa: E402
from uavplan.sampling.hybrid import InitSpec, ompl_initial_population  # noqa: E402
from uavplan.sampling.ompl_planner import PLANNERS, OmplUnavailableError, planner_class  # noqa: E402
from uavplan.sampling.planners import OmplParams, plan_with_ompl  # noqa: E402
from uavplan.sampling.validity import ValidityModel  # noqa: E402
from uavplan.scenario import paper_scenario  # noqa: E402
from uavplan.study.legacy import read_jsonl as load_records  # noqa: E402
from uavplan.study.summary import summarise  # noqa: E402

PAPER_BUDGET = 500 * 201
REFERENCE = "acosrar"


def _cases(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(c) for c in text.split(",")]


def _record(level: int, case: int, n: int, seed: int, algorithm: str, **fields: Any) -> dict[str, Any]:
    cost = fields.pop("cost")
    return {
        "level": level,
        "scenario": f"paper:{case}",
        "waypoints": n,
        "seed": seed,
        "algorithm": algorithm,
        "cost": cost if math.isfinite(cost) else None,
        "feasible": math.isfinite(cost),
        **fields,
    }


def run_cell(level: int, case: int, n: int, seed: int, planners: list[str], share: float, dem: str | None):
    """Every planner on one (level, case, n, seed): ACOSRA_R first, its time the others' budget."""
    sc = paper_scenario(case, n, dem)
    problem = make_problem(sc)
    budget = level * PAPER_BUDGET
    res = make_optimiser("acosrar", pop_size=500).run(problem, budget, np.random.default_rng(seed))
    t_ref = res.wall_time
    yield _record(
        level,
        case,
        n,
        seed,
        REFERENCE,
        cost=res.cost,
        wall_time_s=t_ref,
        evaluations=res.evaluations,
        path=problem.path_points(res.x).tolist(),
    )
    model = ValidityModel.of(sc)
    for key in planners:
        tic = time.perf_counter()
        plan = plan_with_ompl(sc, OmplParams(planner=key, time=t_ref), seed, model)  # type: ignore[arg-type]
        yield _record(
            level,
            case,
            n,
            seed,
            f"ompl-{key}",
            cost=plan.cost,
            wall_time_s=time.perf_counter() - tic,
            budget_time_s=t_ref,
            exact=plan.solution.exact,
            conversion=plan.waypoints.method,
            checks_per_s=plan.solution.checks_per_s,
            path=np.vstack([sc.start, plan.waypoints.waypoints, sc.goal]).tolist(),
        )
    # Hybrid: BIT* seeds for share × T, ACOSRA_R with (1 - share) of the evaluations.
    rng = np.random.default_rng(seed)
    tic = time.perf_counter()
    seeded = ompl_initial_population(problem, 500, rng, InitSpec("ompl", "bitstar", share * t_ref, 1))
    rest = max(round((1 - share) * budget), seeded.population.evaluations + 1)
    hyb = make_optimiser("acosrar", pop_size=500).run(problem, rest, rng, initial=seeded.population)
    yield _record(
        level,
        case,
        n,
        seed,
        "hybrid",
        cost=hyb.cost,
        wall_time_s=time.perf_counter() - tic,
        budget_time_s=t_ref,
        seed_cost=seeded.seeds[0]["cost_as_encoded"],
        seed_encodable=seeded.seeds[0]["encodable"],
        initial_best=float(hyb.history[0]),
        evaluations=hyb.evaluations,
        path=problem.path_points(hyb.x).tolist(),
    )


def acosrar_times(cases: list[int], ns: list[int], seeds: int, dem: str | None) -> None:
    """Median ACOSRA_R optimiser time per n at the paper budget (the OMPL planners' default time)."""
    _warm_up([], dem)
    for n in ns:
        times = []
        for case in cases:
            problem = make_problem(paper_scenario(case, n, dem))
            for seed in range(1, seeds + 1):
                res = make_optimiser("acosrar", pop_size=500).run(problem, PAPER_BUDGET, np.random.default_rng(seed))
                times.append(res.wall_time)
        spread = f"min {min(times):.2f}, max {max(times):.2f}"
        print(f"n = {n}: median {np.median(times):.2f} s over {len(times)} runs ({spread})")


def _warm_up(planners: list[str], dem: str | None) -> None:
    """Compile the numba kernels and load OMPL before any timed run (else the first cell's T includes it)."""
    sc = paper_scenario(1, 3, dem)
    problem = make_problem(sc)
    make_optimiser("acosrar", pop_size=20).run(problem, 200, np.random.default_rng(0))
    for key in planners:
        plan_with_ompl(sc, OmplParams(planner=key, time=0.05), 1)  # type: ignore[arg-type]


def print_tables(records: list[dict[str, Any]]) -> None:
    """Per level, a case × planner table of mean ± std, then feasible rate, time and rank-sum p against ACOSRA_R."""
    from scipy.stats import ranksums

    for level in sorted({r["level"] for r in records}):
        rows = [r for r in records if r["level"] == level]
        algs = [REFERENCE, *sorted({r["algorithm"] for r in rows} - {REFERENCE})]
        cases = sorted({r["scenario"] for r in rows}, key=lambda c: int(c.split(":")[1]))
        runs_of = [
            SimpleNamespace(
                label=r["algorithm"],
                algorithm=r["algorithm"],
                scenario=r["scenario"],
                waypoints=r["waypoints"],
                cost=math.inf if r["cost"] is None else r["cost"],
                wall_time_s=r["wall_time_s"],
            )
            for r in rows
        ]
        stats = {(s.label, s.scenario): s for s in summarise(runs_of, REFERENCE)}
        runs = len([r for r in rows if r["algorithm"] == REFERENCE])
        print(f"\n== {level}x: ACOSRA_R {level * PAPER_BUDGET} evaluations, the others its time; {runs} cells ==")
        print("mean ± std of the paper's cost over feasible runs; p: rank-sum against ACOSRA_R (* < 0.05)")
        print(f"{'case':<8}" + "".join(f"{a:>26}" for a in algs))
        for case in cases:
            cells = []
            for a in algs:
                st = stats.get((a, case))
                if st is None:
                    cells.append("-")
                    continue
                cell = f"{st.mean:.0f} ± {st.std:.0f}" if st.feasible else "inf"
                if st.feasible < st.runs:
                    cell += f" ({st.feasible}/{st.runs})"
                if st.p_value is not None:
                    cell += f" p={st.p_value:.2g}{'*' if st.p_value < 0.05 else ''}"
                cells.append(cell)
            print(f"{case:<8}" + "".join(f"{c:>26}" for c in cells))
        # Pooled: each cost relative to ACOSRA_R's mean in the same case, so cases weigh alike.
        ref_mean = {
            c: np.mean([r["cost"] for r in rows if r["algorithm"] == REFERENCE and r["scenario"] == c and r["cost"]])
            for c in cases
        }

        rel = {
            a: np.array(
                [r["cost"] / ref_mean[r["scenario"]] if r["cost"] else np.inf for r in rows if r["algorithm"] == a]
            )
            for a in algs
        }
        pooled, feas, times = [], [], []
        for a in algs:
            x = rel[a]
            fin = x[np.isfinite(x)]
            cell = f"{fin.mean():.3f} ± {fin.std(ddof=1):.3f}" if fin.size > 1 else "inf"
            if a != REFERENCE:
                p = ranksums(np.where(np.isfinite(x), x, 1e300), rel[REFERENCE]).pvalue
                cell += f" p={p:.2g}{'*' if p < 0.05 else ''}"
            pooled.append(cell)
            feas.append(f"{fin.size}/{x.size}")
            times.append(f"{np.mean([r['wall_time_s'] for r in rows if r['algorithm'] == a]):.2f}")
        print(f"{'pooled':<8}" + "".join(f"{c:>26}" for c in pooled) + "   (cost / ACOSRA_R's case mean)")
        print(f"{'feasible':<8}" + "".join(f"{c:>26}" for c in feas))
        print(f"{'time s':<8}" + "".join(f"{c:>26}" for c in times) + "   (mean wall time per run)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="1-9")
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--levels", default="1,10")
    ap.add_argument("--level-cases", default="", help="per level, cases: e.g. '10:1,5,9' (default: --cases)")
    ap.add_argument("--hybrid-share", type=float, default=0.25)
    ap.add_argument("--out", default="results/vs_ompl.jsonl")
    ap.add_argument("--dem", default=None)
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument(
        "--acosrar-times", default="", help="only time ACOSRA_R at these n (e.g. 10,20,30) on --cases, --seeds"
    )
    args = ap.parse_args()
    if args.acosrar_times:
        acosrar_times(_cases(args.cases), [int(v) for v in args.acosrar_times.split(",")], args.seeds, args.dem)
        return
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not args.table_only:
        planners = []
        for key in PLANNERS:
            try:
                planner_class(key)
                planners.append(key)
            except OmplUnavailableError as exc:
                print(f"skipping ompl-{key}: {exc}")
        per_level = {int(k): _cases(v) for k, v in (i.split(":") for i in args.level_cases.split(";") if i)}
        _warm_up(planners, args.dem)
        done = {(r["level"], r["scenario"], r["waypoints"], r["seed"]) for r in load_records(out)}
        with out.open("a", encoding="utf-8") as fh:
            for level in (int(v) for v in args.levels.split(",")):
                for case in per_level.get(level, _cases(args.cases)):
                    for seed in range(1, args.seeds + 1):
                        if (level, f"paper:{case}", args.n, seed) in done:
                            continue
                        cell = list(run_cell(level, case, args.n, seed, planners, args.hybrid_share, args.dem))
                        for rec in cell:  # a cell is written whole, so a resumed run never mixes budgets
                            fh.write(json.dumps(rec) + "\n")
                        fh.flush()
                        print(
                            f"level {level} case {case} seed {seed}: "
                            + ", ".join(f"{r['algorithm']} {r['cost'] or math.inf:.0f}" for r in cell),
                            flush=True,
                        )
    print_tables(load_records(out))


if __name__ == "__main__":
    main()
