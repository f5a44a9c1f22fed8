"""How many CPUs this process may use: what every "0: all CPUs" thread count resolves to."""

from __future__ import annotations

import os


def usable_cpus() -> int:
    """The CPUs this process may use, at least 1: ``OMP_NUM_THREADS`` where it is set to a positive
    whole number (the convention torch and OpenMP follow, and what Ray sets to a task's CPU share),
    else the CPUs the process may run on (its affinity mask)."""
    value = os.environ.get("OMP_NUM_THREADS", "").strip()
    if value.isdigit() and int(value) > 0:
        return int(value)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1
