"""Where a run's jobs execute: local worker processes (the default) or a Ray cluster.

An executor opens a :class:`Session` for one run; the runner submits jobs to it (at most ``slots`` at
once, in the planner's priority order) and reads their events: progress, log lines, and completion,
with the files the job wrote when it ran as a pure task (see ``_pure``). The session ends with the
run: its workers are stopped, outstanding tasks cancelled, whatever it started shut down.

- :class:`LocalExecutor` (the default): worker processes on this machine (``processes.Worker``), one
  torch and BLAS thread each; they die with the driver however it dies, from their first instruction
  on, talk to it through pipes (no semaphores, so no resource-tracker process), and publish no file
  unless the driver is alive and still holds the run directory's lock. ``workers=0`` runs every job in
  the driver.
- :class:`RayExecutor`: every job is a Ray task (one CPU) that receives its inputs as bytes and
  returns its outputs; the driver alone writes the run directory, so the cluster's nodes need no shared
  file system. Without ``address`` it starts a local Ray instance of ``workers`` CPUs (or uses the one
  this process already started); with ``address`` ("auto" or "HOST:PORT") it joins a running cluster.
  Ray is imported only when a session starts (the ``ray`` extra: ``pip install 'sgda-spec[ray]'``).

Results do not depend on the executor or the number of workers: every job's randomness derives from
its own seed and position.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing.connection
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Protocol

from . import ray_support as _ray
from . import store
from ._sessions import Event, ExecutorError, user_error
from .config import ConfigError
from .layout import RunLayout
from .loop import Job, JobKey
from .processes import Worker
from .reproducibility import fingerprint

__all__ = [
    "Event",
    "Executor",
    "ExecutorError",
    "LocalExecutor",
    "RayExecutor",
    "Session",
    "executor_from",
]

class Session(Protocol):
    """An executor's workers during one run."""

    @property
    def slots(self) -> int:
        """How many jobs run at once."""

    def submit(self, job: Job) -> None: ...

    def wait(self, timeout: float) -> list[Event]:
        """The events that arrive within ``timeout`` seconds (none if nothing happens)."""


class Executor(Protocol):
    @property
    def workers(self) -> int:
        """Worker processes (0: every job in the driver), as the invocation record keeps them."""

    def session(self, run_dir: Path) -> contextlib.AbstractContextManager[Session]: ...


class _ToEvents:
    """A job's reporter in a worker process: events for the parent's display."""

    def __init__(self, events: Connection, key: JobKey) -> None:
        self.events = events
        self.key = key

    def progress(self, stage: str, done: int = 0, total: int = 0) -> None:
        self.events.send(("progress", self.key, stage, done, total))

    def line(self, message: str) -> None:
        self.events.send(("line", self.key, message))


def _worker(tasks: Connection, events: Connection) -> None:
    # A processes.Worker: it dies with the parent however it dies, publishes nothing once the parent or
    # its lock is gone, and ignores Ctrl-C and SIGTERM (the parent decides, and stops the workers
    # itself: a worker dying first would make the parent report a failed job).
    import torch

    torch.set_num_threads(1)
    announced = False
    while True:
        try:
            task = tasks.recv()
        except EOFError:  # the parent closed its end of the pipe, or died
            return
        if task is None:
            return
        key, function, args = task
        if not announced:  # once per process: what decides the bits of the steps it computes
            events.send(("fingerprint", key, fingerprint()))
            announced = True
        try:
            function(*args, reporter=_ToEvents(events, key))
        except store.DamagedFile as exc:
            # Bad input, not a bug: the parent reports it in one line.
            events.send(("damaged", key, exc.filename, exc.reason))
        except BaseException as exc:
            message = user_error(exc)
            if message is None:
                events.send(("failed", key, traceback.format_exc()))
            else:
                events.send(("error", key, message, traceback.format_exc()))
        else:
            events.send(("done", key, None))


