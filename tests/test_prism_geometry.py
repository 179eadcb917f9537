"""The prism geometry of geometry.py (footprint distance, segment approach, depth) against shapely, and the AGL
rule of world.obstacles.resolve_limits against a brute-force sample of the DEM."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import geometry
from uavplan.errors import ScenarioError
from uavplan.geometry import Prisms
from uavplan.world.obstacles import ground_under, resolve_limits
from uavplan.world.terrain import Terrain

shapely = pytest.importorskip("shapely")
from shapely.geometry import LineString, Point, Polygon  # noqa: E402


def _star(rng: np.random.Generator, centre: tuple[float, float], r_lo: float, r_hi: float, n: int) -> np.ndarray:
    """A star-shaped (usually concave) ring of n vertices with radii in [r_lo, r_hi]."""
    angles = (np.arange(n) + rng.uniform(0.0, 0.8, n)) * (2 * np.pi / n)  # jittered, no wide gap
    radii = rng.uniform(r_lo, r_hi, n)
    return np.stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)], axis=1)


def _convex(rng: np.random.Generator, centre: tuple[float, float], radius: float, n: int) -> np.ndarray:
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    return np.stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)], axis=1)


def _footprints(rng: np.random.Generator) -> list[list[np.ndarray]]:
    """Convex, concave, holed, with a repeated vertex (a degenerate edge), closed ring, and a thin sliver."""
    convex = [_convex(rng, (20.0, 20.0), 8.0, 7)]
    concave = [_star(rng, (50.0, 25.0), 4.0, 12.0, 14)]
    holed = [_star(rng, (30.0, 60.0), 10.0, 14.0, 11), _star(rng, (30.0, 60.0), 2.0, 6.0, 8)]
    two_holes = [
        np.array([[60.0, 50.0], [90.0, 50.0], [90.0, 80.0], [60.0, 80.0]]),
        np.array([[63.0, 53.0], [72.0, 53.0], [72.0, 77.0], [63.0, 77.0]]),
        np.array([[78.0, 60.0], [86.0, 60.0], [82.0, 70.0]]),
    ]
    ring = _star(rng, (80.0, 15.0), 3.0, 9.0, 9)
    degenerate = [np.concatenate([ring[:3], ring[2:3], ring[2:3], ring[3:], ring[:1]])]  # repeats + closing vertex
    sliver = [np.array([[5.0, 85.0], [45.0, 86.0], [5.0, 85.5]])]
    return [convex, concave, holed, two_holes, degenerate, sliver]


def _shapely(fp: list[np.ndarray]) -> Polygon:
    rings = [r[:-1] if np.array_equal(r[0], r[-1]) else r for r in fp]
    return Polygon(rings[0], rings[1:])


@pytest.fixture(scope="module")
def prisms() -> tuple[Prisms, list[Polygon]]:
    rng = np.random.default_rng(2201)
    fps = _footprints(rng)
    polys = [_shapely(fp) for fp in fps]
    assert all(p.is_valid for p in polys)
    pr = Prisms.from_footprints(
        fps, base=np.linspace(100.0, 150.0, len(fps)), height=80.0, pad=np.linspace(0.0, 3.0, len(fps))
    )
    return pr, polys


def test_footprint_distance_matches_shapely(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, polys = prisms
    rng = np.random.default_rng(1)
    pts = rng.uniform(-5.0, 100.0, (600, 2))
    # points on vertices and edge midpoints too (distance 0)
    pts = np.concatenate([pts, pr.vertices, 0.5 * (pr.vertices[:-1] + pr.vertices[1:])])
    got = geometry.footprint_distance(pr, pts[:, 0], pts[:, 1])
    assert got.shape == (pts.shape[0], pr.count)
    for p, poly in enumerate(polys):
        want = np.array([poly.boundary.distance(Point(q)) for q in pts])
        inside = np.array([poly.contains(Point(q)) for q in pts])
        np.testing.assert_allclose(np.abs(got[:, p]), want, atol=1e-9)
        off = want > 1e-9  # on the boundary the sign is either
        assert np.array_equal(got[off, p] < 0, inside[off])


def test_inside_and_clearance_of_points(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, polys = prisms
    rng = np.random.default_rng(2)
    pts = np.stack([rng.uniform(-5, 100, 800), rng.uniform(-5, 100, 800), rng.uniform(80, 260, 800)], axis=1)
    inside = geometry.inside_prisms(pr, pts[:, 0], pts[:, 1], pts[:, 2])
    clear = geometry.prism_clearance(pts, pr)
    for p, poly in enumerate(polys):
        planar = np.array([poly.distance(Point(q)) for q in pts[:, :2]])  # 0 inside the footprint
        in_band = (pts[:, 2] >= pr.base[p]) & (pts[:, 2] <= pr.top[p])
        assert np.array_equal(inside[:, p], (planar <= pr.pad[p]) & in_band)
        outside = planar > pr.pad[p] + 1e-9
        vertical = np.maximum(pr.base[p] - pts[:, 2], pts[:, 2] - pr.top[p])
        want = np.hypot(planar - pr.pad[p], np.maximum(vertical, 0.0))
        np.testing.assert_allclose(clear[outside, p], want[outside], atol=1e-9)
        assert np.all(clear[inside[:, p], p] <= 0.0)
    for i in np.flatnonzero(inside.any(axis=1))[:20]:
        assert geometry.first_prism_holding(pr, *pts[i]) == int(np.flatnonzero(inside[i])[0])
    assert geometry.first_prism_holding(pr, -50.0, -50.0, 120.0) is None


def _band_part(a: np.ndarray, b: np.ndarray, base: float, top: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The horizontal part of a -> b inside [base, top] (an independent clip), or None."""
    dz = b[2] - a[2]
    if dz == 0.0:
        return (a[:2], b[:2]) if base <= a[2] <= top else None
    t0, t1 = sorted(((base - a[2]) / dz, (top - a[2]) / dz))
    t0, t1 = max(t0, 0.0), min(t1, 1.0)
    if t0 > t1:
        return None
    return a[:2] + t0 * (b[:2] - a[:2]), a[:2] + t1 * (b[:2] - a[:2])


