"""plan --out's figure worker: the same PNG files as drawing in-process, and every way it can fail falls back."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavplan import figure_worker, machine
from uavplan.figure_worker import FigureJob, FigureWorker
from uavplan.planner import plan_path, write_plan
from uavplan.scenario import default_scenario


@pytest.fixture(scope="module")
def small_plan():
    return plan_path(default_scenario(), "acosrar", pop_size=30, iterations=8, seed=3)


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figure_worker, "spare_core", lambda: True)  # CI machines may have one core, or a busy one


def _started() -> FigureWorker:
    process = FigureWorker.start()
    assert process is not None
    return process


def test_the_process_writes_the_files_drawing_here_writes(tmp_path: Path, small_plan, two_cores: None) -> None:
    here = write_plan(small_plan, tmp_path / "here")
    process = _started()
    try:
        there = write_plan(small_plan, tmp_path / "there", figure_worker=process)
    finally:
        process.close()
    assert not process._process.is_alive()
    assert [p.name for p in there.files.values()] == [p.name for p in here.files.values()]
    assert {"view3d", "top", "convergence"} <= set(there.files)
    assert there.failed == here.failed == {}
    for name in ("view3d.png", "top.png", "convergence.png"):
        assert (tmp_path / "there" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()


def test_a_figure_that_fails_there_is_reported_and_the_others_are_drawn(
    tmp_path: Path, small_plan, two_cores: None
) -> None:
    process = _started()
    try:
        assert process.submit(
            [
                FigureJob("bad", "no_such_figure", (), tmp_path / "bad.png", "t"),
                FigureJob(
                    "top", "plot_top", (small_plan.scenario, small_plan.points_abs, None), tmp_path / "top.png", "t"
                ),
            ]
        )
        reasons = process.collect()
    finally:
        process.close()
    assert reasons["bad"] is not None and reasons["bad"].startswith("AttributeError")
    assert reasons["top"] is None and (tmp_path / "top.png").stat().st_size > 0


def test_a_process_that_died_has_its_figures_drawn_here(tmp_path: Path, small_plan, two_cores: None) -> None:
    process = _started()
    process._process.kill()
    process._process.join()
    written = write_plan(small_plan, tmp_path, figure_worker=process)
    process.close()
    assert {"view3d", "top", "convergence"} <= set(written.files)
    assert written.failed == {}


def test_no_worker_without_a_spare_core(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figure_worker, "spare_core", lambda: False)
    assert FigureWorker.start() is None


@pytest.mark.parametrize(
    ("cores", "load", "spare"), [(1, 0.0, False), (2, 0.0, True), (2, 1.4, True), (2, 1.6, False), (4, 3.0, True)]
)
def test_a_spare_core_is_a_second_usable_core_idle_enough(
    cores: int, load: float, spare: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(machine, "usable_cores", lambda: cores)
    monkeypatch.setattr(machine.os, "getloadavg", lambda: (load, load, load))
    assert machine.spare_core() is spare


def test_closing_before_submitting_ends_the_process(two_cores: None) -> None:
    process = _started()
    process.close()
    assert not process._process.is_alive()


def test_a_process_that_dies_after_the_jobs_were_sent_has_them_drawn_here(
    tmp_path: Path, small_plan, two_cores: None
) -> None:
    process = _started()
    job = FigureJob("top", "plot_top", (small_plan.scenario, small_plan.points_abs, None), tmp_path / "top.png", "t")
    assert process.submit([job])
    process._process.kill()
    process._process.join()
    assert process.collect() == {"top": None}
    process.close()
    assert (tmp_path / "top.png").stat().st_size > 0


def test_sigint_is_handled_again_after_a_worker_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """Starting the worker ignores ^C only while it starts, also when the handler before was a C library's (which
    Python reports as None): left ignored, it was inherited by every later child (a study's ^C stopped nothing)."""
    import signal

    real = signal.signal
    before = signal.getsignal(signal.SIGINT)

    def as_after_a_c_library(signum: int, handler: object) -> object:
        old = real(signum, handler)  # type: ignore[arg-type]
        return None if handler is signal.SIG_IGN else old

    monkeypatch.setattr(signal, "signal", as_after_a_c_library)
    try:
        with figure_worker._sigint_ignored():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        real(signal.SIGINT, before)
