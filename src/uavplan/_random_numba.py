"""numba kernels that fill arrays with draws from a ``numpy.random.Generator``.

numba's Generator support implements numpy's distributions on the same bit generator, so these
consume the stream exactly as ``Generator.standard_normal`` / ``normal`` / ``standard_cauchy`` do
and give the same bits (``tests/test_random_kernels.py``), about three times faster: numpy calls
its ziggurat through a function pointer per draw, numba inlines it.
"""

from __future__ import annotations

from numba import njit

STANDARD_NORMAL, NORMAL, STANDARD_CAUCHY = 0, 1, 2


@njit(cache=True)
def fill(rng, kind, loc, scale, out):
    """``out[:]`` (1-D) = ``rng.standard_normal``, ``rng.normal(loc, scale)`` or ``rng.standard_cauchy`` draws.

    One kernel for the three (one compilation). numpy's normal(0, 1) is not standard_normal in one
    case: it turns a draw of -0.0 into 0.0 + 1.0 * -0.0 = +0.0, so the two stay apart here too.
    """
    if kind == STANDARD_NORMAL:
        for i in range(out.size):
            out[i] = rng.standard_normal()
    elif kind == NORMAL:
        for i in range(out.size):
            out[i] = loc + scale * rng.standard_normal()
    else:
        for i in range(out.size):
            out[i] = rng.standard_cauchy()