def _random_segments(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.stack([rng.uniform(-5, 100, count), rng.uniform(-5, 100, count), rng.uniform(60, 260, count)], axis=1)
    b = a + np.concatenate([rng.normal(0.0, 25.0, (count, 2)), rng.normal(0.0, 60.0, (count, 1))], axis=1)
    b[:40, 2] = a[:40, 2]  # level segments
    b[40:60] = a[40:60]  # zero-length segments
    b[60:80, :2] = a[60:80, :2]  # vertical segments
    return a, b


def test_segment_approach_matches_shapely(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, polys = prisms
    rng = np.random.default_rng(3)
    a, b = _random_segments(rng, 700)
    in_band, d = geometry.segment_prism_approach(pr, a, b)
    hit = geometry.segments_hit_prisms(pr, a, b)
    assert in_band.shape == d.shape == (a.shape[0], pr.count)
    want_hit = np.zeros(a.shape[0], dtype=bool)
    for p, poly in enumerate(polys):
        for i in range(a.shape[0]):
            part = _band_part(a[i], b[i], pr.base[p], pr.top[p])
            assert in_band[i, p] == (part is not None)
            if part is None:
                assert d[i, p] == np.inf
                continue
            shape = Point(part[0]) if np.array_equal(*part) else LineString(part)
            want = shape.distance(poly)
            assert abs(d[i, p] - want) <= 1e-9, (i, p, d[i, p], want)
            assert (d[i, p] == 0.0) == shape.intersects(poly) or want < 1e-12
            want_hit[i] |= want <= pr.pad[p]
    assert np.array_equal(hit, want_hit)
    assert hit.any() and not hit.all()


def test_segment_approach_broadcasts_and_handles_no_prisms(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, _ = prisms
    rng = np.random.default_rng(4)
    a, b = _random_segments(rng, 60)
    in_band, d = geometry.segment_prism_approach(pr, a.reshape(3, 20, 3), b.reshape(3, 20, 3))
    flat_band, flat_d = geometry.segment_prism_approach(pr, a, b)
    assert np.array_equal(in_band.reshape(60, -1), flat_band)
    assert np.array_equal(d.reshape(60, -1), flat_d)
    none = Prisms.empty()
    assert geometry.segment_prism_approach(none, a, b)[1].shape == (60, 0)
    assert not geometry.segments_hit_prisms(none, a, b).any()
    assert geometry.segments_prism_depth(none, a, b).shape == (60, 0)
    assert geometry.footprint_distance(none, a[:, 0], a[:, 1]).shape == (60, 0)


def test_prism_depth(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, polys = prisms
    rng = np.random.default_rng(5)
    a, b = _random_segments(rng, 400)
    depth = geometry.segments_prism_depth(pr, a, b)
    in_band, d = geometry.segment_prism_approach(pr, a, b)
    hit = in_band & (d <= pr.pad)
    assert np.array_equal(depth > 0.0, hit)
    assert np.all(depth[hit] >= geometry.DEPTH_FLOOR)
    # against a dense sample of the segment's points (shapely's distance to the footprint and its boundary)
    t = np.linspace(0.0, 1.0, 401)
    convex = 0  # the first footprint is convex: the search finds the deepest point there
    for i in np.flatnonzero(hit[:, convex])[:25]:
        pts = a[i] + t[:, None] * (b[i] - a[i])
        poly = polys[convex]
        sd = np.array(
            [(-1.0 if poly.contains(Point(q)) else 1.0) * poly.boundary.distance(Point(q)) for q in pts[:, :2]]
        )
        sample = np.minimum(pr.pad[convex] - sd, np.minimum(pts[:, 2] - pr.base[convex], pr.top[convex] - pts[:, 2]))
        assert depth[i, convex] >= sample.max() - 1e-6
        assert depth[i, convex] <= sample.max() + np.linalg.norm(b[i] - a[i]) / 400 + 1e-9


def test_inflated_prisms_grow_pad_and_band(prisms: tuple[Prisms, list[Polygon]]) -> None:
    pr, _ = prisms
    grown = pr.inflated(2.0, 3.0)
    assert np.array_equal(grown.pad, pr.pad + 2.0)
    assert np.array_equal(grown.base, pr.base - 3.0)
    assert np.array_equal(grown.top, pr.top + 3.0)
    assert pr.inflated(0.0) is pr


def _terrain(metric: bool) -> Terrain:
    rng = np.random.default_rng(6)
    elev = rng.uniform(0.0, 100.0, (30, 40))
    return Terrain(elev, source="random", cell_size_m=5.0 if metric else None, metric=metric)


@pytest.mark.parametrize("metric", [False, True])
def test_ground_under_is_the_agl_sample(metric: bool) -> None:
    terrain = _terrain(metric)
    scale = 5.0 if metric else 1.0
    rng = np.random.default_rng(7)
    for _ in range(10):
        fp = [_star(rng, (20.0 * scale, 15.0 * scale), 2.0 * scale, 9.0 * scale, 9)]
        poly = _shapely(fp)
        xs, ys = terrain.cell_centres()
        gx, gy = np.meshgrid(xs, ys)
        inside = np.array([poly.contains(Point(x, y)) for x, y in zip(gx.ravel(), gy.ravel(), strict=True)])
        sample = np.concatenate([terrain.elevation.ravel()[inside], terrain.height_at(*fp[0].T, check=False)])
        assert ground_under(terrain, fp) == (float(sample.min()), float(sample.max()))


def test_resolve_limits_agl_and_amsl() -> None:
    terrain = _terrain(False)
    square = np.array([[5.0, 5.0], [12.0, 5.0], [12.0, 11.0], [5.0, 11.0]])
    fps = [[square], [np.array([[20.0, 3.0], [30.0, 9.0], [22.0, 20.0]])]]
    base, height = resolve_limits(terrain, fps, floor=[10.0, 300.0], ceiling=[50.0, 400.0], reference=["AGL", "amsl"])
    lo, hi = ground_under(terrain, fps[0])
    assert base[0] == 10.0 + lo and base[0] + height[0] == 50.0 + hi
    assert base[1] == 300.0 and height[1] == 100.0
    # a building: from the lowest ground under it to the highest + its height
    b, h = resolve_limits(terrain, fps[:1], 0.0, 12.0, "AGL")
    assert b[0] == lo and b[0] + h[0] == hi + 12.0
    with pytest.raises(ScenarioError, match="AGL or AMSL"):
        resolve_limits(terrain, fps, 0.0, 1.0, "WGS84")


def test_special_segments_match_shapely() -> None:
    """Segments along an edge, through a vertex, touching a vertex, ending on an edge, and inside a hole."""
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    hole = np.array([[3.0, 3.0], [7.0, 3.0], [7.0, 7.0], [3.0, 7.0]])
    pr = Prisms.from_footprints([[square, hole]], 0.0, 100.0)
    poly = Polygon(square, [hole])
    cases = [
        ((2.0, 0.0), (8.0, 0.0)),  # along an edge
        ((-5.0, 0.0), (15.0, 0.0)),  # along an edge, beyond both ends
        ((-5.0, -5.0), (15.0, 15.0)),  # through two vertices and the hole
        ((-5.0, 5.0), (0.0, 10.0)),  # ending on a vertex
        ((-5.0, 15.0), (5.0, 5.0)),  # through a vertex into the hole
        ((-3.0, 13.0), (13.0, 13.0)),  # parallel above, 3 away
        ((4.0, 4.0), (6.0, 6.0)),  # inside the hole: outside the footprint, 1 from the hole's edge
        ((5.0, 5.0), (5.0, 5.0)),  # a point in the hole
        ((12.0, 5.0), (12.0, 5.0)),  # a point 2 outside
        ((-2.0, -2.0), (-1.0, -1.0)),  # pointing at a corner
    ]
    a = np.array([[*p, 50.0] for p, _ in cases])
    b = np.array([[*q, 50.0] for _, q in cases])
    _, d = geometry.segment_prism_approach(pr, a, b)
    for i, (p, q) in enumerate(cases):
        shape = Point(p) if p == q else LineString([p, q])
        assert abs(d[i, 0] - shape.distance(poly)) <= 1e-12, (p, q, d[i, 0], shape.distance(poly))


def test_numba_prism_kernels_equal_the_numpy_reference(prisms: tuple[Prisms, list[Polygon]]) -> None:
    from uavplan._optional import numba_module

    kernels = numba_module("_prism_numba")
    if kernels is None:
        pytest.skip("numba not importable")
    pr, _ = prisms
    rng = np.random.default_rng(8)
    a, b = _random_segments(rng, 300)
    in_band, d = geometry.segment_prism_approach(pr, a, b)
    depth = geometry.segments_prism_depth(pr, a, b)
    pts = a[:, :2]
    signed = geometry.footprint_distance(pr, pts[:, 0], pts[:, 1])
    table, offsets = pr.edges()
    s = b - a
    for i in range(a.shape[0]):
        for p in range(pr.count):
            e0, e1 = int(offsets[p]), int(offsets[p + 1])
            got = kernels.prism_gap(*a[i], *s[i], table, e0, e1, pr.base[p], pr.top[p])
            assert (got < 0.0) == (not in_band[i, p])
            if in_band[i, p]:
                assert got == d[i, p]
            assert kernels.signed_footprint_distance(table, e0, e1, *pts[i]) == signed[i, p]
            got_depth = kernels.prism_depth(
                *a[i], *s[i], table, e0, e1, pr.base[p], pr.top[p], pr.pad[p], geometry.DEPTH_STEPS,
                geometry.DEPTH_FLOOR,
            )  # fmt: skip
            assert got_depth == depth[i, p]
