"""Scenarios: the paper's nine Table 1 cases, the embedded default, TOML files and their one-line errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import flat_terrain, make_scenario

from uavplan.errors import DataNotFoundError, ScenarioError
from uavplan.scenario import (
    Cylinders,
    Scenario,
    default_scenario,
    load_scenario_file,
    paper_scenario,
    resolve_scenario,
)
from uavplan.world.terrain import DATA_DIR_ENV

# Transcribed from the paper's Table 1: start and goal (x, y, z above ground) and obstacle count.
TABLE1_MISSION = {
    1: ((200, 100, 150), (800, 800, 150), 8),
    2: ((250, 80, 150), (950, 650, 150), 5),
    3: ((220, 80, 150), (850, 750, 150), 7),
    4: ((220, 80, 150), (850, 750, 150), 7),
    5: ((360, 100, 150), (850, 750, 150), 6),
    6: ((200, 100, 150), (850, 750, 150), 8),
    7: ((280, 100, 150), (1000, 600, 150), 5),
    8: ((200, 100, 150), (850, 750, 150), 7),
    9: ((220, 130, 150), (960, 430, 150), 6),
}
# (case, 1-based obstacle number) -> (x, y, base, R, h), transcribed from Table 1.
TABLE1_OBSTACLES = {
    (1, 1): (300, 200, 150, 100, 250),
    (1, 5): (500, 700, 150, 179, 500),
    (1, 8): (500, 360, 150, 110, 500),
    (2, 5): (650, 320, 150, 90, 170),
    (3, 3): (300, 240, 150, 50, 200),
    (3, 4): (750, 640, 150, 70, 180),
    (3, 7): (880, 550, 150, 100, 350),  # printed "(880.550, ...)" in the paper: a typo for 880, 550
    (4, 4): (740, 560, 150, 60, 150),
    (5, 3): (590, 540, 150, 145, 350),
    (6, 8): (650, 730, 150, 120, 350),
    (7, 1): (240, 450, 150, 135, 350),
    (8, 6): (650, 305, 150, 150, 350),
    (9, 3): (400, 220, 150, 160, 350),
    (9, 6): (800, 400, 150, 130, 350),
}


# ------------------------------------------------------------------------------------------------
# paper cases


@pytest.mark.parametrize("case", range(1, 10))
def test_paper_case_matches_table1(case: int, paper_dem: Path) -> None:
    sc = paper_scenario(case, 10, paper_dem)
    start, goal, count = TABLE1_MISSION[case]
    assert sc.name == f"paper:{case}"
    np.testing.assert_array_equal(sc.start, start)
    np.testing.assert_array_equal(sc.goal, goal)
    assert sc.obstacles.count == count
    assert sc.n_waypoints == 10
    assert sc.altitude == (100.0, 200.0)
    assert (sc.terrain.width, sc.terrain.height) == (1045, 879)
    # The paper's cost constants as literals (not CostParams(), which would compare the defaults with themselves).
    assert sc.cost.weights == (5.0, 1.0, 10.0, 1.0) and sc.cost.uav_size == 1.0 and sc.cost.danger_distance == 10.0
    assert (sc.cost.turn_max_deg, sc.cost.climb_max_deg) == (45.0, 45.0)
    np.testing.assert_array_equal(sc.obstacles.base, 150.0)
    for (c, k), row in TABLE1_OBSTACLES.items():
        if c == case:
            np.testing.assert_array_equal(sc.obstacles.rows()[k - 1], row)
    np.testing.assert_array_equal(sc.obstacles.top, sc.obstacles.base + sc.obstacles.height)


def test_paper_obstacle_counts(paper_dem: Path) -> None:
    counts = [paper_scenario(c, dem=paper_dem).obstacles.count for c in range(1, 10)]
    assert counts == [8, 5, 7, 7, 6, 8, 5, 7, 6]


def test_paper_case3_obstacle7(paper_dem: Path) -> None:
    o = paper_scenario(3, dem=paper_dem).obstacles
    assert (o.cx[6], o.cy[6], o.radius[6], o.height[6]) == (880.0, 550.0, 100.0, 350.0)


def test_paper_waypoints_and_resolve(paper_dem: Path) -> None:
    sc = resolve_scenario("paper:4", n_waypoints=30, dem=paper_dem)
    assert sc.name == "paper:4" and sc.n_waypoints == 30
    assert resolve_scenario("paper:2", dem=paper_dem).n_waypoints == 10
    assert sc.with_waypoints(20).n_waypoints == 20
    assert sc.with_waypoints(20).obstacles is sc.obstacles


@pytest.mark.parametrize("spec", ["paper:0", "paper:10", "paper:x", "paper:", "paper:-1"])
def test_bad_paper_case(spec: str) -> None:
    with pytest.raises(ScenarioError) as info:
        resolve_scenario(spec)
    assert "paper" in str(info.value) and "\n" not in str(info.value)


def test_paper_case_without_dem(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    with pytest.raises(DataNotFoundError, match="duongpm/SPSO"):
        paper_scenario(1)


# ------------------------------------------------------------------------------------------------
# default scenario and direct construction


def test_default_scenario() -> None:
    sc = default_scenario()
    assert sc.name == "default" and sc.n_waypoints == 10
    assert resolve_scenario("default", n_waypoints=7).n_waypoints == 7
    # Literal values, not DEFAULT_CASE: the scenario is built from it, so comparing with it cannot fail.
    np.testing.assert_array_equal(sc.start, [30, 30, 150])
    np.testing.assert_array_equal(sc.goal, [370, 310, 150])
    np.testing.assert_array_equal(
        sc.obstacles.rows(),
        [
            (105, 85, 100, 45, 400),
            (200, 165, 100, 55, 400),
            (285, 250, 100, 40, 400),
            (135, 230, 100, 45, 130),
            (270, 105, 100, 50, 400),
            (330, 170, 100, 30, 400),
        ],
    )
    assert sc.altitude == (100.0, 200.0) and sc.cost.weights == (5.0, 1.0, 10.0, 1.0)
    assert sc.obstacles.count >= 1
    assert (sc.terrain.width, sc.terrain.height) == (400, 340)
    # Deterministic: the same terrain every time.
    np.testing.assert_array_equal(default_scenario().terrain.elevation, sc.terrain.elevation)
    # One cylinder is low enough to be flown over (its top is below the band over the ground).
    assert np.any(sc.obstacles.top < sc.terrain.max_elevation + sc.altitude[0])
    assert math.isclose(sc.planar_distance, math.hypot(340, 280))


def test_describe_round_trips_fields() -> None:
    d = default_scenario().describe()
    assert d["map_size"] == [400, 340]
    assert d["start"] == [30.0, 30.0, 150.0]
    assert d["obstacles"] == [[float(v) for v in row] for row in default_scenario().obstacles.rows()]
    assert d["waypoints"] == 10 and d["altitude"] == [100.0, 200.0]
    assert d["cost"]["weights"] == [5.0, 1.0, 10.0, 1.0]


def test_direct_validation_errors() -> None:
    with pytest.raises(ScenarioError, match=r"mission\.altitude"):
        make_scenario((10, 10, 150), (90, 90, 150), altitude=(200, 100))
    with pytest.raises(ScenarioError, match=r"mission\.waypoints"):
        make_scenario((10, 10, 150), (90, 90, 150), n_waypoints=0)
    with pytest.raises(ScenarioError, match=r"obstacles\[1\]\.radius"):
        make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(50, 50, 0, 5, 10), (60, 60, 0, -5, 10)])
    with pytest.raises(ScenarioError, match=r"obstacles\[0\]\.height"):
        make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(50, 50, 0, 5, -10)])
    with pytest.raises(ScenarioError, match=r"mission\.goal.*off the map"):
        make_scenario((10, 10, 150), (201, 90, 150))
    # Inside R + D counts (touching the inflated cylinder is inside).
    with pytest.raises(ScenarioError, match=r"mission\.start.*obstacles\[0\]"):
        make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(10, 16, 0, 5, 400)])
    # Above the top of the cylinder is fine, and so is just outside R + D.
    make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(10, 10, 0, 5, 149)])
    make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(10, 16.001, 0, 5, 400)])
    # The start altitude is absolute for the obstacle test: on ground 300 m high a z = 150 start is
    # at 450 m, above a cylinder whose top is at 400 m.
    make_scenario((10, 10, 150), (90, 90, 150), obstacles=[(10, 10, 0, 5, 400)], terrain=flat_terrain(level=300))


def test_cylinders_from_rows() -> None:
    c = Cylinders.from_rows([(1, 2, 3, 4, 5), (6, 7, 8, 9, 10)])
    assert c.count == 2
    np.testing.assert_array_equal(c.top, [8, 18])
    np.testing.assert_array_equal(c.rows(), [[1, 2, 3, 4, 5], [6, 7, 8, 9, 10]])
    assert Cylinders.from_rows([]).count == 0


# ------------------------------------------------------------------------------------------------
# TOML files

GOOD_TOML = """
name = "hills"

