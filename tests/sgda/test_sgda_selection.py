"""EC-Select: the paper's Table 2 weights, the weighted draw without replacement, round 0."""

from __future__ import annotations

import numpy as np
import pytest

from sgda_spec.sgda.selection import ec_select, selection_weights, uniform_select, weighted_select

# Two properties A (bit 0) and B (bit 1): cells A∧B = 3, ¬A∧B = 2, A∧¬B = 1, ¬A∧¬B = 0.
AB, NOT_A_B, A_NOT_B, NEITHER = 3, 2, 1, 0


def table2() -> tuple[np.ndarray, np.ndarray]:
    """Expert A∧B 10 times (learner: 8 x A∧B, 2 x ¬A∧B); expert ¬A∧¬B 10 times (learner: 5 x ¬A∧¬B,
    5 x A∧¬B)."""
    expert = np.array([AB] * 10 + [NEITHER] * 10)
    learner = np.array([AB] * 8 + [NOT_A_B] * 2 + [NEITHER] * 5 + [A_NOT_B] * 5)
    return expert, learner


def test_table2_weights() -> None:
    expert, learner = table2()
    weights = selection_weights(expert, learner, 4)
    # Paper column order: A∧B, ¬A∧B, A∧¬B, ¬A∧¬B.
    assert weights[[AB, NOT_A_B, A_NOT_B, NEITHER]] == pytest.approx([0.2, 1.0, 1.0, 0.5])


def test_table2_weights_do_not_depend_on_order() -> None:
    expert, learner = table2()
    order = np.random.default_rng(3).permutation(expert.size)
    assert np.array_equal(
        selection_weights(expert[order], learner[order], 4), selection_weights(expert, learner, 4)
    )


def test_unseen_cells_weigh_one_and_matched_cells_zero() -> None:
    weights = selection_weights(np.array([0, 0, 1]), np.array([0, 0, 1]), 8)
    assert weights[0] == 0.0 and weights[1] == 0.0
    assert np.all(weights[2:] == 1.0)


def test_counts_without_double_counting() -> None:
    # Cell 5 reached by the expert twice (matched once) and by the learner once elsewhere: N = 3, M = 1.
    expert = np.array([5, 5, 2])
    learner = np.array([5, 1, 5])
    assert selection_weights(expert, learner, 8)[5] == pytest.approx(1 - 1 / 3)


def test_rejects_bad_cells() -> None:
    with pytest.raises(ValueError, match="cells must lie"):
        selection_weights(np.array([4]), np.array([0]), 4)
    with pytest.raises(ValueError, match="equal-length"):
        selection_weights(np.array([0, 1]), np.array([0]), 4)


def test_weighted_select_follows_the_cell_weights() -> None:
    expert, learner = table2()
    weights = selection_weights(expert, learner, 4)
    pool = np.array([AB] * 50 + [NEITHER] * 50)  # pool samples' learner cells
    rng = np.random.default_rng(0)
    picks = np.concatenate([pool[weighted_select(pool, weights, 1, rng)] for _ in range(4000)])
    # One draw: P(A∧B) = 50 * 0.2 / (50 * 0.2 + 50 * 0.5) = 2/7.
    assert np.mean(picks == AB) == pytest.approx(2 / 7, abs=0.025)


def test_weighted_select_is_without_replacement_and_reproducible() -> None:
    pool = np.array([0, 1, 2, 3] * 5)
    weights = np.array([0.1, 1.0, 0.5, 0.2])
    first = weighted_select(pool, weights, 12, np.random.default_rng(7))
    again = weighted_select(pool, weights, 12, np.random.default_rng(7))
    assert np.array_equal(first, again)
    assert len(set(first.tolist())) == 12


def test_weighted_select_spends_the_budget_when_few_weights_are_positive() -> None:
    pool = np.array([0, 0, 0, 1, 1, 2])
    weights = np.array([0.0, 1.0, 0.0])
    chosen = weighted_select(pool, weights, 4, np.random.default_rng(1))
    assert len(set(chosen.tolist())) == 4
    assert {3, 4} <= set(chosen.tolist())  # every positive-weight sample first


def test_round_zero_is_uniform() -> None:
    pool = np.zeros(10, dtype=np.int64)
    chosen = ec_select(pool, 5, np.random.default_rng(2), previous=None, n_cells=4)
    assert np.array_equal(chosen, uniform_select(10, 5, np.random.default_rng(2)))


def test_later_rounds_use_the_previous_outcomes() -> None:
    expert, learner = table2()
    # Learner cells of the pool: only ¬A∧B (weight 1) and A∧B (weight 0.2).
    pool = np.array([AB] * 90 + [NOT_A_B] * 10)
    rng = np.random.default_rng(5)
    chosen = ec_select(pool, 10, rng, previous=(expert, learner), n_cells=4)
    # ¬A∧B holds 10 of 100 samples but 1 / (1 + 9 * 0.2) = 36% of the first draw's mass.
    assert np.sum(pool[chosen] == NOT_A_B) >= 2


def test_cannot_select_more_than_the_pool() -> None:
    with pytest.raises(ValueError, match="cannot select 3 of 2"):
        uniform_select(2, 3, np.random.default_rng(0))
