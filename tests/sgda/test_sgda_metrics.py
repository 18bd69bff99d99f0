"""Outcome matching, the confusion matrix, DTW and L1 on given cells, paths and actions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgda_spec.sgda.metrics import confusion_matrix, dtw_distance, dtw_distances, l1_loss, outcome_matching


def test_outcome_matching_overall_and_per_expert_cell() -> None:
    expert = np.array([7, 7, 7, 7, 1, 1, 3])
    learner = np.array([7, 7, 7, 3, 1, 5, 7])
    result = outcome_matching(expert, learner, 8)
    assert result.overall == pytest.approx(4 / 7)
    assert result.per_cell[7] == pytest.approx(3 / 4)
    assert result.per_cell[1] == pytest.approx(1 / 2)
    assert result.per_cell[3] == 0.0
    assert np.isnan(result.per_cell[0]) and np.isnan(result.per_cell[5])  # no expert episodes there
    assert result.counts.tolist() == [0, 2, 0, 1, 0, 0, 0, 4]


def test_confusion_rows_are_learner_cells_columns_expert_cells() -> None:
    matrix = confusion_matrix(np.array([0, 0, 1]), np.array([1, 0, 1]), 2)
    assert matrix.tolist() == [[1, 0], [1, 1]]
    assert matrix.sum() == 3


def test_empty_test_set() -> None:
    result = outcome_matching(np.zeros(0, dtype=int), np.zeros(0, dtype=int), 4)
    assert math.isnan(result.overall)
    assert result.confusion.sum() == 0


def test_dtw_of_identical_paths_is_zero_and_of_shifted_paths_known() -> None:
    path = np.stack([np.linspace(0, 10, 50), np.zeros(50)], axis=1)
    assert dtw_distance(path, path) == 0.0
    shifted = path + np.array([0.0, 2.0])
    # A constant 2 m lateral offset: the diagonal is optimal, sqrt(50 * 2^2).
    assert dtw_distance(path, shifted) == pytest.approx(math.sqrt(50 * 4.0))


def test_dtw_aligns_paths_driven_at_different_speeds() -> None:
    slow = np.stack([np.repeat(np.arange(10.0), 3), np.zeros(30)], axis=1)
    fast = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    assert dtw_distance(slow, fast) == 0.0
    assert dtw_distances([slow, fast], [fast, fast]).tolist() == [0.0, 0.0]


def test_dtw_rejects_mismatched_dimensions() -> None:
    with pytest.raises(ValueError, match="same d"):
        dtw_distance(np.zeros((3, 2)), np.zeros((3, 3)))


def test_l1_over_learned_columns() -> None:
    def policy(obs: np.ndarray) -> np.ndarray:
        return np.stack([obs[:, 0], np.zeros(len(obs)), np.full(len(obs), 5.0)], axis=1)

    obs = np.arange(20000.0).reshape(-1, 2) / 1000  # more rows than one chunk
    actions = np.stack([obs[:, 0] + 0.1, np.full(len(obs), 0.3), np.zeros(len(obs))], axis=1)
    assert l1_loss(policy, obs, actions, [0, 1]) == pytest.approx(0.2)
    assert l1_loss(policy, obs, actions) == pytest.approx((0.1 + 0.3 + 5.0) / 3)
