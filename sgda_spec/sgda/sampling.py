"""The sampling step of every method: a pool of k conditions, each with the current learner's episode.

The first part of the pool is drawn from the uniform prior (it seeds the guided samplers and is the same
for every method in a round); the rest is guided: EC-Sampling (Algorithm 2) picks a target cell by UCB
for every sample, the single-specification baseline falsifies the conjunction of all properties with
Bayesian optimisation, the individual-property baseline splits its budget over the properties and
falsifies G(p) for each by adaptive cross-entropy importance sampling.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ._seeds import episode_seeds
from .environment import Conditions, Environment, Policy, rollouts
from .outcomes import Specification, classify
from .samplers import (
    FEASIBILITY_PRIOR_MAX,
    SAMPLERS,
    BayesianSampler,
    CrossEntropySampler,
    GuidedSampler,
    Sample,
    SamplingConfig,
    Target,
    prior_log_density,
)
from .space import Value

# SamplingConfig and its FEASIBILITY_PRIOR_MAX live in samplers (whose factories take the config) and
# stay importable from here, the module of the sampling step they configure.
__all__ = [
    "FEASIBILITY_PRIOR_MAX",
    "LearnerProbe",
    "Pool",
    "SamplingConfig",
    "cell_values",
    "ec_sampling",
    "falsification_sampling",
    "feasibility",
    "importance_sampling",
    "prior_pool",
    "ucb_choice",
]


def feasibility(hits: np.ndarray, attempts: np.ndarray, *, prior: float) -> np.ndarray:
    """The estimated chance that aiming at each cell lands in it: (h_j + s) / (N_j + s).

    h_j counts the guided samples aimed at cell j whose learner episode landed in j, N_j those aimed
    at j, and s = ``prior`` > 0 is the prior's strength: the posterior mean of the hit rate when the
    prior holds s hits and no misses (a cell is presumed reachable until aiming at it fails). It
    grows with the hits, falls with the misses, is 1 for a cell never aimed at or never missed, and
    s / (N_j + s) for a cell never hit (halved after s misses, a tenth after 9 s). With s = inf it is
    1 everywhere: the paper's EC-Sampling.
    """
    h = np.asarray(hits, dtype=float)
    n = np.asarray(attempts, dtype=float)
    if h.shape != n.shape or np.any(h < 0) or np.any(h > n):
        raise ValueError("hits must be between 0 and the attempts, in the same shape")
    if not prior > 0:
        raise ValueError(f"the prior strength must be > 0, got {prior}")
    if math.isinf(prior):
        return np.ones_like(n)
    estimate: np.ndarray = (h + prior) / (n + prior)
    return estimate


def cell_values(counts: np.ndarray, weights: np.ndarray, feasible: np.ndarray | None = None) -> np.ndarray:
    """Q_j = w_j * (max_phi |phi| - |phi_j|): how far each cell lags the fullest one, weighted; times
    ``feasible`` (see :func:`feasibility`) when given, so that cells aiming never reaches fade."""
    c = np.asarray(counts, dtype=float)
    values: np.ndarray = np.asarray(weights, dtype=float) * (c.max() - c)
    if feasible is not None:
        values = values * np.asarray(feasible, dtype=float)
    return values


def ucb_choice(
    counts: np.ndarray,
    attempts: np.ndarray,
    weights: np.ndarray,
    *,
    c: float,
    feasible: np.ndarray | None = None,
) -> int:
    """The next target cell: argmax_j Q_j / max Q + c * sqrt(ln t / N_j), t = sum N.

    Cells never attempted come first (the one with the largest Q among them, then the lowest index);
    dividing Q by its maximum keeps it in [0, 1] so the constant c has the same meaning whatever the
    counts and weights. ``feasible`` multiplies Q (feasibility-aware EC-Sampling).
    """
    q = cell_values(counts, weights, feasible)
    n = np.asarray(attempts, dtype=float)
    if q.shape != n.shape:
        raise ValueError(f"counts and attempts differ in shape: {q.shape} vs {n.shape}")
    top = float(q.max())
    normalised = q / top if top > 0 else np.zeros_like(q)
    untried = np.flatnonzero(n == 0)
    if untried.size:
        return int(untried[np.argmax(normalised[untried])])
    score = normalised + c * np.sqrt(math.log(n.sum()) / n)
    return int(np.argmax(score))


class LearnerProbe:
    """Runs the learner under proposed conditions and turns its episodes into samples."""

    def __init__(
        self,
        environment: Environment,
        policy: Policy,
        spec: Specification,
        *,
        bonus_points: int,
        bonus_time_scale: float,
    ) -> None:
        self.environment = environment
        self.policy = policy
        self.spec = spec
        self.bonus_points = bonus_points
        self.bonus_time_scale = bonus_time_scale
        self.rollout_seconds = 0.0

    def run(
        self,
        conditions: Sequence[Conditions],
        seeds: Sequence[int],
        log_densities: Sequence[float],
        origins: Sequence[str],
    ) -> list[Sample]:
        start = time.perf_counter()
        episodes = rollouts(self.environment, self.policy, conditions, seeds)
        self.rollout_seconds += time.perf_counter() - start
        outcomes = classify(self.spec, episodes)
        samples = []
        for i, episode in enumerate(episodes):
            clock = np.asarray(episode.signals.get("time", np.arange(episode.length)), dtype=float)
            timed = np.concatenate([episode.path, self.bonus_time_scale * (clock - clock[0])[:, None]], 1)
            stride = max(1, math.ceil(episode.length / self.bonus_points))
            path = timed[::stride]
            if (episode.length - 1) % stride:
                path = np.concatenate([path, timed[-1:]])
            samples.append(
                Sample(
                    conditions=dict(conditions[i]),
                    seed=int(seeds[i]),
                    cell=int(outcomes.cells[i]),
                    robustness=outcomes.robustness[i],
                    always=outcomes.always[i],
                    cell_robustness=outcomes.cell_robustness[i],
                    path=np.ascontiguousarray(path, dtype=np.float64),
                    log_density=float(log_densities[i]),
                    origin=origins[i],
                )
            )
        return samples


def prior_pool(
    probe: LearnerProbe, conditions: Sequence[dict[str, Value]], seeds: Sequence[int]
) -> list[Sample]:
    """The seeding part of a pool: prior draws given by the caller (shared between methods)."""
    log_prior = prior_log_density(probe.environment.space)
    return probe.run(conditions, seeds, [log_prior] * len(conditions), ["prior"] * len(conditions))


@dataclass(frozen=True)
class Pool:
    """A method's sampling step: the samples in order and, for guided samples, the target each aimed at."""

    samples: list[Sample]
    attempts: dict[str, int]
    sampler_seconds: float
    rollout_seconds: float


