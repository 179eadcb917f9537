"""``uavplan.special.gamma`` gives scipy.special.gamma's bits, by its kernel and by its numpy reference."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.special import gamma as scipy_gamma

from uavplan import _special_numba, special
from uavplan.optimisers._stochastic import mantegna_sigma


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.int64)


def _arguments() -> np.ndarray:
    """What the Lévy generators ask for (1 + β and (1 + β)/2, β in (0, 2]), the whole branch, and its edges."""
    rng = np.random.default_rng(7)
    beta = rng.uniform(0.0, 2.0, 200_000)
    edges = [1e-9, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 32.0]
    edges += [float(np.nextafter(v, 0.0)) for v in (2.0, 3.0, 33.0)]
    return np.concatenate([1.0 + beta, (1.0 + beta) / 2.0, rng.uniform(1e-9, 33.0, 200_000), edges])


def test_kernel_gives_scipys_bits() -> None:
    x = _arguments()
    assert np.array_equal(_bits(special.gamma(x)), _bits(scipy_gamma(x)))


def test_numpy_reference_gives_scipys_bits() -> None:
    x = _arguments()
    assert np.array_equal(_bits(special.gamma_reference(x)), _bits(scipy_gamma(x)))


def test_kernel_is_used_and_refuses_arguments_outside_its_branch() -> None:
    out = np.empty(3)
    assert _special_numba.gamma(np.array([0.5, 2.0, 7.25]), out, special.RATIONAL_LOW, special.RATIONAL_HIGH)
    for bad in (0.0, 33.0, -1.5, np.nan, np.inf):
        assert not _special_numba.gamma(np.array([1.5, bad]), np.empty(2), special.RATIONAL_LOW, special.RATIONAL_HIGH)


@pytest.mark.parametrize("x", [0.0, 1e-12, 33.0, 40.5, 171.0, -0.5, -2.5, np.inf, np.nan])
def test_other_arguments_go_to_scipy(x: float) -> None:
    values = np.array([1.25, x])
    assert np.array_equal(special.gamma(values), scipy_gamma(values), equal_nan=True)


def test_shapes_and_scalars_come_back_as_given() -> None:
    assert special.gamma(1.5).shape == ()
    assert float(special.gamma(1.5)) == float(scipy_gamma(1.5))
    assert special.gamma(np.full((4, 1), 2.5)).shape == (4, 1)
    column = np.linspace(0.6, 2.9, 12).reshape(3, 4)[:, 1:2]  # not contiguous
    assert np.array_equal(_bits(special.gamma(column)), _bits(scipy_gamma(column)))


def test_mantegna_sigma_is_unchanged() -> None:
    b = np.random.default_rng(3).uniform(0.1, 2.0, (1500, 1))
    num = scipy_gamma(1.0 + b) * np.sin(np.pi * b / 2.0)
    den = scipy_gamma((1.0 + b) / 2.0) * b * 2.0 ** ((b - 1.0) / 2.0)
    assert np.array_equal(_bits(mantegna_sigma(b)), _bits((num / den) ** (1.0 / b)))


def test_a_plan_does_not_import_scipy_special() -> None:
    code = (
        "import sys, numpy as np\n"
        "from uavplan.optimisers._stochastic import levy_steps, levy_steps_code\n"
        "levy_steps_code(40, 3, np.random.default_rng(0)); levy_steps((4, 3), 1.5, np.random.default_rng(0))\n"
        "print('scipy.special' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
