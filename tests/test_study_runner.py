"""Running a grid: the same store whatever runs it (1 or 2 processes, a Dask cluster, killed and resumed)."""

from __future__ import annotations

import io
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from study_helpers import contents, tiny_study

from uavplan.study.progress import GridProgress
from uavplan.study.records import HISTORY_POINTS
from uavplan.study.runner import pending, records_of, run_study, run_tasks
from uavplan.study.store import Store
from uavplan.study.tasks import expand
from uavplan.study.worker import Failure


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The tiny grid run in this process, one run after the other."""
    path = tmp_path_factory.mktemp("ref") / "r.db"
    with Store(path) as store:
        _, done = run_study(tiny_study(), store, jobs=1, progress=io.StringIO())
        assert done.ran == 6 and done.failed == 0
        return contents(store)


def test_two_worker_processes_give_the_same_store(tmp_path: Path, reference: dict) -> None:
    with Store(tmp_path / "r.db") as store:
        _, done = run_study(tiny_study(), store, jobs=2, progress=io.StringIO())
        assert done.ran == 6
        assert contents(store) == reference
        # Resuming does nothing; more runs per cell only add the new ones.
        _, again = run_study(tiny_study(), store, jobs=2, progress=io.StringIO())
        assert (again.ran, again.skipped) == (0, 6)
        tasks, more = run_study(tiny_study(runs=4), store, jobs=1, progress=io.StringIO())
        assert (more.ran, more.skipped) == (2, 6) and len(records_of(store, tasks)) == 8


def test_a_failing_run_is_recorded_not_fatal(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from uavplan.study import worker

    real = worker._plan

    def flaky(task, sc, pop_size, budget):
        if task.algorithm == "pso" and task.run_index == 1 and pop_size == task.pop_size:
            raise RuntimeError("boom")
        return real(task, sc, pop_size, budget)

    monkeypatch.setattr(worker, "_plan", flaky)
    seen: list = []
    with Store(tmp_path / "r.db") as store:
        done = run_tasks(expand(tiny_study()), store, jobs=1, progress=io.StringIO(), on_outcome=seen.append)
        assert (done.ran, done.failed) == (5, 1)
        (failure,) = store.failures()
        assert failure.message == "RuntimeError: boom" and failure.label == "PSO"
        assert sum(isinstance(o, Failure) for o in seen) == 1
        monkeypatch.setattr(worker, "_plan", real)
        done = run_tasks(expand(tiny_study()), store, jobs=1, progress=io.StringIO())
        assert (done.ran, done.skipped, done.failed) == (1, 5, 0) and store.failures() == []


def _grid_command(config: Path, store: Path, jobs: int) -> list[str]:
    code = "from uavplan.cli import main; main()"
    return [sys.executable, "-c", code, "experiment", str(config), "--store", str(store), "--jobs", str(jobs)]


def _count(store: Path) -> int:
    try:
        db = sqlite3.connect(store, timeout=5)
        try:
            return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            db.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_sigkill_then_resume_gives_the_uninterrupted_store(tmp_path: Path) -> None:
    config = tmp_path / "grid.toml"
    config.write_text(
        'name = "killed"\nscenarios = ["default"]\nwaypoints = [10]\nruns = 40\nbase_seed = 3\npop_size = 30\n'
        'iterations = 12\n[[algorithms]]\nname = "acor"\n',
        encoding="utf-8",
    )
    env = {**os.environ, "UAVPLAN_DEBUG": "1"}
    killed = tmp_path / "killed.db"
    proc = subprocess.Popen(
        _grid_command(config, killed, 2), env=env, start_new_session=True, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 50
    while _count(killed) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the client and its workers, mid-grid
    proc.wait()
    at_kill = _count(killed)
    assert 3 <= at_kill < 40, (
        f"the grid was not killed mid-way ({at_kill} runs): {proc.stderr.read() if proc.stderr else ''}"
    )
    resumed = subprocess.run(_grid_command(config, killed, 1), env=env, capture_output=True, text=True, timeout=55)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{40 - at_kill} ran now, {at_kill} were there" in resumed.stdout
    with Store(tmp_path / "whole.db") as whole, Store(killed) as store:
        from uavplan.study.config import load_study

        run_study(load_study(config), whole, jobs=1, progress=io.StringIO())
        assert contents(store) == contents(whole) and len(contents(whole)) == 40


def test_a_dask_cluster_gives_the_same_store(tmp_path: Path, reference: dict) -> None:
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        Store(tmp_path / "r.db") as store,
    ):
        _, done = run_study(tiny_study(), store, scheduler=cluster.scheduler_address, progress=io.StringIO())
        assert done.ran == 6 and contents(store) == reference


def test_progress_lines_when_not_a_terminal() -> None:
    out = io.StringIO()
    with GridProgress(3, stream=out, interval=0.0) as bar:
        bar.advance()
        bar.advance(failed=True)
        bar.advance()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("1/3 runs, 0 failed, elapsed 0:00, ETA ")
    assert lines[-1].startswith("finished: 3/3 runs, 1 failed")
    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt), GridProgress(3, stream=out, interval=60.0) as bar:
        bar.advance()
        raise KeyboardInterrupt
    assert out.getvalue().startswith("stopped: 1/3 runs, 0 failed")


def test_progress_bar_on_a_terminal() -> None:
    out = io.StringIO()
    with GridProgress(2, stream=out, bar=True) as bar:
        bar.advance()
        bar.advance(failed=True)
    assert "2/2" in out.getvalue() and "failures 1" in out.getvalue()


def test_pending_runs_go_run_index_by_run_index() -> None:
    tasks = expand(tiny_study(runs=3))
    todo = pending(tasks + tasks[:1], {tasks[0].run_id})
    assert [t.run_index for t in todo] == [0, 1, 1, 2, 2]
    assert [t.label for t in todo[:3]] == ["PSO", "ACO_R", "PSO"]


def test_a_run_without_a_feasible_start_is_a_result_of_its_cell(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No feasible start is an infeasible run (cost inf) kept with the cell's results, not a failure to retry."""
    from uavplan.errors import InfeasibleScenarioError
    from uavplan.study import worker

    real = worker._plan

    def walled_in(task, sc, pop_size, budget):
        if task.algorithm == "pso" and task.run_index == 2 and pop_size == task.pop_size:
            raise InfeasibleScenarioError("default: no feasible path among 400 repaired random candidates", 400)
        return real(task, sc, pop_size, budget)

    monkeypatch.setattr(worker, "_plan", walled_in)
    with Store(tmp_path / "r.db") as store:
        done = run_tasks(expand(tiny_study()), store, jobs=1, progress=io.StringIO())
        assert (done.ran, done.failed, done.lost) == (6, 0, 0) and store.failures() == []
        (none,) = [r for r in store.records() if not r.feasible]
        assert (none.label, none.run_index, none.cost, none.evaluations, none.path) == ("PSO", 2, math.inf, 400, [])
        assert len(none.history) == HISTORY_POINTS and all(math.isinf(v) for v in none.history)


