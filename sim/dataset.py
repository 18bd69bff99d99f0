"""Episode files: one .npz per episode, readable with np.load(path, allow_pickle=False) (and read
here with sgda_spec.files.read_npz, which bounds what a file may unpack to).

Keys: one 1-D float64 array per signal (SIGNAL_NAMES, `time` included), which is what
`sgda-spec check` reads as a trace; `observations`, `actions`, `labels` (2-D); and 0-d metadata:
`conditions` (JSON text), `expert` (its name, '' for a learned policy), `seed`, `outcome`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from sgda_spec.files import DATA_LIMIT, atomic_file, read_npz
from sgda_spec.sgda.errors import SgdaError
from sim.conditions import Conditions, InvalidConditions
from sim.rollout import SIGNAL_NAMES, Episode

_ARRAYS = ("observations", "actions", "labels")
_METADATA = ("conditions", "expert", "seed", "outcome")


class EpisodeFileError(SgdaError):
    """A file that is not a readable episode file."""


def episode_name(index: int) -> str:
    """The file name of a data set's index-th episode."""
    return f"episode_{index:05d}.npz"


def write_episode(path: str | os.PathLike[str], episode: Episode) -> Path:
    """Writes one episode file (atomically: a temporary file in the same directory, then renamed)."""
    arrays: dict[str, np.ndarray] = {
        name: np.asarray(a, dtype=np.float64) for name, a in episode.signals.items()
    }
    arrays["observations"] = episode.observations
    arrays["actions"] = episode.actions
    arrays["labels"] = episode.labels
    arrays["conditions"] = np.array(json.dumps(episode.conditions.as_dict()))
    arrays["expert"] = np.array(episode.expert or "")
    arrays["seed"] = np.array(episode.seed, dtype=np.int64)
    arrays["outcome"] = np.array(episode.outcome)
    target = Path(path)
    with atomic_file(target) as file:
        np.savez_compressed(file, **arrays)  # type: ignore[arg-type]
    return target


def read_episode(path: str | os.PathLike[str], *, max_bytes: int = DATA_LIMIT) -> Episode:
    """Reads an episode file written by write_episode; raises EpisodeFileError naming the file. Only a
    regular file is read, and no more than ``max_bytes`` of it, packed or unpacked."""
    source = Path(path)
    try:
        contents = read_npz(source, max_bytes=max_bytes)
    except OSError as error:  # files.UnreadableFile (no regular file, too large, damaged), or the system's
        raise EpisodeFileError(f"{source}: cannot read an episode file ({error.strerror or error})") from None
    missing = [k for k in (*SIGNAL_NAMES, *_ARRAYS, *_METADATA) if k not in contents]
    if missing:
        raise EpisodeFileError(f"{source}: not an episode file (missing {', '.join(missing)})")
    try:
        values = json.loads(str(contents["conditions"]))
        if not isinstance(values, dict):
            raise TypeError(f"expected a JSON object, got {type(values).__name__}")
        conditions = Conditions.from_mapping(values)
    except (json.JSONDecodeError, InvalidConditions, TypeError) as error:
        raise EpisodeFileError(f"{source}: bad conditions ({error})") from None
    signals = {
        name: array
        for name, array in contents.items()
        if name not in _ARRAYS and name not in _METADATA and array.ndim == 1
    }
    try:
        return Episode(
            conditions=conditions,
            expert=str(contents["expert"]) or None,
            seed=int(contents["seed"]),
            signals=signals,
            observations=contents["observations"],
            actions=contents["actions"],
            labels=contents["labels"],
            outcome=str(contents["outcome"]),  # type: ignore[arg-type]
        )
    except (ValueError, TypeError) as error:
        raise EpisodeFileError(f"{source}: {error}") from None


def write_dataset(directory: str | os.PathLike[str], episodes: Iterable[Episode]) -> list[Path]:
    """Writes episodes as directory/episode_00000.npz, ... (creating the directory) and returns the
    paths."""
    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    return [write_episode(root / episode_name(i), episode) for i, episode in enumerate(episodes)]


def episode_files(directory: str | os.PathLike[str]) -> list[Path]:
    """The episode files of a data set directory, in order."""
    root = Path(directory)
    if not root.is_dir():
        raise EpisodeFileError(f"{root}: not a directory")
    return sorted(root.glob("*.npz"))


def read_dataset(directory: str | os.PathLike[str]) -> list[Episode]:
    """Reads every episode file of a directory, in file-name order."""
    return [read_episode(path) for path in episode_files(directory)]
