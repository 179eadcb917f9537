"""The optional least step length of the spherical encoding (``r_min_factor``, issue 9)."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan.encoding import SphericalEncoding
from uavplan.errors import ScenarioError
from uavplan.scenario import default_scenario


def test_r_min_factor_bounds_every_step_and_defaults_to_the_paper() -> None:
    sc = default_scenario()
    assert sc.encoding.r_min_factor == 0.0 and SphericalEncoding.for_scenario(sc).lower[0] == 0.0
    enc = SphericalEncoding.for_scenario(sc.with_encoding(r_min_factor=0.5))
    step = sc.planar_distance / sc.n_waypoints
    assert enc.r_min == pytest.approx(0.5 * step)
    np.testing.assert_array_equal(enc.lower[: enc.n], enc.r_min)
    g = np.random.default_rng(0).uniform(enc.lower, enc.upper, (200, enc.dim))
    w = enc.decode(g)
    steps = np.linalg.norm(np.diff(np.concatenate([np.broadcast_to(sc.start, (200, 1, 3)), w], axis=1), axis=2), axis=2)
    # no repeated waypoints; a step is shorter than r_min only where the map or the band clipped it
    assert steps.min() > 1.0 and np.mean(steps >= enc.r_min - 1e-9) > 0.9
    assert sc.with_encoding(r_min_factor=0.5).describe()["encoding"]["r_min_factor"] == 0.5
    with pytest.raises(ScenarioError, match="r_min_factor"):
        sc.with_encoding(r_min_factor=4.0)
