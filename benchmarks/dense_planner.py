"""ACOSRA_R at the paper budget on a dense map against paper:1 (issue 23's planner target), one process.

The dense map is paper:1 (its DEM, start, goal and cylinders) with ``--buildings`` extra cylinders at random
(radius 1-3 cells, 10-60 m tall: under the band, which starts 100 m above ground, so a path exists; none within
20 cells of the start or the goal). ``--top 250`` makes them up to 250 m tall, many in the way; then add
``--flight`` (both maps in flight mode: a paper-mode search gives up on an all-infeasible first population) and
``--algorithm auto`` for flight mode's default planner. ACOSRA_R (or that planner) runs with the paper's budget
(population 500, 200 iterations) on both, with the spatial index, and, with ``--brute``, on the dense map without
it (slow: every segment against every cylinder). Printed: the optimiser's wall time, the whole plan_path time (with
the flight-path checks) and the ratios to paper:1, then every phase of plan_path side by side (of each map's
fastest round): the checks before the search, the search (its cost evaluations, its violation measures under the
feasibility rules, its repairs, the rest: decoding, the optimiser's own work), the flight path (cleaning the
polyline, every curve_safety call, the rest: smoothing, shape) and worst_violation.
``--clock cpu`` times everything in this process's CPU time instead of wall time: on a machine shared with other
busy processes the wall time also counts the waits for a core, the CPU time far less.

    UAVPLAN_DATA_DIR=/work/shared/data .venv/bin/python benchmarks/dense_planner.py [--buildings 5000] [--brute]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"
# The batch limit guards the numpy backend's (m, segments, K) arrays; the numba kernels do not build them.
os.environ.setdefault("UAVPLAN_MAX_BATCH", str(10**9))

import argparse  # noqa: E402
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import functools  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from uavplan import planner, problem, trajectory  # noqa: E402
from uavplan.errors import InfeasibleScenarioError  # noqa: E402
from uavplan.geometry import Cylinders  # noqa: E402
from uavplan.optimisers.base import Optimiser  # noqa: E402
from uavplan.planner import plan_path  # noqa: E402
from uavplan.scenario import Scenario, paper_scenario  # noqa: E402
from uavplan.spatial_index import cost_index, set_index_mode  # noqa: E402


def dense_paper1(count: int, seed: int, top: float = 60.0) -> Scenario:
    """paper:1 with ``count`` random buildings (cylinders, 10 m to ``top`` tall) added after its own."""
    base = paper_scenario(1)
    t = base.terrain
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1) = t.x_range, t.y_range
    xs: list[float] = []
    ys: list[float] = []
    while len(xs) < count:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if min(np.hypot(x - p[0], y - p[1]) for p in (base.start, base.goal)) > 20.0:
            xs.append(x)
            ys.append(y)
    cx, cy = np.array(xs), np.array(ys)
    rows = np.stack([cx, cy, t.height_at(cx, cy), rng.uniform(1.0, 3.0, count), rng.uniform(10.0, top, count)], axis=1)
    obstacles = Cylinders.from_rows(np.concatenate([base.obstacles.rows(), rows]))
    return dataclasses.replace(base, name=f"paper:1+{count}", obstacles=obstacles)


#: The clock of every time printed (``--clock``), and the planner (``--algorithm``).
CLOCK = [time.perf_counter]
ALGORITHM = ["acosrar"]

#: (module or class, function name, phase): the functions timed, each where plan_path's code looks it up.
_TIMED: tuple[tuple[Any, str, str], ...] = (
    (planner, "_optimiser_for", "checks"),
    (Optimiser, "run", "search"),
    (problem, "evaluate_paths", "cost"),
    (problem, "path_violation", "violation"),
    (problem, "repair_waypoints", "repair"),
    (planner, "flight_path", "flight"),
    (trajectory, "clean_polyline", "clean"),
    (trajectory, "curve_safety", "safety"),
    (planner, "worst_violation", "worst"),
)
#: (label, phase or a derived one) in print order.
_ROWS = (
    ("checks before the search", "checks"),
    ("search (optimiser)", "search"),
    ("  cost evaluations", "cost"),
    ("  violation measures", "violation"),
    ("  repairs", "repair"),
    ("  rest of the search", "search_rest"),
    ("flight path", "flight"),
    ("  clean_polyline", "clean"),
    ("  curve_safety (all calls)", "safety"),
    ("  rest of the flight path", "flight_rest"),
    ("worst_violation", "worst"),
    ("rest of plan_path", "rest"),
    ("plan_path", "total"),
)


@contextlib.contextmanager
def _phase_timers(times: dict[str, float]) -> Iterator[None]:
    """Accumulate into ``times`` the wall time spent in each of :data:`_TIMED` (inclusive) while active, and in
    ``safety_in_clean`` that of the curve_safety calls made by clean_polyline."""
    active: list[str] = []

    def timed(fn: Callable[..., Any], phase: str) -> Callable[..., Any]:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            nested = "clean" in active
            active.append(phase)
            t0 = CLOCK[0]()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = CLOCK[0]() - t0
                active.pop()
                times[phase] = times.get(phase, 0.0) + spent
                if phase == "safety" and nested:
                    times["safety_in_clean"] = times.get("safety_in_clean", 0.0) + spent

        return wrapper

    saved = [(module, name, getattr(module, name)) for module, name, _ in _TIMED]
    try:
        for (module, name, original), (_, _, phase) in zip(saved, _TIMED, strict=True):
            setattr(module, name, timed(original, phase))
        yield
    finally:
        for module, name, original in saved:
            setattr(module, name, original)


def _run(sc: Scenario, seed: int) -> tuple[float, float, float, dict[str, float]]:
    """(optimiser time, plan_path time, best cost, the phases' times), on :data:`CLOCK`."""
    times: dict[str, float] = {}
    with _phase_timers(times):
        t0 = CLOCK[0]()
        res = plan_path(sc, ALGORITHM[0], seed=seed)
        total = CLOCK[0]() - t0
    times["total"] = total
    inner = sum(times.get(k, 0.0) for k in ("cost", "violation", "repair"))
    times["search_rest"] = times["search"] - inner
    # curve_safety inside clean_polyline counts in both rows; the rest of the flight path excludes both
    inside = times.get("clean", 0.0) + times.get("safety", 0.0) - times.get("safety_in_clean", 0.0)
    times["flight_rest"] = times.get("flight", 0.0) - min(inside, times.get("flight", 0.0))
    times["rest"] = total - sum(times.get(k, 0.0) for k in ("checks", "search", "flight", "worst"))
    return times["search"], total, float(res.result.cost), times


def _phase_table(ref: dict[str, float], runs: list[tuple[str, dict[str, float]]]) -> None:
    """Print each phase's time on paper:1 and on every other run, with the ratio to paper:1."""
    widths = [max(14, len(label)) for label, _ in runs]
    head = f"{'phase':<28}{'paper:1':>10}" + "".join(
        f"  {label:>{w + 2}}{'ratio':>8}" for (label, _), w in zip(runs, widths, strict=True)
    )
    print(head)
    for label, key in _ROWS:
        line = f"{label:<28}{ref.get(key, 0.0) * 1e3:8.1f}ms"
        for (_, times), w in zip(runs, widths, strict=True):
            got, base = times.get(key, 0.0), ref.get(key, 0.0)
            ratio = f"{got / base:7.2f}x" if base > 1e-4 else f"{'-':>8}"
            line += f"  {got * 1e3:{w}.1f}ms{ratio}"
        print(line)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buildings", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--brute", action="store_true", help="also run the dense map without the index (once)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="wall time, or this process's CPU time")
    ap.add_argument("--top", type=float, default=60.0, help="the tallest building (m); over 100 m some are in the way")
    ap.add_argument("--flight", action="store_true", help="both maps in flight mode (the feasibility rules)")
    ap.add_argument("--algorithm", default="acosrar", help="the planner (e.g. auto, flight mode's default)")
    args = ap.parse_args()
    CLOCK[0] = time.process_time if args.clock == "cpu" else time.perf_counter
    ALGORITHM[0] = args.algorithm
    paper = paper_scenario(1)
    dense = dense_paper1(args.buildings, args.seed, args.top)
    if args.flight:  # a paper-mode search gives up when its first population is all infeasible, as the paper's does
        paper, dense = (dataclasses.replace(sc, mode="flight") for sc in (paper, dense))
    t0 = time.perf_counter()
    index = cost_index(dense)
    build = time.perf_counter() - t0
    print(
        f"{dense.name}: index {index.shape[0]}x{index.shape[1]} cells, {index.nbytes / 1e6:.2f} MB, "
        f"built in {build * 1e3:.1f} ms"
    )
    for sc in (paper, dense):  # compile
        with contextlib.suppress(InfeasibleScenarioError):  # a tiny budget may find no path through tall buildings
            plan_path(sc, args.algorithm, pop_size=20, iterations=2, seed=args.seed)
    # Best of --repeat rounds alternating the two maps (the machine's load hits both alike).
    ref: tuple[float, float, float, dict[str, float]] = (np.inf, np.inf, np.nan, {})
    idx = ref
    for _ in range(args.repeat):
        ref = min(ref, _run(paper, args.seed), key=lambda r: r[1])  # the fastest plan_path of each map
        idx = min(idx, _run(dense, args.seed), key=lambda r: r[1])
    print(f"paper:1             optimiser {ref[0]:7.2f} s, plan_path {ref[1]:7.2f} s, cost {ref[2]:.2f}")
    runs = [("index", dense, idx)]
    if args.brute:
        previous = set_index_mode("none")
        try:
            runs.append(("brute force", dense, _run(dense, args.seed)))
        finally:
            set_index_mode(previous)
    for label, sc, got in runs:
        print(
            f"{sc.name} {label:<11} optimiser {got[0]:7.2f} s ({got[0] / ref[0]:.2f}x), plan_path {got[1]:7.2f} s "
            f"({got[1] / ref[1]:.2f}x), cost {got[2]:.2f}"
        )
    print()
    _phase_table(ref[3], [(f"{sc.name} {label}", got[3]) for label, sc, got in runs])


if __name__ == "__main__":
    main()
