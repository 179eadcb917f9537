"""Without the geo extra: the core and the paper's DEM work, and a real mission says which extra it needs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan.errors import ScenarioError, TerrainError
from uavplan.scenario import load_scenario_file
from uavplan.world.mission import GeoPoint, MissionSpec, build_mission_scenario
from uavplan.world.terrain import load_dem


@pytest.fixture
def no_rasterio(monkeypatch: pytest.MonkeyPatch) -> None:
    """``import rasterio`` fails, as in an installation without uavplan[geo]."""
    monkeypatch.setitem(sys.modules, "rasterio", None)


def test_a_lat_lon_mission_names_the_geo_extra(no_rasterio: None, tmp_path: Path) -> None:
    dem = tmp_path / "dem.npy"
    np.save(dem, np.zeros((4, 4)))
    with pytest.raises(TerrainError, match=r"uavplan\[geo\]"):
        build_mission_scenario(MissionSpec(dem, GeoPoint(46.5, 7.4, 40.0), GeoPoint(46.49, 7.41, 40.0)))
    toml = tmp_path / "m.toml"
    toml.write_text(
        '[terrain]\ndem = "dem.npy"\n[mission]\nstart = { lat = 46.5, lon = 7.4, agl = 40 }\n'
        "goal = { lat = 46.49, lon = 7.41, agl = 40 }\n",
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError, match=r"uavplan\[geo\]"):
        load_scenario_file(toml)


def test_the_paper_dem_loads_without_rasterio(no_rasterio: None, paper_dem: Path) -> None:
    terrain = load_dem(paper_dem)
    assert terrain.elevation.shape == (879, 1045) and terrain.crop is None and terrain.cell_size_m == 5.0
