"""Optimisation-guided samplers f(target, S): propose environment conditions likely to produce a
trajectory that satisfies a target, learned from every sample so far.

A target is a cell of the partition (SGDA), the falsification of the conjunction of all properties
(single-specification baseline) or of G(p) for one property p (individual-property baseline). Each
target scores a sample by a robustness that is positive iff the sample satisfies the target, and the
objective adds an exploration bonus, a * min distance to the trajectories already satisfying the
target, to samples that satisfy it (paper, Appendix).

Samplers are registered objects: a :class:`SamplerFactory` in ``SAMPLERS`` (this module registers
"bo" and "ce"; another package adds one with ``SAMPLERS.register(name, factory)`` or an entry point in
the group ``sgda_spec.samplers``), chosen by name with ``SamplingConfig(sampler=...)``.

Two samplers share one interface: Bayesian optimisation with a Gaussian process (optuna's
``GPSampler``, which handles categorical and continuous parameters) and cross-entropy, optionally with
the likelihood-ratio weights of adaptive importance sampling (O'Kelly et al. 2018).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import optuna
from dtaidistance import dtw_ndim

from .registry import Registry
from .space import Categorical, Continuous, ParameterSpace, Value

# Objective values handed to a surrogate are clipped here: robustness may be infinite (an empty window).
_VALUE_LIMIT = 1e6


@dataclass(frozen=True, eq=False)
class Sample:
    """One sampled environment condition and the outcome of the learner's episode under it.

    Fields (l properties, 2^l cells):
        conditions: the validated condition values.
        seed: the episode seed.
        cell: the partition cell the trajectory lies in.
        robustness: (l,) robustness of each property at time 0.
        always: (l,) robustness of G(p) for each property p.
        cell_robustness: (2^l,) robustness of membership in each cell.
        path: (T', d) the trajectory as the exploration bonus compares it (the path, subsampled, possibly
            with time as a coordinate).
        log_density: log density of the proposal that drew it, relative to the prior's base measure
            (the prior itself gives sum over categorical parameters of -log k); nan when unknown.
        origin: "prior" or the key of the target it was proposed for.
    """

    conditions: dict[str, Value]
    seed: int
    cell: int
    robustness: np.ndarray
    always: np.ndarray
    cell_robustness: np.ndarray
    path: np.ndarray
    log_density: float
    origin: str


@dataclass(frozen=True, slots=True)
class Target:
    """What a sampler aims for: ``cell`` (a partition cell), ``violate_all`` (falsify the conjunction of
    all properties) or ``violate`` (falsify G(p) for property ``index``)."""

    kind: Literal["cell", "violate_all", "violate"]
    index: int = 0

    @property
    def key(self) -> str:
        return "violate_all" if self.kind == "violate_all" else f"{self.kind}:{self.index}"

    def score(self, sample: Sample) -> float:
        """Positive iff the sample satisfies the target (ties at 0 are settled by ``member``)."""
        if self.kind == "cell":
            return float(sample.cell_robustness[self.index])
        if self.kind == "violate_all":
            return -float(np.min(sample.robustness))
        return -float(sample.always[self.index])

    def member(self, sample: Sample) -> bool:
        if self.kind == "cell":
            return sample.cell == self.index
        if self.kind == "violate_all":
            return sample.cell != (1 << int(sample.robustness.shape[0])) - 1
        return bool(sample.always[self.index] < 0)


def path_distance(a: np.ndarray, b: np.ndarray) -> float:
    """DTW distance normalised by the square root of the longer path's length: a root-mean-square
    displacement, in the path's own units, comparable between short and long episodes."""
    first = np.ascontiguousarray(a, dtype=np.float64)
    second = np.ascontiguousarray(b, dtype=np.float64)
    return float(dtw_ndim.distance_fast(first, second)) / math.sqrt(max(first.shape[0], second.shape[0]))


