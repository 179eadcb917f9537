"""Global planning: run an optimiser on a scenario and turn its best solution into a verified flight path."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from .cost import worst_violation
from .errors import BudgetError, InfeasibleScenarioError, ParameterError
from .files import prepare_output_dir, readable_json, try_write
from .geometry import absolute
from .limits import check_batch, check_budget
from .optimisers import Optimiser, OptimiseResult, get_algorithm, make_optimiser
from .optimisers.aco import CODE_PROFILE, AcoFamily
from .optimisers.base import Callback
from .pathio import write_path_csv
from .problem import PathProblem
from .repair import RepairParams, RepairStyle
from .scenario import Scenario
from .spatial_index import batch_obstacles
from .trajectory import FlightPath, Smoothing, flight_path
from .world.georef import terrain_record

if TYPE_CHECKING:
    from .figure_worker import FigureWorker

FloatArray = NDArray[np.float64]
Profile = Literal["paper", "code"]
PROFILES: tuple[str, ...] = ("paper", "code")


@dataclass
class PlanResult:
    """A planned path: the optimiser's result, the waypoint path and the verified flight path."""

    scenario: Scenario
    result: OptimiseResult
    profile: str
    seed: int | np.random.SeedSequence
    points: FloatArray  # start, waypoints, goal; z above ground
    flight: FlightPath

    @property
    def points_abs(self) -> FloatArray:
        """The waypoint polyline in absolute altitude."""
        return absolute(self.scenario.terrain, self.points)

    @property
    def flight_path(self) -> FloatArray:
        """The offered flight path, dense (≤ 1 m spacing), absolute altitude."""
        return self.flight.points

    def to_dict(self) -> dict[str, Any]:
        """Everything result.json holds."""
        res = self.result.to_dict()
        res.pop("path", None)
        return {
            "scenario": self.scenario.describe(),
            "profile": self.profile,
            "seed": seed_json(self.seed),
            **res,
            "path": self.points.tolist(),
            "path_abs": self.points_abs.tolist(),
            "safety": self.flight.report(),
            # The polyline the flight path is built from: `path` cleaned (trajectory.clean_polyline); `path` is
            # the optimiser's, so its cost stays the paper's.
            "cleaned_path": self.flight.cleaned.tolist() if self.flight.cleaned is not None else None,
            "cleaned_path_abs": absolute(self.scenario.terrain, self.flight.cleaned).tolist()
            if self.flight.cleaned is not None
            else None,
            "vehicle": self.scenario.vehicle.to_dict(),
            "flight": self.flight.figures(),
            "flight_path": self.flight_path.tolist(),
            # For `uavplan export` and `uavplan view`: the DEM to reload and where the map lies on the Earth.
            "terrain_record": terrain_record(self.scenario.terrain, self.scenario.geo_origin),
        }


def seed_json(seed: int | np.random.SeedSequence) -> int | dict[str, Any]:
    """A seed as result.json records it: the integer, or a SeedSequence's entropy and spawn key."""
    if isinstance(seed, np.random.SeedSequence):
        entropy = seed.entropy
        return {
            "entropy": list(entropy) if isinstance(entropy, list | tuple) else int(entropy),  # type: ignore[arg-type]
            "spawn_key": list(seed.spawn_key),
        }
    return int(seed)


def budget_for(pop_size: int, iterations: int | None, evaluations: int | None) -> int:
    """Evaluation budget: explicit, or one initial population plus ``iterations`` populations."""
    if evaluations is not None:
        if evaluations < 1:
            raise BudgetError(f"--evals must be at least 1, got {evaluations}")
        check_budget(evaluations, pop_size)
        return int(evaluations)
    iters = 200 if iterations is None else iterations
    if iters < 1 or pop_size < 1:
        raise BudgetError(f"population and iterations must be at least 1, got {pop_size} and {iters}")
    check_budget(pop_size * (iters + 1), pop_size)
    return int(pop_size * (iters + 1))


def check_profile(profile: str) -> None:
    """Raise :class:`ParameterError` for a profile that does not exist."""
    if profile not in PROFILES:
        raise ParameterError(f"unknown profile '{profile}'; expected one of {', '.join(PROFILES)}")


def apply_profile(
    scenario: Scenario,
    profile: str,
    *,
    encoding: Mapping[str, Any] | None = None,
    repair_style: RepairStyle | None = None,
) -> tuple[Scenario, RepairParams]:
    """Scenario and repair settings of a profile: ``paper`` (ours) or ``code`` (the authors' MATLAB).

    ``encoding`` (e.g. ``{"phi_axis": "reference"}``) and ``repair_style`` override single elements of the
    profile, so a study can vary them one at a time.
    """
    check_profile(profile)
    if profile == "code":
        sc, repair = scenario.with_encoding(phi_axis="reference"), RepairParams(style="reference")
    else:
        sc, repair = scenario, RepairParams()
    if encoding:
        sc = sc.with_encoding(**encoding)
    if repair_style is not None:
        repair = RepairParams(style=repair_style)
    return sc, repair


