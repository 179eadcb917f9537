"""DEMs read through their CRS (world.raster): projected and geographic GeoTIFFs, a VRT, cropping, no-data,
the vertical datum, lat/lon missions (TOML and the no-TOML ``plan``) and their errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

rasterio = pytest.importorskip("rasterio")
pyproj = pytest.importorskip("pyproj")

from rasterio.transform import from_origin  # noqa: E402

from uavplan.cli import app  # noqa: E402
from uavplan.errors import GeoreferenceError, OffMapError, ScenarioError, TerrainError  # noqa: E402
from uavplan.resultfile import read_plan_file  # noqa: E402
from uavplan.scenario import load_scenario_file  # noqa: E402
from uavplan.world.georef import (  # noqa: E402
    elevation_sha256,
    read_geotiff_georef,
    terrain_georef,
    terrain_record,
)
from uavplan.world.mission import GeoPoint, MissionSpec, build_mission_scenario  # noqa: E402
from uavplan.world.raster import (  # noqa: E402
    CROP_MARGIN_MIN_M,
    RasterCrop,
    crop_margin,
    load_crop,
    load_raster,
    parse_vertical_datum,
    plan_crop,
    raster_info,
    utm_crs,
)

ARCSEC = 1.0 / 3600.0
# A geographic tile's corner (north-west) and the mission on it (about 3 km apart).
LAT0, LON0 = 46.60, 7.40
START = (46.55, 7.45)
GOAL = (46.535, 7.48)


def hills(rows: int, cols: int, seed: int = 0) -> np.ndarray:
    """Smooth hills (a few Gaussian bumps) of 300-900 m."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:rows, 0:cols].astype(np.float64)
    z = np.full((rows, cols), 300.0)
    for _ in range(6):
        cy, cx = rng.uniform(0, rows), rng.uniform(0, cols)
        s = rng.uniform(0.1, 0.3) * min(rows, cols)
        z += rng.uniform(100, 300) * np.exp(-0.5 * (((yy - cy) / s) ** 2 + ((xx - cx) / s) ** 2))
    return z


def write_tif(path: Path, data: np.ndarray, crs: str | None, transform: object, nodata: float | None = None) -> Path:
    profile = {
        "driver": "GTiff",
        "width": data.shape[1],
        "height": data.shape[0],
        "count": 1,
        "dtype": data.dtype.name,
        "transform": transform,
        "nodata": nodata,
    }
    if crs is not None:
        profile["crs"] = crs
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data, 1)
    return path


@pytest.fixture
def geo_tif(tmp_path: Path) -> Path:
    """A 1-arc-second EPSG:4326 tile, int16 like SRTM, 400 x 400 pixels from (LAT0, LON0)."""
    data = np.round(hills(400, 400)).astype(np.int16)
    return write_tif(tmp_path / "geo.tif", data, "EPSG:4326", from_origin(LON0, LAT0, ARCSEC, ARCSEC))


@pytest.fixture
def utm_tif(tmp_path: Path) -> Path:
    """A projected (UTM 32N) float32 DEM, 30 m pixels, 300 x 250, around the same place."""
    east, north = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(LON0, LAT0)
    data = hills(300, 250, seed=1).astype(np.float32)
    return write_tif(tmp_path / "utm.tif", data, "EPSG:32632", from_origin(round(east), round(north), 30.0, 30.0))


def lonlat(*pts: tuple[float, float]) -> list[tuple[float, float]]:
    return [(lon, lat) for lat, lon in pts]


