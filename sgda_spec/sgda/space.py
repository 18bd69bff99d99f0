"""Environment-condition parameter spaces: continuous ranges and categorical choices, a uniform prior,
and the unit-cube form that samplers and distances work on."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import SgdaError

Value = float | str


class InvalidConditions(SgdaError):
    """A condition value outside its declared range, an unknown field or a missing one."""


@dataclass(frozen=True, slots=True)
class Continuous:
    name: str
    low: float
    high: float
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(
                f"parameter {self.name!r}: need finite low < high, got [{self.low}, {self.high}]"
            )

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.low:g}, {self.high:g}]{unit}"


@dataclass(frozen=True, slots=True)
class Categorical:
    name: str
    choices: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.choices or len(set(self.choices)) != len(self.choices):
            raise ValueError(f"parameter {self.name!r}: need distinct choices, got {self.choices}")

    def describe(self) -> str:
        return "one of " + ", ".join(repr(c) for c in self.choices)


Parameter = Continuous | Categorical


@dataclass(frozen=True, slots=True)
class ParameterSpace:
    """An ordered set of parameters. The prior is uniform over every range and every choice.

    The unit form maps a condition to a point of [0, 1]^d: a continuous value linearly, a categorical
    choice i of k to the centre of its bin, (i + 0.5) / k. A uniform point of the cube therefore decodes
    to a draw from the prior, which is what lets samplers that know nothing of categories (cross-entropy,
    distance bonuses) work on mixed spaces.
    """

    parameters: tuple[Parameter, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in {names}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def dim(self) -> int:
        return len(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for parameter in self.parameters:
            if parameter.name == name:
                return parameter
        raise KeyError(name)

    def validate(self, values: Mapping[str, object]) -> dict[str, Value]:
        """Checks a complete assignment and returns it with canonical types (float or str)."""
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise InvalidConditions(f"unknown condition field(s) {unknown}; known: {list(self.names)}")
        checked: dict[str, Value] = {}
        for parameter in self.parameters:
            if parameter.name not in values:
                raise InvalidConditions(
                    f"missing condition field {parameter.name!r} ({parameter.describe()})"
                )
            raw = values[parameter.name]
            if isinstance(parameter, Continuous):
                if isinstance(raw, bool) or not isinstance(raw, int | float | np.floating | np.integer):
                    raise InvalidConditions(
                        f"condition {parameter.name}={raw!r} must be a number in {parameter.describe()}"
                    )
                number = float(raw)
                if not (parameter.low <= number <= parameter.high):
                    raise InvalidConditions(
                        f"condition {parameter.name}={number:g} is outside {parameter.describe()}"
                    )
                checked[parameter.name] = number
            else:
                if raw not in parameter.choices:
                    raise InvalidConditions(
                        f"condition {parameter.name}={raw!r} must be {parameter.describe()}"
                    )
                checked[parameter.name] = str(raw)
        return checked

    def sample(self, rng: np.random.Generator, n: int) -> list[dict[str, Value]]:
        """n draws from the uniform prior."""
        return [self.from_unit(u) for u in rng.random((n, self.dim))]

    def to_unit(self, values: Mapping[str, object]) -> np.ndarray:
        checked = self.validate(values)
        point = np.empty(self.dim)
        for i, parameter in enumerate(self.parameters):
            value = checked[parameter.name]
            if isinstance(parameter, Continuous):
                point[i] = (float(value) - parameter.low) / (parameter.high - parameter.low)
            else:
                point[i] = (parameter.choices.index(str(value)) + 0.5) / len(parameter.choices)
        return point

    def from_unit(self, point: Sequence[float] | np.ndarray) -> dict[str, Value]:
        u = np.clip(np.asarray(point, dtype=float), 0.0, 1.0)
        if u.shape != (self.dim,):
            raise ValueError(f"expected a point of shape ({self.dim},), got {u.shape}")
        values: dict[str, Value] = {}
        for x, parameter in zip(u, self.parameters, strict=True):
            if isinstance(parameter, Continuous):
                values[parameter.name] = float(parameter.low + x * (parameter.high - parameter.low))
            else:
                k = len(parameter.choices)
                values[parameter.name] = parameter.choices[min(int(x * k), k - 1)]
        return values

    def restrict(self, **fixed: Value) -> ParameterSpace:
        """The same space with some categorical parameters narrowed to one choice (e.g. the maneuver an
        experiment studies), so samplers never propose the others."""
        parameters: list[Parameter] = []
        for parameter in self.parameters:
            if parameter.name in fixed:
                value = fixed[parameter.name]
                if not isinstance(parameter, Categorical) or value not in parameter.choices:
                    raise InvalidConditions(
                        f"cannot fix {parameter.name}={value!r}: must be {parameter.describe()}"
                    )
                parameters.append(Categorical(parameter.name, (str(value),)))
            else:
                parameters.append(parameter)
        unknown = sorted(set(fixed) - set(self.names))
        if unknown:
            raise InvalidConditions(f"unknown condition field(s) {unknown}; known: {list(self.names)}")
        return ParameterSpace(tuple(parameters))
