"""Reading files only when they are what they claim to be, and writing them so that a failure leaves
nothing half-written, and never from a process that has lost the right to write.

Public for the applications (the simulator's episode and picture files, the SGDA run store):
``read_regular(path, max_bytes=...)`` is the one way every file the program reads is loaded (specs,
the JSON of run directories and reports, episode files, traces): a regular file only, never a FIFO or
a device (which would block or never end), at most ``max_bytes`` of it, and optionally never through a
symbolic link; anything else is an ``UnreadableFile`` (an ``OSError`` whose ``filename`` names the
file), so it exits 2 with one line wherever ``OSError`` already does. ``open_regular`` is the same
check for a library that reads the parts it needs from an open file. ``read_npz`` and ``npz_arrays``
read NPZ archives (episode files, checkpoints' arrays) within the same bounds: nothing unpickled, and
no more unpacked than the limit, however small the archive.

``atomic_file(path)`` writes a temporary file (its name holds ``TEMPORARY_MARK``) and renames it over
``path`` only when the ``with`` block ends without an error; ``set_commit_guard`` installs a check
that runs before every such rename (``sgda_spec.sgda.processes.bind_to_parent`` installs one in worker
processes) and ``check_commit`` runs it for renames made elsewhere (checkpoint directories).
"""

from __future__ import annotations

import errno
import io
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ._npz import NpzError, NpzTooLarge
from ._npz import npz_arrays as _npz_arrays

__all__ = ["DATA_LIMIT", "TEMPORARY_MARK", "TEXT_LIMIT", "FileTooLarge", "UnreadableFile", "atomic_file",
           "check_commit", "npz_arrays", "open_regular", "read_npz", "read_regular", "set_commit_guard"]

# In the name of every temporary file, so that whoever resumes after a kill can find the leftovers.
TEMPORARY_MARK = ".tmp-"

# The most a text document (a spec, a JSON file of a run directory or a report) may hold: a thousand
# times the largest one written (results.json, about 30 KB), and still parsed in well under a second.
TEXT_LIMIT = 64 << 20
# The most a data file (an episode, a checkpoint's arrays or policy, a trace file by default) may load:
# larger than any the program writes, small enough that a wrong path fails fast rather than swapping.
DATA_LIMIT = 1 << 30

_KINDS = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
          stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a directory",
          stat.S_IFLNK: "a symbolic link"}


