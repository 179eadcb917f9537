"""A second process for ``plan --out``'s PNG figures, started before the search.

Importing matplotlib and drawing the three PNGs take about 0.6 s, more than a paper-budget search. Where
a second core is usable and idle enough (:func:`uavplan.machine.spare_core`), a worker started before
the search (once the request is checked) imports matplotlib while the search runs, then draws the PNGs
while the main process writes the data files and view.html. The PNGs are the same bytes either way: the
same functions draw them. Without a spare core, or if the worker cannot start or dies, the main process
draws them itself.

An earlier, forked and opt-in worker was removed (commit baa3cdc) when no gain could be measured on a
loaded machine; this one is spawned, and used by default where :func:`spare_core` says it pays.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import signal
from dataclasses import dataclass, field
from functools import partial
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from .files import try_write
from .machine import spare_core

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
class FigureWorker:
    """A started figure worker: :meth:`submit` the jobs once, then :meth:`collect` what each gave."""

    _conn: Connection
    _process: Any  # multiprocessing's SpawnProcess
    _submitted: list[FigureJob] = field(default_factory=list)

    @classmethod
    def start(cls) -> FigureWorker | None:
        """A figure worker where a spare core is usable and it starts; None means: draw in-process."""
        if not spare_core():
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
        """Send the jobs; False (nothing sent) when the worker is gone."""
        try:
            self._conn.send(jobs)
        except (OSError, ValueError):
            return False
        self._submitted = list(jobs)
        return True

    def collect(self) -> dict[str, str | None]:
        """Each submitted job's result, by name; the worker's unfinished jobs drawn here instead."""
        reasons: dict[str, str | None] = {}
        try:
            if self._conn.poll(RESULT_TIMEOUT_S):
                reasons = self._conn.recv()
        except (EOFError, OSError):  # the worker died: draw what it did not
            pass
        return {job.name: reasons[job.name] if job.name in reasons else draw(job) for job in self._submitted}

    def close(self) -> None:
        """End the worker at once: its PNGs are written before it answers, and its interpreter's exit (matplotlib
        loaded) would take a tenth of a second longer for nothing."""
        self._conn.close()
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()


class _sigint_ignored:
    """SIGINT ignored inside the block (where this thread may set signal handlers; elsewhere a no-op), and always
    handled again after it: left ignored, ^C would stop nothing in this process nor in any it starts later."""

    def __enter__(self) -> None:
        try:
            self._old: Any = signal.signal(signal.SIGINT, signal.SIG_IGN)
            self._set = True
        except ValueError:  # not the main thread
            self._set = False

    def __exit__(self, *exc: object) -> None:
        if self._set:
            # None: the handler before was not set from Python (a C library's); Python's own is the nearest one.
            signal.signal(signal.SIGINT, signal.default_int_handler if self._old is None else self._old)


def _serve(conn: Connection) -> None:
    """The figure worker: import matplotlib at once, then draw one list of jobs and send back the results."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # nothing of the worker's on the user's terminal or in a pipe they read: reasons go back
    os.dup2(devnull, 2)
    try:
        importlib.import_module(f"{__package__}.plotting")  # the point: loaded while the parent searches
    except Exception:  # each job's draw then reports the reason
        pass
    try:
        jobs: list[FigureJob] = conn.recv()
        conn.send({job.name: draw(job) for job in jobs})
    except (EOFError, OSError):  # the parent ended without figures (an error, ^C) or stopped waiting
        return
