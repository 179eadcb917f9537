"""Importing the JSON-lines results of the old ``uavplan experiment`` (``results.jsonl``) into a store.

Those runs were seeded with ``default_rng(seed)`` for seeds 1..N and recorded their best-so-far once
per iteration without evaluation counts; the import keeps the seed (run_index = seed - 1), marks the
seeding as legacy in the identity (so an imported run never stands in for a new one), and assumes
``pop_size`` evaluations per iteration to place the history on the fixed grid.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import StoreError, UavplanError
from ..optimisers import get_algorithm
from ..planner import apply_profile, resolved_params
from ..scenario import Scenario, resolve_scenario
from .config import DISPLAY_NAMES
from .records import RunRecord, history_grid, history_on_grid
from .store import Store
from .tasks import identity, paper_case, run_id_of, scenario_hash

LEGACY_SEEDING = "default_rng(seed) (uavplan experiment, JSON lines)"
LEGACY_VERSION = "unknown (imported from JSON lines)"
_REQUIRED = ("algorithm", "scenario", "waypoints", "seed", "pop_size", "iterations", "profile", "wall_time_s")


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Records of a results file (none if it is missing); a truncated last line (an interrupted write) is skipped."""
    if not path.is_file():
        return []
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def import_jsonl(
    source: str | os.PathLike[str], store: Store, experiment: str | None = None, dem: str | None = None
) -> int:
    """Import ``source`` (a results.jsonl or the folder holding it) as experiment ``experiment``; returns the count.

    The experiment name defaults to the folder's name. Importing the same file twice changes nothing.
    """
    path = Path(source)
    if path.is_dir():
        path = path / "results.jsonl"
    if not path.is_file():
        raise StoreError(f"no JSON-lines results at {path}")
    name = experiment or path.parent.name or "imported"
    scenarios: dict[tuple[str, int], tuple[Scenario, str]] = {}
    count = 0
    for i, old in enumerate(read_jsonl(path)):
        missing = [k for k in _REQUIRED if k not in old]
        if missing:
            raise StoreError(f"{path}: record {i + 1} has no {', '.join(missing)}: not an experiment results file")
        key = (str(old["scenario"]), int(old["waypoints"]))
        if key not in scenarios:
            sc = resolve_scenario(key[0], key[1], dem)
            scenarios[key] = (sc, scenario_hash(sc))
        sc, digest = scenarios[key]
        try:
            store.add(_record(old, name, sc, digest))
        except UavplanError as exc:
            raise StoreError(f"{path}: record {i + 1}: {exc}") from None
        count += 1
    return count


def _record(old: dict[str, Any], experiment: str, sc: Scenario, digest: str) -> RunRecord:
    algorithm = get_algorithm(str(old["algorithm"])).name
    pop, iters, profile = int(old["pop_size"]), int(old["iterations"]), str(old["profile"])
    budget = pop * (iters + 1)
    params = resolved_params(sc, algorithm, pop_size=pop, profile=profile)
    resolved_sc, repair = apply_profile(sc, profile)
    seed = int(old["seed"])
    ident = identity(
        version=LEGACY_VERSION,
        algorithm=algorithm,
        params=params,
        scenario_hash=digest,
        waypoints=int(old["waypoints"]),
        budget=budget,
        pop_size=pop,
        profile=profile,
        encoding=asdict(resolved_sc.encoding),
        repair_style=repair.style,
        seeding={"scheme": LEGACY_SEEDING, "seed": seed},
    )
    hist = np.array([math.inf if v is None else float(v) for v in old.get("history") or []], dtype=float)
    hist_evals = np.minimum(pop * np.arange(1, hist.size + 1, dtype=np.int64), budget)
    on_grid = history_on_grid(hist, hist_evals, history_grid(budget)) if hist.size else np.array([])
    cost = old.get("cost")
    return RunRecord(
        run_id=run_id_of(ident),
        experiment=experiment,
        label=DISPLAY_NAMES.get(algorithm, algorithm),
        algorithm=algorithm,
        params=params,
        scenario=str(old["scenario"]),
        case=paper_case(str(old["scenario"])),
        scenario_hash=digest,
        waypoints=int(old["waypoints"]),
        run_index=seed - 1,
        seed=seed,
        pop_size=pop,
        budget=budget,
        profile=profile,
        encoding={},
        version=LEGACY_VERSION,
        cost=math.inf if cost is None else float(cost),
        feasible=cost is not None,
        terms={k: float(v) for k, v in (old.get("terms") or {}).items()},
        evaluations=int(old.get("evaluations", budget)),
        wall_time_s=float(old["wall_time_s"]),
        path=[[float(v) for v in p] for p in old.get("path") or []],
        history=tuple(float(v) for v in on_grid),
        repair_style=repair.style,
        config={**ident, "history_evaluations": "assumed pop_size per iteration"},
    )
