"""Cubic smoothing spline (de Boor's / MATLAB ``csaps`` definition) in numpy, for the flight-path smoothing.

Given sites ``x_1 < … < x_N``, data ``y_i`` (scalars or vectors), positive weights ``w_i`` and a parameter
``p`` in [0, 1], the smoothing spline is the function ``f`` minimising

    p · Σ_i w_i |y_i − f(x_i)|²  +  (1 − p) · ∫ |f''(t)|² dt,

a natural cubic spline with breaks at the sites: ``p = 1`` interpolates (natural end conditions), ``p = 0``
is the weighted least-squares straight line. It is computed as Reinsch does: with ``h_i = x_{i+1} − x_i``, the
N × (N − 2) second-difference matrix ``Q`` and the tridiagonal (N − 2) × (N − 2) matrix ``R``
(diagonal ``2(h_{i−1} + h_i)``, off-diagonal ``h_i``), solve ``(6(1 − p) QᵀW⁻¹Q + p R) u = Qᵀy`` for the
interior ``u``; the second derivatives at the sites are ``6pu`` and the values ``y − 6(1 − p) W⁻¹Q u``.

This is exactly what ``csaps.CubicSmoothingSpline(x, y, weights=w, smooth=p)`` computes (csaps 1.x, its
``smooth`` used as given, ``normalizedsmooth=False``; two sites give the straight segment whatever ``p``), and
the piecewise cubic is evaluated as its ``scipy.interpolate.PPoly`` is: by the piece ``[x_i, x_{i+1})`` holding
``t`` (the last piece closed) and extrapolated from the end pieces. Tests compare the two on random data.
Unlike csaps there is no automatic ``p``: the trajectory always gives one. ``N`` is small (the path's nodes),
so the pentadiagonal system is solved densely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PiecewiseCubic:
    """A vector-valued piecewise cubic: ``Σ_k coeffs[k, i] (t − breaks[i])^(3−k)`` on ``[breaks[i], breaks[i+1])``."""

    breaks: FloatArray  # (N,)
    coeffs: FloatArray  # (4, N − 1, d), highest power first (scipy's PPoly layout)
    scalar: bool = False  # the data were scalars: evaluate to shape (M,), not (M, 1)

    def __call__(self, t: ArrayLike) -> FloatArray:
        """Values at the 1-D parameters ``t``: shape (M, d), or (M,) for scalar data."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        piece = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.breaks.shape[0] - 2)
        s = (t - self.breaks[piece])[:, None]
        c = self.coeffs[:, piece]
        # lowest power first with a running power of s, the summation order of PPoly's evaluation
        z = s
        out = c[3] + c[2] * z
        z = z * s
        out = out + c[1] * z
        z = z * s
        out = out + c[0] * z
        return out[:, 0] if self.scalar else out


def smoothing_spline(x: ArrayLike, y: ArrayLike, weights: ArrayLike | None = None, p: float = 1.0) -> PiecewiseCubic:
    """The cubic smoothing spline of the data ``y`` (shape (N,) or (N, d)) at the sites ``x`` with weights and ``p``.

    See the module docstring for the definition; equal to ``csaps.CubicSmoothingSpline(x, y.T, weights, p)``.
    """
    xs = np.asarray(x, dtype=np.float64)
    ys = np.asarray(y, dtype=np.float64)
    scalar = ys.ndim == 1
    n = xs.shape[0] if xs.ndim == 1 else 0
    if xs.ndim != 1 or n < 2:
        raise ValueError(f"smoothing spline: the sites must be a vector of at least 2 values, got shape {xs.shape}")
    if ys.ndim not in (1, 2) or ys.shape[0] != n:
        raise ValueError(f"smoothing spline: the data must be (N,) or (N, d) with N = {n} rows, got shape {ys.shape}")
    ys = ys.reshape(n, -1)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape[0] != n or not np.all(w > 0.0) or not np.all(np.isfinite(w)):
        raise ValueError(f"smoothing spline: need {n} finite positive weights, got {w.shape[0]}")
    if not (math.isfinite(p) and 0.0 <= p <= 1.0):
        raise ValueError(f"smoothing spline: the parameter p must be in [0, 1], got {p}")
    h = np.diff(xs)
    if not np.all(h > 0.0):
        raise ValueError("smoothing spline: the sites must be strictly increasing")
    slope = np.diff(ys, axis=0) / h[:, None]
    coeffs = np.zeros((4, n - 1, ys.shape[1]))
    if n == 2:
        coeffs[2], coeffs[3] = slope, ys[:1]
        return PiecewiseCubic(xs, coeffs, scalar)

    m = n - 2
    inv_h = 1.0 / h
    qt = np.zeros((m, n))  # Qᵀ: row k is the second divided difference at the interior site k + 1
    rows = np.arange(m)
    qt[rows, rows] = inv_h[:-1]
    qt[rows, rows + 1] = -(inv_h[:-1] + inv_h[1:])
    qt[rows, rows + 2] = inv_h[1:]
    r = np.diag(2.0 * (h[:-1] + h[1:]))
    r[rows[1:], rows[:-1]] = r[rows[:-1], rows[1:]] = h[1:-1]
    pp = 6.0 * (1.0 - p)
    u = np.linalg.solve(pp * (qt / w) @ qt.T + p * r, np.diff(slope, axis=0))

    zero = np.zeros((1, ys.shape[1]))
    pu = np.vstack([zero, p * u, zero])
    # Q u, as the divided differences of u padded with the natural ends' zeros
    qu = np.diff(np.vstack([zero, np.diff(np.vstack([zero, u, zero]), axis=0) / h[:, None], zero]), axis=0)
    values = ys - (pp / w)[:, None] * qu
    coeffs[0] = np.diff(pu, axis=0) / h[:, None]
    coeffs[1] = 3.0 * pu[:-1]
    coeffs[2] = np.diff(values, axis=0) / h[:, None] - h[:, None] * (2.0 * pu[:-1] + pu[1:])
    coeffs[3] = values[:-1]
    return PiecewiseCubic(xs, coeffs, scalar)
