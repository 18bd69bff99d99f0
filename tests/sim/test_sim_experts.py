from __future__ import annotations

import numpy as np
import pytest
from sim_cases import QUIET, cells, conditions

from sim import CONDITION_SPACE, EXPERT_NAMES, make_expert, rollout
from sim.world import World

# One condition per cell of specs/intersection.spec for each expert (bit 0: avoid_collisions holds,
# bit 1: do_not_halt, bit 2: do_not_abruptly_brake), found among uniform-prior draws. They document
# how each outcome comes about and pin the experts' behaviour down.
_L, _O, _R = "left", "opposite", "right"
CASES = {
    "autopilot": {
        0: (_O, 45.8, "left", 3.1, 14.9, 32.6, "left"),  # yields in the turn; the ado's left turn ends in it
        1: (_R, 48.9, "left", 7.3, 8.5, 23.4, "straight"),  # late hard stop for crossing traffic, then on
        2: (_O, 28.2, "left", 6.4, 8.7, 25.8, "right"),  # both turn into the same lane: braking too late
        3: (_O, 33.3, "right", 7.6, 10.9, 32.9, "straight"),  # a hard brake when the turning ado looks close
        4: (_O, 50.0, "left", 4.2, 11.8, 18.7, "left"),  # gentle stop in the turn, hit while waiting
        5: (_L, 34.4, "right", 2.6, 12.6, 17.9, "right"),  # a gentle stop and wait
        6: (_O, 36.4, "left", 6.2, 14.5, 19.8, "right"),  # merging into the same lane, never braking
        7: (_L, 22.0, "left", 2.1, 14.5, 46.5, "left"),  # the ado is long gone
    },
    "student": {
        0: (_O, 56.0, "left", 7.0, 11.2, 12.8, "left"),
        1: (_L, 23.5, "right", 3.2, 15.5, 24.6, "straight"),
        2: (_L, 56.7, "straight", 3.0, 15.0, 45.8, "straight"),
        3: (_L, 25.6, "straight", 7.3, 9.8, 34.9, "straight"),
        4: (_O, 50.0, "left", 4.2, 11.8, 18.7, "left"),
        5: (_L, 22.0, "left", 2.1, 14.5, 46.5, "left"),
        6: (_L, 56.2, "straight", 7.7, 12.0, 27.0, "left"),  # never looks to its left
        7: (_O, 42.9, "straight", 5.7, 11.1, 49.9, "right"),
    },
}


@pytest.mark.parametrize("expert", EXPERT_NAMES)
def test_each_expert_reaches_every_cell(expert: str) -> None:
    driver = make_expert(expert)  # one driver for every episode: reset between episodes
    cases = CASES[expert]
    episodes = [
        rollout(driver, conditions(**dict(zip(CONDITION_SPACE.names, case, strict=True))), seed=0)
        for case in cases.values()
    ]
    assert cells(episodes) == list(cases)


def test_unknown_expert_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown expert 'human'; known: autopilot, student"):
        make_expert("human")


@pytest.mark.parametrize("expert", EXPERT_NAMES)
@pytest.mark.parametrize("maneuver", ["straight", "left", "right"])
def test_with_nothing_in_the_way_both_reach_the_goal_smoothly(expert: str, maneuver: str) -> None:
    ep = rollout(make_expert(expert), conditions(**{**QUIET, "ego_maneuver": maneuver}), seed=0)
    assert ep.outcome == "goal"
    assert cells([ep]) == [7]
    assert ep.steps < 400


def test_the_student_reacts_later_and_brakes_harder_than_the_autopilot() -> None:
    def drive(expert: str, ego_distance: float) -> np.ndarray:
        c = conditions(
            spawn_side="opposite", ado_maneuver="straight", ego_maneuver="left", ego_distance=ego_distance
        )
        return rollout(make_expert(expert), c, seed=0).signals["brake"]

    # The oncoming ado is in sight from the start.
    assert np.argmax(drive("student", 20.0) > 0.2) > np.argmax(drive("autopilot", 20.0) > 0.2) + 10
    assert drive("student", 15.0).max() >= 0.85 > drive("autopilot", 15.0).max()


def test_expert_actions_are_deterministic_functions_of_the_conditions() -> None:
    c = conditions(spawn_side="opposite", ado_maneuver="straight", ego_maneuver="left")
    for expert in EXPERT_NAMES:
        a, b = rollout(make_expert(expert), c, seed=1), rollout(make_expert(expert), c, seed=2)
        # The seed only changes the learner's sensor noise: the expert drives the same.
        np.testing.assert_array_equal(a.labels, b.labels)
        assert not np.array_equal(a.observations, b.observations)


@pytest.mark.parametrize("expert", EXPERT_NAMES)
def test_steering_alone_is_the_steer_of_the_action(expert: str) -> None:
    world = World(conditions(spawn_side="opposite", ado_maneuver="left", ego_maneuver="left"), seed=0)
    driver = make_expert(expert)
    driver.reset(world)
    while world.outcome is None and world.step_index < 300:
        action = driver.act(world)
        assert driver.steer(world) == action[2]
        world.step(*action)
