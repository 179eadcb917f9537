"""Random dense maps for the spatial-index tests (test_spatial_index.py, test_dense_index.py): one hilly 300 x 240
map, cylinders and prisms scattered over it, paths across it, and the check of the index against brute force."""

from __future__ import annotations

import numpy as np

from uavplan.cost import evaluate_paths, path_violation
from uavplan.geometry import Cylinders, Prisms
from uavplan.scenario import SafetyParams, Scenario
from uavplan.world.terrain import Terrain

W, H = 300, 240


def _hills() -> Terrain:
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    return Terrain(30.0 + 20.0 * np.sin(x / 23.0) * np.cos(y / 17.0), source="hills")


TERRAIN = _hills()


def dense_scenario(
    rows: np.ndarray | None = None,
    prisms: Prisms | None = None,
    *,
    margin: float = 0.0,
    clearance: float | None = None,
    terrain: Terrain = TERRAIN,
    corner: float = 3.0,
    height: float = 120.0,
    altitude: tuple[float, float] = (0.0, 250.0),
    name: str = "dense",
) -> Scenario:
    """A scenario with these cylinder rows and prisms, attached after validation (start/goal may lie inside one),
    from ``corner`` cells inside the map's first corner to as far inside its last, ``height`` m above ground."""
    sc = Scenario(
        name=name,
        terrain=terrain,
        start=np.array([corner, corner, height]),
        goal=np.array([terrain.width - corner, terrain.height - corner, height]),
        altitude=altitude,
        safety=SafetyParams(obstacle_margin=margin, ground_clearance=clearance),
    )
    object.__setattr__(sc, "obstacles", Cylinders.from_rows(np.zeros((0, 5)) if rows is None else rows))
    object.__setattr__(sc, "prisms", Prisms.empty() if prisms is None else prisms)
    return sc


def random_rows(k: int, rng: np.random.Generator, huge: int = 0) -> np.ndarray:
    """``k`` cylinder rows on the ground, ``huge`` of them with boxes over many cells; a few tall, the rest low (a
    dense map a path can still cross by flying over it)."""
    cx = rng.uniform(0.0, W, k)
    cy = rng.uniform(0.0, H, k)
    base = TERRAIN.height_at(np.clip(cx, 1, W), np.clip(cy, 1, H), check=False) - rng.uniform(0.0, 5.0, k)
    radius = rng.uniform(0.5, 4.0, k)
    radius[:huge] = rng.uniform(40.0, 120.0, huge)
    height = np.where(np.arange(k) % max(1, k // 40) == 1, rng.uniform(5.0, 160.0, k), rng.uniform(2.0, 25.0, k))
    height[:huge] = rng.uniform(2.0, 10.0, huge)
    return np.stack([cx, cy, base, radius, height], axis=1)


def footprint(cx: float, cy: float, half: float, turn: float, kind: int) -> list[np.ndarray]:
    """A square (kind 0), an L (kind 1) or a square with a square hole (kind 2), turned by ``turn`` radians."""
    if kind == 1:
        ring = np.array([[-1, -1], [1, -1], [1, 0], [0, 0], [0, 1], [-1, 1]], dtype=np.float64)
    else:
        ring = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    rings = [ring]
    if kind == 2:
        rings.append(0.4 * ring[::-1])
    return [np.array([cx, cy]) + half * r @ rot.T for r in rings]


def random_prisms(p: int, rng: np.random.Generator, huge: int = 0) -> Prisms:
    """``p`` prisms of the three footprint kinds on the ground, ``huge`` of them over many cells; a few tall."""
    cx, cy = rng.uniform(0.0, W, p), rng.uniform(0.0, H, p)
    half = rng.uniform(0.5, 4.0, p)
    half[:huge] = rng.uniform(40.0, 100.0, huge)
    fps = [footprint(cx[i], cy[i], half[i], rng.uniform(0, np.pi), int(rng.integers(0, 3))) for i in range(p)]
    base = TERRAIN.height_at(np.clip(cx, 1, W), np.clip(cy, 1, H), check=False) - rng.uniform(0.0, 5.0, p)
    height = np.where(np.arange(p) % max(1, p // 40) == 1, rng.uniform(5.0, 160.0, p), rng.uniform(2.0, 25.0, p))
    height[:huge] = rng.uniform(2.0, 10.0, huge)
    return Prisms.from_footprints(fps, base, height, pad=rng.uniform(0.0, 1.0, p))


def dense_paths(m: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 6, 3) waypoints: random over the map, and half of them short paths along the diagonal, as a converged
    search gives (so that not every path hits), a quarter of those low, in the low obstacles' rings."""
    w = np.stack([rng.uniform(1.0, W, (m, 6)), rng.uniform(1.0, H, (m, 6)), rng.uniform(0.0, 250.0, (m, 6))], axis=2)
    near = np.linspace(3.0, W - 3.0, 6)[None, :] + rng.normal(0.0, 4.0, (m // 2, 6))
    w[: m // 2, :, 0] = np.clip(near, 1.0, W)
    w[: m // 2, :, 1] = np.clip(near * (H / W), 1.0, H)
    w[: m // 4, :, 2] = rng.uniform(20.0, 45.0, (m // 4, 6))
    return w


def assert_index_same(sc: Scenario, w: np.ndarray) -> None:
    """Cost and violation with the indexes and without them: identical arrays (totals bit for bit)."""
    a = evaluate_paths(sc, w, backend="numba", check=False, index="none")
    b = evaluate_paths(sc, w, backend="numba", check=False, index="auto")
    for name in ("total", "length", "threat", "altitude", "smoothness"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    va = path_violation(sc, w, backend="numba", check=False, index="none")
    vb = path_violation(sc, w, backend="numba", check=False, index="auto")
    for name in ("keep_out", "below", "above"):
        np.testing.assert_array_equal(getattr(vb, name), getattr(va, name), err_msg=name)