class _LostFuture:
    """A Dask future whose result is lost with the scheduler (what a killed scheduler leaves the client)."""

    def __init__(self, task: object, lost: bool) -> None:
        self.task, self.lost = task, lost

    def result(self) -> object:
        if self.lost:
            raise OSError("Timed out trying to connect to tcp://127.0.0.1:8786 after 30 s")
        from uavplan.study.worker import execute

        return execute(self.task)

    def release(self) -> None:
        pass


class _HalfLostClient:
    """A stand-in for ``distributed.Client`` whose scheduler dies after the first two runs."""

    def __init__(self, address: str, timeout: str = "") -> None:
        self.submitted = 0

    def submit(self, fn: object, task: object, key: str = "", pure: bool = False) -> _LostFuture:
        self.submitted += 1
        return _LostFuture(task, lost=self.submitted > 2)

    def close(self) -> None:
        pass


def test_runs_lost_with_the_scheduler_are_lost_failures_and_rerun_completes(
    tmp_path: Path, reference: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(distributed, "Client", _HalfLostClient)
    monkeypatch.setattr(distributed, "as_completed", lambda futures: iter(futures))
    with Store(tmp_path / "r.db") as store:
        done = run_tasks(expand(tiny_study()), store, scheduler="tcp://127.0.0.1:8786", progress=io.StringIO())
        assert (done.ran, done.failed, done.lost) == (2, 4, 4)
        assert all(f.message.startswith("cluster worker failed: OSError") for f in store.failures())
        monkeypatch.undo()
        again = run_tasks(expand(tiny_study()), store, jobs=1, progress=io.StringIO())
        assert (again.ran, again.skipped, again.failed) == (4, 2, 0) and contents(store) == reference


def test_killing_one_of_two_dask_workers_mid_grid_is_survived(tmp_path: Path) -> None:
    """A worker process SIGKILLed after the first result: the scheduler reruns its tasks elsewhere, the store is
    complete and equal to the one-process grid."""
    distributed = pytest.importorskip("distributed")
    study = tiny_study(iterations=6)
    with Store(tmp_path / "one.db") as one:
        run_study(study, one, jobs=1, progress=io.StringIO())
        expected = contents(one)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
        ) as cluster,
        Store(tmp_path / "r.db") as store,
    ):
        # The worker processes' pids from their nannies, not from a second Client: with one, the grid's gather
        # after the kill failed in 2 of 10 tries ("RuntimeError: <Event> is bound to a different event loop").
        pids = sorted(nanny.process.pid for nanny in cluster.workers.values())
        killed: list[int] = []

        def kill_one(outcome: object) -> None:
            if not killed:
                killed.append(pids[0])
                os.kill(pids[0], signal.SIGKILL)

        done = run_tasks(
            expand(study), store, scheduler=cluster.scheduler_address, progress=io.StringIO(), on_outcome=kill_one
        )
        assert killed and (done.ran, done.failed) == (6, 0), [f.message for f in store.failures()]
        assert contents(store) == expected
