"""Ray, for the commands that can run their work on it: the one module that imports ray.

Public for the applications (``sgda-spec simulate`` and the SGDA Ray executor): the ``--executor`` /
``--ray-address`` options (``add_executor_arguments``, ``ray_address``), connecting (``connected``,
``cpus``, ``gcs_address``, ``reachable``, ``where``) and running tasks (``map_tasks``).

Everything here imports ray only when called, so the commands load (and print their help) without it;
a missing ray is one clear line naming the extra that installs it.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import socket
import threading
from collections.abc import Callable, Iterator, Sequence
from types import ModuleType
from typing import Any, TypeVar

__all__ = [
    "RAY_MISSING",
    "RayUnavailable",
    "add_executor_arguments",
    "available",
    "connected",
    "cpus",
    "first_line",
    "gcs_address",
    "map_tasks",
    "ray_address",
    "reachable",
    "require",
    "where",
]

T = TypeVar("T")
R = TypeVar("R")

RAY_MISSING = "the Ray executor needs ray, which is not installed: pip install 'sgda-spec[ray]'"


class RayUnavailable(RuntimeError):
    """Ray is not installed, or the Ray instance or cluster cannot be started, reached or was lost."""


def available() -> bool:
    import importlib.util

    return importlib.util.find_spec("ray") is not None


def require() -> ModuleType:
    """The ray module, or RayUnavailable naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise RayUnavailable(RAY_MISSING) from None
    return ray


def where(address: str | None) -> str:
    return "the local Ray instance" if address is None else f"the Ray cluster at {address}"


@contextlib.contextmanager
def connected(*, workers: int, address: str | None) -> Iterator[ModuleType]:
    """Ray, initialised: a local instance of ``workers`` CPUs (``address`` None), or a running cluster
    joined ("auto" or "HOST:PORT"). An instance this process had already initialised is used as it is
    and left running; one started here is shut down at the end, whatever ends the block."""
    ray = require()
    started = False
    if not ray.is_initialized():
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": "ERROR",
        }
        # ray.init installs a SIGTERM handler that exits at once; the caller's (SIGTERM ends a run as
        # Ctrl-C does: tasks cancelled, the invocation recorded, exit 130) is put back.
        on_sigterm = signal.getsignal(signal.SIGTERM)
        try:
            if address is None:
                # "local": a new instance, never a cluster `ray start` left running on this machine.
                ray.init(address="local", num_cpus=workers, **options)
            else:
                ray.init(address=address, **options)
        except Exception as exc:
            # Whatever ray.init raises means Ray cannot run here: it raises a bare Exception when a
            # process of its own dies as it starts ("The current node timed out during startup").
            with contextlib.suppress(Exception):
                ray.shutdown()  # whatever of the instance did start
            raise RayUnavailable(f"cannot start or reach {where(address)}: {first_line(exc)}") from None
        finally:
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGTERM, on_sigterm)
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (Ray's run to many), or its type's name."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def gcs_address(ray: ModuleType) -> str:
    """HOST:PORT of the cluster's head (its GCS), which this process is connected to."""
    return str(ray.get_runtime_context().gcs_address)


def reachable(address: str, *, timeout: float = 2.0) -> bool:
    """Whether something accepts connections at HOST:PORT (the head node's GCS, when it lives)."""
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def cpus(ray: ModuleType, *, workers: int, address: str | None) -> int:
    """How many one-CPU tasks run at once: every CPU of a joined cluster, ``workers`` locally."""
    total = int(ray.cluster_resources().get("CPU", 1))
    return max(1, total if address is not None else min(total, workers))


def map_tasks(
    function: Callable[[Sequence[T]], list[R]],
    items: Sequence[T],
    *,
    workers: int,
    address: str | None,
    max_retries: int = 3,
) -> list[R]:
    """``function`` over ``items`` in Ray tasks of a few items each (one CPU per task), the results in
    the order of ``items``. A task whose worker or node dies is run again (``max_retries``); Ctrl-C
    cancels the tasks still running."""
    with connected(workers=workers, address=address) as ray:
        remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(function)
        size = max(1, len(items) // (4 * cpus(ray, workers=workers, address=address)))
        refs = [remote.remote(items[i : i + size]) for i in range(0, len(items), size)]
        try:
            return [result for chunk in ray.get(refs) for result in chunk]
        except BaseException as exc:
            for ref in refs:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            if isinstance(exc, ConnectionError):
                raise RayUnavailable(f"lost {where(address)}: {exc}") from None
            raise


def add_executor_arguments(parser: argparse.ArgumentParser, *, sized_by: str) -> None:
    """``--executor {local,ray}`` and ``--ray-address`` (shared by the commands that run in parallel)."""
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default=None,
        help=f"where the work runs: local worker processes (default), or Ray tasks: a local Ray instance "
        f"of {sized_by} CPUs, or with --ray-address a running cluster (needs the ray extra)",
    )
    parser.add_argument(
        "--ray-address",
        metavar="auto|HOST:PORT",
        help="join a running Ray cluster (`ray start --head` on one machine); implies --executor ray",
    )


def ray_address(args: argparse.Namespace) -> tuple[bool, str | None]:
    """Whether ``--executor``/``--ray-address`` choose Ray, and the cluster's address (None: a local
    instance); raises ValueError (a one-line message) on a contradiction or a missing ray."""
    if args.ray_address is not None and args.executor == "local":
        raise ValueError("--ray-address joins a Ray cluster: it needs --executor ray, not local")
    if args.ray_address is not None and not args.ray_address.strip():
        raise ValueError("--ray-address must be auto or HOST:PORT, got ''")
    use = args.executor == "ray" or args.ray_address is not None
    if use and not available():
        raise ValueError(RAY_MISSING)
    return use, args.ray_address
