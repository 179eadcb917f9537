"""Prisms as pieces to draw: wall quads, a footprint face with its holes (one outline, or triangles), outlines.

The PNG figures (:mod:`uavplan.plotting`, :mod:`uavplan.local.plots`) and the HTML view (:mod:`uavplan.view`)
draw a prism extruded: a quad per ring edge from base to top, the top face, the footprint's rings as outlines.
A face with holes is drawn as one *keyhole* outline (each hole joined to the rest by a zero-width bridge that
crosses no ring), which a polygon fill and an ear-clipping triangulation both take as a simple polygon.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .world.obstacles import Prisms

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Faces with more vertices than this are drawn as outlines only in the HTML view (ear clipping is quadratic).
MAX_TRIANGULATED = 400


def _area2(ring: FloatArray) -> float:
    """Twice the signed area of a ring (positive counter-clockwise in x, y)."""
    x, y = ring[:, 0], ring[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def oriented_rings(prisms: Prisms, p: int) -> list[FloatArray]:
    """Prism p's rings, the exterior counter-clockwise and the holes clockwise (x, y), open."""
    rings = prisms.rings(p)
    out = []
    for r, ring in enumerate(rings):
        ccw = _area2(ring) > 0
        out.append(ring if ccw == (r == 0) else ring[::-1])
    return out


def walls(prisms: Prisms, p: int) -> FloatArray:
    """(E, 4, 3) one quad per ring edge of prism p, from its base to its top."""
    base, top = float(prisms.base[p]), float(prisms.top[p])
    quads = []
    for ring in prisms.rings(p):
        nxt = np.roll(ring, -1, axis=0)
        lo = np.full((ring.shape[0], 1), base)
        hi = np.full((ring.shape[0], 1), top)
        quads.append(
            np.stack([np.hstack([ring, lo]), np.hstack([nxt, lo]), np.hstack([nxt, hi]), np.hstack([ring, hi])], 1)
        )
    return np.concatenate(quads) if quads else np.zeros((0, 4, 3))


def _crosses(a: FloatArray, b: FloatArray, edges: FloatArray) -> bool:
    """Whether segment a-b properly crosses any edge (rows x0, y0, x1, y1) or passes through an edge's end."""
    s = b - a
    e0, e1 = edges[:, :2], edges[:, 2:]
    d = e1 - e0

    def side(o: FloatArray, v: FloatArray, q: FloatArray) -> FloatArray:
        return np.sign(v[..., 0] * (q[..., 1] - o[..., 1]) - v[..., 1] * (q[..., 0] - o[..., 0]))

    o1, o2 = side(a, s, e0), side(a, s, e1)
    o3, o4 = side(e0, d, a), side(e0, d, b)
    # Edges that share an end with a-b touch it there and do not block the bridge.
    shares = (np.all(e0 == a, 1) | np.all(e0 == b, 1)) | (np.all(e1 == a, 1) | np.all(e1 == b, 1))
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    # An edge end lying on the open bridge (collinear and between a and b) blocks it too.
    t0 = ((e0 - a) @ s) / max(float(s @ s), 1e-300)
    t1 = ((e1 - a) @ s) / max(float(s @ s), 1e-300)
    on0 = (o1 == 0) & (t0 > 0) & (t0 < 1)
    on1 = (o2 == 0) & (t1 > 0) & (t1 < 1)
    return bool(np.any(~shares & (proper | on0 | on1)))


def face_outline(prisms: Prisms, p: int) -> FloatArray:
    """(n, 2) one closed-free outline of prism p's footprint with its holes bridged in (keyhole); open."""
    rings = oriented_rings(prisms, p)
    outline = rings[0]
    if len(rings) == 1:
        return outline
    all_edges = np.concatenate([np.hstack([r, np.roll(r, -1, axis=0)]) for r in rings])
    for hole in rings[1:]:
        # The shortest bridge from a hole vertex to an outline vertex that crosses no ring.
        gaps = np.hypot(hole[:, None, 0] - outline[None, :, 0], hole[:, None, 1] - outline[None, :, 1])
        h, o = 0, int(np.argmin(gaps[0]))  # kept when no bridge is clear (a degenerate footprint): the nearest
        for flat in np.argsort(gaps, axis=None):
            hh, oo = (int(v) for v in np.unravel_index(int(flat), gaps.shape))
            if not _crosses(outline[oo], hole[hh], all_edges):
                h, o = hh, oo
                break
        # Later bridges must not cross this one either.
        all_edges = np.vstack([all_edges, np.concatenate([outline[o], hole[h]])[None]])
        hole_walk = np.roll(hole, -h, axis=0)
        outline = np.vstack([outline[: o + 1], hole_walk, hole_walk[:1], outline[o:]])
    return outline


def triangulate(outline: FloatArray) -> IntArray:
    """(n - 2, 3) triangles (indices into ``outline``) of a simple or keyhole polygon, counter-clockwise, by ear
    clipping; a degenerate rest is fanned."""
    pts = np.asarray(outline, dtype=np.float64)
    if _area2(pts) < 0:
        order = np.arange(pts.shape[0])[::-1]
        return order[triangulate(pts[::-1])]
    idx = list(range(pts.shape[0]))
    tris: list[tuple[int, int, int]] = []
    while len(idx) > 3:
        m = len(idx)
        ring = pts[idx]
        for k in range(m):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % m]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) <= 0.0:
                continue  # reflex or flat corner
            # No other vertex in (or on) the triangle, vertices at its corners (bridge ends) excepted.
            d1 = (b[0] - a[0]) * (ring[:, 1] - a[1]) - (b[1] - a[1]) * (ring[:, 0] - a[0])
            d2 = (c[0] - b[0]) * (ring[:, 1] - b[1]) - (c[1] - b[1]) * (ring[:, 0] - b[0])
            d3 = (a[0] - c[0]) * (ring[:, 1] - c[1]) - (a[1] - c[1]) * (ring[:, 0] - c[0])
            corner = np.all(ring == a, 1) | np.all(ring == b, 1) | np.all(ring == c, 1)
            if np.any((d1 >= 0) & (d2 >= 0) & (d3 >= 0) & ~corner):
                continue
            tris.append((i0, i1, i2))
            idx.pop(k)
            break
        else:
            tris += [(idx[0], idx[j], idx[j + 1]) for j in range(1, m - 1)]
            idx = []
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


__all__ = ["MAX_TRIANGULATED", "face_outline", "oriented_rings", "triangulate", "walls"]
