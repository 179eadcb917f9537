"""A family of hard but feasible generated scenarios (issue 20): rugged terrain, large margins, one winding valley.

Each seed draws a hidden route of six straight legs from start to goal and a rugged, ridged DEM (about 840 m of
relief) with a narrow flat-floored valley along that route. Flying the route 150 m above the floor keeps the
ground clearance (100 m) and the margin (8 m) of the tall cylinders standing beside it, so every map has a
feasible path (:func:`route_waypoints`); off the valley the ground rises hundreds of metres above the band. A map
on which any of 100,000 of the paper's repaired random candidates is feasible is drawn again.
``tests/test_feasibility_rules.py`` and ``benchmarks/hard_maps.py`` use it.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .geometry import Cylinders
from .scenario import SafetyParams, Scenario
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]

WIDTH, HEIGHT = 300, 260
FLOOR = 100.0  # m, the valley floor
ALTITUDE = (100.0, 200.0)  # the band above ground
CLEARANCE = 100.0
MARGIN = 8.0
VALLEY_HALF_WIDTH = 4.0  # cells of flat floor either side of the route
WALL = 8.0  # cells over which the valley's walls rise to the rugged ground


def hidden_route(rng: np.random.Generator, legs: int = 6) -> FloatArray:
    """The valley's centre line: (legs + 1, 2) map points from near (20, 20) to near (280, 240), each leg within
    40° of the start-goal bearing (so the spherical encoding can follow it)."""
    start, goal = np.array([20.0, 20.0]), np.array([WIDTH - 20.0, HEIGHT - 20.0])
    axis = (goal - start) / np.linalg.norm(goal - start)
    normal = np.array([-axis[1], axis[0]])
    along = np.linspace(0.0, 1.0, legs + 1)
    offset = np.concatenate([[0.0], rng.uniform(-70.0, 70.0, legs - 1), [0.0]])
    pts = start + along[:, None] * (goal - start) + offset[:, None] * normal
    for i in range(1, legs):  # keep every leg within 40° of the bearing
        d = pts[i] - pts[i - 1]
        if abs(math.atan2(d @ normal, d @ axis)) > math.radians(40.0):
            offset[i] = offset[i - 1] + np.sign(offset[i] - offset[i - 1]) * math.tan(math.radians(40.0)) * (d @ axis)
            pts[i] = start + along[i] * (goal - start) + offset[i] * normal
    return np.asarray(pts)


def _distance_to_route(xs: FloatArray, ys: FloatArray, route: FloatArray) -> FloatArray:
    """Horizontal distance of every cell centre to the polyline ``route``."""
    best = np.full(xs.shape, np.inf)
    for a, b in itertools.pairwise(route):
        d = b - a
        t = np.clip(((xs - a[0]) * d[0] + (ys - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.hypot(xs - a[0] - t * d[0], ys - a[1] - t * d[1]))
    return best


def rugged_terrain(rng: np.random.Generator, route: FloatArray, source: str = "hardmap") -> Terrain:
    """Sharp peaks and ridges 300-840 m above the floor, cut by a valley along ``route``."""
    ys, xs = np.mgrid[1 : HEIGHT + 1, 1 : WIDTH + 1].astype(np.float64)
    # ridged waves (|sin|, 20-50 cells long) in random directions plus sharp peaks: no flat ground to cross on
    rugged = np.zeros(xs.shape)
    for _ in range(8):
        angle, wavelength, phase = rng.uniform(0.0, np.pi), rng.uniform(20.0, 50.0), rng.uniform(0.0, 2 * np.pi)
        along = (xs * np.cos(angle) + ys * np.sin(angle)) * (2 * np.pi / wavelength)
        rugged += rng.uniform(0.5, 1.0) * np.abs(np.sin(along + phase))
    for _ in range(40):
        cx, cy = rng.uniform(1, WIDTH), rng.uniform(1, HEIGHT)
        sx, sy = rng.uniform(4.0, 15.0, size=2)
        rugged += rng.uniform(0.5, 2.0) * np.exp(-0.5 * (((xs - cx) / sx) ** 2 + ((ys - cy) / sy) ** 2))
    rugged = 300.0 + (rugged - rugged.min()) * (540.0 / max(float(np.ptp(rugged)), 1e-9))
    d = _distance_to_route(xs, ys, route)
    rise = np.clip((d - VALLEY_HALF_WIDTH) / WALL, 0.0, 1.0)
    wall = rise * rise * (3.0 - 2.0 * rise)  # smoothstep: the walls climb from the floor to the rugged ground
    return Terrain(FLOOR + wall * rugged, source=source)


#: Repaired random candidates (the paper's start) a member must not have a feasible one among.
SCREEN = 100_000


def hard_scenario(seed: int, n_waypoints: int = 10) -> Scenario:
    """Member ``seed`` of the family, in flight mode (margin 8 m, ground clearance 100 m).

    A drawn map on which any of :data:`SCREEN` repaired random candidates (the paper's start, 10 waypoints) is
    feasible is drawn again (from the next stream of the seed), so the paper's start finds nothing on every member.
    """
    sc = _member(seed)[0]
    return sc.with_waypoints(n_waypoints) if n_waypoints != sc.n_waypoints else sc


@functools.lru_cache(maxsize=64)
def _member(seed: int) -> tuple[Scenario, FloatArray]:
    """The accepted map of ``seed`` and its hidden route."""
    for attempt in range(100):
        rng = np.random.default_rng([seed, attempt]) if attempt else np.random.default_rng(seed)
        route = hidden_route(rng)
        sc = _draw(rng, route, seed)
        if not _random_start_finds_one(sc, seed):
            break
    return sc, route


def _random_start_finds_one(sc: Scenario, seed: int) -> bool:
    """True when one of :data:`SCREEN` repaired random candidates is feasible."""
    from .problem import PathProblem  # the cost's kernels load with the first map, not with the module

    pb = PathProblem(sc, feasibility_rules=False)
    rng = np.random.default_rng([seed, 1 << 20])
    for _ in range(SCREEN // 20_000):
        if np.isfinite(pb.evaluate(pb.sample_initial(20_000, rng))).any():
            return True
    return False


def _draw(rng: np.random.Generator, route: FloatArray, seed: int) -> Scenario:
    """One map of the family around ``route`` from ``rng``."""
    terrain = rugged_terrain(rng, route, f"hardmap(seed={seed})")
    # Tall cylinders on the valley floor beside the route, clear of it by their radius + UAV size + margin + 4 m.
    rows = []
    for leg in range(route.shape[0] - 1):
        a, b = route[leg], route[leg + 1]
        d = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-d[1], d[0]])
        radius = rng.uniform(3.0, 5.0)
        side = rng.choice([-1.0, 1.0])
        centre = a + rng.uniform(0.3, 0.7) * (b - a) + side * normal * (radius + 1.0 + MARGIN + 4.0)
        rows.append((centre[0], centre[1], FLOOR - 10.0, radius, 2000.0))
    return Scenario(
        name=f"hard:{seed}",
        terrain=terrain,
        start=np.array([route[0, 0], route[0, 1], 150.0]),
        goal=np.array([route[-1, 0], route[-1, 1], 150.0]),
        altitude=ALTITUDE,
        n_waypoints=10,
        obstacles=Cylinders.from_rows(rows),
        safety=SafetyParams(obstacle_margin=MARGIN, ground_clearance=CLEARANCE),
        mode="flight",
    )


def route_waypoints(seed: int, n_waypoints: int = 10) -> FloatArray:
    """The hidden route of member ``seed`` as n interior waypoints 150 m above the floor: a feasible path (the
    witness that the map is feasible)."""
    route = _member(seed)[1]
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], n_waypoints + 2)[1:-1]
    xy = np.column_stack([np.interp(s, cum, route[:, 0]), np.interp(s, cum, route[:, 1])])
    # every vertex of the route must be a waypoint for the path to follow it: put them in, drop the nearest spread
    for vertex in route[1:-1]:
        xy[int(np.argmin(np.hypot(*(xy - vertex).T)))] = vertex
    return np.column_stack([xy, np.full(n_waypoints, 150.0)])


def write_scenario_files(scenario: Scenario, folder: str | os.PathLike[str]) -> Path:
    """A TOML scenario and its .npy DEM for ``scenario`` in ``folder`` (for ``uavplan plan`` and older versions)."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    stem = scenario.name.replace(":", "_")
    np.save(out / f"{stem}.npy", scenario.terrain.elevation)
    obstacles = "".join(
        f"\n[[obstacles]]\ncenter = [{r[0]!r}, {r[1]!r}]\nbase = {r[2]!r}\nradius = {r[3]!r}\nheight = {r[4]!r}\n"
        for r in scenario.obstacles.rows().tolist()
    )
    s = scenario.safety
    text = (
        f'name = "{scenario.name}"\n\n[terrain]\ndem = "{stem}.npy"\n\n[mission]\n'
        f"start = {[float(v) for v in scenario.start]!r}\ngoal = {[float(v) for v in scenario.goal]!r}\n"
        f"altitude = {list(scenario.altitude)!r}\nwaypoints = {scenario.n_waypoints}\n\n"
        f"[safety]\nobstacle_margin = {s.obstacle_margin!r}\nground_clearance = {s.ground_clearance!r}\n{obstacles}"
    )
    path = out / f"{stem}.toml"
    path.write_text(text, encoding="utf-8")
    return path
