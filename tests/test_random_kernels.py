"""The numba Generator fills give numpy's own draws bit for bit and leave the stream where numpy would."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import _random_numba
from uavplan.optimisers import _stochastic
from uavplan.optimisers._stochastic import normal, standard_cauchy, standard_normal

SHAPES = [(1,), (7,), (2047,), (2048,), (500, 30), (1500, 30), (3, 5000)]


def _numpy_draw(rng: np.random.Generator, which: str, shape: tuple[int, ...], scale: float) -> np.ndarray:
    if which == "standard_normal":
        return rng.standard_normal(shape)
    if which == "normal":
        return rng.normal(0.25, scale, shape)
    return rng.standard_cauchy(shape)


def _ours(rng: np.random.Generator, which: str, shape: tuple[int, ...], scale: float) -> np.ndarray:
    if which == "standard_normal":
        return standard_normal(rng, shape)
    if which == "normal":
        return normal(rng, 0.25, scale, shape)
    return standard_cauchy(rng, shape)


@pytest.mark.parametrize("which", ["standard_normal", "normal", "standard_cauchy"])
@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_fills_match_numpy_and_keep_the_stream(which: str, seed: int) -> None:
    ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
    for shape in SHAPES:
        scale = float(theirs.random()) * 3.0 + 0.1
        assert float(ours.random()) * 3.0 + 0.1 == scale  # a numpy draw between fills: the stream must line up
        got = _ours(ours, which, shape, scale)
        want = _numpy_draw(theirs, which, shape, scale)
        assert got.shape == want.shape
        assert np.array_equal(got, want), (which, shape)
    assert ours.integers(1 << 62) == theirs.integers(1 << 62)


def test_the_kernel_is_used_above_the_threshold(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    real = _random_numba.fill

    class Spy:
        @staticmethod
        def fill(rng, kind, loc, scale, out):  # type: ignore[no-untyped-def]
            calls.append(out.size)
            real(rng, kind, loc, scale, out)

    monkeypatch.setattr(_stochastic, "numba_module", lambda name: Spy)
    standard_normal(np.random.default_rng(0), (10,))
    standard_normal(np.random.default_rng(0), (500, 90))
    assert calls == [45000]


def test_codes_agree() -> None:
    assert (_stochastic._STANDARD_NORMAL, _stochastic._NORMAL, _stochastic._STANDARD_CAUCHY) == (
        _random_numba.STANDARD_NORMAL,
        _random_numba.NORMAL,
        _random_numba.STANDARD_CAUCHY,
    )


def test_without_numba_the_same_draws(monkeypatch: pytest.MonkeyPatch) -> None:
    with_kernel = standard_normal(np.random.default_rng(4), (500, 30))
    monkeypatch.setattr(_stochastic, "numba_module", lambda name: None)
    assert np.array_equal(standard_normal(np.random.default_rng(4), (500, 30)), with_kernel)
