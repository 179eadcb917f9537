"""Seconds per DWA control step on dense maps, against 8 cylinders, in one run (issue 23).

The maps of ``benchmarks/dense_maps.py`` (400 x 340 synthetic hills): 8 cylinders, then 5,000 cylinders, 5,000
square prisms and a mix (half each), standing 5 m on the ground ("low": checked, as every obstacle near the UAV
is, but far under the 150 m flight), and the mix with mixed heights (5-150 m: in the way); then the real example
(examples/real_mission: central Helsinki, its 446 OSM buildings as prisms, margin 5 m) with and without its
buildings. On each map the UAV flies ``--seconds`` of its mission (the straight start-goal line on the synthetic
maps, a short ACOSRA_R plan on the real one) with the spatial index and with ``--index none`` (brute force); both
flights must be the same step for step (checked). Printed: ms per step (the least median of ``--repeat`` flights, the
variants alternating), the none/index ratio and the step rate against a reference flight timed in the same
rounds (x ref: 1.0 is as fast; the 8-cylinder map, or for the real buildings the real example without them; the
issue's target is >= 0.5). The real example needs the geo and example extras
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


Build = Callable[[], tuple[Scenario, GlobalPath]]


def cases(args: argparse.Namespace, tmp: Path) -> list[tuple[str, Build, Build]]:
    """The maps (name, build, the reference map's build), each built when its turn comes."""
    terrain = synthetic_terrain()

    def synthetic(k: int, heights: str, kind: str) -> Build:
        def build() -> tuple[Scenario, GlobalPath]:
            sc = dense_scenario(terrain, k, args.seed, heights, kind)
            return sc, straight_path(sc)

        return build

    eight = synthetic(8, "low", "cylinders")
    out = [
        ("8 cylinders", eight, eight),
        ("5000 cylinders", synthetic(5000, "low", "cylinders"), eight),
        ("5000 prisms", synthetic(5000, "low", "prisms"), eight),
        ("5000 mix", synthetic(5000, "low", "mix"), eight),
        ("5000 mix, mixed h", synthetic(5000, "mixed", "mix"), eight),
    ]
    if not args.no_real:
        try:
            from real_mission_cost import mission

            import uavplan.world.mission  # noqa: F401  (the geo extra)
        except (ImportError, SystemExit) as exc:
            print(f"(real example skipped: {exc})")
            return out
        cache: dict[bool, tuple[Scenario, GlobalPath]] = {}

        def real(buildings: bool) -> Build:
            def build() -> tuple[Scenario, GlobalPath]:
                if buildings not in cache:
                    full = mission(tmp, buildings=True)
                    path = planned_path(full)  # the same path with and without the buildings
                    cache[True], cache[False] = (full, path), (mission(tmp, buildings=False), path)
                return cache[buildings]

            return build

        out += [("real, no buildings", real(False), eight), ("real, 446 buildings", real(True), real(False))]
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
        f"dense_dwa: {args.seconds:g} s of flight per run (dt 0.1 s), best median of {args.repeat}; ms per DWA "
        "step; x ref: step rate against the reference map's flight (index) timed in the same rounds (8 cylinders; "
        "for the real example's buildings, the real example without them)"
    )
    head = ("map", 20), ("obstacles", 10), ("index ms", 9), ("none ms", 9), ("none/idx", 8), ("x ref", 6)
    print(" ".join(f"{name:>{width}}" for name, width in head), f"{'x ref none':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, build, reference in cases(args, Path(tmp)):
            sc, path = build()
            ref_sc, ref_path = reference()
            fly(sc, path, 1.0, "auto")  # compile and warm up
            fly(ref_sc, ref_path, 1.0, "auto")
            best = {"ref": np.inf, "auto": np.inf, "none": np.inf}
            pos: dict[str, np.ndarray] = {}
            for _ in range(args.repeat):
                # Alternating, the reference flight among them: the machine's load hits every variant alike.
                for variant, index in (("ref", "auto"), ("auto", "auto"), ("none", "none")):
                    scene, route = (ref_sc, ref_path) if variant == "ref" else (sc, path)
                    ms, pos[variant], _ = fly(scene, route, args.seconds, index)
                    best[variant] = min(best[variant], ms)
            if not np.array_equal(pos["auto"], pos["none"]):
                print(f"MISMATCH {name}: the index and brute-force flights differ", file=sys.stderr)
                return 1
            count = sc.obstacles.count + sc.prisms.count
            auto, none, ref = best["auto"], best["none"], best["ref"]
            print(
                f"{name:>20} {count:>10} {auto:>9.3f} {none:>9.3f} {none / auto:>8.2f} {ref / auto:>6.2f} "
                f"{ref / none:>10.2f}  (reference {ref:.3f} ms; {pos['auto'].shape[0] - 1} steps)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
