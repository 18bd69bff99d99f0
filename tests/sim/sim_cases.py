"""Shared helpers for the simulator's tests: conditions, the spec's cells, episode comparison."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

import sim
from sim import CONDITION_SPACE, Conditions, Episode

SPEC = Path(__file__).resolve().parents[2] / "specs" / "intersection.spec"

BASE = {
    "spawn_side": "left",
    "ado_distance": 30.0,
    "ado_maneuver": "straight",
    "ado_min_speed": 5.0,
    "ado_max_speed": 10.0,
    "ego_distance": 25.0,
    "ego_maneuver": "straight",
}
QUIET = {
    **BASE,
    "ado_maneuver": "right",
    "ado_distance": 60.0,
    "ado_min_speed": 2.0,
    "ado_max_speed": 8.0,
    "ego_distance": 10.0,
}
"""An ado that turns away far from the ego: nothing to react to."""


def conditions(**overrides: Any) -> Conditions:
    return Conditions.from_mapping({**BASE, **overrides})


def prior(n: int, seed: int) -> tuple[list[Conditions], list[int]]:
    rng = np.random.default_rng(seed)
    drawn = [Conditions.from_mapping(v) for v in CONDITION_SPACE.sample(rng, n)]
    return drawn, rng.integers(0, 2**31 - 1, size=n).tolist()


@functools.cache
def _spec() -> Any:
    import sgda_spec

    return sgda_spec.load_spec(SPEC)


def cells(episodes: list[Episode]) -> list[int]:
    """Each episode's cell of specs/intersection.spec (bit i set iff property i holds)."""
    return [int(c) for c in _spec().evaluate([e.signals for e in episodes]).cells]


def arrays(episode: Episode) -> dict[str, bytes]:
    """Every array of an episode as bytes, for bit-for-bit comparison."""
    out = {f"signal {k}": np.ascontiguousarray(v).tobytes() for k, v in episode.signals.items()}
    out.update(
        observations=episode.observations.tobytes(),
        actions=episode.actions.tobytes(),
        labels=episode.labels.tobytes(),
    )
    return out


def assert_identical(a: Episode, b: Episode) -> None:
    assert (a.conditions, a.expert, a.seed, a.outcome) == (b.conditions, b.expert, b.seed, b.outcome)
    assert a.steps == b.steps
    assert arrays(a) == arrays(b)


class MLPPolicy:
    """A float64 batch policy: a fixed random 2-layer MLP, row-wise deterministic up to BLAS rounding."""

    def __init__(self, seed: int = 0, hidden: int = 64) -> None:
        rng = np.random.default_rng(seed)
        self.w1 = rng.normal(0.0, 0.3, (sim.OBS_DIM, hidden))
        self.w2 = rng.normal(0.0, 0.3, (hidden, 3))
        self.scale = np.array([0.02, 0.02, 0.1, 0.1, 1, 1, 0.1, 0.1, 1, 0.02, 0.02, 0.1, 1, 1, 1])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        z = np.tanh((obs * self.scale) @ self.w1) @ self.w2
        pedal = np.tanh(z[:, 0] + 0.3)
        return np.stack([np.maximum(pedal, 0.0), np.maximum(-pedal, 0.0), 0.2 * np.tanh(z[:, 2])], axis=1)