class UnreadableFile(OSError):
    """A file the program will not read: not a regular file, a symbolic link where none is followed,
    or larger than the limit. ``filename`` names it and ``reason`` (also ``strerror``) says why, and
    so does ``str()`` (as for ``store.DamagedFile``: callers name the file)."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        super().__init__(reason)
        self.filename = os.fspath(path)
        self.strerror = self.reason = reason

    def __str__(self) -> str:
        return self.reason

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (type(self), (self.filename, self.reason))


class FileTooLarge(UnreadableFile):
    """A file larger than the limit it was read with, or whose contents unpack to more (``size`` and
    ``limit`` in bytes; the size is a lower bound when the file grew while it was read)."""

    def __init__(self, path: str | os.PathLike[str], size: int, limit: int,
                 reason: str | None = None) -> None:
        super().__init__(path, reason or f"file too large to load: {size} bytes, the limit is {limit} bytes")
        self.size, self.limit = size, limit

    def __reduce__(self) -> tuple[object, tuple[str, int, int, str]]:  # type: ignore[override]
        return (FileTooLarge, (self.filename, self.size, self.limit, self.reason))


def open_regular(path: str | os.PathLike[str], *, max_bytes: int,
                 follow_symlinks: bool = True) -> io.BufferedReader:
    """``path`` opened for reading if it is a regular file of at most ``max_bytes`` (and, with
    ``follow_symlinks=False``, not a symbolic link); else an ``UnreadableFile``. A file that cannot be
    opened raises the ``OSError`` the system gives (``FileNotFoundError``, ``PermissionError``, ...).
    The file is looked at before it is opened, so a device is never opened, and opened without
    blocking, so a FIFO that became one in between cannot hang the call; what is opened is checked
    again (``fstat``)."""
    try:
        _check_kind(os.stat(path, follow_symlinks=follow_symlinks), path, max_bytes)
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        fd = os.open(path, flags | (0 if follow_symlinks else getattr(os, "O_NOFOLLOW", 0)))
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow_symlinks:
            raise UnreadableFile(path, "is a symbolic link, which is not followed here") from None
        raise
    try:
        _check_kind(os.fstat(fd), path, max_bytes)
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return io.BufferedReader(io.FileIO(fd, "rb"))


def read_regular(path: str | os.PathLike[str], *, max_bytes: int, follow_symlinks: bool = True) -> bytes:
    """The bytes of ``path``, checked as ``open_regular`` checks it. The read stops one byte past the
    limit, so a file that grows while it is read cannot fill memory either."""
    with open_regular(path, max_bytes=max_bytes, follow_symlinks=follow_symlinks) as handle:
        try:
            size = os.fstat(handle.fileno()).st_size
            # One read of the file's size plus a byte, to notice a file that grew: read() fills one
            # buffer of that size, with no chunks to join (which would copy a large file once more).
            data = handle.read(min(size, max_bytes) + 1)
        except OSError as exc:  # EIO, EISDIR, ...: raised with the file's name, as open() raises them
            raise type(exc)(exc.errno, exc.strerror, os.fspath(path)) from None
    if len(data) > max_bytes:
        raise FileTooLarge(path, len(data), max_bytes)
    if len(data) > size:
        raise UnreadableFile(path, "the file grew while it was read")
    return data


def npz_arrays(data: bytes | bytearray, *, name: str | os.PathLike[str], max_bytes: int,
               wanted: frozenset[str] | None = None) -> dict[str, np.ndarray]:
    """The arrays of an NPZ archive's bytes (``np.savez``'s format), by key: all of them, or those in
    ``wanted``. Object arrays are never unpickled (skipped, or refused when wanted); members are
    unpacked to at most ``max_bytes`` in all (``FileTooLarge``), each only from its own bytes, its
    size and CRC checked. Anything wrong is an ``UnreadableFile`` naming ``name``."""
    try:
        return _npz_arrays(data, max_bytes=max_bytes, wanted=wanted)
    except NpzTooLarge as exc:
        raise FileTooLarge(name, exc.size, exc.limit, str(exc)) from None
    except NpzError as exc:
        raise UnreadableFile(name, str(exc)) from None


def read_npz(path: str | os.PathLike[str], *, max_bytes: int = DATA_LIMIT,
             wanted: frozenset[str] | None = None) -> dict[str, np.ndarray]:
    """``npz_arrays`` of the file ``path``, read as ``read_regular`` reads it (``max_bytes`` bounds
    both the file and what it unpacks to)."""
    return npz_arrays(read_regular(path, max_bytes=max_bytes), name=path, max_bytes=max_bytes, wanted=wanted)


def _check_kind(info: os.stat_result, path: str | os.PathLike[str], max_bytes: int) -> None:
    if not stat.S_ISREG(info.st_mode):
        kind = _KINDS.get(stat.S_IFMT(info.st_mode), "not a regular file")
        raise UnreadableFile(path, f"not a regular file: this is {kind}; only regular files are read")
    if info.st_size > max_bytes:
        raise FileTooLarge(path, info.st_size, max_bytes)


_commit_guard: Callable[[], None] | None = None


def set_commit_guard(guard: Callable[[], None] | None) -> None:
    """``guard()`` runs just before every rename that publishes a file of this process (None: none).
    A worker process sets one that ends it if its parent is gone or no longer holds the lock of the
    directory it writes into, so an orphan never publishes anything."""
    global _commit_guard
    _commit_guard = guard


def check_commit() -> None:
    """Runs the commit guard, if any; call it right before a publishing rename."""
    if _commit_guard is not None:
        _commit_guard()


@contextmanager
def atomic_file(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """A binary file to write `path` through: a temporary file in the same directory, flushed to disk
    and renamed over `path` when the block ends without error, and removed otherwise."""
    target = Path(path)
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}{TEMPORARY_MARK}")
    try:
        # mkstemp makes the file private; give it the permissions an ordinary new file would get.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        with os.fdopen(handle, "wb") as file:
            yield file
            # Without this a crash soon after the rename can leave an empty file under the final name.
            file.flush()
            os.fsync(file.fileno())
        check_commit()
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
