"""A study: the TOML file (or command-line flags) that describes a grid of runs, checked before anything runs.

A study names algorithms (each with optional parameter, profile, encoding and repair overrides and a
label), scenarios, waypoint counts, runs per cell, a base seed, the budget, and parameter sweeps
(lists of values that expand into a grid of variants). :func:`load_study` reads and validates a
file; :meth:`StudyConfig.with_overrides` applies command-line flags on top. Unknown keys and unknown
algorithm names are one-line :class:`~uavplan.errors.StudyConfigError` messages.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..errors import StudyConfigError, UavplanError
from ..tomlspec import read_toml, validate

#: The paper's nine cases, what ``"paper"`` in a scenario list stands for.
PAPER_SCENARIOS: tuple[str, ...] = tuple(f"paper:{i}" for i in range(1, 10))

#: Names the paper's tables use for the registry's algorithms (the default label of a variant).
DISPLAY_NAMES: dict[str, str] = {
    "acosrar": "ACOSRA_R",
    "acor": "ACO_R",
    "acor-s": "ACO_R-S",
    "acor-r": "ACO_R-R",
    "acor-a": "ACO_R-A",
    "acopar": "ACOPA_R",
    "pso": "PSO",
    "spso": "SPSO",
    "eefo": "EEFO",
    "hloa": "HLOA",
    "ccoavoa": "CCO-AVOA",
    "avoa": "AVOA",
    "cmaes": "CMA-ES",
    "de": "L-SHADE",
}

#: Sweep keys that are not optimiser parameters: they vary the run's setting instead.
SETTING_KEYS = ("profile", "repair_style")
ENCODING_PREFIX = "encoding."

Profile = Literal["paper", "code"]
RepairStyleName = Literal["exact", "reference"]
PositiveInt = Annotated[int, Field(ge=1)]
_Strict = ConfigDict(extra="forbid", allow_inf_nan=False)


class EncodingOverrides(BaseModel):
    """Single elements of the waypoint encoding to override (see :class:`~uavplan.scenario.EncodingParams`)."""

    model_config = _Strict

    r_max_factor: Annotated[float, Field(gt=0)] | None = None
    angle_range: Annotated[float, Field(gt=0)] | None = None
    phi_axis: Literal["x", "reference"] | None = None

    def values(self) -> dict[str, Any]:
        """The overridden elements only."""
        return self.model_dump(exclude_none=True)


class SafetyOverrides(BaseModel):
    """Safety constraints applied to every scenario of a study (see :class:`~uavplan.scenario.SafetyParams`).

    Unset values keep each scenario's own (none for ``paper:N``; 5 m and the band floor for ``default``
    and TOML scenarios). ``ground_clearance = "waypoints"`` is the paper's check at the waypoints only.
    """

    model_config = _Strict

    obstacle_margin: Annotated[float, Field(ge=0)] | None = None
    ground_clearance: Annotated[float, Field(ge=0)] | Literal["waypoints"] | None = None

    def options(self) -> tuple[float | None, str | None]:
        """As the command line's ``--margin`` and ``--ground-clearance`` (``scenario.with_safety_options``)."""
        gc = self.ground_clearance
        return self.obstacle_margin, None if gc is None else str(gc)


Sweep = dict[str, Annotated[list[Any], Field(min_length=1)]]


def _check_sweep_keys(sweep: Mapping[str, Any]) -> None:
    for key in sweep:
        if key.startswith(ENCODING_PREFIX):
            field = key.removeprefix(ENCODING_PREFIX)
            if field not in EncodingOverrides.model_fields:
                known = ", ".join(ENCODING_PREFIX + f for f in EncodingOverrides.model_fields)
                raise ValueError(f"unknown encoding element '{key}'; known: {known}")


