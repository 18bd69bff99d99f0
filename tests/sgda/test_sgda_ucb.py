"""The UCB choice of EC-Sampling's next target cell, the cell values Q and the feasibility-aware rule."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgda_spec.sgda.methods import FeasibilityOptions
from sgda_spec.sgda.sampling import (
    FEASIBILITY_PRIOR_MAX,
    cell_values,
    feasibility,
    ucb_choice,
)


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


# Feasibility-aware EC-Sampling -------------------------------------------------------------------

FUZZ = settings(max_examples=400 if os.environ.get("SGDA_FUZZ") == "long" else 40, deadline=None)


@st.composite
def bandits(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Counts, attempts, hits (<= attempts) and weights of 2 to 8 cells."""
    n = draw(st.integers(2, 8))
    ints = st.lists(st.integers(0, 30), min_size=n, max_size=n)
    counts = np.array(draw(ints))
    attempts = np.array(draw(ints))
    hits = np.array([draw(st.integers(0, a)) for a in attempts])
    weights = np.array(draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n)))
    return counts, attempts, hits, weights


def test_feasibility_is_the_posterior_mean_of_the_hit_rate() -> None:
    hits, attempts = np.array([0, 0, 3, 0]), np.array([0, 2, 3, 18])
    # (h + s) / (N + s) with s = 2: never aimed at 1, never hit: halved after s = 2 misses, a tenth after 9 s.
    assert feasibility(hits, attempts, prior=2.0) == pytest.approx([1.0, 0.5, 1.0, 0.1])
    assert np.array_equal(feasibility(hits, attempts, prior=math.inf), np.ones(4))
    with pytest.raises(ValueError, match="between 0 and the attempts"):
        feasibility(np.array([3]), np.array([2]), prior=2.0)
    with pytest.raises(ValueError, match="prior strength must be > 0"):
        feasibility(hits, attempts, prior=0.0)


@FUZZ
@given(bandits(), st.floats(0.01, 100.0), st.integers(0, 7))
def test_value_grows_with_hits_and_falls_with_misses(
    bandit: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], prior: float, which: int
) -> None:
    counts, attempts, hits, weights = bandit
    j = which % counts.size
    value = cell_values(counts, weights, feasibility(hits, attempts, prior=prior))[j]
    more_attempts = attempts.copy()
    more_attempts[j] += 1
    # One more attempt that hits is worth at least as much; one that misses at most as much.
    more_hits = hits.copy()
    more_hits[j] += 1
    hit = cell_values(counts, weights, feasibility(more_hits, more_attempts, prior=prior))[j]
    miss = cell_values(counts, weights, feasibility(hits, more_attempts, prior=prior))[j]
    assert miss <= value <= hit
    # Never more than the paper's value, and equal to it where aiming has never missed.
    paper = cell_values(counts, weights)[j]
    assert value <= paper
    if hits[j] == attempts[j]:
        assert value == paper


@FUZZ
@given(bandits(), st.floats(0.0, 3.0))
def test_disabled_feasibility_is_the_papers_choice_bit_for_bit(
    bandit: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], c: float
) -> None:
    counts, attempts, hits, weights = bandit
    disabled = feasibility(hits, attempts, prior=math.inf)
    assert np.array_equal(cell_values(counts, weights, disabled), cell_values(counts, weights))
    assert ucb_choice(counts, attempts, weights, c=c, feasible=disabled) == ucb_choice(
        counts, attempts, weights, c=c
    )


def test_a_cell_aiming_never_reaches_fades() -> None:
    # Cell 1 (weight 0.9) was aimed at 12 times and never reached, cell 2 (weight 0.5) hit 3 of 4
    # times: the paper keeps aiming at cell 1 (its Q stays maximal), the feasibility-aware rule turns
    # to cell 2.
    counts = np.array([40, 0, 3])
    attempts = np.array([4, 12, 4])
    hits = np.array([0, 0, 3])
    weights = np.array([0.1, 0.9, 0.5])
    assert ucb_choice(counts, attempts, weights, c=0.5) == 1
    feasible = feasibility(hits, attempts, prior=2.0)
    assert ucb_choice(counts, attempts, weights, c=0.5, feasible=feasible) == 2
    # A prior so strong that 12 misses are no evidence: the paper's choice again.
    assert ucb_choice(counts, attempts, weights, c=0.5, feasible=feasibility(hits, attempts, prior=1e4)) == 1


def test_the_prior_strength_is_bounded() -> None:
    assert FeasibilityOptions().feasibility_prior == 2.0  # sgda-feasible's own option
    for bad in (0.0, -1.0, FEASIBILITY_PRIOR_MAX * 2, math.nan):
        with pytest.raises(ValueError, match="feasibility prior must lie in"):
            FeasibilityOptions(feasibility_prior=bad)
