"""Terrain: DEM loading (GeoTIFF, .npy, .npz), no-data handling, height look-up, the paper DEM."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import tifffile

from uavplan.errors import DataNotFoundError, OffMapError, TerrainError
from uavplan.world import terrain as terrain_mod
from uavplan.world.terrain import (
    DATA_DIR_ENV,
    PAPER_DEM_SHA256,
    Terrain,
    file_sha256,
    load_dem,
    load_paper_dem,
    locate_paper_dem,
    synthetic_terrain,
)

GDAL_NODATA = 42113
MODEL_PIXEL_SCALE = 33550


def indexed_grid(height: int = 5, width: int = 7) -> np.ndarray:
    """Cell (row r, column c) holds 100 r + c, so a look-up tells which cell was read."""
    rows, cols = np.mgrid[0:height, 0:width]
    return (100.0 * rows + cols).astype(np.float64)


# ------------------------------------------------------------------------------------------------
# height look-up


class TestHeightAt:
    def setup_method(self) -> None:
        self.t = Terrain(indexed_grid())

    def test_shape_and_axes(self) -> None:
        assert (self.t.width, self.t.height) == (7, 5)
        # x indexes columns, y indexes rows, both 1-based.
        assert self.t.height_at(1.0, 1.0) == 0.0
        assert self.t.height_at(7.0, 1.0) == 6.0
        assert self.t.height_at(1.0, 5.0) == 400.0
        assert self.t.height_at(3.0, 2.0) == 102.0

    @pytest.mark.parametrize(
        ("x", "col"),
        [(2.5, 2), (2.4999, 1), (2.5000001, 2), (1.0, 0), (1.49, 0), (1.5, 1), (3.5, 3), (6.5, 6), (7.0, 6)],
    )
    def test_x_rounds_half_away_from_zero(self, x: float, col: int) -> None:
        # x = 2.5 reads the 3rd column (index 2); numpy's round-half-even would read index 1.
        assert self.t.height_at(x, 1.0) == float(col)

    @pytest.mark.parametrize(("y", "row"), [(2.5, 2), (2.4999, 1), (4.5, 4), (1.5, 1), (5.0, 4)])
    def test_y_rounds_half_away_from_zero(self, y: float, row: int) -> None:
        assert self.t.height_at(1.0, y) == 100.0 * row

    def test_vectorised_over_shapes(self) -> None:
        rng = np.random.default_rng(3)
        x = rng.uniform(1, 7, size=(4, 3, 2))
        y = rng.uniform(1, 5, size=(4, 3, 2))
        h = self.t.height_at(x, y)
        assert h.shape == (4, 3, 2)
        expect = 100.0 * (np.floor(y + 0.5) - 1) + (np.floor(x + 0.5) - 1)
        np.testing.assert_array_equal(h, expect)
        # Broadcasting: a row of x against a column of y.
        hb = self.t.height_at(np.array([1.0, 2.0, 3.0]), np.array([[1.0], [2.0]]))
        np.testing.assert_array_equal(hb, [[0, 1, 2], [100, 101, 102]])
        # Scalars give 0-d results.
        assert np.ndim(self.t.height_at(2.0, 2.0)) == 0

    def test_off_map_raises(self) -> None:
        for x, y in [(0.999, 1.0), (7.001, 1.0), (1.0, 0.5), (1.0, 5.01)]:
            with pytest.raises(OffMapError, match="off the map"):
                self.t.height_at(x, y)
        with pytest.raises(OffMapError, match=r"\(8, 2\)"):
            self.t.height_at(np.array([1.0, 8.0]), np.array([1.0, 2.0]))
        assert self.t.contains(np.array([1.0, 7.0, 7.5]), np.array([5.0, 1.0, 1.0])).tolist() == [True, True, False]

    def test_elevation_read_only_and_max(self) -> None:
        assert self.t.max_elevation == 406.0
        with pytest.raises(ValueError):
            self.t.elevation[0, 0] = 1.0

    def test_rejects_bad_shapes(self) -> None:
        with pytest.raises(TerrainError):
            Terrain(np.zeros(5))
        with pytest.raises(TerrainError):
            Terrain(np.zeros((1, 5)))


# ------------------------------------------------------------------------------------------------
# synthetic terrain


def test_synthetic_deterministic_and_seeded() -> None:
    a = synthetic_terrain(5, 60, 40)
    b = synthetic_terrain(5, 60, 40)
    c = synthetic_terrain(6, 60, 40)
    assert (a.width, a.height) == (60, 40)
    np.testing.assert_array_equal(a.elevation, b.elevation)
    assert not np.array_equal(a.elevation, c.elevation)
    assert np.all(np.isfinite(a.elevation)) and a.elevation.min() >= 0.0
    with pytest.raises(TerrainError):
        synthetic_terrain(1, 1, 10)


# ------------------------------------------------------------------------------------------------
# loading files


def test_load_npy_keeps_ground_below_sea_level(tmp_path: Path) -> None:
    grid = indexed_grid() - 150.0
    np.save(tmp_path / "dem.npy", grid)
    t = load_dem(tmp_path / "dem.npy")
    np.testing.assert_array_equal(t.elevation, grid)
    assert t.elevation.dtype == np.float64
    assert (t.width, t.height) == (7, 5)


def test_load_npy_integer_dtype(tmp_path: Path) -> None:
    np.save(tmp_path / "dem.npy", indexed_grid().astype(np.int32))
    t = load_dem(tmp_path / "dem.npy")
    assert t.elevation.dtype == np.float64
    np.testing.assert_array_equal(t.elevation, indexed_grid())


def test_load_npz_named_and_single(tmp_path: Path) -> None:
    grid = indexed_grid()
    np.savez(tmp_path / "named.npz", other=grid * 2, elevation=grid)
    np.testing.assert_array_equal(load_dem(tmp_path / "named.npz").elevation, grid)
    np.savez(tmp_path / "single.npz", anything=grid + 1)
    np.testing.assert_array_equal(load_dem(tmp_path / "single.npz").elevation, grid + 1)


def test_load_npz_two_unnamed_arrays_is_an_error(tmp_path: Path) -> None:
    np.savez(tmp_path / "two.npz", indexed_grid(), indexed_grid())
    with pytest.raises(TerrainError, match="elevation") as info:
        load_dem(tmp_path / "two.npz")
    assert "2 arrays" in str(info.value)
    assert "\n" not in str(info.value)


def test_load_geotiff_float_and_int(tmp_path: Path) -> None:
    grid = indexed_grid() - 50.0
    tifffile.imwrite(tmp_path / "f32.tif", grid.astype(np.float32))
    np.testing.assert_array_equal(load_dem(tmp_path / "f32.tif").elevation, grid)
    tifffile.imwrite(tmp_path / "i16.tiff", grid.astype(np.int16))
    np.testing.assert_array_equal(load_dem(tmp_path / "i16.tiff").elevation, grid)


def test_a_void_value_without_a_nodata_tag_is_no_data(tmp_path: Path) -> None:
    """SRTM's -32768 voids, untagged: below any land, so no-data (refused in one line, or filled)."""
    grid = indexed_grid().astype(np.int16)
    grid[2, 3] = -32768
    tifffile.imwrite(tmp_path / "voids.tif", grid)
    message = r"1 no-data cell\(s\), the first at row 2, column 3 \(-32768 m, below any land\)"
    with pytest.raises(TerrainError, match=message):
        load_dem(tmp_path / "voids.tif")
    filled = load_dem(tmp_path / "voids.tif", fill_nodata=True).elevation
    assert filled[2, 3] in {grid[1, 3], grid[3, 3], grid[2, 2], grid[2, 4]} and filled.min() >= 0


