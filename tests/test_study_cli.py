"""``uavplan experiment``: a study file with flag overrides, the flag-only form, exports and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from uavplan.cli import app

STUDY = """
name = "cli"
scenarios = ["default"]
waypoints = [10]
runs = 5
pop_size = 20
iterations = 2

[[algorithms]]
name = "acor"

[[algorithms]]
name = "acosrar"
label = "ours"
"""


def _invoke(*args: str) -> Any:
    return CliRunner().invoke(app, list(args))


def test_study_file_with_overrides_then_exports(tmp_path: Path) -> None:
    config = tmp_path / "study.toml"
    config.write_text(STUDY, encoding="utf-8")
    db = str(tmp_path / "r.db")
    res = _invoke("experiment", str(config), "--store", db, "--runs", "2", "--jobs", "1", "--reference", "ours")
    assert res.exit_code == 0, res.stderr
    assert "4 of 4 runs in" in res.stdout and "4 ran now, 0 were there, 0 failed" in res.stdout
    assert "ours" in res.stdout and "ACO_R" in res.stdout and "±" in res.stdout
    assert "study cli: 4 runs" in res.stderr and "finished: 4/4 runs, 0 failed" in res.stderr
    res = _invoke("experiment", str(config), "--store", db, "--runs", "2", "--dry-run")
    assert res.exit_code == 0 and "study cli: 4 runs (4 distinct)" in res.stderr
    assert "4 of the 4 distinct runs are in" in res.stdout
    jsonl, table = tmp_path / "r.jsonl", tmp_path / "r.csv"
    res = _invoke("experiment", "--store", db, "--export-jsonl", str(jsonl), "--export-csv", str(table))
    assert res.exit_code == 0 and "wrote 4 records" in res.stdout
    rows = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert {r["label"] for r in rows} == {"ACO_R", "ours"} and len(table.read_text().splitlines()) == 5
    # Another --pop is another set of runs: the experiment's cells now show them (said, not mixed silently).
    res = _invoke("experiment", str(config), "--store", db, "--runs", "1", "--pop", "21", "--jobs", "1")
    assert res.exit_code == 0 and "2 runs replace runs of other settings" in res.stderr
    assert "2 of 2 runs" in res.stdout
    res = _invoke("experiment", "--store", db, "--name", "cli", "--export-jsonl", str(jsonl))
    rows = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert sorted((r["label"], r["run_index"], r["pop_size"]) for r in rows) == [
        ("ACO_R", 0, 21), ("ACO_R", 1, 20), ("ours", 0, 21), ("ours", 1, 20)
    ]  # fmt: skip


def test_flag_only_form_and_one_line_errors(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = _invoke("experiment", "-a", "acor,pso", "-s", "default", "-n", "10", "--seeds", "2", "--pop", "20",
                  "--iters", "2", "-j", "1", "-o", str(out))  # fmt: skip
    assert res.exit_code == 0, res.stderr
    assert (out / "results.db").is_file() and "4 of 4 runs" in res.stdout
    bad = tmp_path / "bad.toml"
    for text, message in (
        ('runz = 1\n[[algorithms]]\nname = "acor"\n', "runz: unknown key"),
        ('[[algorithms]]\nname = "acorr"\n', "algorithms[0].name: unknown algorithm 'acorr'"),
    ):
        bad.write_text(text, encoding="utf-8")
        res = _invoke("experiment", str(bad), "--store", str(tmp_path / "x.db"))
        assert res.exit_code == 2 and res.stderr.count("\n") == 1 and message in res.stderr, res.stderr
    res = _invoke("experiment", "-a", "acor", "-s", "default", "--reference", "pso", "--dry-run")
    assert res.exit_code == 2 and "--reference pso is not one of the study's variants (ACO_R)" in res.stderr
    res = _invoke("experiment", "--store", str(tmp_path / "none.db"), "--export-jsonl", str(tmp_path / "o.jsonl"))
    assert res.exit_code == 2 and "does not exist" in res.stderr


def test_ctrl_c_stops_a_grid_keeping_what_finished(tmp_path: Path) -> None:
    import contextlib
    import os
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    store = tmp_path / "r.db"
    # Runs of ~0.1 s: the 400 take far longer than the few this test waits for, even if its polling is held up.
    args = ["experiment", "-a", "acor", "-s", "default", "-n", "10", "--runs", "400", "--pop", "30", "--iters", "60"]
    # ^C handled as in a terminal even when this process was started with it ignored (a background job of a
    # script: the child would inherit that, and no SIGINT would reach it).
    code = (
        "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); from uavplan.cli import main; main()"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *args, "--store", str(store), "-j", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    done = 0
    deadline = time.monotonic() + 40
    while done < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
        if store.is_file():
            try:
                with contextlib.closing(sqlite3.connect(store, timeout=0.1)) as db:
                    done = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                pass
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err.splitlines()[-1] == "interrupted", err
    assert "stopped: " in err and "Traceback" not in err
    kept = sqlite3.connect(store).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert 3 <= kept < 400


def test_summary_legend_names_the_reference(tmp_path: Path) -> None:
    config = tmp_path / "study.toml"
    config.write_text(STUDY, encoding="utf-8")
    res = _invoke("experiment", str(config), "--store", str(tmp_path / "r.db"), "--runs", "3", "--jobs", "1")
    assert res.exit_code == 0, res.stderr
    legend = [line for line in res.stdout.splitlines() if line.startswith("p: ")]
    assert len(legend) == 1 and "against the reference variant ACO_R" in legend[0] and "* after mean" in legend[0]
    assert "partial" not in res.stdout
    res = _invoke("experiment", str(config), "--store", str(tmp_path / "r.db"), "--runs", "3", "--reference", "acosrar")
    assert "against the reference variant ours " in res.stdout  # the algorithm's one label is named


def test_a_grid_that_lost_its_scheduler_exits_1_and_marks_partial_cells(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    from test_study_runner import _HalfLostClient

    monkeypatch.setattr(distributed, "Client", _HalfLostClient)
    monkeypatch.setattr(distributed, "as_completed", lambda futures: iter(futures))
    config = tmp_path / "study.toml"
    config.write_text(STUDY, encoding="utf-8")
    db = str(tmp_path / "r.db")
    res = _invoke("experiment", str(config), "--store", db, "--runs", "3", "--scheduler", "tcp://127.0.0.1:8786")
    assert res.exit_code == 1, res.stderr
    assert "2 of 6 runs in" in res.stdout and "4 failed" in res.stdout
    rows = [line for line in res.stdout.splitlines() if line.endswith("partial")]
    assert len(rows) == 2 and all(" 1/3 " in r or " 2/3 " in r for r in rows), res.stdout  # done/planned
    assert "partial: 2 cells hold fewer runs than planned" in res.stdout
    assert "warning: 4 runs were lost to the infrastructure" in res.stderr
    assert "error: study cli is incomplete: 4 runs missing" in res.stderr
    monkeypatch.undo()
    res = _invoke("experiment", str(config), "--store", db, "--runs", "3", "--jobs", "1")
    assert res.exit_code == 0 and "4 ran now, 2 were there, 0 failed" in res.stdout and "partial" not in res.stdout
