"""Small studies for the study tests: the default scenario, tiny budgets (a run takes milliseconds)."""

from __future__ import annotations

from typing import Any

from uavplan.study.config import StudyConfig
from uavplan.study.records import RunRecord
from uavplan.study.store import Store
from uavplan.study.tasks import Task
from uavplan.study.worker import execute


def tiny_study(**changes: Any) -> StudyConfig:
    """Two algorithms x 3 runs on the default scenario with 10 waypoints, population 20, 2 iterations."""
    raw: dict[str, Any] = {
        "name": "tiny",
        "algorithms": [{"name": "acor"}, {"name": "pso"}],
        "scenarios": ["default"],
        "waypoints": [10],
        "runs": 3,
        "base_seed": 5,
        "pop_size": 20,
        "iterations": 2,
    }
    raw.update(changes)
    return StudyConfig.model_validate(raw)


def run(task: Task) -> RunRecord:
    """Execute one task that must succeed."""
    record = execute(task)
    assert isinstance(record, RunRecord), record
    return record


def outcome(record: RunRecord) -> tuple[Any, ...]:
    """What must not depend on how a grid was run: cost, terms, path, history, evaluations."""
    return (record.cost, record.terms, record.path, record.history, record.evaluations, record.label)


def contents(store: Store) -> dict[str, tuple[Any, ...]]:
    """A store's results by run_id."""
    return {r.run_id: outcome(r) for r in store.records()}
