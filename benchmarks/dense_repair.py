"""Repair throughput on dense maps (issue 23): the numba kernels with and without the spatial index, and the numpy
operators, on cylinders, prisms and a mix, one run; then ACOSRA_R on the real example with either repair.

The map is ``benchmarks/dense_maps.py``'s 400 × 340 synthetic hills with 8 cylinders, 5,000 cylinders, 5,000 square
prisms or a mix of 5,000 (every other one a square), none within 15 m of the start or goal. ``--paths``
10-waypoint paths, random (uniform on the map, 100-200 m above ground) or near-optimal (the start-goal line jittered
by N(0, 3 m)), are repaired by ``repair_waypoints`` with each operator in turn (x, y, z) as the numba kernels on the
index, the kernels by brute force (``set_index_mode("none")``) and the numpy operators (what a map with prisms ran
before); the three must agree bit for bit (checked). ``--heights`` as dense_maps.py: "low" (5 m, under every path:
the repair finds nothing to move, so this times the infeasibility test), "mixed" (5-150 m: many waypoints inside
one, the moves themselves) or "tall" (300 m). Printed: repaired paths/s (best of ``--repeat``, the three operators'
paths over their time), the share of waypoints moved, and each rate's ratio (x8) to the 8-cylinder rate of the same
run (the better of its two numba columns, which run the same brute-force code: up to 16 obstacles the index is off),
and the index's ratio to the numpy operators on the same map.

``--mission`` then times ACOSRA_R on examples/real_mission (central Helsinki, 446 OSM buildings and one zone prism,
margin 5 m; README "Plan a real mission"; needs the geo and example extras) with the numba repair and with the numpy
one (``repair.path_kernels`` patched out: what main ran on a map with prisms), alternating, in the same process;
the two plans must be the same bit for bit (checked). Printed: the optimiser's wall time, the time inside
repair_waypoints, and the ratios.

    taskset -c 1 .venv/bin/python benchmarks/dense_repair.py [--paths 2000] [--repeat 3] [--heights low mixed]
        [--mission] [--pop 500] [--iterations 200]

Measured at fcc0777 (``--paths 1000 --repeat 3``; 2 shared cores, load 3-4: the two 8-cylinder columns, the same
code, differed by up to 4x, so read the ratios as rough), random / near-optimal populations, x8 = ratio to 8
cylinders: low obstacles, 5,000 prisms 5.23 / 5.14 M paths/s (0.88 / 0.88), 875x / 1,041x the numpy operators;
5,000 cylinders 0.90 / 0.97, mix 0.83 / 0.90. Mixed heights (16 % of random waypoints moved): 5,000 prisms 34 k /
209 k paths/s, 15x / 39x numpy; 5,000 cylinders 82 k / 685 k. ``--mission --repeat 2``: ACOSRA_R at the paper
budget on the real example, optimiser 13.87 s -> 2.24 s (0.16x), of which repair 11.73 s -> 0.44 s (0.038x), the
same plan.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"
# The batch limit guards the numpy backends' (m, segments, K) arrays; the numba kernels do not build them.
os.environ.setdefault("UAVPLAN_MAX_BATCH", str(10**9))

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dense_maps import dense_scenario, near_optimal_paths, random_paths, synthetic_terrain  # noqa: E402

from uavplan import repair, spatial_index  # noqa: E402
from uavplan.repair import infeasible_waypoints, repair_waypoints  # noqa: E402
from uavplan.scenario import Scenario  # noqa: E402

CASES = ((8, "cylinders"), (5_000, "cylinders"), (5_000, "prisms"), (5_000, "mix"))
VARIANTS = ("numba index", "numba brute", "numpy")


def _repair_all(sc: Scenario, w: np.ndarray, variant: str, seed: int) -> list[np.ndarray]:
    """The x, y and z repairs of ``w`` by one variant (each from its own seeded generator)."""
    backend = "numpy" if variant == "numpy" else "auto"
    previous = spatial_index.set_index_mode("none" if variant == "numba brute" else "auto")
    try:
        return [
            repair_waypoints(sc, w, op, np.random.default_rng(seed + i), backend=backend)  # type: ignore[arg-type]
            for i, op in enumerate("xyz")
        ]
    finally:
        spatial_index.set_index_mode(previous)


def rates(sc: Scenario, w: np.ndarray, repeat: int, seed: int) -> dict[str, float]:
    """Best repaired paths/s of each variant over ``repeat`` rounds (after a warm-up one that also checks that the
    variants agree bit for bit); the variants alternate within a round, so the machine's load hits them alike."""
    outputs = {v: _repair_all(sc, w, v, seed) for v in VARIANTS}
    for v in VARIANTS[1:]:
        for a, b in zip(outputs[VARIANTS[0]], outputs[v], strict=True):
            if not np.array_equal(a, b):
                raise SystemExit(f"{sc.name}: {v} differs from {VARIANTS[0]}")
    best = dict.fromkeys(VARIANTS, np.inf)
    for _ in range(repeat):
        for v in VARIANTS:
            t0 = time.perf_counter()
            _repair_all(sc, w, v, seed)
            best[v] = min(best[v], time.perf_counter() - t0)
    return {v: 3 * w.shape[0] / best[v] for v in VARIANTS}