def test_utm_zone_of_a_point() -> None:
    assert utm_crs(46.5, 7.4) == "EPSG:32632"
    assert utm_crs(-10.5, 105.6) == "EPSG:32748"
    assert utm_crs(10.0, 179.99) == "EPSG:32660" and utm_crs(0.0, -180.0) == "EPSG:32601"
    # The grid's exceptions: Bergen (5.3 E) is in zone 32, not 31; Svalbard's zones are 31, 33, 35, 37.
    assert utm_crs(60.39, 5.32) == "EPSG:32632" and utm_crs(55.9, 5.32) == "EPSG:32631"
    assert utm_crs(64.0, 5.32) == "EPSG:32631" and utm_crs(60.0, 12.0) == "EPSG:32633"
    assert [utm_crs(78.2, lon) for lon in (8.9, 15.6, 20.9, 27.0, 41.9, 42.0)] == [
        "EPSG:32631", "EPSG:32633", "EPSG:32633", "EPSG:32635", "EPSG:32637", "EPSG:32638"
    ]  # fmt: skip


def test_crop_margin_rule() -> None:
    assert crop_margin(np.array([[0.0, 0.0], [1000.0, 0.0]])) == CROP_MARGIN_MIN_M
    assert crop_margin(np.array([[0.0, 0.0], [3000.0, 4000.0]])) == pytest.approx(1000.0)


def test_projected_file_is_a_window_of_its_own_pixels(utm_tif: Path) -> None:
    """A projected north-up file: the map is the file's own cells in a window around the mission, in metres."""
    crop = plan_crop(utm_tif, lonlat(START, GOAL))
    assert not crop.warped and crop.crs == "EPSG:32632" and crop.cell_size_m == 30.0
    info = raster_info(utm_tif)
    assert crop.shape[0] < info.height and crop.shape[1] < info.width  # cropped
    terrain = load_crop(crop)
    col0, row0, w, h = crop.window
    with rasterio.open(utm_tif) as src:
        whole = src.read(1).astype(np.float64)
    assert np.array_equal(terrain.elevation, whole[row0 : row0 + h, col0 : col0 + w])
    assert terrain.metric and terrain.cell == 30.0
    # The mission's box plus the margin lies on the map; the map's corner is the crop's north-west corner.
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    e, n = to_utm.transform([START[1], GOAL[1]], [START[0], GOAL[0]])
    margin = crop_margin(np.stack([e, n], axis=1))
    west, north = crop.north_west
    assert west <= min(e) - margin and north >= max(n) + margin
    assert west + w * 30.0 >= max(e) + margin and north - h * 30.0 <= min(n) - margin
    geo = terrain_georef(terrain)
    x, y, _ = geo.from_geodetic(START[0], START[1], 0.0)
    assert float(x) == pytest.approx(e[0] - west, abs=1e-6) and float(y) == pytest.approx(north - n[0], abs=1e-6)


def test_geographic_file_is_reprojected_to_utm_in_metres(geo_tif: Path) -> None:
    terrain = load_raster(geo_tif, lonlat(START, GOAL))
    crop = terrain.crop
    assert crop is not None and crop.warped and crop.crs == "EPSG:32632"
    # About the native resolution: 1" is 30.9 m north-south and 21.3 m east-west at 46.5° N.
    assert 22.0 < crop.cell_size_m < 30.0
    assert terrain.metric and terrain.x_range[1] > 3000.0  # metres, not degrees
    # Bilinear resampling of smooth hills: the map's heights stay within the file's range.
    with rasterio.open(geo_tif) as src:
        whole = src.read(1)
    assert whole.min() - 1 <= terrain.elevation.min() and terrain.elevation.max() <= whole.max() + 1
    # The crop read only a window of the tile.
    assert crop.window[2] < 400 and crop.window[3] < 400