def make_problem(
    scenario: Scenario,
    profile: str = "paper",
    *,
    encoding: Mapping[str, Any] | None = None,
    repair_style: RepairStyle | None = None,
) -> PathProblem:
    """The path problem of a scenario under a profile (and single-element overrides of it)."""
    sc, repair = apply_profile(scenario, profile, encoding=encoding, repair_style=repair_style)
    return PathProblem(sc, repair=repair)


def _optimiser_for(
    scenario: Scenario, algorithm: str, pop_size: int, profile: str, params: dict[str, Any] | None
) -> Optimiser:
    """The optimiser a plan would use, every parameter checked, and the batch it would allocate within the limits."""
    scenario.check_plannable()
    info = get_algorithm(algorithm)
    apply_profile(scenario, profile)
    # Planners without a population (the OMPL ones) take no pop_size.
    has_pop = any(f.name == "pop_size" for f in dataclasses.fields(info.cls.Params))
    overrides: dict[str, Any] = {"pop_size": pop_size} if has_pop else {}
    if profile == "code" and issubclass(info.cls, AcoFamily):
        overrides.update(CODE_PROFILE)
    overrides.update(params or {})
    optimiser = make_optimiser(info.name, **overrides)
    check_batch(optimiser.population_size, scenario.n_waypoints, batch_obstacles(scenario))
    return optimiser


def default_algorithm(scenario: Scenario) -> str:
    """The planner used when none is named: ``auto`` in flight mode, ``acosrar`` in paper mode (the reproduction)."""
    return "auto" if scenario.flight_mode else "acosrar"


def check_plan_request(
    scenario: Scenario,
    algorithm: str,
    *,
    pop_size: int = 500,
    profile: str = "paper",
    params: dict[str, Any] | None = None,
) -> None:
    """Raise the error a :func:`plan_path` call with these settings would raise, without computing anything."""
    init, params = _split_init(params)
    _check_init(init, algorithm)
    if init is not None:
        from .sampling.ompl_planner import planner_class

        planner_class(init.planner)
    _optimiser_for(scenario, algorithm, pop_size, profile, params)


