"""Choosing which sampled conditions the expert demonstrates: EC-Select and the uniform choice."""

from __future__ import annotations

import numpy as np

from .outcomes import paired_cells


def selection_weights(expert_cells: np.ndarray, learner_cells: np.ndarray, n_cells: int) -> np.ndarray:
    """EC-Select's weight of every cell from the previous round's outcomes under the same conditions.

    N_phi counts the conditions where the expert or the learner (once when both) landed in phi, M_phi
    those where both did; the weight is 1 - M_phi / N_phi, and 1 for a cell neither reached. The
    paper's Table 2 (expert 10 x A∧B of which the learner matched 8 and put 2 in ¬A∧B; expert
    10 x ¬A∧¬B of which the learner matched 5 and put 5 in A∧¬B) gives 0.2, 1, 1, 0.5.
    """
    expert, learner = paired_cells(expert_cells, learner_cells, n_cells)
    matched = np.bincount(expert[expert == learner], minlength=n_cells)
    either = np.bincount(expert, minlength=n_cells) + np.bincount(learner, minlength=n_cells) - matched
    weights = np.ones(n_cells)
    seen = either > 0
    weights[seen] = 1.0 - matched[seen] / either[seen]
    return weights


def weighted_select(
    pool_cells: np.ndarray, cell_weights: np.ndarray, m: int, rng: np.random.Generator
) -> np.ndarray:
    """m pool indices drawn without replacement, each sample weighted by its (learner) cell's weight.

    When fewer than m samples have a positive weight (every outcome in their cells was matched), all of
    those are taken and the rest are drawn uniformly from the others, so the expert budget is spent.
    """
    cells = np.asarray(pool_cells, dtype=np.int64)
    n = cells.shape[0]
    if not 0 <= m <= n:
        raise ValueError(f"cannot select {m} of {n} samples")
    weights = np.asarray(cell_weights, dtype=float)[cells]
    if np.any(weights < 0) or not np.all(np.isfinite(weights)):
        raise ValueError("selection weights must be finite and non-negative")
    positive = np.flatnonzero(weights > 0)
    if positive.size >= m:
        p = weights / weights.sum()
        return np.asarray(rng.choice(n, size=m, replace=False, p=p), dtype=np.int64)
    rest = np.flatnonzero(weights <= 0)
    filler = rng.choice(rest, size=m - positive.size, replace=False)
    return np.concatenate([positive, np.asarray(filler, dtype=np.int64)])


def uniform_select(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    if not 0 <= m <= n:
        raise ValueError(f"cannot select {m} of {n} samples")
    return np.asarray(rng.choice(n, size=m, replace=False), dtype=np.int64)


def ec_select(
    pool_cells: np.ndarray,
    m: int,
    rng: np.random.Generator,
    *,
    previous: tuple[np.ndarray, np.ndarray] | None,
    n_cells: int,
) -> np.ndarray:
    """EC-Select: uniform in the first round; afterwards weighted by the previous round's mismatches.

    ``previous`` holds the previous round's (expert cells, learner cells) under its selected conditions.
    """
    if previous is None or previous[0].size == 0:
        return uniform_select(len(pool_cells), m, rng)
    weights = selection_weights(previous[0], previous[1], n_cells)
    return weighted_select(pool_cells, weights, m, rng)
