"""Time `write_report` on a synthetic store the size of the paper's full grid.

11 labels (the paper's 8 algorithms, two ACOSRA_R variants, CMA-ES) × 9 cases × 10/20/30 waypoints
× 30 runs, with 100-point histories and straight-ish paths on the paper's scenarios (needs the DEM,
via $UAVPLAN_DATA_DIR or --dem), plus a 5-algorithm ablation at 10 waypoints. The costs are random:
this measures the report, not the optimisers.

    .venv/bin/python benchmarks/report_time.py [--runs 30] [--no-figures] [--out /tmp/report_time]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uavplan.scenario import resolve_scenario
from uavplan.study.records import HISTORY_POINTS, RunRecord
from uavplan.study.report import write_report

LABELS = [
    ("PSO", "pso", "paper"),
    ("ACO_R", "acor", "paper"),
    ("ACOPA_R", "acopar", "paper"),
    ("SPSO", "spso", "paper"),
    ("EEFO", "eefo", "paper"),
    ("HLOA", "hloa", "paper"),
    ("CCO-AVOA", "ccoavoa", "paper"),
    ("ACOSRA_R", "acosrar", "paper"),
    ("ACOSRA_R (code)", "acosrar", "code"),
    ("ACOSRA_R (phi ref)", "acosrar", "paper"),
    ("CMA-ES", "cmaes", "paper"),
]
ABLATION = [
    ("ACO_R", "acor"),
    ("ACO_R-S", "acor-s"),
    ("ACO_R-R", "acor-r"),
    ("ACO_R-A", "acor-a"),
    ("ACOSRA_R", "acosrar"),
]


def synthetic_store(runs: int, dem: str | None, rng: np.random.Generator) -> list[RunRecord]:
    """Records of a full-size grid and ablation with random costs, histories and paths."""
    out = []
    for case in range(1, 10):
        for n in (10, 20, 30):
            sc = resolve_scenario(f"paper:{case}", n, dem)
            line = np.linspace(sc.start, sc.goal, n + 2)
            studies = [("paper_grid", lb, alg, prof) for lb, alg, prof in LABELS]
            if n == 10:
                studies += [("paper_ablation", lb, alg, "paper") for lb, alg in ABLATION]
            for exp, label, alg, profile in studies:
                centre = 5000 + 1000 * rng.random()
                for run in range(runs):
                    final = centre + 300 * rng.standard_normal()
                    feasible = rng.random() > 0.03
                    hist = final + np.geomspace(3000, 1, HISTORY_POINTS) * rng.random()
                    path = line.copy()
                    path[1:-1, :2] += 20 * rng.standard_normal((n, 2))
                    path[:, 2] = 150.0
                    out.append(
                        RunRecord(
                            run_id=f"{exp}|{label}|{case}|{n}|{run}",
                            experiment=exp,
                            label=label,
                            algorithm=alg,
                            params={},
                            scenario=f"paper:{case}",
                            case=case,
                            scenario_hash="synthetic",
                            waypoints=n,
                            run_index=run,
                            seed=run,
                            pop_size=500,
                            budget=100_500,
                            profile=profile,
                            encoding={"phi_axis": "reference"} if "phi" in label else {},
                            version="synthetic",
                            cost=float(final) if feasible else float("inf"),
                            feasible=feasible,
                            terms={},
                            evaluations=100_500,
                            wall_time_s=float(10 + rng.random()),
                            path=path.tolist(),
                            history=tuple(hist.tolist()),
                        )
                    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--dem", default=None)
    ap.add_argument("--out", default="/tmp/report_time")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args()
    records = synthetic_store(args.runs, args.dem, np.random.default_rng(0))
    t0 = time.perf_counter()
    rep = write_report(records, Path(args.out), dem=args.dem, figures=False)
    t_tables = time.perf_counter() - t0
    print(f"{len(records)} records: {len(rep.tables)} tables in {t_tables:.1f} s")
    if not args.no_figures:
        t0 = time.perf_counter()
        rep = write_report(records, Path(args.out), dem=args.dem)
        n_png = sum(1 for files in rep.figures.values() for f in files if f.suffix == ".png")
        print(f"tables and {n_png} figures (PNG + PDF) in {time.perf_counter() - t0:.1f} s; warnings: {rep.warnings}")


if __name__ == "__main__":
    main()
