"""How closely a learner imitates its expert on a test set: outcome matching (overall and per expert
cell), the learner-cell x expert-cell confusion matrix, DTW distance between paths, and L1 loss on the
expert's state-action pairs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from dtaidistance import dtw_ndim

from .environment import Policy
from .outcomes import paired_cells

# Rows per policy call when scoring a whole test set, to bound the activations' memory.
_CHUNK = 8192


def confusion_matrix(expert_cells: np.ndarray, learner_cells: np.ndarray, n_cells: int) -> np.ndarray:
    """(n_cells, n_cells) counts; entry [i, j] = episodes the learner ended in cell i and the expert in j."""
    expert, learner = paired_cells(expert_cells, learner_cells, n_cells)
    matrix = np.zeros((n_cells, n_cells), dtype=np.int64)
    np.add.at(matrix, (learner, expert), 1)
    return matrix


@dataclass(frozen=True)
class OutcomeMatching:
    """Outcome matching of one learner on a test set.

    Fields:
        overall: fraction of episodes where learner and expert landed in the same cell (nan if empty).
        per_cell: (n_cells,) that fraction among episodes in each expert cell (nan where none).
        counts: (n_cells,) test episodes per expert cell.
        confusion: (n_cells, n_cells) learner cell x expert cell counts.
    """

    overall: float
    per_cell: np.ndarray
    counts: np.ndarray
    confusion: np.ndarray


def outcome_matching(expert_cells: np.ndarray, learner_cells: np.ndarray, n_cells: int) -> OutcomeMatching:
    expert, learner = paired_cells(expert_cells, learner_cells, n_cells)
    confusion = confusion_matrix(expert, learner, n_cells)
    counts = confusion.sum(axis=0)
    matched = np.diag(confusion)
    per_cell = np.full(n_cells, np.nan)
    np.divide(matched, counts, out=per_cell, where=counts > 0)
    overall = float(matched.sum() / expert.size) if expert.size else float("nan")
    return OutcomeMatching(overall=overall, per_cell=per_cell, counts=counts, confusion=confusion)


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """DTW distance between two paths (T, d): the square root of the summed squared Euclidean distances
    along the optimal warping path (dtaidistance's definition)."""
    first = np.ascontiguousarray(a, dtype=np.float64)
    second = np.ascontiguousarray(b, dtype=np.float64)
    if first.ndim != 2 or second.ndim != 2 or first.shape[1] != second.shape[1]:
        raise ValueError(f"paths must be (T, d) arrays with the same d, got {first.shape} and {second.shape}")
    return float(dtw_ndim.distance_fast(first, second))


def dtw_distances(expert_paths: Sequence[np.ndarray], learner_paths: Sequence[np.ndarray]) -> np.ndarray:
    if len(expert_paths) != len(learner_paths):
        raise ValueError(f"got {len(expert_paths)} expert paths but {len(learner_paths)} learner paths")
    return np.array([dtw_distance(a, b) for a, b in zip(expert_paths, learner_paths, strict=True)])


def l1_loss(
    policy: Policy, observations: np.ndarray, actions: np.ndarray, columns: Sequence[int] | None = None
) -> float:
    """Mean absolute error between the policy's actions and the expert's on the expert's own states,
    over the learned action columns (all when ``columns`` is None)."""
    if observations.shape[0] != actions.shape[0]:
        raise ValueError(f"got {observations.shape[0]} observations but {actions.shape[0]} actions")
    if observations.shape[0] == 0:
        return float("nan")
    cols = list(range(actions.shape[1])) if columns is None else list(columns)
    total = 0.0
    for start in range(0, observations.shape[0], _CHUNK):
        predicted = np.asarray(policy(observations[start : start + _CHUNK]), dtype=float)
        total += float(np.abs(predicted[:, cols] - actions[start : start + _CHUNK, cols]).sum())
    return total / float(observations.shape[0] * len(cols))
