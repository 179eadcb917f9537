"""The obstacle kinds: vertical solid cylinders (the paper's) and extruded polygons (prisms: zones, buildings).

Both are solids in map coordinates between an absolute base altitude and a top altitude (metres above the
datum), closed on every face. A cylinder is a disc of its radius; a prism is the set of points whose
horizontal distance to its footprint polygon (holes excluded) is at most its ``pad``. A footprint's own pad
is 0; growing a prism by the UAV size D and a margin raises the pad exactly as growing a cylinder raises its
radius, so ``Prisms.pad`` plays the part of ``Cylinders.radius`` in every formula (the threat ring of the
paper's Eq. 3 uses ``distance to the footprint`` where a cylinder uses ``distance to the axis - R``).

The geometry of both (membership, clearance, segment tests) lives in :mod:`uavplan.geometry`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ScenarioError

if TYPE_CHECKING:
    from .terrain import Terrain

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Cylinders:
    """K vertical solid cylinders as parallel arrays (centre x, y; absolute base altitude; radius; height).

    ``names`` optionally labels each one in messages (a zone's name); empty for the paper's unnamed cylinders.
    """

    cx: FloatArray
    cy: FloatArray
    base: FloatArray
    radius: FloatArray
    height: FloatArray
    names: tuple[str, ...] = ()

    @classmethod
    def from_rows(cls, rows: Sequence[Sequence[float]], names: Sequence[str] = ()) -> Cylinders:
        """Build from rows (x, y, base, radius, height) as in the paper's Table 1."""
        arr = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
        cx, cy, base, radius, height = (np.ascontiguousarray(arr[:, i]) for i in range(5))
        return cls(cx, cy, base, radius, height, tuple(names))

    def name_of(self, k: int) -> str | None:
        """The name of cylinder k, or None when it has none."""
        return self.names[k] if k < len(self.names) and self.names[k] else None

    @property
    def count(self) -> int:
        """Number of cylinders."""
        return int(self.cx.shape[0])

    @property
    def top(self) -> FloatArray:
        """Absolute altitude of each top face."""
        return self.base + self.height

    def rows(self) -> FloatArray:
        """(K, 5) array of (x, y, base, radius, height)."""
        return np.stack([self.cx, self.cy, self.base, self.radius, self.height], axis=1)

    def subset(self, keep: NDArray[np.bool_] | NDArray[np.intp]) -> Cylinders:
        """The cylinders selected by a mask or index array."""
        names = tuple(self.names[int(k)] for k in np.arange(self.count)[keep]) if self.names else ()
        return Cylinders(self.cx[keep], self.cy[keep], self.base[keep], self.radius[keep], self.height[keep], names)

    def inflated(self, sideways: float, vertical: float = 0.0) -> Cylinders:
        """The cylinders grown by ``sideways`` in radius and ``vertical`` below the base and above the top.

        Growing by zero returns the very same arrays (so results stay bit for bit the same).
        """
        if sideways == 0.0 and vertical == 0.0:
            return self
        if vertical == 0.0:
            return Cylinders(self.cx, self.cy, self.base, self.radius + sideways, self.height, self.names)
        return Cylinders(
            self.cx, self.cy, self.base - vertical, self.radius + sideways, self.height + 2.0 * vertical, self.names
        )


#: A footprint: its exterior ring, then its holes; each ring a sequence of (x, y) vertices in map coordinates,
#: open or closed (a repeated first vertex at the end is dropped).
Footprint = Sequence[ArrayLike]


@dataclass(frozen=True, eq=False)
class Prisms:
    """P vertical extruded polygons: footprints with holes between an absolute base and top altitude.

    The rings of every prism are stored flat (the layout the numba kernels read):

    - ``vertices`` (V, 2): every ring's vertices, ring after ring, each ring open (no repeated vertex);
    - ``ring_start`` (R + 1,): ring r is ``vertices[ring_start[r]:ring_start[r + 1]]``;
    - ``prism_ring`` (P + 1,): prism p owns rings ``prism_ring[p]:prism_ring[p + 1]``, its exterior first.

    A point is in a footprint by the even-odd rule over all its rings (so holes need no orientation).
    ``pad`` (P,) is the horizontal distance the solid reaches beyond its footprint (0 for a footprint itself);
    ``names`` label each prism in messages and exports (a zone's or building's name or id).
    """

    vertices: FloatArray
    ring_start: IntArray
    prism_ring: IntArray
    base: FloatArray
    height: FloatArray
    pad: FloatArray
    names: tuple[str, ...] = ()
    _cache: dict[str, Any] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        count = int(self.base.shape[0])
        if not self.names:
            object.__setattr__(self, "names", tuple(f"prism {p}" for p in range(count)))

    @classmethod
    def from_footprints(
        cls,
        footprints: Sequence[Footprint],
        base: ArrayLike,
        height: ArrayLike,
        names: Sequence[str] = (),
        pad: ArrayLike = 0.0,
    ) -> Prisms:
        """Build from footprints (exterior ring, then holes) and each prism's absolute base and height."""
        vertices: list[FloatArray] = []
        ring_start = [0]
        prism_ring = [0]
        for fp in footprints:
            for ring in fp:
                arr = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
                if arr.shape[0] > 1 and np.array_equal(arr[0], arr[-1]):
                    arr = arr[:-1]
                vertices.append(arr)
                ring_start.append(ring_start[-1] + arr.shape[0])
            prism_ring.append(len(ring_start) - 1)
        count = len(footprints)
        verts = np.ascontiguousarray(np.concatenate(vertices)) if vertices else np.empty((0, 2))
        return cls(
            vertices=verts,
            ring_start=np.asarray(ring_start, dtype=np.int64),
            prism_ring=np.asarray(prism_ring, dtype=np.int64),
            base=np.ascontiguousarray(np.broadcast_to(np.asarray(base, dtype=np.float64), (count,))),
            height=np.ascontiguousarray(np.broadcast_to(np.asarray(height, dtype=np.float64), (count,))),
            pad=np.ascontiguousarray(np.broadcast_to(np.asarray(pad, dtype=np.float64), (count,))),
            names=tuple(names),
        )

    @classmethod
    def empty(cls) -> Prisms:
        """No prisms."""
        return cls.from_footprints([], np.empty(0), np.empty(0))

    @property
    def count(self) -> int:
        """Number of prisms."""
        return int(self.base.shape[0])

    @property
    def top(self) -> FloatArray:
        """Absolute altitude of each top face."""
        return self.base + self.height

    def rings(self, p: int) -> list[FloatArray]:
        """The rings of prism p (exterior first), each (n, 2) and open."""
        return [
            self.vertices[self.ring_start[r] : self.ring_start[r + 1]]
            for r in range(int(self.prism_ring[p]), int(self.prism_ring[p + 1]))
        ]

    def edges(self) -> tuple[FloatArray, IntArray]:
        """Every ring edge as rows (x0, y0, x1, y1), and the offsets (P + 1,) of each prism's edges; cached."""
        if "edges" not in self._cache:
            # a ring of n vertices has n edges, vertex i to i + 1 and its last back to its first
            following = np.arange(1, self.vertices.shape[0] + 1)
            first, ends = self.ring_start[:-1], self.ring_start[1:]
            filled = ends > first
            following[ends[filled] - 1] = first[filled]
            table = np.ascontiguousarray(np.concatenate([self.vertices, self.vertices[following]], axis=1))
            self._cache["edges"] = (table, np.ascontiguousarray(self.ring_start[self.prism_ring]))
        return cast(tuple[FloatArray, IntArray], self._cache["edges"])

    def bounds(self) -> FloatArray:
        """(P, 4) footprint bounding boxes (xmin, ymin, xmax, ymax), not grown by the pad (over all the rings of a
        prism: its holes lie inside its exterior); cached, read-only (the cost model asks at every evaluation)."""
        if self.count == 0:
            return np.empty((0, 4))
        if "bounds" not in self._cache:
            table, offsets = self.edges()
            starts = offsets[:-1]
            lo = np.minimum.reduceat(table[:, :2], starts, axis=0)
            hi = np.maximum.reduceat(table[:, :2], starts, axis=0)
            box = np.ascontiguousarray(np.concatenate([lo, hi], axis=1))
            box.setflags(write=False)
            self._cache["bounds"] = box
        return cast(FloatArray, self._cache["bounds"])

    def subset(self, keep: NDArray[np.bool_] | NDArray[np.intp]) -> Prisms:
        """The prisms selected by a mask or index array."""
        index = np.arange(self.count)[keep]
        return Prisms.from_footprints(
            [self.rings(int(p)) for p in index],
            self.base[index],
            self.height[index],
            names=[self.names[int(p)] for p in index],
            pad=self.pad[index],
        )

    def inflated(self, sideways: float, vertical: float = 0.0) -> Prisms:
        """The prisms grown by ``sideways`` in pad and ``vertical`` below the base and above the top.

        Growing by zero returns the very same object (so results stay bit for bit the same).
        """
        if sideways == 0.0 and vertical == 0.0:
            return self
        grown = Prisms(
            self.vertices,
            self.ring_start,
            self.prism_ring,
            self.base - vertical,
            self.height + 2.0 * vertical,
            self.pad + sideways,
            self.names,
        )
        # the same footprints: share their cached edge table and boxes (computed once for every grown copy)
        object.__setattr__(grown, "_cache", self._cache)
        return grown


def ray_crossings(
    px: ArrayLike, py: ArrayLike, x0: ArrayLike, y0: ArrayLike, x1: ArrayLike, y1: ArrayLike
) -> NDArray[np.bool_]:
    """True where the edge (x0, y0)-(x1, y1) crosses the ray from the point towards +x (broadcast).

    The even-odd rule's half-open test: a point is in a footprint when an odd number of its rings' edges cross
    its ray; horizontal and degenerate edges never cross, and a vertex on the ray counts once.
    """
    px, py, x0, y0, x1, y1 = (np.asarray(v, dtype=np.float64) for v in (px, py, x0, y0, x1, y1))
    straddle = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.asarray(straddle & (px < x_cross))


#: Cell centres tested per block when a footprint's ground is sampled.
_GROUND_BLOCK = 1 << 18


def ground_under(terrain: Terrain, footprint: Footprint) -> tuple[float, float]:
    """Lowest and highest ground under a footprint: every DEM cell whose centre is in it (even-odd over its rings)
    and the cells of its vertices (the sample of the AGL rule)."""
    rings = [np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in footprint]
    verts = np.concatenate(rings)
    vertex_ground = terrain.height_at(verts[:, 0], verts[:, 1], check=False)
    low, high = float(vertex_ground.min()), float(vertex_ground.max())
    edges = np.concatenate([np.concatenate([r, np.roll(r, -1, axis=0)], axis=1) for r in rings])
    gx0, gy0 = terrain.cell_coordinates(*verts.min(axis=0))
    gx1, gy1 = terrain.cell_coordinates(*verts.max(axis=0))
    # column c's centre sits at cell coordinate c + 0.5
    c0, c1 = max(math.ceil(float(gx0) - 0.5), 0), min(math.floor(float(gx1) - 0.5), terrain.width - 1)
    r0, r1 = max(math.ceil(float(gy0) - 0.5), 0), min(math.floor(float(gy1) - 0.5), terrain.height - 1)
    if c0 > c1 or r0 > r1:
        return low, high
    cols = np.arange(c0, c1 + 1)
    xs, _ = terrain.from_cells(cols + 1.0, np.ones(cols.shape[0]))
    per_block = max(1, _GROUND_BLOCK // max(cols.shape[0] * edges.shape[0], 1))
    for r in range(r0, r1 + 1, per_block):
        rows = np.arange(r, min(r + per_block, r1 + 1))
        _, ys = terrain.from_cells(np.ones(rows.shape[0]), rows + 1.0)
        px, py = np.meshgrid(xs, ys)
        cross = ray_crossings(px[..., None], py[..., None], *(edges[:, i] for i in range(4)))
        inside = cross.sum(axis=-1) % 2 == 1
        if inside.any():
            cells = terrain.elevation[rows[:, None], cols[None, :]][inside]
            low, high = min(low, float(cells.min())), max(high, float(cells.max()))
    return low, high


def resolve_limits(
    terrain: Terrain,
    footprints: Sequence[Footprint],
    floor: ArrayLike,
    ceiling: ArrayLike,
    reference: str | Sequence[str],
) -> tuple[FloatArray, FloatArray]:
    """Absolute base and height of each prism from its floor and ceiling, each ``"AGL"`` or ``"AMSL"`` per prism.

    The AGL rule (docs/world.md): a floor given AGL stands on the lowest ground under the footprint, a ceiling
    given AGL on the highest (:func:`ground_under`), so the solid covers the limits wherever the ground is.
    """
    count = len(footprints)
    lo = np.broadcast_to(np.asarray(floor, dtype=np.float64), (count,))
    hi = np.broadcast_to(np.asarray(ceiling, dtype=np.float64), (count,))
    refs = [reference] * count if isinstance(reference, str) else list(reference)
    if len(refs) != count:
        raise ScenarioError(f"resolve_limits: {len(refs)} references for {count} footprints")
    base = np.empty(count)
    top = np.empty(count)
    for p, (fp, ref) in enumerate(zip(footprints, refs, strict=True)):
        kind = ref.upper()
        if kind == "AMSL":
            base[p], top[p] = lo[p], hi[p]
        elif kind == "AGL":
            ground_lo, ground_hi = ground_under(terrain, fp)
            base[p], top[p] = lo[p] + ground_lo, hi[p] + ground_hi
        else:
            raise ScenarioError(f"footprint {p}: altitude reference must be AGL or AMSL, got {ref!r}")
    return base, top - base
