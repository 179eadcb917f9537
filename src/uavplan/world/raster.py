"""Any GeoTIFF, Cloud-Optimised GeoTIFF or VRT read with rasterio (the ``geo`` extra): a metric map in the file's
own metres, or a geographic file reprojected to UTM, cropped to the mission.

The map of a raster read here is always metric: x east, y south, metres from the crop's north-west corner, one
square cell per pixel of the (possibly reprojected) grid. :class:`RasterCrop` records how the crop was made, so that
``export``, ``view`` and ``fly`` rebuild the very same array (``elevation_sha256``) from the file.

Cropping rule: the box of the mission's points (start, goal) in the map's CRS, grown on every side by
``max(500 m, 20 % of the start-goal distance)``, clipped to the file; only that window of the file is read.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import GeoreferenceError, OffMapError, TerrainError, UavplanError
from ..files import require_input_file
from ..limits import check_dem_cells

if TYPE_CHECKING:
    from .terrain import Terrain

FloatArray = NDArray[np.float64]

GEO_HINT = "pip install 'uavplan[geo]'"
#: The crop's margin around the mission's box: at least this many metres ...
CROP_MARGIN_MIN_M = 500.0
#: ... and at least this fraction of the start-goal distance.
CROP_MARGIN_FRACTION = 0.2
#: Suffixes read through rasterio (GDAL) rather than tifffile.
RASTER_SUFFIXES = (".tif", ".tiff", ".vrt")

DatumKind = Literal["geoid", "ellipsoid"]


def rasterio_module() -> Any:
    """rasterio, or :class:`TerrainError` naming the extra that brings it."""
    try:
        import rasterio
    except ImportError:
        raise TerrainError(f"reading this DEM through its CRS needs rasterio ({GEO_HINT})") from None
    # affine >= 3 warns on rasterio's own `transform * (x, y)`; the user can do nothing about it, and the CLI
    # would print it as a warning line on every plan.
    warnings.filterwarnings("ignore", category=PendingDeprecationWarning, module=r"rasterio(\.|$)")
    return rasterio


def rasterio_available() -> bool:
    """True when the ``geo`` extra's rasterio can be imported."""
    try:
        import rasterio  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class VerticalDatum:
    """What the DEM's heights are measured from: a geoid (mean sea level, AMSL) or the ellipsoid.

    ``stated_by`` says where it comes from: ``file`` (the raster's compound or 3-D CRS), ``scenario``
    (``[terrain] vertical_datum``) or ``default`` (the file states none: heights are taken as AMSL, as
    SRTM (EGM96) and Copernicus GLO-30 (EGM2008) give them).
    """

    name: str
    kind: DatumKind = "geoid"
    stated_by: Literal["file", "scenario", "default"] = "default"

    @property
    def is_amsl(self) -> bool:
        """True when the heights are above mean sea level (a geoid), so that they export as AMSL."""
        return self.kind == "geoid"

    def to_dict(self) -> dict[str, Any]:
        """JSON form (result.json ``terrain_record.vertical_datum``)."""
        return {"name": self.name, "kind": self.kind, "stated_by": self.stated_by}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VerticalDatum:
        """The inverse of :meth:`to_dict`."""
        kind: DatumKind = "ellipsoid" if d.get("kind") == "ellipsoid" else "geoid"
        stated = d.get("stated_by")
        return cls(str(d["name"]), kind, stated if stated in ("file", "scenario") else "default")


DEFAULT_DATUM = VerticalDatum("mean sea level (not stated by the file; heights taken as AMSL)")
_NAMED_DATUMS = {
    "amsl": DEFAULT_DATUM.name,
    "msl": DEFAULT_DATUM.name,
    "egm96": "EGM96 height",
    "egm2008": "EGM2008 height",
    "navd88": "NAVD88 height",
}
_ELLIPSOID_NAMES = ("ellipsoid", "wgs84", "wgs 84", "ellipsoidal")


