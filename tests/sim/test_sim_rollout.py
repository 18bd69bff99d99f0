from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sim_cases import MLPPolicy, assert_identical, conditions, prior

from sim import make_expert, rollout, rollout_batch
from sim.rollout import ACTION_QUANTUM


def test_without_noise_the_executed_action_is_the_label() -> None:
    ep = rollout(make_expert("autopilot"), conditions(), seed=0)
    np.testing.assert_array_equal(ep.actions[:-1], ep.labels[:-1])
    # Nothing is executed from the terminal row: the controls stay as they were.
    np.testing.assert_array_equal(ep.actions[-1], ep.actions[-2])


def test_action_noise_is_correlated_seeded_and_leaves_the_labels_clean() -> None:
    c = conditions(spawn_side="opposite", ado_distance=60.0)
    a = rollout(make_expert("autopilot"), c, seed=4, action_noise=0.1)
    again = rollout(make_expert("autopilot"), c, seed=4, action_noise=0.1)
    other = rollout(make_expert("autopilot"), c, seed=5, action_noise=0.1)
    assert_identical(a, again)
    assert not np.array_equal(a.actions, other.actions)
    steer_noise = (a.actions - a.labels)[:-1, 2]
    assert 0.03 < steer_noise.std() < 0.2
    assert np.corrcoef(steer_noise[:-1], steer_noise[1:])[0, 1] > 0.8
    # The labels are what the expert would do where the noisy car is: not the noise-free trajectory.
    clean = rollout(make_expert("autopilot"), c, seed=4)
    assert not np.array_equal(a.signals["ego_x"][: clean.steps], clean.signals["ego_x"][: a.steps])


@pytest.mark.parametrize("noise", [-0.1, float("nan"), float("inf")])
def test_bad_action_noise_is_rejected(noise: float) -> None:
    with pytest.raises(ValueError, match="action_noise must be a positive number"):
        rollout(make_expert("autopilot"), conditions(), seed=0, action_noise=noise)


def test_policies_must_return_three_finite_actions() -> None:
    with pytest.raises(ValueError, match=r"policy returned actions of shape \(2,\); expected \(3,\)"):
        rollout(lambda obs: np.zeros(2), conditions(), seed=0)
    with pytest.raises(ValueError, match="non-finite"):
        rollout_batch(lambda obs: np.full((len(obs), 3), np.nan), [conditions()], seeds=[0])
    with pytest.raises(ValueError, match="got 2 conditions but 1 seeds"):
        rollout_batch(MLPPolicy(), [conditions(), conditions()], seeds=[0])
    with pytest.raises(ValueError, match="steer_expert applies to a policy"):
        rollout(make_expert("autopilot"), conditions(), seed=0, steer_expert="autopilot")


def test_lock_step_rollouts_do_not_depend_on_the_batch() -> None:
    policy = MLPPolicy()
    drawn, seeds = prior(7, seed=11)
    together = rollout_batch(policy, drawn, seeds=seeds)
    reversed_ = rollout_batch(policy, drawn[::-1], seeds=seeds[::-1])[::-1]
    halves = rollout_batch(policy, drawn[:3], seeds=seeds[:3]) + rollout_batch(
        policy, drawn[3:], seeds=seeds[3:]
    )
    alone = [
        rollout(lambda obs: policy(obs[None, :])[0], c, seed=s) for c, s in zip(drawn, seeds, strict=True)
    ]
    assert len({e.steps for e in together}) > 1  # episodes end at different steps: the batch shrinks
    for episodes in (reversed_, halves, alone):
        for a, b in zip(together, episodes, strict=True):
            assert_identical(a, b)
    for ep in together:
        assert ep.expert is None
        np.testing.assert_array_equal(ep.labels, np.rint(ep.labels / ACTION_QUANTUM) * ACTION_QUANTUM)


def test_the_steer_expert_steers_for_the_policy() -> None:
    drawn = [conditions(ego_maneuver=m, spawn_side="opposite", ado_distance=60.0) for m in ("left", "right")]
    policy = MLPPolicy()
    own = rollout_batch(policy, drawn, seeds=[0, 1])
    steered = rollout_batch(policy, drawn, seeds=[0, 1], steer_expert="autopilot")
    for mine, theirs in zip(own, steered, strict=True):
        raw = policy(theirs.observations)
        np.testing.assert_allclose(theirs.labels[:, :2], raw[:, :2], atol=ACTION_QUANTUM)
        assert not np.allclose(theirs.labels[:, 2], raw[:, 2], atol=0.01)
        np.testing.assert_array_equal(theirs.actions[:-1, 2], theirs.labels[:-1, 2])
        assert theirs.outcome != "offroad"
        assert mine.outcome == "offroad"


def test_episodes_check_their_shapes() -> None:
    ep = rollout(make_expert("autopilot"), conditions(), seed=0)
    with pytest.raises(
        ValueError, match=rf"actions must have shape \({ep.steps}, 3\), got \({ep.steps}, 2\)"
    ):
        dataclasses.replace(ep, actions=ep.actions[:, :2])
    with pytest.raises(ValueError, match=r"signal 'gap' must have shape"):
        dataclasses.replace(ep, signals={**ep.signals, "gap": ep.signals["gap"][:-1]})
    with pytest.raises(ValueError, match="signals missing"):
        dataclasses.replace(ep, signals={k: v for k, v in ep.signals.items() if k != "time"})
    with pytest.raises(ValueError, match="outcome must be one of"):
        dataclasses.replace(ep, outcome="won")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"observations must have shape \(T, 15\)"):
        dataclasses.replace(ep, observations=ep.observations[:, :3])


def test_a_policy_that_edits_its_input_cannot_change_the_record() -> None:
    def vandal(obs: np.ndarray) -> np.ndarray:
        action = np.array([0.2, 0.0, 0.0]) if obs.ndim == 1 else np.tile([0.2, 0.0, 0.0], (len(obs), 1))
        obs[...] = -1.0
        return action

    c = conditions()
    clean = rollout(lambda obs: np.array([0.2, 0.0, 0.0]), c, seed=0)
    for ep in (rollout(vandal, c, seed=0), rollout_batch(vandal, [c], seeds=[0])[0]):
        np.testing.assert_array_equal(ep.observations, clean.observations)
