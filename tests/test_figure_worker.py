"""The figure worker of ``plan --out``: the same files as drawing in-process, and nothing lost when it fails."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from uavplan import figure_worker
from uavplan.figure_worker import FigureWorker
from uavplan.planner import PlanResult, plan_path, write_plan
from uavplan.scenario import default_scenario

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the worker forks (Linux only)")
PNGS = ("view3d.png", "top.png", "convergence.png")


@pytest.fixture(scope="module")
def plan() -> PlanResult:
    return plan_path(default_scenario(), "acosrar", pop_size=30, iterations=5, seed=4)


@pytest.fixture
def worker_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """Start workers even where this process may use one CPU only (the mechanism is the same)."""
    monkeypatch.setattr(figure_worker, "usable", lambda: True)


def _start(plan: PlanResult) -> FigureWorker:
    worker = FigureWorker.start(plan.scenario)
    assert worker is not None
    return worker


def test_worker_draws_the_very_files_of_an_in_process_run(
    plan: PlanResult, worker_here: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with _start(plan) as worker, monkeypatch.context() as m:
        in_here: list[str] = []
        m.setattr("uavplan.planner.draw_figure", lambda job, _target: in_here.append(job[0]))  # after the fork
        by_worker = write_plan(plan, tmp_path / "w", worker=worker)
    assert in_here == []  # the worker drew every figure
    in_process = write_plan(plan, tmp_path / "p")
    assert by_worker.failed == in_process.failed == {}
    assert [p.name for p in by_worker.files.values()] == [p.name for p in in_process.files.values()]
    for name in (*PNGS, "path.csv"):
        assert (tmp_path / "w" / name).read_bytes() == (tmp_path / "p" / name).read_bytes(), name


def test_a_dead_worker_costs_no_figure(plan: PlanResult, worker_here: None, tmp_path: Path) -> None:
    worker = _start(plan)
    worker._process.kill()
    worker._process.join()
    written = write_plan(plan, tmp_path, worker=worker)
    assert written.failed == {}
    assert all((tmp_path / name).stat().st_size > 0 for name in PNGS)


def test_a_figure_failing_in_the_worker_is_one_line_and_the_others_are_written(
    plan: PlanResult,
    worker_here: None,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import uavplan.plotting

    def broken(*_: object) -> None:
        raise RuntimeError("no top view\ntoday")

    monkeypatch.setattr(uavplan.plotting, "plot_top", broken)  # before the fork: the worker has it too
    with _start(plan) as worker:
        written = write_plan(plan, tmp_path, worker=worker)
    assert written.failed == {"top.png": "RuntimeError: no top view\ntoday"}
    assert (
        "top" not in written.files and (tmp_path / "view3d.png").is_file() and (tmp_path / "convergence.png").is_file()
    )


def test_no_worker_unless_asked_for_and_where_it_cannot_help(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(figure_worker.ENV, raising=False)
    assert not figure_worker.usable() and FigureWorker.start() is None
    monkeypatch.setenv(figure_worker.ENV, "1")
    monkeypatch.setattr(figure_worker.os, "sched_getaffinity", lambda _pid: {0, 1})
    assert figure_worker.usable()
    monkeypatch.setattr(figure_worker.os, "sched_getaffinity", lambda _pid: {0})
    assert not figure_worker.usable()


def test_plan_out_through_the_worker_writes_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_cli_cost import run_main  # the in-process CLI runner the CLI tests share

    monkeypatch.setenv(figure_worker.ENV, "1")
    monkeypatch.setattr(figure_worker.os, "sched_getaffinity", lambda _pid: {0, 1})
    in_here: list[str] = []  # figures drawn in this process: none, when the worker drew them all
    monkeypatch.setattr("uavplan.planner.draw_figure", lambda job, _target: in_here.append(job[0]))
    code, out, err = run_main(monkeypatch, capsys, "plan", "--pop", "20", "--iters", "3", "--out", str(tmp_path))
    assert code == 0, err
    assert in_here == []
    assert all(name in out and (tmp_path / name).stat().st_size > 0 for name in PNGS)
