"""Worker processes that each use one core, die with their parent from their first instruction on,
and never write for a parent that is gone.

Public for the applications' worker pools (``sgda-spec simulate --jobs``, the SGDA runner's local
executor): :class:`Worker` (one child process running a function, with a pipe each way),
:class:`WorkerPool` (a function mapped over items by several workers), ``bind_to_parent(pid)`` (what
a worker does first; ``Worker`` does it for its own) and ``sigterm_as_interrupt()`` around the
parent's work so that SIGTERM cleans up as Ctrl-C does.

A worker is ``python -c`` with a few lines that, before Python imports anything else, ask Linux to
kill the process when its parent dies and check that the parent still lives: a parent killed while its
workers start (importing numpy and torch takes seconds) leaves none behind. (multiprocessing's spawn
imports the parent's main module before any code of ours runs, and starts a resource-tracker process
that lives as long as its children: both outlived a parent SIGKILLed during that window by ~20 s.)
Workers talk through pipes: no semaphore, no resource tracker.
"""

from __future__ import annotations

import ctypes
import functools
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import stat
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from multiprocessing.connection import Connection
from types import FrameType, TracebackType
from typing import Any, TypeVar

from sgda_spec.files import set_commit_guard

__all__ = ["Worker", "WorkerDied", "WorkerPool", "bind_to_parent", "sigterm_as_interrupt"]

T = TypeVar("T")
R = TypeVar("R")

# Two processes with threaded BLAS ran four times slower on a 2-core machine than with one thread each.
_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_ORPHANED = 1
_WATCH_SECONDS = 0.5
_TOKEN_BYTES = 256

# The worker's first instructions: signals the parent handles for it (Ctrl-C reaches the whole process
# group; the parent stops its workers itself), the death signal, the parent check; only then imports.
_BOOT = """\
import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
if sys.platform.startswith("linux"):
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass
if os.getppid() != int(sys.argv[1]):
    os._exit(1)
from multiprocessing.connection import Connection
tasks = Connection(int(sys.argv[2]), writable=False)
events = Connection(int(sys.argv[3]), readable=False)
try:
    sys.path[:], lock = tasks.recv()
except EOFError:
    os._exit(0)
from sgda_spec.sgda.processes import _serve
_serve(int(sys.argv[1]), tasks, events, lock)
"""


def _arm_death_signal() -> bool:
    """Asks Linux to SIGKILL this process when its parent dies; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _read_token(path: str) -> str | None:
    """The lock file's token, read without following a link; None if it is not a regular file."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        return os.read(fd, _TOKEN_BYTES).decode(errors="replace")
    finally:
        os.close(fd)


def _orphaned(parent: int, lock: tuple[str, str] | None) -> bool:
    if os.getppid() != parent:
        return True
    if lock is None:
        return False
    path, token = lock
    return _read_token(path) != token


def _leave_if_orphaned(parent: int, lock: tuple[str, str] | None) -> None:
    if _orphaned(parent, lock):
        # Nothing to clean up and nobody to tell: a half-written temporary is removed on resume.
        os._exit(_ORPHANED)


def _watch(parent: int) -> None:
    while True:
        _leave_if_orphaned(parent, None)
        time.sleep(_WATCH_SECONDS)


def bind_to_parent(parent: int, *, lock: tuple[str, str] | None = None) -> None:
    """Ties this child process to ``parent`` (its pid, as the parent saw it), however the parent dies.

    On Linux the kernel kills the child when the parent dies (PR_SET_PDEATHSIG); elsewhere a thread
    notices the re-parenting within half a second. Either way, every publishing rename first checks
    that the parent is alive and, with ``lock`` = (lock file, token), that the lock file still holds
    the token the parent wrote into it when it took the lock: a process that took the directory over
    writes another token, and an orphan that outlived its parent by a moment publishes nothing.
    """
    if not _arm_death_signal():
        threading.Thread(target=_watch, args=(parent,), daemon=True, name="parent-watch").start()
    # The parent may have died before the death signal was armed: then no signal will come.
    _leave_if_orphaned(parent, lock)
    set_commit_guard(functools.partial(_leave_if_orphaned, parent, lock))


def _serve(parent: int, tasks: Connection, events: Connection, lock: tuple[str, str] | None) -> None:
    """A worker's life after its first instructions (see ``_BOOT``): bound to its parent, it runs the
    function the parent sends (unpickling it imports its module: numpy, torch, ...)."""
    bind_to_parent(parent, lock=lock)
    try:
        target, args = tasks.recv()
    except EOFError:  # the parent closed the pipe, or died
        return
    target(tasks, events, *args)


class WorkerDied(RuntimeError):
    """A worker process ended while it had work (killed, or out of memory)."""


