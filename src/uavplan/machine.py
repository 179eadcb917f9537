"""What this machine lets the process use."""

from __future__ import annotations

import os

#: Idle cores (usable cores minus the one-minute load average) needed for work beside this process to pay.
#: Measured with ``plan --out``'s figure worker: 1.78 s with it and 1.78 s without while the other core ran a
#: busy loop; the forked worker removed in commit baa3cdc took 2.66 s against 2.48 s
#: without it at a load of about 3.
SPARE_CORE_IDLE = 0.5


def usable_cores() -> int:
    """How many cores this process may run on (its CPU affinity, where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity on macOS or Windows
        return os.cpu_count() or 1


def spare_core() -> bool:
    """Whether this process may use two or more cores and they have had :data:`SPARE_CORE_IDLE` idle lately."""
    cores = usable_cores()
    if cores < 2:
        return False
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows)
        return True
    return cores - load >= SPARE_CORE_IDLE