class _Pool:
    """Worker processes, each with a pipe for its tasks and one for its events."""

    def __init__(self, workers: int, lock: tuple[str, str]) -> None:
        self.workers: list[Worker] = []
        self.running: dict[int, JobKey] = {}
        try:
            for i in range(workers):
                self.workers.append(Worker(_worker, lock=lock, name=f"sgda-worker-{i}"))
        except BaseException:
            self.close(clean=False)
            raise

    @property
    def slots(self) -> int:
        return len(self.workers)

    def submit(self, job: Job) -> None:
        worker = next(i for i in range(self.slots) if i not in self.running)
        self.workers[worker].tasks.send((job.key, job.function, job.args))
        self.running[worker] = job.key

    def wait(self, timeout: float) -> list[Event]:
        found: list[Event] = []
        events = {self.workers[i].events: i for i in self.running}
        for connection in multiprocessing.connection.wait(list(events), timeout):
            worker = events[connection]  # type: ignore[index]
            try:
                event = self.workers[worker].events.recv()
            except EOFError:
                details = self.died(worker)
                found.append(("failed", self.running.pop(worker), details))
                continue
            if event[0] in ("done", "failed", "error", "damaged"):
                self.running.pop(worker)
            found.append(event)
        return found

    def died(self, worker: int) -> str:
        with contextlib.suppress(Exception):
            self.workers[worker].process.wait(timeout=5)
        return f"worker process exited with code {self.workers[worker].exit_code}"

    def close(self, *, clean: bool) -> None:
        if clean:
            for worker in self.workers:
                with contextlib.suppress(OSError):
                    worker.tasks.send(None)
        # Workers ignore SIGTERM, and have nothing to save: what they were writing is a temporary
        # file, removed when the run resumes.
        for worker in self.workers:
            worker.stop(clean=clean)


@dataclass(frozen=True)
class LocalExecutor:
    """``workers`` spawned worker processes on this machine (0: every job in the driver)."""

    workers: int = 2

    def __post_init__(self) -> None:
        if self.workers < 0:
            raise ConfigError(f"workers must be >= 0, got {self.workers}")

    @contextlib.contextmanager
    def session(self, run_dir: Path) -> Iterator[Session]:
        lock_file = RunLayout(run_dir).lock
        token = store.read_regular(lock_file, limit=store.MAX_JSON_BYTES).decode(errors="replace")
        pool = _Pool(self.workers, (str(lock_file), token))
        clean = False
        try:
            yield pool
            clean = True
        finally:
            pool.close(clean=clean)


@dataclass(frozen=True)
class RayExecutor:
    """Every job a Ray task. ``address``: None starts a local instance of ``workers`` CPUs (or uses the
    one this process started); "auto" or "HOST:PORT" joins a running cluster (``workers`` is then
    ignored: every CPU of the cluster is used). ``max_retries``: how often a task whose worker process
    or node died is started again (its result is the same, whichever attempt computes it)."""

    workers: int = 2
    address: str | None = None
    max_retries: int = 3

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError(f"the Ray executor needs workers >= 1, got {self.workers}")
        # Here rather than when the run starts: a missing extra must not leave a run directory behind.
        if not _ray.available():
            raise ExecutorError(_ray.RAY_MISSING)

    def session(self, run_dir: Path) -> contextlib.AbstractContextManager[Session]:
        from . import _ray_tasks

        return _ray_tasks.session(workers=self.workers, address=self.address, max_retries=self.max_retries)


def executor_from(args: argparse.Namespace, *, workers: int) -> LocalExecutor | RayExecutor:
    """The executor that ``--executor``/``--ray-address`` choose (see ``_ray.add_executor_arguments``);
    raises ConfigError on a contradiction or a missing ray."""
    try:
        use_ray, address = _ray.ray_address(args)
    except ValueError as exc:
        raise ExecutorError(str(exc)) from None
    return RayExecutor(workers=max(1, workers), address=address) if use_ray else LocalExecutor(workers)
