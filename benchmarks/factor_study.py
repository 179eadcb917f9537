"""Factor study of ACOSRA_R: which of the authors' code choices moves its cost on the paper's 9 cases?

Every variant is the paper default as it was before this study (``acosrar``, ``--profile paper``,
Mantegna Lévy steps: :data:`STUDY_BASE`) with one or two elements of the authors' code profile switched
on, or one unspecified constant changed. Each runs on the 9 paper
cases at n waypoints with the paper's budget, ``runs`` seeds per cell; run i of every variant and case
is seeded with ``SeedSequence([base_seed, i])``, so all variants of a cell start from the same initial
population. Finished runs are appended to ``OUT/runs.jsonl`` one line each; a restart skips them.

    nice -n 5 python benchmarks/factor_study.py --out study/factor --groups singles,code,pairs --runs 10 --jobs 2
    python benchmarks/factor_study.py --out study/factor --report-only --markdown study/factor/table.md

The report prints per variant the mean cost per case, the mean rank over cases (rank of the variant's
mean among the variants reported, per case), the number of cases where it has the best mean, and per
case the two-sided Wilcoxon rank-sum p against the paper default (``base``).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections import defaultdict
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import mannwhitneyu

# The experiment runner's JSON-lines reader (a torn last line is ignored) and its repair of such a line.
from uavplan.experiments import _drop_partial_last_line, load_records

CASES = tuple(range(1, 10))

#: The paper-profile default the variants are measured against: ``acosrar`` as it was when the study
#: was made (Mantegna Lévy steps). The study found the authors' generator better and made it the
#: default; pinning the old one here keeps "base" and every stored run meaning the same thing.
STUDY_BASE: dict[str, Any] = {"levy": "mantegna"}

#: Elements of the authors' code profile, each as planner overrides on top of the paper default.
FACTORS: dict[str, dict[str, Any]] = {
    "q0const": {"params": {"q0_mode": "const"}},  # q0 = 0.5 throughout instead of Eq. 19
    "block": {"params": {"guide_granularity": "block", "step_mode": "block_coin"}},  # guide + coin per block
    "levycode": {"params": {"levy": "code"}},  # levy.m: beta ~ U(0.1, 2) per block, std sigma_u^2
    "repairref": {"repair_style": "reference"},  # the MATLAB repair operators, quirks included
    "phiref": {"encoding": {"phi_axis": "reference"}},  # the authors' phi axis
    "repairwp": {"params": {"repair_choice": "waypoint"}},  # one operator per waypoint (Alg. 1 literal)
}

#: The two halves of "block", which are separate mechanisms in the text (Eq. 18 vs Eqs. 20-21).
SPLIT: dict[str, dict[str, Any]] = {
    "guideblock": {"params": {"guide_granularity": "block"}},
    "coinblock": {"params": {"step_mode": "block_coin"}},
    "q08": {"params": {"q": 0.8}},  # [C2]'s locality (Table 5 says 0.2)
}

#: Readings of the text that might explain what the code's elements gain (not parts of the code profile).
TEXT: dict[str, dict[str, Any]] = {
    "rankant": {"params": {"step_mode": "rank_ant"}},  # one p_r test per ant (§4.2.2), not per coordinate
    "pr=0.5": {"params": {"p0": 0.5, "pf": 0.5}},  # a fair coin per coordinate (p0, pf are unstated)
}

#: The constants the paper leaves open (defaults p0 = 0.9, pf = 0.5, m = 0.5).
SWEEP: dict[str, dict[str, Any]] = {
    "p0=0.7": {"params": {"p0": 0.7}},
    "p0=1.0": {"params": {"p0": 1.0}},
    "pf=0.3": {"params": {"pf": 0.3}},
    "pf=0.7": {"params": {"pf": 0.7}},
    "m=0.1": {"params": {"q0_m": 0.1}},
    "m=0.3": {"params": {"q0_m": 0.3}},
}


def merge(*specs: dict[str, Any]) -> dict[str, Any]:
    """One variant from several: params, encoding and repair_style combined."""
    out: dict[str, Any] = {}
    for spec in specs:
        for key, value in spec.items():
            if isinstance(value, dict):
                out.setdefault(key, {}).update(value)
            else:
                out[key] = value
    return out


def variant_groups() -> dict[str, dict[str, dict[str, Any]]]:
    """Named groups of variants (name -> planner overrides)."""
    pairs = {f"{a}+{b}": merge(FACTORS[a], FACTORS[b]) for a, b in itertools.combinations(FACTORS, 2)}
    return {
        "base": {"base": {}},
        "singles": {**FACTORS, **SPLIT},
        "code": {"code": {"profile": "code"}, "code+repairwp": {"profile": "code", **FACTORS["repairwp"]}},
        "pairs": pairs,
        "sweep": SWEEP,
        # The code profile with one element put back to the paper default (leave one out).
        "loo": {
            "code-phiref": {"profile": "code", "encoding": {"phi_axis": "x"}},
            "code-levycode": {"profile": "code", "params": {"levy": "mantegna"}},
            "code-repairref": {"profile": "code", "repair_style": "exact"},
            "code-block": {"profile": "code", "params": {"guide_granularity": "ant", "step_mode": "rank"}},
            "code-q0const": {"profile": "code", "params": {"q0_mode": "eq19"}},
        },
        "text": {
            **TEXT,
            "rankant+pr=0.5": merge(TEXT["rankant"], TEXT["pr=0.5"]),
            "rankant+levycode": merge(TEXT["rankant"], FACTORS["levycode"]),
            "coinblock+levycode": merge(SPLIT["coinblock"], FACTORS["levycode"]),
            "levycode+repairwp": merge(FACTORS["levycode"], FACTORS["repairwp"]),
        },
    }


def all_variants() -> dict[str, dict[str, Any]]:
    """Every variant by name."""
    out: dict[str, dict[str, Any]] = {}
    for group in variant_groups().values():
        out.update(group)
    return out


def parse_variant(text: str) -> dict[str, Any]:
    """A variant given on the command line: known names joined by '+', e.g. ``q0const+block+levycode``."""
    known = all_variants()
    if text in known:
        return known[text]
    parts = text.split("+")
    missing = [p for p in parts if p not in known]
    if missing:
        raise SystemExit(f"error: unknown variant element(s) {missing}; known: {', '.join(known)}")
    return merge(*(known[p] for p in parts))


def resolved_params(spec: dict[str, Any]) -> dict[str, Any]:
    """Optimiser parameters of a variant: its own over :data:`STUDY_BASE` (the code profile sets its own)."""
    if spec.get("profile", "paper") == "code":
        return dict(spec.get("params", {}))
    return {**STUDY_BASE, **spec.get("params", {})}


def spec_key(spec: dict[str, Any], case: int, n: int, pop: int, iters: int, base_seed: int, run: int) -> str:
    """Identity of one run: the variant's resolved overrides and the cell."""
    body = json.dumps(
        {"spec": spec, "case": case, "n": n, "pop": pop, "iters": iters, "base_seed": base_seed, "run": run},
        sort_keys=True,
    )
    return hashlib.sha256(body.encode()).hexdigest()[:20]