[terrain]
synthetic = {seed = 3, width = 120, height = 90}

[mission]
start = [10, 10, 150]
goal = [110, 80, 150]
altitude = [100, 200]
waypoints = 6

[[obstacles]]
center = [60, 45]
base = 0
radius = 10
height = 400

[[obstacles]]
center = [30, 70]
base = 50
radius = 5
height = 20

[cost]
weights = [1, 2, 3, 4]
danger_distance = 5

[encoding]
phi_axis = "reference"
r_max_factor = 2
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_good_toml(tmp_path: Path) -> None:
    sc = load_scenario_file(write(tmp_path, GOOD_TOML))
    assert sc.name == "hills"
    assert (sc.terrain.width, sc.terrain.height) == (120, 90)
    assert sc.n_waypoints == 6
    np.testing.assert_array_equal(sc.obstacles.rows(), [[60, 45, 0, 10, 400], [30, 70, 50, 5, 20]])
    assert sc.cost.weights == (1, 2, 3, 4) and sc.cost.danger_distance == 5 and sc.cost.uav_size == 1
    assert sc.encoding.phi_axis == "reference" and sc.encoding.r_max_factor == 2
    assert load_scenario_file(write(tmp_path, GOOD_TOML), n_waypoints=3).n_waypoints == 3
    assert resolve_scenario(str(tmp_path / "s.toml"), n_waypoints=4).n_waypoints == 4


