"""Starting worker processes that each use one core."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def one_blas_thread_per_child() -> Iterator[None]:
    """Processes started inside the block use one BLAS/OpenMP thread each.

    Two processes with threaded BLAS ran four times slower on a 2-core machine than with one thread
    each. The variables are read when a child starts, before it imports numpy, and spawned children
    may start late (a pool starts them on submit): keep the block open for as long as children start.
    """
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(_THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