class Worker:
    """A child process running ``target(tasks, events, *args)``: ``tasks`` is the end of a pipe this
    process sends on (``self.tasks``), ``events`` one it receives from (``self.events``). The child
    uses one BLAS thread, ignores SIGINT and SIGTERM (its parent stops it), and dies with its parent
    from its first instruction on; with ``lock`` = (lock file, token) it publishes no file once the
    lock file holds another token (see ``bind_to_parent``). ``name`` shows in ``ps``.

    Start it from a thread that lives as long as the worker: Linux sends the death signal when the
    thread that started the child ends, not only the process."""

    def __init__(
        self,
        target: Callable[..., None],
        args: Sequence[Any] = (),
        *,
        lock: tuple[str, str] | None = None,
        name: str = "worker",
    ) -> None:
        task_reader, self.tasks = multiprocessing.Pipe(duplex=False)
        self.events, event_writer = multiprocessing.Pipe(duplex=False)
        ends = (task_reader.fileno(), event_writer.fileno())
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", _BOOT, str(os.getpid()), *map(str, ends), name],
                pass_fds=ends,
                env=os.environ | dict.fromkeys(_THREAD_VARIABLES, "1"),
            )
        finally:
            # Only the child keeps these ends, so a dead child's event pipe reads as ended.
            task_reader.close()
            event_writer.close()
        self.tasks.send((list(sys.path), lock))
        self.tasks.send((target, tuple(args)))

    @property
    def exit_code(self) -> int | None:
        """The process's exit code once it ended (negative: the signal that ended it), else None."""
        return self.process.poll()

    def stop(self, *, clean: bool, timeout: float = 10.0) -> None:
        """Ends the worker: with ``clean``, by closing its task pipe (it ends when its loop sees that)
        and waiting up to ``timeout`` seconds; then, or at once, with SIGKILL. What a killed worker
        was writing is a temporary file (see ``sgda_spec.files``)."""
        if clean:
            self.tasks.close()
            with suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout=timeout)
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self.tasks.close()
        self.events.close()


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling (then the parent raises the same exception), else a
    RuntimeError holding its traceback."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError("".join(traceback.format_exception(exc)))
    return exc


def _call_chunks(tasks: Connection, events: Connection) -> None:
    """A WorkerPool's worker: (index, function, items) in, (index, True, results) or (index, False,
    exception) out, until the parent closes the pipe."""
    while True:
        try:
            index, function, items = tasks.recv()
        except EOFError:
            return
        try:
            results = [function(item) for item in items]
        except BaseException as exc:
            events.send((index, False, _portable(exc)))
        else:
            events.send((index, True, results))


class WorkerPool:
    """``workers`` :class:`Worker` processes that map functions over items (``map``). A context
    manager: leaving the block stops the workers (at once, with SIGKILL, when it ends by an exception:
    Ctrl-C or SIGTERM in ``sigterm_as_interrupt``)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers: list[Worker] = []
        try:
            for i in range(workers):
                self.workers.append(Worker(_call_chunks, name=f"pool-worker-{i}"))
        except BaseException:
            self.close(clean=False)
            raise

    def map(self, function: Callable[[T], R], items: Sequence[T], *, chunksize: int = 1) -> list[R]:
        """``[function(item) for item in items]``, computed by the workers ``chunksize`` items at a time;
        raises what a call raised (in the parent), or WorkerDied. After an exception the pool is closed."""
        if not self.workers:
            raise RuntimeError("the worker pool is closed")
        chunks = [items[i : i + chunksize] for i in range(0, len(items), max(1, chunksize))]
        results: list[list[R] | None] = [None] * len(chunks)
        busy: dict[int, int] = {}  # worker -> chunk
        sent = 0
        try:
            while sent < len(chunks) or busy:
                for w, worker in enumerate(self.workers):
                    if w not in busy and sent < len(chunks):
                        worker.tasks.send((sent, function, chunks[sent]))
                        busy[w] = sent
                        sent += 1
                ready = multiprocessing.connection.wait([self.workers[w].events for w in busy])
                for connection in ready:
                    w = next(w for w in busy if self.workers[w].events is connection)
                    try:
                        index, ok, value = self.workers[w].events.recv()
                    except EOFError:
                        self.workers[w].process.wait()
                        raise WorkerDied(
                            f"worker process exited with code {self.workers[w].exit_code}"
                        ) from None
                    del busy[w]
                    if not ok:
                        raise value
                    results[index] = value
        except BaseException:
            self.close(clean=False)
            raise
        return [result for chunk in results if chunk is not None for result in chunk]

    def close(self, *, clean: bool = True) -> None:
        for worker in self.workers:
            worker.stop(clean=clean)
        self.workers = []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close(clean=exc is None)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block SIGTERM raises KeyboardInterrupt in the main thread as Ctrl-C does, so both
    end a run through the same cleanup (workers stopped, the invocation recorded) and message."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
