"""Spatial indexes for the numba kernels: a uniform grid over the obstacles' boxes of influence, and a terrain
pyramid (per-block highest and lowest ground).

Each obstacle is given as an axis-aligned box (x, y extent and height band) outside which it cannot change
any result: for a cylinder its centre ± (R + D + L), from base to top. The grid lists every obstacle in every
cell its box touches, in obstacle order, and keeps per cell the union of the listed height bands; a segment
then visits only the cells it crosses (see :func:`uavplan._index_numba.segment_candidates`). Prisms have their
own grid (:func:`prism_index`): their ``bounds()`` grown by pad and threat distance.
"""

from __future__ import annotations

import contextlib
import math
import weakref
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from uavplan.errors import ParameterError
from uavplan.world.terrain import Terrain

if TYPE_CHECKING:
    from uavplan.scenario import Scenario

FloatArray = NDArray[np.float64]
BoundArray = NDArray[np.float32]
IntArray = NDArray[np.int64]

IndexMode = Literal["auto", "none"]

#: Up to this many obstacles the kernels keep the brute-force loop (the index cannot pay for its walk).
BRUTE_FORCE_MAX = 16
#: Most cells a grid may have, whatever the density (bounds the memory of the per-cell arrays).
MAX_CELLS = 1 << 20
#: Relative growth of every box (and of the z range of each piece of segment): far above float noise, so a
#: point that is inside a box in exact arithmetic is inside it after rounding in the walk.
BOX_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class GridIndex:
    """The grid: ``header`` = (x origin, y origin, cell size, columns, rows, xy slack, z slack, lowest base,
    highest top, both grown by the z slack; 1 when each cell lists by top (:func:`by_top`), else 0), the CSR lists
    ``start`` (cells + 1) / ``items`` (obstacle ids, ascending within a cell) and ``zband`` (cells + items, 2):
    the lowest base and highest top of the obstacles listed in each cell (+inf, -inf when none), then the band of
    each listing ``items[j]`` (row cells + j); every band grown by the z slack."""

    header: FloatArray
    start: IntArray
    items: IntArray
    zband: FloatArray
    count: int  # obstacles indexed

    @property
    def enabled(self) -> bool:
        """False for the empty grid that makes the kernels use brute force."""
        return int(self.header[3]) > 0

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the grid."""
        return int(self.header[4]), int(self.header[3])

    @property
    def nbytes(self) -> int:
        """Memory held by the index's arrays."""
        return int(self.header.nbytes + self.start.nbytes + self.items.nbytes + self.zband.nbytes)

    def kernel_args(self) -> tuple[FloatArray, IntArray, IntArray, FloatArray]:
        """The arrays the numba kernels take, in their order."""
        return self.header, self.start, self.items, self.zband


def empty_index() -> GridIndex:
    """The disabled index: the kernels loop over every obstacle."""
    return _EMPTY


_EMPTY = GridIndex(
    header=np.zeros(10),
    start=np.zeros(1, dtype=np.int64),
    items=np.zeros(0, dtype=np.int64),
    zband=np.zeros((0, 2)),
    count=0,
)


def choose_cell(xlo: FloatArray, ylo: FloatArray, xhi: FloatArray, yhi: FloatArray, area: float) -> float:
    """A grid cell size from the obstacle density: the mean box side, or the mean spacing √(area / K) on a sparse
    map, so each obstacle is listed in a few cells and each cell lists a few obstacles (coarser grids measured
    slower on sparse maps, finer ones no faster on dense ones: benchmarks/dense_maps.py)."""
    k = xlo.shape[0]
    side = float(np.mean(np.maximum(xhi - xlo, yhi - ylo)))
    spacing = math.sqrt(area / k)
    return max(side, spacing, 1e-6)


