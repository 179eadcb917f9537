"""Adopting runs a store holds under an older identity of the same settings (``uavplan experiment --adopt``).

A run's identity hashes every setting the code knows of. When a new version adds a setting whose
default reproduces the old behaviour (an encoding element, a scenario field), every run_id changes
and a resume would run the whole grid again. Adoption finds, for each task not in the store, the
stored run of the same cell with the same algorithm, seed, budget, population, profile, repair
style and resolved encoding (new elements at their defaults). Resolved parameters may differ: a
new version may add a parameter at a default that reproduces the old behaviour, or change a
default that some algorithms of a family never use (the ACO_R family's Lévy generator without the
random walk). So matches are checked per variant (algorithm and label): a few of each are re-run
under this version, and only a variant whose re-runs reproduce exactly (cost, terms, path,
history) has every match given the task's identity; the others are left to run again.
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


def _key(algorithm: str, label: str, scenario: str, waypoints: int, run_index: int, seed: int) -> str:
    return json.dumps([algorithm, label, scenario, waypoints, run_index, seed], sort_keys=True)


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
    """Give matching older runs the identity of these tasks, per variant after ``verify`` of its runs reproduce.

    Returns how many were adopted. Raises :class:`StoreError`, adopting nothing, when no variant with
    matches reproduces (the settings changed: run the grid again instead).
    """
    done = store.done_ids()
    stored: dict[str, RunRecord] = {}
    for r in store.records():
        if r.run_id not in done or r.config.get("seeding", {}).get("scheme", "").startswith("default_rng(seed)"):
            continue
        stored.setdefault(_key(r.algorithm, r.label, r.scenario, r.waypoints, r.run_index, r.seed), r)
    matches: dict[str, tuple[Task, RunRecord]] = {}
    for t in tasks:
        if t.run_id in done or t.run_id in matches:
            continue
        old = stored.get(_key(t.algorithm, t.label, t.scenario, t.waypoints, t.run_index, t.base_seed))
        if old is not None and old.run_id != t.run_id and _same_settings(t, old):
            matches[t.run_id] = (t, old)
    if not matches:
        return 0
    variants: dict[tuple[str, str], list[str]] = {}
    for run_id, (task, _) in sorted(matches.items()):
        variants.setdefault((task.algorithm, task.label), []).append(run_id)
    refused: list[str] = []
    for (algorithm, label), ids in variants.items():
        for run_id in ids[:verify]:
            task, old = matches[run_id]
            new = execute(task)
            if not isinstance(new, RunRecord) or _outcome(new) != _outcome(old):
                refused.append(f"{label} ({algorithm})")
                for other in ids:
                    del matches[other]
                break
    if not matches:
        raise StoreError(
            f"the stored runs of {', '.join(refused)} do not reproduce under this version; no runs adopted "
            "(run the grid again instead)"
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
