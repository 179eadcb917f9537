"""The numpy cubic smoothing spline against csaps (its reference), against its own definition, and in the
flight-path smoothing of a paper:1 plan."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from csaps import CubicSmoothingSpline  # the `test` extra: the implementation the spline replaced

from uavplan import trajectory
from uavplan.scenario import paper_scenario
from uavplan.spline import PiecewiseCubic, smoothing_spline

#: Largest difference to csaps, relative to the data's magnitude, seen on these cases: 4e-11 at p = 0 (the
#: system 6·QᵀW⁻¹Q is ill-conditioned there and both solvers round differently), ≤ 6e-14 for p > 0.
REL_TOL = 1e-9
PARAMETERS = (0.0, 0.3, 0.95, 0.995, 0.9995, 1.0)


def _case(rng: np.random.Generator, n: int, trajectory_weights: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sites, (n, 3) data and weights: the node index with smooth_polyline's weights, or random sites and weights."""
    y = np.cumsum(rng.normal(scale=50.0, size=(n, 3)), axis=0) + 200.0
    if trajectory_weights:
        x = np.arange(1.0, n + 1.0)
        w = np.ones(n)
        w[[0, -1]] = 1e6
    else:
        x = np.cumsum(rng.uniform(0.05, 3.0, n))
        w = rng.uniform(0.01, 10.0, n)
    return x, y, w


@pytest.mark.parametrize("trajectory_weights", [True, False])
def test_smoothing_spline_equals_csaps(trajectory_weights: bool) -> None:
    rng = np.random.default_rng(10 + trajectory_weights)
    for n in range(2, 41):
        x, y, w = _case(rng, n, trajectory_weights)
        # inside, at the sites and the breaks' both sides, and extrapolated from the end pieces
        t = np.concatenate([np.linspace(x[0] - 0.7, x[-1] + 0.7, 501), x, np.nextafter(x, -np.inf)])
        scale = np.abs(y).max()
        for p in PARAMETERS:
            want = CubicSmoothingSpline(x, y.T, weights=w, smooth=p)(t).T
            got = smoothing_spline(x, y, w, p)(t)
            assert got.shape == want.shape == (t.shape[0], 3)
            err = np.abs(got - want).max() / scale
            assert err <= REL_TOL, (n, p, err)


def test_scalar_data_and_default_weights_as_csaps() -> None:
    rng = np.random.default_rng(3)
    x, y = np.sort(rng.uniform(0.0, 10.0, 9)), rng.normal(size=9)
    t = np.linspace(-1.0, 11.0, 97)
    got = smoothing_spline(x, y, None, 0.6)(t)
    assert got.shape == (97,)
    np.testing.assert_allclose(got, CubicSmoothingSpline(x, y, smooth=0.6)(t), rtol=0, atol=REL_TOL)


def _second_derivative_inner(f: PiecewiseCubic, g: PiecewiseCubic) -> float:
    """∫ f''·g'' over [x_1, x_N], exactly (both are linear on each piece)."""
    h = np.diff(f.breaks)[:, None]
    a1, b1 = 6.0 * f.coeffs[0], 2.0 * f.coeffs[1]  # f'' = a1·s + b1 on [0, h]
    a2, b2 = 6.0 * g.coeffs[0], 2.0 * g.coeffs[1]
    return float((a1 * a2 * h**3 / 3.0 + (a1 * b2 + a2 * b1) * h**2 / 2.0 + b1 * b2 * h).sum())


