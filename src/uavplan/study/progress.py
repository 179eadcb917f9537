"""Progress of a grid: a rich bar (runs done, failures, ETA) on a terminal, plain periodic lines otherwise."""

from __future__ import annotations

import sys
import time
from typing import IO, Any


def _duration(seconds: float) -> str:
    total = max(round(seconds), 0)
    h, rest = divmod(total, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class GridProgress:
    """Counts finished and failed runs; shows them as a bar on a terminal or a line every ``interval`` seconds."""

    def __init__(
        self, total: int, *, stream: IO[str] | None = None, interval: float = 30.0, bar: bool | None = None
    ) -> None:
        self.total = total
        self.done = 0
        self.failed = 0
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self.use_bar = self.stream.isatty() if bar is None else bar
        self._t0 = time.monotonic()
        self._last = self._t0
        self._bar: Any = None
        self._task: Any = None

    def __enter__(self) -> GridProgress:
        if self.use_bar and self.total:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("runs"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("failures {task.fields[failed]}"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=False,
            )
            self._task = self._bar.add_task("grid", total=self.total, failed=0)
            self._bar.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()
        elif self.total:
            self._line(final="finished" if exc_type is None else "stopped")

    def advance(self, failed: bool = False) -> None:
        """One run finished (or failed)."""
        self.done += 1
        self.failed += int(failed)
        if self._bar is not None:
            self._bar.update(self._task, advance=1, failed=self.failed)
            return
        now = time.monotonic()
        if now - self._last >= self.interval:
            self._last = now
            self._line()

    def eta(self) -> float | None:
        """Seconds left at the rate so far (None before the first run)."""
        if not self.done:
            return None
        return (time.monotonic() - self._t0) / self.done * (self.total - self.done)

    def _line(self, final: str = "") -> None:
        elapsed = time.monotonic() - self._t0
        eta = self.eta()
        tail = "" if final or eta is None else f", ETA {_duration(eta)}"
        self.stream.write(
            f"{final + ': ' if final else ''}{self.done}/{self.total} runs, {self.failed} failed, "
            f"elapsed {_duration(elapsed)}{tail}\n"
        )
        self.stream.flush()