_SCENARIOS: dict[tuple[int, int], Any] = {}


def run_one(task: dict[str, Any]) -> dict[str, Any]:
    """One planner run (in a worker process); returns the JSON line to store."""
    from uavplan.errors import UavplanError
    from uavplan.planner import plan_path
    from uavplan.scenario import paper_scenario

    cell = (task["case"], task["n"])
    if cell not in _SCENARIOS:
        _SCENARIOS[cell] = paper_scenario(*cell)
    spec = task["spec"]
    base = {k: task[k] for k in ("key", "variant", "case", "n", "pop", "iters", "base_seed", "run", "spec")}
    t0 = time.process_time()
    try:
        plan = plan_path(
            _SCENARIOS[cell],
            "acosrar",
            pop_size=task["pop"],
            iterations=task["iters"],
            seed=np.random.SeedSequence([task["base_seed"], task["run"]]),
            profile=spec.get("profile", "paper"),
            params=resolved_params(spec),
            encoding=spec.get("encoding"),
            repair_style=spec.get("repair_style"),
            smoothing="none",
        )
    except UavplanError as exc:  # stored as a failed run (cost None), so a restart does not retry it forever
        return {**base, "cost": None, "error": str(exc), "evaluations": 0, "cpu_s": time.process_time() - t0}
    cost = float(plan.result.cost)
    return {
        **base,
        "cost": cost if math.isfinite(cost) else None,
        "evaluations": int(plan.result.evaluations),
        "cpu_s": time.process_time() - t0,
    }