def test_toml_relative_dem_and_name_default(tmp_path: Path) -> None:
    sub = tmp_path / "maps"
    sub.mkdir()
    grid = np.full((50, 60), 20.0)
    grid[0, 0] = -7.0
    np.save(sub / "ground.npy", grid)
    text = (
        '[terrain]\ndem = "maps/ground.npy"\n'
        "[mission]\nstart = [5, 5, 120]\ngoal = [55, 45, 120]\n"
        "[[obstacles]]\ncenter = [30, 25]\nbase = 0\nradius = 3\nheight = 500\n"
    )
    sc = load_scenario_file(write(tmp_path, text, "relative.toml"))
    assert sc.name == "relative"
    assert (sc.terrain.width, sc.terrain.height) == (60, 50)
    assert sc.terrain.elevation[0, 0] == -7.0  # ground below sea level is kept
    assert sc.n_waypoints == 10 and sc.altitude == (100.0, 200.0)


def test_toml_dem_with_nodata_and_fill(tmp_path: Path) -> None:
    grid = np.full((20, 20), 5.0)
    grid[3, 4] = np.nan
    np.save(tmp_path / "holes.npy", grid)
    text = '[terrain]\ndem = "holes.npy"\n[mission]\nstart = [2, 2, 150]\ngoal = [18, 18, 150]\n'
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(write(tmp_path, text))
    assert "terrain.dem" in str(info.value) and "1 no-data cell" in str(info.value)
    text = text.replace('dem = "holes.npy"', 'dem = "holes.npy"\nfill_nodata = true')
    sc = load_scenario_file(write(tmp_path, text))
    assert sc.terrain.elevation[3, 4] == 5.0


