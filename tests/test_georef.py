"""Georeferencing: the GeoTIFF's CRS read from its tags, map <-> latitude/longitude round trips to < 1 cm."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavplan.errors import GeoreferenceError
from uavplan.world.georef import (
    CrsGeoref,
    EnuGeoref,
    MapGrid,
    RasterGeoref,
    _crs_of_geokeys,
    georef_from_record,
    parse_origin,
    read_geotiff_georef,
    terrain_record,
)
from uavplan.world.terrain import load_dem, synthetic_terrain

pyproj = pytest.importorskip("pyproj")
pymap3d = pytest.importorskip("pymap3d")

CELL_M = 5.0


def random_map_points(rng: np.random.Generator, width: float, height: float, n: int = 500) -> np.ndarray:
    return np.stack([rng.uniform(1, width, n), rng.uniform(1, height, n), rng.uniform(0, 900, n)], axis=1)


def test_chrismas_terrain_georeference_is_read_from_its_tags(paper_dem: Path) -> None:
    """GDA94 / MGA zone 48 (EPSG:28348) from a user-defined projected CRS (UTM 48S on datum GDA94), 5 m pixels."""
    ref = read_geotiff_georef(paper_dem)
    assert ref is not None
    assert ref.crs == "EPSG:28348"
    assert ref.pixel_scale == (5.0, 5.0)
    assert ref.tiepoint[:2] == (0.0, 0.0)
    assert ref.tiepoint[2] == pytest.approx(566710.0, abs=1e-6) and ref.tiepoint[3] == 8842640.0
    assert not ref.pixel_is_point


def test_rasterio_and_the_geokeys_decoder_agree_on_the_paper_dem(paper_dem: Path) -> None:
    """With the geo extra the georeference comes from rasterio; the core's own GeoKeys reading gives the same one."""
    pytest.importorskip("rasterio")
    from uavplan.world import georef

    assert georef._rasterio_georef(paper_dem) == georef._geokeys_georef(paper_dem) == read_geotiff_georef(paper_dem)


def test_orientation_map_x_east_map_y_south(paper_dem: Path) -> None:
    """Map (1, 1) is the centre of the north-west cell; +x is east and +y (rows) is south, 5 m per cell."""
    ref = read_geotiff_georef(paper_dem)
    assert ref is not None
    east, north = ref.model(*MapGrid().cell(np.array([1.0, 2.0, 1.0]), np.array([1.0, 1.0, 2.0])))
    assert east[0] == pytest.approx(566712.5) and north[0] == pytest.approx(8842637.5)
    assert east[1] - east[0] == pytest.approx(CELL_M) and north[1] == north[0]
    assert north[2] - north[0] == pytest.approx(-CELL_M) and east[2] == east[0]
    # Independently of our code: pyproj's own inverse of the projected point, and the island's position.
    geo = CrsGeoref(ref)
    lat, lon, _ = geo.to_geodetic(1.0, 1.0, 0.0)
    lon_p, lat_p = pyproj.Transformer.from_crs("EPSG:28348", "EPSG:4326", always_xy=True).transform(566712.5, 8842637.5)
    assert float(lat) == pytest.approx(lat_p, abs=1e-12) and float(lon) == pytest.approx(lon_p, abs=1e-12)
    assert -10.6 < float(lat) < -10.4 and 105.5 < float(lon) < 105.8  # Christmas Island


def test_crs_round_trip_below_a_centimetre(paper_dem: Path) -> None:
    ref = read_geotiff_georef(paper_dem)
    assert ref is not None
    geo = CrsGeoref(ref)
    pts = random_map_points(np.random.default_rng(3), 1045, 879)
    back = np.stack(geo.from_geodetic(*geo.to_geodetic(pts[:, 0], pts[:, 1], pts[:, 2])), axis=1)
    err_m = np.hypot(back[:, 0] - pts[:, 0], back[:, 1] - pts[:, 1]) * CELL_M
    assert err_m.max() < 0.01
    assert np.array_equal(back[:, 2], pts[:, 2])


@pytest.mark.parametrize("origin", [(-10.4, 105.6, 12.0), (47.39, 8.54, 488.0), (64.9, -147.7, 0.0)])
def test_enu_round_trip_below_a_centimetre(origin: tuple[float, float, float]) -> None:
    geo = EnuGeoref(*origin, cell_size_m=CELL_M)
    pts = random_map_points(np.random.default_rng(4), 1045, 879)
    lat, lon, alt = geo.to_geodetic(pts[:, 0], pts[:, 1], pts[:, 2])
    assert np.array_equal(alt, origin[2] + pts[:, 2])
    back = np.stack(geo.from_geodetic(lat, lon, alt), axis=1)
    assert (np.hypot(back[:, 0] - pts[:, 0], back[:, 1] - pts[:, 1]) * CELL_M).max() < 0.01
    assert np.abs(back[:, 2] - pts[:, 2]).max() < 1e-9


