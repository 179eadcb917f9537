"""Obstacles given on the Earth in TOML scenarios: [[obstacles]] polygon_geo, [[zones]] and [[buildings]] files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("shapely")
pytest.importorskip("pyproj")
pytest.importorskip("pymap3d")

from uavplan.errors import ObstacleFileError, ScenarioError
from uavplan.scenario_file import load_scenario_file
from uavplan.world.georef import terrain_georef
from uavplan.world.obstacles import ground_under
from uavplan.world.terrain import synthetic_terrain

ORIGIN = (60.17, 24.93, 0.0)
HEAD = """
name = "geo"

[terrain]
synthetic = {seed = 3, width = 120, height = 90}
cell_size = 5
origin = [60.17, 24.93, 0.0]

[mission]
start = [20, 20, 150]
goal = [580, 430, 150]
"""


def lonlat(xy) -> list[list[float]]:
    """(lon, lat) of map points on the scenario's map (the metric synthetic map of HEAD at ORIGIN)."""
    geo = terrain_georef(synthetic_terrain(3, 120, 90).as_metric(5.0), ORIGIN)
    lat, lon, _ = geo.to_geodetic(np.asarray(xy)[:, 0], np.asarray(xy)[:, 1], np.zeros(len(xy)))
    return [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]


SQUARE = [[200.0, 200.0], [260.0, 200.0], [260.0, 260.0], [200.0, 260.0]]


def toml_list(points) -> str:
    return "[" + ", ".join(f"[{a!r}, {b!r}]" for a, b in points) + "]"


def test_polygon_geo_zones_and_buildings(tmp_path: Path) -> None:
    zone_dir = tmp_path / "data"
    zone_dir.mkdir()
    ring = lonlat(SQUARE)
    zone = {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]}}
    zone["properties"] = {"name": "park", "upper_limit": 300, "reference": "AMSL"}
    (zone_dir / "z.geojson").write_text(json.dumps(zone), encoding="utf-8")
    osmium = pytest.importorskip("osmium")
    from osmium.osm.mutable import Node, Way

    writer = osmium.SimpleWriter(str(zone_dir / "b.osm"))
    for k, (lon, lat) in enumerate(lonlat([[400.0, 300.0], [420.0, 300.0], [420.0, 320.0], [400.0, 320.0]])):
        writer.add_node(Node(id=k + 1, location=(lon, lat)))
    writer.add_way(Way(id=1, nodes=[1, 2, 3, 4, 1], tags={"building": "yes"}))
    writer.close()
    text = HEAD + (
        f"\n[[obstacles]]\npolygon_geo = {toml_list(lonlat([[s[0] - 100, s[1]] for s in SQUARE]))}\n"
        'lower_limit = 20\nupper_limit = 90\nreference = "AGL"\nname = "inline"\n'
        "\n[[obstacles]]\ncenter = [100, 400]\nbase = 0\nradius = 10\nheight = 400\n"
        '\n[[zones]]\nfile = "data/z.geojson"\n'
        '\n[[buildings]]\nfile = "data/b.osm"\ndefault_height = 25\n'
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario_file(path)
    assert sc.obstacles.count == 1
    assert sc.prisms.names == ("inline", "zone 'park'", "building way 1")
    np.testing.assert_allclose(sc.prisms.rings(1)[0], SQUARE, atol=1e-6)
    low, high = ground_under(sc.terrain, sc.prisms.rings(0))
    assert sc.prisms.base[0] == pytest.approx(low + 20) and sc.prisms.top[0] == pytest.approx(high + 90)
    assert sc.prisms.top[1] == pytest.approx(300.0)
    low, high = ground_under(sc.terrain, sc.prisms.rings(2))
    assert sc.prisms.base[2] == pytest.approx(low) and sc.prisms.top[2] == pytest.approx(high + 25)


def test_start_inside_a_zone_names_it(tmp_path: Path) -> None:
    ring = lonlat([[0.0, 0.0], [60.0, 0.0], [60.0, 60.0], [0.0, 60.0]])
    text = HEAD + f'\n[[obstacles]]\npolygon_geo = {toml_list(ring)}\nname = "airfield"\n'
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"mission\.start.*airfield") as err:
        load_scenario_file(path)
    assert "\n" not in str(err.value)


def test_errors(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + '\n[[zones]]\nfile = "none.geojson"\n', encoding="utf-8")
    with pytest.raises(ObstacleFileError, match=r"none\.geojson: no such file"):
        load_scenario_file(path)
    path.write_text(HEAD + '\n[[zones]]\nfile = "z.geojson"\ndefault_height = 3\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"zones\[0\].default_height"):
        load_scenario_file(path)
    bowtie = lonlat([[100.0, 100.0], [200.0, 200.0], [200.0, 100.0], [100.0, 200.0]])
    path.write_text(HEAD + f"\n[[obstacles]]\npolygon_geo = {toml_list(bowtie)}\n", encoding="utf-8")
    with pytest.raises(ObstacleFileError, match=r"s.toml: obstacles\[0\]: broken geometry"):
        load_scenario_file(path)
    no_origin = HEAD.replace("origin = [60.17, 24.93, 0.0]\n", "")
    path.write_text(no_origin + f"\n[[obstacles]]\npolygon_geo = {toml_list(bowtie)}\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="obstacles on the Earth"):
        load_scenario_file(path)
    path.write_text(HEAD + "\n[[obstacles]]\npolygon_geo = [[1, 2], [3, 4], [5, 6]]\nbase = 3\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="base"):
        load_scenario_file(path)
