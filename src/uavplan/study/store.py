"""The results store: one SQLite file (standard-library sqlite3, WAL) that a grid writes as runs finish.

Tables:

- ``runs``: one row per finished run, keyed by run_id (the hash of its full configuration), with the
  resolved configuration as JSON, cost and terms, feasibility, evaluations, optimiser wall time, the
  best path and the best-so-far history on :func:`~uavplan.study.records.history_grid`;
- ``tasks``: the run each cell (experiment, label, scenario, waypoints, run index) of an experiment
  asked for last, with its sweep point (several experiments can share a run: the ablation's ACO_R is
  Table 6's);
- ``failures``: runs that raised, with the message (retried when the grid is run again);
- ``history_seconds``: for runs that kept it, the wall time of each history point (the time axis of the
  report's anytime curves); a side table, so a store written before it existed keeps its layout and version;
- ``meta``: the schema version; a store of another version is refused with a clear message.

Only one process writes (the grid's client); every finished run is one transaction, so a run killed
with SIGKILL loses only the runs in flight. The report reads :meth:`Store.records`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sqlite3
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, fields, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import StoreError
from .records import RunRecord

if TYPE_CHECKING:
    from .tasks import Task
    from .worker import Failure

#: Version of the table layout below. Bump it (and refuse or migrate older stores) when the layout changes.
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    algorithm TEXT NOT NULL,
    params TEXT NOT NULL,
    scenario TEXT NOT NULL,
    case_no INTEGER,
    scenario_hash TEXT NOT NULL,
    waypoints INTEGER NOT NULL,
    run_index INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    pop_size INTEGER NOT NULL,
    budget INTEGER NOT NULL,
    profile TEXT NOT NULL,
    encoding TEXT NOT NULL,
    repair_style TEXT NOT NULL,
    version TEXT NOT NULL,
    cost REAL,
    feasible INTEGER NOT NULL,
    terms TEXT NOT NULL,
    evaluations INTEGER NOT NULL,
    wall_time_s REAL NOT NULL,
    path TEXT NOT NULL,
    history TEXT NOT NULL,
    config TEXT NOT NULL,
    host TEXT NOT NULL,
    finished_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS tasks (
    experiment TEXT NOT NULL,
    label TEXT NOT NULL,
    run_id TEXT NOT NULL,
    sweep TEXT NOT NULL,
    algorithm TEXT NOT NULL,
    scenario TEXT NOT NULL,
    case_no INTEGER,
    waypoints INTEGER NOT NULL,
    run_index INTEGER NOT NULL,
    PRIMARY KEY (experiment, label, scenario, waypoints, run_index)
);
CREATE INDEX IF NOT EXISTS tasks_by_run ON tasks (run_id);
CREATE TABLE IF NOT EXISTS failures (
    run_id TEXT PRIMARY KEY,
    experiment TEXT NOT NULL,
    label TEXT NOT NULL,
    message TEXT NOT NULL,
    detail TEXT NOT NULL,
    config TEXT NOT NULL,
    failed_at TEXT NOT NULL
);
"""

#: The side table of the runs' time axes (created by the first run that has one; older stores lack it).
_SECONDS_SCHEMA = "CREATE TABLE IF NOT EXISTS history_seconds (run_id TEXT PRIMARY KEY, seconds TEXT NOT NULL)"

_RUN_COLUMNS = (
    "run_id, algorithm, params, scenario, case_no, scenario_hash, waypoints, run_index, seed, pop_size, budget, "
    "profile, encoding, repair_style, version, cost, feasible, terms, evaluations, wall_time_s, path, history, config, "
    "host"
)


@dataclass(frozen=True)
class PlannedRun:
    """A run an experiment asked for, and whether it is ``done``, ``failed`` or still ``pending``."""

    experiment: str
    label: str
    run_id: str
    algorithm: str
    scenario: str
    case: int | None
    waypoints: int
    run_index: int
    sweep: dict[str, Any]
    status: str