def test_lat_lon_round_trip_below_a_micrometre(geo_tif: Path, utm_tif: Path) -> None:
    rng = np.random.default_rng(5)
    for path in (geo_tif, utm_tif):
        terrain = load_raster(path, lonlat(START, GOAL))
        geo = terrain_georef(terrain)
        (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
        x, y = rng.uniform(x0, x1, 200), rng.uniform(y0, y1, 200)
        z = rng.uniform(0, 900, 200)
        back = geo.from_geodetic(*geo.to_geodetic(x, y, z))
        assert np.hypot(back[0] - x, back[1] - y).max() < 1e-6
        assert np.array_equal(back[2], z)


def test_a_crop_is_rebuilt_identically_from_its_record(geo_tif: Path) -> None:
    terrain = load_raster(geo_tif, lonlat(START, GOAL))
    record = terrain_record(terrain)
    again = load_crop(RasterCrop.from_dict(json.loads(json.dumps(record["crop"]))))
    assert elevation_sha256(again) == record["elevation_sha256"]
    assert record["raster"]["crs"] == "EPSG:32632" and record["vertical_datum"]["stated_by"] == "default"


def test_a_vrt_is_read_like_its_source(tmp_path: Path, utm_tif: Path) -> None:
    with rasterio.open(utm_tif) as src:
        width, height, crs_wkt = src.width, src.height, src.crs.to_wkt()
        gt = src.transform.to_gdal()
    vrt = tmp_path / "dem.vrt"
    vrt.write_text(
        f'<VRTDataset rasterXSize="{width}" rasterYSize="{height}"><SRS>{crs_wkt}</SRS>'
        f"<GeoTransform>{', '.join(repr(v) for v in gt)}</GeoTransform>"
        '<VRTRasterBand dataType="Float32" band="1"><SimpleSource>'
        f'<SourceFilename relativeToVRT="0">{utm_tif}</SourceFilename><SourceBand>1</SourceBand>'
        "</SimpleSource></VRTRasterBand></VRTDataset>",
        encoding="utf-8",
    )
    a = load_raster(vrt, lonlat(START, GOAL))
    b = load_raster(utm_tif, lonlat(START, GOAL))
    assert np.array_equal(a.elevation, b.elevation) and a.crop is not None and b.crop is not None
    assert a.crop.transform == b.crop.transform


def test_nodata_in_the_crop_is_refused_or_filled(tmp_path: Path) -> None:
    data = np.round(hills(400, 400)).astype(np.int16)
    data[200:210, 200:210] = -32768  # a hole in the mission's box
    path = write_tif(tmp_path / "hole.tif", data, "EPSG:4326", from_origin(LON0, LAT0, ARCSEC, ARCSEC), -32768)
    with pytest.raises(TerrainError, match=r"no-data cell\(s\) in the mission.s crop.*--fill-nodata"):
        load_raster(path, lonlat(START, GOAL))
    filled = load_raster(path, lonlat(START, GOAL), fill_nodata=True)
    assert np.isfinite(filled.elevation).all() and filled.elevation.min() >= 250


def test_vertical_datum_stated_by_the_file_or_the_scenario(tmp_path: Path) -> None:
    data = hills(60, 60).astype(np.float32)
    path = write_tif(tmp_path / "compound.tif", data, "EPSG:32632+5773", from_origin(380000, 5160000, 30, 30))
    info = raster_info(path)
    datum = info.datum
    assert datum is not None and datum.stated_by == "file" and datum.is_amsl and "EGM96" in datum.name
    assert info.crs_text == "EPSG:32632"  # the map's CRS is the horizontal part
    crop = plan_crop(path)
    assert not crop.warped and crop.crs == "EPSG:32632" and crop.vertical_datum == datum
    assert parse_vertical_datum("EGM2008").name == "EGM2008 height"
    assert not parse_vertical_datum("ellipsoid").is_amsl
    assert not parse_vertical_datum("EPSG:4979").is_amsl and parse_vertical_datum("EPSG:3855").is_amsl
    with pytest.raises(TerrainError, match="unknown datum"):
        parse_vertical_datum("sea-ish")


def test_geographic_tags_get_a_georeference_through_rasterio(geo_tif: Path) -> None:
    """The hand-written GeoKeys decoder knows no geographic CRS; rasterio's reading of the file gives one."""
    ref = read_geotiff_georef(geo_tif)
    assert ref is not None and ref.crs == "EPSG:4326" and ref.pixel_scale == pytest.approx((ARCSEC, ARCSEC))


def test_reprojected_paper_dem_plans_in_metres(tmp_path: Path, paper_dem: Path) -> None:
    """ChrismasTerrain in EPSG:4326: a mission on it is planned in UTM metres, not degrees (issue 22)."""
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    with rasterio.open(paper_dem) as src:
        t, w, h = calculate_default_transform(src.crs, "EPSG:4326", src.width, src.height, *src.bounds)
        out = np.full((h, w), -9999.0, np.float32)
        reproject(rasterio.band(src, 1), out, dst_transform=t, dst_crs="EPSG:4326", dst_nodata=-9999.0)
        del Resampling
    path = write_tif(tmp_path / "christmas4326.tif", out, "EPSG:4326", t, -9999.0)
    spec = MissionSpec(path, GeoPoint(-10.475, 105.62, 40.0), GeoPoint(-10.50, 105.65, 40.0), fill_nodata=True)
    sc = build_mission_scenario(spec)
    assert sc.terrain.crop is not None and sc.terrain.crop.crs == "EPSG:32748"
    assert sc.planar_distance > 3000.0  # metres (the same points are 0.04 apart in degrees)
    assert sc.flight_mode and sc.altitude == (30.0, 120.0)


def test_toml_mission_in_lat_lon(tmp_path: Path, geo_tif: Path) -> None:
    toml = tmp_path / "m.toml"
    toml.write_text(
        f'[terrain]\ndem = "{geo_tif.name}"\n[mission]\n'
        f"start = {{ lat = {START[0]}, lon = {START[1]}, agl = 40 }}\n"
        f"goal = {{ lat = {GOAL[0]}, lon = {GOAL[1]}, amsl = 1500 }}\naltitude = [30, 200]\n",
        encoding="utf-8",
    )
    sc = load_scenario_file(toml)
    assert sc.terrain.crop is not None and sc.start[2] == 40.0
    ground = float(sc.terrain.height_at(sc.goal[0], sc.goal[1]))
    assert sc.goal[2] + ground == pytest.approx(1500.0)
    geo = terrain_georef(sc.terrain)
    lat, lon, _ = geo.to_geodetic(sc.start[0], sc.start[1], 0.0)
    assert float(lat) == pytest.approx(START[0], abs=1e-9) and float(lon) == pytest.approx(START[1], abs=1e-9)
    # Mixed map and geographic points, and a map CRS in degrees, are refused in one line.
    toml.write_text(
        f'[terrain]\ndem = "{geo_tif.name}"\n[mission]\nstart = [1, 1, 40]\n'
        f"goal = {{ lat = {GOAL[0]}, lon = {GOAL[1]}, agl = 40 }}\n",
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError, match="both"):
        load_scenario_file(toml)
    toml.write_text(
        f'[terrain]\ndem = "{geo_tif.name}"\ncrs = "EPSG:4326"\n[mission]\n'
        f"start = {{ lat = {START[0]}, lon = {START[1]}, agl = 40 }}\n"
        f"goal = {{ lat = {GOAL[0]}, lon = {GOAL[1]}, agl = 40 }}\n",
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError, match="not a projected CRS"):
        load_scenario_file(toml)


def test_amsl_start_over_an_ellipsoidal_dem_is_refused(geo_tif: Path) -> None:
    spec = MissionSpec(
        geo_tif, GeoPoint(*START, 1500.0, "amsl"), GeoPoint(*GOAL, 40.0), vertical_datum=parse_vertical_datum("wgs84")
    )
    with pytest.raises(GeoreferenceError, match="AMSL height"):
        build_mission_scenario(spec)


def test_zones_and_buildings_go_through_the_readers(monkeypatch: pytest.MonkeyPatch, geo_tif: Path) -> None:
    """The readers' load_sources is called with the map and its georeference; its result lands in the scenario."""
    import sys
    import types

    from uavplan.geometry import Cylinders, Prisms

    seen: dict[str, object] = {}
    prisms = Prisms.from_footprints([[[(100.0, 100.0), (140.0, 100.0), (140.0, 130.0)]]], 0.0, 50.0)

    def load_sources(terrain, georef, zones, buildings, height):  # type: ignore[no-untyped-def]
        seen.update(terrain=terrain, zones=zones, buildings=buildings, height=height, georef=georef)
        return Cylinders.from_rows([]), prisms

    fake = types.ModuleType("uavplan.world.readers")
    fake.load_sources = load_sources  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "uavplan.world.readers", fake)
    spec = MissionSpec(geo_tif, GeoPoint(*START, 40.0), GeoPoint(*GOAL, 40.0), zones=(Path("z.geojson"),))
    sc = build_mission_scenario(spec)
    assert sc.prisms is prisms and seen["terrain"] is sc.terrain and seen["zones"] == [Path("z.geojson")]
    assert seen["height"] == 10.0


