"""The UCB choice of EC-Sampling's next target cell and the cell values Q."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgda_spec.sgda.sampling import cell_values, ucb_choice


def test_cell_values_are_weighted_lags_behind_the_fullest_cell() -> None:
    counts = np.array([10, 4, 0, 7])
    weights = np.array([0.5, 0.25, 0.125, 0.125])
    assert cell_values(counts, weights) == pytest.approx([0.0, 1.5, 1.25, 0.375])


def test_untried_cells_come_first_largest_value_first() -> None:
    counts = np.array([10, 4, 0, 7])
    weights = np.full(4, 0.25)
    attempts = np.array([0, 0, 0, 3])
    assert ucb_choice(counts, attempts, weights, c=1.0) == 2  # Q = 0, 1.5, 2.5, 0.75 among untried 0, 1, 2
    attempts = np.array([0, 5, 5, 3])
    assert ucb_choice(counts, attempts, weights, c=1.0) == 0  # the only untried cell, although Q = 0


def test_choice_matches_the_formula() -> None:
    counts = np.array([20, 2, 8, 15])
    weights = np.array([0.1, 0.4, 0.4, 0.1])
    attempts = np.array([1, 8, 1, 1])
    c = 0.7
    q = weights * (counts.max() - counts)
    t = attempts.sum()
    expected = q / q.max() + c * np.sqrt(math.log(t) / attempts)
    # Q = 0, 7.2, 4.8, 0.5 -> normalised 0, 1, 0.667, 0.069; t = 11, bonus 0.7 * sqrt(ln 11 / N) =
    # 1.084, 0.383, 1.084, 1.084 -> scores 1.084, 1.383, 1.751, 1.153.
    assert expected == pytest.approx([1.084, 1.383, 1.751, 1.153], abs=1e-3)
    assert ucb_choice(counts, attempts, weights, c=c) == int(np.argmax(expected)) == 2


def test_exploration_constant_trades_value_for_attempts() -> None:
    counts = np.array([30, 0, 25])
    weights = np.ones(3)
    attempts = np.array([1, 40, 1])
    assert ucb_choice(counts, attempts, weights, c=0.0) == 1  # pure exploitation: the emptiest cell
    assert ucb_choice(counts, attempts, weights, c=2.0) == 2  # exploration: the rarely tried one


def test_weights_steer_the_choice() -> None:
    counts = np.array([30, 0, 0])
    attempts = np.array([4, 4, 4])
    assert ucb_choice(counts, attempts, np.array([0.2, 0.9, 0.1]), c=1.0) == 1
    assert ucb_choice(counts, attempts, np.array([0.2, 0.1, 0.9]), c=1.0) == 2


def test_shapes_must_agree() -> None:
    with pytest.raises(ValueError, match="differ in shape"):
        ucb_choice(np.zeros(4), np.zeros(3), np.ones(4), c=1.0)
