"""pytest settings shared by the whole suite."""

from __future__ import annotations

import os

#: Memory one test worker may take (a process with Drake, a closed loop and a Dask cluster
#: stays under ~0.5 GB) [bytes].
WORKER_MEMORY = 1 << 30


def pytest_xdist_auto_num_workers(config) -> int:
    """``pytest -n auto``: one worker per core this process may run on (its CPU affinity,
    not the host's count, which a container can exceed), and no more than the memory holds
    at :data:`WORKER_MEMORY` each."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return max(1, cores)
    return max(1, min(cores, memory // WORKER_MEMORY))
