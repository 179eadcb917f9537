"""Digital elevation models: loading (GeoTIFF, .npy, .npz), synthetic hills, and height look-up."""

from __future__ import annotations

import hashlib
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DataNotFoundError, OffMapError, TerrainError, UavplanError
from ..files import require_input_file
from ..limits import check_dem_cells

PAPER_DEM_NAME = "ChrismasTerrain.tif"
PAPER_DEM_SHA256 = "481f16efbea8270a6d609ad5dc147063e8acbd88482ea0bc36d99b1e99bda197"
DATA_DIR_ENV = "UAVPLAN_DATA_DIR"

if TYPE_CHECKING:
    from .raster import RasterCrop

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Terrain:
    """A DEM and its map coordinates; elevations are in metres.

    Two conventions for map x, y (x indexes columns, y rows):

    - cell units (``metric = False``, the paper's): one map unit is one cell, x in [1, width], and the
      point x lies in column round(x) (MATLAB ``round``), so cell centres sit on the integers;
    - metres (``metric = True``): x in [0, width · cell_size_m] is metres from the map's origin corner
      (the outer corner of the first row and column), and column ⌊x / cell_size_m⌋ holds it.
    """

    elevation: FloatArray
    source: str = "array"
    cell_size_m: float | None = None
    metric: bool = False
    #: The raster window and grid this map was cut from (world.raster): its georeference, and how to rebuild it.
    crop: RasterCrop | None = None
    _max: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        elev = np.ascontiguousarray(self.elevation, dtype=np.float64)
        if elev.ndim != 2 or min(elev.shape) < 2:
            raise TerrainError(f"DEM {self.source}: expected a 2-D array of at least 2x2 cells, got shape {elev.shape}")
        if self.metric and not (
            self.cell_size_m is not None and math.isfinite(self.cell_size_m) and self.cell_size_m > 0
        ):
            raise TerrainError(f"DEM {self.source}: a metric map needs a cell size > 0 m, got {self.cell_size_m}")
        elev.setflags(write=False)
        object.__setattr__(self, "elevation", elev)
        object.__setattr__(self, "_max", float(elev.max()))

    @property
    def unit(self) -> str:
        """The name of one map unit (x, y and lengths along the map): ``m`` on a metric map, else ``cells``.

        On a map in cell units one unit is one DEM cell (5 m on the paper's map), whatever the file's cell
        size; altitudes are metres on every map.
        """
        return "m" if self.metric else "cells"

    @property
    def metres_per_unit(self) -> float:
        """Metres per horizontal map unit: 1 on a metric map, the cell size on a cell map that knows it, else 1
        (a synthetic map's scale is unknown: its unit is taken as a metre)."""
        if self.metric or self.cell_size_m is None:
            return 1.0
        return float(self.cell_size_m)

    @property
    def cell(self) -> float:
        """Map units per cell: 1 in cell units, the cell size in metres on a metric map."""
        return float(self.cell_size_m) if self.metric and self.cell_size_m is not None else 1.0

    @property
    def cell_shift(self) -> float:
        """The look-up's offset: column = ⌊x / cell + shift⌋ - 1 (0.5 is MATLAB's round, 1 the floor of metres)."""
        return 1.0 if self.metric else 0.5

    @property
    def x_range(self) -> tuple[float, float]:
        """The map's x extent."""
        return (0.0, self.width * self.cell) if self.metric else (1.0, float(self.width))

    @property
    def y_range(self) -> tuple[float, float]:
        """The map's y extent."""
        return (0.0, self.height * self.cell) if self.metric else (1.0, float(self.height))

    def as_metric(self, cell_size_m: float | None = None) -> Terrain:
        """The same DEM with map coordinates in metres (the cell size given, else the file's own)."""
        size = self.cell_size_m if cell_size_m is None else float(cell_size_m)
        if size is None:
            raise TerrainError(f"DEM {self.source}: no cell size known; give one (e.g. [terrain] cell_size = 5)")
        if self.metric and size == self.cell_size_m:
            return self
        # A crop's georeference holds for its own cell size only.
        crop = self.crop if self.crop is not None and size == self.crop.cell_size_m else None
        return Terrain(self.elevation, source=self.source, cell_size_m=size, metric=True, crop=crop)

    def to_cells(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Map coordinates -> cell-unit coordinates (the paper's convention: cell centres on 1, 2, ...)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if not self.metric:
            return x, y
        return x / self.cell + 0.5, y / self.cell + 0.5

    def from_cells(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Cell-unit coordinates -> map coordinates (the inverse of :meth:`to_cells`)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if not self.metric:
            return x, y
        return (x - 0.5) * self.cell, (y - 0.5) * self.cell

    def cell_centres(self, step: int = 1) -> tuple[FloatArray, FloatArray]:
        """Map x of every ``step``-th column's centre and map y of every ``step``-th row's (for figures)."""
        cols = np.arange(1, self.width + 1, step, dtype=np.float64)
        rows = np.arange(1, self.height + 1, step, dtype=np.float64)
        xs, _ = self.from_cells(cols, np.zeros_like(cols))
        _, ys = self.from_cells(np.zeros_like(rows), rows)
        return xs, ys

    def grid(self, max_cells: int = 160) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Map x, y (meshgrids of cell centres) and elevation of the DEM downsampled to at most ``max_cells`` a
        side (for figures)."""
        step = max(1, int(np.ceil(max(self.elevation.shape) / max_cells)))
        xs, ys = self.cell_centres(step)
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy, self.elevation[::step, ::step]

    def raster_extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) outer cell edges in map coordinates (matplotlib's ``imshow`` extent)."""
        (x0, y0), (x1, y1) = (self.from_cells(v, w) for v, w in ((0.5, 0.5), (self.width + 0.5, self.height + 0.5)))
        return float(x0), float(x1), float(y0), float(y1)

    def cell_coordinates(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Continuous (column, row) coordinates whose floor is the cell index (before clamping to the map)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        return x / self.cell + (self.cell_shift - 1.0), y / self.cell + (self.cell_shift - 1.0)

    def cell_index(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(row, column) of the cell holding each map point, clamped to the map (no check)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        # In cell units x / 1 + 0.5 is exactly x + 0.5, and floor(v + 0.5) is MATLAB's round for the
        # positive coordinates of the map; the numba kernels use the same two constants.
        cell, shift = self.cell, self.cell_shift
        col = np.clip(np.floor(x / cell + shift).astype(np.intp) - 1, 0, self.width - 1)
        row = np.clip(np.floor(y / cell + shift).astype(np.intp) - 1, 0, self.height - 1)
        return row, col

    @property
    def width(self) -> int:
        """Number of columns (the x range is [1, width])."""
        return int(self.elevation.shape[1])

    @property
    def height(self) -> int:
        """Number of rows (the y range is [1, height])."""
        return int(self.elevation.shape[0])

    @property
    def max_elevation(self) -> float:
        """Highest ground in the DEM."""
        return self._max

    def contains(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
        """True where (x, y) lies on the map."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    def clamp(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Map points moved onto the map (the nearest point of its extent)."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return np.clip(np.asarray(x, dtype=np.float64), x0, x1), np.clip(np.asarray(y, dtype=np.float64), y0, y1)

    def height_at(self, x: ArrayLike, y: ArrayLike, *, check: bool = True) -> FloatArray:
        """Ground elevation at map points: the elevation of the cell :meth:`cell_index` gives.

        In cell units that is the nearest cell, halves rounded away from zero (MATLAB ``round``).
        Vectorised over any broadcastable shapes. With ``check`` a point off the map raises
        :class:`OffMapError`; without it the caller guarantees the points are on the map.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if check:
            self.check_on_map(x, y)
        row, col = self.cell_index(x, y)
        return np.asarray(self.elevation[row, col])

    def check_on_map(self, x: ArrayLike, y: ArrayLike, what: str = "point") -> None:
        """Raise :class:`OffMapError` naming the first point off the map."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        inside = self.contains(x, y)
        if not np.all(inside):
            bad = np.argwhere(~np.broadcast_to(inside, np.broadcast(x, y).shape))[0]
            bx = float(np.broadcast_to(x, inside.shape)[tuple(bad)])
            by = float(np.broadcast_to(y, inside.shape)[tuple(bad)])
            raise OffMapError(f"{what} ({bx:g}, {by:g}) is off the map ({self.extent_text()})")

    def extent_text(self) -> str:
        """The map's extent for messages: ``x in [1, 400], y in [1, 340]``."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]"


#: Ground below this (m) is taken for no-data: lower than any land (and than open-pit mines), as void fills are.
LOWEST_GROUND_M = -1000.0


def _check_nodata(elev: NDArray[np.float64], nodata: float | None, source: str, fill: bool) -> FloatArray:
    """Reject or fill NaN/no-data cells. Ground below sea level is kept (the Dead Sea, polders): only the paper's
    DEM is clamped at 0, as the reference code does (:func:`load_paper_dem`)."""
    bad = ~np.isfinite(elev)
    if nodata is not None and np.isfinite(nodata):
        bad |= elev == nodata
    # Below any land (the Dead Sea's shore is at -430 m): a void value such as SRTM's -32768 without a nodata tag.
    bad |= elev < LOWEST_GROUND_M
    count = int(bad.sum())
    if count:
        if not fill:
            row, col = (int(v) for v in np.argwhere(bad)[0])
            value = float(elev[row, col])
            what = f" ({value:g} m, below any land)" if value < LOWEST_GROUND_M else ""
            raise TerrainError(
                f"DEM {source}: {count} no-data cell(s), the first at row {row}, column {col}{what} "
                f"(map x={col + 1}, y={row + 1}); set fill_nodata = true in [terrain] to fill them "
                "from the nearest valid cell"
            )
        if count == elev.size:
            raise TerrainError(f"DEM {source}: every cell is no-data")
        from scipy import ndimage

        _, (rows, cols) = ndimage.distance_transform_edt(bad, return_indices=True)
        elev = elev[rows, cols]
    return elev


def _read_geotiff(path: Path) -> tuple[NDArray[np.float64], float | None, float | None]:
    import logging

    import tifffile

    # tifffile logs a warning for a GDAL_NODATA text it cannot cast; we parse the text ourselves.
    logging.getLogger("tifffile").setLevel(logging.ERROR)
    with tifffile.TiffFile(path) as tif:
        page: Any = tif.pages[0]
        check_dem_cells(int(page.shape[0]), int(np.prod(page.shape[1:])), str(path))
        data = np.asarray(page.asarray(), dtype=np.float64)
        nodata: float | None = None
        tag = page.tags.get("GDAL_NODATA")
        if tag is not None:
            try:
                nodata = float(str(tag.value).strip().strip("\x00"))
            except ValueError:
                nodata = None
            # The tag is stored as text: compare in the file's own precision.
            if nodata is not None and page.dtype is not None:
                with np.errstate(over="ignore"):
                    nodata = float(np.asarray(nodata).astype(page.dtype))
        cell: float | None = None
        scale = page.tags.get("ModelPixelScaleTag")
        if scale is not None:
            cell = float(scale.value[0])
    if data.ndim == 3 and data.shape[0] == 1:
        data = data[0]
    return data, nodata, cell


def _check_shape(shape: tuple[int, ...], path: Path) -> None:
    """Refuse an array file that is not 2-D or too large, before its cells are read."""
    if len(shape) != 2:
        raise TerrainError(f"DEM {path}: expected a 2-D array, got shape {shape}")
    check_dem_cells(shape[0], shape[1], str(path))


def _npz_member_shape(archive: Any, name: str) -> tuple[int, ...]:
    """Shape of one array of an open .npz, read from its .npy header only."""
    with archive.zip.open(f"{name}.npy") as fh:
        version = np.lib.format.read_magic(fh)
        reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, _ = reader(fh)
    return tuple(int(v) for v in shape)


def load_dem(path: str | os.PathLike[str], *, fill_nodata: bool = False) -> Terrain:
    """Load a DEM from a GeoTIFF, a ``.npy`` or a ``.npz`` file (array ``elevation`` or its only array)."""
    p = require_input_file(path, "DEM file", TerrainError)
    suffix = p.suffix.lower()
    nodata: float | None = None
    cell: float | None = None
    try:
        if suffix in (".tif", ".tiff"):
            data, nodata, cell = _read_geotiff(p)
        elif suffix == ".npy":
            header = np.load(p, mmap_mode="r", allow_pickle=False)  # the shape, without reading the cells
            _check_shape(header.shape, p)
            data = np.load(p, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(p, allow_pickle=False) as archive:
                names = list(archive.files)
                if "elevation" in names:
                    name = "elevation"
                elif len(names) == 1:
                    name = names[0]
                else:
                    raise TerrainError(
                        f"DEM {p}: .npz holds {len(names)} arrays ({', '.join(names)}) and none is named 'elevation'"
                    )
                _check_shape(_npz_member_shape(archive, name), p)
                data = archive[name]
        else:
            raise TerrainError(f"DEM {p}: unsupported format '{suffix}' (use .tif, .npy or .npz)")
    except UavplanError:
        raise
    except Exception as exc:  # any reader failure is a user-facing one-liner
        raise TerrainError(f"DEM {p} is unreadable: {type(exc).__name__}: {exc}".splitlines()[0]) from exc
    data = np.asarray(data)
    if data.ndim != 2 or not np.issubdtype(data.dtype, np.number):
        raise TerrainError(f"DEM {p}: expected a 2-D numeric array, got {data.dtype} of shape {data.shape}")
    elev = _check_nodata(data.astype(np.float64), nodata, str(p), fill_nodata)
    return Terrain(elev, source=str(p), cell_size_m=cell)


def synthetic_terrain(seed: int = 7, width: int = 400, height: int = 340) -> Terrain:
    """Deterministic smooth hills (sum of Gaussian bumps) from a seed: a DEM that needs no file."""
    if width < 2 or height < 2:
        raise TerrainError(f"synthetic terrain must be at least 2x2 cells, got {width}x{height}")
    if seed < 0:
        raise TerrainError(f"synthetic terrain: seed must be >= 0, got {seed}")
    check_dem_cells(height, width, f"synthetic({width}x{height})")
    rng = np.random.default_rng(seed)
    ys, xs = np.mgrid[1 : height + 1, 1 : width + 1].astype(np.float64)
    elev = np.full((height, width), 60.0)
    scale = min(width, height)
    for _ in range(14):
        cx, cy = rng.uniform(1, width), rng.uniform(1, height)
        sx, sy = rng.uniform(0.06, 0.22, size=2) * scale
        amp = rng.uniform(30.0, 130.0)
        elev += amp * np.exp(-0.5 * (((xs - cx) / sx) ** 2 + ((ys - cy) / sy) ** 2))
    # A gentle ripple so that the ground is never perfectly flat between hills.
    elev += 6.0 * np.sin(xs / (0.09 * scale)) * np.cos(ys / (0.11 * scale))
    return Terrain(np.maximum(elev, 0.0), source=f"synthetic(seed={seed}, {width}x{height})")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def locate_paper_dem(dem: str | os.PathLike[str] | None = None) -> Path:
    """Find ChrismasTerrain.tif: an explicit path, else ``$UAVPLAN_DATA_DIR``, else a clear error."""
    if dem is not None:
        return require_input_file(dem, "DEM file (given with --dem)", DataNotFoundError)
    data_dir = os.environ.get(DATA_DIR_ENV)
    if data_dir:
        path = Path(data_dir) / PAPER_DEM_NAME
        if path.is_file():
            return path
        raise DataNotFoundError(
            f"{PAPER_DEM_NAME} is not in ${DATA_DIR_ENV}={data_dir}; it comes from the duongpm/SPSO "
            "repository on GitHub (data/ChrismasTerrain.tif) - put it there or pass --dem PATH"
        )
    raise DataNotFoundError(
        f"the paper scenarios need {PAPER_DEM_NAME} (from the duongpm/SPSO repository on GitHub); "
        f"pass --dem PATH or set {DATA_DIR_ENV} to the folder that holds it"
    )


_PAPER_CACHE: dict[str, Terrain] = {}


def load_paper_dem(dem: str | os.PathLike[str] | None = None) -> Terrain:
    """Load (once per process) the paper DEM, warning when its checksum is not the published one."""
    path = locate_paper_dem(dem)
    key = str(path.resolve())
    if key not in _PAPER_CACHE:
        digest = file_sha256(path)
        if digest != PAPER_DEM_SHA256:
            warnings.warn(
                f"{path} has SHA-256 {digest[:12]}..., not the published {PAPER_DEM_SHA256[:12]}...; "
                "results may not match the paper",
                stacklevel=2,
            )
        terrain = load_dem(path)
        # The reference code clamps negative ground to 0 (the published DEM has none: 48.9 m to 296.0 m).
        if float(terrain.elevation.min()) < 0.0:
            clamped = np.maximum(terrain.elevation, 0.0)
            terrain = Terrain(clamped, source=terrain.source, cell_size_m=terrain.cell_size_m)
        _PAPER_CACHE[key] = terrain
    return _PAPER_CACHE[key]
