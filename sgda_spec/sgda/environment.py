"""The environment protocol the SGDA loop drives and the trajectory it gets back.

Any simulator plugs in by offering a parameter space (whose uniform prior the loop samples) and a
``rollout(driver, conditions, seed) -> Trajectory``; the loop never looks inside it. The driver is
either a learned :class:`Policy` (observations in, actions out) or one of the two :class:`Expert`
roles, so the environment owns its expert and the loop can count every expert query.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .space import ParameterSpace, Value

Conditions = Mapping[str, Value]


class Policy(Protocol):
    """A learned controller acting on a batch: observations (B, obs_dim) -> actions (B, act_dim)."""

    def __call__(self, observations: np.ndarray) -> np.ndarray: ...


class Expert(enum.Enum):
    """The two ways the loop asks the environment's expert to drive.

    ``DEMONSTRATION`` is a training demonstration: the environment may perturb the executed actions
    (DART-style noise injection, so the data set holds recovery examples) while it records the expert's
    clean action as the label. ``REFERENCE`` is the unperturbed expert whose outcomes and paths the
    learner is measured against. Environments without perturbations treat both alike.
    """

    DEMONSTRATION = "demonstration"
    REFERENCE = "reference"


Driver = Policy | Expert


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode as the loop needs it.

    Fields (T samples):
        signals: name -> (T,) array, what the specification reads (may include ``"time"``).
        observations: (T, obs_dim) what a learned policy sees at each step.
        actions: (T, act_dim) the action label at each step: the expert's clean action in expert
            episodes, the executed action otherwise.
        path: (T, d) positions, compared between expert and learner by dynamic time warping.
    """

    signals: Mapping[str, np.ndarray]
    observations: np.ndarray
    actions: np.ndarray
    path: np.ndarray

    def __post_init__(self) -> None:
        length = self.observations.shape[0] if self.observations.ndim == 2 else -1
        if length < 1:
            raise ValueError(
                f"observations must have shape (T, obs_dim) with T >= 1, got {self.observations.shape}"
            )
        if self.actions.ndim != 2 or self.actions.shape[0] != length:
            raise ValueError(f"actions must have shape ({length}, act_dim), got {self.actions.shape}")
        if self.path.ndim != 2 or self.path.shape[0] != length:
            raise ValueError(f"path must have shape ({length}, d), got {self.path.shape}")
        for name, values in self.signals.items():
            if np.shape(values) != (length,):
                raise ValueError(f"signal {name!r} must have shape ({length},), got {np.shape(values)}")

    @property
    def length(self) -> int:
        return int(self.observations.shape[0])


@runtime_checkable
class Environment(Protocol):
    """What the SGDA loop needs from a simulator."""

    @property
    def space(self) -> ParameterSpace:
        """The environment conditions; the loop samples its uniform prior."""
        ...

    def rollout(self, driver: Driver, conditions: Conditions, seed: int) -> Trajectory:
        """One episode under ``conditions``; the same arguments must give the same trajectory."""
        ...


@runtime_checkable
class BatchEnvironment(Environment, Protocol):
    """An environment that can also run many episodes at once (e.g. lock-step with a batched policy).
    Every episode must equal the one ``rollout`` gives for the same conditions and seed."""

    def rollout_batch(
        self, driver: Driver, conditions: Sequence[Conditions], seeds: Sequence[int]
    ) -> list[Trajectory]: ...


def rollouts(
    environment: Environment, driver: Driver, conditions: Sequence[Conditions], seeds: Sequence[int]
) -> list[Trajectory]:
    """Episodes for many conditions, batched when the environment can batch."""
    if len(conditions) != len(seeds):
        raise ValueError(f"got {len(conditions)} conditions but {len(seeds)} seeds")
    if not conditions:
        return []
    if isinstance(environment, BatchEnvironment):
        episodes = list(environment.rollout_batch(driver, conditions, seeds))
        if len(episodes) != len(conditions):
            raise ValueError(
                f"rollout_batch returned {len(episodes)} episodes for {len(conditions)} conditions"
            )
        return episodes
    return [environment.rollout(driver, c, s) for c, s in zip(conditions, seeds, strict=True)]
