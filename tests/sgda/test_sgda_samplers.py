"""Targets, the exploration bonus, and the two guided samplers on a synthetic objective."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from sgda_spec.sgda.samplers import (
    BayesianSampler,
    CrossEntropySampler,
    Objective,
    Sample,
    Target,
    path_distance,
    prior_log_density,
)
from sgda_spec.sgda.space import Categorical, Continuous, ParameterSpace, Value

SPACE = ParameterSpace(
    (
        Continuous("x", 0.0, 1.0),
        Categorical("kind", ("a", "b", "c")),
        Continuous("y", -1.0, 1.0),
        Categorical("fixed", ("z",)),
    )
)


def robustness(c: dict[str, Value]) -> float:
    """Property 0 fails (r < 0) only near x = 0.8 with kind b: about 7% of the prior."""
    return -(0.1 - abs(float(c["x"]) - 0.8) - (0.0 if c["kind"] == "b" else 0.5))


def sample(
    c: dict[str, Value],
    *,
    log_density: float = float("nan"),
    origin: str = "prior",
    path: np.ndarray | None = None,
) -> Sample:
    r = robustness(c)
    r2 = float(c["y"])  # a second property, holds when y > 0
    rob = np.array([r, r2])
    cell = int(r > 0) | (int(r2 > 0) << 1)
    cells = np.array([min(s0 * r, s1 * r2) for s1 in (-1, 1) for s0 in (-1, 1)])
    return Sample(
        conditions=dict(c),
        seed=0,
        cell=cell,
        robustness=rob,
        always=rob,
        cell_robustness=cells,
        path=np.zeros((2, 1)) if path is None else path,
        log_density=log_density,
        origin=origin,
    )


def prior(n: int, seed: int) -> list[Sample]:
    log_p = prior_log_density(SPACE)
    return [sample(c, log_density=log_p) for c in SPACE.sample(np.random.default_rng(seed), n)]


def test_targets_score_positive_iff_member() -> None:
    samples = prior(200, 0)
    for target in (
        Target("cell", 0),
        Target("cell", 3),
        Target("violate_all"),
        Target("violate", 0),
        Target("violate", 1),
    ):
        for s in samples:
            score = target.score(s)
            if score != 0:
                assert (score > 0) == target.member(s), (target, s.robustness)
    assert {Target("cell", 2).key, Target("violate", 1).key, Target("violate_all").key} == {
        "cell:2",
        "violate:1",
        "violate_all",
    }


def test_objective_adds_the_distance_bonus_to_members_only() -> None:
    base = {"x": 0.8, "kind": "b", "fixed": "z"}
    line = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    lateral = np.array([0.0, 1.0])
    first = sample(base | {"y": 0.5}, path=line)
    outside = sample(base | {"x": 0.1, "y": 0.5}, path=line + 100.0 * lateral)
    second = sample(base | {"y": 0.5}, path=line + 3.0 * lateral)
    third = sample(base | {"y": 0.5}, path=line + 1.0 * lateral)
    target = Target("violate", 0)
    assert [target.member(s) for s in (first, outside, second, third)] == [True, False, True, True]
    objective = Objective(target, exploration=0.5)
    values = objective.values([first, outside, second])
    assert values[0] == pytest.approx(target.score(first))  # the first member has no one to be far from
    assert values[1] == pytest.approx(target.score(outside))  # no bonus outside the target
    assert values[2] == pytest.approx(target.score(second) + 0.5 * 3.0)
    values = objective.values([first, outside, second, third])
    assert values[3] == pytest.approx(target.score(third) + 0.5 * 1.0)  # nearest member: first, 1 m away
    assert path_distance(line, line + 3.0 * lateral) == pytest.approx(3.0)


def run(
    sampler: BayesianSampler | CrossEntropySampler, target: Target, seeded: list[Sample], n: int, batch: int
) -> list[Sample]:
    samples = list(seeded)
    while len(samples) < len(seeded) + n:
        for p in sampler.propose(target, samples, batch):
            assert SPACE.validate(p.conditions) == p.conditions
            samples.append(sample(p.conditions, log_density=p.log_density, origin=p.origin))
    return samples[len(seeded) :]


def member_rate(samples: Sequence[Sample], target: Target) -> float:
    return float(np.mean([target.member(s) for s in samples]))


def test_bayesian_optimisation_finds_a_rare_region_and_repeats_itself() -> None:
    target = Target("violate", 0)
    seeded = prior(12, 1)
    found = run(BayesianSampler(SPACE, seed=3, exploration=0.0), target, seeded, 10, 1)
    assert member_rate(found, target) >= 0.3  # the prior hits it 7% of the time
    again = run(BayesianSampler(SPACE, seed=3, exploration=0.0), target, seeded, 3, 1)
    assert [s.conditions for s in again] == [s.conditions for s in found[:3]]
    assert all(s.conditions["fixed"] == "z" for s in found)


def test_bayesian_batches_and_several_targets_share_the_samples() -> None:
    sampler = BayesianSampler(SPACE, seed=0, exploration=0.1)
    samples = prior(8, 2)
    for target in (Target("cell", 1), Target("cell", 2), Target("cell", 1)):
        for p in sampler.propose(target, samples, 2):
            samples.append(sample(p.conditions, origin=p.origin))
    assert len(samples) == 14
    origins = [s.origin for s in samples[8:]]
    assert origins[0].startswith("cell:1#") and origins[2].startswith("cell:2#")
    assert len(set(origins)) == 6  # every proposal is known by its own token


def test_cross_entropy_importance_sampling_concentrates_on_the_failure_region() -> None:
    target = Target("violate", 0)
    sampler = CrossEntropySampler(SPACE, seed=0, exploration=0.0, importance=True)
    found = run(sampler, target, prior(60, 4), 90, 30)
    assert member_rate(found[-30:], target) > 0.3
    assert all(math.isfinite(s.log_density) for s in found)
    kinds = [s.conditions["kind"] for s in found[-30:]]
    assert kinds.count("b") > 15


def test_cross_entropy_log_density_is_the_proposals() -> None:
    sampler = CrossEntropySampler(SPACE, seed=0, exploration=0.0)
    # Before any sample the proposal is the prior: Beta(1, 1) densities are 1; categorical choice 1/3.
    proposal = sampler.propose(Target("cell", 0), [], 1)[0]
    assert proposal.log_density == pytest.approx(math.log(1 / 3))
    assert proposal.log_density == pytest.approx(prior_log_density(SPACE))


def test_cross_entropy_reproducible_from_its_seed() -> None:
    target = Target("cell", 3)
    first = run(CrossEntropySampler(SPACE, seed=9, exploration=0.2), target, prior(20, 5), 20, 5)
    again = run(CrossEntropySampler(SPACE, seed=9, exploration=0.2), target, prior(20, 5), 20, 5)
    assert [s.conditions for s in first] == [s.conditions for s in again]


def test_sampler_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="elite fraction"):
        CrossEntropySampler(SPACE, seed=0, exploration=0.0, elite_fraction=0.0)
    with pytest.raises(ValueError, match="exploration"):
        Objective(Target("cell", 0), exploration=-1.0)