def repair_table(paths: int, repeat: int, seed: int, heights: str) -> None:
    """One table: every case, both kinds of population."""
    terrain = synthetic_terrain()
    print(f"repair: {paths} paths x 10 waypoints, x/y/z in turn, {heights} obstacles, best of {repeat}")
    print(f"{'obstacles':<16} {'paths':<13} {'moved':>6} " + " ".join(f"{v + ' (x8)':>22}" for v in VARIANTS), end="")
    print(f" {'index/numpy':>12}")
    ref: dict[str, float] = {}
    for k, kind in CASES:
        sc = dense_scenario(terrain, k, seed, heights, kind)
        for population in ("random", "near-optimal"):
            rng = np.random.default_rng(seed + 1)
            w = random_paths(paths, 10, rng) if population == "random" else near_optimal_paths(sc, paths, 10, rng)
            got = rates(sc, w, repeat, seed)
            # with 8 cylinders the index is off (brute force either way): the same code twice, so the better of
            # the two is the 8-cylinder rate (the ratios err low, not high)
            ref.setdefault(population, max(got["numba index"], got["numba brute"]))
            moved = float(infeasible_waypoints(sc, w).mean())
            cells = " ".join(f"{got[v] / 1e3:>13.1f} k ({got[v] / ref[population]:5.2f})" for v in VARIANTS)
            label = f"{k:,} {kind}"
            print(f"{label:<16} {population:<13} {moved:>6.1%} {cells} {got['numba index'] / got['numpy']:>12.2f}")


@contextmanager
def numpy_repair(on: bool) -> Iterator[None]:
    """With ``on``, the repair's numpy operators (``repair.path_kernels`` patched out; the other kernels stay)."""
    saved = repair.path_kernels
    if on:
        repair.path_kernels = lambda: None  # type: ignore[assignment]
    try:
        yield
    finally:
        repair.path_kernels = saved  # type: ignore[assignment]


def _timed_repairs(log: list[float]) -> Callable[..., Any]:
    """``repair_waypoints`` that adds its wall time to ``log[0]`` (patched into the problem module)."""
    inner = repair.repair_waypoints

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            log[0] += time.perf_counter() - t0

    return timed


def mission_table(pop: int, iterations: int, repeat: int, seed: int) -> None:
    """ACOSRA_R on the real example with the numba and the numpy repair, alternating."""
    import uavplan.problem as problem_module
    from uavplan.planner import plan_path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from real_mission_cost import mission

    with tempfile.TemporaryDirectory() as tmp:
        sc = mission(Path(tmp), buildings=True)
    print(
        f"ACOSRA_R on the real example ({sc.prisms.count} prisms, {sc.obstacles.count} cylinders), population {pop}, "
        f"{iterations} iterations, seed {seed}, best of {repeat}"
    )
    log = [0.0]
    saved = problem_module.repair_waypoints
    problem_module.repair_waypoints = _timed_repairs(log)  # type: ignore[assignment]
    try:
        for on in (False, True):  # compile, and a first run of each repair
            with numpy_repair(on):
                plan_path(sc, "acosrar", pop_size=20, iterations=2, seed=seed, smoothing="none")
        best: dict[str, tuple[float, float]] = {}
        plans: dict[str, Any] = {}
        for _ in range(repeat):
            for label in ("numpy repair", "numba repair"):
                with numpy_repair(label == "numpy repair"):
                    log[0] = 0.0
                    res = plan_path(sc, "acosrar", pop_size=pop, iterations=iterations, seed=seed, smoothing="none")
                wall = res.result.wall_time
                if label not in best or wall < best[label][0]:
                    best[label] = (wall, log[0])
                plans[label] = res
    finally:
        problem_module.repair_waypoints = saved  # type: ignore[assignment]
    a, b = plans["numpy repair"], plans["numba repair"]
    if not (np.array_equal(a.points, b.points) and a.result.cost == b.result.cost):
        raise SystemExit("the numba and numpy repairs gave different plans")
    (t_np, r_np), (t_nb, r_nb) = best["numpy repair"], best["numba repair"]
    print(f"numpy repair (before)  optimiser {t_np:7.2f} s, in repair {r_np:6.2f} s, cost {a.result.cost:.3f}")
    print(
        f"numba repair (after)   optimiser {t_nb:7.2f} s ({t_nb / t_np:.2f}x), in repair {r_nb:6.2f} s "
        f"({r_nb / r_np:.3f}x), the same plan"
    )


def main(argv: list[str] | None = None) -> int:
    """Print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=2_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--heights", nargs="*", default=["low", "mixed"], choices=["low", "mixed", "tall"])
    ap.add_argument("--mission", action="store_true", help="also time ACOSRA_R on the real example")
    ap.add_argument("--pop", type=int, default=500)
    ap.add_argument("--iterations", type=int, default=200)
    args = ap.parse_args(argv)
    for heights in args.heights:
        repair_table(args.paths, args.repeat, args.seed, heights)
        print()
    if args.mission:
        mission_table(args.pop, args.iterations, args.repeat, args.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
