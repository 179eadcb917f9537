"""The DWA's static solids near the UAV: one kind (cylinders or prisms) with its spatial index, measured by the
kernels of :mod:`._solids_numba` over only the solids in reach (and of those, only the points a box test cannot
dismiss), never a rollout points x every-obstacle table.

The numbers are those of :func:`uavplan.geometry.cylinder_gaps` / :func:`uavplan.geometry.prism_gaps` over the same
solids, bit for bit wherever they decide anything (tests/test_dwa_dense.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geometry import Cylinders, Prisms
from ..spatial_index import GridIndex
from . import _solids_numba as kernels

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_NO_EDGES = np.zeros((0, 4))
_NO_OFFSETS = np.zeros(1, dtype=np.int64)


def coordinate_slack(*values: FloatArray) -> float:
    """Far above the rounding of coordinates this large: the margin of every box test of the kernels."""
    scale = 1.0 + max((float(np.max(np.abs(v))) for v in values if v.size), default=0.0)
    return 1e-9 * scale + 1e-9


def reference_violations(
    gaps: tuple[FloatArray, FloatArray], gaps_now: tuple[FloatArray, FloatArray], inflate: float
) -> tuple[FloatArray, float, FloatArray]:
    """The numpy reference of :meth:`StaticSolids.violations` (the DWA's computation before the kernels).

    From the sideways and vertical gaps to static solids (cylinders or prisms) of the rollout points (S, K, C)
    and of the current position (C,): each sample's worst violation of the ``inflate`` distance, the current one,
    and each sample's clearance to each solid over its rollout (S, C)."""
    side, vertical = gaps
    fam = np.minimum(inflate - side, inflate - vertical).max(axis=(1, 2))
    side0, vertical0 = gaps_now
    worst = float(np.minimum(inflate - side0, inflate - vertical0).max())
    return fam, worst, np.hypot(np.maximum(side, 0.0), np.maximum(vertical, 0.0)).min(axis=1)


@dataclass(frozen=True)
class NearSet:
    """The solids listed within reach of the UAV (ascending ids) and their gaps at its position."""

    ids: IntArray
    side: FloatArray
    vertical: FloatArray


class StaticSolids:
    """Solids of one kind as the kernels read them: ``geo`` (cx, cy, radius per cylinder; xmin, ymin, xmax, ymax,
    pad per prism), base and top altitudes, the prisms' edge table, and the spatial index over them."""

    def __init__(
        self,
        kind: int,
        geo: FloatArray,
        base: FloatArray,
        top: FloatArray,
        index: GridIndex,
        source: Cylinders | Prisms,
        edges: tuple[FloatArray, IntArray] = (_NO_EDGES, _NO_OFFSETS),
    ) -> None:
        self.kind = kind
        self.source = source  #: the solids these arrays are read from
        self.geo = np.ascontiguousarray(geo, dtype=np.float64)
        self.base = np.ascontiguousarray(base, dtype=np.float64)
        self.top = np.ascontiguousarray(top, dtype=np.float64)
        self.index = index
        self.edges, self.offsets = (np.ascontiguousarray(a) for a in edges)
        self.count = int(self.base.shape[0])
        self._slack = self.slack
        #: the solids as every kernel takes them first
        self._args = (self.kind, self.geo, self.base, self.top, self.offsets, self.edges)
        # scratch of the near query: marks, ids and gaps
        self._mark = np.zeros(self.count, dtype=np.bool_)
        self._out = np.empty(self.count, dtype=np.int64)
        self._side = np.empty(self.count)
        self._vertical = np.empty(self.count)

    @classmethod
    def of_cylinders(cls, cyl: Cylinders, index: GridIndex) -> StaticSolids:
        """The cylinders (their solids: radius, base to top)."""
        return cls(
            kernels.CYLINDER,
            np.stack([cyl.cx, cyl.cy, cyl.radius], axis=1).reshape(-1, 3),
            cyl.base,
            cyl.top,
            index,
            cyl,
        )

    @classmethod
    def of_prisms(cls, pr: Prisms, index: GridIndex) -> StaticSolids:
        """The prisms (their solids: footprint grown by the pad, base to top)."""
        geo = np.concatenate([pr.bounds(), pr.pad[:, None]], axis=1).reshape(-1, 5)
        edges = pr.edges() if pr.count else (_NO_EDGES, _NO_OFFSETS)
        return cls(kernels.PRISM, geo, pr.base, pr.top, index, pr, edges)

    @property
    def slack(self) -> float:
        """The margin of the box tests for these solids' coordinates."""
        return coordinate_slack(self.geo[:, :4] if self.kind == kernels.PRISM else self.geo[:, :2], self.base, self.top)

    def near(self, p: FloatArray, reach: float) -> NearSet | None:
        """The solids whose horizontal gap at p is at most ``reach`` (of those the index lists within it; all without
        the index) with their gaps at p (``cylinder_gaps`` / ``prism_gaps``), or None when there is none."""
        if self.count == 0:
            return None
        n = kernels.near_solids(
            *self._args,
            *self.index.kernel_args()[:3],
            float(p[0]),
            float(p[1]),
            float(p[2]),
            reach,
            self._slack,
            self._mark,
            self._out,
            self._side,
            self._vertical,
        )
        if n == 0:
            return None
        return NearSet(self._out[:n].copy(), self._side[:n].copy(), self._vertical[:n].copy())

    def violations(
        self, pts: FloatArray, got: NearSet, inflate: float, far: float, influence: float = 1.0
    ) -> tuple[FloatArray, float, FloatArray, FloatArray]:
        """Each rollout's worst violation of the ``inflate`` distance (S,), the current one at p, each rollout's
        clearance to each solid (S, C), as :func:`reference_violations` from the gaps (exact where the violation is
        positive and where the clearance is at most ``far``; the others: below 0, above ``far``), and the
        proximity cost of each clearance, ``dwa._proximity(clear - inflate, influence)`` (S, C), exact (``far``
        must be beyond inflate + influence)."""
        ids = got.ids
        fam = np.empty(pts.shape[0])
        clear = np.empty((pts.shape[0], ids.shape[0]))
        prox = np.empty((pts.shape[0], ids.shape[0]))
        kernels.rollout_solids(
            *self._args,
            np.ascontiguousarray(pts, dtype=np.float64),
            ids,
            inflate,
            far,
            influence,
            self._slack,
            fam,
            clear,
            prox,
        )
        worst = float(np.minimum(inflate - got.side, inflate - got.vertical).max())
        return fam, worst, clear, prox

    def violated(self, pts: FloatArray, p: FloatArray, inflate: float) -> NDArray[np.bool_]:
        """For each row of points (R, L, 3) around p: whether one comes closer than ``inflate`` both sideways and
        vertically to a solid (``(side < inflate) & (vertical < inflate)`` anywhere)."""
        reach = float(np.max(np.hypot(pts[..., 0] - p[0], pts[..., 1] - p[1]))) + inflate + self._slack
        got = self.near(p, reach)
        if got is None:
            return np.zeros(pts.shape[0], dtype=bool)
        fam = self.violations(pts, got, inflate, inflate + self._slack)[0]
        return np.asarray(fam > 0.0)

    def first_touched(self, pts: FloatArray, gap: float, start: int) -> int:
        """The first solid from ``start`` on that a point of ``pts`` (M, 3) comes closer to than ``gap`` sideways and
        vertically (the test of the pushes out of the solids), or -1."""
        if self.count == 0 or pts.shape[0] == 0:
            return -1
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        slack = coordinate_slack(pts, self.geo[:, :2])
        return int(kernels.first_touched(*self._args, pts, gap, slack, start))

    def least_clearances(self, pos: FloatArray, per_point: FloatArray) -> FloatArray:
        """Each solid's least signed clearance (``cylinder_clearance`` / ``prism_clearance``) over the points
        ``pos`` (N, 3); ``per_point`` (N,) is lowered in place to each point's least over these solids too."""
        per_solid = np.full(self.count, np.inf)
        if self.count and pos.shape[0]:
            slack = coordinate_slack(pos, self.geo[:, :2], self.base, self.top)
            pos = np.ascontiguousarray(pos, dtype=np.float64)
            kernels.least_clearances(*self._args, pos, slack, per_point, per_solid)
        return per_solid
