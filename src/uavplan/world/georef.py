"""Georeferencing: map coordinates (x, y, absolute altitude) <-> latitude, longitude, altitude above mean sea level.

Two ways to place a map on the Earth:

- **the DEM's own CRS** (a GeoTIFF with ModelTiepoint, ModelPixelScale and GeoKeys): map -> raster
  cell -> projected easting/northing -> WGS 84 latitude/longitude with pyproj;
- **a user-given origin** (``[terrain] origin = [lat, lon, alt_amsl]`` or ``--origin``): the map's
  origin corner at that latitude/longitude on a local east-north-up plane (pymap3d).

Map y indexes DEM rows and rows run from north to south, as in every raster: map +x is east,
map +y is south. Heights are metres; a map in cell units (the paper's) converts positions through
its cell size. pyproj and pymap3d are the optional extra ``export``; the tag reading here needs only
tifffile, so result.json records the georeference without them.
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import GeoreferenceError, UavplanError
from .raster import RasterCrop
from .terrain import Terrain

FloatArray = NDArray[np.float64]

EXTRA_HINT = "pip install 'uavplan[export]'"
WGS84 = "EPSG:4326"
_USER_DEFINED = 32767
# EPSG:16001-16060 are UTM zones 1-60 north, 16101-16160 the same zones south (GeoTIFF ProjectionGeoKey).
_UTM_NORTH, _UTM_SOUTH = 16000, 16100


@dataclass(frozen=True)
class MapGrid:
    """How map x, y address DEM cells: 0-based column (cell centre) = (x - first_centre) * cells_per_unit.

    The paper's convention is one unit per cell with cell (1, 1) at map (1, 1). A map in metres
    (cell_size) differs only here: this is the one place map units meet raster cells.
    """

    cells_per_unit: float = 1.0
    first_centre: float = 1.0

    def cell(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Fractional 0-based (column, row) of map points; integers are cell centres."""
        k, c = self.cells_per_unit, self.first_centre
        return (np.asarray(x, dtype=np.float64) - c) * k, (np.asarray(y, dtype=np.float64) - c) * k

    def map(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The inverse of :meth:`cell`."""
        k, c = self.cells_per_unit, self.first_centre
        return np.asarray(col, dtype=np.float64) / k + c, np.asarray(row, dtype=np.float64) / k + c


def map_grid(terrain: Terrain) -> MapGrid:
    """The grid of a terrain: cell units (the paper's convention), or metres from the map's outer corner.

    The metric form matches :meth:`Terrain.to_cells`: cell centres sit at (k + 1/2) · cell metres.
    """
    if not terrain.metric:
        return MapGrid()
    return MapGrid(cells_per_unit=1.0 / terrain.cell, first_centre=0.5 * terrain.cell)


@dataclass(frozen=True)
class RasterGeoref:
    """A GeoTIFF's georeference: raster (I, J) of the tiepoint, its model (E, N), pixel scale, CRS."""

    crs: str  # "EPSG:n", or a PROJ string when the file's CRS has no EPSG code
    tiepoint: tuple[float, float, float, float]  # I, J, E, N
    pixel_scale: tuple[float, float]
    pixel_is_point: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON form (result.json)."""
        return {
            "crs": self.crs,
            "tiepoint": list(self.tiepoint),
            "pixel_scale": list(self.pixel_scale),
            "pixel_is_point": self.pixel_is_point,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RasterGeoref:
        """The inverse of :meth:`to_dict`."""
        tp = tuple(float(v) for v in d["tiepoint"])
        sc = tuple(float(v) for v in d["pixel_scale"])
        return cls(str(d["crs"]), (tp[0], tp[1], tp[2], tp[3]), (sc[0], sc[1]), bool(d.get("pixel_is_point", False)))

    def model(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Projected (E, N) of fractional 0-based cell indices (integers are cell centres)."""
        i0, j0, e0, n0 = self.tiepoint
        sx, sy = self.pixel_scale
        # PixelIsArea: raster coordinate 0 is the outer edge of the first cell, its centre is 0.5.
        shift = 0.0 if self.pixel_is_point else 0.5
        col = np.asarray(col, dtype=np.float64)
        row = np.asarray(row, dtype=np.float64)
        return e0 + (col + shift - i0) * sx, n0 - (row + shift - j0) * sy

    def cell(self, east: ArrayLike, north: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The inverse of :meth:`model`."""
        i0, j0, e0, n0 = self.tiepoint
        sx, sy = self.pixel_scale
        shift = 0.0 if self.pixel_is_point else 0.5
        east = np.asarray(east, dtype=np.float64)
        north = np.asarray(north, dtype=np.float64)
        return (east - e0) / sx + i0 - shift, (n0 - north) / sy + j0 - shift


def _crs_of_geokeys(keys: Mapping[str, Any]) -> str | None:
    """The projected CRS of a GeoTIFF's GeoKeys: its EPSG code, or a UTM zone on a known datum."""
    projected = int(keys.get("ProjectedCSTypeGeoKey", 0) or 0)
    if 1024 <= projected < _USER_DEFINED:
        return f"EPSG:{projected}"
    projection = int(keys.get("ProjectionGeoKey", 0) or 0)
    zone, south = 0, False
    if _UTM_NORTH < projection <= _UTM_NORTH + 60:
        zone = projection - _UTM_NORTH
    elif _UTM_SOUTH < projection <= _UTM_SOUTH + 60:
        zone, south = projection - _UTM_SOUTH, True
    if not zone:
        return None
    datum = int(keys.get("GeogGeodeticDatumGeoKey", 0) or 0)
    geographic = int(keys.get("GeographicTypeGeoKey", 0) or 0)
    # EPSG numbers UTM zones systematically on these datums (GDA94 south: MGA, EPSG:28300 + zone).
    by_datum = {
        (6326, False): 32600,
        (6326, True): 32700,  # WGS 84
        (6283, True): 28300,  # GDA94 / MGA
        (1168, True): 7800,  # GDA2020 / MGA
        (6269, False): 26900,  # NAD83
        (6258, False): 25800,  # ETRS89
    }
    datum_of_geographic = {4326: 6326, 4283: 6283, 7844: 1168, 4269: 6269, 4258: 6258}
    datum = datum_of_geographic.get(geographic, datum)
    base = by_datum.get((datum, south))
    if base is not None:
        return f"EPSG:{base + zone}"
    a = float(keys.get("GeogSemiMajorAxisGeoKey", 0) or 0)
    rf = float(keys.get("GeogInvFlatteningGeoKey", 0) or 0)
    if a > 0 and rf > 0:
        return f"+proj=utm +zone={zone}{' +south' if south else ''} +a={a!r} +rf={rf!r} +units=m +no_defs"
    return None


def read_geotiff_georef(path: str | Path) -> RasterGeoref | None:
    """The georeference of a GeoTIFF, or None when it has none: rasterio's CRS and transform when the ``geo`` extra
    is installed, else (the core alone) the tiepoint, pixel scale and CRS decoded from its GeoKeys."""
    from .raster import rasterio_available

    if rasterio_available():
        return _rasterio_georef(path)
    return _geokeys_georef(path)


def _geokeys_georef(path: str | Path) -> RasterGeoref | None:
    """A GeoTIFF's georeference from its own tags (tifffile), for the core without rasterio; None when unknown."""
    import logging

    import tifffile

    logging.getLogger("tifffile").setLevel(logging.ERROR)
    try:
        with tifffile.TiffFile(path) as tif:
            meta = tif.geotiff_metadata
    except Exception:  # not a TIFF, or no GeoTIFF tags: no georeference
        return None
    if not meta or "ModelTiepoint" not in meta or "ModelPixelScale" not in meta:
        return None
    tie = [float(v) for v in meta["ModelTiepoint"]]
    scale = [float(v) for v in meta["ModelPixelScale"]]
    if len(tie) < 6 or len(scale) < 2 or scale[0] <= 0 or scale[1] <= 0:
        return None
    crs = _crs_of_geokeys(meta)
    if crs is None:  # GeoKeys this decoder does not know (geographic files, other projections): needs rasterio
        return None
    point = int(meta.get("GTRasterTypeGeoKey", 1) or 1) == 2  # RasterPixelIsPoint
    return RasterGeoref(crs, (tie[0], tie[1], tie[3], tie[4]), (scale[0], scale[1]), point)


def _rasterio_georef(path: str | Path) -> RasterGeoref | None:
    """A north-up raster's georeference as rasterio reads its CRS and transform; None without rasterio or a CRS."""
    from .raster import raster_info, rasterio_available

    if not rasterio_available():
        return None
    try:
        info = raster_info(path)
    except UavplanError:
        return None
    a, b, c, d, e, f = info.transform
    if info.crs_text is None or b != 0.0 or d != 0.0 or a <= 0 or e >= 0:
        return None
    return RasterGeoref(info.crs_text, (0.0, 0.0, c, f), (a, -e))


class Georef(Protocol):
    """Map (x, y, absolute altitude) <-> (latitude, longitude, altitude AMSL), vectorised."""

    def to_geodetic(self, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Latitude, longitude (degrees, WGS 84) and altitude AMSL (m) of map points."""
        ...

    def from_geodetic(
        self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Map x, y and absolute altitude of geodetic points."""
        ...

    def describe(self) -> str:
        """One line for the user: which georeference this is."""
        ...


@dataclass(frozen=True)
class CrsGeoref:
    """Through the DEM's projected CRS (pyproj); DEM heights are taken as AMSL."""

    raster: RasterGeoref
    grid: MapGrid = MapGrid()

    def _transformer(self, inverse: bool) -> Any:
        src, dst = (WGS84, self.raster.crs) if inverse else (self.raster.crs, WGS84)
        return _transformer(src, dst)

    def to_geodetic(self, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Latitude, longitude (WGS 84) and AMSL altitude of map points."""
        east, north = self.raster.model(*self.grid.cell(x, y))
        lon, lat = self._transformer(False).transform(east, north)
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64), np.asarray(z, dtype=np.float64)

    def from_geodetic(
        self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Map x, y and absolute altitude of geodetic points."""
        east, north = self._transformer(True).transform(np.asarray(lon, np.float64), np.asarray(lat, np.float64))
        x, y = self.grid.map(*self.raster.cell(east, north))
        return x, y, np.asarray(alt, dtype=np.float64)

    def describe(self) -> str:
        """Which CRS."""
        return f"the DEM's CRS {self.raster.crs}"


@dataclass(frozen=True)
class EnuGeoref:
    """A local east-north-up plane at a user-given origin (pymap3d): the map's origin corner is at (lat, lon).

    ``alt`` is the AMSL altitude of the map's height 0 (0 for a DEM in metres AMSL); AMSL = alt + z.
    """

    lat: float
    lon: float
    alt: float
    cell_size_m: float
    grid: MapGrid = MapGrid()

    def _en(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        col, row = self.grid.cell(x, y)
        # The origin corner is the outer corner of cell (0, 0); rows run south.
        return (col + 0.5) * self.cell_size_m, -(row + 0.5) * self.cell_size_m

    def to_geodetic(self, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Latitude, longitude and AMSL altitude of map points (heights straight, not through the plane's up)."""
        pm = pymap3d_module()
        east, north = self._en(x, y)
        lat, lon, _ = pm.enu2geodetic(east, north, np.zeros_like(east), self.lat, self.lon, 0.0)
        return np.asarray(lat, np.float64), np.asarray(lon, np.float64), self.alt + np.asarray(z, dtype=np.float64)

    def from_geodetic(
        self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Map x, y and absolute altitude of geodetic points on the plane."""
        pm = pymap3d_module()
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        east, north, _ = pm.geodetic2enu(lat, lon, np.zeros_like(lat), self.lat, self.lon, 0.0)
        # The plane rises above the ellipsoid away from the origin: look the point up at the plane's height.
        for _ in range(2):
            _, _, h = pm.enu2geodetic(east, north, np.zeros_like(lat), self.lat, self.lon, 0.0)
            east, north, _ = pm.geodetic2enu(lat, lon, h, self.lat, self.lon, 0.0)
        col = np.asarray(east, dtype=np.float64) / self.cell_size_m - 0.5
        row = -np.asarray(north, dtype=np.float64) / self.cell_size_m - 0.5
        x, y = self.grid.map(col, row)
        return x, y, np.asarray(alt, dtype=np.float64) - self.alt

    def describe(self) -> str:
        """Which origin."""
        return f"a local east-north-up plane at origin ({self.lat:.7f}, {self.lon:.7f}, {self.alt:g} m AMSL)"


@functools.cache
def _transformer(src: str, dst: str) -> Any:
    """A pyproj transformer, built once per pair (building one takes about 0.1 s)."""
    try:
        from pyproj import Transformer
    except ImportError:
        raise GeoreferenceError(f"georeferencing through the DEM's CRS needs pyproj ({EXTRA_HINT})") from None
    return Transformer.from_crs(src, dst, always_xy=True)


def pymap3d_module() -> Any:
    try:
        import pymap3d
    except ImportError:
        raise GeoreferenceError(f"georeferencing needs pymap3d ({EXTRA_HINT})") from None
    return pymap3d


def parse_origin(text: str) -> tuple[float, float, float]:
    """``LAT,LON,ALT`` (degrees, degrees, metres AMSL) as three checked numbers."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise GeoreferenceError(f"--origin expects LAT,LON,ALT (three comma-separated numbers), got '{text}'")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise GeoreferenceError(f"--origin expects LAT,LON,ALT (three numbers), got '{text}'") from None
    return check_origin(values, "--origin")


def check_origin(values: Sequence[float], what: str) -> tuple[float, float, float]:
    """Latitude in [-90, 90], longitude in [-180, 180], a finite altitude; else :class:`GeoreferenceError`."""
    lat, lon, alt = (float(v) for v in values)
    if not all(math.isfinite(v) for v in (lat, lon, alt)):
        raise GeoreferenceError(f"{what}: latitude, longitude and altitude must be finite numbers")
    if not -90.0 <= lat <= 90.0:
        raise GeoreferenceError(f"{what}: latitude must be in [-90, 90], got {lat:g}")
    if not -180.0 <= lon <= 180.0:
        raise GeoreferenceError(f"{what}: longitude must be in [-180, 180], got {lon:g}")
    return lat, lon, alt


_SYNTHETIC = re.compile(r"^synthetic\(seed=(\d+), (\d+)x(\d+)\)$")


def terrain_record(terrain: Terrain, origin: Sequence[float] | None = None) -> dict[str, Any]:
    """What result.json keeps so that a plan can be exported and viewed later: the DEM and its georeference.

    ``dem`` is the DEM file's absolute path (or ``synthetic`` its parameters), ``elevation_sha256``
    proves the reloaded DEM is the one planned on, ``raster`` is the GeoTIFF's georeference and
    ``origin`` the scenario's own (TOML ``[terrain] origin``).
    """
    record: dict[str, Any] = {"dem": None, "synthetic": None}
    match = _SYNTHETIC.match(terrain.source)
    if match:
        seed, width, height = (int(g) for g in match.groups())
        record["synthetic"] = {"seed": seed, "width": width, "height": height}
    elif Path(terrain.source).is_file():
        record["dem"] = str(Path(terrain.source).resolve())
    record["elevation_sha256"] = elevation_sha256(terrain)
    record["cell_size_m"] = terrain.cell_size_m
    grid = map_grid(terrain)
    record["map_grid"] = {"cells_per_unit": grid.cells_per_unit, "first_centre": grid.first_centre}
    crop = terrain.crop
    if crop is not None:
        raster: RasterGeoref | None = crop_georef(crop)
    else:
        is_tiff = bool(record["dem"]) and terrain.source.lower().endswith((".tif", ".tiff"))
        raster = read_geotiff_georef(terrain.source) if is_tiff else None
    record["raster"] = raster.to_dict() if raster else None
    record["origin"] = list(origin) if origin is not None else None
    # How to cut the same map from the file again (export, view and fly check elevation_sha256 against it).
    record["crop"] = crop.to_dict() if crop is not None else None
    datum = crop.vertical_datum if crop is not None else None
    record["vertical_datum"] = datum.to_dict() if datum is not None else None
    return record


def crop_georef(crop: RasterCrop) -> RasterGeoref:
    """The georeference of a map cut from a raster: its CRS, the north-west corner as tiepoint, square cells."""
    east, north = crop.north_west
    size = crop.cell_size_m
    return RasterGeoref(crop.crs, (0.0, 0.0, east, north), (size, size))


def elevation_sha256(terrain: Terrain) -> str:
    """SHA-256 of a DEM's cells (float64, row-major): proves a reloaded DEM is the one planned on."""
    return hashlib.sha256(terrain.elevation.tobytes()).hexdigest()


def georef_from_record(record: Mapping[str, Any], origin: Sequence[float] | None = None) -> Georef:
    """The georeference to export with: ``origin`` (--origin) first, then the scenario's origin, then the DEM's CRS."""
    grid_d = record.get("map_grid") or {}
    grid = MapGrid(float(grid_d.get("cells_per_unit", 1.0)), float(grid_d.get("first_centre", 1.0)))
    chosen = origin if origin is not None else record.get("origin")
    if chosen is not None:
        lat, lon, alt = check_origin(chosen, "origin")
        raster = record.get("raster")
        cell = record.get("cell_size_m") or (float(raster["pixel_scale"][0]) if raster else 1.0)
        return EnuGeoref(lat, lon, alt, float(cell), grid)
    if record.get("raster"):
        return CrsGeoref(RasterGeoref.from_dict(record["raster"]), grid)
    raise GeoreferenceError(
        "the map has no georeference (no GeoTIFF CRS, no [terrain] origin); pass --origin LAT,LON,ALT"
    )


def terrain_georef(terrain: Terrain, origin: Sequence[float] | None = None) -> Georef:
    """The georeference of a map at planning time (readers of geographic sources use it to reach map x, y)."""
    return georef_from_record(terrain_record(terrain, origin), origin)


__all__ = [
    "CrsGeoref",
    "EnuGeoref",
    "Georef",
    "MapGrid",
    "RasterGeoref",
    "check_origin",
    "crop_georef",
    "elevation_sha256",
    "georef_from_record",
    "map_grid",
    "parse_origin",
    "pymap3d_module",
    "read_geotiff_georef",
    "terrain_georef",
    "terrain_record",
]
