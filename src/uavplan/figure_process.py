"""A second process for ``plan --out``'s PNG figures, started before the search.

Importing matplotlib and drawing the three PNGs take about 0.6 s, more than a paper-budget search. On a
machine where the command may use two or more cores, a process started before the search (once the request is checked)
imports matplotlib while the search runs, then draws the PNGs while the main process writes the data
files and view.html. The PNGs are the same bytes either way: the same functions draw them. With one
usable core, or if the process cannot start or dies, the main process draws them itself.
"""

from __future__ import annotations

import importlib
import multiprocessing
import signal
from dataclasses import dataclass, field
from functools import partial
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from .files import try_write
from .machine import usable_cores

#: How long the main process waits for the figures before it draws them itself (a hung process).
RESULT_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class FigureJob:
    """One PNG: ``uavplan.plotting.<function>(*args, target, title)``."""

    name: str
    function: str
    args: tuple[Any, ...]
    target: Path
    title: str


def draw(job: FigureJob) -> str | None:
    """Draw one figure in this process: None, or why it failed (as :func:`uavplan.files.try_write` says)."""
    return try_write(partial(_call_plotting, job))


def _call_plotting(job: FigureJob) -> None:
    plotting = importlib.import_module(f"{__package__}.plotting")  # in the writer: a failed import is a reason too
    getattr(plotting, job.function)(*job.args, job.target, job.title)


@dataclass
class FigureProcess:
    """A started figure process: :meth:`submit` the jobs once, then :meth:`collect` what each gave."""

    _conn: Connection
    _process: Any  # multiprocessing's SpawnProcess
    _submitted: list[FigureJob] = field(default_factory=list)

    @classmethod
    def start(cls) -> FigureProcess | None:
        """A figure process when two or more cores are usable and it starts; None means: draw in-process."""
        if usable_cores() < 2:
            return None
        # spawn, not fork: the parent may already run threads (OpenBLAS, numba), which a fork would not carry.
        context = multiprocessing.get_context("spawn")
        try:
            parent_end, child_end = context.Pipe()
            process = context.Process(target=_serve, args=(child_end,), name="uavplan-figures", daemon=True)
            with _sigint_ignored():  # inherited through exec: ^C is the parent's to handle, never a child traceback
                process.start()
        except (OSError, RuntimeError):
            return None
        child_end.close()
        return cls(parent_end, process)

    def submit(self, jobs: list[FigureJob]) -> bool:
        """Send the jobs; False (nothing sent) when the process is gone."""
        try:
            self._conn.send(jobs)
        except (OSError, ValueError):
            return False
        self._submitted = list(jobs)
        return True

    def collect(self) -> dict[str, str | None]:
        """Each submitted job's result, by name; the process's unfinished jobs drawn here instead."""
        reasons: dict[str, str | None] = {}
        try:
            if self._conn.poll(RESULT_TIMEOUT_S):
                reasons = self._conn.recv()
        except (EOFError, OSError):  # the process died: draw what it did not
            reasons = {}
        return {job.name: reasons[job.name] if job.name in reasons else draw(job) for job in self._submitted}

    def close(self) -> None:
        """End the process at once: its PNGs are written before it answers, and its interpreter's exit (matplotlib
        loaded) would take a tenth of a second longer for nothing."""
        self._conn.close()
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()


class _sigint_ignored:
    """SIGINT ignored inside the block (where this thread may set signal handlers; elsewhere a no-op)."""

    def __enter__(self) -> None:
        try:
            self._old: Any = signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:  # not the main thread
            self._old = None

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _serve(conn: Connection) -> None:
    """The figure process: import matplotlib at once, then draw one list of jobs and send back the results."""
    try:
        importlib.import_module(f"{__package__}.plotting")  # the point: loaded while the parent searches
    except Exception:  # each job's draw then reports the reason
        pass
    try:
        jobs: list[FigureJob] = conn.recv()
        conn.send({job.name: draw(job) for job in jobs})
    except (EOFError, OSError):  # the parent ended without figures (an error, ^C) or stopped waiting
        return
