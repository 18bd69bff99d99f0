"""Worker processes for simulating many episodes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from sgda_spec.sgda.processes import WorkerPool


@contextmanager
def process_pool(jobs: int) -> Iterator[WorkerPool]:
    """A pool of `jobs` worker processes (``pool.map(function, items)``), each limited to one BLAS
    thread, that die with this process however it dies, from their first instruction on (and never
    publish a file after it died); leaving the block by an exception (Ctrl-C) kills them at once."""
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    with WorkerPool(jobs) as pool:
        yield pool
