"""The numba kernels (decode, encode, exact repair, archive deviations) agree with their numpy references."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uavplan.encoding import SphericalEncoding, path_kernels
from uavplan.optimisers.aco import archive_deviations, archive_deviations_numpy
from uavplan.repair import infeasible_waypoints, repair_waypoints
from uavplan.scenario import default_scenario

pytestmark = pytest.mark.skipif(path_kernels() is None, reason="numba not importable")


def _scenarios():
    base = default_scenario()
    return {
        "default": base,
        "low ceiling": replace(base, altitude=(base.altitude[0], base.altitude[0] + 5.0)),
        "reference axis": base.with_encoding(phi_axis="reference"),
    }


@pytest.fixture(params=list(_scenarios()))
def scenario(request):
    return _scenarios()[request.param]


def _genomes(enc: SphericalEncoding, m: int, rng: np.random.Generator) -> np.ndarray:
    g = rng.uniform(enc.lower, enc.upper, size=(m, enc.dim))
    g[: m // 4] = np.where(rng.random((m // 4, enc.dim)) < 0.3, enc.upper, g[: m // 4])  # on the bounds
    g[m // 4 : m // 2, : enc.n] = 0.0  # r = 0: repeated points
    g[-3:] *= 4.0  # outside the box: clipped positions
    return g


def test_decode_encode_agree_bit_for_bit(scenario) -> None:
    enc = SphericalEncoding.for_scenario(scenario)
    rng = np.random.default_rng(1)
    g = _genomes(enc, 600, rng)
    w = enc.decode(g)
    np.testing.assert_array_equal(w, enc.decode_numpy(g))
    np.testing.assert_array_equal(enc.decode(g[0]), enc.decode_numpy(g[0]))
    for clip in (True, False):
        np.testing.assert_array_equal(enc.encode(w, clip=clip), enc.encode_numpy(w, clip=clip))
    # far moves (as after an x/y repair) make steps outside the box
    w2 = w.copy()
    w2[:, ::2, 0] = rng.uniform(1.0, scenario.terrain.width, w2[:, ::2, 0].shape)
    got, clipped = enc.encode_rows(w2)
    ref = enc.encode_numpy(w2, clip=False)
    np.testing.assert_array_equal(got, enc.clip(ref))
    np.testing.assert_array_equal(clipped, (enc.clip(ref) != ref).any(axis=1))


@pytest.mark.parametrize("operator", ["x", "y", "z"])
def test_exact_repair_agrees_and_draws_the_same_stream(scenario, operator: str) -> None:
    enc = SphericalEncoding.for_scenario(scenario)
    w = enc.decode(_genomes(enc, 800, np.random.default_rng(2)))
    assert infeasible_waypoints(scenario, w).any()
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    fast = repair_waypoints(scenario, w, operator, r1)
    ref = repair_waypoints(scenario, w, operator, r2, backend="numpy")
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=0.0)
    np.testing.assert_array_equal(infeasible_waypoints(scenario, fast), infeasible_waypoints(scenario, ref))
    assert r1.random() == r2.random()  # both consumed the same number of draws


def test_z_repair_falls_back_to_x_and_y() -> None:
    sc = _scenarios()["low ceiling"]
    enc = SphericalEncoding.for_scenario(sc)
    w = enc.decode(_genomes(enc, 400, np.random.default_rng(3)))
    r1, r2 = np.random.default_rng(11), np.random.default_rng(11)
    fast = repair_waypoints(sc, w, "z", r1)
    ref = repair_waypoints(sc, w, "z", r2, backend="numpy")
    moved_xy = (fast[..., :2] != w[..., :2]).any()
    assert moved_xy  # this scenario leaves no room above some obstacles
    np.testing.assert_array_equal(fast, ref)
    assert r1.random() == r2.random()


def test_no_infeasible_waypoint_draws_nothing() -> None:
    sc = default_scenario()
    w = np.tile(sc.start, (5, 3, 1))
    w[..., 2] = sc.altitude[1]
    rng = np.random.default_rng(0)
    out = repair_waypoints(sc, w, "x", rng)
    np.testing.assert_array_equal(out, w)
    assert rng.random() == np.random.default_rng(0).random()


@pytest.mark.parametrize("k", [1, 2, 7, 500])
def test_archive_deviations_agree_with_ties(k: int) -> None:
    rng = np.random.default_rng(k)
    a = rng.random((k, 30))
    a[:, :10] = np.round(a[:, :10], 1)  # many ties
    a[:, 10:15] = 1.0  # a whole column tied
    np.testing.assert_array_equal(archive_deviations(a), archive_deviations_numpy(a))


def test_kernels_compile_once_on_an_empty_cache_no_literal_specialisations() -> None:
    """On an empty numba cache, the ACO archive kernels and the JSON writer compile no nested kernel per literal
    argument (``_sort_ints(idx, 0, ...)``, ``_put_digits(..., 0)`` each were one more compilation) and no
    ``np.zeros`` / ``np.full`` overload (``update_order`` fills ``np.empty`` arrays itself)."""
    import json
    import os
    import subprocess
    import sys
    import tempfile

    code = (
        "import json, numpy as np\n"
        "from numba.core.typing import templates\n"
        "from uavplan import _csv_numba, _path_numba\n"
        "from uavplan.cost import CostBreakdown\n"
        "from uavplan.warmup import kernel_signatures\n"
        "built = []\n"
        "orig = templates._OverloadFunctionTemplate._build_impl\n"
        "def build(self, *a):\n"
        "    built.append(self._overload_func.__name__)\n"
        "    return orig(self, *a)\n"
        "templates._OverloadFunctionTemplate._build_impl = build\n"
        "a = np.repeat(np.random.default_rng(0).random((5, 3)), 4, axis=0)  # ties: _sort_ints runs\n"
        "order = np.argsort(a, axis=0).T.copy()\n"
        "_path_numba.archive_deviations(a, order, np.empty((3, 20)))\n"
        "keep = np.arange(20, dtype=np.int64)\n"
        "_path_numba.update_order(order, keep, 20, a, np.zeros((3, 0), dtype=np.int64), np.empty((3, 20), np.int64))\n"
        "x = np.array([1.5, 1e-7, 123456.0, 0.0, np.inf])\n"
        "CostBreakdown(x, x, x, x, x).json_text(np.arange(5))\n"
        "print(json.dumps([kernel_signatures(), built]))\n"
    )
    with tempfile.TemporaryDirectory() as cache:
        out = subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "NUMBA_CACHE_DIR": cache},
            capture_output=True,
            text=True,
            check=True,
            timeout=300,
        )
    signatures, built = json.loads(out.stdout.strip().splitlines()[-1])
    assert "uavplan._path_numba.archive_deviations" in signatures
    literal = {name: sigs for name, sigs in signatures.items() if any("Literal" in s for s in sigs)}
    assert literal == {}
    assert all(len(sigs) == 1 for sigs in signatures.values()), signatures
    assert not {"ol_np_zeros", "impl_np_full"} & set(built)


def test_remainder_fast_path_equals_the_float_remainder() -> None:
    """encode's φ window: the fmod-free branches of ``_remainder`` give ``%``'s bits, edges included."""
    from numba import njit

    from uavplan import _path_numba

    @njit
    def both(x, y, fast, slow):
        for i in range(x.size):
            fast[i] = _path_numba._remainder(x[i], y)
            slow[i] = x[i] % y

    two_pi = 2.0 * np.pi
    edges = [0.0, -0.0, two_pi, -two_pi, 2 * two_pi, 5e-324, -5e-324, 1e300, -1e300, np.inf, -np.inf, np.nan]
    edges += [np.nextafter(v, t) for v in (two_pi, -two_pi) for t in (0.0, np.inf, -np.inf)]
    x = np.concatenate([np.random.default_rng(0).uniform(-3 * two_pi, 3 * two_pi, 200_000), edges])
    fast, slow = np.empty_like(x), np.empty_like(x)
    both(x, two_pi, fast, slow)
    assert fast.tobytes() == slow.tobytes()
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(fast, np.remainder(x, two_pi))
