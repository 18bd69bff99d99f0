from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sim_cases import BASE

from sgda_spec.sgda.space import InvalidConditions
from sim import CONDITION_SPACE, Conditions


def test_the_space_declares_every_field_in_order() -> None:
    assert CONDITION_SPACE.names == tuple(f.name for f in dataclasses.fields(Conditions))
    assert CONDITION_SPACE.names == (
        "spawn_side",
        "ado_distance",
        "ado_maneuver",
        "ado_min_speed",
        "ado_max_speed",
        "ego_distance",
        "ego_maneuver",
    )


def test_mapping_round_trip_and_canonical_types() -> None:
    c = Conditions.from_mapping({**BASE, "ado_distance": 30, "ego_distance": np.float32(25.0)})
    assert c.ado_distance == 30.0 and isinstance(c.ado_distance, float)
    assert isinstance(c.ego_distance, float)
    assert Conditions.from_mapping(c.as_dict()) == c
    assert c.as_dict() == {**BASE, "ado_distance": 30.0}


@given(st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_every_point_of_the_cube_is_valid_with_min_below_max(point: list[float]) -> None:
    c = Conditions.from_mapping(CONDITION_SPACE.from_unit(point))
    assert c.ado_min_speed <= c.ado_max_speed
    continuous = [1, 3, 4, 5]
    np.testing.assert_allclose(
        CONDITION_SPACE.to_unit(c.as_dict())[continuous], np.array(point)[continuous], atol=1e-12
    )


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"ado_distance": 100.0}, ["ado_distance=100", "[8, 60] m"]),
        ({"ado_max_speed": 5.0}, ["ado_max_speed=5", "[8, 16] m/s"]),
        ({"ego_maneuver": "u-turn"}, ["ego_maneuver='u-turn'", "'straight', 'left', 'right'"]),
        ({"spawn_side": "behind"}, ["spawn_side", "'opposite', 'left', 'right'"]),
        ({"ego_distance": "far"}, ["ego_distance='far'", "must be a number"]),
        ({"weather": "rain"}, ["unknown", "weather"]),
    ],
)
def test_invalid_conditions_name_the_field_and_its_range(change: dict[str, object], words: list[str]) -> None:
    with pytest.raises(InvalidConditions) as error:
        Conditions.from_mapping({**BASE, **change})
    for word in words:
        assert word in str(error.value)


def test_missing_field_and_direct_construction_are_checked() -> None:
    with pytest.raises(InvalidConditions, match="missing condition field 'ego_maneuver'"):
        Conditions.from_mapping({k: v for k, v in BASE.items() if k != "ego_maneuver"})
    with pytest.raises(InvalidConditions, match=r"ado_min_speed=9 is outside \[2, 8\]"):
        Conditions(**{**BASE, "ado_min_speed": 9.0})  # type: ignore[arg-type]


def test_conditions_are_frozen_and_hashable() -> None:
    c = Conditions.from_mapping(BASE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.ado_distance = 10.0  # type: ignore[misc]
    assert len({c, Conditions.from_mapping(dict(BASE))}) == 1


def test_prior_samples_and_restriction() -> None:
    rng = np.random.default_rng(0)
    drawn = [Conditions.from_mapping(v) for v in CONDITION_SPACE.sample(rng, 300)]
    assert {c.spawn_side for c in drawn} == {"opposite", "left", "right"}
    assert {c.ego_maneuver for c in drawn} == {"straight", "left", "right"}
    left = CONDITION_SPACE.restrict(ego_maneuver="left").sample(rng, 50)
    assert {v["ego_maneuver"] for v in left} == {"left"}
