"""Running a study's tasks: in this process, on local worker processes, or on a Dask distributed cluster.

Whatever runs the tasks, this process (the client) is the only one that writes the store, one
transaction per finished run. Tasks already in the store are skipped, so rerunning the same command
after an interruption (even SIGKILL) completes the grid; each run is seeded from its own identity, so
the results do not depend on the worker count or the order in which runs finish.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import IO, Any

from ..errors import UavplanError
from ..machine import usable_cores
from .config import StudyConfig
from .progress import GridProgress
from .records import RunRecord
from .store import Store
from .tasks import Task, expand
from .worker import Failure, execute, limit_threads

Outcome = RunRecord | Failure


@dataclass(frozen=True)
class GridOutcome:
    """What a call of :func:`run_tasks` did."""

    planned: int  # tasks asked for (runs shared by several labels count once per label)
    skipped: int  # distinct runs already in the store
    ran: int  # distinct runs finished now
    failed: int  # distinct runs that did not finish now: raised, or lost (below)
    seconds: float  # wall time of the call
    lost: int = 0  # of the failed: lost to the infrastructure (a worker process or the scheduler gone)


def default_jobs() -> int:
    """Every core this process may use."""
    return usable_cores()


def pending(tasks: Iterable[Task], done: set[str]) -> list[Task]:
    """The tasks whose run is not in ``done``, one per run_id, run index by run index.

    Every cell's run 0 comes first, then every cell's run 1, and so on, so a grid stopped early has
    about as many runs in every cell (the results do not depend on the order).
    """
    seen = set(done)
    out = []
    for t in tasks:
        if t.run_id not in seen:
            seen.add(t.run_id)
            out.append(t)
    return sorted(out, key=lambda t: t.run_index)


def run_tasks(
    tasks: Sequence[Task],
    store: Store,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: IO[str] | None = None,
    progress_interval: float = 30.0,
    on_outcome: Callable[[Outcome], None] | None = None,
) -> GridOutcome:
    """Run every task not yet in ``store`` and keep each outcome there as it arrives.

    ``jobs`` worker processes (default: every core; 1 runs in this process), or the Dask cluster
    at ``scheduler`` (``tcp://HOST:PORT``). Progress goes to ``progress`` (default stderr).
    """
    t0 = time.perf_counter()
    store.plan(tasks)
    done = store.done_ids()
    todo = pending(tasks, done)
    skipped = len({t.run_id for t in tasks} & done)
    counts = {"ran": 0, "failed": 0, "lost": 0}

    with GridProgress(len(todo), stream=progress, interval=progress_interval) as bar:

        def keep(outcome: Outcome) -> None:
            if isinstance(outcome, RunRecord):
                store.add(outcome)
                counts["ran"] += 1
            else:
                store.add_failure(outcome)
                counts["failed"] += 1
                counts["lost"] += outcome.lost
            bar.advance(failed=isinstance(outcome, Failure))
            if on_outcome is not None:
                on_outcome(outcome)

        if not todo:
            pass
        elif scheduler is not None:
            _run_on_dask(todo, scheduler, keep)
        elif (jobs or default_jobs()) <= 1:
            limit_threads()
            for task in todo:
                keep(execute(task))
        else:
            _run_on_processes(todo, min(jobs or default_jobs(), len(todo)), keep)
    return GridOutcome(
        len(tasks), skipped, counts["ran"], counts["failed"], time.perf_counter() - t0, lost=counts["lost"]
    )


def _exit_with_parent(parent: int) -> None:
    """Worker initialiser: one thread per process, and exit when the client process is gone (killed)."""
    limit_threads()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_on_processes(todo: list[Task], jobs: int, keep: Callable[[Outcome], None]) -> None:
    """Local worker processes (spawned, so each starts clean); at most 2 tasks queued per worker at a time."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # inherited by the workers before they import numpy
    queue = iter(todo)
    running: dict[Future[Outcome], Task] = {}
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=get_context("spawn"), initializer=_exit_with_parent, initargs=(os.getpid(),)
    ) as pool:
        try:

            def submit(count: int) -> None:
                for task in queue:
                    running[pool.submit(execute, task)] = task
                    count -= 1
                    if count <= 0:
                        return

            submit(2 * jobs)
            while running:
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    task = running.pop(fut)
                    try:
                        outcome = fut.result()
                    except Exception as exc:  # the worker process died (e.g. out of memory)
                        outcome = Failure(task, f"worker process failed: {type(exc).__name__}: {exc}", lost=True)
                    keep(outcome)
                submit(len(finished))
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_on_dask(todo: list[Task], scheduler: str, keep: Callable[[Outcome], None]) -> None:
    """The tasks on the Dask cluster at ``scheduler``; results come back to this process, which keeps them."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UavplanError(
            "--scheduler needs the distributed package: pip install 'uavplan[dask]' (on every machine)"
        ) from None
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise UavplanError(f"cannot reach the Dask scheduler at {scheduler}: {' '.join(str(exc).split())}") from None
    futures: dict[Any, Task] = {}
    try:
        futures = {client.submit(execute, task, key=f"uavplan-run-{task.run_id}", pure=False): task for task in todo}
        for fut in as_completed(list(futures)):
            task = futures.pop(fut)
            try:
                outcome = fut.result()
            except Exception as exc:  # a worker died repeatedly (KilledWorker), the scheduler went away, ...
                reason = " ".join(str(exc).split())
                outcome = Failure(task, f"cluster worker failed: {type(exc).__name__}: {reason}", lost=True)
            keep(outcome)
            fut.release()
    except (OSError, TimeoutError) as exc:  # the connection to the scheduler itself broke
        reason = f"lost the Dask scheduler at {scheduler}: {type(exc).__name__}: {' '.join(str(exc).split())}"
        for task in futures.values():
            keep(Failure(task, reason, lost=True))
    finally:
        client.close()


def run_study(
    config: StudyConfig,
    store: Store,
    *,
    dem: str | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: IO[str] | None = None,
    progress_interval: float = 30.0,
) -> tuple[list[Task], GridOutcome]:
    """Expand ``config`` (everything checked first) and run what the store does not hold yet."""
    tasks = expand(config, dem)
    outcome = run_tasks(
        tasks, store, jobs=jobs, scheduler=scheduler, progress=progress, progress_interval=progress_interval
    )
    return tasks, outcome


def records_of(store: Store, tasks: Sequence[Task]) -> list[RunRecord]:
    """The store's records of exactly these tasks (an experiment may also hold runs of other settings)."""
    wanted = {(t.experiment, t.label, t.run_id) for t in tasks}
    experiments = {t.experiment for t in tasks}
    return [r for e in sorted(experiments) for r in store.records(e) if (r.experiment, r.label, r.run_id) in wanted]
