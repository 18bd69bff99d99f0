"""Worker processes for simulating many episodes.

Workers are spawned (not forked) with one BLAS thread each: two processes with threaded BLAS ran four
times slower here than with one thread each.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def process_pool(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of `jobs` spawned worker processes, each limited to one BLAS thread."""
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    # Workers read the variables when they start (before numpy is imported), and with the spawn
    # method they start lazily, on submit: keep the variables set for as long as the pool lives.
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(_THREAD_VARIABLES, "1"))
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield pool
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