def parse_vertical_datum(text: str) -> VerticalDatum:
    """``[terrain] vertical_datum``: ``amsl``/``egm96``/``egm2008``/``navd88``, ``ellipsoid`` or an EPSG code."""
    key = str(text).strip()
    low = key.lower().replace("-", "").replace("_", "")
    if low in _NAMED_DATUMS:
        return VerticalDatum(_NAMED_DATUMS[low], "geoid", "scenario")
    if low in _ELLIPSOID_NAMES:
        return VerticalDatum("WGS 84 ellipsoid", "ellipsoid", "scenario")
    if low.startswith("epsg:"):
        crs = _pyproj_crs(key, "terrain.vertical_datum")
        if crs.is_vertical:
            return VerticalDatum(crs.name, "geoid", "scenario")
        if crs.is_geographic and len(crs.axis_info) == 3:
            return VerticalDatum(f"{crs.name} ellipsoid", "ellipsoid", "scenario")
        raise TerrainError(f"terrain.vertical_datum: {key} is neither a vertical CRS nor a 3-D geographic CRS")
    raise TerrainError(
        f"terrain.vertical_datum: unknown datum '{key}' (expected amsl, egm96, egm2008, navd88, ellipsoid "
        "or an EPSG code)"
    )


def _pyproj_crs(text: str, what: str) -> Any:
    """A pyproj CRS from user text, or :class:`GeoreferenceError` naming ``what``."""
    try:
        from pyproj import CRS
        from pyproj.exceptions import CRSError
    except ImportError:
        raise GeoreferenceError(f"{what} needs pyproj ({GEO_HINT})") from None
    try:
        return CRS.from_user_input(text)
    except CRSError:
        raise GeoreferenceError(f"{what}: unknown CRS '{text}'") from None


def _datum_of_file(crs_wkt: str | None) -> VerticalDatum | None:
    """The vertical datum a raster's CRS states (compound CRS with a vertical part, or 3-D geographic), if any."""
    if not crs_wkt:
        return None
    from pyproj import CRS

    crs = CRS.from_wkt(crs_wkt)
    if crs.is_compound:
        for sub in crs.sub_crs_list:
            if sub.is_vertical:
                return VerticalDatum(sub.name, "geoid", "file")
    if crs.is_geographic and len(crs.axis_info) == 3:
        return VerticalDatum(f"{crs.name} ellipsoid", "ellipsoid", "file")
    return None


