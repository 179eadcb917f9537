"""Stated resource limits, checked before anything is allocated, so a typo never becomes a MemoryError.

The limits are far above the paper's sizes (a 1045 × 879 DEM, 500 ants × 30 waypoints × 8
cylinders) and well below what one 24 GiB machine can hold; a user who needs more can raise them
through the environment variables named here.
"""

from __future__ import annotations

import os

from .errors import ResourceLimitError


def _env_int(name: str, default: int) -> int:
    text = os.environ.get(name)
    if not text:
        return default
    try:
        value = int(text)
    except ValueError:
        raise ResourceLimitError(f"${name} must be a whole number, got {text!r}") from None
    if value < 1:
        raise ResourceLimitError(f"${name} must be positive, got {value}")
    return value


#: Largest DEM, in cells (400 MB as float64; a 7,000 × 7,000 map). Override: $UAVPLAN_MAX_DEM_CELLS.
MAX_DEM_CELLS = 50_000_000
#: Largest population batch, as pop_size × (waypoints + 1) × max(obstacles, 1): the size of the segment × obstacle
#: arrays the numpy cost and the repair build (160 MB each; the obstacle count: ``spatial_index.batch_obstacles``).
#: Override: $UAVPLAN_MAX_BATCH.
MAX_BATCH_ELEMENTS = 20_000_000
#: Largest evaluation budget of one run (about 15 minutes of cost evaluation at 10 waypoints).
MAX_EVALUATIONS = 1_000_000_000
#: Most iterations of one run: each keeps a best-so-far record (history), so this bounds its memory.
MAX_ITERATIONS = 10_000_000
#: Most interior waypoints a path may have.
MAX_WAYPOINTS = 1000
#: Most control steps one simulated flight may take (time limit / dt). Override: $UAVPLAN_MAX_FLIGHT_STEPS.
MAX_FLIGHT_STEPS = 2_000_000


#: Largest |altitude| (m, absolute or above ground) of a point read back from a result.json: far above any UAV and
#: any terrain, and small enough that densifying a leg to it stays cheap (a damaged file once asked for 15 PiB).
MAX_ALTITUDE_M = 20_000.0

#: Most check points of one DWA rollout (horizon / check_step): 250 s at the default 0.25 s.
MAX_ROLLOUT_POINTS = 1000


def check_dem_cells(rows: int, cols: int, source: str) -> None:
    """Refuse a DEM larger than :data:`MAX_DEM_CELLS` before it is read or generated."""
    limit = _env_int("UAVPLAN_MAX_DEM_CELLS", MAX_DEM_CELLS)
    cells = int(rows) * int(cols)
    if cells > limit:
        raise ResourceLimitError(
            f"DEM {source}: {rows} x {cols} = {cells:,} cells is more than the limit of {limit:,} "
            f"(about {8 * cells / 2**30:.1f} GiB); use a smaller or downsampled map, or raise $UAVPLAN_MAX_DEM_CELLS"
        )


def check_batch(pop_size: int, n_waypoints: int, n_obstacles: int) -> None:
    """Refuse a population whose per-iteration arrays would exceed :data:`MAX_BATCH_ELEMENTS`."""
    if n_waypoints > MAX_WAYPOINTS:
        raise ResourceLimitError(f"{n_waypoints} waypoints is more than the limit of {MAX_WAYPOINTS}")
    limit = _env_int("UAVPLAN_MAX_BATCH", MAX_BATCH_ELEMENTS)
    size = int(pop_size) * (int(n_waypoints) + 1) * max(int(n_obstacles), 1)
    if size > limit:
        raise ResourceLimitError(
            f"population {pop_size} x {n_waypoints + 1} segments x {max(n_obstacles, 1)} obstacle(s) = {size:,} "
            f"is more than the limit of {limit:,} per batch; use a smaller --pop or fewer waypoints, "
            "or raise $UAVPLAN_MAX_BATCH"
        )


def check_flight_steps(time_limit: float, dt: float) -> None:
    """Refuse a simulation whose time limit over its control step exceeds :data:`MAX_FLIGHT_STEPS`."""
    limit = _env_int("UAVPLAN_MAX_FLIGHT_STEPS", MAX_FLIGHT_STEPS)
    steps = time_limit / dt
    if not steps <= limit:
        raise ResourceLimitError(
            f"a flight of up to {time_limit:g} s at a {dt:g} s control step is {steps:,.0f} steps, more than the "
            f"limit of {limit:,}; use a larger --dt or a shorter --time-limit"
        )


def check_rollout_points(duration: float, step: float, what: str, fix: str) -> None:
    """Refuse a DWA rollout (``duration`` checked every ``step`` s) of more than :data:`MAX_ROLLOUT_POINTS` points."""
    points = duration / step
    if not points <= MAX_ROLLOUT_POINTS:
        raise ResourceLimitError(
            f"{what} of {duration:g} s checked every {step:g} s is {points:,.0f} check points per rollout, "
            f"more than the limit of {MAX_ROLLOUT_POINTS}; {fix}"
        )


def check_budget(evaluations: int, pop_size: int) -> None:
    """Refuse a budget above :data:`MAX_EVALUATIONS` or one that takes more than :data:`MAX_ITERATIONS` iterations."""
    if evaluations > MAX_EVALUATIONS:
        raise ResourceLimitError(
            f"a budget of {evaluations:,} evaluations is more than the limit of {MAX_EVALUATIONS:,}; "
            "use fewer --iters or --evals"
        )
    if evaluations / max(pop_size, 1) > MAX_ITERATIONS:
        raise ResourceLimitError(
            f"{evaluations:,} evaluations at a population of {pop_size} is more than {MAX_ITERATIONS:,} iterations; "
            "use a larger --pop or a smaller budget"
        )
