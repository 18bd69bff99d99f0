"""``sgda-spec export-minari RUN``: a run's data sets as Minari datasets (the ``minari`` extra).

    sgda-spec export-minari runs/pendulum --out datasets/      # one dataset per seed and round
    minari.load_dataset("pendulum/seed0-sgda-round1-v0")       # with MINARI_DATASETS_PATH=datasets

Each checkpoint of the run becomes one dataset: a seed's initial data set
(``NAME/seed0-initial-v0``) and every round of every method (``NAME/seed0-sgda-round1-v0``, rounds
from 0), kept apart as ``imitation``'s DAgger keeps its rounds; NAME is ``--name`` (default: the run
directory's name). An episode's ``observations`` are the rows the learner trained on, its
``actions`` the expert's labels there but the last (the label at the last state, from which no step
was taken), its ``seed`` and ``options`` the episode seed and the conditions it ran under. The run
records no rewards (they are 0), nor why an episode ended (its last step is a truncation). A shadowed
round (DAgger and its kin) holds the labelled rows only, with ``infos["executed"]`` (the action
executed there) and ``infos["expert_acted"]`` (whether the expert's was); of an episode shorter than
two rows (a gate that fired at the last step) there is no dataset episode, and the command says how
many it left out. Observation and action spaces are unbounded ``Box`` es of the data's width.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import store
from .config import INITIAL, ConfigError, ExperimentConfig
from .layout import RunLayout
from .results import RoundState
from .runner import _stored_manifest

__all__ = ["Exported", "export_minari"]

_NAME = re.compile(r"[^\w.-]+")


@dataclass(frozen=True)
class Exported:
    """What ``export_minari`` wrote: the dataset ids, in the run's order, and how many episodes of
    fewer than two rows it left out."""

    ids: tuple[str, ...]
    skipped: int


def _checkpoints(root: Path, config: ExperimentConfig) -> Iterator[tuple[str, Path]]:
    """(the dataset's name within the run, the checkpoint) of every complete step, in the run's order."""
    layout = RunLayout(root)
    for seed in config.seeds:
        if store.complete(layout.initial(seed)):
            yield f"seed{seed}-{INITIAL}", layout.initial(seed)
        for method in config.arms:
            for r in range(config.rounds):
                path = layout.round(seed, method, r)
                if store.complete(path):
                    yield f"seed{seed}-{method}-round{r}", path


@contextlib.contextmanager
def _datasets_path(out: Path) -> Iterator[None]:
    # Minari places a dataset by this variable alone, and misplaces it when the path is relative.
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(out.resolve())
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _buffers(data: dict[str, np.ndarray], state: RoundState) -> tuple[list[Any], int]:
    from minari.data_collector import EpisodeBuffer  # type: ignore[import-untyped]

    lengths = data["lengths"]
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    buffers: list[Any] = []
    skipped = 0
    for i, (start, end) in enumerate(itertools.pairwise(bounds)):
        if end - start < 2:
            skipped += 1
            continue
        steps = int(end - start - 1)
        infos = {}
        if "executed" in data:
            infos = {"executed": data["executed"][start:end], "expert_acted": data["expert_acted"][start:end]}
        buffers.append(EpisodeBuffer(
            id=len(buffers), seed=int(state.seeds[i]), options=dict(state.conditions[i]),
            observations=data["observations"][start:end], actions=data["actions"][start : end - 1],
            rewards=[0.0] * steps, terminations=[False] * steps, truncations=[False] * (steps - 1) + [True],
            infos=infos,
        ))  # fmt: skip
    return buffers, skipped


def export_minari(
    run_dir: str | os.PathLike[str], out: str | os.PathLike[str], *, name: str | None = None
) -> Exported:
    """Writes every complete checkpoint of the run in ``run_dir`` as a Minari dataset under ``out``
    (module docstring); raises ConfigError for a directory that holds no run or an existing dataset."""
    try:
        import gymnasium
        import minari  # type: ignore[import-untyped]
    except ImportError:
        raise ConfigError("export-minari needs minari: pip install 'sgda-spec[minari]'") from None
    root = Path(run_dir)
    found = _stored_manifest(root)
    if found is None:
        raise ConfigError(f"{root}: no run here (no {RunLayout(root).manifest.name})")
    config = ExperimentConfig.from_json(found["config"])
    prefix = _NAME.sub("-", name or root.resolve().name).strip("-") or "run"
    ids, skipped = [], 0
    target = Path(out)
    with _datasets_path(target):
        for label, path in _checkpoints(root, config):
            dataset = f"{prefix}/{label}-v0"
            if (target / dataset).exists():
                raise ConfigError(f"{target / dataset} exists: remove it, or export to another --out")
            data = store.read_arrays(path / RunLayout.DATA)
            state = RoundState.from_json(store.read_json(path / RunLayout.STATE))
            buffers, left = _buffers(data, state)
            skipped += left
            if not buffers:
                continue
            width = (data["observations"].shape[1], data["actions"].shape[1])
            with warnings.catch_warnings():
                # Minari asks for an author, a code link and envs a run directory does not know.
                warnings.filterwarnings("ignore", r"`\w+` is set to None|env_spec is None", UserWarning)
                minari.create_dataset_from_buffers(
                    dataset, buffers, algorithm_name=f"sgda-spec {label}",
                    observation_space=gymnasium.spaces.Box(-np.inf, np.inf, (width[0],), np.float64),
                    action_space=gymnasium.spaces.Box(-np.inf, np.inf, (width[1],), np.float64),
                    description=f"{label} of the sgda-spec run {root.resolve().name}: {found['problem']}",
                )  # fmt: skip
            ids.append(dataset)
    return Exported(tuple(ids), skipped)