class Objective:
    """A target's objective over a growing list of samples: score plus exploration bonus.

    The bonus of sample t is a * min over earlier samples s < t that satisfy the target of
    path_distance(s, t), added only when t satisfies it too (0 for the first such sample). Values are
    computed once per sample, in order, so they never change as more samples arrive.
    """

    def __init__(self, target: Target, exploration: float) -> None:
        if exploration < 0 or not math.isfinite(exploration):
            raise ValueError(f"exploration constant must be finite and >= 0, got {exploration}")
        self.target = target
        self.exploration = exploration
        self._values: list[float] = []
        self._members: list[int] = []

    def values(self, samples: Sequence[Sample]) -> np.ndarray:
        if len(samples) < len(self._values):
            raise ValueError("the sample list may only grow")
        for t in range(len(self._values), len(samples)):
            sample = samples[t]
            value = self.target.score(sample)
            if self.target.member(sample):
                if self._members and self.exploration > 0:
                    nearest = min(path_distance(sample.path, samples[s].path) for s in self._members)
                    value += self.exploration * nearest
                self._members.append(t)
            self._values.append(float(np.clip(value, -_VALUE_LIMIT, _VALUE_LIMIT)))
        return np.array(self._values)


@dataclass(frozen=True, slots=True)
class Proposal:
    """Conditions to try, the log density of the distribution that drew them (nan if unknown) and the
    origin to record in the resulting sample, by which the sampler recognises its own proposals."""

    conditions: dict[str, Value]
    log_density: float
    origin: str


class GuidedSampler(Protocol):
    """f(target, S): n proposals for ``target`` given every sample so far (in order; the list only
    grows between calls and includes the outcomes of earlier proposals)."""

    def propose(self, target: Target, samples: Sequence[Sample], n: int = 1) -> list[Proposal]: ...


def _free_parameters(space: ParameterSpace) -> list[Continuous | Categorical]:
    """Parameters with more than one value; a categorical with one choice is fixed, not searched."""
    return [p for p in space.parameters if isinstance(p, Continuous) or len(p.choices) > 1]


def _fixed_values(space: ParameterSpace) -> dict[str, Value]:
    return {
        p.name: p.choices[0] for p in space.parameters if isinstance(p, Categorical) and len(p.choices) == 1
    }


def prior_log_density(space: ParameterSpace) -> float:
    return -sum(math.log(len(p.choices)) for p in space.parameters if isinstance(p, Categorical))


class BayesianSampler:
    """Gaussian-process Bayesian optimisation (optuna's GPSampler, log expected improvement) with one
    study per target, each fed every sample with that target's objective value."""

    def __init__(self, space: ParameterSpace, *, seed: int, exploration: float) -> None:
        # optuna logs every trial at INFO and, without the optional greenlet package, a WARNING per
        # process about sequential acquisition optimisation; neither tells our user anything.
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        self.space = space
        self.exploration = exploration
        self._seed = int(seed)
        self._free = _free_parameters(space)
        self._fixed = _fixed_values(space)
        self._distributions: dict[str, optuna.distributions.BaseDistribution] = {
            p.name: optuna.distributions.FloatDistribution(p.low, p.high)
            if isinstance(p, Continuous)
            else optuna.distributions.CategoricalDistribution(p.choices)
            for p in self._free
        }
        self._studies: dict[str, tuple[optuna.Study, Objective, list[int]]] = {}
        self._pending: dict[int, optuna.trial.Trial] = {}
        self._proposed = 0

    def _study(self, target: Target) -> tuple[optuna.Study, Objective, list[int]]:
        if target.key not in self._studies:
            # Each target's GP gets its own stream, so a target's proposals do not depend on how often
            # the others were asked.
            seed = int(np.random.SeedSequence([self._seed, len(self._studies)]).generate_state(1)[0])
            sampler = optuna.samplers.GPSampler(seed=seed, n_startup_trials=1)
            study = optuna.create_study(direction="maximize", sampler=sampler)
            self._studies[target.key] = (study, Objective(target, self.exploration), [0])
        return self._studies[target.key]

    def propose(self, target: Target, samples: Sequence[Sample], n: int = 1) -> list[Proposal]:
        study, objective, synced = self._study(target)
        values = objective.values(samples)
        for t in range(synced[0], len(samples)):
            token = _token(samples[t].origin, target.key)
            trial = self._pending.pop(token, None) if token is not None else None
            if trial is not None:
                study.tell(trial, float(values[t]))
            else:
                params = {name: samples[t].conditions[name] for name in self._distributions}
                study.add_trial(
                    optuna.trial.create_trial(
                        params=params, distributions=self._distributions, value=float(values[t])
                    )
                )
        synced[0] = len(samples)
        proposals = []
        for _ in range(n):
            trial = study.ask(self._distributions)
            self._pending[self._proposed] = trial
            conditions = dict(self._fixed) | {k: _canonical(v) for k, v in trial.params.items()}
            proposals.append(
                Proposal(self.space.validate(conditions), float("nan"), f"{target.key}#{self._proposed}")
            )
            self._proposed += 1
        return proposals