def run_study(args: argparse.Namespace, variants: dict[str, dict[str, Any]]) -> None:
    """Run every missing (run, variant, case) task, appending results as they finish."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "runs.jsonl"
    done = {row["key"] for row in load_records(store)}
    _drop_partial_last_line(store)
    tasks = []
    # Run index outermost: a study stopped early still has the same number of runs for every variant.
    for run in range(args.runs):
        for name, spec in variants.items():
            for case in args.cases:
                key = spec_key(spec, case, args.n, args.pop, args.iters, args.base_seed, run)
                if key not in done:
                    tasks.append(
                        {"key": key, "variant": name, "case": case, "n": args.n, "pop": args.pop}
                        | {"iters": args.iters, "base_seed": args.base_seed, "run": run, "spec": spec}
                    )
    print(f"{len(done)} runs stored, {len(tasks)} to do with {args.jobs} workers", flush=True)
    if not tasks:
        return
    start, finished, cpu = time.time(), 0, 0.0
    with ProcessPoolExecutor(max_workers=args.jobs) as pool, store.open("a", encoding="utf-8") as fh:
        pending = set()
        queue = iter(tasks)
        for task in itertools.islice(queue, 2 * args.jobs):
            pending.add(pool.submit(run_one, task))
        while pending:
            complete, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in complete:
                row = fut.result()
                fh.write(json.dumps(row, allow_nan=False) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                finished += 1
                cpu += row["cpu_s"]
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(run_one, nxt))
            if finished % 50 == 0 or not pending:
                wall = time.time() - start
                eta = wall / finished * (len(tasks) - finished)
                print(
                    f"{finished}/{len(tasks)} runs, {wall:.0f} s wall, {cpu / finished:.2f} s CPU per run, "
                    f"ETA {eta / 60:.0f} min",
                    flush=True,
                )


def report(args: argparse.Namespace, names: list[str]) -> str:
    """Markdown tables of the stored runs for the named variants (only runs with index < --runs)."""
    rows = [r for r in load_records(Path(args.out) / "runs.jsonl") if r["run"] < args.runs and r["n"] == args.n]
    costs: dict[tuple[str, int], list[float]] = defaultdict(list)
    for r in rows:
        costs[(r["variant"], r["case"])].append(math.inf if r["cost"] is None else r["cost"])
    names = [v for v in names if any((v, c) in costs for c in args.cases)]
    rows = [r for r in rows if r["variant"] in names]
    cases = list(args.cases)
    mean = {k: float(np.mean(v)) for k, v in costs.items()}
    ranks: dict[str, list[float]] = defaultdict(list)
    best: dict[str, int] = defaultdict(int)
    for c in cases:
        present = [v for v in names if (v, c) in mean]
        order = sorted(present, key=lambda v: mean[(v, c)])
        for i, v in enumerate(order):
            ranks[v].append(i + 1.0)
        if order:
            best[order[0]] += 1

    def pval(v: str, c: int) -> str:
        a, b = costs.get((v, c)), costs.get(("base", c))
        if v == "base" or not a or not b:
            return ""
        p = float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
        sign = "+" if np.median(a) < np.median(b) else "-"
        return f"{sign}{p:.3f}" if p >= 0.001 else f"{sign}<.001"

    head = "| variant | runs | " + " | ".join(f"case {c}" for c in cases) + " | mean rank | best in |"
    lines = [head, "|" + "---|" * (len(cases) + 4)]
    for v in sorted(names, key=lambda v: float(np.mean(ranks[v]))):
        n_runs = min(len(costs.get((v, c), [])) for c in cases)
        cells = [f"{mean[(v, c)]:.0f}" if (v, c) in mean else "" for c in cases]
        lines.append(f"| {v} | {n_runs} | " + " | ".join(cells) + f" | {np.mean(ranks[v]):.2f} | {best[v]} |")
    lines += ["", "Rank-sum p against `base` per case (sign: + lower median cost than base, - higher):", ""]
    lines += ["| variant | " + " | ".join(f"case {c}" for c in cases) + " | cases better (p<.05) | worse |"]
    lines.append("|" + "---|" * (len(cases) + 3))
    for v in names:
        if v == "base":
            continue
        ps = [pval(v, c) for c in cases]

        def significant(p: str, sign: str) -> bool:
            return p.startswith(sign) and (p[1:] == "<.001" or float(p[1:]) < 0.05)

        better = sum(significant(p, "+") for p in ps)
        worse = sum(significant(p, "-") for p in ps)
        lines.append(f"| {v} | " + " | ".join(ps) + f" | {better} | {worse} |")
    # The costs are multimodal (a run ends in the good basin or in a clearly worse one): the share of runs
    # within 1 % of the best cost any variant found in the case shows that directly.
    lines += ["", "Share of runs within 1 % of the best cost seen in the case (any variant in this table):", ""]
    lines += ["| variant | " + " | ".join(f"case {c}" for c in cases) + " | mean |", "|" + "---|" * (len(cases) + 2)]
    floor = {c: min(min(costs[(v, c)]) for v in names if (v, c) in costs) for c in cases}
    hit_rows = []
    for v in names:
        hits = [
            float(np.mean(np.array(costs[(v, c)]) <= 1.01 * floor[c])) if (v, c) in costs else math.nan for c in cases
        ]
        hit_rows.append((float(np.nanmean(hits)), v, hits))
    for mean_hit, v, hits in sorted(hit_rows, reverse=True):
        lines.append(f"| {v} | " + " | ".join(f"{h:.0%}" for h in hits) + f" | {mean_hit:.0%} |")
    cpu = [r["cpu_s"] for r in rows]
    if cpu:
        lines += ["", f"{len(rows)} runs, {np.mean(cpu):.2f} s CPU per run on average (shared machine)."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="folder for runs.jsonl")
    ap.add_argument("--groups", default="base,singles,code", help="comma list of: " + ",".join(variant_groups()))
    ap.add_argument("--variants", default="", help="comma list of extra variants (names joined by '+')")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--cases", default="1-9", help="e.g. 1-9 or 4,6,8")
    ap.add_argument("--n", type=int, default=10, help="waypoints")
    ap.add_argument("--pop", type=int, default=500)
    ap.add_argument("--iters", type=int, default=200)
    ap.add_argument("--base-seed", type=int, default=2024)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--markdown", help="also write the report to this file")
    args = ap.parse_args(argv)
    if "-" in args.cases:
        lo, hi = (int(x) for x in args.cases.split("-"))
        args.cases = list(range(lo, hi + 1))
    else:
        args.cases = [int(x) for x in args.cases.split(",")]
    groups = variant_groups()
    variants: dict[str, dict[str, Any]] = {"base": {}}
    for g in filter(None, args.groups.split(",")):
        if g not in groups:
            raise SystemExit(f"error: unknown group {g!r}; known: {', '.join(groups)}")
        variants.update(groups[g])
    for v in filter(None, args.variants.split(",")):
        variants[v] = parse_variant(v)
    if not args.report_only:
        run_study(args, variants)
    text = report(args, list(variants))
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
