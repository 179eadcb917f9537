"""F4 on degenerate paths (repeated waypoints, vertical legs) by hand, on both backends: the branches of the
numba kernel that ordinary paths never reach."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from conftest import make_scenario

from uavplan.cost import evaluate_paths
from uavplan.scenario import CostParams

Point = tuple[float, float, float]


def _smoothness(start: Point, goal: Point, wps: Sequence[Point], backend: str, cost: CostParams | None = None) -> float:
    sc = make_scenario(start, goal, n_waypoints=len(wps), cost=cost)
    return float(evaluate_paths(sc, np.asarray([wps], dtype=np.float64), backend=backend).smoothness[0])  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize(("climb", "added"), [(60.0, 60.0), (40.0, 0.0)])
def test_repeated_waypoint_before_a_climb(backend: str, climb: float, added: float) -> None:
    # East 40, a repeated waypoint (zero-length segment, climb 0), then climbing at `climb` over 40 m: the
    # zero segment's change to the climb is the climb itself, penalised above 45°; the turn sees east twice.
    rise = 40 * math.tan(math.radians(climb))
    got = _smoothness((10, 10, 150), (90, 10, 150 + rise), [(50, 10, 150), (50, 10, 150)], backend)
    assert got == pytest.approx(added, abs=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_vertical_last_leg(backend: str) -> None:
    # East 40, north 40, then straight up 30 into the goal: a 90° turn, and a climb change of 90° (level to
    # vertical). The vertical leg has no direction of its own and nothing after it to borrow one from.
    got = _smoothness((10, 10, 150), (50, 50, 180), [(50, 10, 150), (50, 50, 150)], backend)
    assert got == pytest.approx(180.0, abs=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_vertical_first_leg(backend: str) -> None:
    # Up 20, east 20, then down 20 over 20 m into the goal (-45°): the vertical leg borrows east for the
    # turn (no turn); climb changes 90° (added) and 45° (not above the threshold).
    got = _smoothness((10, 10, 150), (50, 10, 150), [(10, 10, 170), (30, 10, 170)], backend)
    assert got == pytest.approx(90.0, abs=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_vertical_path_with_a_repeated_start(backend: str) -> None:
    # No segment has a horizontal length to borrow: the repeated start is a zero vector (climb 0 by atan2's
    # convention) and the climb to the goal is vertical, a change of 90°. Two vertical legs change nothing.
    assert _smoothness((10, 10, 150), (10, 10, 180), [(10, 10, 150)], backend) == pytest.approx(90.0, abs=1e-9)
    assert _smoothness((10, 10, 150), (10, 10, 180), [(10, 10, 165)], backend) == 0.0


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_two_vertical_last_legs_add_no_turn(backend: str) -> None:
    # East 40, north 40, then up 15 twice into the goal. With the climb penalty off (threshold 180°) only
    # the turns count: 90° at the corner; the vertical legs have no direction after them to borrow, so
    # they add no turn (borrowing the first leg's east would add 90° twice).
    wps = [(50, 10, 150), (50, 50, 150), (50, 50, 165)]
    got = _smoothness((10, 10, 150), (50, 50, 180), wps, backend, CostParams(climb_max_deg=180.0))
    assert got == pytest.approx(90.0, abs=1e-9)
