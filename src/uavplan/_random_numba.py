"""numba kernels that fill arrays with draws from a ``numpy.random.Generator``.

numba's Generator support implements numpy's distributions on the same bit generator, so these
consume the stream exactly as ``Generator.standard_normal`` / ``normal`` / ``standard_cauchy`` do
and give the same bits (``tests/test_random_kernels.py``), about three times faster: numpy calls
its ziggurat through a function pointer per draw, numba inlines it. ``coins_below``,
``levy_code_parts`` and ``levy_merge`` are ACO_R's rank-rule steps with the authors' Lévy generator
(``AcoFamily._steps``): the same draws in the same order, the Lévy arithmetic only where it is used.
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


@njit(cache=True)
def coins_below(rng, table, guides, out, positions):
    """``out = rng.random(guides.shape) < table[guides]`` (2-D, drawn in C order).

    Returns how many are False; their flat positions, in order, go to the start of ``positions``.
    """
    rest = 0
    f = 0
    for i in range(guides.shape[0]):
        for d in range(guides.shape[1]):
            hit = rng.random() < table[guides[i, d]]
            out[i, d] = hit
            positions[rest] = f  # kept only when the coin fails (overwritten otherwise)
            rest += not hit
            f += 1
    return rest


@njit(cache=True)
def levy_code_parts(rng, use_gauss, sigma_sq, inv_beta, u, v, e):
    """The draws of ``levy_steps_code`` (all u, then all v, each ``normal(0, 1)``), kept where ``use_gauss`` is False.

    ``use_gauss`` is (blocks, length), one β per row. For the q-th kept position u[q] = u·σ², v[q] = |v|
    and e[q] = 1/β, so that ``u / np.power(v, e)`` is the Lévy step there (numpy's power: its SIMD build
    differs from libm's in the last bit, so the caller raises it). u, v and e have one spare slot: every
    draw is stored and only a kept one advances q (no branch to mispredict on the coin).
    """
    blocks, length = use_gauss.shape
    q = 0
    for b in range(blocks):
        s = sigma_sq[b]
        for j in range(length):
            u[q] = (0.0 + 1.0 * rng.standard_normal()) * s
            q += not use_gauss[b, j]
    q = 0
    for b in range(blocks):
        inv = inv_beta[b]
        for j in range(length):
            v[q] = abs(0.0 + 1.0 * rng.standard_normal())
            e[q] = inv
            q += not use_gauss[b, j]


@njit(cache=True)
def levy_merge(steps, positions, u, powered):
    """steps[positions[q]] = u[q] / powered[q] for every q of ``powered`` (flat, in place)."""
    for q in range(powered.shape[0]):
        steps[positions[q]] = u[q] / powered[q]
