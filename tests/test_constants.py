"""The paper's constants, pinned by literal values and by behaviour, so that changing one fails here.

Sources: [P] the paper (Eqs. 1-12 cost, Eqs. 14-21 ACO, Table 5 parameters); [C] the authors' MATLAB
(``MyCost.m``, ``CreateModel.m``, inherited from Phung et al.'s SPSO code), as recorded in
/work/shared/reference/algorithms.md (§1 encoding and bounds, §3 ACOSRA_R, §14 checked values).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import make_scenario

from uavplan.cost import evaluate_paths
from uavplan.optimisers.aco import AcoFamily, AcoParams, rank_weights
from uavplan.scenario import CostParams, default_scenario, load_scenario_file

MINIMAL_TOML = """
name = "minimal"
[terrain.synthetic]
seed = 1
width = 120
height = 90
[mission]
start = [10, 10, 150]
goal = [110, 80, 150]
"""


def _toml_defaults(tmp_path: Path) -> CostParams:
    path = tmp_path / "m.toml"
    path.write_text(MINIMAL_TOML, encoding="utf-8")
    sc = load_scenario_file(path)
    assert sc.altitude == (100.0, 200.0)  # [C] CreateModel.m: zmin = 100, zmax = 200 above ground
    return sc.cost


@pytest.mark.parametrize("source", ["dataclass", "toml"])
def test_cost_constants_are_the_papers(source: str, tmp_path: Path) -> None:
    # [P] Eq. 12 weights b = (5, 1, 10, 1) [C MyCost.m]; UAV size D = 1 and threat distance L = 10 [P §3.2,
    # C MyCost.m]; the F4 turn and climb-change thresholds are 45° each [C MyCost.m]. The TOML schema has
    # its own copy of the defaults, so both are pinned.
    c = CostParams() if source == "dataclass" else _toml_defaults(tmp_path)
    assert c.weights == (5.0, 1.0, 10.0, 1.0)
    assert c.uav_size == 1.0
    assert c.danger_distance == 10.0
    assert c.turn_max_deg == 45.0
    assert c.climb_max_deg == 45.0


def test_built_in_scenarios_use_the_band_100_200() -> None:
    # [C] CreateModel.m: the flight band is 100-200 m above ground; Table 1 gives the paper cases only.
    assert default_scenario().altitude == (100.0, 200.0)


def _smoothness(goal: tuple[float, float, float], wp: tuple[float, float, float]) -> float:
    sc = make_scenario((10, 10, 150), goal)
    res = evaluate_paths(sc, np.asarray([[wp]], dtype=np.float64), backend="numpy")
    return float(res.smoothness[0])


@pytest.mark.parametrize(("climb", "added"), [(44.0, False), (46.0, True), (47.9, True)])
def test_climb_change_threshold_is_45_degrees(climb: float, added: bool) -> None:
    # Level for 40 m, then climbing at `climb` degrees: the climb change is `climb`. Just above 45°
    # it is penalised by its full size (F4, [C MyCost.m]); just below, not at all.
    rise = 40 * math.tan(math.radians(climb))
    got = _smoothness((90, 10, 150 + rise), (50, 10, 150))
    assert got == pytest.approx(climb if added else 0.0, abs=1e-9)


@pytest.mark.parametrize(("turn", "added"), [(44.0, False), (46.0, True)])
def test_turn_threshold_is_45_degrees(turn: float, added: bool) -> None:
    a = math.radians(turn)
    got = _smoothness((50 + 40 * math.cos(a), 10 + 40 * math.sin(a), 150), (50, 10, 150))
    assert got == pytest.approx(turn if added else 0.0, abs=1e-9)


@pytest.mark.parametrize(("offset", "threat"), [(0.9, math.inf), (1.1, 9.9), (10.9, 0.1), (11.1, 0.0)])
def test_uav_size_and_threat_distance_in_the_cost(offset: float, threat: float) -> None:
    # A level flight passing `offset` metres outside a cylinder of radius 20: within D = 1 it collides;
    # between D and D + L = 11 it pays R + D + L - d per segment approaching that close ([P] Eq. 3-4).
    # The waypoint sits at the closest approach, so both segments (start->waypoint, waypoint->goal) pay.
    y = 50.0 + 20.0 + offset
    sc = make_scenario((10, y, 150), (90, y, 150), obstacles=[(50, 50, 0, 20, 400)])
    res = evaluate_paths(sc, np.asarray([[(50.0, y, 150.0)]]), backend="numpy")
    expected = math.inf if math.isinf(threat) else 2 * threat
    assert float(res.threat[0]) == pytest.approx(expected, abs=1e-9)


def test_altitude_band_edges_in_the_cost() -> None:
    # Inside [100, 200] the altitude term is |z - 150| ([C MyCost.m]); outside it the path is infeasible.
    sc = make_scenario((10, 10, 150), (90, 10, 150))
    z = np.array([99.9, 100.0, 200.0, 200.1])
    wps = np.stack([np.full(4, 50.0), np.full(4, 10.0), z], axis=1)[:, None, :]
    alt = evaluate_paths(sc, wps, backend="numpy").altitude
    assert math.isinf(alt[0]) and math.isinf(alt[3])
    np.testing.assert_allclose(alt[1:3], [50.0, 50.0])


def test_rank_weights_for_q_02() -> None:
    # [P] Eq. 14 with l = q = 0.2 ([P Table 5]) and k = 500: w_i ∝ exp(-(i-1)²/(2·100²)). The normaliser
    # Σ_{j=0}^{499} exp(-j²/20000) is, by Euler-Maclaurin, 100·sqrt(π/2)·erf(5/sqrt(2)) + 1/2 to 1e-9.
    assert AcoParams().q == 0.2 and AcoParams().pop_size == 500
    p = rank_weights(500, 0.2)
    norm = 100 * math.sqrt(math.pi / 2) * math.erf(5 / math.sqrt(2)) + 0.5
    assert p[0] == pytest.approx(1 / norm, rel=1e-6)  # 0.0079474
    assert p[100] == pytest.approx(math.exp(-0.5) / norm, rel=1e-6)
    assert p[499] == pytest.approx(math.exp(-(499**2) / 20000) / norm, rel=1e-6)


def test_p_r_at_rank_one_is_0880() -> None:
    # [P] Eq. 21 with p0 = 0.9, pf = 0.5, μ = 0.05 (algorithms.md §3.4, §14): p_r(1) = 0.880, p_r(50) = 0.533.
    prm = AcoParams()
    assert (prm.p0, prm.pf, prm.mu) == (0.9, 0.5, 0.05)
    n = 400_000
    for rank, p_r in ((0, 0.880), (49, 0.533)):
        guides = np.full((n, 3), rank, dtype=np.intp)
        steps = AcoFamily(random_walk=True)._steps(guides, 3, np.random.default_rng(rank))
        gauss = np.random.default_rng(rank).standard_normal(guides.shape)
        # 1.2e6 Bernoulli draws: sd 0.0003, so 0.002 separates 0.880 from 0.8805 ± a rounding of the constants.
        assert (steps == gauss).mean() == pytest.approx(p_r, abs=0.002)


def test_q0_and_xi_are_the_papers() -> None:
    # [P] Table 5: ξ = 0.6, λ = 0.15; q0's m = 0.5 (algorithms.md §3.2: q0(1) = 0.4996, q0(200) = 0.4304).
    prm = AcoParams()
    assert (prm.xi, prm.q0_lambda, prm.q0_m) == (0.6, 0.15, 0.5)
    assert prm.q0_m * math.exp(-prm.q0_lambda * 1 / 200) == pytest.approx(0.4996, abs=5e-5)
    assert prm.q0_m * math.exp(-prm.q0_lambda) == pytest.approx(0.4304, abs=5e-5)