@pytest.mark.parametrize("p", [0.0, 0.3, 0.95, 0.9995, 1.0])
def test_smoothing_spline_minimises_its_objective(p: float) -> None:
    """Independently of csaps: the stated objective p·Σ w|y − f(x)|² + (1 − p)·∫|f''|² is stationary at the
    spline in every direction of natural cubic splines on the same breaks, and p = 1 interpolates with f'' = 0
    at the ends."""
    rng = np.random.default_rng(int(p * 1e4))
    x, y, w = _case(rng, 12, False)
    f = smoothing_spline(x, y, w, p)
    residual = y - f(x)
    for _ in range(5):
        g = smoothing_spline(x, rng.normal(size=(12, 3)), None, 1.0)  # a natural cubic spline: a direction
        # half the derivative of the objective along g is bend − fit (for 0 < p < 1 neither term is small)
        fit = p * float((w[:, None] * residual * g(x)).sum())
        bend = (1.0 - p) * _second_derivative_inner(f, g)
        assert abs(bend - fit) <= 1e-9 * (abs(fit) + abs(bend) + 1.0), (fit, bend)
    if p == 1.0:
        np.testing.assert_allclose(f(x), y, rtol=1e-12)
        h = x[-1] - x[-2]
        np.testing.assert_allclose(2.0 * f.coeffs[1, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(6.0 * f.coeffs[0, -1] * h + 2.0 * f.coeffs[1, -1], 0.0, atol=1e-9)
    if p == 0.0:  # the weighted least-squares line
        line = np.polynomial.polynomial.polyfit(x, y, 1, w=np.sqrt(w))
        np.testing.assert_allclose(f(x), line[0] + np.outer(x, line[1]), rtol=1e-9)


def test_two_sites_give_the_segment() -> None:
    f = smoothing_spline([1.0, 3.0], [[0.0, 0.0, 0.0], [2.0, 4.0, 6.0]], [1.0, 5.0], 0.3)
    np.testing.assert_array_equal(f([1.0, 2.0, 3.0]), [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])


@pytest.mark.parametrize(
    ("x", "y", "w", "p", "needle"),
    [
        ([1.0], [[0.0, 0.0, 0.0]], None, 0.5, "at least 2"),
        ([1.0, 2.0, 3.0], np.zeros((2, 3)), None, 0.5, "N = 3 rows"),
        ([1.0, 2.0, 3.0], np.zeros((3, 2, 3)), None, 0.5, "(N,) or (N, d)"),
        ([1.0, 2.0, 3.0], 0.0, None, 0.5, "(N,) or (N, d)"),
        ([1.0, 2.0, 2.0], np.zeros((3, 3)), None, 0.5, "strictly increasing"),
        ([1.0, 2.0, 3.0], np.zeros((3, 3)), [1.0, 0.0, 1.0], 0.5, "positive weights"),
        ([1.0, 2.0, 3.0], np.zeros((3, 3)), [1.0, 1.0], 0.5, "positive weights"),
        ([1.0, 2.0, 3.0], np.zeros((3, 3)), None, 1.5, "in [0, 1]"),
        ([1.0, 2.0, 3.0], np.zeros((3, 3)), None, math.nan, "in [0, 1]"),
    ],
)
def test_bad_input_is_refused(x: Any, y: Any, w: Any, p: float, needle: str) -> None:
    with pytest.raises(ValueError, match=re.escape(needle)):
        smoothing_spline(x, y, w, p)


def _csaps_smooth_polyline(points_abs: np.ndarray, method: Any = "csaps", smooth: float = 0.95) -> np.ndarray:
    """smooth_polyline as it was with csaps (the reference for the curve and the flight-path figures)."""
    if method != "csaps":
        return _smooth_polyline(points_abs, method, smooth)
    pts = trajectory.drop_repeated_points(np.asarray(points_abs, dtype=np.float64))
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    idx = trajectory.chord_sites(pts)  # the sites smooth_polyline uses (chord length, issue 20)
    weights = np.ones(pts.shape[0])
    weights[[0, -1]] = 1e6
    spline = CubicSmoothingSpline(idx, pts.T, weights=weights, smooth=smooth)
    out = trajectory._sample_curve(lambda t: spline(t).T, 1.0, float(pts.shape[0]), length, trajectory.MAX_SPACING)
    out[0], out[-1] = pts[0], pts[-1]
    return out


_smooth_polyline = trajectory.smooth_polyline

#: The waypoints (x, y, z above ground) of `uavplan plan --scenario paper:1` (ACOSRA_R, seed 1, paper budget);
#: r = 0 repeats a point, and the first smoothing (p = 0.95) is refused, so the retries are exercised too.
PAPER1_PLAN = np.array(
    [
        [200.0, 100.0, 150.0],
        [215.0443303671635, 99.01065127886572, 150.00053892401735],
        [215.06507593755435, 99.00985338545016, 150.00016663314565],
        [217.109200675754, 98.93696925513565, 149.9923520291213],
        [325.2689716042809, 99.01896174995099, 150.00014150647408],
        [360.3872864881548, 113.05105247553658, 149.99999923710368],
        [443.1888553812432, 171.20139530584913, 149.99995069433027],
        [443.1888553812432, 171.20139530584913, 149.99995069433027],
        [443.1897663141836, 171.20142380374864, 149.99999465011828],
        [443.1898960031632, 171.2014240989491, 149.9999919458161],
        [592.5020683190073, 292.06735890431105, 150.00010748828362],
        [800.0, 800.0, 150.0],
    ]
)


def _same_figures(new: Any, old: Any, path: str = "") -> None:
    """Equal reports: discrete entries exactly, floats to REL_TOL (and so to any printed precision)."""
    if isinstance(old, dict):
        assert new.keys() == old.keys(), path
        for key in old:
            _same_figures(new[key], old[key], f"{path}/{key}")
    elif isinstance(old, list):
        assert len(new) == len(old), path
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            _same_figures(a, b, f"{path}[{i}]")
    elif isinstance(old, float) and not isinstance(new, bool):
        assert new == pytest.approx(old, rel=REL_TOL, abs=REL_TOL), path
    else:
        assert new == old, path


def test_paper1_flight_path_as_with_csaps(paper_dem: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sc = paper_scenario(1, dem=paper_dem)
    poly_abs = trajectory.geometry.absolute(sc.terrain, PAPER1_PLAN)
    for p in trajectory.tighter_smoothing(0.95):
        new, old = trajectory.smooth_polyline(poly_abs, "csaps", p), _csaps_smooth_polyline(poly_abs, "csaps", p)
        assert new.shape == old.shape
        np.testing.assert_allclose(new, old, rtol=REL_TOL, atol=0)
    fp_new = trajectory.flight_path(sc, PAPER1_PLAN)
    monkeypatch.setattr(trajectory, "smooth_polyline", _csaps_smooth_polyline)
    fp_old = trajectory.flight_path(sc, PAPER1_PLAN)
    assert fp_old.parameter == fp_new.parameter == 0.995 and fp_new.chosen == "smoothed"
    _same_figures(fp_new.report(), fp_old.report())


def test_flight_path_smoothing_imports_neither_csaps_nor_scipy_interpolate() -> None:
    """The default smoothing is numpy only: csaps pulled in scipy.interpolate (0.2 s of every `uavplan plan`)."""
    code = (
        "import sys\n"
        "from uavplan.scenario import default_scenario\n"
        "from uavplan.trajectory import flight_path\n"
        "sc = default_scenario()\n"
        "fp = flight_path(sc, __import__('numpy').array([sc.start, [60.0, 90.0, 120.0], sc.goal]), 'csaps')\n"
        "print(fp.method, sorted(m for m in ('csaps', 'scipy.interpolate') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["csaps", "[]"]


def test_evaluation_is_ppolys_bit_for_bit() -> None:
    """Given csaps' own coefficients, the evaluation (piece search, extrapolation, summation order) is its PPoly's."""
    rng = np.random.default_rng(7)
    x, y, w = _case(rng, 17, False)
    ref = CubicSmoothingSpline(x, y.T, weights=w, smooth=0.9).spline  # a PPoly of coefficients (4, 16, 3)
    ours = PiecewiseCubic(x, np.ascontiguousarray(ref.c))
    t = np.concatenate([np.linspace(x[0] - 2.0, x[-1] + 2.0, 1001), x, np.nextafter(x, np.inf)])
    np.testing.assert_array_equal(ours(t), ref(t).T)
