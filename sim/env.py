"""A Gymnasium environment around the intersection, for Gymnasium and imitation users.

reset(seed=s, options={"conditions": c}) followed by steps of the same actions reproduces
rollout(..., conditions=c, seed=s) exactly: observation k of the environment is row k of the episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sim.conditions import CONDITION_SPACE, Conditions
from sim.render import draw_frame
from sim.world import MAX_STEPS, OBS_DIM, OBSERVATION_BOUNDS, World

COLLISION_PENALTY = 50.0
"""Reward: metres of progress along the ego's path each step, minus this on a collision or leaving
the road. Imitation does not need it; it is there so that the environment is a complete one."""


class IntersectionEnv(gym.Env[np.ndarray, np.ndarray]):
    """The four-way intersection. Actions are [throttle, brake, steer] in [0, 1] x [0, 1] x [-1, 1];
    observations are OBSERVATION_NAMES (float64). An episode terminates at the goal, on a collision or
    off the road, and is truncated after `max_steps` observations (the rollout's timeout).

    Without options["conditions"], reset draws conditions from the uniform prior with `np_random`.
    """

    metadata = {  # noqa: RUF012 (gymnasium declares it an instance attribute)
        "render_modes": ["rgb_array"],
        "render_fps": 20,
    }

    def __init__(self, *, render_mode: str | None = None, max_steps: int = MAX_STEPS) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        self.render_mode = render_mode
        self.max_steps = max_steps
        bounds = np.array(list(OBSERVATION_BOUNDS.values()))
        self.observation_space = gym.spaces.Box(low=bounds[:, 0], high=bounds[:, 1], dtype=np.float64)
        self.action_space = gym.spaces.Box(
            low=np.array([0.0, 0.0, -1.0]), high=np.array([1.0, 1.0, 1.0]), dtype=np.float64
        )
        self._world: World | None = None
        self._trail: list[tuple[float, float, float, float]] = []

    @property
    def world(self) -> World:
        if self._world is None:
            raise RuntimeError("call reset() before using the environment")
        return self._world

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - {"conditions"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: ['conditions']")
        raw = options.get("conditions")
        if raw is None:
            conditions = Conditions.from_mapping(CONDITION_SPACE.sample(self.np_random, 1)[0])
        elif isinstance(raw, Conditions):
            conditions = raw
        elif isinstance(raw, Mapping):
            conditions = Conditions.from_mapping(raw)
        else:
            raise TypeError(
                f"options['conditions'] must be Conditions or a mapping, got {type(raw).__name__}"
            )
        world_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self._world = World(conditions, seed=world_seed, max_steps=self.max_steps)
        self._trail = [self._pose()]
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        world = self.world
        if self._over():
            raise RuntimeError("the episode is over; call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 3 finite numbers [throttle, brake, steer], got {action!r}")
        s_before = world.s
        throttle, brake, steer = a.tolist()
        world.step(throttle, brake, steer)
        self._trail.append(self._pose())
        terminated = world.outcome is not None
        truncated = not terminated and world.step_index >= self.max_steps - 1
        reward = world.s - s_before
        if world.outcome in ("collision", "offroad"):
            reward -= COLLISION_PENALTY
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return np.asarray(draw_frame(self.world, self._trail))

    def _over(self) -> bool:
        return self.world.outcome is not None or self.world.step_index >= self.max_steps - 1

    def _pose(self) -> tuple[float, float, float, float]:
        world = self.world
        return world.x, world.y, world.ado_x, world.ado_y

    def _observation(self) -> np.ndarray:
        obs = np.empty(OBS_DIM)
        self.world.observe(obs)
        return obs

    def _info(self) -> dict[str, Any]:
        world = self.world
        return {
            "conditions": world.conditions,
            "time": world.time,
            "gap": world.gap,
            "ado_visible": world.visible,
            "outcome": "timeout" if world.outcome is None and self._over() else world.outcome,
        }
