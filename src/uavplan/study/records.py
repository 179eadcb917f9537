"""One finished run of a study, as the store keeps it and the report reads it.

This is the contract between the runner/store (which write records) and the report (which reads
them): the report never touches SQL, it works on lists of :class:`RunRecord`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Number of points of the fixed best-so-far grid: evaluation counts budget·k/HISTORY_POINTS, k = 1..HISTORY_POINTS.
HISTORY_POINTS = 100


def history_grid(budget: int, points: int = HISTORY_POINTS) -> NDArray[np.int64]:
    """Evaluation counts at which every run's best-so-far is recorded (the same for every run of a budget)."""
    k = np.arange(1, points + 1, dtype=np.int64)
    return np.maximum((budget * k) // points, 1)


def history_on_grid(
    history: NDArray[np.float64], history_evaluations: NDArray[np.int64], grid: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Best-so-far at each grid count: the last recorded best at or before that count (inf before the first)."""
    idx = np.searchsorted(history_evaluations, grid, side="right") - 1
    out = np.full(grid.shape, math.inf)
    ok = idx >= 0
    out[ok] = history[idx[ok]]
    return out


@dataclass(frozen=True)
class RunRecord:
    """The identity, settings and outcome of one optimiser run (infeasible runs have ``cost = inf``)."""

    run_id: str  # hash of the full effective configuration and package version
    experiment: str  # name of the study the run belongs to (config ``name``), e.g. "paper_grid"
    label: str  # display name of the algorithm variant, e.g. "ACOSRA_R" or "ACOSRA_R (code)"
    algorithm: str  # registry name, e.g. "acosrar"
    params: dict[str, Any]  # every resolved optimiser parameter
    scenario: str  # scenario reference, e.g. "paper:4" or a TOML path
    case: int | None  # paper case number, None for other scenarios
    scenario_hash: str  # content hash of DEM, obstacles and mission
    waypoints: int
    run_index: int  # 0-based index of the run within its cell; the seed derives from it
    seed: int  # the study's base seed: the run's generator is default_rng(SeedSequence([seed, run_index]))
    # (runs imported from old JSON-lines files used default_rng(seed); their config says seeding "legacy")
    pop_size: int
    budget: int  # evaluations
    profile: str
    encoding: dict[str, Any]  # encoding overrides, e.g. {"phi_axis": "reference"}
    version: str  # uavplan version that made the run
    cost: float
    feasible: bool
    terms: dict[str, float]  # cost terms of the best solution
    evaluations: int
    wall_time_s: float  # optimiser only
    path: list[list[float]]  # start, waypoints, goal (z above ground)
    history: tuple[float, ...] = field(default=())  # best-so-far at history_grid(budget)
    # wall seconds since the optimiser started (seeding included) at which each history value was recorded;
    # () for runs made before the time axis was kept (the committed paper store's)
    history_seconds: tuple[float, ...] = field(default=())
    sweep: dict[str, Any] = field(default_factory=dict)  # values of swept parameters, e.g. {"mu": 0.5, "lam": 2}
    repair_style: str = ""  # resolved repair style ("exact" or "reference"; "" when unknown, e.g. imported)
    config: dict[str, Any] = field(default_factory=dict)  # the full effective configuration run_id hashes
    host: str = ""  # machine that ran it (wall times of a cluster mix machines)
