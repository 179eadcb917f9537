"""Γ, bit for bit ``scipy.special.gamma``, without importing scipy.special (0.1–0.2 s of every CLI call).

The Lévy generators need Γ at a new β per coordinate block and iteration, and their runs are pinned
bit for bit, so Γ must be cephes's own to the last bit (``math.gamma`` differs in 74 % of those
values). Importing scipy.special for it costs more than the search of a small plan: scipy 1.17 loads
its array-API layer and numpy.testing and numpy.f2py with it. So the branch of cephes that covers
1e-9 ≤ x < 33, Γ's recurrence down or up to [2, 3) and a rational approximation there, is evaluated
here in the same floating-point order; other arguments go to scipy.special itself.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._optional import numba_module

FloatArray = NDArray[np.float64]

#: Cephes's rational approximation of Γ(2 + t) for 0 ≤ t < 1 (S. L. Moshier, Cephes Math Library 2.8, which
#: scipy.special ships): numerator of degree 6 and denominator of degree 7, highest power first.
P = (
    1.60119522476751861407e-4,
    1.19135147006586384913e-3,
    1.04213797561761569935e-2,
    4.76367800457137231464e-2,
    2.07448227648435975150e-1,
    4.94214826801497100753e-1,
    9.99999999999999996796e-1,
)
Q = (
    -2.31581873324120129819e-5,
    5.39605580493303397842e-4,
    -4.45641913851797240494e-3,
    1.18139785222060435552e-2,
    3.58236398605498653373e-2,
    -2.34591795718243348568e-1,
    7.14304917030273074085e-2,
    1.00000000000000000320e0,
)
#: The arguments for which cephes takes the recurrence-and-rational branch alone (other formulas outside).
RATIONAL_LOW, RATIONAL_HIGH = 1e-9, 33.0


def gamma(x: float | FloatArray) -> FloatArray:
    """Γ(x) elementwise, the same bits as ``scipy.special.gamma`` (by a numba kernel when numba is there)."""
    x = np.asarray(x, dtype=np.float64)
    kernels = numba_module("_special_numba")
    if kernels is not None:
        flat = np.ascontiguousarray(x).reshape(-1)
        out = np.empty_like(flat)
        if kernels.gamma(flat, out, RATIONAL_LOW, RATIONAL_HIGH):
            return out.reshape(x.shape)
    elif x.size and RATIONAL_LOW <= x.min() and x.max() < RATIONAL_HIGH:
        return gamma_reference(x)
    from scipy.special import gamma as scipy_gamma

    return np.asarray(scipy_gamma(x))


def gamma_reference(x: FloatArray) -> FloatArray:
    """Γ on whole arrays with numpy, for ``RATIONAL_LOW ≤ x < RATIONAL_HIGH``: the kernel's reference."""
    x = np.array(x, dtype=np.float64)
    z = np.ones_like(x)
    while (above := x >= 3.0).any():  # Γ(x) = (x − 1) Γ(x − 1): z collects the factors
        x[above] -= 1.0
        z[above] *= x[above]
    while (below := x < 2.0).any():  # Γ(x) = Γ(x + 1) / x
        z[below] /= x[below]
        x[below] += 1.0
    t = x - 2.0
    p = np.full_like(t, P[0])
    for c in P[1:]:
        p = p * t + c
    q = np.full_like(t, Q[0])
    for c in Q[1:]:
        q = q * t + c
    return np.where(t == 0.0, z, z * p / q)