class AlgorithmSpec(BaseModel):
    """One algorithm variant of a study: a registry name with overrides, a label and its own sweep."""

    model_config = _Strict

    name: str
    label: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    profile: Profile | None = None
    encoding: EncodingOverrides = Field(default_factory=EncodingOverrides)
    repair_style: RepairStyleName | None = None
    sweep: Sweep = Field(default_factory=dict)
    sweep_mode: Literal["grid", "zip"] = "grid"

    @field_validator("name")
    @classmethod
    def _known_algorithm(cls, value: str) -> str:
        from ..optimisers import get_algorithm

        try:
            return get_algorithm(value).name
        except UavplanError as exc:
            raise ValueError(str(exc)) from None

    @model_validator(mode="after")
    def _check(self) -> AlgorithmSpec:
        _check_sweep_keys(self.sweep)
        _check_zip(self.sweep, self.sweep_mode)
        return self


def _check_zip(sweep: Mapping[str, list[Any]], mode: str) -> None:
    if mode == "zip" and len({len(v) for v in sweep.values()}) > 1:
        lengths = ", ".join(f"{k} {len(v)}" for k, v in sweep.items())
        raise ValueError(f"sweep_mode 'zip' needs lists of one length, got {lengths}")


class StudyConfig(BaseModel):
    """A whole study: what to run, how often and with which budget."""

    model_config = _Strict

    name: Annotated[str, Field(min_length=1)] = "experiment"
    algorithms: Annotated[list[AlgorithmSpec], Field(min_length=1)]
    scenarios: Annotated[list[str], Field(min_length=1)] = Field(default_factory=lambda: ["paper"])
    waypoints: Annotated[list[PositiveInt], Field(min_length=1)] = Field(default_factory=lambda: [10])
    runs: PositiveInt = 30
    base_seed: Annotated[int, Field(ge=0)] = 1
    pop_size: PositiveInt = 500
    iterations: PositiveInt | None = None
    evaluations: PositiveInt | None = None
    profile: Profile = "paper"
    encoding: EncodingOverrides = Field(default_factory=EncodingOverrides)
    repair_style: RepairStyleName | None = None
    safety: SafetyOverrides = Field(default_factory=SafetyOverrides)
    sweep: Sweep = Field(default_factory=dict)
    sweep_mode: Literal["grid", "zip"] = "grid"

    @model_validator(mode="after")
    def _check(self) -> StudyConfig:
        if self.iterations is not None and self.evaluations is not None:
            raise ValueError("give iterations or evaluations, not both")
        _check_sweep_keys(self.sweep)
        _check_zip(self.sweep, self.sweep_mode)
        return self

    @property
    def scenario_list(self) -> list[str]:
        """Scenario references with ``"paper"`` expanded to the nine cases (order kept, duplicates dropped)."""
        out: list[str] = []
        for s in self.scenarios:
            for item in PAPER_SCENARIOS if s == "paper" else (s,):
                if item not in out:
                    out.append(item)
        return out

    def with_overrides(
        self,
        *,
        name: str | None = None,
        algorithms: Sequence[str] | None = None,
        scenarios: Sequence[str] | None = None,
        waypoints: Sequence[int] | None = None,
        runs: int | None = None,
        base_seed: int | None = None,
        pop_size: int | None = None,
        iterations: int | None = None,
        evaluations: int | None = None,
        profile: str | None = None,
        margin: float | None = None,
        ground_clearance: str | None = None,
    ) -> StudyConfig:
        """The study with command-line flags applied; ``algorithms`` keeps the variants of those names or labels."""
        raw = self.model_dump(exclude_none=True)
        if margin is not None:
            raw.setdefault("safety", {})["obstacle_margin"] = margin
        if ground_clearance is not None:
            text = ground_clearance.strip().lower()
            try:
                raw.setdefault("safety", {})["ground_clearance"] = text if text == "waypoints" else float(text)
            except ValueError:
                raise StudyConfigError(
                    f"--ground-clearance must be a number >= 0 (metres) or 'waypoints', got '{ground_clearance}'"
                ) from None
        for key, value in (
            ("name", name),
            ("scenarios", scenarios),
            ("waypoints", waypoints),
            ("runs", runs),
            ("base_seed", base_seed),
            ("pop_size", pop_size),
            ("profile", profile),
        ):
            if value is not None:
                raw[key] = list(value) if isinstance(value, list | tuple) else value
        if iterations is not None:
            raw.pop("evaluations", None)
            raw["iterations"] = iterations
        if evaluations is not None:
            raw.pop("iterations", None)
            raw["evaluations"] = evaluations
        if algorithms is not None:
            raw["algorithms"] = _select(self.algorithms, algorithms)
        return validate(StudyConfig, raw, StudyConfigError, "command line")