def test_load_geotiff_nodata_tag_and_pixel_scale(tmp_path: Path) -> None:
    grid = indexed_grid().astype(np.float32)
    grid[3, 4] = -9999.0
    grid[4, 0] = -9999.0
    path = tmp_path / "nd.tif"
    tifffile.imwrite(
        path,
        grid,
        extratags=[(GDAL_NODATA, "s", 0, "-9999", True), (MODEL_PIXEL_SCALE, "d", 3, (30.0, 30.0, 0.0), True)],
    )
    with pytest.raises(TerrainError) as info:
        load_dem(path)
    msg = str(info.value)
    assert "2 no-data cell(s)" in msg
    assert "row 3, column 4" in msg and "x=5, y=4" in msg
    assert "\n" not in msg
    t = load_dem(path, fill_nodata=True)
    assert t.cell_size_m == 30.0
    assert np.all(t.elevation >= 0.0)
    # The filled cells take the value of one of their nearest valid neighbours.
    assert t.elevation[3, 4] in {303.0, 305.0, 204.0, 404.0}
    assert t.elevation[4, 0] in {300.0, 401.0}


def test_nan_cells_error_names_count_and_first_cell(tmp_path: Path) -> None:
    grid = indexed_grid()
    grid[2, 5] = np.nan
    grid[4, 1] = np.nan
    grid[4, 6] = np.nan
    np.save(tmp_path / "nan.npy", grid)
    with pytest.raises(TerrainError) as info:
        load_dem(tmp_path / "nan.npy")
    msg = str(info.value)
    # Three bad cells, the first in row-major order at row 2, column 5 (map x = 6, y = 3).
    assert "3 no-data cell(s)" in msg
    assert "row 2, column 5" in msg and "x=6, y=3" in msg
    assert "fill_nodata" in msg
    assert "\n" not in msg


