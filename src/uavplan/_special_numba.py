"""numba kernel of ``uavplan.special.gamma``: the same steps one value at a time, no temporaries."""

from __future__ import annotations

from numba import njit

from .special import P, Q


@njit(cache=True)
def gamma(x, out, low, high):
    """``out[i] = Γ(x[i])`` for 1-D ``x``; False (``out`` unfinished) if some ``x[i]`` is outside ``[low, high)``."""
    for i in range(x.size):
        xi = x[i]
        if not low <= xi < high:  # NaN too
            return False
        z = 1.0
        while xi >= 3.0:
            xi -= 1.0
            z *= xi
        while xi < 2.0:
            z /= xi
            xi += 1.0
        t = xi - 2.0
        if t == 0.0:
            out[i] = z
            continue
        p = P[0]
        for c in P[1:]:
            p = p * t + c
        q = Q[0]
        for c in Q[1:]:
            q = q * t + c
        out[i] = z * p / q
    return True
