"""The Ray executor's session (ray itself is imported by ``sgda_spec.sgda.ray_support`` only).

Tasks are pure (see ``_pure``): a job's inputs travel as bytes in the task's arguments, its outputs
come back as its return value, and the driver writes them. What a task reports on the way (its stage,
its log lines) goes to a mailbox actor on the driver's node, which the driver empties as it waits:
at most every half second while the task runs, and all of it before the task returns, so a job's lines
come before its end, as with local workers. Progress is best effort: a mailbox that fails costs lines,
never the run. A task whose worker process or node dies is started again by Ray (``max_retries``); a
task that raises is not (a bug or bad input fails the same way every time). Closing a session cancels
the tasks still outstanding and shuts down the Ray instance it started (not a cluster it joined).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

from . import ray_support as _ray
from . import store
from ._pure import job_inputs, run_pure
from ._sessions import Event, ExecutorError, user_error
from .loop import Job, JobKey
from .reproducibility import CROSS_CPU_ENVIRONMENT, fingerprint

__all__ = ["session"]

_CHECK_SECONDS = 2.0
_SEND_SECONDS = 0.5  # a task sends its progress at most this often
_TAKE_SECONDS = 10.0  # the longest the driver waits for the mailbox before it goes on without


class _Mailbox:
    """An actor holding the running tasks' events until the driver takes them."""

    def __init__(self) -> None:
        self.events: list[Event] = []

    def put(self, events: list[Event]) -> None:
        self.events.extend(events)

    def take(self) -> list[Event]:
        events, self.events = self.events, []
        return events


class _ToMailbox:
    """A task's reporter: its log lines and its latest stage, sent to the mailbox at most every
    ``_SEND_SECONDS`` and by ``close`` before the task returns."""

    def __init__(self, mailbox: Any, key: JobKey) -> None:
        self.mailbox = mailbox
        self.key = key
        self.lines: list[Event] = []
        self.stage: Event | None = None  # only the latest stage matters
        self.sent = time.monotonic()

    def progress(self, stage: str, done: int = 0, total: int = 0) -> None:
        self.stage = ("progress", self.key, stage, done, total)
        self._send_if_due()

    def line(self, message: str) -> None:
        self.lines.append(("line", self.key, message))
        self._send_if_due()

    def _send_if_due(self) -> None:
        if time.monotonic() - self.sent >= _SEND_SECONDS:
            self._send()

    def _send(self) -> Any:
        events = [*self.lines, *([self.stage] if self.stage is not None else [])]
        self.lines, self.stage, self.sent = [], None, time.monotonic()
        return self.mailbox.put.remote(events) if events else None

    def close(self) -> None:
        """Sends what is left and waits until the mailbox holds it (an actor runs one caller's calls in
        order, so everything sent before is there too)."""
        ref = self._send()
        if ref is not None:
            with contextlib.suppress(Exception):  # best effort: a lost mailbox costs lines only
                _ray.require().get(ref, timeout=_TAKE_SECONDS)


def _task(function: Callable[..., None], args: tuple[Any, ...], inputs: dict[str, bytes], mailbox: Any,
          key: JobKey) -> Any:
    import torch

    torch.set_num_threads(1)  # one task per CPU Ray gives it
    reporter = _ToMailbox(mailbox, key)
    try:
        outputs = run_pure(function, args, inputs, reporter=reporter)
    finally:
        reporter.close()
    # The node's fingerprint travels with the outputs: a cluster's nodes may differ from the driver.
    return fingerprint(), outputs


