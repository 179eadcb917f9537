"""Seconds per run of the Table 6 grid on this machine, and the full grid's projected time with 1 and 2 workers.

Runs one fixed small grid (the 8 paper algorithms x case 1 x n = 10, 20, 30 x ``--runs`` runs at the
paper budget) twice, each into a fresh store: once with 1 worker process and once with 2. The full
Table 6 grid is 9 cases x 30 runs of each of those cells, so it is projected from the steady-state wall
seconds per run of each (the time between the first and the last finished run over the runs in
between: worker start-up and kernel compiling, once per grid, are left out; the small grid holds
every algorithm and n in the full grid's proportions). The 2-worker speed-up is measured in the
same call. The optimiser's own seconds per run (what Table 7 reports) come from the store.

    python benchmarks/grid_time.py [--runs 1] [--iters 200] [--dem PATH]

On a shared machine the absolute seconds are inflated by whatever else runs; the ratio is measured
in the same call and is the figure to compare.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

from uavplan.study.config import StudyConfig
from uavplan.study.runner import run_tasks
from uavplan.study.store import Store
from uavplan.study.tasks import expand

PAPER_ALGORITHMS = ("acosrar", "pso", "acor", "acopar", "spso", "eefo", "hloa", "ccoavoa")
FULL_GRID_RUNS = len(PAPER_ALGORITHMS) * 9 * 3 * 30  # 6,480


def small_grid(runs: int, iterations: int) -> StudyConfig:
    """The fixed grid this benchmark times."""
    return StudyConfig.model_validate(
        {
            "name": "grid_time",
            "algorithms": [{"name": a} for a in PAPER_ALGORITHMS],
            "scenarios": ["paper:1"],
            "waypoints": [10, 20, 30],
            "runs": runs,
            "base_seed": 1,
            "pop_size": 500,
            "iterations": iterations,
        }
    )


def _duration(seconds: float) -> str:
    h, rest = divmod(round(seconds), 3600)
    return f"{h} h {rest // 60:02d} min" if h else f"{rest / 60:.1f} min"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1, help="runs per cell of the small grid (default 1)")
    ap.add_argument("--iters", type=int, default=200, help="iterations (default: the paper's 200)")
    ap.add_argument("--dem", default=None, help="ChrismasTerrain.tif (else $UAVPLAN_DATA_DIR)")
    args = ap.parse_args()

    tasks = expand(small_grid(args.runs, args.iters), args.dem)
    walls: dict[int, float] = {}
    steady: dict[int, float] = {}
    per_run: dict[int, dict[tuple[str, int], float]] = {}
    with tempfile.TemporaryDirectory(prefix="uavplan-grid-time-") as tmp:
        for jobs in (1, 2):
            with Store(Path(tmp) / f"jobs{jobs}.db") as store:
                stamps: list[float] = []
                t0 = time.perf_counter()
                run_tasks(
                    tasks,
                    store,
                    jobs=jobs,
                    progress=io.StringIO(),
                    on_outcome=lambda _, stamps=stamps: stamps.append(time.perf_counter()),  # type: ignore[misc]
                )
                walls[jobs] = time.perf_counter() - t0
                # Steady state: the time between the first and the last finished run, without start-up and compiling.
                steady[jobs] = (stamps[-1] - stamps[0]) / (len(stamps) - 1)
                cells: dict[tuple[str, int], list[float]] = {}
                for r in store.records():
                    cells.setdefault((r.algorithm, r.waypoints), []).append(r.wall_time_s)
                per_run[jobs] = {k: sum(v) / len(v) for k, v in cells.items()}

    print(f"small grid: {len(tasks)} runs (8 algorithms x case 1 x n = 10, 20, 30 x {args.runs}), "
          f"pop 500, {args.iters} iterations")  # fmt: skip
    print(f"{'algorithm':<9} {'n=10 s':>8} {'n=20 s':>8} {'n=30 s':>8}   (optimiser seconds per run, 1 worker)")
    for alg in PAPER_ALGORITHMS:
        row = " ".join(f"{per_run[1][(alg, n)]:>8.2f}" for n in (10, 20, 30))
        print(f"{alg:<9} {row}")
    optimiser_1 = sum(per_run[1].values()) / len(per_run[1])
    optimiser_2 = sum(per_run[2].values()) / len(per_run[2])
    print(f"optimiser seconds per run: {optimiser_1:.2f} (1 worker), {optimiser_2:.2f} (2 workers, each)")
    print(f"grid wall: {walls[1]:.1f} s with 1 worker, {walls[2]:.1f} s with 2 workers")
    print(f"steady-state wall seconds per run: {steady[1]:.2f} (1 worker), {steady[2]:.2f} (2 workers)")
    print(
        f"speed-up of 2 workers over 1: {steady[1] / steady[2]:.2f}x (steady state), {walls[1] / walls[2]:.2f}x (walls)"
    )
    iters_note = "" if args.iters == 200 else f" (at {args.iters} iterations, not the paper's 200)"
    print(
        f"projected full Table 6 grid ({FULL_GRID_RUNS} runs){iters_note}: "
        f"{_duration(steady[1] * FULL_GRID_RUNS)} with 1 worker, {_duration(steady[2] * FULL_GRID_RUNS)} with 2 workers"
    )


if __name__ == "__main__":
    main()
