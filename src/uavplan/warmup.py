"""``uavplan warmup``: compile the numba kernels into numba's on-disk cache once, right after installing.

numba compiles a kernel on its first call and, with ``cache=True``, keeps the machine code on disk;
later processes load it in milliseconds. Compiling all the kernels of a plan takes several seconds,
so without this step the very first ``uavplan plan`` after installing pays for it. The warm-up runs
a tiny plan, a tiny cost evaluation and a second of DWA flight (with a moving sphere) on the default
scenario: the kernels see the same argument types (dtypes, layouts, read-only flags) as in any
paper-budget plan, ``uavplan cost`` or ``uavplan fly`` call, so every signature those need is then in
the cache (``tests/test_startup.py`` checks that).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: The kernel modules a plan (ACOSRA_R and the other optimisers), a cost evaluation or a DWA flight (``uavplan fly``)
#: uses (``uavplan.<name>``).
KERNEL_MODULES = (
    "_path_numba",
    "_cost_numba",
    "_index_numba",
    "_prism_numba",
    "_csv_numba",
    "_random_numba",
    "_special_numba",
    "_cmaes_numba",
    "local._solids_numba",
)


@dataclass(frozen=True)
class WarmUp:
    """What a warm-up did: seconds, and how many kernel signatures it compiled and how many it loaded from the cache."""

    seconds: float
    compiled: int
    loaded: int


def kernel_signatures() -> dict[str, list[str]]:
    """Every compiled signature of every numba kernel loaded so far in this process, by ``module.kernel``."""
    return {name: [str(sig) for sig in kernel.signatures] for name, kernel in _kernels() if kernel.signatures}


def _kernels(imported_only: bool = False) -> Iterator[tuple[str, Any]]:
    """``(module.kernel, dispatcher)`` for every numba kernel of the kernel modules (``imported_only``: of those
    this process has imported already, importing none)."""
    from ._optional import numba_module

    names = [n for n in KERNEL_MODULES if not imported_only or f"{__package__}.{n}" in sys.modules]
    for module in (numba_module(name) for name in names):
        if module is None:
            continue
        for name, obj in vars(module).items():
            if hasattr(obj, "stats") and getattr(obj, "__module__", None) == module.__name__:
                yield f"{module.__name__}.{name}", obj


def _cache_counts(imported_only: bool = False) -> tuple[int, int]:
    """Signatures compiled (cache misses, nested kernels included) and loaded from the cache, in this process."""
    stats = [kernel.stats for _, kernel in _kernels(imported_only)]
    return sum(sum(s.cache_misses.values()) for s in stats), sum(sum(s.cache_hits.values()) for s in stats)


def compiled_here() -> int:
    """How many kernel signatures numba has compiled in this process, not loaded from its cache (0 once warm)."""
    return _cache_counts(imported_only=True)[0]


def warm_up() -> WarmUp:
    """Run every kernel a plan and a cost evaluation use once, so that numba compiles (or loads) and caches them."""
    from .cost import evaluate_grouped
    from .optimisers._stochastic import _KERNEL_MIN_DRAWS, standard_normal
    from .optimisers.cmaes import linquad_unit
    from .pathio import read_waypoint_table
    from .planner import plan_path
    from .repair import repair_waypoints
    from .scenario import default_scenario

    tic = time.perf_counter()
    scenario = default_scenario()
    plan = plan_path(scenario, "acosrar", pop_size=20, iterations=3, seed=1, smoothing="none")
    # Which repair operators a tiny plan draws is chance: run each on waypoints inside the cylinders.
    o = scenario.obstacles
    inside = np.stack([o.cx, o.cy, np.full(o.count, float(np.mean(scenario.altitude)))], axis=1)[None]
    for operator in ("x", "y", "z"):
        repair_waypoints(scenario, inside, operator, np.random.default_rng(0))
    standard_normal(np.random.default_rng(0), _KERNEL_MIN_DRAWS)  # a tiny plan's draws are all below the threshold
    linquad_unit(np.zeros((2, scenario.n_waypoints * 3)))  # CMA-ES's box transformation, the type its ask gives
    with tempfile.TemporaryDirectory(prefix="uavplan-warmup-") as tmp:
        csv = Path(tmp) / "paths.csv"
        rows = [f"1,{x!r},{y!r},{z!r}" for x, y, z in np.asarray(plan.points[1:-1]).tolist()]
        csv.write_text("path,x,y,z\n" + "\n".join(rows) + "\n", encoding="utf-8")
        table = read_waypoint_table(csv, scenario.terrain, start=scenario.start, goal=scenario.goal)
    evaluate_grouped(scenario, table.points, table.starts, table.counts).json_text(table.ids)  # cost --json's writer
    _fly_briefly(scenario, np.asarray(plan.flight_path, dtype=np.float64))
    compiled, loaded = _cache_counts()
    return WarmUp(time.perf_counter() - tic, compiled, loaded)


def _fly_briefly(scenario: Any, points: np.ndarray) -> None:
    """A second of ``uavplan fly`` along ``points`` past a thin cylinder set beside the start and with a moving sphere
    ahead: the DWA's static and moving-obstacle kernels, and the clearances its log records, compile (they take the
    cylinders and the prisms in one layout)."""
    import dataclasses

    from .geometry import Cylinders
    from .local.globalpath import GlobalPath
    from .local.obstacles import MovingObstacles, MovingSphere
    from .local.simulate import simulate

    path = GlobalPath(points)
    p0, p1 = path.points[0], path.points[min(5, len(path.points) - 1)]
    ahead = (p1 - p0)[:2] / max(float(np.hypot(*(p1 - p0)[:2])), 1e-9)
    beside = p0[:2] + 12.0 * np.array([-ahead[1], ahead[0]])
    o = scenario.obstacles
    rows = [*np.stack([o.cx, o.cy, o.base, o.radius, o.height], axis=1).tolist(), [*beside, 0.0, 1.0, 1e4]]
    near = dataclasses.replace(scenario, obstacles=Cylinders.from_rows(rows))
    sphere = MovingSphere((float(p1[0]), float(p1[1]), float(p1[2])), 2.0, (0.5, 0.0, 0.0))
    simulate(near, path, MovingObstacles([sphere]), time_limit=1.0)


__all__ = ["KERNEL_MODULES", "WarmUp", "compiled_here", "kernel_signatures", "warm_up"]
