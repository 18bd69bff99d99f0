"""Parameter spaces: validation, the uniform prior, the unit-cube form, restriction."""

from __future__ import annotations

import numpy as np
import pytest

from sgda_spec.sgda.space import Categorical, Continuous, InvalidConditions, ParameterSpace

SPACE = ParameterSpace(
    (Categorical("side", ("left", "right", "opposite")), Continuous("distance", 10.0, 50.0, "m"))
)


def test_unit_round_trip_and_bins() -> None:
    point = SPACE.to_unit({"side": "right", "distance": 20.0})
    assert point == pytest.approx([0.5, 0.25])
    assert SPACE.from_unit(point) == {"side": "right", "distance": 20.0}
    assert SPACE.from_unit([0.999, 1.0])["side"] == "opposite"
    assert SPACE.from_unit([0.0, 0.0]) == {"side": "left", "distance": 10.0}


def test_prior_is_uniform_over_choices_and_ranges() -> None:
    draws = SPACE.sample(np.random.default_rng(0), 6000)
    sides = [d["side"] for d in draws]
    for choice in ("left", "right", "opposite"):
        assert sides.count(choice) / 6000 == pytest.approx(1 / 3, abs=0.03)
    distances = np.array([d["distance"] for d in draws])
    assert distances.min() >= 10 and distances.max() <= 50
    assert np.mean(distances) == pytest.approx(30.0, abs=0.6)
    assert SPACE.sample(np.random.default_rng(0), 5) == draws[:5]


def test_validate_names_the_field_and_range() -> None:
    with pytest.raises(InvalidConditions, match=r"distance=60 is outside \[10, 50\] m"):
        SPACE.validate({"side": "left", "distance": 60})
    with pytest.raises(InvalidConditions, match="side='up' must be one of"):
        SPACE.validate({"side": "up", "distance": 20})
    with pytest.raises(InvalidConditions, match="missing condition field 'distance'"):
        SPACE.validate({"side": "left"})
    with pytest.raises(InvalidConditions, match="unknown condition field"):
        SPACE.validate({"side": "left", "distance": 20, "speed": 1})
    assert SPACE.validate({"side": "left", "distance": np.int64(20)}) == {"side": "left", "distance": 20.0}


def test_restrict_fixes_a_choice() -> None:
    narrow = SPACE.restrict(side="opposite")
    assert {d["side"] for d in narrow.sample(np.random.default_rng(1), 50)} == {"opposite"}
    with pytest.raises(InvalidConditions, match="cannot fix"):
        SPACE.restrict(distance=3.0)
    with pytest.raises(InvalidConditions, match="unknown condition field"):
        SPACE.restrict(colour="red")
