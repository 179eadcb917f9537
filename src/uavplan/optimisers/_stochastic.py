"""Random draws shared by several optimisers: Gaussian arrays, roulette-wheel selection and Lévy-stable steps."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._optional import numba_module
from ..special import gamma

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Below this many draws numpy's own fill is quicker than a call into the kernel (both give the same bits).
_KERNEL_MIN_DRAWS = 2048
#: The distributions ``_random_numba.fill`` draws from, by its codes.
_STANDARD_NORMAL, _NORMAL, _STANDARD_CAUCHY = 0, 1, 2


def normal(rng: np.random.Generator, loc: float, scale: float, shape: tuple[int, ...] | int) -> FloatArray:
    """``rng.normal(loc, scale, shape)``, bit for bit and from the same stream (by a numba kernel when it pays)."""
    return _draw(rng, _NORMAL, shape, loc, scale)


def standard_normal(rng: np.random.Generator, shape: tuple[int, ...] | int) -> FloatArray:
    """``rng.standard_normal(shape)``, bit for bit and from the same stream (by a numba kernel when it pays)."""
    return _draw(rng, _STANDARD_NORMAL, shape)


def standard_cauchy(rng: np.random.Generator, shape: tuple[int, ...] | int) -> FloatArray:
    """``rng.standard_cauchy(shape)``, bit for bit and from the same stream (by a numba kernel when it pays)."""
    return _draw(rng, _STANDARD_CAUCHY, shape)


def _draw(
    rng: np.random.Generator, kind: int, shape: tuple[int, ...] | int, loc: float = 0.0, scale: float = 1.0
) -> FloatArray:
    """Draws of ``kind`` into a new array of ``shape``."""
    kernels = numba_module("_random_numba") if math.prod(np.atleast_1d(shape)) >= _KERNEL_MIN_DRAWS else None
    if kernels is not None:
        out = np.empty(shape)
        kernels.fill(rng, kind, float(loc), float(scale), out.reshape(-1))
        return out
    if kind == _STANDARD_NORMAL:
        return rng.standard_normal(shape)
    if kind == _NORMAL:
        return rng.normal(loc, scale, shape)
    return rng.standard_cauchy(shape)


def roulette(cum: FloatArray, size: tuple[int, ...] | int, rng: np.random.Generator) -> IntArray:
    """Indices drawn with probabilities given by the cumulative weights ``cum`` (first i with r·Σ ≤ cum_i)."""
    r = rng.random(size) * cum[-1]
    return np.minimum(np.searchsorted(cum, r, side="left"), cum.shape[0] - 1)


def mantegna_sigma(beta: float | FloatArray) -> FloatArray:
    """σ_u of Mantegna's Lévy-stable step generator for index β."""
    b = np.asarray(beta, dtype=np.float64)
    num = gamma(1.0 + b) * np.sin(np.pi * b / 2.0)
    den = gamma((1.0 + b) / 2.0) * b * 2.0 ** ((b - 1.0) / 2.0)
    return np.asarray((num / den) ** (1.0 / b))


def levy_steps(shape: tuple[int, ...], beta: float, rng: np.random.Generator) -> FloatArray:
    """Mantegna Lévy steps u/|v|^(1/β), u ~ N(0, σ_u²), v ~ N(0, 1)."""
    sigma = float(mantegna_sigma(beta))
    u = normal(rng, 0.0, sigma, shape)
    v = normal(rng, 0.0, 1.0, shape)
    return np.asarray(u / np.abs(v) ** (1.0 / beta))


def levy_steps_code(blocks: int, length: int, rng: np.random.Generator) -> FloatArray:
    """The authors' ``levy.m``: per block a fresh β ~ U(0.1, 2) and u drawn with std σ_u² (sic)."""
    beta = rng.uniform(0.1, 2.0, size=(blocks, 1))
    sigma = mantegna_sigma(beta)
    # In place, in the order of u·σ²/|v|^(1/β) (the same bits as the plain expression, fewer temporaries).
    u = normal(rng, 0.0, 1.0, (blocks, length))
    u *= sigma**2
    v = normal(rng, 0.0, 1.0, (blocks, length))
    np.abs(v, out=v)
    np.power(v, 1.0 / beta, out=v)
    u /= v
    return u