def _canonical(value: object) -> Value:
    if isinstance(value, str):
        return value
    if isinstance(value, int | float):
        return float(value)
    raise TypeError(f"unexpected parameter value {value!r}")


def _token(origin: str, key: str) -> int | None:
    """The proposal number of a sample this sampler proposed for ``key`` (origin "key#n")."""
    head, sep, tail = origin.rpartition("#")
    return int(tail) if sep and head == key else None


@dataclass
class _CEState:
    alpha: np.ndarray
    beta: np.ndarray
    probs: list[np.ndarray]


class CrossEntropySampler:
    """Cross-entropy on the unit cube: independent Beta distributions for continuous parameters and
    categorical distributions for categorical ones, refitted before every proposal to the elite samples.

    Elites follow the multilevel rule of rare-event cross-entropy: the samples whose objective reaches
    min(0, the (1 - rho) quantile), i.e. all satisfying samples once at least a fraction rho satisfies the
    target. With ``importance=True`` elites are weighted by the likelihood ratio prior / proposal, which
    makes the fitted distribution approach the prior conditioned on the target (adaptive importance
    sampling); otherwise all elites weigh the same (optimisation). Fits are smoothed with the previous
    distribution of the same target.
    """

    def __init__(
        self,
        space: ParameterSpace,
        *,
        seed: int,
        exploration: float,
        elite_fraction: float = 0.2,
        smoothing: float = 0.7,
        importance: bool = False,
    ) -> None:
        if not 0 < elite_fraction <= 1:
            raise ValueError(f"elite fraction must lie in (0, 1], got {elite_fraction}")
        if not 0 < smoothing <= 1:
            raise ValueError(f"smoothing must lie in (0, 1], got {smoothing}")
        self.space = space
        self.exploration = exploration
        self.elite_fraction = elite_fraction
        self.smoothing = smoothing
        self.importance = importance
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xCE]))
        self._free = _free_parameters(space)
        self._fixed = _fixed_values(space)
        self._continuous = [i for i, p in enumerate(self._free) if isinstance(p, Continuous)]
        self._categorical = [i for i, p in enumerate(self._free) if isinstance(p, Categorical)]
        self._log_prior = prior_log_density(space)
        self._states: dict[str, tuple[_CEState, Objective]] = {}

    def _prior_state(self) -> _CEState:
        n = len(self._continuous)
        probs = [np.full(len(self._choices(i)), 1.0 / len(self._choices(i))) for i in self._categorical]
        return _CEState(alpha=np.ones(n), beta=np.ones(n), probs=probs)

    def _choices(self, i: int) -> tuple[str, ...]:
        parameter = self._free[i]
        if not isinstance(parameter, Categorical):
            raise TypeError(f"{parameter.name} is not categorical")
        return parameter.choices

    def _encode(self, sample: Sample) -> tuple[np.ndarray, list[int]]:
        u = np.empty(len(self._continuous))
        for j, i in enumerate(self._continuous):
            p = self._free[i]
            if not isinstance(p, Continuous):
                raise TypeError(p.name)
            u[j] = (float(sample.conditions[p.name]) - p.low) / (p.high - p.low)
        cats = [self._choices(i).index(str(sample.conditions[self._free[i].name])) for i in self._categorical]
        return np.clip(u, 0.0, 1.0), cats

    def _fit(self, state: _CEState, samples: Sequence[Sample], values: np.ndarray) -> _CEState:
        level = min(0.0, float(np.quantile(values, 1.0 - self.elite_fraction)))
        elite = np.flatnonzero(values >= level)
        weights = np.ones(elite.size)
        if self.importance:
            log_q = np.array([samples[int(i)].log_density for i in elite])
            known = np.isfinite(log_q)
            weights[known] = np.exp(np.clip(self._log_prior - log_q[known], -50.0, 50.0))
        weights /= weights.sum()
        encoded = [self._encode(samples[int(i)]) for i in elite]
        lam = self.smoothing
        alpha, beta = state.alpha.copy(), state.beta.copy()
        if self._continuous:
            u = np.stack([e[0] for e in encoded])
            mean = weights @ u
            var = weights @ (u - mean) ** 2
            # Method of moments, with the variance kept inside what a Beta can have and away from 0 so a
            # handful of elites cannot collapse the distribution onto a point.
            mean = np.clip(mean, 0.02, 0.98)
            var = np.clip(var, 1e-3, mean * (1 - mean) * 0.95)
            common = mean * (1 - mean) / var - 1
            alpha = lam * np.clip(mean * common, 0.2, 500.0) + (1 - lam) * state.alpha
            beta = lam * np.clip((1 - mean) * common, 0.2, 500.0) + (1 - lam) * state.beta
        probs = []
        for j, i in enumerate(self._categorical):
            k = len(self._choices(i))
            counts = np.zeros(k)
            for w, e in zip(weights, encoded, strict=True):
                counts[e[1][j]] += w
            # A floor keeps every choice possible, as the prior does.
            fitted = 0.9 * counts + 0.1 / k
            probs.append(lam * fitted + (1 - lam) * state.probs[j])
        return _CEState(alpha=alpha, beta=beta, probs=probs)

    def _draw(self, state: _CEState, origin: str) -> Proposal:
        values: dict[str, Value] = dict(self._fixed)
        log_q = 0.0
        for j, i in enumerate(self._continuous):
            p = self._free[i]
            if not isinstance(p, Continuous):
                raise TypeError(p.name)
            a, b = float(state.alpha[j]), float(state.beta[j])
            u = float(np.clip(self._rng.beta(a, b), 1e-9, 1 - 1e-9))
            log_q += (
                (a - 1) * math.log(u)
                + (b - 1) * math.log1p(-u)
                + math.lgamma(a + b)
                - math.lgamma(a)
                - math.lgamma(b)
            )
            values[p.name] = float(p.low + u * (p.high - p.low))
        for j, i in enumerate(self._categorical):
            probs = state.probs[j] / state.probs[j].sum()
            index = int(self._rng.choice(len(probs), p=probs))
            log_q += math.log(probs[index])
            values[self._free[i].name] = self._choices(i)[index]
        return Proposal(self.space.validate(values), log_q, origin)

    def propose(self, target: Target, samples: Sequence[Sample], n: int = 1) -> list[Proposal]:
        if target.key not in self._states:
            self._states[target.key] = (self._prior_state(), Objective(target, self.exploration))
        state, objective = self._states[target.key]
        if samples:
            state = self._fit(state, samples, objective.values(samples))
            self._states[target.key] = (state, objective)
        return [self._draw(state, target.key) for _ in range(n)]


