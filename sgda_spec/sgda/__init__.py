"""Specification-guided data aggregation (SGDA): the loop, its samplers and learner, the baselines and
the metrics, for any simulator that offers a parameter space and ``rollout``.

    from sgda_spec.sgda import ExperimentConfig, Problem, run_experiment
    problem = Problem(environment=make_my_env, specification=load_my_spec, description={"env": "mine"})
    results = run_experiment(problem, ExperimentConfig(seeds=(0, 1, 2)), "runs/mine")
    print(results)                                   # the overall table; results.methods[...] in detail

A Gymnasium env with an expert policy is a problem without any plugin code:
``GymnasiumProblem(env="Pendulum-v1", expert=..., space=..., spec=..., signals=...).problem()``
(docs/gymnasium-sgda.md). ``Problem.learner`` swaps the behaviour-cloning ``Learner``.

Methods, guided samplers and problems are registered objects (``METHODS``, ``SAMPLERS``, ``PROBLEMS``;
entry point groups ``sgda_spec.methods``, ``sgda_spec.samplers``, ``sgda_spec.problems``).

Names are imported on first use, so ``sgda_spec.sgda.space`` (which simulators import for their
condition spaces) does not pull in torch or optuna.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .config import ConfigError, ExperimentConfig, Problem
    from .environment import BatchEnvironment, Conditions, Driver, Environment, Expert, Policy, Trajectory
    from .errors import SgdaError
    from .executors import Executor, ExecutorError, LocalExecutor, RayExecutor
    from .gym_problem import GymnasiumProblem
    from .learner import BCConfig, BCPolicy, LearnedPolicy, Learner, MLPLearner, train_bc
    from .methods import METHODS, PAPER_METHODS, Choice, Method, PoolMethod, Previous, Round
    from .metrics import OutcomeMatching, confusion_matrix, dtw_distance, l1_loss, outcome_matching
    from .outcomes import spec_from_text
    from .problems import PROBLEMS, ProblemPlugin, Profile
    from .progress import CallbackReporter, JobReporter, RunReporter
    from .registry import PluginError, Registry
    from .results import Evaluation, MethodResults, Results, RoundComposition, RoundState, SeedResult, Stats
    from .runner import JobError, JobFailed, run_experiment
    from .samplers import SAMPLERS, GuidedSampler, SamplerFactory
    from .sampling import Pool, SamplingConfig
    from .sb3 import SB3Learner
    from .space import Categorical, Continuous, InvalidConditions, ParameterSpace

_WHERE = {
    "BatchEnvironment": "environment",
    "Conditions": "environment",
    "Driver": "environment",
    "Environment": "environment",
    "Expert": "environment",
    "Policy": "environment",
    "Trajectory": "environment",
    "GymnasiumProblem": "gym_problem",
    "BCConfig": "learner",
    "BCPolicy": "learner",
    "LearnedPolicy": "learner",
    "Learner": "learner",
    "MLPLearner": "learner",
    "train_bc": "learner",
    "spec_from_text": "outcomes",
    "ConfigError": "config",
    "SgdaError": "errors",
    "ExperimentConfig": "config",
    "Problem": "config",
    "METHODS": "methods",
    "PAPER_METHODS": "methods",
    "Choice": "methods",
    "Method": "methods",
    "PoolMethod": "methods",
    "Previous": "methods",
    "Round": "methods",
    "PROBLEMS": "problems",
    "ProblemPlugin": "problems",
    "Profile": "problems",
    "CallbackReporter": "progress",
    "JobReporter": "progress",
    "RunReporter": "progress",
    "PluginError": "registry",
    "Registry": "registry",
    "Evaluation": "results",
    "MethodResults": "results",
    "Results": "results",
    "RoundComposition": "results",
    "RoundState": "results",
    "SeedResult": "results",
    "Stats": "results",
    "SB3Learner": "sb3",
    "SAMPLERS": "samplers",
    "GuidedSampler": "samplers",
    "SamplerFactory": "samplers",
    "Pool": "sampling",
    "OutcomeMatching": "metrics",
    "confusion_matrix": "metrics",
    "dtw_distance": "metrics",
    "l1_loss": "metrics",
    "outcome_matching": "metrics",
    "JobError": "runner",
    "JobFailed": "runner",
    "run_experiment": "runner",
    "SamplingConfig": "sampling",
    "Categorical": "space",
    "Continuous": "space",
    "InvalidConditions": "space",
    "ParameterSpace": "space",
    "Executor": "executors",
    "ExecutorError": "executors",
    "LocalExecutor": "executors",
    "RayExecutor": "executors",
}

__all__ = [
    "METHODS",
    "PAPER_METHODS",
    "PROBLEMS",
    "SAMPLERS",
    "BCConfig",
    "BCPolicy",
    "BatchEnvironment",
    "CallbackReporter",
    "Categorical",
    "Choice",
    "Conditions",
    "ConfigError",
    "Continuous",
    "Driver",
    "Environment",
    "Evaluation",
    "Executor",
    "ExecutorError",
    "ExperimentConfig",
    "Expert",
    "GuidedSampler",
    "GymnasiumProblem",
    "InvalidConditions",
    "JobError",
    "JobFailed",
    "JobReporter",
    "LearnedPolicy",
    "Learner",
    "LocalExecutor",
    "MLPLearner",
    "Method",
    "MethodResults",
    "OutcomeMatching",
    "ParameterSpace",
    "PluginError",
    "Policy",
    "Pool",
    "PoolMethod",
    "Previous",
    "Problem",
    "ProblemPlugin",
    "Profile",
    "RayExecutor",
    "Registry",
    "Results",
    "Round",
    "RoundComposition",
    "RoundState",
    "RunReporter",
    "SB3Learner",
    "SamplerFactory",
    "SamplingConfig",
    "SeedResult",
    "SgdaError",
    "Stats",
    "Trajectory",
    "confusion_matrix",
    "dtw_distance",
    "l1_loss",
    "outcome_matching",
    "run_experiment",
    "spec_from_text",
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
