"""The PNG figures of ``plan --out`` drawn in a second process, while the plan itself runs.

Importing matplotlib and drawing three figures takes longer than the search it illustrates. On a
machine with a second core, :meth:`FigureWorker.start` forks a process before the search starts; it
imports matplotlib at once and then waits for the figures to draw, which :func:`planner.write_plan`
hands it once the result is there (and meanwhile writes view.html itself). Every figure the worker
does not report as written, because it failed, died or never answered, is drawn again in the
calling process, so the outcome (files and one-line failures) is the same as drawing them in order.

Opt-in (``UAVPLAN_FIGURE_WORKER=1``), and then used only where it can help and is safe: Linux (fork)
and two or more CPUs this process may run on. It pays only when the second core is idle: on the
shared 2-core development machine (load ~3) ``plan --out`` took 2.66 s with it and 2.48 s without
(medians of 7, alternating), and the PSS of both processes together peaks at ~310 MB against
~250 MB for one process, so it is off by default.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .files import try_write

ENV = "UAVPLAN_FIGURE_WORKER"
#: One figure to draw: output name (``view3d``), the ``uavplan.plotting`` function, its arguments before the
#: output path, and the title.
FigureJob = tuple[str, str, tuple[Any, ...], str]


def draw(job: FigureJob, target: Path) -> str | None:
    """Draw one figure into ``target``: None, or why it failed (one line, as :func:`files.try_write` words it)."""
    _name, function, args, title = job

    def write() -> None:
        from . import plotting

        getattr(plotting, function)(*args, target, title)

    return try_write(write)


def usable() -> bool:
    """Whether a figure worker can run here and could save time (see the module docstring)."""
    if os.environ.get(ENV, "0").strip() != "1" or not sys.platform.startswith("linux"):
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except (AttributeError, OSError):
        return False


class FigureWorker:
    """A forked process that has matplotlib imported by the time the figures of a plan are to be drawn."""

    def __init__(self, process: Any, conn: Any, shared: object) -> None:
        self._process = process
        self._conn = conn
        self._shared = shared

    @classmethod
    def start(cls, shared: object = None) -> FigureWorker | None:
        """A running worker, or None where :func:`usable` says no or the fork fails (then draw in-process).

        ``shared`` (the scenario) is in the worker's memory from the fork: figure arguments that are this very
        object are not sent again.
        """
        if not usable():
            return None
        import multiprocessing

        try:
            ctx = multiprocessing.get_context("fork")
            parent, child = ctx.Pipe()
            process = ctx.Process(target=_serve, args=(child, shared), daemon=True, name="uavplan-figures")
            process.start()
        except (OSError, ValueError):
            return None
        child.close()
        return cls(process, parent, shared)

    def draw(self, jobs: Sequence[FigureJob], out: Path) -> None:
        """Hand the figures over without waiting for them; :meth:`results` collects what became of them."""
        sent = [
            ((name, fn, tuple(_SHARED if a is self._shared else a for a in args), title), out / f"{name}.png")
            for name, fn, args, title in jobs
        ]
        try:
            self._conn.send(sent)
        except (OSError, ValueError, TypeError, AttributeError):  # a dead worker, or an argument pickle refuses
            self.close()

    def results(self) -> dict[str, str | None]:
        """Per figure name: None (written) or why not; a figure missing here was not drawn (draw it again)."""
        try:
            if self._conn.poll(None):
                got = self._conn.recv()
                return dict(got) if isinstance(got, dict) else {}
        except (EOFError, OSError, ValueError):
            pass
        finally:
            self.close()
        return {}

    def close(self) -> None:
        """Stop the worker (it exits by itself once the pipe is closed)."""
        try:
            self._conn.close()
        except OSError:
            pass
        self._process.join(timeout=5)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(timeout=5)

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Shared:
    """Stands for the object the worker was forked with, in a figure's arguments."""


_SHARED = _Shared()


def _serve(conn: Any, shared: object) -> None:
    """The worker: import matplotlib, wait for the figures, draw them and say how each went."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle; the closed pipe ends us
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # nothing of ours on the user's terminal or in a pipe they read
    os.dup2(devnull, 2)
    try:
        from . import plotting  # noqa: F401 (the import is the head start)
    except Exception:  # drawing reports the same error per figure
        pass
    try:
        jobs = conn.recv()
    except (EOFError, OSError):
        return
    jobs = [((name, fn, tuple(shared if isinstance(a, _Shared) else a for a in args), title), target)
            for (name, fn, args, title), target in jobs]  # fmt: skip
    # The search is over and the caller waits: draw on two cores, the top view in a fork of this process
    # (matplotlib is loaded already) and the other figures here. What the fork does not report is redrawn.
    split = [(job, target) for job, target in jobs if job[0] == "top"] if len(jobs) > 1 else []
    helper = _fork_drawing(split) if split else None
    forked = {job[0] for job, _ in split} if helper is not None else set()
    results = {job[0]: draw(job, target) for job, target in jobs if job[0] not in forked}
    if helper is not None:
        results.update(_collect(*helper))
    try:
        conn.send(results)
    except (OSError, ValueError):
        pass


def _fork_drawing(jobs: list[tuple[FigureJob, Path]]) -> tuple[int, int] | None:
    """Draw ``jobs`` in a forked child; its pid and the pipe its results come through, or None (draw here)."""
    import pickle

    try:
        read, write = os.pipe()
        pid = os.fork()
    except OSError:
        return None
    if pid == 0:  # the child: draw, report, and leave without any clean-up of the parent's
        code = 0
        try:
            os.close(read)
            with os.fdopen(write, "wb") as out:
                pickle.dump({job[0]: draw(job, target) for job, target in jobs}, out)
        except BaseException:
            code = 1
        os._exit(code)
    os.close(write)
    return pid, read


def _collect(pid: int, read: int) -> dict[str, str | None]:
    """The results of a :func:`_fork_drawing` child (empty if it died before it said)."""
    import pickle

    try:
        with os.fdopen(read, "rb") as fh:
            data = fh.read()
        got = pickle.loads(data) if data else {}
    except (OSError, EOFError, pickle.UnpicklingError):
        got = {}
    finally:
        try:
            os.waitpid(pid, 0)
        except OSError:
            pass
    return dict(got) if isinstance(got, dict) else {}


__all__ = ["ENV", "FigureJob", "FigureWorker", "draw", "usable"]
