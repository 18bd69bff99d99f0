from __future__ import annotations

import numpy as np
import pytest
from sim_cases import QUIET, conditions

from sim import DT, OBSERVATION_NAMES, Episode, make_expert, rollout
from sim.world import ADO_POSITION_NOISE_STD, MAX_STEPS, World


@pytest.fixture(scope="module")
def episodes() -> list[Episode]:
    cases = [
        conditions(),
        conditions(
            spawn_side="opposite",
            ado_maneuver="left",
            ego_maneuver="left",
            ado_distance=45.8,
            ado_min_speed=3.1,
            ado_max_speed=14.9,
            ego_distance=32.6,
        ),
        conditions(spawn_side="right", ado_maneuver="straight", ego_maneuver="right", ego_distance=40.0),
    ]
    return [rollout(make_expert(e), c, seed=i) for i, c in enumerate(cases) for e in ("autopilot", "student")]


def test_signals_are_uniform_bounded_and_consistent(episodes: list[Episode]) -> None:
    for ep in episodes:
        s = ep.signals
        assert s["time"][0] == 0.0
        np.testing.assert_allclose(np.diff(s["time"]), DT, rtol=0, atol=1e-12)
        assert ep.steps <= MAX_STEPS
        for name in ("throttle", "brake"):
            assert np.all((s[name] >= 0.0) & (s[name] <= 1.0))
        assert np.all(np.abs(s["steer"]) <= 1.0)
        assert set(np.unique(s["ado_visible"])) <= {0.0, 1.0}
        assert np.all(s["speed"] >= 0.0)
        np.testing.assert_array_equal(ep.actions, np.stack([s["throttle"], s["brake"], s["steer"]], axis=1))
        # Contact ends the episode: gap <= 0 and collided only on the last row, and only then.
        collided = ep.outcome == "collision"
        assert np.all(s["gap"][:-1] > 0.0) and np.all(s["collided"][:-1] == 0.0)
        assert (s["gap"][-1] <= 0.0) == collided == (s["collided"][-1] == 1.0)


def test_a_car_that_drives_blindly_into_crossing_traffic_collides() -> None:
    c = conditions(
        spawn_side="left", ado_distance=15.0, ado_min_speed=8.0, ado_max_speed=8.0, ego_distance=17.0
    )
    ep = rollout(lambda obs: np.array([0.2, 0.0, 0.0]), c, seed=0)
    assert ep.outcome == "collision"
    assert ep.signals["gap"][-1] <= 0.0 < ep.signals["gap"][-2]


def test_leaving_the_road_and_running_out_of_time() -> None:
    assert rollout(lambda obs: np.array([0.5, 0.0, 1.0]), conditions(**QUIET), seed=0).outcome == "offroad"
    slow = rollout(lambda obs: np.array([0.0, 0.2, 0.0]), conditions(**QUIET), seed=0, max_steps=50)
    assert slow.outcome == "timeout" and slow.steps == 50


def test_buildings_block_the_view_of_crossing_traffic() -> None:
    far = World(conditions(spawn_side="left", ado_distance=40.0, ego_distance=40.0), seed=0)
    assert not far.visible
    near = World(conditions(spawn_side="left", ado_distance=9.0, ego_distance=10.0), seed=0)
    assert near.visible
    opposite = World(conditions(spawn_side="opposite", ado_distance=60.0, ego_distance=50.0), seed=0)
    assert opposite.visible


def test_observations_mask_the_ado_out_of_sight_and_add_the_papers_noise() -> None:
    ep = rollout(make_expert("autopilot"), conditions(spawn_side="opposite", ado_distance=60.0), seed=5)
    obs, s = ep.observations, ep.signals
    index = {name: i for i, name in enumerate(OBSERVATION_NAMES)}
    np.testing.assert_array_equal(obs[:, index["ego_x"]], s["ego_x"])
    np.testing.assert_array_equal(obs[:, index["ado_visible"]], s["ado_visible"])
    hidden = s["ado_visible"] == 0.0
    seen = ~hidden
    assert np.all(obs[hidden][:, index["ado_x"] : index["ado_speed"] + 1] == 0.0)
    assert seen.sum() > 100
    error = obs[seen, index["ado_x"]] - s["ado_x"][seen]
    assert abs(error.mean()) < 0.3 and error.std() == pytest.approx(ADO_POSITION_NOISE_STD, rel=0.2)
    assert obs[0, index["maneuver_straight"]] == 1.0 and obs[0, index["maneuver_left"]] == 0.0


def test_sensor_noise_depends_on_the_seed_only() -> None:
    c = conditions(spawn_side="opposite", ado_distance=60.0)
    a = rollout(make_expert("autopilot"), c, seed=1)
    b = rollout(make_expert("autopilot"), c, seed=1, action_noise=0.05)
    other = rollout(make_expert("autopilot"), c, seed=2)
    np.testing.assert_array_equal(a.observations[0], b.observations[0])
    assert not np.array_equal(a.observations[0], other.observations[0])


def test_seeds_are_non_negative_integers() -> None:
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        rollout(make_expert("autopilot"), conditions(), seed=-1)
    with pytest.raises(TypeError):
        rollout(make_expert("autopilot"), conditions(), seed=1.5)  # type: ignore[arg-type]
    assert rollout(make_expert("autopilot"), conditions(), seed=np.int64(3), max_steps=5).seed == 3  # type: ignore[arg-type]