def _select(variants: Sequence[AlgorithmSpec], wanted: Sequence[str]) -> list[dict[str, Any]]:
    """The variants whose registry name or label is in ``wanted`` (each wanted name must match one)."""
    from ..optimisers import get_algorithm

    keep: list[dict[str, Any]] = []
    for w in wanted:
        hits = [v for v in variants if w in (v.label, v.name)]
        if not hits:
            try:
                canonical = get_algorithm(w).name
            except UavplanError:
                canonical = w
            hits = [v for v in variants if v.name == canonical]
        if not hits:
            names = ", ".join(sorted({v.label or v.name for v in variants}))
            raise StudyConfigError(f"--algorithms: '{w}' is not in the study (it has {names})")
        keep += [v.model_dump(exclude_none=True) for v in hits if v.model_dump(exclude_none=True) not in keep]
    return keep


def load_study(path: str | os.PathLike[str]) -> StudyConfig:
    """A study file, validated; relative scenario paths are taken relative to the file's folder."""
    raw = read_toml(path, StudyConfigError, "study")
    config = validate(StudyConfig, raw, StudyConfigError, str(path))
    base = Path(path).resolve().parent
    scenarios = [s if _is_builtin(s) or Path(s).is_absolute() else str(base / s) for s in config.scenarios]
    return config.model_copy(update={"scenarios": scenarios})


def study_from_flags(algorithms: Sequence[str], **overrides: Any) -> StudyConfig:
    """The study the flag-only form describes (``uavplan experiment -a acor,pso ...``)."""
    if not algorithms:
        raise StudyConfigError("--algorithms names no algorithm")
    raw: dict[str, Any] = {"algorithms": [{"name": a} for a in algorithms]}
    return validate(StudyConfig, raw, StudyConfigError, "command line").with_overrides(**overrides)


def _is_builtin(scenario: str) -> bool:
    return scenario in ("paper", "default") or scenario.startswith("paper:")


def variant_label(spec: AlgorithmSpec, study_profile: str, sweep: Mapping[str, Any]) -> str:
    """A variant's display name: its label, or the paper's name plus what differs from the study's settings."""
    if spec.label:
        base = spec.label
    else:
        base = DISPLAY_NAMES.get(spec.name, spec.name)
        notes = []
        if spec.profile is not None and spec.profile != study_profile:
            notes.append(f"{spec.profile} profile")
        notes += [f"{k}={v}" for k, v in spec.encoding.values().items()]
        if spec.repair_style is not None:
            notes.append(f"{spec.repair_style} repair")
        notes += [f"{k}={v}" for k, v in spec.params.items()]
        if notes:
            base += f" ({', '.join(notes)})"
    if sweep:
        base += " [" + ", ".join(f"{k}={v}" for k, v in sweep.items()) + "]"
    return base


def sweep_points(sweep: Mapping[str, list[Any]], mode: str) -> list[dict[str, Any]]:
    """The sweep's combinations: the Cartesian product of the lists (``grid``) or their rows (``zip``)."""
    if not sweep:
        return [{}]
    keys = list(sweep)
    rows = zip(*sweep.values(), strict=True) if mode == "zip" else itertools.product(*sweep.values())
    return [dict(zip(keys, row, strict=True)) for row in rows]


def variant_points(config: StudyConfig, spec: AlgorithmSpec) -> list[dict[str, Any]]:
    """Every sweep combination of one variant: the study's sweep crossed with the variant's own."""
    out = []
    for outer in sweep_points(config.sweep, config.sweep_mode):
        for inner in sweep_points(spec.sweep, spec.sweep_mode):
            out.append({**outer, **inner})
    return out
