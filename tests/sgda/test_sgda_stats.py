"""The statistics of a comparison: t quantiles and paired t intervals against known values, the binomial
error, the two-way bootstrap on degenerate and synthetic data (its coverage), seeded determinism."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sgda_spec.sgda import stats
from sgda_spec.sgda._statistics import bounds_text, points, verdict


@pytest.mark.parametrize(("df", "known"), [(1, 12.706), (2, 4.303), (4, 2.776), (9, 2.262), (30, 2.042)])
def test_t_quantiles_are_the_tables(df: int, known: float) -> None:
    assert stats.t_quantile(0.975, df) == pytest.approx(known, abs=1e-3)
    assert stats.t_quantile(0.95, 4) == pytest.approx(2.132, abs=1e-3)


def test_paired_t_interval_of_a_known_case() -> None:
    # Differences 1, 2, 3: mean 2, sd 1, t(0.975, 2) = 4.303 -> 2 ± 4.303 / sqrt(3).
    low, high = stats.paired_t([1.0, 2.0, 3.0]) or [0, 0]
    assert (low, high) == pytest.approx((2 - 4.3027 / math.sqrt(3), 2 + 4.3027 / math.sqrt(3)), abs=1e-3)
    assert stats.paired_t([0.5]) is None


def test_a_difference_pairs_by_seed_and_counts_wins() -> None:
    found = stats.difference([0, 1, 2, 3], [0.5, 0.6, None, 0.4], [0.4, 0.6, 0.1, 0.5])
    assert found.seeds == [0, 1, 3] and found.per_seed == pytest.approx([0.1, 0.0, -0.1])
    assert (found.wins, found.ties, found.losses) == (1, 1, 1) and found.mean == pytest.approx(0.0)
    assert found.bootstrap_interval is None and found.t_interval is not None


def test_binomial_error() -> None:
    assert stats.binomial_error(0.5, 100) == pytest.approx(0.05)
    assert stats.binomial_error(0.0, 20) == 0.0
    assert stats.binomial_error(None, 20) is None and stats.binomial_error(0.5, 0) is None


CELLS = np.array([0] * 10 + [1] * 6 + [2] * 4)
GROUPS = {"overall": None, "macro": [0, 1, 2], "rare": [2], "none": []}


def test_the_bootstrap_of_degenerate_cases() -> None:
    ones, zeros = np.ones((3, CELLS.size)), np.zeros((3, CELLS.size))
    found = stats.bootstrap(ones, zeros, CELLS, GROUPS, resamples=200, seed=1)
    assert found == {"overall": [1.0, 1.0], "macro": [1.0, 1.0], "rare": [1.0, 1.0], "none": None}
    same = stats.bootstrap(ones, ones, CELLS, GROUPS, resamples=200, seed=1)
    assert same["overall"] == [0.0, 0.0]


def test_the_bootstrap_is_seeded() -> None:
    rng = np.random.default_rng(0)
    a, b = (rng.random((4, CELLS.size)) < 0.6).astype(int), (rng.random((4, CELLS.size)) < 0.5).astype(int)
    first = stats.bootstrap(a, b, CELLS, GROUPS, resamples=300, seed=7)
    assert stats.bootstrap(a, b, CELLS, GROUPS, resamples=300, seed=7) == first
    assert stats.bootstrap(a, b, CELLS, GROUPS, resamples=300, seed=8) != first
    # The macro metrics resample within each cell: the interval brackets the observed value.
    observed = float(np.mean(stats.macro_rates(a, CELLS, [0, 1, 2]) - stats.macro_rates(b, CELLS, [0, 1, 2])))
    low, high = first["macro"] or [0, 0]
    assert low <= observed <= high


def _coverage(*, seed_noise: float, episodes: int, experiments: int, seeds: int = 5) -> tuple[float, float]:
    """How often each 95% interval of the overall difference holds the true one, over synthetic
    experiments: a test set with fixed cell counts, each episode a latent difficulty shared by both
    learners (u < p is a match), each seed a learner's shift of its per-cell match probabilities."""
    rng = np.random.default_rng(12345)
    counts = [episodes // 2, episodes * 3 // 10]
    cells = np.repeat([0, 1, 2], [*counts, episodes - sum(counts)])
    base_a, base_b = np.array([0.6, 0.5, 0.35]), np.array([0.55, 0.5, 0.3])
    truth = float(np.mean(base_a[cells] - base_b[cells]))
    hits = np.zeros(2)
    for _ in range(experiments):
        u = rng.random(cells.size)
        shift_a = rng.uniform(-seed_noise, seed_noise, (seeds, 1))
        shift_b = rng.uniform(-seed_noise, seed_noise, (seeds, 1))
        a = (u < base_a[cells] + shift_a).astype(int)
        b = (u < base_b[cells] + shift_b).astype(int)
        boot = stats.bootstrap(a, b, cells, {"overall": None}, resamples=300, seed=int(rng.integers(2**31)))
        t = stats.paired_t(list(a.mean(axis=1) - b.mean(axis=1)))
        for k, bounds in enumerate((boot["overall"], t)):
            assert bounds is not None
            hits[k] += bounds[0] <= truth <= bounds[1]
    return hits[0] / experiments, hits[1] / experiments


def test_the_bootstrap_covers_the_test_sets_variation() -> None:
    # Seeds alike, a finite test set: the variation is the test set's, which the paired t cannot see.
    boot, t = _coverage(seed_noise=0.0, episodes=200, experiments=300)
    assert 0.88 <= boot <= 0.99
    assert t < 0.5  # every seed sees the same test set: t sees no spread at all


def test_at_five_seeds_the_bootstrap_undercovers_the_seeds_variation_and_the_t_interval_does_not() -> None:
    # Seeds that differ a lot: t is calibrated; the bootstrap over 5 seeds resamples
    # 5 values and is too narrow (what verdict() guards against by asking both intervals).
    boot, t = _coverage(seed_noise=0.3, episodes=400, experiments=200)
    assert 0.90 <= t <= 0.99
    assert 0.70 <= boot < t


def test_a_verdict_needs_every_interval_on_one_side() -> None:
    found = stats.difference([0, 1, 2], [0.6, 0.7, 0.65], [0.5, 0.5, 0.5])
    assert verdict(found) == "beats"
    assert verdict(dataclasses.replace(found, bootstrap_interval=[-0.01, 0.3])) == "does not beat"
    assert verdict(stats.difference([0, 1, 2], [0.4, 0.3, 0.35], [0.5, 0.5, 0.5])) == "is beaten by"
    assert verdict(stats.difference([0], [0.9], [0.1])) == "does not beat"  # one seed: no interval


def test_float_noise_at_zero_is_zero_for_the_verdict_and_the_text() -> None:
    # As in the left turn's committed results: the resampled means tie at the bound, computed as -7e-18.
    found = stats.difference([0, 1, 2], [0.6, 0.7, 0.65], [0.5, 0.5, 0.5])
    noisy = dataclasses.replace(found, bootstrap_interval=[6.938893903907228e-18, 0.2])
    assert verdict(noisy) == "does not beat"  # a bound at 0 is not above 0
    assert bounds_text([-6.938893903907228e-18, 0.2]) == "[+0.0, +20.0]"
    assert points(-0.0004) == "-0.0"  # a real difference keeps its sign
