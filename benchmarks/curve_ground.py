"""The flight path's ground profile (its lowest and highest height above the ground) by the exact walk over every
cell and by branch and bound on the terrain pyramid, one run (issue 23: the pyramid in the smoothed-path checks).

The flight path of a flight-mode ACOSRA_R plan on paper:3 (ground clearance 100 m, pop 50, 60 iterations, seed 1),
on the paper's map and in metres on the same map at 5 m cells and resampled (bilinear) to 1 m cells, densified to
the flight check's spacing. Both give the same numbers (checked); the pyramid's build is timed apart (a plan
with a ground clearance has built it already for its cost). On the maps in metres, the DWA's ground envelopes:
their first build and a later DWA's look-up. First, the kernel's first call in a fresh process (numba's cache
load, paid once per process).

    UAVPLAN_DATA_DIR=/work/shared/data .venv/bin/python benchmarks/curve_ground.py [--repeat 20]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _timing import best_time  # noqa: E402  (benchmarks/, on the path of a script run from there)

from uavplan import geometry, trajectory  # noqa: E402
from uavplan.planner import plan_path  # noqa: E402
from uavplan.scenario import paper_scenario  # noqa: E402
from uavplan.spatial_index import ground_envelopes, terrain_pyramid  # noqa: E402
from uavplan.world.terrain import Terrain  # noqa: E402

_FIRST_CALL = """
import time, numpy as np
from uavplan import _cost_numba as kernels
from uavplan.spatial_index import terrain_pyramid
from uavplan.world.terrain import Terrain
t = Terrain(np.random.default_rng(0).uniform(0, 50, (200, 200)), source="noise")
pyr, meta = terrain_pyramid(t)
pts = np.array([[1.0, 1.0, 100.0], [50.0, 60.0, 120.0], [150.0, 100.0, 90.0]])
kernels.segment_ground_profile(t.elevation, *pts[0], *pts[1], t.cell, t.cell_shift)  # the module's first load
t0 = time.perf_counter()
kernels.polyline_ground_extremes(t.elevation, pyr, meta, pts, t.cell, t.cell_shift)
print(time.perf_counter() - t0)
"""


def _first_call_ms() -> float:
    """The branch and bound's first call in a new process whose cost module is loaded already (ms): what a single
    ``plan`` pays once (the numba cache warm, as after ``uavplan warmup``)."""
    import subprocess
    import sys

    for _ in range(2):  # the first run may compile into the cache
        done = subprocess.run([sys.executable, "-c", _FIRST_CALL], check=True, capture_output=True, text=True)
    return float(done.stdout) * 1e3


def _row(label: str, terrain: Terrain, pts: np.ndarray, repeat: int) -> None:
    t0 = time.perf_counter()
    terrain_pyramid(terrain)
    build = time.perf_counter() - t0
    exact = geometry.polyline_ground_profile(terrain, pts)
    fast = trajectory._ground_extremes(terrain, pts)
    if fast != exact:
        raise SystemExit(f"{label}: MISMATCH {fast} != {exact}")
    t_exact = best_time(lambda: geometry.polyline_ground_profile(terrain, pts), repeat)
    t_fast = best_time(lambda: trajectory._ground_extremes(terrain, pts), repeat)
    print(
        f"{label:>22}: {len(pts) - 1:6d} pieces, lowest {exact[0]:8.3f}, highest {exact[1]:8.3f}; exact walk "
        f"{t_exact * 1e3:7.2f} ms, pyramid {t_fast * 1e3:6.3f} ms -> {t_exact / t_fast:6.1f}x "
        f"(pyramid built in {build:.3f} s)"
    )


def main(argv: list[str] | None = None) -> int:
    """Print one row per map."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    from scipy import ndimage

    base = paper_scenario(3).with_safety(obstacle_margin=0.0, ground_clearance=100.0)
    res = plan_path(base, "acosrar", pop_size=50, iterations=60, seed=1)
    pts = np.ascontiguousarray(res.flight_path)
    print(f"the kernel's first call in a fresh process (its load from numba's cache): {_first_call_ms():.1f} ms")
    _row("paper:3 (cells)", base.terrain, pts, args.repeat)
    elev = np.array(base.terrain.elevation)
    metres = pts.copy()
    metres[:, :2] = (metres[:, :2] - 0.5) * 5.0
    for cell, grid in ((5.0, elev), (1.0, ndimage.zoom(elev, 5, order=1, mode="nearest", grid_mode=True))):
        terrain = Terrain(grid, source=f"paper DEM at {cell:g} m", cell_size_m=cell, metric=True)
        (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
        on = metres.copy()
        on[:, 0], on[:, 1] = np.clip(on[:, 0], x0, x1), np.clip(on[:, 1], y0, y1)
        _row(f"paper:3 at {cell:g} m", terrain, trajectory.densify_polyline(on), args.repeat)
        # The DWA's envelopes on this map (radius 2 cells): built once per terrain and radius, then shared.
        t0 = time.perf_counter()
        ground_envelopes(terrain, 2)
        first = time.perf_counter() - t0
        again = best_time(lambda: ground_envelopes(terrain, 2), args.repeat)  # noqa: B023
        print(f"{'':>22}  the DWA's ground envelopes (radius 2): built in {first:.3f} s, then {again * 1e6:.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
