"""The results store: exact round trip, shared runs, failures, schema refusal, flat exports, old JSON-lines import."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
from study_helpers import outcome, run, tiny_study

from uavplan.errors import StoreError
from uavplan.study.legacy import LEGACY_SEEDING, import_jsonl
from uavplan.study.records import HISTORY_POINTS, RunRecord, history_grid, history_on_grid
from uavplan.study.store import SCHEMA_VERSION, Store
from uavplan.study.tasks import expand
from uavplan.study.worker import Failure


def _records(study_changes: dict | None = None) -> list:
    return [run(t) for t in expand(tiny_study(**(study_changes or {})))]


def test_records_round_trip_exactly(tmp_path: Path) -> None:
    records = _records()
    with Store(tmp_path / "r.db") as store:
        for r in records:
            store.add(r)
        back = store.records("tiny")
    assert sorted(back, key=lambda r: r.run_id) == sorted(records, key=lambda r: r.run_id)
    r = back[0]
    assert len(r.history) == HISTORY_POINTS and r.history[-1] == r.cost and r.evaluations == 60
    assert r.config["seeding"]["base_seed"] == 5 and r.config["algorithm"] == r.algorithm
    assert list(history_grid(r.budget))[-1] == r.budget
    # An infeasible run (cost inf, history inf before its first feasible point) survives the store as well.
    infeasible = replace(r, run_id="x" * 24, cost=math.inf, feasible=False, history=(math.inf, 3.5))
    with Store(tmp_path / "r.db") as store:
        store.add(infeasible)
        got = next(x for x in store.records() if x.run_id == "x" * 24)
    assert got == infeasible


def test_experiments_share_runs_and_failures_are_retried(tmp_path: Path) -> None:
    tasks = expand(tiny_study(runs=1))
    other = expand(tiny_study(runs=1, name="other", algorithms=[{"name": "acor", "label": "ACO_R again"}]))
    assert other[0].run_id == tasks[0].run_id
    with Store(tmp_path / "r.db") as store:
        store.plan(tasks + other)
        assert {p.status for p in store.planned()} == {"pending"}
        store.add_failure(Failure(tasks[1], "it broke"))
        store.add(run(tasks[0]))
        assert store.experiments() == ["other", "tiny"]
        assert [r.label for r in store.records("other")] == ["ACO_R again"]
        assert [(p.label, p.status) for p in store.planned("tiny")] == [("ACO_R", "done"), ("PSO", "failed")]
        assert [f.message for f in store.failures("tiny")] == ["it broke"]
        store.add(run(tasks[1]))
        assert store.failures() == [] and len(store.records()) == 3


def test_a_store_of_another_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "r.db"
    Store(path).close()
    for version in ("0", str(SCHEMA_VERSION + 1)):
        db = sqlite3.connect(path)
        with db:
            db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (version,))
        db.close()
        with pytest.raises(StoreError, match=f"schema version {version}; this uavplan reads version {SCHEMA_VERSION}"):
            Store(path)
    foreign = tmp_path / "foreign.db"
    db = sqlite3.connect(foreign)
    db.execute("CREATE TABLE t (x)")
    db.close()
    with pytest.raises(StoreError, match="not a uavplan results store"):
        Store(foreign)
    text = tmp_path / "text.db"
    text.write_text("hello, this is not a database at all " * 10)
    with pytest.raises(StoreError, match="not a uavplan results store"):
        Store(text)
    with pytest.raises(StoreError, match="does not exist"):
        Store(tmp_path / "missing.db", create=False)


def test_exports_to_jsonl_and_csv(tmp_path: Path) -> None:
    records = _records()
    with Store(tmp_path / "r.db") as store:
        for r in records:
            store.add(r)
        assert store.export_jsonl(tmp_path / "r.jsonl") == len(records)
        assert store.export_table(tmp_path / "r.csv", "tiny") == len(records)
        # A study the store does not hold is named, with the ones it holds, instead of an empty answer.
        for read in (store.records, store.planned, store.failures):
            with pytest.raises(StoreError, match="holds no experiment 'no such experiment' \\(it holds tiny\\)"):
                read("no such experiment")
        with pytest.raises(StoreError, match="holds no experiment 'no such experiment'"):
            store.export_table(tmp_path / "none.csv", "no such experiment")
        assert not (tmp_path / "none.csv").exists()
        lines = [json.loads(x) for x in (tmp_path / "r.jsonl").read_text().splitlines()]
        # JSON has no infinity: an infinite cost or best-so-far (before the first population is paid) is null.
        finite = [[v if math.isfinite(v) else None for v in r.history] for r in store.records()]
        when = [[v if math.isfinite(v) else None for v in r.history_seconds] for r in store.records()]
        assert lines == [
            asdict(r) | {"history": h, "history_seconds": t}
            for r, h, t in zip(store.records(), finite, when, strict=True)
        ]
        assert None in finite[0]
        with (tmp_path / "r.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert [float(r["cost"]) for r in rows] == [r.cost for r in store.records()]
        assert json.loads(rows[0]["path"]) == store.records()[0].path
        assert float(rows[0]["term_length"]) == store.records()[0].terms["length"]
        try:
            import pyarrow.parquet as pq
        except ImportError:
            with pytest.raises(StoreError, match="pyarrow"):
                store.export_table(tmp_path / "r.parquet")
        else:
            store.export_table(tmp_path / "r.parquet")
            assert pq.read_table(tmp_path / "r.parquet").num_rows == len(records)


def _old_record(algorithm: str, seed: int) -> dict:
    """A record as the old JSON-lines ``uavplan experiment`` wrote it (seeded default_rng(seed))."""
    from uavplan.planner import plan_path
    from uavplan.scenario import resolve_scenario

    plan = plan_path(resolve_scenario("default", 10), algorithm, pop_size=20, iterations=2, seed=seed)
    res = plan.result
    return {
        "algorithm": algorithm,
        "scenario": "default",
        "waypoints": 10,
        "seed": seed,
        "pop_size": 20,
        "iterations": 2,
        "profile": "paper",
        "cost": res.cost,
        "feasible": res.feasible,
        "terms": res.info["terms"],
        "evaluations": res.evaluations,
        "iterations_run": res.iterations,
        "wall_time_s": res.wall_time,
        "history": res.history.tolist(),
        "path": plan.points.tolist(),
        "_evaluations": res.history_evaluations.tolist(),  # not in the old format; the test's truth
    }


def test_old_json_lines_folders_are_imported(tmp_path: Path) -> None:
    old = [_old_record(a, s) for a in ("acor", "pso") for s in (1, 2)]
    folder = tmp_path / "table2"
    folder.mkdir()
    (folder / "results.jsonl").write_text("\n".join(json.dumps(r) for r in old) + '\n{"algorithm": "ac')
    with Store(tmp_path / "r.db") as store:
        assert import_jsonl(folder, store) == 4
        assert import_jsonl(folder / "results.jsonl", store) == 4  # again: nothing new
        records = store.records("table2")
        new_ids = {t.run_id for t in expand(tiny_study())}
    assert len(records) == 4 and not ({r.run_id for r in records} & new_ids)
    by_key = {(r.algorithm, r.seed): r for r in records}
    for o in old:
        r = by_key[(o["algorithm"], o["seed"])]
        assert r.cost == o["cost"] and r.path == o["path"] and r.terms == o["terms"] and r.run_index == o["seed"] - 1
        assert r.config["seeding"]["scheme"] == LEGACY_SEEDING and r.label in ("ACO_R", "PSO")
        assert r.history[-1] == o["history"][-1] and r.budget == 60 and r.params["pop_size"] == 20
        # ACO_R and PSO spend one population per iteration, so the import's assumption places the history exactly.
        true = history_on_grid(np.array(o["history"]), np.array(o["_evaluations"]), history_grid(60))
        assert r.history == tuple(true.tolist())
    (tmp_path / "bad.jsonl").write_text('{"algorithm": "acor"}\n')
    with Store(tmp_path / "r.db") as store, pytest.raises(StoreError, match="record 1 has no scenario"):
        import_jsonl(tmp_path / "bad.jsonl", store)


def test_the_store_is_refused_cleanly_by_the_cli(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from uavplan.cli import app

    (tmp_path / "x.db").write_text("not sqlite " * 20)
    res = CliRunner().invoke(app, ["experiment", "--store", str(tmp_path / "x.db"), "--export-jsonl", "o.jsonl"])
    assert res.exit_code == 2 and res.stderr.startswith("error: ") and "not a uavplan results store" in res.stderr


def test_a_cell_planned_again_with_other_settings_shows_the_new_run(tmp_path: Path) -> None:
    first, second = expand(tiny_study(runs=1)), expand(tiny_study(runs=1, pop_size=21))
    with Store(tmp_path / "r.db") as store:
        assert store.plan(first) == 0
        for t in first:
            store.add(run(t))
        assert store.plan(first) == 0 and store.plan(second) == 2
        assert {p.status for p in store.planned("tiny")} == {"pending"}
        for t in second:
            store.add(run(t))
        assert {r.pop_size for r in store.records("tiny")} == {21} and len(store.records()) == 2
        # The first settings' runs are kept and come back without running when those settings do.
        assert {t.run_id for t in first} <= store.done_ids()
        assert store.plan(first) == 2 and {r.pop_size for r in store.records()} == {20}
        assert all(r.host for r in store.records())


def test_runs_of_an_older_identity_are_adopted_only_when_they_reproduce(tmp_path: Path) -> None:
    from uavplan.study.adopt import adopt_runs

    tasks = expand(tiny_study())
    records = [run(t) for t in tasks]

    def older(r: RunRecord, cost_shift: float = 0.0) -> RunRecord:
        """The run as an older version would have keyed it: another scenario hash, one encoding element fewer."""
        encoding = {k: v for k, v in r.config["encoding"].items() if k != "r_min_factor"}
        return replace(
            r,
            run_id="old-" + r.run_id,
            scenario_hash="old",
            cost=r.cost + cost_shift,
            config={**r.config, "encoding": encoding, "scenario_hash": "old"},
        )

    with Store(tmp_path / "bad.db") as store:
        for r in records:
            store.add(older(r, cost_shift=1.0))
        with pytest.raises(StoreError, match="do not reproduce under this version; no runs adopted"):
            adopt_runs(store, tasks)
        assert all(i.startswith("old-") for i in store.done_ids())
    with Store(tmp_path / "r.db") as store:
        for r in records:
            store.add(older(r))
        store.add(replace(older(records[0]), experiment="other", label="shared"))  # a run two studies share
        assert adopt_runs(store, tasks) == len(tasks)
        assert store.done_ids() == {t.run_id for t in tasks}
        assert {r.run_id: outcome(r) for r in store.records("tiny")} == {r.run_id: outcome(r) for r in records}
        assert store.records("other")[0].run_id == tasks[0].run_id
        assert adopt_runs(store, tasks) == 0


def test_history_seconds_are_kept_beside_the_runs(tmp_path: Path) -> None:
    """Each run's time axis (seconds at its history points) round-trips; a store without the side table reads ()."""
    records = _records()
    r = records[0]
    assert len(r.history_seconds) == len(r.history) == HISTORY_POINTS
    recorded = [t for t in r.history_seconds if math.isfinite(t)]
    assert recorded == sorted(recorded) and 0.0 <= recorded[0] and recorded[-1] <= r.wall_time_s
    # a best-so-far on the grid always has the time it was recorded at
    assert all(math.isfinite(t) for t, h in zip(r.history_seconds, r.history, strict=True) if math.isfinite(h))
    with Store(tmp_path / "r.db") as store:
        for x in records:
            store.add(x)
        assert [x.history_seconds for x in store.records()] == [
            x.history_seconds for x in sorted(records, key=lambda y: (y.label, y.run_index))
        ]
    db = sqlite3.connect(tmp_path / "r.db")
    with db:
        db.execute("DROP TABLE history_seconds")  # a store written before the time axis was kept
    db.close()
    with Store(tmp_path / "r.db") as store:
        assert {x.history_seconds for x in store.records()} == {()}
