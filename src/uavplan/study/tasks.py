"""Expanding a study into tasks, one per run, each identified by a hash of its full effective configuration.

A run's identity holds the algorithm with every resolved parameter, the content hash of the scenario
(DEM cells, obstacles, mission, cost constants), the waypoint count, the budget, the profile with the
resolved encoding and repair style, the base seed and run index, and the package version. Resuming a
grid therefore never takes a run made under other settings for one of its own, and two studies that
ask for the same run (the ablation's ACO_R and Table 6's) share it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..errors import StudyConfigError, UavplanError
from ..planner import PROFILES, apply_profile, budget_for, resolved_params
from ..scenario import Scenario, resolve_scenario, with_safety_options
from ..tomlspec import format_validation_error
from .config import ENCODING_PREFIX, SETTING_KEYS, StudyConfig, variant_label, variant_points

#: How a run's generator is seeded (part of every identity, so a change of scheme changes every run_id).
SEEDING = "default_rng(SeedSequence([base_seed, run_index]))"
REPAIR_STYLES: tuple[str, ...] = ("exact", "reference")


@cache
def package_version() -> str:
    """The installed uavplan version (part of every run's identity)."""
    try:
        return version("uavplan")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 of what a run is scored against: DEM cells, mission, obstacles, cost and encoding constants.

    File names and the terrain's source string are left out, so the same DEM at another path (another
    machine of a cluster) hashes the same.
    """
    digest = hashlib.sha256()
    elevation = np.ascontiguousarray(scenario.terrain.elevation, dtype=np.float64)
    digest.update(repr(elevation.shape).encode())
    digest.update(elevation.tobytes())
    facts = scenario.describe()
    facts.pop("name", None)
    facts.pop("terrain", None)
    digest.update(json.dumps(facts, sort_keys=True).encode())
    return digest.hexdigest()


def paper_case(scenario: str) -> int | None:
    """The case number of ``paper:N``; None for other scenarios."""
    tail = scenario.removeprefix("paper:")
    return int(tail) if scenario.startswith("paper:") and tail.isdigit() else None


def run_id_of(identity: dict[str, Any]) -> str:
    """The hash that names a run (24 hex digits of SHA-256 over its identity as canonical JSON)."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:24]


@dataclass(frozen=True)
class Task:
    """Everything one run needs, self-contained (it is sent to worker processes and cluster machines)."""

    run_id: str
    experiment: str
    label: str
    algorithm: str
    params: dict[str, Any]  # every resolved optimiser parameter
    scenario: str  # paper:N, default or a TOML path
    case: int | None
    scenario_hash: str
    waypoints: int
    run_index: int
    base_seed: int
    pop_size: int
    budget: int
    profile: str
    encoding: dict[str, Any]  # the resolved encoding (every element)
    encoding_overrides: dict[str, Any]  # what the study overrode, as RunRecord.encoding shows it
    repair_style: str
    sweep: dict[str, Any] = field(default_factory=dict)
    dem: str | None = None  # where this machine finds the paper DEM (not part of the identity)
    # The study's safety overrides (--margin, --ground-clearance); the scenario hash covers their effect.
    margin: float | None = None
    ground_clearance: str | None = None

    def resolve(self) -> Scenario:
        """The task's scenario on this machine, with the study's safety overrides."""
        return study_scenario(self.scenario, self.waypoints, self.dem, self.margin, self.ground_clearance)

    @property
    def seed(self) -> np.random.SeedSequence:
        """The run's seed: shared by every algorithm of a cell, so they start from the same population."""
        return np.random.SeedSequence([self.base_seed, self.run_index])

    def identity(self) -> dict[str, Any]:
        """The effective configuration the run_id hashes."""
        return identity(
            algorithm=self.algorithm,
            params=self.params,
            scenario_hash=self.scenario_hash,
            waypoints=self.waypoints,
            budget=self.budget,
            pop_size=self.pop_size,
            profile=self.profile,
            encoding=self.encoding,
            repair_style=self.repair_style,
            seeding={"scheme": SEEDING, "base_seed": self.base_seed, "run_index": self.run_index},
        )


