"""Time of the flight-path check (``trajectory.curve_safety``) over many prisms, block-wise against whole tables.

On the default scenario's hills (its cylinders removed), N small square buildings stand at random (seeded)
positions; a straight curve crosses the map 1 unit between samples, above their tops (the common case of a
path over a city: nothing is hit, every building is near in plan). ``curve_safety`` tests the prisms block
by block against the prisms near each block of samples; the baseline, in the same run, computes what it
replaces: the whole (samples x prisms) clearance table and both hit tests over every prism. The ratio
baseline / block-wise is printed per N, and that both give the same least clearance.

    .venv/bin/python benchmarks/prism_checks.py [--counts 100 1000 4000] [--repeat 3]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
from _timing import best_time  # (benchmarks/, on the path of a script run from there)

from uavplan import geometry, trajectory
from uavplan.scenario import Cylinders, Prisms, Scenario, default_scenario


def city(count: int, seed: int = 0) -> Scenario:
    """The default hills with ``count`` 3 x 3 buildings 120 m tall (absolute, from 0) at random places."""
    rng = np.random.default_rng(seed)
    sc = default_scenario()
    corners = rng.uniform([5.0, 5.0], [390.0, 330.0], size=(count, 2))
    square = np.array([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0), (0.0, 3.0)])
    squares = [[square + c] for c in corners]
    prisms = Prisms.from_footprints(squares, 0.0, 120.0)
    return replace(sc, obstacles=Cylinders.from_rows([]), prisms=prisms, safety=replace(sc.safety, obstacle_margin=0.0))


def main() -> None:
    """Print, per N, the time of both checks and their ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[100, 1000, 4000])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    pts = trajectory.densify_polyline(np.array([[30.0, 30.0, 400.0], [370.0, 310.0, 400.0]]))
    print(f"{pts.shape[0]} samples; best of {args.repeat}")
    print(f"{'N':>6} {'whole tables (s)':>17} {'block-wise (s)':>15} {'ratio':>6}  same least clearance")
    for count in args.counts:
        sc = city(count)

        def whole(sc: Scenario = sc) -> float:
            table = trajectory.obstacle_clearance(sc, pts)
            for solids in (sc.keep_out_prisms(), sc.keep_out_prisms_paper()):
                geometry.segments_hit_prisms(solids, pts[:-1], pts[1:]).any()
            return float(table.min())

        def blocks(sc: Scenario = sc) -> float:
            return trajectory.curve_safety(sc, pts).min_obstacle_clearance

        same = whole() == blocks()
        t_whole, t_blocks = best_time(whole, args.repeat), best_time(blocks, args.repeat)
        print(f"{count:>6} {t_whole:>17.3f} {t_blocks:>15.3f} {t_whole / t_blocks:>6.1f}  {same}")


if __name__ == "__main__":
    main()