class _Session:
    def __init__(self, ray: ModuleType, *, workers: int, address: str | None, max_retries: int) -> None:
        self.ray = ray
        self.address = address
        self.max_retries = max_retries
        # The driver's cross-CPU BLAS setting reaches every node's worker processes before they compute.
        environment = {name: os.environ[name] for name in CROSS_CPU_ENVIRONMENT if name in os.environ}
        self.remote = ray.remote(
            num_cpus=1,
            max_retries=max_retries,
            retry_exceptions=False,
            **({"runtime_env": {"env_vars": environment}} if environment else {}),
        )(_task)
        # On the driver's node, and using no CPU a task could use.
        here = ray.util.scheduling_strategies.NodeAffinitySchedulingStrategy(
            node_id=ray.get_runtime_context().get_node_id(), soft=True
        )
        self.mailbox = ray.remote(num_cpus=0)(_Mailbox).options(scheduling_strategy=here).remote()
        self.refs: dict[Any, JobKey] = {}
        self.slots = _ray.cpus(ray, workers=workers, address=address)
        self.gcs = _ray.gcs_address(ray)
        self.checked = time.monotonic()

    def submit(self, job: Job) -> None:
        inputs = job_inputs(job)
        ref = self.remote.options(name=str(job.key)).remote(job.function, job.args, inputs, self.mailbox,
                                                            job.key)
        self.refs[ref] = job.key

    def wait(self, timeout: float) -> list[Event]:
        ray = self.ray
        try:
            ready, _ = ray.wait(list(self.refs), num_returns=1, timeout=timeout)
            if ready:
                ready, _ = ray.wait(list(self.refs), num_returns=len(self.refs), timeout=0)
            # Taken after the wait: a finished task's lines are in the mailbox before its result.
            events = [*self._taken(), *(event for ref in ready for event in self._result(ref))]
        except ConnectionError as exc:
            raise self._lost(exc) from None
        if not events and time.monotonic() - self.checked > _CHECK_SECONDS:
            # Ray itself waits a minute for a lost head node, then ends this process from C++ with no
            # cleanup: a look at the head's port tells sooner, and lets the run end in one line.
            self.checked = time.monotonic()
            if not _ray.reachable(self.gcs):
                raise self._lost(ConnectionError(f"nothing answers at {self.gcs}"))
        return events

    def _taken(self) -> list[Event]:
        try:
            events: list[Event] = self.ray.get(self.mailbox.take.remote(), timeout=_TAKE_SECONDS)
        except self.ray.exceptions.RayError:  # best effort; a lost cluster shows in the tasks' refs
            return []
        return events

    def _result(self, ref: Any) -> list[Event]:
        exceptions = self.ray.exceptions
        key = self.refs.pop(ref)
        try:
            where, outputs = self.ray.get(ref)
            return [("fingerprint", key, where), ("done", key, outputs)]
        except exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, store.DamagedFile):
                return [("damaged", key, cause.filename, cause.reason)]
            message = user_error(cause)
            if message is not None:
                return [("error", key, message, str(exc))]
            return [("failed", key, str(exc))]
        except (exceptions.WorkerCrashedError, exceptions.TaskCancelledError) as exc:
            return [("failed", key, f"{exc} (after {self.max_retries} retries)")]
        except exceptions.RayError as exc:
            raise self._lost(exc) from None

    def _lost(self, exc: BaseException) -> ExecutorError:
        return ExecutorError(
            f"lost {_ray.where(self.address)} ({_ray.first_line(exc)}); the run directory keeps every "
            "completed step: run the same command again to resume"
        )

    def cancel(self) -> None:
        for ref in self.refs:
            with contextlib.suppress(Exception):
                self.ray.cancel(ref, force=True)
        self.refs.clear()
        with contextlib.suppress(Exception):  # a cluster joined keeps running: the mailbox must not
            self.ray.kill(self.mailbox)


@contextlib.contextmanager
def session(*, workers: int, address: str | None, max_retries: int) -> Iterator[_Session]:
    """A Ray session for one run of a ``RayExecutor`` with these fields (the run directory stays on
    the driver: tasks never see it)."""
    try:
        with _ray.connected(workers=workers, address=address) as ray:
            try:
                running = _Session(ray, workers=workers, address=address, max_retries=max_retries)
            except (ray.exceptions.RayError, ConnectionError, TimeoutError) as exc:
                # A process of the instance died as it started (its raylet, an agent).
                raise ExecutorError(
                    f"{_ray.where(address)} failed as the run started ({_ray.first_line(exc)}); "
                    "run the same command again"
                ) from None
            try:
                yield running
            finally:
                running.cancel()
    except _ray.RayUnavailable as exc:
        raise ExecutorError(str(exc)) from None
