"""Seconds per DWA control step on dense maps, against 8 cylinders, in one run (issue 23).

The maps of ``benchmarks/dense_maps.py`` (400 x 340 synthetic hills): 8 cylinders, then 5,000 cylinders, 5,000
square prisms and a mix (half each), standing 5 m on the ground ("low": checked, as every obstacle near the UAV
is, but far under the 150 m flight), and the mix with mixed heights (5-150 m: in the way); then the real example
(examples/real_mission: central Helsinki, its 446 OSM buildings as prisms, margin 5 m) with and without its
buildings. On each map the UAV flies ``--seconds`` of its mission (the straight start-goal line on the synthetic
maps, a short ACOSRA_R plan on the real one) with the spatial index and with ``--index none`` (brute force); both
flights must be the same step for step (checked). Printed: ms per step (the least median of ``--repeat`` flights, the
variants alternating), the none/index ratio and the step rate against the 8-cylinder flight timed in the same
rounds (x8: 1.0 is as fast, the issue's target is >= 0.5). The real example needs the geo and example extras
(else it is skipped).

    taskset -c 1 .venv/bin/python benchmarks/dense_dwa.py [--seconds 15] [--repeat 3] [--no-real]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dense_maps import dense_scenario, synthetic_terrain  # noqa: E402

from uavplan.local import GlobalPath, simulate  # noqa: E402
from uavplan.local.globalpath import absolute_point  # noqa: E402
from uavplan.scenario import Scenario  # noqa: E402
from uavplan.spatial_index import set_index_mode  # noqa: E402


def straight_path(sc: Scenario) -> GlobalPath:
    """The straight line from the start to the goal (absolute altitudes)."""
    return GlobalPath(np.stack([absolute_point(sc, sc.start), absolute_point(sc, sc.goal)]))


def planned_path(sc: Scenario) -> GlobalPath:
    """A short ACOSRA_R plan (population 50, 30 iterations, seed 1) of the scenario."""
    from uavplan.planner import plan_path

    plan = plan_path(sc, "acosrar", pop_size=50, iterations=30, seed=1)
    return GlobalPath(np.asarray(plan.flight_path, dtype=np.float64), 2.0)


def fly(sc: Scenario, path: GlobalPath, seconds: float, index: str) -> tuple[float, np.ndarray, float]:
    """(median ms per control step, the positions flown, the seconds the whole flight took) with ``index``."""
    previous = set_index_mode(index)  # type: ignore[arg-type]
    try:
        t0 = time.perf_counter()
        flight = simulate(sc, path, time_limit=seconds)
        wall = time.perf_counter() - t0
    finally:
        set_index_mode(previous)
    return float(np.median(flight.log.step_ms[1:])), flight.log.pos, wall


def cases(args: argparse.Namespace, tmp: Path) -> list[tuple[str, Callable[[], tuple[Scenario, GlobalPath]]]]:
    """The maps, each built when its turn comes."""
    terrain = synthetic_terrain()

    def synthetic(k: int, heights: str, kind: str) -> Callable[[], tuple[Scenario, GlobalPath]]:
        def build() -> tuple[Scenario, GlobalPath]:
            sc = dense_scenario(terrain, k, args.seed, heights, kind)
            return sc, straight_path(sc)

        return build

    out = [
        ("8 cylinders", synthetic(8, "low", "cylinders")),
        ("5000 cylinders", synthetic(5000, "low", "cylinders")),
        ("5000 prisms", synthetic(5000, "low", "prisms")),
        ("5000 mix", synthetic(5000, "low", "mix")),
        ("5000 mix, mixed h", synthetic(5000, "mixed", "mix")),
    ]
    if not args.no_real:
        try:
            from real_mission_cost import mission

            import uavplan.world.mission  # noqa: F401  (the geo extra)
        except (ImportError, SystemExit) as exc:
            print(f"(real example skipped: {exc})")
            return out

        def real(buildings: bool) -> Callable[[], tuple[Scenario, GlobalPath]]:
            def build() -> tuple[Scenario, GlobalPath]:
                full = mission(tmp, buildings=True)
                sc = full if buildings else mission(tmp, buildings=False)
                return sc, planned_path(full)  # the same path with and without the buildings

            return build

        out += [("real, no buildings", real(False)), ("real, 446 buildings", real(True))]
    return out


def main(argv: list[str] | None = None) -> int:
    """Fly every map and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="flight time simulated per run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-real", action="store_true", help="skip the real example")
    args = ap.parse_args(argv)
    print(
        f"dense_dwa: {args.seconds:g} s of flight per run (dt 0.1 s), best mean of {args.repeat}; "
        "ms per DWA step; x8: step rate against the 8-cylinder flight (index) timed alongside"
    )
    print(f"{'map':>20} {'obstacles':>10} {'index ms':>9} {'none ms':>9} {'none/idx':>8} {'x8':>6} {'x8 none':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        maps = cases(args, Path(tmp))
        base_sc, base_path = maps[0][1]()
        fly(base_sc, base_path, 1.0, "auto")  # compile and warm up
        for name, build in maps:
            sc, path = build()
            fly(sc, path, 1.0, "auto")
            best = {"8": np.inf, "auto": np.inf, "none": np.inf}
            pos: dict[str, np.ndarray] = {}
            for _ in range(args.repeat):
                # Alternating, the 8-cylinder flight among them: the machine's load hits every variant alike.
                for variant, index in (("8", "auto"), ("auto", "auto"), ("none", "none")):
                    scene, route = (base_sc, base_path) if variant == "8" else (sc, path)
                    ms, pos[variant], _ = fly(scene, route, args.seconds, index)
                    best[variant] = min(best[variant], ms)
            if not np.array_equal(pos["auto"], pos["none"]):
                print(f"MISMATCH {name}: the index and brute-force flights differ", file=sys.stderr)
                return 1
            count = sc.obstacles.count + sc.prisms.count
            auto, none, base = best["auto"], best["none"], best["8"]
            print(
                f"{name:>20} {count:>10} {auto:>9.3f} {none:>9.3f} {none / auto:>8.2f} {base / auto:>6.2f} "
                f"{base / none:>7.2f}  (8 cylinders {base:.3f} ms; {pos['auto'].shape[0] - 1} steps)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