def identity(version: str | None = None, **facts: Any) -> dict[str, Any]:
    """An identity dictionary: the given facts plus the package version (this one's by default), JSON-normalised."""
    return json.loads(json.dumps({**facts, "version": version or package_version()}, sort_keys=True))


def _split_sweep(point: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """A sweep point as (optimiser parameters, settings such as profile, encoding elements)."""
    params, settings, encoding = {}, {}, {}
    for key, value in point.items():
        if key in SETTING_KEYS:
            allowed = PROFILES if key == "profile" else REPAIR_STYLES
            if value not in allowed:
                raise StudyConfigError(f"sweep {key}: expected one of {', '.join(allowed)}, got {value!r}")
            settings[key] = value
        elif key.startswith(ENCODING_PREFIX):
            encoding[key.removeprefix(ENCODING_PREFIX)] = value
        else:
            params[key] = value
    return params, settings, encoding


def study_scenario(
    ref: str, waypoints: int, dem: str | None, margin: float | None, ground_clearance: str | None
) -> Scenario:
    """A scenario as a study runs it: resolved, then the study's safety overrides applied."""
    return with_safety_options(resolve_scenario(ref, waypoints, dem), margin, ground_clearance)


def expand(config: StudyConfig, dem: str | None = None) -> list[Task]:
    """Every run of the study, checked (scenarios load, parameters exist, budgets and batches fit) before any runs.

    The order is scenario, waypoints, variant, run index; results do not depend on it.
    """
    from .config import EncodingOverrides

    tasks: list[Task] = []
    budget = budget_for(config.pop_size, config.iterations, config.evaluations)
    margin, clearance = config.safety.options()
    for ref in config.scenario_list:
        for n in config.waypoints:
            sc = study_scenario(ref, n, dem, margin, clearance)
            sc_hash = scenario_hash(sc)
            for spec in config.algorithms:
                for point in variant_points(config, spec):
                    p_sweep, s_sweep, e_sweep = _split_sweep(point)
                    profile = s_sweep.get("profile", spec.profile or config.profile)
                    repair = s_sweep.get("repair_style", spec.repair_style or config.repair_style)
                    enc_over = {**config.encoding.values(), **spec.encoding.values(), **e_sweep}
                    label = variant_label(spec, config.profile, point)
                    where = f"{label} on {ref}, n = {n}"
                    try:
                        enc_over = EncodingOverrides.model_validate(enc_over).values()
                        params = {**spec.params, **p_sweep}
                        full = resolved_params(sc, spec.name, pop_size=config.pop_size, profile=profile, params=params)
                        resolved_sc, repair_params = apply_profile(
                            sc,
                            profile,
                            encoding=enc_over,
                            repair_style=repair,
                        )
                    except UavplanError as exc:
                        raise StudyConfigError(f"{where}: {exc}") from None
                    except ValidationError as exc:  # a swept encoding element of the wrong kind
                        raise StudyConfigError(f"{where}: encoding.{format_validation_error(exc)}") from None
                    encoding = asdict(resolved_sc.encoding)
                    for run_index in range(config.runs):
                        task = Task(
                            run_id="",
                            experiment=config.name,
                            label=label,
                            algorithm=spec.name,
                            params=json.loads(json.dumps(full)),
                            scenario=ref,
                            case=paper_case(ref),
                            scenario_hash=sc_hash,
                            waypoints=n,
                            run_index=run_index,
                            base_seed=config.base_seed,
                            pop_size=config.pop_size,
                            budget=budget,
                            profile=profile,
                            encoding=encoding,
                            encoding_overrides=enc_over,
                            repair_style=repair_params.style,
                            sweep=point,
                            dem=dem,
                            margin=margin,
                            ground_clearance=clearance,
                        )
                        tasks.append(_with_id(task))
    return tasks


def _with_id(task: Task) -> Task:
    return replace(task, run_id=run_id_of(task.identity()))