def _guided(
    probe: LearnerProbe,
    seeded: list[Sample],
    n: int,
    rng: np.random.Generator,
    next_batch: Callable[[list[Sample], int], tuple[Target, int]],
    sampler: GuidedSampler,
) -> Pool:
    samples = list(seeded)
    attempts: dict[str, int] = {}
    sampler_seconds = 0.0
    before = probe.rollout_seconds
    done = 0
    while done < n:
        target, size = next_batch(samples, done)
        size = min(size, n - done)
        start = time.perf_counter()
        proposals = sampler.propose(target, samples, size)
        sampler_seconds += time.perf_counter() - start
        attempts[target.key] = attempts.get(target.key, 0) + size
        samples.extend(
            probe.run(
                [p.conditions for p in proposals],
                episode_seeds(rng, size),
                [p.log_density for p in proposals],
                [p.origin for p in proposals],
            )
        )
        done += size
    return Pool(samples, attempts, sampler_seconds, probe.rollout_seconds - before)


def ec_sampling(
    probe: LearnerProbe,
    seeded: list[Sample],
    n: int,
    *,
    cell_weights: np.ndarray,
    config: SamplingConfig,
    rng: np.random.Generator,
    seed: int,
    feasibility_prior: float | None = None,
) -> Pool:
    """Algorithm 2 after the seeding samples: n guided samples, each aimed at the cell UCB picks.

    ``feasibility_prior``: each cell's value Q is multiplied by :func:`feasibility` of the samples
    aimed at it so far in this pool, with this prior strength (feasibility-aware EC-Sampling, the
    option of "sgda-feasible"); None, the paper's rule.
    """
    n_cells = cell_weights.shape[0]
    counts = np.bincount([s.cell for s in seeded], minlength=n_cells).astype(np.int64)
    tries = np.zeros(n_cells, dtype=np.int64)
    hits = np.zeros(n_cells, dtype=np.int64)
    aimed = -1
    space = probe.environment.space
    sampler = SAMPLERS.get(config.sampler)(space, seed=seed, config=config)

    def next_target(samples: list[Sample], done: int) -> tuple[Target, int]:
        nonlocal aimed
        # Count the outcome of the previous guided sample before choosing the next target.
        if done:
            counts[samples[-1].cell] += 1
            hits[aimed] += samples[-1].cell == aimed
        feasible = None if feasibility_prior is None else feasibility(hits, tries, prior=feasibility_prior)
        aimed = ucb_choice(counts, tries, cell_weights, c=config.ucb_c, feasible=feasible)
        tries[aimed] += 1
        return Target("cell", aimed), 1

    return _guided(probe, seeded, n, rng, next_target, sampler)


def falsification_sampling(
    probe: LearnerProbe,
    seeded: list[Sample],
    n: int,
    *,
    config: SamplingConfig,
    rng: np.random.Generator,
    seed: int,
) -> Pool:
    """Single-specification baseline: n BO samples falsifying the conjunction of all properties."""
    sampler = BayesianSampler(probe.environment.space, seed=seed, exploration=config.exploration)
    target = Target("violate_all")
    return _guided(probe, seeded, n, rng, lambda _samples, _done: (target, 1), sampler)


def importance_sampling(
    probe: LearnerProbe,
    seeded: list[Sample],
    n: int,
    *,
    n_properties: int,
    config: SamplingConfig,
    rng: np.random.Generator,
    seed: int,
) -> Pool:
    """Individual-property baseline: n samples split equally over the properties; for each, adaptive
    cross-entropy importance sampling of the falsification of G(p) in ``ce_iterations`` levels."""
    sampler = CrossEntropySampler(
        probe.environment.space,
        seed=seed,
        exploration=config.exploration,
        elite_fraction=config.ce_elite_fraction,
        smoothing=config.ce_smoothing,
        importance=True,
    )
    shares = [n // n_properties + (1 if i < n % n_properties else 0) for i in range(n_properties)]
    plan: list[tuple[Target, int]] = []
    for i, share in enumerate(shares):
        levels = min(config.ce_iterations, share)
        plan.extend(
            (Target("violate", i), share // levels + (1 if j < share % levels else 0)) for j in range(levels)
        )
    steps = iter(plan)
    return _guided(probe, seeded, n, rng, lambda _samples, _done: next(steps), sampler)
