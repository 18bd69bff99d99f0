"""What every executor's session shares with the runner: its events and the error that ends it.

Its own module so that the Ray session (``_ray_tasks``, loaded when a Ray run starts) needs nothing
from ``executors``, which loads it; ``executors`` exports both names.
"""

from __future__ import annotations

from typing import Any

from sgda_spec import BadInput

from .config import ConfigError

__all__ = ["Event", "ExecutorError", "user_error"]

Event = tuple[Any, ...]
"""("progress", key, stage, done, total), ("line", key, message), ("done", key, outputs or None),
("failed", key, details), ("error", key, message, details), ("damaged", key, file, reason) or
("fingerprint", key, fingerprint): the ``reproducibility.fingerprint()`` of the process that runs (or
ran) the job ``key``. "error" is a job stopped by bad input (:func:`user_error`), "failed" any other
exception (a bug) or a worker that died; ``details`` is the traceback."""


def user_error(exc: BaseException | None) -> str | None:
    """The message of an error the user can act on (a spec or trace error, a configuration or
    condition that cannot run) raised inside a job, as the user should see it; None for any other."""
    if isinstance(exc, BadInput):
        return str(exc)
    return None


class ExecutorError(ConfigError):
    """The executor cannot run (Ray missing, a cluster that cannot be reached or was lost); the run
    directory keeps every completed step, so the same command resumes."""
