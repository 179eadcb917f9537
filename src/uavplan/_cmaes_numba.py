"""numba kernel of CMA-ES's box transformation (``optimisers.cmaes.linquad_unit_numpy`` is the reference).

The same operations in the same order as the numpy reference, one element at a time, so the
results agree bit for bit; it saves the dozen temporary arrays the reference allocates per generation.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def linquad_unit(y, margin, out):
    """cma's lin-quad transformation into [0, 1] of every element of the 2-D array ``y``, into ``out``."""
    lb, ub, al, au = 0.0, 1.0, margin, margin
    period = 2.0 * (ub - lb + al + au)
    start = lb - 2.0 * al - (ub - lb) / 2.0
    far_hi = ub + 2.0 * au + (ub - lb) / 2.0
    for i in range(y.shape[0]):
        for j in range(y.shape[1]):
            v = y[i, j]
            if v < start or v > far_hi:
                v = v - period * ((v - start) // period)
            if v > ub + au:
                v = v - 2.0 * (v - ub - au)
            if v < lb - al:
                v = v + 2.0 * (lb - al - v)
            if v < lb + al:
                d = v - (lb - al)
                v = lb + d * d / 4.0 / al
            if v > ub - au:
                d = v - (ub + au)
                v = ub - d * d / 4.0 / au
            out[i, j] = v
    return out