def build_index(
    xlo: FloatArray,
    ylo: FloatArray,
    xhi: FloatArray,
    yhi: FloatArray,
    zlo: FloatArray,
    zhi: FloatArray,
    *,
    cell: float | None = None,
) -> GridIndex:
    """The grid over the union of the boxes [xlo, xhi] × [ylo, yhi] (one per obstacle, height band [zlo, zhi]).

    Vectorised: every (obstacle, cell) pair is generated at once and stably sorted by cell.
    """
    k = int(xlo.shape[0])
    if k == 0:
        return empty_index()
    scale = 1.0 + float(max(np.max(np.abs(xlo)), np.max(np.abs(xhi)), np.max(np.abs(ylo)), np.max(np.abs(yhi))))
    slack = BOX_SLACK * scale
    finite_z = np.concatenate([zlo[np.isfinite(zlo)], zhi[np.isfinite(zhi)]])
    zscale = 1.0 + float(np.max(np.abs(finite_z), initial=0.0))
    zslack = BOX_SLACK * zscale
    bx0, by0 = float(np.min(xlo)) - 2.0 * slack, float(np.min(ylo)) - 2.0 * slack
    bx1, by1 = float(np.max(xhi)) + 2.0 * slack, float(np.max(yhi)) + 2.0 * slack
    width, height = max(bx1 - bx0, 1e-6), max(by1 - by0, 1e-6)
    h = choose_cell(xlo, ylo, xhi, yhi, width * height) if cell is None else float(cell)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"grid cell size must be a positive number, got {h}")
    h = max(h, math.sqrt(width * height / MAX_CELLS))
    nx = max(1, math.ceil(width / h))
    ny = max(1, math.ceil(height / h))
    while nx * ny > MAX_CELLS:  # rounding up may overshoot the cap by a row or column
        h *= 1.01
        nx, ny = max(1, math.ceil(width / h)), max(1, math.ceil(height / h))
    c0 = np.clip(np.floor((xlo - slack - bx0) / h).astype(np.int64), 0, nx - 1)
    c1 = np.clip(np.floor((xhi + slack - bx0) / h).astype(np.int64), 0, nx - 1)
    r0 = np.clip(np.floor((ylo - slack - by0) / h).astype(np.int64), 0, ny - 1)
    r1 = np.clip(np.floor((yhi + slack - by0) / h).astype(np.int64), 0, ny - 1)
    wide = c1 - c0 + 1
    per = wide * (r1 - r0 + 1)
    total = int(per.sum())
    owner = np.repeat(np.arange(k, dtype=np.int64), per)
    # Position of each pair within its obstacle's block of cells, row-major over the block.
    first = np.cumsum(per) - per
    local = np.arange(total, dtype=np.int64) - np.repeat(first, per)
    w_own = wide[owner]
    cells = (r0[owner] + local // w_own) * nx + c0[owner] + local % w_own
    order = np.argsort(cells, kind="stable")  # stable: obstacle ids stay ascending within a cell
    cells = cells[order]
    items = owner[order]
    ncell = nx * ny
    start = np.zeros(ncell + 1, dtype=np.int64)
    np.cumsum(np.bincount(cells, minlength=ncell), out=start[1:])
    zband = np.empty((ncell + total, 2))
    zband[:ncell, 0] = np.inf
    zband[:ncell, 1] = -np.inf
    if total:
        heads = start[:-1][start[:-1] < start[1:]]
        filled = cells[heads]
        zband[filled, 0] = np.minimum.reduceat(zlo[items], heads) - zslack
        zband[filled, 1] = np.maximum.reduceat(zhi[items], heads) + zslack
        # Then each listing's own band (row ncell + j for items[j]): a cell's tallest obstacle does not make its
        # low ones candidates of a piece passing above them.
        zband[ncell:, 0] = zlo[items] - zslack
        zband[ncell:, 1] = zhi[items] + zslack
    header = np.array(
        [bx0, by0, h, float(nx), float(ny), slack, zslack, np.min(zlo) - zslack, np.max(zhi) + zslack, 0.0]
    )
    return GridIndex(header=header, start=start, items=items, zband=zband, count=k)


def by_top(index: GridIndex) -> GridIndex:
    """The same grid with each cell's listings ordered by their own band's top, highest first (ties: ascending
    ids), and flagged so (header[9] = 1): a segment's walk (:func:`uavplan._index_numba.segment_candidates`) then
    stops reading a cell at its first listing whose top is under the piece, which on a map of low buildings under
    the paths is nearly the first. For kernels that sort or any-of their candidates (the cost and violation)."""
    if not index.enabled:
        return index
    ncell = index.start.shape[0] - 1
    cell = np.repeat(np.arange(ncell), np.diff(index.start))
    order = np.lexsort((-index.zband[ncell:, 1], cell))  # by cell, then top descending; stable: ids ascending
    zband = index.zband.copy()
    zband[ncell:] = index.zband[ncell:][order]
    header = index.header.copy()
    header[9] = 1.0
    return GridIndex(header=header, start=index.start, items=index.items[order], zband=zband, count=index.count)


def listed_near(index: GridIndex, x: FloatArray, y: FloatArray) -> IntArray:
    """The obstacles (ascending ids, each once) listed in the grid cells holding the points (x, y): every other
    obstacle's box of influence holds none of them (numpy; for the checks of a whole sampled curve)."""
    hdr = index.header
    nx, ny = int(hdr[3]), int(hdr[4])
    col = np.floor((np.asarray(x, dtype=np.float64) - hdr[0]) / hdr[2])
    row = np.floor((np.asarray(y, dtype=np.float64) - hdr[1]) / hdr[2])
    ok = (col >= 0) & (col < nx) & (row >= 0) & (row < ny)
    cells = np.unique(row[ok].astype(np.int64) * nx + col[ok].astype(np.int64))
    first, count = index.start[cells], index.start[cells + 1] - index.start[cells]
    at = np.repeat(first - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
    return np.unique(index.items[at])


def listed_in_box(index: GridIndex, xlo: float, ylo: float, xhi: float, yhi: float) -> IntArray:
    """The obstacles (ascending ids, each once) listed in the grid cells that meet the box [xlo, xhi] x [ylo, yhi]:
    every other obstacle's box of influence misses it (numpy; for the DWA's obstacles near the UAV)."""
    hdr = index.header
    nx, ny, h = int(hdr[3]), int(hdr[4]), float(hdr[2])
    c0 = max(math.floor((xlo - hdr[0]) / h) - 1, 0)  # one cell more each side: rounding on a grid line
    c1 = min(math.floor((xhi - hdr[0]) / h) + 1, nx - 1)
    r0 = max(math.floor((ylo - hdr[1]) / h) - 1, 0)
    r1 = min(math.floor((yhi - hdr[1]) / h) + 1, ny - 1)
    if c0 > c1 or r0 > r1:
        return np.zeros(0, dtype=np.int64)
    rows = np.arange(r0, r1 + 1, dtype=np.int64)
    first, last = index.start[rows * nx + c0], index.start[rows * nx + c1 + 1]  # a row's cells are contiguous
    count = last - first
    at = np.repeat(first - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
    return np.unique(index.items[at])


def boxes_near(
    boxes: FloatArray, lo: FloatArray, hi: FloatArray, reach: float = 0.0, index: GridIndex | None = None
) -> IntArray:
    """The obstacles (ascending ids) whose box ``boxes[k]`` = (xlo, ylo, zlo, xhi, yhi, zhi) comes within Euclidean
    distance ``reach`` of the box [lo, hi] (two 3-vectors); 0: the boxes meet.

    A superset of the exact answer by a slack far above float noise (:data:`BOX_SLACK`), so a point inside a box, or
    within ``reach`` of it, in exact arithmetic is never missed. With an enabled ``index`` whose boxes hold
    ``boxes`` (e.g. :func:`cost_index` for the cylinders' solids, :func:`prism_index` for the prisms'), only the
    obstacles listed near the box are measured (numpy; for the checks of a sampled curve, block by block).
    """
    scale = 1.0 + float(max(np.max(np.abs(lo)), np.max(np.abs(hi))))
    reach = reach * (1.0 + BOX_SLACK) + BOX_SLACK * scale
    ids: IntArray | None = None
    if index is not None and index.enabled:
        ids = listed_in_box(index, lo[0] - reach, lo[1] - reach, hi[0] + reach, hi[1] + reach)
        boxes = boxes[ids]
    gap_x = np.maximum(np.maximum(boxes[:, 0] - hi[0], lo[0] - boxes[:, 3]), 0.0)
    gap_y = np.maximum(np.maximum(boxes[:, 1] - hi[1], lo[1] - boxes[:, 4]), 0.0)
    gap_z = np.maximum(np.maximum(boxes[:, 2] - hi[2], lo[2] - boxes[:, 5]), 0.0)
    near = np.flatnonzero(gap_x * gap_x + gap_y * gap_y + gap_z * gap_z <= reach * reach)
    return near if ids is None else ids[near]


def cylinder_solid_boxes(
    cx: FloatArray, cy: FloatArray, radius: FloatArray, base: FloatArray, top: FloatArray
) -> FloatArray:
    """(K, 6) boxes (xlo, ylo, zlo, xhi, yhi, zhi) of solid cylinders, the layout :func:`boxes_near` takes."""
    return np.stack([cx - radius, cy - radius, base, cx + radius, cy + radius, top], axis=1).reshape(-1, 6)


def prism_solid_boxes(bounds: FloatArray, pad: FloatArray, base: FloatArray, top: FloatArray) -> FloatArray:
    """(P, 6) boxes of solid prisms: the footprint boxes ``bounds`` (P, 4) grown by the pad, base to top."""
    b = bounds.reshape(-1, 4)
    return np.stack([b[:, 0] - pad, b[:, 1] - pad, base, b[:, 2] + pad, b[:, 3] + pad, top], axis=1).reshape(-1, 6)


def cylinder_boxes(rows: FloatArray) -> tuple[FloatArray, ...]:
    """Boxes of influence of cylinder rows (cx, cy, base, top, reach): centre ± reach, base to top."""
    cx, cy, base, top, reach = (rows[:, i] for i in range(5))
    return cx - reach, cy - reach, cx + reach, cy + reach, base, top


def _cached_index(
    cache: weakref.WeakKeyDictionary[Scenario, GridIndex],
    scenario: Scenario,
    count: int,
    mode: IndexMode,
    build: Callable[[], GridIndex],
) -> GridIndex:
    """The rule every index of a scenario follows: disabled under ``mode`` "none" (or :func:`set_index_mode`) and
    for at most :data:`BRUTE_FORCE_MAX` obstacles of its kind, else built once by ``build`` and cached."""
    if mode == "none" or _MODE[0] == "none" or count <= BRUTE_FORCE_MAX:
        return empty_index()
    index = cache.get(scenario)
    if index is None:
        index = cache[scenario] = build()
    return index


def cost_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The index over the cylinders for ``scenario``, built once per scenario and cached (the flight-path checks and
    the DWA query it; the cost and violation kernels walk :func:`cost_scan_index`, the same boxes listed by top).

    Each cylinder's box covers its threat ring (R + D + L, base to top) and its keep-out solid (with the
    margin), so one walk serves the threat, the keep-out and the violation loops. ``mode`` "none", or at most
    :data:`BRUTE_FORCE_MAX` cylinders, gives the disabled index.
    """
    return _cached_index(_CACHE, scenario, scenario.obstacles.count, mode, lambda: build_index(*_cost_boxes(scenario)))


def _cost_boxes(scenario: Scenario) -> tuple[FloatArray, ...]:
    """The boxes :func:`cost_index` grids: each cylinder's threat ring and keep-out solid."""
    o, c = scenario.obstacles, scenario.cost
    k = scenario.keep_out()
    reach = np.maximum(o.radius + c.uav_size + c.danger_distance, k.radius)
    return cylinder_boxes(np.stack([o.cx, o.cy, np.minimum(o.base, k.base), np.maximum(o.top, k.top), reach], axis=1))


#: The cylinder cost kernels' grid (:func:`cost_scan_index`) has cells this many times the side of
#: :func:`choose_cell`'s: listed by top, a cell costs little more to read for its extra low listings, and a segment
#: crosses fewer cells. The prisms' keeps :func:`prism_index`'s cells: each extra candidate prism costs an exact
#: test of its edges (both measured on paper:1 + 5,000 cylinders and benchmarks/dense_maps.py's maps).
SCAN_CELL_FACTOR = 2.0


def cost_scan_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The grid the cost and violation kernels walk for ``scenario`` (cached): :func:`cost_index`'s boxes on cells
    :data:`SCAN_CELL_FACTOR` times larger, listed :func:`by_top`. Disabled exactly when :func:`cost_index` is."""
    if not cost_index(scenario, mode).enabled:
        return empty_index()
    cached = _SCAN_CACHE.get(scenario)
    if cached is None:
        xlo, ylo, xhi, yhi, zlo, zhi = _cost_boxes(scenario)
        area = max(float(np.max(xhi) - np.min(xlo)), 1e-6) * max(float(np.max(yhi) - np.min(ylo)), 1e-6)
        cell = SCAN_CELL_FACTOR * choose_cell(xlo, ylo, xhi, yhi, area)
        cached = by_top(build_index(xlo, ylo, xhi, yhi, zlo, zhi, cell=cell))
        _SCAN_CACHE[scenario] = cached
    return cached


def keep_out_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The index over the keep-out solids alone (``scenario.keep_out()``: R + D + margin, the band grown by the
    margin), built once per scenario: tighter boxes than :func:`cost_index` for the point and line queries of the
    repair and of OMPL's validity, which test only those solids (or the R + D cylinders inside them)."""

    def build() -> GridIndex:
        k = scenario.keep_out()
        return build_index(*cylinder_boxes(np.stack([k.cx, k.cy, k.base, k.top, k.radius], axis=1)))

    return _cached_index(_KEEP_OUT_CACHE, scenario, scenario.obstacles.count, mode, build)


def line_lists(index: GridIndex, lo: FloatArray, hi: FloatArray, axis: int) -> tuple[FloatArray, IntArray, IntArray]:
    """For the repair's lines along ``axis`` (0: y = const, listed by y; 1: x = const, listed by x): each
    obstacle's extent [lo, hi] across the lines, listed in every band of the index's rows (columns) it meets.

    Returns ``(meta, start, items)``: meta = (origin, width, bands), then CSR lists, ascending within a band, each
    obstacle once: the lines in a band can meet only the obstacles it lists. Disabled index: meta[2] = 0.
    """
    if not index.enabled:
        return np.zeros(3), np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    hdr = index.header
    origin, width = float(hdr[1] if axis == 0 else hdr[0]), float(hdr[2])
    bands = int(hdr[4] if axis == 0 else hdr[3])
    slack = float(hdr[5])
    b0 = np.clip(np.floor((lo - slack - origin) / width).astype(np.int64), 0, bands - 1)
    b1 = np.clip(np.floor((hi + slack - origin) / width).astype(np.int64), 0, bands - 1)
    per = b1 - b0 + 1
    owner = np.repeat(np.arange(lo.shape[0], dtype=np.int64), per)
    band = np.repeat(b0, per) + np.arange(int(per.sum()), dtype=np.int64) - np.repeat(np.cumsum(per) - per, per)
    order = np.argsort(band, kind="stable")  # stable: ids stay ascending within a band
    start = np.zeros(bands + 1, dtype=np.int64)
    np.cumsum(np.bincount(band, minlength=bands), out=start[1:])
    return np.array([origin, width, float(bands)]), start, owner[order]


def keep_out_lines(scenario: Scenario, axis: int) -> tuple[FloatArray, IntArray, IntArray]:
    """:func:`line_lists` of the keep-out solids (discs of ``scenario.keep_out()``) on :func:`keep_out_index`'s
    rows (axis 0) or columns (axis 1), built once per scenario and axis."""
    index = keep_out_index(scenario)
    if not index.enabled:
        return line_lists(index, np.zeros(0), np.zeros(0), axis)
    cached = _LINES_CACHE.get(scenario)
    if cached is None:
        cached = {}
        _LINES_CACHE[scenario] = cached
    if axis not in cached:
        k = scenario.keep_out()
        across = k.cy if axis == 0 else k.cx
        cached[axis] = line_lists(index, across - k.radius, across + k.radius, axis)
    return cached[axis]


def prism_boxes(bounds: FloatArray, reach: FloatArray, base: FloatArray, top: FloatArray) -> tuple[FloatArray, ...]:
    """Boxes of influence of prisms: the footprint boxes ``bounds`` (P, 4) grown by ``reach``, base to top."""
    return bounds[:, 0] - reach, bounds[:, 1] - reach, bounds[:, 2] + reach, bounds[:, 3] + reach, base, top


def prism_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The index over the prisms for ``scenario`` (cached): the validity kernels and the flight-path checks use it,
    the cost and violation kernels its copy listed by top (:func:`prism_scan_index`).

    Each prism's box is its footprint box grown by the larger of the threat reach (pad + D + L) and the keep-out
    pad (pad + D + margin), over the union of the paper band and the keep-out band (grown by the margin): one
    walk serves the threat, the keep-out, the violation and the validity loops. ``mode`` "none", or at most
    :data:`BRUTE_FORCE_MAX` prisms, gives the disabled index.
    """

    def build() -> GridIndex:
        pr, c, m = scenario.prisms, scenario.cost, scenario.safety.obstacle_margin
        reach = pr.pad + c.uav_size + max(c.danger_distance, m)
        return build_index(*prism_boxes(pr.bounds(), reach, pr.base - m, pr.top + m))

    return _cached_index(_PRISM_CACHE, scenario, scenario.prisms.count, mode, build)


def keep_out_prism_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The index over the keep-out prisms alone (``scenario.keep_out_prisms()``: pad grown by D + margin, the band by
    the margin), cached: tighter boxes than :func:`prism_index` (which also holds the threat reach) for the repair's
    point and line queries, as :func:`keep_out_index` for the cylinders."""

    def build() -> GridIndex:
        pr = scenario.keep_out_prisms()
        return build_index(*prism_boxes(pr.bounds(), pr.pad, pr.base, pr.top))

    return _cached_index(_KEEP_OUT_PRISM_CACHE, scenario, scenario.prisms.count, mode, build)


def keep_out_prism_lines(scenario: Scenario, axis: int) -> tuple[FloatArray, IntArray, IntArray]:
    """:func:`line_lists` of the keep-out prisms (their footprint boxes grown by the pad, across the lines) on
    :func:`keep_out_prism_index`'s rows (axis 0) or columns (axis 1), built once per scenario and axis; the disabled
    lists (every prism) when that index is."""
    index = keep_out_prism_index(scenario)
    if not index.enabled:
        return line_lists(index, np.zeros(0), np.zeros(0), axis)
    cached = _KEEP_OUT_PRISM_LINES.setdefault(scenario, {})
    if axis not in cached:
        pr = scenario.keep_out_prisms()
        b = pr.bounds()
        cached[axis] = line_lists(index, b[:, 1 - axis] - pr.pad, b[:, 3 - axis] + pr.pad, axis)
    return cached[axis]


def prism_scan_index(scenario: Scenario, mode: IndexMode = "auto") -> GridIndex:
    """The grid the cost and violation kernels walk over the prisms (cached): :func:`prism_index` listed
    :func:`by_top`."""
    index = prism_index(scenario, mode)
    if not index.enabled:
        return index
    cached = _PRISM_SCAN_CACHE.get(scenario)
    if cached is None:
        cached = by_top(index)
        _PRISM_SCAN_CACHE[scenario] = cached
    return cached


_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_PRISM_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_LINES_CACHE: weakref.WeakKeyDictionary[Scenario, dict[int, tuple[FloatArray, IntArray, IntArray]]] = (
    weakref.WeakKeyDictionary()
)
_KEEP_OUT_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_SCAN_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_PRISM_SCAN_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_KEEP_OUT_PRISM_CACHE: weakref.WeakKeyDictionary[Scenario, GridIndex] = weakref.WeakKeyDictionary()
_KEEP_OUT_PRISM_LINES: weakref.WeakKeyDictionary[Scenario, dict[int, tuple[FloatArray, IntArray, IntArray]]] = (
    weakref.WeakKeyDictionary()
)
_MODE: list[IndexMode] = ["auto"]


def batch_obstacles(scenario: Scenario) -> int:
    """The obstacle count that sizes one batch's (waypoint or segment x obstacle) arrays (``limits.check_batch``),
    from the backends that will run. The numba cost and repair kernels build none: each kind counts 1 when its
    index runs (the work per path then no longer grows with the count), else its count. The numpy cost and repair
    build one table per kind, (batch x cylinders) and (batch x prisms): the larger count."""
    from uavplan._optional import numba_module

    k, p = scenario.obstacles.count, scenario.prisms.count
    if numba_module("_cost_numba") is not None and numba_module("_path_numba") is not None:
        cylinders = 1 if k == 0 or cost_index(scenario).enabled else k
        prisms = 1 if p == 0 or prism_index(scenario).enabled else p
        return max(cylinders, prisms)
    return max(k, p)


def set_index_mode(mode: IndexMode) -> IndexMode:
    """Make every later index call (:func:`cost_index`, :func:`keep_out_index`, :func:`prism_index`) use ``mode``
    ("none": brute force everywhere, for comparisons such as ``plan --index none``); returns the previous mode."""
    if mode not in ("auto", "none"):
        raise ParameterError(f"--index must be auto or none, got {mode!r}")
    previous = _MODE[0]
    _MODE[0] = mode
    return previous


@contextlib.contextmanager
def index_mode(mode: IndexMode) -> Iterator[None]:
    """:func:`set_index_mode` for the duration of a ``with`` block (the CLI's ``--index``), then the previous mode."""
    previous = set_index_mode(mode)
    try:
        yield
    finally:
        set_index_mode(previous)


# ----------------------------------------------------------------------------------------------
# the terrain pyramid


def terrain_pyramid(terrain: Terrain) -> tuple[BoundArray, IntArray]:
    """Highest and lowest ground of ``terrain`` over windows of every size along each axis, so that four reads
    bound any box of cells, and over every box of coarse blocks, so that one read bounds a long segment's (cached).

    Returns ``(pyr, meta)``. Along one axis, level m >= ``PYRAMID_FINEST`` cuts the cells into strides of 2^m and
    holds, per stride, the extremes over ``PYRAMID_BLOCK`` strides from it (cut at the map's edge), every cell grown
    by one cell around; levels go up until one window holds the whole axis. Table (mr, mc) crosses row level mr
    with column level mc. ``pyr`` holds every table's N entries row-major, entry k's highest ground at 2k and lowest
    at 2k + 1, then the box table. ``meta`` (int64, flat: one-dimensional arrays index without strides): meta[0],
    meta[1] the number of row and column levels; table t = (mr - finest) * column levels + (mc - finest) at
    meta[PYRAMID_HEADER + 3t : PYRAMID_HEADER + 3t + 3] = (its first entry, rows, columns).
    ``_cost_numba.ground_bounds`` reads it: per axis the finest level at which the windows from a box's first
    stride and from its last stride but PYRAMID_BLOCK - 1 meet (``_cost_numba._axis_level``). Levels per axis, not
    square windows, so that a long thin box gets a long thin bound. About the DEM's size in entries.

    ``pyr`` is float32: every cell's height rounded up for the highest grounds and down for the lowest
    (:func:`_float32_bounds`), so every bound holds in half the memory (a bound is never a result: the exact walk
    reads the float64 elevation).

    The box table (:func:`_range_box_table`, read by ``_cost_numba.box_bounds``): meta[2] the block size's exponent
    b, meta[3] the number of column-block ranges, meta[4] and meta[5] where its highest and lowest grounds start in
    ``pyr``. Read-only, like the elevation.
    """
    cached = _PYRAMIDS.get(terrain)
    if cached is not None:
        return cached
    cell_hi, cell_lo = _float32_bounds(np.asarray(terrain.elevation, dtype=np.float64))
    # Extremes along rows first, per row level; then along columns, per column level.
    by_rows = _axis_blocks(cell_hi, cell_lo, axis=0)
    n_col_levels = len(_axis_levels(cell_hi.shape[1]))
    tables: list[tuple[BoundArray, BoundArray]] = []
    for row_hi, row_lo in by_rows:
        tables.extend(_axis_blocks(row_hi, row_lo, axis=1))
    sizes = [hi.size for hi, _ in tables]
    offsets = np.cumsum([0, *sizes])
    shift = _box_shift(cell_hi.shape)
    box_hi, box_lo = _range_box_table(cell_hi, cell_lo, shift)
    at_box = 2 * int(offsets[-1])
    # Written in place: on a 1 m DEM it is hundreds of MB.
    pyr = np.empty(at_box + 2 * box_hi.size, dtype=np.float32)
    pairs = pyr[:at_box].reshape(-1, 2)
    for (hi, lo), at in zip(tables, offsets[:-1], strict=True):
        pairs[at : at + hi.size, 0] = hi.ravel()
        pairs[at : at + hi.size, 1] = lo.ravel()
    pyr[at_box : at_box + box_hi.size] = box_hi.ravel()
    pyr[at_box + box_hi.size :] = box_lo.ravel()
    meta = np.zeros(PYRAMID_HEADER + 3 * len(tables), dtype=np.int64)
    meta[:PYRAMID_HEADER] = (len(by_rows), n_col_levels, shift, box_hi.shape[1], at_box, at_box + box_hi.size)
    for k, ((hi, _), at) in enumerate(zip(tables, offsets[:-1], strict=True)):
        meta[PYRAMID_HEADER + 3 * k : PYRAMID_HEADER + 3 * k + 3] = (int(at), hi.shape[0], hi.shape[1])
    pyr.setflags(write=False)
    meta.setflags(write=False)
    _PYRAMIDS[terrain] = (pyr, meta)
    return pyr, meta


def built_pyramid(terrain: Terrain) -> tuple[BoundArray, IntArray] | None:
    """The terrain pyramid of ``terrain`` if one was built (:func:`terrain_pyramid`), else None: for callers whose
    own work is smaller than a build."""
    return _PYRAMIDS.get(terrain)


def ground_envelopes(terrain: Terrain, radius: int) -> tuple[FloatArray, FloatArray]:
    """Highest and lowest ground within ``radius`` cells (along both axes) of every cell, cut at the map's edge:
    the DWA's one-read bounds for points a fixed spacing apart. Shared (read-only) while the terrain lives, for
    the last radius asked of it (16 bytes a cell: a second radius replaces the first): every flight of a Monte
    Carlo over one map reads the same pair, which takes 0.5–0.7 s to build for the paper's map at 1 m
    (``benchmarks/curve_ground.py``)."""
    kept = _ENVELOPES.get(terrain)
    if kept is not None and kept[0] == radius:
        return kept[1], kept[2]
    from scipy import ndimage

    size = 2 * radius + 1
    hi = ndimage.maximum_filter(terrain.elevation, size=size, mode="nearest")
    lo = ndimage.minimum_filter(terrain.elevation, size=size, mode="nearest")
    hi.setflags(write=False)
    lo.setflags(write=False)
    _ENVELOPES[terrain] = (radius, hi, lo)
    return hi, lo


#: Strides per window of a pyramid level (a power of two: 2 bounds a small box tighter than 4 and a large one
#: about as tight), and the finest level's stride exponent.
PYRAMID_BLOCK = 2
PYRAMID_FINEST = 1
#: Entries of ``meta`` before the level tables' (``_cost_numba.PYRAMID_HEADER``).
PYRAMID_HEADER = 6
#: The most coarse blocks along an axis of the box table: (40 * 41 / 2)^2 boxes at most (10.8 MB).
BOX_BLOCKS = 40


def _box_shift(shape: tuple[int, ...]) -> int:
    """The box table's block size exponent: the smallest with at most ``BOX_BLOCKS`` blocks along either axis."""
    shift = 0
    while max(-(-n >> shift) for n in shape) > BOX_BLOCKS:
        shift += 1
    return shift


def _float32_bounds(elev: FloatArray) -> tuple[BoundArray, BoundArray]:
    """Each cell's height in float32, rounded up (for the highest grounds) and rounded down (for the lowest): the
    extremes of rounded heights then bound the exact ones."""
    with np.errstate(over="ignore"):  # beyond float32's range: +-inf, still on the right side
        near = elev.astype(np.float32)
    up = near.copy()
    # ``where=`` rather than masked assignment: on a 1 m DEM the masks select tens of millions of cells.
    np.nextafter(near, np.float32(np.inf), out=up, where=near < elev)
    np.nextafter(near, np.float32(-np.inf), out=near, where=near > elev)
    return up, near


def _range_box_table(hi: BoundArray, lo: BoundArray, shift: int) -> tuple[BoundArray, BoundArray]:
    """The extremes of the cells' heights (``hi`` bounding from above, ``lo`` from below) over every box of whole
    blocks of 2^shift cells (cut at the map's edge), grown by one cell around: (highest, lowest), each (row
    ranges, column ranges). The range lo..hi of blocks (lo <= hi) is number hi (hi + 1) / 2 + lo, as
    ``_cost_numba.box_bounds`` computes it."""
    for axis in (0, 1):  # blocks along rows, then along columns of the row blocks
        n = hi.shape[axis]
        first = np.arange(0, n, 1 << shift)
        last = np.minimum(first + (1 << shift), n) - 1
        # Each block's extremes, with the cell before its first and the one after its last (on the map).
        around = np.concatenate([np.maximum(first - 1, 0), np.minimum(last + 1, n - 1)])
        k = len(first)
        near_hi, near_lo = np.take(hi, around, axis=axis), np.take(lo, around, axis=axis)
        head, tail = [slice(None), slice(None)], [slice(None), slice(None)]
        head[axis], tail[axis] = slice(0, k), slice(k, None)
        hi = np.maximum(
            np.maximum.reduceat(hi, first, axis=axis), np.maximum(near_hi[tuple(head)], near_hi[tuple(tail)])
        )
        lo = np.minimum(
            np.minimum.reduceat(lo, first, axis=axis), np.minimum(near_lo[tuple(head)], near_lo[tuple(tail)])
        )
    hi, lo = _ranges_along(hi, lo, axis=0)
    return _ranges_along(hi, lo, axis=1)


def _ranges_along(hi: BoundArray, lo: BoundArray, axis: int) -> tuple[BoundArray, BoundArray]:
    """The extremes over every range lo..hi of entries along ``axis``, the ranges in the order hi (hi + 1) / 2 + lo."""
    n = hi.shape[axis]
    out_hi, out_lo = [], []
    for last in range(n):
        # Ranges ending at ``last``, from first = 0 to last: extremes accumulated backwards from ``last``.
        head = [slice(None), slice(None)]
        head[axis] = slice(last, None, -1)
        run_hi = np.maximum.accumulate(hi[tuple(head)], axis=axis)
        run_lo = np.minimum.accumulate(lo[tuple(head)], axis=axis)
        back = [slice(None), slice(None)]
        back[axis] = slice(None, None, -1)
        out_hi.append(run_hi[tuple(back)])
        out_lo.append(run_lo[tuple(back)])
    return np.concatenate(out_hi, axis=axis), np.concatenate(out_lo, axis=axis)


def _axis_levels(n: int) -> list[int]:
    """The levels of an axis of ``n`` cells: from the finest until one window from stride 0 holds every cell."""
    levels = [PYRAMID_FINEST]
    while (n - 1) >> levels[-1] > PYRAMID_BLOCK - 1:
        levels.append(levels[-1] + 1)
    return levels


def _axis_blocks(hi: BoundArray, lo: BoundArray, axis: int) -> list[tuple[BoundArray, BoundArray]]:
    """Per level of ``axis``, the extremes over the window of ``PYRAMID_BLOCK`` strides from each stride, grown by
    one cell on both sides (edge padding repeats real cells, so it never widens a bound). The growth is taken once,
    on the first halving: every coarser stride is the union of grown finer ones, so it stays grown by one cell."""
    out = []
    n = hi.shape[axis]
    level = 0
    for target in _axis_levels(n):
        while level < target:  # strides of 2^level cells, halving the previous level's
            count = hi.shape[axis]
            if count % 2:
                pad = [(0, 0), (0, 0)]
                pad[axis] = (0, 1)
                hi, lo = np.pad(hi, pad, mode="edge"), np.pad(lo, pad, mode="edge")
            even = [slice(None), slice(None)]
            odd = [slice(None), slice(None)]
            even[axis], odd[axis] = slice(0, None, 2), slice(1, None, 2)
            if level == 0:  # the cells' own strides, grown by the cell before and the one after
                hi = _grown_pairs(hi[tuple(even)], hi[tuple(odd)], axis, np.maximum)
                lo = _grown_pairs(lo[tuple(even)], lo[tuple(odd)], axis, np.minimum)
            else:
                hi = np.maximum(hi[tuple(even)], hi[tuple(odd)])
                lo = np.minimum(lo[tuple(even)], lo[tuple(odd)])
            level += 1
        out.append(_window_extremes(hi, lo, axis, PYRAMID_BLOCK))
    return out


def _grown_pairs(even: BoundArray, odd: BoundArray, axis: int, pick: Callable[..., BoundArray]) -> BoundArray:
    """Per pair of cells (2s, 2s + 1) along ``axis``, the extreme (``pick``) over cells 2s - 1 .. 2s + 2 (those
    on the map)."""
    out = pick(even, odd)
    inner = [slice(None), slice(None)]
    lower = [slice(None), slice(None)]
    inner[axis], lower[axis] = slice(1, None), slice(None, -1)
    out[tuple(inner)] = pick(out[tuple(inner)], odd[tuple(lower)])  # cell 2s - 1
    upper = [slice(None), slice(None)]
    upper[axis] = slice(1, out.shape[axis] + 1)
    head = [slice(None), slice(None)]
    head[axis] = slice(0, even[tuple(upper)].shape[axis])
    out[tuple(head)] = pick(out[tuple(head)], even[tuple(upper)])  # cell 2s + 2
    return out


def _window_extremes(hi: BoundArray, lo: BoundArray, axis: int, width: int) -> tuple[BoundArray, BoundArray]:
    """Per entry, the extremes over the ``width`` entries along ``axis`` that start at it (cut at the far edge);
    ``width`` a power of two, by doubling in place (the last entries keep their cut windows)."""
    hi, lo = np.array(hi, order="C"), np.array(lo, order="C")
    span = 1
    while span < width and span < hi.shape[axis]:
        head = [slice(None), slice(None)]
        tail = [slice(None), slice(None)]
        head[axis], tail[axis] = slice(0, hi.shape[axis] - span), slice(span, None)
        # (numpy buffers the overlap: every head entry takes the tail's value from before this pass)
        np.maximum(hi[tuple(head)], hi[tuple(tail)], out=hi[tuple(head)])
        np.minimum(lo[tuple(head)], lo[tuple(tail)], out=lo[tuple(head)])
        span *= 2
    return hi, lo


def no_pyramid() -> tuple[BoundArray, IntArray]:
    """Arrays of the pyramid's types for kernels that do not check the ground along segments (one signature)."""
    return _NO_PYRAMID


_NO_PYRAMID = (np.zeros(0, dtype=np.float32), np.zeros(PYRAMID_HEADER, dtype=np.int64))
for _a in _NO_PYRAMID:
    _a.setflags(write=False)
_PYRAMIDS: weakref.WeakKeyDictionary[Terrain, tuple[BoundArray, IntArray]] = weakref.WeakKeyDictionary()
_ENVELOPES: weakref.WeakKeyDictionary[Terrain, tuple[int, FloatArray, FloatArray]] = weakref.WeakKeyDictionary()
