"""The intersection's environment conditions: a typed, immutable value and its parameter space."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Literal, cast

from sgda_spec.sgda.space import Categorical, Continuous, InvalidConditions, ParameterSpace

Side = Literal["opposite", "left", "right"]
Maneuver = Literal["straight", "left", "right"]

CONDITION_SPACE = ParameterSpace(
    (
        Categorical("spawn_side", ("opposite", "left", "right")),
        Continuous("ado_distance", 8.0, 60.0, "m"),
        Categorical("ado_maneuver", ("left", "straight", "right")),
        # The two speed ranges meet at 8 m/s, so every point of the space has min <= max.
        Continuous("ado_min_speed", 2.0, 8.0, "m/s"),
        Continuous("ado_max_speed", 8.0, 16.0, "m/s"),
        Continuous("ego_distance", 10.0, 50.0, "m"),
        Categorical("ego_maneuver", ("straight", "left", "right")),
    )
)
"""The uniform prior over the intersection. Distances are from a car's centre to the edge of the
intersection's box; the ado starts at its minimum speed and accelerates to its maximum."""


@dataclass(frozen=True, slots=True)
class Conditions:
    """One assignment of the environment conditions, checked against CONDITION_SPACE on construction.

    spawn_side is relative to the ego: 'opposite' comes from the north, 'left' from the west, 'right'
    from the east; the ego always approaches from the south.
    """

    spawn_side: Side
    ado_distance: float
    ado_maneuver: Maneuver
    ado_min_speed: float
    ado_max_speed: float
    ego_distance: float
    ego_maneuver: Maneuver

    def __post_init__(self) -> None:
        checked = CONDITION_SPACE.validate({name: getattr(self, name) for name in CONDITION_SPACE.names})
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> Conditions:
        """Builds conditions from a mapping of field name to value (e.g. a sampler's point decoded
        with CONDITION_SPACE.from_unit); raises InvalidConditions naming a bad field and its range."""
        checked = CONDITION_SPACE.validate(values)
        return cls(**cast(dict[str, object], checked))  # type: ignore[arg-type]

    def as_dict(self) -> dict[str, float | str]:
        return cast(dict[str, float | str], asdict(self))


__all__ = ["CONDITION_SPACE", "Conditions", "InvalidConditions", "Maneuver", "Side"]