def _bad(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


BAD_TOML = {
    "start off map": (_bad(GOOD_TOML, "start = [10, 10, 150]", "start = [0.5, 10, 150]"), "mission.start"),
    "goal off map": (_bad(GOOD_TOML, "goal = [110, 80, 150]", "goal = [110, 91, 150]"), "mission.goal"),
    "start inside obstacle": (_bad(GOOD_TOML, "start = [10, 10, 150]", "start = [60, 55, 150]"), "mission.start"),
    "goal inside obstacle": (_bad(GOOD_TOML, "goal = [110, 80, 150]", "goal = [65, 40, 150]"), "mission.goal"),
    "zmin == zmax": (_bad(GOOD_TOML, "altitude = [100, 200]", "altitude = [150, 150]"), "altitude"),
    "zmin > zmax": (_bad(GOOD_TOML, "altitude = [100, 200]", "altitude = [250, 150]"), "altitude"),
    "negative radius": (_bad(GOOD_TOML, "radius = 5", "radius = -5"), "obstacles[1].radius"),
    "negative height": (_bad(GOOD_TOML, "height = 20", "height = -20"), "obstacles[1].height"),
    "zero waypoints": (_bad(GOOD_TOML, "waypoints = 6", "waypoints = 0"), "waypoints"),
    "negative waypoints": (_bad(GOOD_TOML, "waypoints = 6", "waypoints = -3"), "waypoints"),
    "unknown mission key": (_bad(GOOD_TOML, "waypoints = 6", "waypoints = 6\nspeed = 3"), "mission.speed"),
    "unknown obstacle key": (_bad(GOOD_TOML, "radius = 10", "radius = 10\ncolour = 'red'"), "obstacles[0].colour"),
    "unknown top-level table": (GOOD_TOML + "\n[extras]\nx = 1\n", "extras"),
    "unknown cost key": (_bad(GOOD_TOML, "danger_distance = 5", "danger_distance = 5\ngamma = 2"), "cost.gamma"),
    "bad phi_axis": (_bad(GOOD_TOML, 'phi_axis = "reference"', 'phi_axis = "y"'), "encoding.phi_axis"),
    "missing start": (_bad(GOOD_TOML, "start = [10, 10, 150]", ""), "mission.start"),
    "two terrain sources": (_bad(GOOD_TOML, "[terrain]", '[terrain]\ndem = "x.npy"'), "terrain"),
    "missing dem file": (
        _bad(GOOD_TOML, "synthetic = {seed = 3, width = 120, height = 90}", 'dem = "absent.tif"'),
        "terrain.dem",
    ),
    "unreadable dem file": (
        _bad(GOOD_TOML, "synthetic = {seed = 3, width = 120, height = 90}", 'dem = "corrupt.npy"'),
        "terrain.dem",
    ),
    "unreadable tif": (
        _bad(GOOD_TOML, "synthetic = {seed = 3, width = 120, height = 90}", 'dem = "corrupt.tif"'),
        "terrain.dem",
    ),
    "not toml": (GOOD_TOML + "\n[[[\n", "TOML"),
}


@pytest.mark.parametrize("case", list(BAD_TOML))
def test_bad_toml_one_line_error_names_field(case: str, tmp_path: Path) -> None:
    text, field = BAD_TOML[case]
    (tmp_path / "corrupt.npy").write_bytes(b"this is not\nan npy file")
    (tmp_path / "corrupt.tif").write_bytes(b"II*\x00 not\na tiff")
    path = write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert field in msg, msg
    assert "\n" not in msg, msg
    assert msg.startswith(str(path)), msg
    # resolve_scenario gives the same error for a path.
    with pytest.raises(ScenarioError, match=r"bad\.toml"):
        resolve_scenario(str(path))


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario_file(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match="does not exist"):
        resolve_scenario("no-such-scenario")
    with pytest.raises(ScenarioError, match="waypoints"):
        resolve_scenario(str(write(tmp_path, GOOD_TOML)), n_waypoints=0)


def test_scenario_is_frozen() -> None:
    sc = default_scenario()
    with pytest.raises(AttributeError):
        sc.n_waypoints = 3  # type: ignore[misc]
    assert isinstance(sc, Scenario)