def test_fill_nodata_nearest(tmp_path: Path) -> None:
    grid = np.full((4, 5), 10.0)
    grid[:, 0] = -3.0  # ground below sea level next to a hole: kept, and a fill may take it
    grid[1, 1] = np.nan
    grid[3, 4] = np.nan
    np.save(tmp_path / "nan.npy", grid)
    t = load_dem(tmp_path / "nan.npy", fill_nodata=True)
    assert np.all(np.isfinite(t.elevation))
    assert t.elevation[3, 4] == 10.0
    assert t.elevation[1, 1] in {-3.0, 10.0}
    np.testing.assert_array_equal(t.elevation[:, 0], -3.0)
    np.save(tmp_path / "allnan.npy", np.full((3, 3), np.nan))
    with pytest.raises(TerrainError, match="every cell"):
        load_dem(tmp_path / "allnan.npy", fill_nodata=True)


def test_missing_unsupported_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(TerrainError, match="does not exist"):
        load_dem(tmp_path / "nope.tif")
    (tmp_path / "dem.csv").write_text("1,2\n3,4\n")
    with pytest.raises(TerrainError, match="unsupported format"):
        load_dem(tmp_path / "dem.csv")
    (tmp_path / "junk.npy").write_bytes(b"not a numpy file\nsecond line")
    with pytest.raises(TerrainError, match="unreadable") as info:
        load_dem(tmp_path / "junk.npy")
    assert "\n" not in str(info.value)
    (tmp_path / "junk.tif").write_bytes(b"II*\x00garbage\nmore garbage")
    with pytest.raises(TerrainError, match="unreadable") as info:
        load_dem(tmp_path / "junk.tif")
    assert "\n" not in str(info.value)
    np.save(tmp_path / "three_d.npy", np.zeros((2, 3, 3)))
    with pytest.raises(TerrainError, match="2-D"):
        load_dem(tmp_path / "three_d.npy")


# ------------------------------------------------------------------------------------------------
# the paper DEM


def test_paper_dem_loads(paper_dem: Path) -> None:
    assert file_sha256(paper_dem) == PAPER_DEM_SHA256
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t = load_paper_dem(paper_dem)
    assert (t.width, t.height) == (1045, 879)
    assert t.elevation.min() >= 0.0
    assert 48.0 < t.elevation.min() < 50.0 and 295.0 < t.elevation.max() < 297.0
    # Cached: the same object on a second call.
    assert load_paper_dem(paper_dem) is t


def test_paper_dem_from_env(paper_dem: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(DATA_DIR_ENV, str(paper_dem.parent))
    assert locate_paper_dem() == paper_dem


def test_paper_dem_checksum_mismatch_warns(paper_dem: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    copy = tmp_path / "ChrismasTerrain.tif"
    shutil.copyfile(paper_dem, copy)
    with copy.open("ab") as fh:  # trailing bytes: still a valid TIFF, different checksum
        fh.write(b"\x00" * 16)
    monkeypatch.setattr(terrain_mod, "_PAPER_CACHE", {})
    with pytest.warns(UserWarning, match="SHA-256"):
        t = load_paper_dem(copy)
    assert (t.width, t.height) == (1045, 879)


def test_paper_dem_missing_names_repo_and_how_to_point(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    with pytest.raises(DataNotFoundError) as info:
        locate_paper_dem()
    msg = str(info.value)
    assert "duongpm/SPSO" in msg and "--dem" in msg and DATA_DIR_ENV in msg
    # Set but the folder lacks the file.
    monkeypatch.setenv(DATA_DIR_ENV, str(tmp_path))
    with pytest.raises(DataNotFoundError) as info:
        load_paper_dem()
    msg = str(info.value)
    assert "duongpm/SPSO" in msg and "--dem" in msg and str(tmp_path) in msg
    # An explicit path that does not exist.
    with pytest.raises(DataNotFoundError, match="does not exist"):
        locate_paper_dem(tmp_path / "elsewhere.tif")
    # DataNotFoundError is a TerrainError, so the CLI reports it as a one-liner.
    assert issubclass(DataNotFoundError, TerrainError)