def test_enu_origin_is_the_map_corner_and_distances_are_metres() -> None:
    geo = EnuGeoref(-10.4, 105.6, 0.0, cell_size_m=CELL_M)
    lat, lon, _ = geo.to_geodetic(np.array([0.5, 200.5, 0.5]), np.array([0.5, 0.5, 100.5]), np.zeros(3))
    assert float(lat[0]) == pytest.approx(-10.4, abs=1e-12) and float(lon[0]) == pytest.approx(105.6, abs=1e-12)
    east, north, _ = pymap3d.geodetic2enu(lat, lon, 0 * lat, -10.4, 105.6, 0.0)
    assert east[1] == pytest.approx(1000.0, abs=0.01) and north[1] == pytest.approx(0.0, abs=0.01)
    assert north[2] == pytest.approx(-500.0, abs=0.01)  # map +y is south


def test_geokeys_fallbacks() -> None:
    assert _crs_of_geokeys({"ProjectedCSTypeGeoKey": 32633}) == "EPSG:32633"
    utm33 = {"ProjectedCSTypeGeoKey": 32767, "ProjectionGeoKey": 16033, "GeographicTypeGeoKey": 4326}
    assert _crs_of_geokeys(utm33) == "EPSG:32633"
    odd = _crs_of_geokeys(
        {"ProjectionGeoKey": 16148, "GeogSemiMajorAxisGeoKey": 6378137.0, "GeogInvFlatteningGeoKey": 298.25}
    )
    assert odd is not None and "+zone=48 +south" in odd and pyproj.CRS.from_user_input(odd).is_projected
    assert _crs_of_geokeys({"ProjectionGeoKey": 12345}) is None


def test_files_without_georeference(tmp_path: Path) -> None:
    npy = tmp_path / "dem.npy"
    np.save(npy, np.ones((4, 5)))
    assert read_geotiff_georef(npy) is None
    record = terrain_record(load_dem(npy))
    assert record["raster"] is None and record["dem"] == str(npy.resolve())
    with pytest.raises(GeoreferenceError, match="--origin"):
        georef_from_record(record)
    geo = georef_from_record(record, (1.0, 2.0, 3.0))
    assert isinstance(geo, EnuGeoref) and geo.cell_size_m == 1.0


def test_record_prefers_origin_then_crs(paper_dem: Path) -> None:
    record = terrain_record(load_dem(paper_dem))
    assert record["raster"]["crs"] == "EPSG:28348" and record["cell_size_m"] == 5.0
    assert isinstance(georef_from_record(record), CrsGeoref)
    enu = georef_from_record(record, (-10.4, 105.6, 0.0))
    assert isinstance(enu, EnuGeoref) and enu.cell_size_m == 5.0
    assert RasterGeoref.from_dict(record["raster"]) == read_geotiff_georef(paper_dem)


def test_synthetic_record_names_its_parameters() -> None:
    record = terrain_record(synthetic_terrain(7, 40, 30), origin=(1.0, 2.0, 3.0))
    assert record["synthetic"] == {"seed": 7, "width": 40, "height": 30} and record["origin"] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2", "three"),
        ("a,b,c", "numbers"),
        ("91,0,0", "latitude"),
        ("0,181,0", "longitude"),
        ("0,0,nan", "finite"),
        ("", "three"),
    ],
)
def test_malformed_origin(text: str, message: str) -> None:
    with pytest.raises(GeoreferenceError, match=message):
        parse_origin(text)


def test_origin_parses() -> None:
    assert parse_origin(" -10.5, 105.6 ,12") == (-10.5, 105.6, 12.0)


def test_metric_map_grid_addresses_the_same_cells() -> None:
    """A map in metres (cell size 5) and the paper's cell units reach the same raster cell for the same place."""
    from uavplan.world.georef import map_grid
    from uavplan.world.terrain import synthetic_terrain

    cells = synthetic_terrain(3, 60, 40)
    metres = cells.as_metric(5.0)
    x_cell = np.array([1.0, 17.25, 60.0])
    y_cell = np.array([1.0, 3.5, 40.0])
    x_m, y_m = metres.from_cells(x_cell, y_cell)
    col_c, row_c = map_grid(cells).cell(x_cell, y_cell)
    col_m, row_m = map_grid(metres).cell(x_m, y_m)
    np.testing.assert_allclose(col_m, col_c, atol=1e-12)
    np.testing.assert_allclose(row_m, row_c, atol=1e-12)
    back_x, back_y = map_grid(metres).map(col_m, row_m)
    np.testing.assert_allclose(back_x, x_m, atol=1e-9)
    np.testing.assert_allclose(back_y, y_m, atol=1e-9)
