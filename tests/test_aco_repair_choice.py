"""``repair_choice``: one repair operator per iteration (the authors' code, default) or one per waypoint
(Algorithm 1's loop read literally), from the problem's per-waypoint repair up to the loop's credit."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan.errors import ParameterError
from uavplan.optimisers import make_optimiser
from uavplan.optimisers.aco import AcoParams
from uavplan.problem import FunctionProblem, PathProblem
from uavplan.repair import infeasible_waypoints, repair_waypoints
from uavplan.scenario import default_scenario

FloatArray = np.ndarray


def test_default_is_one_operator_per_iteration() -> None:
    assert AcoParams().repair_choice == "iteration"
    with pytest.raises(ParameterError, match="repair_choice"):
        make_optimiser("acosrar", repair_choice="ant")


def _population(prob: PathProblem, m: int, seed: int) -> FloatArray:
    return prob.sample_uniform(m, np.random.default_rng(seed))


def test_one_operator_for_every_waypoint_is_the_whole_population_repair() -> None:
    prob = PathProblem(default_scenario())
    pop = _population(prob, 50, 0)
    for index, operator in enumerate(prob.repair_operators):
        choice = np.full((50, prob.repair_units), index, dtype=np.intp)
        got = prob.repair_per_unit(pop, choice, np.random.default_rng(7))
        np.testing.assert_array_equal(got, prob.repair(pop, operator, np.random.default_rng(7)))


def test_each_waypoint_takes_the_move_of_its_own_operator() -> None:
    prob = PathProblem(default_scenario())
    assert prob.repair_units == prob.scenario.n_waypoints
    pop = _population(prob, 80, 1)
    wps = prob.encoding.decode(pop)
    assert infeasible_waypoints(prob.scenario, wps).mean() > 0.05  # the check below is not vacuous
    choice = np.random.default_rng(2).integers(0, 3, size=(80, prob.repair_units)).astype(np.intp)
    got = prob.encoding.decode(prob.repair_per_unit(pop, choice, np.random.default_rng(3)))
    # The same draws, one operator at a time over the original decoded paths, then picked per waypoint.
    rng = np.random.default_rng(3)
    moved = [repair_waypoints(prob.scenario, wps, op, rng, prob.repair_params) for op in prob.repair_operators]
    expected = np.where(choice[..., None] == 0, moved[0], np.where(choice[..., None] == 1, moved[1], moved[2]))
    np.testing.assert_allclose(got, prob.encoding.decode(prob.encoding.encode(expected)), rtol=0, atol=1e-9)
    # x and y moves keep the other two coordinates (before re-encoding clips the next segments).
    changed = np.any(expected != wps, axis=2)
    for index, axis in ((0, 0), (1, 1)):
        sel = changed & (choice == index)
        assert sel.any()
        others = [a for a in range(3) if a != axis]
        np.testing.assert_array_equal(expected[sel][:, others], wps[sel][:, others])


class SpyUnits(PathProblem):
    """The default scenario, recording how the loop repairs."""

    def __init__(self) -> None:
        super().__init__(default_scenario(), init_repair=None)
        self.whole: list[str] = []
        self.choices: list[np.ndarray] = []

    def repair(self, population: FloatArray, operator: str, rng: np.random.Generator) -> FloatArray:
        self.whole.append(operator)
        return super().repair(population, operator, rng)

    def repair_per_unit(self, population: FloatArray, choice: np.ndarray, rng: np.random.Generator) -> FloatArray:
        self.choices.append(choice.copy())
        return super().repair_per_unit(population, choice, rng)


def test_the_loop_draws_an_operator_for_every_waypoint_of_every_ant() -> None:
    prob = SpyUnits()
    res = make_optimiser("acosrar", pop_size=40, repair_choice="waypoint").run(prob, 40 * 11, np.random.default_rng(0))
    assert prob.whole == [] and len(prob.choices) == res.iterations == 10
    assert all(c.shape == (40, prob.scenario.n_waypoints) for c in prob.choices)
    # Window 1 (iterations 1-10) draws from uniform probabilities: 4,000 draws, each share 1/3 ± 0.0075 sd.
    shares = np.bincount(np.concatenate([c.ravel() for c in prob.choices]), minlength=3) / 4000
    np.testing.assert_allclose(shares, 1 / 3, atol=0.04)
    iteration = SpyUnits()
    make_optimiser("acosrar", pop_size=40).run(iteration, 40 * 11, np.random.default_rng(0))
    assert iteration.choices == [] and len(iteration.whole) == 10


class UnitOperatorProblem(FunctionProblem):
    """A 6-D sphere with one repair 'waypoint' per coordinate: 'y' halves it, 'x' and 'z' leave it. The ant
    that becomes the best tends to hold more 'y' coordinates than the others, so crediting the best ant's
    operators makes 'y' the favourite; splitting credit by the population's draws would keep all at 1/3."""

    repair_operators = ("x", "y", "z")

    def __init__(self) -> None:
        super().__init__(lambda x: 1e30 * np.sum(x * x, axis=1), -np.ones(6), np.ones(6), "units")

    @property
    def repair_units(self) -> int:
        return 6

    def repair_per_unit(self, population: FloatArray, choice: np.ndarray, rng: np.random.Generator) -> FloatArray:
        return np.where(choice == 1, 0.5 * population, population)


class RecordingUnits(UnitOperatorProblem):
    """Records every choice matrix the loop passes."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[np.ndarray] = []

    def repair_per_unit(self, population: FloatArray, choice: np.ndarray, rng: np.random.Generator) -> FloatArray:
        self.seen.append(choice)
        return super().repair_per_unit(population, choice, rng)


def test_the_operators_of_the_new_best_ant_are_credited() -> None:
    firsts, laters = [], []
    for seed in range(10):
        prob = RecordingUnits()
        make_optimiser("acosrar", pop_size=60, repair_choice="waypoint").run(
            prob, 60 + 60 * 40, np.random.default_rng(seed)
        )
        seen = prob.seen
        firsts.append((np.concatenate([c.ravel() for c in seen[:10]]) == 1).mean())
        laters.append((np.concatenate([c.ravel() for c in seen[10:]]) == 1).mean())
    # Window 1 draws uniformly (3,600 draws a run). Later windows follow one run's credited gains, so a
    # single run is noisy (calibration, seeds 0-9: 0.30-0.90 per run, mean 0.63); over ten runs the mean
    # stays near 1/3 (sd about 0.05) unless the credit goes to the operators that made the best.
    np.testing.assert_allclose(firsts, 1 / 3, atol=0.03)
    assert np.mean(laters) > 0.5