def invoke(*args: str) -> object:
    return CliRunner().invoke(app, list(args))


def test_cli_plan_with_no_toml_end_to_end(tmp_path: Path, geo_tif: Path) -> None:
    out = tmp_path / "run"
    res = invoke(
        "plan", "--dem", str(geo_tif), "--from", f"{START[0]},{START[1]},40", "--to", f"{GOAL[0]},{GOAL[1]},50",
        "--band", "30,150", "--margin", "5", "--pop", "30", "--evals", "600", "--out", str(out), "--no-figures",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert doc["scenario"]["map_units"] == "m" and doc["scenario"]["mode"] == "flight"
    assert doc["terrain_record"]["crop"]["crs"] == "EPSG:32632"
    # export, view and fly rebuild the same crop (elevation_sha256 checked on reload).
    plan = read_plan_file(out / "result.json")
    assert elevation_sha256(plan.scenario.terrain) == doc["terrain_record"]["elevation_sha256"]
    res = invoke("export", str(out / "result.json"), "--format", "geojson", "--out", str(tmp_path / "p.geojson"))
    assert res.exit_code == 0, res.output
    first = json.loads((tmp_path / "p.geojson").read_text(encoding="utf-8"))["features"]
    coords = next(f for f in first if f["geometry"]["type"] == "LineString")["geometry"]["coordinates"]
    assert coords[0][0] == pytest.approx(START[1], abs=1e-7) and coords[0][1] == pytest.approx(START[0], abs=1e-7)
    assert coords[-1][0] == pytest.approx(GOAL[1], abs=1e-7) and coords[-1][1] == pytest.approx(GOAL[0], abs=1e-7)
    # fly builds the same mission from the same options and follows the plan (its ends match the scenario's).
    res = invoke(
        "fly", "--dem", str(geo_tif), "--from", f"{START[0]},{START[1]},40", "--to", f"{GOAL[0]},{GOAL[1]},50",
        "--band", "30,150", "--plan", str(out / "result.json"), "--out", str(tmp_path / "fly"), "--no-figures",
        "--time-limit", "5",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "global path" in res.output and (tmp_path / "fly" / "flight.json").is_file()
    # cost scores the plan's path.csv on the same mission: the cost result.json gives.
    res = invoke(
        "cost", "-w", str(out / "path.csv"), "--json", "--dem", str(geo_tif), "--from", f"{START[0]},{START[1]},40",
        "--to", f"{GOAL[0]},{GOAL[1]},50", "--band", "30,150",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.splitlines()[0])["total"] == pytest.approx(doc["cost"], rel=1e-12)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--from", "46.70,7.45,40", "--to", f"{GOAL[0]},{GOAL[1]},40"], "off the DEM"),
        (["--from", "95,7.45,40", "--to", f"{GOAL[0]},{GOAL[1]},40"], "latitude must be in [-90, 90]"),
        (["--from", "46.55,187,40", "--to", f"{GOAL[0]},{GOAL[1]},40"], "longitude must be in [-180, 180]"),
        (["--from", "46.55,7.45", "--to", f"{GOAL[0]},{GOAL[1]},40"], "LAT,LON,AGL"),
        (["--from", "46.55,7.45,40", "--to", f"{GOAL[0]},{GOAL[1]},40", "--crs", "EPSG:999999"], "unknown CRS"),
        (["--from", "46.55,7.45,40", "--to", f"{GOAL[0]},{GOAL[1]},40", "--band", "80,40"], "must be below"),
        (["--from", "46.55,7.45,40"], "both --from"),
        (["--band", "30,100"], "belong to a mission"),
    ],
)
def test_cli_mission_errors_are_one_line(geo_tif: Path, extra: list[str], message: str) -> None:
    res = invoke("plan", "--dem", str(geo_tif), *extra)
    assert res.exit_code != 0 and message in res.output, res.output
    assert res.output.count("\n") == 1