@dataclass(frozen=True, kw_only=True)
class SamplingConfig:
    """Hyper-parameters of the sampling step.

    Fields:
        sampler: SGDA's optimisation-guided sampler, a name registered in ``SAMPLERS``: "bo"
            (GP Bayesian optimisation, the paper's) or "ce" (cross-entropy).
        seed_fraction: share of the k samples drawn from the prior first (paper: half).
        ucb_c: UCB exploration constant, applied to Q normalised to [0, 1].
        exploration: a, the multiplier of the exploration bonus (same for every guided sampler).
        bonus_points: trajectories are subsampled to at most this many points for the bonus's distances.
        bonus_time_scale: the bonus compares trajectories as paths with time appended as one more
            coordinate, in path units per second (a delay of 1 s weighs like this many metres), so that
            two episodes along the same path at different speeds (or halting at different moments)
            differ; dynamic time warping on the path alone would not tell them apart.
        ce_iterations: cross-entropy levels per property in the individual-property baseline.
        ce_elite_fraction, ce_smoothing: cross-entropy's rho and smoothing.

    Options only one method reads are that method's own (its ``Options`` class, see
    ``sgda_spec.sgda.options``: feasibility-aware EC-Sampling's prior, the DAgger methods' schedule
    and labels, the gate's quantile and target), not fields here.
    """

    sampler: str = field(default="bo", metadata={"help": "SGDA's guided sampler"})
    seed_fraction: float = field(default=0.5, metadata={"help": "share of the k samples from the prior"})
    ucb_c: float = field(default=math.sqrt(2.0), metadata={"help": "UCB exploration constant"})
    exploration: float = field(default=0.05, metadata={"help": "exploration bonus multiplier a"})
    bonus_points: int = field(default=64, metadata={"help": "path points the bonus compares"})
    bonus_time_scale: float = field(default=5.0, metadata={"help": "bonus: path units per second of delay"})
    ce_iterations: int = field(default=3, metadata={"help": "cross-entropy levels per property"})
    ce_elite_fraction: float = field(default=0.2, metadata={"help": "cross-entropy elite fraction rho"})
    ce_smoothing: float = field(default=0.7, metadata={"help": "cross-entropy smoothing"})

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler {self.sampler!r}; known: {', '.join(SAMPLERS.names())}")
        if not 0 <= self.seed_fraction <= 1:
            raise ValueError(f"seed fraction must lie in [0, 1], got {self.seed_fraction}")
        if not (self.ucb_c >= 0 and math.isfinite(self.ucb_c)):
            raise ValueError(f"UCB constant must be finite and >= 0, got {self.ucb_c}")
        if not (self.exploration >= 0 and math.isfinite(self.exploration)):
            raise ValueError(f"exploration constant must be finite and >= 0, got {self.exploration}")
        if not (self.bonus_time_scale >= 0 and math.isfinite(self.bonus_time_scale)):
            raise ValueError(f"bonus time scale must be finite and >= 0, got {self.bonus_time_scale}")
        if self.bonus_points < 2 or self.ce_iterations < 1:
            raise ValueError("bonus_points must be >= 2 and ce_iterations >= 1")
        if not 0 < self.ce_elite_fraction <= 1 or not 0 < self.ce_smoothing <= 1:
            raise ValueError("cross-entropy elite fraction and smoothing must lie in (0, 1]")

    def seeding_size(self, k: int) -> int:
        return math.floor(k * self.seed_fraction + 0.5)


FEASIBILITY_PRIOR_MAX = 1e4
"""The largest prior strength :class:`SamplingConfig` accepts (at it, the rule is all but the paper's)."""


class SamplerFactory(Protocol):
    """Builds a guided sampler over ``space`` whose proposals derive from ``seed`` alone."""

    def __call__(self, space: ParameterSpace, *, seed: int, config: SamplingConfig) -> GuidedSampler: ...


def _bayesian(space: ParameterSpace, *, seed: int, config: SamplingConfig) -> GuidedSampler:
    return BayesianSampler(space, seed=seed, exploration=config.exploration)


def _cross_entropy(space: ParameterSpace, *, seed: int, config: SamplingConfig) -> GuidedSampler:
    return CrossEntropySampler(
        space,
        seed=seed,
        exploration=config.exploration,
        elite_fraction=config.ce_elite_fraction,
        smoothing=config.ce_smoothing,
    )


SAMPLERS: Registry[SamplerFactory] = Registry("sampler", "sgda_spec.samplers")
"""SGDA's guided samplers by name: "bo" (GP Bayesian optimisation, the paper's) and "ce" (cross-entropy)."""
SAMPLERS.register("bo", _bayesian)
SAMPLERS.register("ce", _cross_entropy)
