"""Repair with prisms: the exact blocked intervals of x and y lines through grown footprints, and repaired
waypoints outside every keep-out solid."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uavplan import geometry
from uavplan.geometry import Prisms
from uavplan.repair import infeasible_waypoints, prism_line_blocks, repair_waypoints
from uavplan.scenario import SafetyParams, Scenario, default_scenario


def _footprints(rng: np.random.Generator, count: int, lo: float, hi: float) -> list[list[np.ndarray]]:
    """Random star-shaped (often concave) footprints, some with a hole, some with a repeated vertex, and some
    axis-aligned boxes (edges along and across the repair lines)."""
    out = []
    for i in range(count):
        cx, cy = rng.uniform(lo, hi, 2)
        if i % 4 == 3:
            w, h = rng.uniform(5, 20, 2)
            out.append([np.array([[cx - w, cy - h], [cx + w, cy - h], [cx + w, cy + h], [cx - w, cy + h]])])
            continue
        n = int(rng.integers(3, 10))
        ang = (np.arange(n) + rng.uniform(0, 0.8, n)) * 2 * np.pi / n
        rad = rng.uniform(6, 25, n)
        ring = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=1)
        fp = [ring]
        if i % 3 == 1:
            fp.append(np.stack([cx + 3 * np.cos(ang[:4]), cy + 3 * np.sin(ang[:4])], axis=1))
        if i % 5 == 2:
            fp[0] = np.concatenate([ring[:3], ring[2:]])  # a degenerate edge
        out.append(fp)
    return out


@pytest.mark.parametrize("axis", [0, 1])
def test_line_blocks_are_exactly_within_the_pad(axis: int) -> None:
    rng = np.random.default_rng(23 + axis)
    fps = _footprints(rng, 12, 30.0, 170.0)
    pr = Prisms.from_footprints(fps, 0.0, 100.0, pad=rng.uniform(0.0, 6.0, len(fps)))
    across = np.concatenate([rng.uniform(0.0, 200.0, 60), pr.vertices[:10, 1 - axis]])  # lines through vertices too
    lo, hi = prism_line_blocks(pr, across, axis)
    s = np.linspace(0.0, 200.0, 4001)
    for m, q in enumerate(across):
        pts = np.zeros((s.shape[0], 2))
        pts[:, axis], pts[:, 1 - axis] = s, q
        gap = (geometry.footprint_distance(pr, pts[:, 0], pts[:, 1]) - pr.pad).min(axis=1)
        blocked = ((s[:, None] >= lo[m]) & (s[:, None] <= hi[m])).any(axis=1)
        clear = np.abs(gap) > 1e-7  # away from a boundary the two must agree
        assert np.array_equal(blocked[clear], gap[clear] < 0.0), (m, q)
        # the ends of the blocked intervals lie on the grown boundary (or at a vertex on the line)
        used = np.isfinite(lo[m]) & (hi[m] > lo[m])
        for end in np.concatenate([lo[m][used], hi[m][used]]):
            point = np.zeros(2)
            point[axis], point[1 - axis] = end, q
            assert (geometry.footprint_distance(pr, point[0], point[1]) - pr.pad).min() <= 1e-7


def _prism_scenario(seed: int, margin: float) -> Scenario:
    sc = default_scenario(10)
    rng = np.random.default_rng(seed)
    fps = _footprints(rng, 14, 30.0, 300.0)
    ground = [float(sc.terrain.height_at(*fp[0].mean(axis=0))) for fp in fps]
    pr = Prisms.from_footprints(fps, np.array(ground) - 20.0, rng.uniform(100.0, 260.0, len(fps)))
    out = replace(sc, safety=SafetyParams(obstacle_margin=margin), mode="flight")
    object.__setattr__(out, "prisms", pr)
    return out


@pytest.mark.parametrize("operator", ["x", "y", "z"])
@pytest.mark.parametrize("margin", [0.0, 5.0])
def test_repaired_waypoints_leave_prisms_and_cylinders(operator: str, margin: float) -> None:
    sc = _prism_scenario(7, margin)
    rng = np.random.default_rng(3)
    (x0, x1), (y0, y1) = sc.terrain.x_range, sc.terrain.y_range
    m, n = 400, sc.n_waypoints
    w = np.stack([rng.uniform(x0, x1, (m, n)), rng.uniform(y0, y1, (m, n)), rng.uniform(100, 200, (m, n))], axis=2)
    bad = infeasible_waypoints(sc, w)
    inside_prism = geometry.inside_prisms(
        sc.keep_out_prisms(), w[..., 0], w[..., 1], geometry.absolute(sc.terrain, w)[..., 2]
    ).any(axis=-1)
    assert inside_prism.sum() > 50 and (bad & ~inside_prism).any()  # both kinds to repair
    fixed = repair_waypoints(sc, w, operator, np.random.default_rng(9))
    untouched = ~bad
    np.testing.assert_array_equal(fixed[untouched], w[untouched])
    if operator == "z":
        # every lifted waypoint is above each solid covering it; the rest moved along x or y
        lifted = bad & (fixed[..., 2] != w[..., 2])
        assert lifted.any()
    still = infeasible_waypoints(sc, fixed)
    assert not still.any(), int(still.sum())
    if operator != "z":
        axis = 0 if operator == "x" else 1
        np.testing.assert_array_equal(fixed[..., 1 - axis], w[..., 1 - axis])
        np.testing.assert_array_equal(fixed[..., 2], w[..., 2])
        # horizontally clear of every grown footprint, whatever the height
        gap = geometry.footprint_distance(sc.keep_out_prisms(), fixed[bad][:, 0], fixed[bad][:, 1])
        assert np.all(gap >= sc.keep_out_prisms().pad - 1e-9)


def test_cylinder_only_repair_is_unchanged_by_an_empty_prism_set() -> None:
    sc = default_scenario(10)
    rng = np.random.default_rng(5)
    (x0, x1), (y0, y1) = sc.terrain.x_range, sc.terrain.y_range
    w = np.stack([rng.uniform(x0, x1, (300, 10)), rng.uniform(y0, y1, (300, 10)), rng.uniform(100, 200, (300, 10))], 2)
    for operator in ("x", "y", "z"):
        for backend in ("auto", "numpy"):
            a = repair_waypoints(sc, w, operator, np.random.default_rng(1), backend=backend)  # type: ignore[arg-type]
            b = repair_waypoints(
                replace(sc, prisms=Prisms.empty()),
                w,
                operator,
                np.random.default_rng(1),
                backend=backend,  # type: ignore[arg-type]
            )
            np.testing.assert_array_equal(a, b)