def test_cli_dem_without_crs_given_lat_lon(tmp_path: Path) -> None:
    path = write_tif(tmp_path / "nocrs.tif", hills(50, 50).astype(np.float32), None, from_origin(0, 50, 1, 1))
    res = invoke("plan", "--dem", str(path), "--from", "46.55,7.45,40", "--to", "46.54,7.46,40")
    assert res.exit_code != 0 and "has no CRS" in res.output and res.output.count("\n") == 1
    npy = tmp_path / "dem.npy"
    np.save(npy, hills(50, 50))
    res = invoke("plan", "--dem", str(npy), "--from", "46.55,7.45,40", "--to", "46.54,7.46,40")
    assert res.exit_code != 0 and "no CRS" in res.output and res.output.count("\n") == 1


def test_export_refuses_ellipsoidal_heights(tmp_path: Path, geo_tif: Path) -> None:
    toml = tmp_path / "e.toml"
    toml.write_text(
        f'[terrain]\ndem = "{geo_tif}"\nvertical_datum = "ellipsoid"\n[mission]\n'
        f"start = {{ lat = {START[0]}, lon = {START[1]}, agl = 40 }}\n"
        f"goal = {{ lat = {GOAL[0]}, lon = {GOAL[1]}, agl = 40 }}\naltitude = [30, 200]\n",
        encoding="utf-8",
    )
    out = tmp_path / "run"
    res = invoke("plan", "-s", str(toml), "--pop", "20", "--evals", "300", "--out", str(out), "--no-figures")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert doc["terrain_record"]["vertical_datum"] == {
        "name": "WGS 84 ellipsoid",
        "kind": "ellipsoid",
        "stated_by": "scenario",
    }
    res = invoke("export", str(out / "result.json"), "--format", "qgc", "--out", str(tmp_path / "m.plan"))
    assert res.exit_code != 0 and "ellipsoidal" in res.output and res.output.count("\n") == 1


