"""The run directory's files: atomic writes of JSON, arrays and whole checkpoint directories.

A checkpoint directory is written under a temporary name and renamed into place once complete, so a
reader sees either nothing or everything; an interrupted write leaves only a temporary entry, removed
at the next start.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sgda_spec._files import TEMPORARY_MARK, atomic_file

from .environment import Trajectory


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes(path: Path, data: bytes) -> None:
    with atomic_file(path) as handle:
        handle.write(data)


def to_jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, float):
        # JSON has no infinities or NaN; null marks a value that does not exist (e.g. an empty cell).
        return value if np.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    return value


def write_json(path: Path, value: Any) -> None:
    text = json.dumps(to_jsonable(value), indent=1, sort_keys=False, allow_nan=False)
    write_bytes(path, (text + "\n").encode())


def read_json(path: Path) -> Any:
    return json.loads(path.read_text())


def write_arrays(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    with atomic_file(path) as handle:
        np.savez_compressed(handle, allow_pickle=False, **{k: np.asarray(v) for k, v in arrays.items()})


def read_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


@contextlib.contextmanager
def checkpoint(path: Path) -> Iterator[Path]:
    """Yields a temporary directory next to ``path``; on success it becomes ``path`` atomically."""
    if path.exists():
        raise FileExistsError(f"checkpoint {path} already exists")
    tmp = path.with_name(f"{path.name}{TEMPORARY_MARK}{uuid.uuid4().hex[:8]}")
    tmp.mkdir(parents=True)
    try:
        yield tmp
        _fsync_dir(tmp)
        os.rename(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def remove_partial(root: Path) -> list[Path]:
    """Deletes the temporary entries an interrupted run left under ``root``; returns them."""
    removed: list[Path] = []
    if not root.exists():
        return removed
    for entry in sorted(root.rglob(f"*{TEMPORARY_MARK}*")):
        if not entry.exists():
            continue
        if entry.is_dir():
            shutil.rmtree(entry)
        else:
            entry.unlink()
        removed.append(entry)
    return removed


def pack_episodes(trajectories: Sequence[Trajectory], *, paths: bool = False) -> dict[str, np.ndarray]:
    """Observations and action labels (and optionally paths) of many episodes, concatenated."""
    if not trajectories:
        raise ValueError("no episodes to store")
    arrays = {
        "lengths": np.array([t.length for t in trajectories], dtype=np.int64),
        "observations": np.concatenate([t.observations for t in trajectories]).astype(np.float64),
        "actions": np.concatenate([t.actions for t in trajectories]).astype(np.float64),
    }
    if paths:
        arrays["paths"] = np.concatenate([t.path for t in trajectories]).astype(np.float64)
    return arrays


def split_rows(array: np.ndarray, lengths: np.ndarray) -> list[np.ndarray]:
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    return [array[bounds[i] : bounds[i + 1]] for i in range(len(lengths))]
