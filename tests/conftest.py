"""Shared fixtures: the paper DEM path and small hand-checkable scenarios on flat or sloped ground."""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import settings

from uavplan.scenario import CostParams, Cylinders, Scenario
from uavplan.world.terrain import DATA_DIR_ENV, PAPER_DEM_NAME, Terrain

# CI runs the property and fuzz tests on a fixed set of examples (derived from each test's name), so a
# submission's CI result does not depend on luck; local runs keep exploring new examples every time.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# The flight-cost constants of the spec (D = uav_size, L = danger_distance).
UAV_SIZE = 1.0
DANGER = 10.0


@pytest.fixture(scope="session")
def paper_dem() -> Path:
    """Path of ChrismasTerrain.tif from $UAVPLAN_DATA_DIR.

    Skips when the variable is unset (a checkout without the data); fails loudly when it is set but
    the file is not there, so that a mis-configured CI cannot silently skip the paper tests.
    """
    data_dir = os.environ.get(DATA_DIR_ENV)
    if not data_dir:
        pytest.skip(f"${DATA_DIR_ENV} is not set: the paper DEM tests need {PAPER_DEM_NAME}")
    path = Path(data_dir) / PAPER_DEM_NAME
    if not path.is_file():
        pytest.fail(f"${DATA_DIR_ENV}={data_dir} is set but {path} does not exist", pytrace=False)
    return path


@functools.lru_cache(maxsize=16)
def flat_terrain(width: int = 200, height: int = 200, level: float = 0.0) -> Terrain:
    """Flat ground at ``level`` metres (absolute altitude = z above ground + level); cached, as a
    Terrain is immutable."""
    return Terrain(np.full((height, width), float(level)), source="flat")


def sloped_terrain(width: int = 200, height: int = 200, slope: float = 0.5) -> Terrain:
    """Ground rising along x: the cell of column index c (map x = c + 1) is at ``slope * c`` metres."""
    cols = np.arange(width, dtype=np.float64)
    return Terrain(np.broadcast_to(slope * cols, (height, width)).copy(), source=f"slope {slope}")


def make_scenario(
    start: Sequence[float],
    goal: Sequence[float],
    *,
    obstacles: Sequence[Sequence[float]] = (),
    terrain: Terrain | None = None,
    altitude: tuple[float, float] = (100.0, 200.0),
    n_waypoints: int = 1,
    cost: CostParams | None = None,
    name: str = "hand",
) -> Scenario:
    """A validated scenario on flat ground (default 200 x 200 cells) for hand computations."""
    return Scenario(
        name=name,
        terrain=terrain if terrain is not None else flat_terrain(),
        start=np.asarray(start, dtype=np.float64),
        goal=np.asarray(goal, dtype=np.float64),
        altitude=altitude,
        n_waypoints=n_waypoints,
        obstacles=Cylinders.from_rows(list(obstacles)),
        cost=cost if cost is not None else CostParams(),
    )


def segment_scenario(
    p: Sequence[float], q: Sequence[float], cylinder: Sequence[float], terrain: Terrain | None = None
) -> Scenario:
    """A scenario whose start is ``p`` and goal is ``q``, with one cylinder (x, y, base, R, h).

    The cylinder is attached after construction, bypassing the start/goal-inside-obstacle check, so
    that a segment lying partly or wholly inside the cylinder can be scored: the path
    start -> waypoint -> goal with the waypoint at ``q`` is the segment p->q followed by the
    zero-length segment q->q.
    """
    sc = Scenario(
        name="segment",
        terrain=terrain if terrain is not None else flat_terrain(400, 400),
        start=np.asarray(p, dtype=np.float64),
        goal=np.asarray(q, dtype=np.float64),
        altitude=(-1.0e6, 1.0e6),
        n_waypoints=1,
    )
    object.__setattr__(sc, "obstacles", Cylinders.from_rows([list(cylinder)]))
    return sc


@pytest.fixture
def scenario_builder():
    """The :func:`make_scenario` builder, as a fixture for tests that prefer injection."""
    return make_scenario


def record_batch_sizes(problem: Any) -> list[int]:
    """Spy on ``problem.evaluate``: the returned list gets the size of every batch evaluated from now on."""
    sizes: list[int] = []
    evaluate = problem.evaluate

    def spy(pop: np.ndarray) -> np.ndarray:
        sizes.append(pop.shape[0])
        return evaluate(pop)

    problem.evaluate = spy
    return sizes
