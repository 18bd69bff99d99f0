"""Jobs as pure tasks: what a job reads goes in as bytes, what it writes comes back as bytes, and the
driver alone writes the run directory.

An executor whose workers share no file system with the driver (Ray on a cluster) runs a job as
:func:`run_pure`: the worker lays the input files out in a private scratch directory, runs the very same
job function on it (so the results are those of a local worker, bit for bit), and returns every file the
job wrote or removed there. The driver then publishes them with :func:`apply`, through ``store`` as a
local run does: checkpoint directories appear atomically with their ``SUMS``, other files get their
sidecar, and only the driver holds the run directory's lock.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import loop, store
from .loop import Job
from .progress import SILENT, JobReporter

__all__ = ["Outputs", "apply", "job_inputs", "run_pure"]


@dataclass(frozen=True)
class Outputs:
    """What a job did to the run directory: files written (path relative to it -> bytes, checksum files
    included) and files it removed."""

    written: Mapping[str, bytes]
    removed: tuple[str, ...] = ()


def _files_under(root: Path, relative: Iterable[Path]) -> dict[str, bytes]:
    # Read as the store reads (store.read_regular): a link or a FIFO is refused, never followed.
    found: dict[str, bytes] = {}
    for rel in relative:
        path = root / rel
        if path.is_dir() and not path.is_symlink():
            for entry in sorted(path.rglob("*")):
                if entry.is_symlink() or not entry.is_dir():
                    found[entry.relative_to(root).as_posix()] = store.read_regular(entry)
        elif os.path.lexists(path):
            found[rel.as_posix()] = store.read_regular(path)
            sidecar = path.with_name(path.name + store.CHECKSUM_SUFFIX)
            if os.path.lexists(sidecar):
                found[sidecar.relative_to(root).as_posix()] = store.read_regular(sidecar)
    return found


def job_inputs(job: Job) -> dict[str, bytes]:
    """The run-directory files ``job`` reads (``job.inputs``, which the planner declares), as they are on
    disk (their checksums included: the job verifies them as it would in the run directory itself)."""
    ctx: loop._Context = job.args[0]
    return _files_under(ctx.path, job.inputs)


def run_pure(function: Callable[..., None], args: tuple[Any, ...], inputs: Mapping[str, bytes], *,
             reporter: JobReporter = SILENT) -> Outputs:
    """Runs ``function(*args)`` (a job; ``args[0]`` its context) on a private copy of ``inputs`` and
    returns what it wrote and removed there, telling ``reporter`` how it goes. Touches no file outside
    a temporary directory."""
    ctx: loop._Context = args[0]
    with tempfile.TemporaryDirectory(prefix="sgda-task-") as scratch:
        root = Path(scratch)
        for name, data in inputs.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_bytes(data)
        function(dataclasses.replace(ctx, root=scratch), *args[1:], reporter=reporter)
        after = _files_under(root, [Path(".")])
    written = {name: data for name, data in after.items() if inputs.get(name) != data}
    removed = tuple(sorted(name for name in inputs if name not in after))
    return Outputs(written=written, removed=removed)


def _is_checksum(name: str) -> bool:
    return name.endswith(store.CHECKSUM_SUFFIX) or Path(name).name == store.SUMS


def apply(root: Path, outputs: Outputs) -> None:
    """Publishes a task's outputs in the run directory ``root`` (the caller holds its lock): a
    directory whose ``SUMS`` the task wrote is a checkpoint and appears atomically; any other file is
    written with its sidecar. The checksums are recomputed here, from the bytes received, and must
    equal the ones the task wrote: the same digests, the same files a local worker leaves."""
    checkpoints = sorted({str(Path(n).parent) for n in outputs.written if Path(n).name == store.SUMS})
    for directory in checkpoints:
        names = [n for n in outputs.written if str(Path(n).parent) == directory and not _is_checksum(n)]
        with store.checkpoint(root / directory) as tmp:
            for name in sorted(names):
                store.write_bytes(tmp / Path(name).name, outputs.written[name])
        _same_checksum(root / directory / store.SUMS, outputs.written[f"{directory}/{store.SUMS}"])
    for name, data in sorted(outputs.written.items()):
        if str(Path(name).parent) in checkpoints or _is_checksum(name):
            continue
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        store.write_bytes(root / name, data)
        sidecar = f"{name}{store.CHECKSUM_SUFFIX}"
        if sidecar in outputs.written:
            _same_checksum(root / sidecar, outputs.written[sidecar])
    for name in outputs.removed:
        if not _is_checksum(name):
            store.remove(root / name)


def _same_checksum(path: Path, sent: bytes) -> None:
    # The task's own record of what it wrote: a difference means bytes changed on the way.
    if path.read_bytes() != sent:
        raise store.DamagedFile(path, "damaged in transfer: the bytes received differ from the task's")
