"""Specification-guided data aggregation (SGDA): the loop, its samplers and learner, the baselines and
the metrics, for any simulator that offers a parameter space and ``rollout``.

    from sgda_spec.sgda import ExperimentConfig, Problem, run_experiment
    problem = Problem(environment=make_my_env, specification=load_my_spec, description={"env": "mine"})
    results = run_experiment(problem, ExperimentConfig(seeds=(0, 1, 2)), "runs/mine")

Names are imported on first use, so ``sgda_spec.sgda.space`` (which simulators import for their
condition spaces) does not pull in torch or optuna.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .environment import BatchEnvironment, Conditions, Driver, Environment, Expert, Policy, Trajectory
    from .learner import BCConfig, BCPolicy, train_bc
    from .loop import METHODS, ConfigError, ExperimentConfig, Problem
    from .metrics import OutcomeMatching, confusion_matrix, dtw_distance, l1_loss, outcome_matching
    from .runner import JobFailed, run_experiment
    from .sampling import SamplingConfig
    from .space import Categorical, Continuous, InvalidConditions, ParameterSpace

_WHERE = {
    "BatchEnvironment": "environment",
    "Conditions": "environment",
    "Driver": "environment",
    "Environment": "environment",
    "Expert": "environment",
    "Policy": "environment",
    "Trajectory": "environment",
    "BCConfig": "learner",
    "BCPolicy": "learner",
    "train_bc": "learner",
    "METHODS": "loop",
    "ConfigError": "loop",
    "ExperimentConfig": "loop",
    "Problem": "loop",
    "OutcomeMatching": "metrics",
    "confusion_matrix": "metrics",
    "dtw_distance": "metrics",
    "l1_loss": "metrics",
    "outcome_matching": "metrics",
    "JobFailed": "runner",
    "run_experiment": "runner",
    "SamplingConfig": "sampling",
    "Categorical": "space",
    "Continuous": "space",
    "InvalidConditions": "space",
    "ParameterSpace": "space",
}

__all__ = [
    "METHODS",
    "BCConfig",
    "BCPolicy",
    "BatchEnvironment",
    "Categorical",
    "Conditions",
    "ConfigError",
    "Continuous",
    "Driver",
    "Environment",
    "ExperimentConfig",
    "Expert",
    "InvalidConditions",
    "JobFailed",
    "OutcomeMatching",
    "ParameterSpace",
    "Policy",
    "Problem",
    "SamplingConfig",
    "Trajectory",
    "confusion_matrix",
    "dtw_distance",
    "l1_loss",
    "outcome_matching",
    "run_experiment",
    "train_bc",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