def resolved_params(
    scenario: Scenario,
    algorithm: str,
    *,
    pop_size: int = 500,
    profile: str = "paper",
    params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Every parameter the optimiser of a :func:`plan_path` call with these settings would run with (checked).

    ``init*`` settings (the OMPL-seeded start) are kept as given, after the optimiser's own.
    """
    init, rest = _split_init(params)
    _check_init(init, algorithm)
    resolved = asdict(_optimiser_for(scenario, algorithm, pop_size, profile, rest).params)
    return {**resolved, **{k: v for k, v in (params or {}).items() if k.startswith("init")}}


def plan_path(
    scenario: Scenario,
    algorithm: str | None = None,
    *,
    pop_size: int = 500,
    iterations: int | None = 200,
    evaluations: int | None = None,
    seed: int | np.random.SeedSequence = 1,
    profile: str = "paper",
    params: dict[str, Any] | None = None,
    encoding: Mapping[str, Any] | None = None,
    repair_style: RepairStyle | None = None,
    smoothing: Smoothing = "auto",
    callback: Callback | None = None,
    on_infeasible: Literal["raise", "return"] = "raise",
) -> PlanResult:
    """Plan a path on ``scenario`` with a registered optimiser and verify its flight path.

    ``seed`` is an integer or a :class:`numpy.random.SeedSequence` (studies derive one per run); no
    ``algorithm``: :func:`default_algorithm`. In flight mode a best path that is still infeasible raises
    :class:`InfeasibleScenarioError` naming the worst breach, or with ``on_infeasible="return"`` is returned with
    that line in ``result.info["infeasible"]`` (a study's run raises: it becomes a failure with that line, as a
    start without a feasible candidate did before flight mode).
    """
    algorithm = algorithm or default_algorithm(scenario)
    init, params = _split_init(params)
    _check_init(init, algorithm)
    optimiser = _optimiser_for(scenario, algorithm, pop_size, profile, params)
    budget = budget_for(pop_size, iterations, evaluations)
    problem = make_problem(scenario, profile, encoding=encoding, repair_style=repair_style)
    rng = np.random.default_rng(seed)
    initial, init_info = None, None
    if init is not None:
        from .sampling.hybrid import ompl_initial_population

        seeded = ompl_initial_population(problem, optimiser.population_size, rng, init)
        initial, init_info = seeded.population, {**dataclasses.asdict(init), "time_s": seeded.time_s}
        init_info["seeds"] = seeded.seeds
    result = optimiser.run(problem, budget, rng, initial=initial, callback=callback)
    if init_info is not None:
        result.info["init"] = init_info
        result.wall_time += init_info["time_s"]  # the run's time includes planning its seeds
    # Planners that score their own waypoints (OMPL) report them; the others' come from decoding x.
    points = result.info["path"] if "path" in result.info else problem.path_points(result.x)
    result.info["path"] = points
    # A planner's own polyline (OMPL) is its flight path; the waypoints are what the cost scores.
    flown = result.info.get("flight_polyline", points)
    if problem.ranks_by_violation and not result.feasible:
        # flight mode never stops on an infeasible start; a map where even the search found nothing says why
        worst = worst_violation(problem.scenario, np.asarray(points))
        reason = worst.message(problem.scenario) if worst is not None else "no feasible path found"
        result.info["infeasible"] = f"{problem.scenario.name}: {reason}"
        if on_infeasible == "raise":
            raise InfeasibleScenarioError(result.info["infeasible"])
    return PlanResult(problem.scenario, result, profile, seed, points, flight_path(problem.scenario, flown, smoothing))


def _split_init(params: dict[str, Any] | None) -> tuple[Any, dict[str, Any] | None]:
    """The ``init=ompl`` settings (None: the optimiser's own start) and the optimiser's parameters."""
    if not params or not any(k.startswith("init") for k in params):
        return None, params
    from .sampling.hybrid import split_init_params

    spec, rest = split_init_params(params)
    return (spec if spec.source == "ompl" else None), rest


def _check_init(init: Any, algorithm: str) -> None:
    if init is not None and get_algorithm(algorithm).name.startswith("ompl-"):
        raise ParameterError(f"init=ompl seeds an optimiser's population; {algorithm} has none")


@dataclass
class WrittenPlan:
    """The files :func:`write_plan` wrote, and the optional ones it could not write with the reason."""

    files: dict[str, Path]
    failed: dict[str, str]


def write_plan(
    plan: PlanResult,
    out_dir: str | os.PathLike[str],
    *,
    figures: bool = True,
    figure_worker: FigureWorker | None = None,
) -> WrittenPlan:
    """Write path.csv and result.json, then (optionally) view3d.png, top.png, convergence.png and view.html.

    The data files come first and a figure that fails is reported in ``failed`` rather than raised,
    so a finished search is never lost to a plotting problem. With a started ``figure_worker`` the PNGs
    are drawn there, beside view.html (the same files; see :mod:`uavplan.figure_worker`).
    """
    from .figure_worker import FigureJob, draw

    out = prepare_output_dir(out_dir)
    files = {"path": out / "path.csv", "result": out / "result.json"}
    write_path_csv(files["path"], plan.points, plan.scenario.terrain)
    doc = plan.to_dict()
    files["result"].write_text(readable_json(doc), encoding="utf-8")
    failed: dict[str, str] = {}
    if figures:
        cost = plan.result.cost
        title = (
            f"{plan.scenario.name} · {plan.result.algorithm} · n = {plan.scenario.n_waypoints} · cost {cost:.1f}"
            if math.isfinite(cost)
            else f"{plan.scenario.name} · {plan.result.algorithm} · infeasible"
        )
        drawn = (plan.scenario, plan.points_abs, plan.flight_path)
        jobs = [
            FigureJob("view3d", "plot_3d", drawn, out / "view3d.png", title),
            FigureJob("top", "plot_top", drawn, out / "top.png", title),
        ]
        if plan.result.history.size > 1:  # a planner scored once (OMPL) has no convergence curve
            history = [(plan.result.algorithm, plan.result.history_evaluations.astype(float), plan.result.history)]
            jobs.append(FigureJob("convergence", "plot_convergence", (history,), out / "convergence.png", title))
        view_files: dict[str, Path] = {}
        view_failed: dict[str, str] = {}
        worker = figure_worker if figure_worker is not None and figure_worker.submit(jobs) else None
        reasons = {job.name: draw(job) for job in jobs} if worker is None else {}
        _write_view(plan, doc, out, view_files, view_failed)  # while the worker, if any, draws the PNGs
        if worker is not None:
            reasons = worker.collect()
        for job in jobs:
            reason = reasons[job.name]
            if reason is None:
                files[job.name] = job.target
            else:
                failed[job.target.name] = reason
        files.update(view_files)
        failed.update(view_failed)
    return WrittenPlan(files, failed)


def _write_view(
    plan: PlanResult, doc: dict[str, Any], out: Path, files: dict[str, Path], failed: dict[str, str]
) -> None:
    """view.html, the interactive 3-D view (of the plan's result.json document ``doc``), when plotly (the extra
    ``view``) is installed."""
    import importlib.util

    if importlib.util.find_spec("plotly") is None:
        return
    from .view import write_plan_view

    target = out / "view.html"
    reason = try_write(lambda: write_plan_view(plan.scenario, doc, target))
    if reason is None:
        files["view"] = target
    else:
        failed[target.name] = reason


__all__ = [
    "PROFILES",
    "PlanResult",
    "WrittenPlan",
    "apply_profile",
    "budget_for",
    "check_plan_request",
    "check_profile",
    "default_algorithm",
    "make_problem",
    "plan_path",
    "resolved_params",
    "write_plan",
]
