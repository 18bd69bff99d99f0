"""The paper's four-way intersection in pymunk: conditions, two expert drivers, a Gymnasium
environment, rollouts (one at a time or lock-step batches) and their episode files."""

from sim.conditions import CONDITION_SPACE, Conditions
from sim.env import IntersectionEnv
from sim.experts import EXPERT_NAMES, Expert, make_expert
from sim.rollout import ACTION_NAMES, SIGNAL_NAMES, Episode, rollout, rollout_batch
from sim.world import DT, MAX_STEPS, OBS_DIM, OBSERVATION_NAMES

__all__ = [
    "ACTION_NAMES",
    "CONDITION_SPACE",
    "DT",
    "EXPERT_NAMES",
    "MAX_STEPS",
    "OBSERVATION_NAMES",
    "OBS_DIM",
    "SIGNAL_NAMES",
    "Conditions",
    "Episode",
    "Expert",
    "IntersectionEnv",
    "make_expert",
    "rollout",
    "rollout_batch",
]
