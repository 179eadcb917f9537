"""Prisms in scenarios: inline [[obstacles]] polygons in TOML, validation, keep-out solids, metric conversion."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uavplan.errors import ScenarioError
from uavplan.geometry import Prisms
from uavplan.scenario import SafetyParams, Scenario
from uavplan.scenario_file import load_scenario_file
from uavplan.world.terrain import synthetic_terrain

TOML = """
name = "blocks"

[terrain]
synthetic = {seed = 3, width = 120, height = 90}

[mission]
start = [10, 10, 150]
goal = [110, 80, 150]

[[obstacles]]
center = [60, 45]
base = 0
radius = 10
height = 400

[[obstacles]]
polygon = [[30, 20], [50, 20], [50, 40], [30, 40]]
holes = [[[35, 25], [45, 25], [45, 35]]]
base = 10
height = 500
name = "tower"

[[obstacles]]
polygon = [[80, 50], [95, 50], [90, 70]]
base = 0
height = 300
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_toml_polygons_become_prisms_beside_cylinders(tmp_path: Path) -> None:
    sc = load_scenario_file(_write(tmp_path, TOML))
    np.testing.assert_array_equal(sc.obstacles.rows(), [[60, 45, 0, 10, 400]])
    pr = sc.prisms
    assert pr.count == 2 and pr.names == ("tower", "obstacles[2]")
    np.testing.assert_array_equal(pr.rings(0)[0], [[30, 20], [50, 20], [50, 40], [30, 40]])
    np.testing.assert_array_equal(pr.rings(0)[1], [[35, 25], [45, 25], [45, 35]])
    np.testing.assert_array_equal(pr.base, [10, 0])
    np.testing.assert_array_equal(pr.top, [510, 300])
    assert np.all(pr.pad == 0.0)
    assert sc.describe()["prisms"][0]["name"] == "tower"


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("height = 300", "height = -1", "height"),
        ("polygon = [[80, 50], [95, 50], [90, 70]]", "polygon = [[80, 50], [95, 50]]", "polygon"),
        ("polygon = [[80, 50], [95, 50], [90, 70]]", "polygon = [[80, 50], [95, 50], [80, 50]]", "distinct"),
        ("polygon = [[80, 50], [95, 50], [90, 70]]", "polygon = [[80, 50], [95, 50], [90, nan]]", "polygon"),
        ('name = "tower"', 'name = "tower"\nradius = 3', "not both"),
        ("center = [60, 45]\n", "", "obstacles[0]: a cylinder needs 'center'"),
        ("start = [10, 10, 150]", "start = [40, 30, 150]", "tower"),
    ],
)
def test_bad_polygon_one_line_error(tmp_path: Path, old: str, new: str, field: str) -> None:
    assert old in TOML
    path = _write(tmp_path, TOML.replace(old, new))
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert field in msg and "\n" not in msg and msg.startswith(str(path)), msg


def _scenario(prisms: Prisms, start: tuple[float, float, float] = (10, 10, 150), margin: float = 0.0) -> Scenario:
    return Scenario(
        "t",
        synthetic_terrain(3, 120, 90),
        np.array(start),
        np.array([110.0, 80.0, 150.0]),
        prisms=prisms,
        safety=SafetyParams(obstacle_margin=margin),
    )


def test_start_inside_keep_out_prism_is_refused_naming_it() -> None:
    terrain = synthetic_terrain(3, 120, 90)
    base = float(terrain.height_at(20.0, 10.0)) - 10.0
    block = Prisms.from_footprints([[[[21, 0], [40, 0], [40, 20], [21, 20]]]], base, 400.0, names=["depot"])
    _scenario(block, (19.5, 10, 150))  # 1.5 west of the footprint: beyond the UAV size (1)
    with pytest.raises(ScenarioError, match=r"inside depot .*margin 2"):
        _scenario(block, (19.5, 10, 150), margin=2.0)
    with pytest.raises(ScenarioError, match=r"goal.*inside depot"):
        replace(_scenario(block), goal=np.array([30.0, 10.0, 150.0]))
    _scenario(block, (30, 10, 450), margin=2.0)  # above the top + margin is free


def test_direct_prism_validation() -> None:
    square = [[[0, 0], [5, 0], [5, 5], [0, 5]]]
    bad = {
        "finite": Prisms.from_footprints([square], np.inf, 10.0),
        "height": Prisms.from_footprints([square], 0.0, -1.0),
        "distinct": Prisms.from_footprints([[[[0, 0], [5, 0], [0, 0], [5, 0]]]], 0.0, 1.0),
        "hole 1": Prisms.from_footprints([[square[0], [[1, 1], [1, 1], [2, 2]]]], 0.0, 1.0),
    }
    for what, pr in bad.items():
        with pytest.raises(ScenarioError, match=what):
            _scenario(pr)


def test_keep_out_prisms_grow_by_uav_size_and_margin() -> None:
    pr = Prisms.from_footprints([[[[60, 60], [70, 60], [70, 70]]]], 100.0, 50.0)
    sc = _scenario(pr, margin=3.0)
    ko, paper = sc.keep_out_prisms(), sc.keep_out_prisms_paper()
    assert ko.pad[0] == 1.0 + 3.0 and ko.base[0] == 97.0 and ko.top[0] == 153.0
    assert paper.pad[0] == 1.0 and paper.base[0] == 100.0 and paper.top[0] == 150.0


def test_to_metric_scales_footprints() -> None:
    pr = Prisms.from_footprints([[[[60, 60], [70, 60], [70, 70]]]], 100.0, 50.0, pad=2.0, names=["a"])
    metric = _scenario(pr).to_metric(5.0)
    x, y = metric.terrain.from_cells(np.array([60.0, 70.0, 70.0]), np.array([60.0, 60.0, 70.0]))
    np.testing.assert_array_equal(metric.prisms.vertices, np.stack([x, y], axis=1))
    assert metric.prisms.pad[0] == 10.0 and metric.prisms.names == ("a",)


def test_start_inside_a_cylinder_of_a_mixed_list_names_its_toml_index(tmp_path: Path) -> None:
    """In a list that mixes polygons and cylinders, the message gives the cylinder's [[obstacles]] index."""
    cylinder = TOML[TOML.index("[[obstacles]]\ncenter") : TOML.index("[[obstacles]]\npolygon")]
    mixed = TOML.replace(cylinder, "") + "\n" + cylinder
    mixed = mixed.replace("start = [10, 10, 150]", "start = [60, 45, 150]")
    with pytest.raises(ScenarioError, match=r"mission\.start: .* is inside obstacles\[2\] \(centre \(60, 45\)"):
        load_scenario_file(_write(tmp_path, mixed))
    only = _write(tmp_path, TOML[: TOML.index("[[obstacles]]\npolygon")])
    assert "obstacle_names" not in load_scenario_file(only).describe()  # cylinder-only: described as before