def test_off_map_crop_and_degrees_map_crs_errors(geo_tif: Path) -> None:
    with pytest.raises(OffMapError, match="off the DEM"):
        plan_crop(geo_tif, lonlat((10.0, 10.0), (10.01, 10.01)))
    with pytest.raises(GeoreferenceError, match="not a projected CRS"):
        plan_crop(geo_tif, lonlat(START, GOAL), crs="EPSG:4326")
    assert math.isfinite(plan_crop(geo_tif, lonlat(START, GOAL), crs="EPSG:3857").cell_size_m)


def test_cell_size_geotiff_on_a_geographic_file_is_metres_not_degrees(tmp_path: Path, geo_tif: Path) -> None:
    """Issue 22: such a map was once measured in degrees (x in [0, 0.11]); now it is the tile in UTM metres."""
    toml = tmp_path / "g.toml"
    toml.write_text(
        f'[terrain]\ndem = "{geo_tif}"\ncell_size = "geotiff"\n[mission]\nstart = [500, 500, 150]\n'
        "goal = [4000, 3000, 150]\n",
        encoding="utf-8",
    )
    sc = load_scenario_file(toml)
    assert sc.terrain.crop is not None and sc.terrain.crop.crs == "EPSG:32632"
    assert sc.terrain.x_range[1] > 7000.0 and sc.terrain.y_range[1] > 10000.0  # 400" x 400" at 46.5° N
