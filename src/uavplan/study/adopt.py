"""Adopting runs a store holds under an older identity of the same settings (``uavplan experiment --adopt``).

A run's identity hashes every setting the code knows of. When a new version adds a setting whose
default reproduces the old behaviour (an encoding element, a scenario field), every run_id changes
and a resume would run the whole grid again. Adoption finds, for each task not in the store, the
stored run of the same cell with the same algorithm, resolved parameters, seed, budget, population,
profile, repair style and resolved encoding (new elements at their defaults), re-runs a few of
them under this version, and only when those reproduce exactly (cost, terms, path, history) gives
every match the task's identity.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, replace
from typing import Any

from ..errors import StoreError
from ..scenario import EncodingParams
from .records import RunRecord
from .store import Store
from .tasks import Task, package_version
from .worker import execute


def _key(algorithm: str, scenario: str, waypoints: int, run_index: int, seed: int, params: dict[str, Any]) -> str:
    return json.dumps([algorithm, scenario, waypoints, run_index, seed, params], sort_keys=True)


def _same_settings(task: Task, old: RunRecord) -> bool:
    """Everything but the identity's hash matches, and encoding elements the old run lacks are at their defaults."""
    if (old.budget, old.pop_size, old.profile, old.repair_style) != (
        task.budget,
        task.pop_size,
        task.profile,
        task.repair_style,
    ):
        return False
    old_encoding = old.config.get("encoding", {})
    defaults = asdict(EncodingParams())
    return all(
        old_encoding[k] == v if k in old_encoding else defaults.get(k) == v for k, v in task.encoding.items()
    ) and set(old_encoding) <= set(task.encoding)


def _outcome(r: RunRecord) -> tuple[Any, ...]:
    return (r.cost, r.terms, r.path, r.history, r.evaluations)


def adopt_runs(store: Store, tasks: Sequence[Task], verify: int = 2) -> int:
    """Give matching older runs the identity of these tasks (after ``verify`` of them reproduce); returns how many.

    Raises :class:`StoreError`, adopting nothing, when a re-run differs from its stored result.
    """
    done = store.done_ids()
    stored: dict[str, RunRecord] = {}
    for r in store.records():
        if r.run_id not in done or r.config.get("seeding", {}).get("scheme", "").startswith("default_rng(seed)"):
            continue
        stored.setdefault(_key(r.algorithm, r.scenario, r.waypoints, r.run_index, r.seed, r.params), r)
    matches: dict[str, tuple[Task, RunRecord]] = {}
    for t in tasks:
        if t.run_id in done or t.run_id in matches:
            continue
        old = stored.get(_key(t.algorithm, t.scenario, t.waypoints, t.run_index, t.base_seed, t.params))
        if old is not None and old.run_id != t.run_id and _same_settings(t, old):
            matches[t.run_id] = (t, old)
    if not matches:
        return 0
    for run_id in sorted(matches)[:verify]:
        task, old = matches[run_id]
        new = execute(task)
        if not isinstance(new, RunRecord) or _outcome(new) != _outcome(old):
            raise StoreError(
                f"run {old.run_id} ({old.label}, {old.scenario}, n = {old.waypoints}, run {old.run_index}) does not "
                "reproduce under this version; no runs adopted (run the grid again instead)"
            )
    for task, old in matches.values():
        adopted = replace(
            old,
            run_id=task.run_id,
            experiment=task.experiment,
            label=task.label,
            sweep=dict(task.sweep),
            scenario_hash=task.scenario_hash,
            version=package_version(),
            config=task.identity(),
        )
        store.add(adopted, replaces=old.run_id)
    return len(matches)
