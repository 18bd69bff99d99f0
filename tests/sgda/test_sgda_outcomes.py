"""Outcomes of trajectories under a spec: cells, G(p) robustness and cell robustness agree."""

from __future__ import annotations

import numpy as np

import sgda_spec
from sgda_spec.sgda import toy
from sgda_spec.sgda.environment import Expert
from sgda_spec.sgda.outcomes import classify


def test_classify_matches_the_monitors_and_the_partition() -> None:
    spec = sgda_spec.parse_spec(toy.SPEC)
    env = toy.CarFollowing()
    conditions = env.space.sample(np.random.default_rng(0), 60)
    episodes = env.rollout_batch(Expert.REFERENCE, conditions, list(range(60)))
    outcomes = classify(spec, episodes)
    evaluation = spec.evaluate([e.signals for e in episodes])
    assert np.array_equal(outcomes.cells, evaluation.cells)
    assert len(set(outcomes.cells.tolist())) >= 3
    for j, prop in enumerate(spec.properties):
        signal_min = [float(np.min(spec.monitor(prop.name).robustness(e.signals))) for e in episodes]
        assert np.array_equal(outcomes.always[:, j], signal_min)
    # Membership robustness is positive exactly in the trajectory's own cell (where it is not zero).
    for i, cell in enumerate(outcomes.cells):
        row = outcomes.cell_robustness[i]
        assert row[cell] >= 0 and np.all(np.delete(row, cell) <= 0)


def test_no_trajectories() -> None:
    outcomes = classify(sgda_spec.parse_spec(toy.SPEC), [])
    assert len(outcomes) == 0 and outcomes.cell_robustness.shape == (0, 8)