@dataclass(frozen=True)
class FailedRun:
    """A run that raised, as the store keeps it."""

    run_id: str
    experiment: str
    label: str
    message: str
    detail: str
    config: dict[str, Any]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _dumps(value: Any) -> str:
    """JSON for the store: floats as repr (they read back exactly), infinities as null."""
    return json.dumps(_finite(value), allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _inf(value: float | None) -> float:
    return math.inf if value is None else float(value)


class Store:
    """A results store at ``path`` (created unless ``create`` is False); use as a context manager or close()."""

    def __init__(self, path: str | os.PathLike[str], *, create: bool = True) -> None:
        self.path = Path(path)
        if not self.path.exists() and not create:
            raise StoreError(f"results store {self.path} does not exist")
        if self.path.is_dir():
            raise StoreError(f"results store {self.path} is a folder, not a file")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=60)
            self._check_or_create()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path} is not a uavplan results store: {exc}") from None
        except OSError as exc:
            raise StoreError(f"cannot open results store {self.path}: {exc.strerror or exc}") from None

    def _check_or_create(self) -> None:
        db = self._db
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if tables and "meta" not in tables:
            raise StoreError(f"{self.path} is an SQLite file but not a uavplan results store (no meta table)")
        if "meta" in tables:
            row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            found = row[0] if row else "none"
            if found != str(SCHEMA_VERSION):
                raise StoreError(
                    f"{self.path} has store schema version {found}; this uavplan reads version {SCHEMA_VERSION}. "
                    "Export it with the uavplan that wrote it (uavplan experiment --export-jsonl), or use a new store"
                )
        db.execute("PRAGMA synchronous = NORMAL")  # with WAL: durable across a killed process, fast per commit
        if "meta" in tables:
            return  # an existing store of this schema: nothing to write (a reader takes no lock)
        db.execute("PRAGMA journal_mode = WAL")  # persistent: stored in the file
        with db:
            db.executescript(_SCHEMA)
            db.execute(
                "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?), ('created', ?)",
                (str(SCHEMA_VERSION), _now()),
            )

    def close(self) -> None:
        """Close the database."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------------------------------ writing

    def plan(self, tasks: Iterable[Task]) -> int:
        """Record which run each cell of an experiment asks for, so a report can say what is missing.

        A cell (experiment, label, scenario, waypoints, run index) holds one run: planning it again
        with other settings points it at the new run (the old run stays in ``runs``, under its run_id,
        and is reused if those settings come back). Returns how many cells left a finished run for another.
        """
        tasks = list(tasks)
        before = self._cell_runs()
        rows = [
            (
                t.experiment,
                t.label,
                t.run_id,
                _dumps(t.sweep),
                t.algorithm,
                t.scenario,
                t.case,
                t.waypoints,
                t.run_index,
            )
            for t in tasks
        ]
        with self._db:
            self._db.executemany("INSERT OR REPLACE INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
        done = self.done_ids()
        previous = (before.get((t.experiment, t.label, t.scenario, t.waypoints, t.run_index)) for t in tasks)
        return sum(1 for t, old in zip(tasks, previous, strict=True) if old not in (None, t.run_id) and old in done)

    def _cell_runs(self) -> dict[tuple[str, str, str, int, int], str]:
        rows = self._db.execute("SELECT experiment, label, scenario, waypoints, run_index, run_id FROM tasks")
        return {(e, lab, sc, n, i): rid for e, lab, sc, n, i, rid in rows}

    def add(self, record: RunRecord, *, replaces: str | None = None) -> None:
        """Keep one finished run (one transaction): its row, its experiment's cell, no failure left.

        ``replaces`` names a run this one is (the same run under an older identity): every cell that
        pointed at it points at ``record`` instead, the old row goes, and its finish time is kept.
        """
        r = record
        finished = _now()
        if replaces is not None:
            row = self._db.execute("SELECT finished_at FROM runs WHERE run_id = ?", (replaces,)).fetchone()
            finished = row[0] if row else finished
        with self._db:
            self._db.execute(
                f"INSERT OR REPLACE INTO runs ({_RUN_COLUMNS}, finished_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    r.run_id,
                    r.algorithm,
                    _dumps(r.params),
                    r.scenario,
                    r.case,
                    r.scenario_hash,
                    r.waypoints,
                    r.run_index,
                    r.seed,
                    r.pop_size,
                    r.budget,
                    r.profile,
                    _dumps(r.encoding),
                    r.repair_style,
                    r.version,
                    r.cost if math.isfinite(r.cost) else None,
                    int(r.feasible),
                    _dumps(r.terms),
                    r.evaluations,
                    r.wall_time_s,
                    _dumps(r.path),
                    _dumps(list(r.history)),
                    _dumps(r.config),
                    r.host,
                    finished,
                ),
            )
            if r.history_seconds:
                self._db.execute(_SECONDS_SCHEMA)
                self._db.execute(
                    "INSERT OR REPLACE INTO history_seconds VALUES (?, ?)", (r.run_id, _dumps(list(r.history_seconds)))
                )
            if replaces is not None:
                self._db.execute("UPDATE tasks SET run_id = ? WHERE run_id = ?", (r.run_id, replaces))
                self._db.execute("DELETE FROM runs WHERE run_id = ?", (replaces,))
                if self._has_seconds():
                    self._db.execute("DELETE FROM history_seconds WHERE run_id = ?", (replaces,))
            self._db.execute(
                "INSERT OR REPLACE INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    r.experiment,
                    r.label,
                    r.run_id,
                    _dumps(r.sweep),
                    r.algorithm,
                    r.scenario,
                    r.case,
                    r.waypoints,
                    r.run_index,
                ),
            )
            self._db.execute("DELETE FROM failures WHERE run_id = ?", (r.run_id,))

    def add_failure(self, failure: Failure) -> None:
        """Keep a failed run's reason (replacing an earlier failure of the same run)."""
        t = failure.task
        with self._db:
            self._db.execute(
                "INSERT OR REPLACE INTO failures VALUES (?, ?, ?, ?, ?, ?, ?)",
                (t.run_id, t.experiment, t.label, failure.message, failure.detail, _dumps(t.identity()), _now()),
            )

    # ------------------------------------------------------------------------------------------ reading

    def _has_seconds(self) -> bool:
        """True when the store has the side table of history times."""
        sql = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'history_seconds'"
        return self._db.execute(sql).fetchone() is not None

    def _with_seconds(self, records: list[RunRecord]) -> list[RunRecord]:
        """``records`` with their time axes from the side table (unchanged when it is absent)."""
        if not self._has_seconds():
            return records
        times = {rid: text for rid, text in self._db.execute("SELECT run_id, seconds FROM history_seconds")}
        return [
            replace(r, history_seconds=tuple(_inf(v) for v in json.loads(times[r.run_id]))) if r.run_id in times else r
            for r in records
        ]

    def done_ids(self) -> set[str]:
        """run_ids of every finished run."""
        return {r[0] for r in self._db.execute("SELECT run_id FROM runs")}

    def experiments(self) -> list[str]:
        """Names of the experiments in the store."""
        return [r[0] for r in self._db.execute("SELECT DISTINCT experiment FROM tasks ORDER BY experiment")]

    def _require_experiment(self, experiment: str) -> None:
        """:class:`StoreError` naming the store's experiments when it holds none called ``experiment``."""
        if self._db.execute("SELECT 1 FROM tasks WHERE experiment = ? LIMIT 1", (experiment,)).fetchone() is None:
            held = self.experiments()
            raise StoreError(
                f"results store {self.path} holds no experiment '{experiment}' "
                f"(it holds {', '.join(held) if held else 'none'})"
            )

    def records(self, experiment: str | None = None) -> list[RunRecord]:
        """Every finished run of ``experiment`` (all experiments when None), one record per experiment and label.

        Ordered by experiment, label, scenario, waypoints and run index; :class:`StoreError` for an experiment
        the store does not hold.
        """
        sql = (
            f"SELECT t.experiment, t.label, t.sweep, {', '.join('r.' + c.strip() for c in _RUN_COLUMNS.split(','))} "
            "FROM tasks t JOIN runs r ON r.run_id = t.run_id"
        )
        order = "t.experiment, t.label, r.scenario, r.waypoints, r.run_index, r.run_id"
        return self._with_seconds([_record(row) for row in self._select(sql, "t.experiment", experiment, order)])

    def planned(self, experiment: str | None = None) -> list[PlannedRun]:
        """Every run the experiment asked for, with its status (``done``, ``failed`` or ``pending``)."""
        sql = (
            "SELECT t.experiment, t.label, t.run_id, t.algorithm, t.scenario, t.case_no, t.waypoints, t.run_index, "
            "t.sweep, CASE WHEN r.run_id IS NOT NULL THEN 'done' WHEN f.run_id IS NOT NULL THEN 'failed' "
            "ELSE 'pending' END FROM tasks t LEFT JOIN runs r ON r.run_id = t.run_id "
            "LEFT JOIN failures f ON f.run_id = t.run_id"
        )
        order = "t.experiment, t.label, t.scenario, t.waypoints, t.run_index"
        return [
            PlannedRun(e, lab, rid, alg, sc, case, n, idx, json.loads(sweep), status)
            for e, lab, rid, alg, sc, case, n, idx, sweep, status in self._select(
                sql, "t.experiment", experiment, order
            )
        ]

    def failures(self, experiment: str | None = None) -> list[FailedRun]:
        """Runs that raised and have not succeeded since."""
        sql = "SELECT run_id, experiment, label, message, detail, config FROM failures"
        rows = self._select(sql, "experiment", experiment, "experiment, label, run_id")
        return [FailedRun(a, b, c, d, e, json.loads(f)) for a, b, c, d, e, f in rows]

    def superseded(self) -> list[RunRecord]:
        """Finished runs no cell asks for any more (a cell's older settings), with no experiment or label."""
        sql = (
            f"SELECT '', '', '{{}}', {', '.join('r.' + c.strip() for c in _RUN_COLUMNS.split(','))} FROM runs r "
            "WHERE r.run_id NOT IN (SELECT run_id FROM tasks) "
            "ORDER BY r.algorithm, r.scenario, r.waypoints, r.run_index, r.run_id"
        )
        return self._with_seconds([_record(row) for row in self._db.execute(sql)])

    def finish_times(self) -> dict[str, datetime]:
        """When each finished run ended (UTC), by run_id: with its optimiser time, when the grid was busy."""
        return {rid: datetime.fromisoformat(at) for rid, at in self._db.execute("SELECT run_id, finished_at FROM runs")}

    def _select(self, sql: str, column: str, experiment: str | None, order: str) -> list[tuple[Any, ...]]:
        """Rows of ``sql``, only ``experiment``'s when given (``column`` holds the name), in ``order``."""
        if experiment is None:
            return list(self._db.execute(f"{sql} ORDER BY {order}"))
        self._require_experiment(experiment)
        return list(self._db.execute(f"{sql} WHERE {column} = ? ORDER BY {order}", (experiment,)))

    # ------------------------------------------------------------------------------------------ flat files

    def export_jsonl(self, path: str | os.PathLike[str], experiment: str | None = None) -> int:
        """Write every record as one JSON object per line (infinite costs as null); returns the count."""
        records = self.records(experiment)
        with Path(path).open("w", encoding="utf-8") as fh:
            for r in records:
                fh.write(_dumps(asdict(r)) + "\n")
        return len(records)

    def export_table(self, path: str | os.PathLike[str], experiment: str | None = None) -> int:
        """Write the records as CSV or, for a ``.parquet`` name, Parquet (needs pyarrow); returns the count."""
        rows = list(flat_rows(self.records(experiment)))
        target = Path(path)
        if target.suffix == ".parquet":
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise StoreError("writing Parquet needs pyarrow (pip install pyarrow); use a .csv name") from None
            pq.write_table(pa.Table.from_pylist(rows), target)
            return len(rows)
        columns = _columns(rows)
        with target.open("w", encoding="utf-8", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        return len(rows)


_JSON_FIELDS = {"params", "encoding", "terms", "path", "history", "history_seconds", "sweep", "config"}


def _record(row: Sequence[Any]) -> RunRecord:
    experiment, label, sweep, *rest = row
    values = dict(zip([c.strip() for c in _RUN_COLUMNS.split(",")], rest, strict=True))
    for key in _JSON_FIELDS - {"sweep", "history_seconds"}:
        values[key] = json.loads(values[key])
    values["case"] = values.pop("case_no")
    values["cost"] = _inf(values["cost"])
    values["feasible"] = bool(values["feasible"])
    values["history"] = tuple(_inf(v) for v in values["history"])
    return RunRecord(experiment=experiment, label=label, sweep=json.loads(sweep), **values)


def flat_rows(records: Iterable[RunRecord]) -> Iterator[dict[str, Any]]:
    """Records as flat rows: scalars as they are, cost terms as ``term_*`` columns, the rest as JSON text."""
    for r in records:
        row: dict[str, Any] = {}
        for f in fields(RunRecord):
            value = getattr(r, f.name)
            if f.name == "terms":
                row.update({f"term_{k}": v for k, v in value.items()})
            elif f.name in _JSON_FIELDS:
                row[f.name] = _dumps(value)
            else:
                row[f.name] = value
        yield row


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    cols: list[str] = [f.name for f in fields(RunRecord) if f.name != "terms"]
    for row in rows:
        cols += [k for k in row if k not in cols]
    return cols