@dataclass(frozen=True)
class RasterCrop:
    """How a map was cut from a raster file: enough to rebuild the identical array.

    ``window`` (column, row, width, height) is the block of the file read; ``crs``, ``transform`` (the affine
    a, b, c, d, e, f of the map's grid, north-up square cells) and ``shape`` (rows, columns) the map's grid;
    ``warped`` whether the block was reprojected onto it (bilinear) rather than used as is.
    """

    path: str
    window: tuple[int, int, int, int]
    crs: str
    transform: tuple[float, float, float, float, float, float]
    shape: tuple[int, int]
    warped: bool
    fill_nodata: bool
    vertical_datum: VerticalDatum = DEFAULT_DATUM

    @property
    def cell_size_m(self) -> float:
        """The map's cell size (metres)."""
        return float(self.transform[0])

    @property
    def north_west(self) -> tuple[float, float]:
        """(easting, northing) of the map's origin corner in :attr:`crs`."""
        return float(self.transform[2]), float(self.transform[5])

    def to_dict(self) -> dict[str, Any]:
        """JSON form (result.json ``terrain_record.crop``); floats keep all their digits."""
        return {
            "path": self.path,
            "window": list(self.window),
            "crs": self.crs,
            "transform": [float(v) for v in self.transform],
            "shape": list(self.shape),
            "warped": self.warped,
            "fill_nodata": self.fill_nodata,
            "vertical_datum": self.vertical_datum.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RasterCrop:
        """The inverse of :meth:`to_dict`."""
        w = [int(v) for v in d["window"]]
        t = [float(v) for v in d["transform"]]
        s = [int(v) for v in d["shape"]]
        datum = d.get("vertical_datum")
        return cls(
            str(d["path"]),
            (w[0], w[1], w[2], w[3]),
            str(d["crs"]),
            (t[0], t[1], t[2], t[3], t[4], t[5]),
            (s[0], s[1]),
            bool(d["warped"]),
            bool(d.get("fill_nodata", False)),
            VerticalDatum.from_dict(datum) if datum else DEFAULT_DATUM,
        )


@dataclass(frozen=True)
class RasterInfo:
    """What a raster file says about itself: size, CRS (WKT, or None), transform, no-data, stated vertical datum."""

    path: Path
    width: int
    height: int
    crs_wkt: str | None
    crs_text: str | None  # the horizontal CRS: "EPSG:n" when it has an EPSG code, else its WKT
    is_geographic: bool
    transform: tuple[float, float, float, float, float, float]
    nodata: float | None
    datum: VerticalDatum | None

    @property
    def north_up_square(self) -> bool:
        """True when the pixels are square, north-up and unrotated (the map's grid can be the file's own)."""
        a, b, _, d, e, _ = self.transform
        return b == 0.0 and d == 0.0 and a > 0 and e < 0 and math.isclose(a, -e, rel_tol=1e-9)


def _rasterio_env() -> tuple[Any, Any]:
    """An Env in which GDAL reports a GeoTIFF's vertical CRS (it drops it by default), and rasterio."""
    rasterio = rasterio_module()
    return rasterio.Env(GTIFF_REPORT_COMPD_CS=True), rasterio


def _horizontal_crs(wkt: str) -> tuple[str, bool]:
    """The horizontal CRS of a raster ("EPSG:n" where it has a code, else WKT) and whether it is geographic."""
    from pyproj import CRS

    crs = CRS.from_wkt(wkt)
    if crs.is_compound:
        crs = next((sub for sub in crs.sub_crs_list if not sub.is_vertical), crs.sub_crs_list[0])
    epsg = crs.to_epsg()
    return (f"EPSG:{epsg}" if epsg else crs.to_wkt()), bool(crs.is_geographic)


def raster_info(path: str | os.PathLike[str]) -> RasterInfo:
    """Read a raster's header (no cells): size, CRS, transform, no-data."""
    # Absolute: result.json's crop is reloaded from wherever export, view or fly run.
    p = require_input_file(path, "DEM file", TerrainError).resolve()
    env, rasterio = _rasterio_env()
    if p.suffix.lower() in (".npy", ".npz"):
        raise GeoreferenceError(f"DEM {p} is an array file with no CRS: give a GeoTIFF, COG or VRT for lat/lon")
    try:
        with env, rasterio.open(p) as src:
            wkt = src.crs.to_wkt() if src.crs else None
            text, geographic = _horizontal_crs(wkt) if wkt else (None, False)
            t = src.transform
            return RasterInfo(
                path=p,
                width=int(src.width),
                height=int(src.height),
                crs_wkt=wkt,
                crs_text=text,
                is_geographic=geographic,
                transform=(float(t.a), float(t.b), float(t.c), float(t.d), float(t.e), float(t.f)),
                nodata=None if src.nodata is None else float(src.nodata),
                datum=_datum_of_file(wkt),
            )
    except UavplanError:
        raise
    except Exception as exc:  # any GDAL failure is a one-line user error
        raise TerrainError(f"DEM {p} is unreadable: {type(exc).__name__}: {exc}".splitlines()[0]) from exc


def utm_crs(lat: float, lon: float) -> str:
    """The WGS 84 UTM zone of a point: the 6° zones, with the grid's exceptions (south-west Norway is in zone 32,
    Svalbard in 31, 33, 35 and 37)."""
    zone = min(60, math.floor((lon + 180.0) / 6.0) + 1)
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    elif 72.0 <= lat < 84.0 and 0.0 <= lon < 42.0:
        zone = 31 if lon < 9.0 else 33 if lon < 21.0 else 35 if lon < 33.0 else 37
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def crop_margin(points_xy: FloatArray) -> float:
    """The crop's margin (metres) around the mission's box: max(500 m, 20 % of the start-goal distance)."""
    span = float(np.hypot(*(points_xy[-1] - points_xy[0]))) if len(points_xy) >= 2 else 0.0
    return max(CROP_MARGIN_MIN_M, CROP_MARGIN_FRACTION * span)


def _transform_points(src: str, dst: str, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    from .georef import _transformer

    tx, ty = _transformer(src, dst).transform(np.asarray(x, np.float64), np.asarray(y, np.float64))
    return np.asarray(tx, np.float64), np.asarray(ty, np.float64)


def plan_crop(
    path: str | os.PathLike[str],
    lonlat: Sequence[tuple[float, float]] | None = None,
    *,
    crs: str | None = None,
    fill_nodata: bool = False,
    vertical_datum: VerticalDatum | None = None,
    margin_m: float | None = None,
) -> RasterCrop:
    """Decide the map of a raster: its CRS, grid and the window of the file to read (no cells read).

    ``lonlat`` (longitude, latitude pairs, WGS 84) are the mission's points the map must hold; without them the
    whole file is the map. ``crs`` chooses the map's CRS (metres); the default is the file's own when it is
    projected, else the UTM zone of the mission's centre. ``margin_m`` overrides :func:`crop_margin`.
    """
    info = raster_info(path)
    if info.crs_wkt is None:
        if lonlat is not None or crs is not None:
            raise GeoreferenceError(f"DEM {info.path} has no CRS: it cannot place a start or goal given in lat/lon")
        raise GeoreferenceError(f"DEM {info.path} has no CRS: give the map units with [terrain] cell_size")
    datum = vertical_datum or info.datum or DEFAULT_DATUM
    file_crs = info.crs_text or info.crs_wkt
    if crs is not None:
        target = _pyproj_crs(crs, "the map CRS ([terrain] crs, --crs)")
        if not target.is_projected:
            raise GeoreferenceError(f"the map CRS {crs} is not a projected CRS in metres (the map needs metres)")
        map_crs = target.to_string() if target.to_epsg() is None else f"EPSG:{target.to_epsg()}"
    elif info.is_geographic:
        if lonlat is not None:
            lons, lats = np.asarray([p[0] for p in lonlat]), np.asarray([p[1] for p in lonlat])
            centre = (float(lats.mean()), float(lons.mean()))
        else:
            cx, cy = _pixel_to_crs(info, info.width / 2.0, info.height / 2.0)
            clon, clat = _transform_points(file_crs, "EPSG:4326", np.array([cx]), np.array([cy]))
            centre = (float(clat[0]), float(clon[0]))
        map_crs = utm_crs(*centre)
    else:
        map_crs = file_crs
    if not info.is_geographic:
        unit = _pyproj_crs(file_crs, f"DEM {info.path}").axis_info[0].unit_name
        if unit not in ("metre", "meter"):
            raise GeoreferenceError(f"DEM {info.path}: its CRS is in {unit}, not metres; give [terrain] crs")
    if lonlat is not None:
        _check_points_on_file(info, file_crs, lonlat)
    own_grid = map_crs == file_crs and info.north_up_square and not info.is_geographic
    if own_grid:
        return _crop_own_grid(info, map_crs, lonlat, fill_nodata, datum, margin_m)
    return _crop_warped(info, file_crs, map_crs, lonlat, fill_nodata, datum, margin_m)


def _pixel_to_crs(info: RasterInfo, col: float | FloatArray, row: float | FloatArray) -> tuple[Any, Any]:
    a, b, c, d, e, f = info.transform
    return a * col + b * row + c, d * col + e * row + f


def _mission_box(
    lonlat: Sequence[tuple[float, float]], map_crs: str, margin_m: float | None
) -> tuple[float, float, float, float]:
    """(west, south, east, north) of the mission's points in the map's CRS, grown by the crop margin."""
    lons = np.asarray([p[0] for p in lonlat], np.float64)
    lats = np.asarray([p[1] for p in lonlat], np.float64)
    ex, ny = _transform_points("EPSG:4326", map_crs, lons, lats)
    if not (np.all(np.isfinite(ex)) and np.all(np.isfinite(ny))):
        raise GeoreferenceError(f"a mission point cannot be projected into the map's CRS {map_crs}")
    m = crop_margin(np.stack([ex, ny], axis=1)) if margin_m is None else float(margin_m)
    return float(ex.min()) - m, float(ny.min()) - m, float(ex.max()) + m, float(ny.max()) + m


def _crop_own_grid(
    info: RasterInfo,
    map_crs: str,
    lonlat: Sequence[tuple[float, float]] | None,
    fill_nodata: bool,
    datum: VerticalDatum,
    margin_m: float | None,
) -> RasterCrop:
    """A projected, north-up file: the map is a window of the file's own pixels."""
    a, _, c, _, e, f = info.transform
    col0, row0, col1, row1 = 0, 0, info.width, info.height
    if lonlat is not None:
        west, south, east, north = _mission_box(lonlat, map_crs, margin_m)
        col0 = max(col0, math.floor((west - c) / a))
        col1 = min(col1, math.ceil((east - c) / a))
        row0 = max(row0, math.floor((north - f) / e))
        row1 = min(row1, math.ceil((south - f) / e))
    if col1 - col0 < 2 or row1 - row0 < 2:
        raise OffMapError(f"the mission lies off the DEM {info.path}")
    transform = (a, 0.0, c + col0 * a, 0.0, e, f + row0 * e)
    window = (col0, row0, col1 - col0, row1 - row0)
    shape = (row1 - row0, col1 - col0)
    return RasterCrop(str(info.path), window, map_crs, transform, shape, False, fill_nodata, datum)


def _native_resolution_m(info: RasterInfo, file_crs: str, map_crs: str) -> float:
    """About the file's pixel size in the map's metres at the file's centre: the geometric mean of one pixel's
    east and north extents there, rounded to a millimetre (one square cell keeps the cell count)."""
    cx, cy = info.width / 2.0, info.height / 2.0
    cols = np.array([cx, cx + 1.0, cx])
    rows = np.array([cy, cy, cy + 1.0])
    xs, ys = _pixel_to_crs(info, cols, rows)
    ex, ny = _transform_points(file_crs, map_crs, xs, ys)
    dx = math.hypot(ex[1] - ex[0], ny[1] - ny[0])
    dy = math.hypot(ex[2] - ex[0], ny[2] - ny[0])
    res = round(math.sqrt(dx * dy), 3)
    if not (math.isfinite(res) and res > 0):
        raise GeoreferenceError(f"DEM {info.path}: its pixels have no size in {map_crs}")
    return res


def _inner_box(
    info: RasterInfo, file_crs: str, map_crs: str, inset: float, samples: int = 101
) -> tuple[float, float, float, float]:
    """(west, south, east, north) of a box in the map's CRS inside the file's footprint (its edges sampled and
    projected; the footprint of a lat/lon tile is a curved quadrilateral there), shrunk by ``inset``."""
    t = np.linspace(0.0, 1.0, samples)
    w, h = float(info.width), float(info.height)
    edges = {
        "west": (np.zeros_like(t), t * h),
        "east": (np.full_like(t, w), t * h),
        "north": (t * w, np.zeros_like(t)),
        "south": (t * w, np.full_like(t, h)),
    }
    xy = {k: _transform_points(file_crs, map_crs, *_pixel_to_crs(info, c, r)) for k, (c, r) in edges.items()}
    if not all(np.all(np.isfinite(v)) for pair in xy.values() for v in pair):
        raise GeoreferenceError(f"DEM {info.path}: its extent cannot be projected into {map_crs}")
    # A north-up file maps its west pixel edge to the west (rotated files: whichever side is which).
    west_x, east_x = xy["west"][0], xy["east"][0]
    north_y, south_y = xy["north"][1], xy["south"][1]
    if west_x.mean() > east_x.mean():
        west_x, east_x = east_x, west_x
    if north_y.mean() < south_y.mean():
        north_y, south_y = south_y, north_y
    box = (float(west_x.max()) + inset, float(south_y.max()) + inset)
    return box[0], box[1], float(east_x.min()) - inset, float(north_y.min()) - inset


def _check_points_on_file(info: RasterInfo, file_crs: str, lonlat: Sequence[tuple[float, float]]) -> None:
    """:class:`OffMapError` naming the first mission point that lies off the file's pixels."""
    lons = np.asarray([p[0] for p in lonlat], np.float64)
    lats = np.asarray([p[1] for p in lonlat], np.float64)
    xs, ys = _transform_points("EPSG:4326", file_crs, lons, lats)
    a, b, c, d, e, f = info.transform
    det = a * e - b * d
    cols = (e * (xs - c) - b * (ys - f)) / det
    rows = (a * (ys - f) - d * (xs - c)) / det
    off = ~(np.isfinite(cols) & np.isfinite(rows) & (cols >= 0) & (cols <= info.width))
    off |= ~((rows >= 0) & (rows <= info.height))
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise OffMapError(f"mission point ({lats[k]:g}, {lons[k]:g}) is off the DEM {info.path}")


def _crop_warped(
    info: RasterInfo,
    file_crs: str,
    map_crs: str,
    lonlat: Sequence[tuple[float, float]] | None,
    fill_nodata: bool,
    datum: VerticalDatum,
    margin_m: float | None,
) -> RasterCrop:
    """A geographic (or rotated, or other-CRS) file: the map is a north-up grid in ``map_crs``, reprojected."""
    rasterio = rasterio_module()
    from rasterio.warp import transform_bounds

    res = _native_resolution_m(info, file_crs, map_crs)
    # Inside the file's footprint by two cells, so that no cell of the map (snapped below) lacks data.
    west, south, east, north = _inner_box(info, file_crs, map_crs, 2.0 * res)
    if lonlat is not None:
        mw, ms, me, mn = _mission_box(lonlat, map_crs, margin_m)
        west, south, east, north = max(west, mw), max(south, ms), min(east, me), min(north, mn)
    # The grid snapped to whole cells of the map's CRS, so that a crop's corners are round numbers.
    west, north = math.floor(west / res) * res, math.ceil(north / res) * res
    width, height = math.ceil((east - west) / res), math.ceil((north - south) / res)
    if width < 2 or height < 2:
        raise OffMapError(f"the mission lies off the DEM {info.path}")
    check_dem_cells(height, width, str(info.path))
    transform = (res, 0.0, west, 0.0, -res, north)
    # The block of the file that covers the map, with two pixels more for the bilinear kernel.
    sw, ss, se, sn = transform_bounds(map_crs, file_crs, west, north - height * res, west + width * res, north, 21)
    src_t = rasterio.Affine(*info.transform)
    cols, rows = [], []
    for x, y in ((sw, ss), (sw, sn), (se, ss), (se, sn)):
        col, row = ~src_t @ (x, y)
        cols.append(col)
        rows.append(row)
    col0 = max(0, math.floor(min(cols)) - 2)
    row0 = max(0, math.floor(min(rows)) - 2)
    col1 = min(info.width, math.ceil(max(cols)) + 2)
    row1 = min(info.height, math.ceil(max(rows)) + 2)
    if col1 - col0 < 2 or row1 - row0 < 2:
        raise OffMapError(f"the mission lies off the DEM {info.path}")
    window = (col0, row0, col1 - col0, row1 - row0)
    return RasterCrop(str(info.path), window, map_crs, transform, (height, width), True, fill_nodata, datum)


def read_crop(crop: RasterCrop) -> tuple[FloatArray, float | None]:
    """The map's cells of a crop (float64, NaN where the file has no data) and the file's no-data value."""
    from .terrain import _check_nodata

    p = require_input_file(crop.path, "DEM file", TerrainError)
    check_dem_cells(crop.shape[0], crop.shape[1], str(p))  # before a damaged record allocates a huge map
    env, rasterio = _rasterio_env()
    col0, row0, w, h = crop.window
    try:
        with env, rasterio.open(p) as src:
            from rasterio.windows import Window

            window = Window(col0, row0, w, h)
            block = src.read(1, window=window, masked=True)
            nodata = None if src.nodata is None else float(src.nodata)
            data = np.ma.filled(block.astype(np.float64), np.nan)
            if crop.warped:
                from rasterio.warp import Resampling, reproject

                out = np.full(crop.shape, np.nan, dtype=np.float64)
                reproject(
                    source=data,
                    destination=out,
                    src_transform=src.window_transform(window),
                    src_crs=src.crs,
                    src_nodata=np.nan,
                    dst_transform=rasterio.Affine(*crop.transform),
                    dst_crs=crop.crs,
                    dst_nodata=np.nan,
                    resampling=Resampling.bilinear,
                )
                data = out
    except UavplanError:
        raise
    except Exception as exc:  # any GDAL failure is a one-line user error
        raise TerrainError(f"DEM {p} is unreadable: {type(exc).__name__}: {exc}".splitlines()[0]) from exc
    if data.shape != crop.shape:
        raise TerrainError(f"DEM {p}: the crop read {data.shape} cells, not the {crop.shape} recorded")
    bad = ~np.isfinite(data)
    if bad.any() and not crop.fill_nodata:
        # Named in the crop's metres (the generic message counts cells of a map in cell units).
        row, col = (int(v) for v in np.argwhere(bad)[0])
        x, y = (col + 0.5) * crop.cell_size_m, (row + 0.5) * crop.cell_size_m
        raise TerrainError(
            f"DEM {p}: {int(bad.sum())} no-data cell(s) in the mission's crop, the first at map "
            f"({x:.1f}, {y:.1f}) m; fill them from the nearest valid cell with [terrain] fill_nodata = true "
            "(--fill-nodata)"
        )
    return _check_nodata(data, None, str(p), crop.fill_nodata), nodata


def load_crop(crop: RasterCrop) -> Terrain:
    """The metric :class:`~uavplan.world.terrain.Terrain` of a crop, carrying it (its georeference)."""
    from .terrain import Terrain

    elev, _ = read_crop(crop)
    return Terrain(elev, source=crop.path, cell_size_m=crop.cell_size_m, metric=True, crop=crop)


def load_raster(
    path: str | os.PathLike[str],
    lonlat: Sequence[tuple[float, float]] | None = None,
    *,
    crs: str | None = None,
    fill_nodata: bool = False,
    vertical_datum: VerticalDatum | None = None,
    margin_m: float | None = None,
) -> Terrain:
    """A raster read as a metric map cropped to the mission's points (see :func:`plan_crop`)."""
    return load_crop(
        plan_crop(path, lonlat, crs=crs, fill_nodata=fill_nodata, vertical_datum=vertical_datum, margin_m=margin_m)
    )


__all__ = [
    "CROP_MARGIN_FRACTION",
    "CROP_MARGIN_MIN_M",
    "DEFAULT_DATUM",
    "RasterCrop",
    "RasterInfo",
    "VerticalDatum",
    "crop_margin",
    "load_crop",
    "load_raster",
    "parse_vertical_datum",
    "plan_crop",
    "raster_info",
    "rasterio_available",
    "read_crop",
    "utm_crs",
]
