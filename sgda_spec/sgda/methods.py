"""The methods a run compares: how each builds its pool of conditions for a round and selects the m
the expert demonstrates.

A method is an object that satisfies :class:`Method` (name, label, relative cost, the sampling
options it reads, ``pool`` and ``select``). Registered here: the paper's four (the default of a run),
a feasibility-aware variant of SGDA and two ablations of it (no exploration bonus, uniform selection),
the upper reference (behaviour cloning on 10x the expert budget from the prior), and three that also
decide *when* the expert is queried: DAgger, SGDA x DAgger and SGDA gated (HG-DAgger style), whose
:class:`Choice` names a shadowed driver (see ``environment.Shadowed`` and ``dagger``). Another package
adds one with ``METHODS.register("my-method", MyMethod())`` at import, or with an entry point in the
group ``sgda_spec.methods`` whose value is the object. The loop only ever calls the protocol (and reads an
optional ``streams``, see :func:`streams_of`).

Every random choice a method makes comes from :meth:`Round.rng` (seed, method, round, purpose), so a
method's rounds give the same result in any process at any time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._seeds import derive_seed, episode_seeds, generator
from .dagger import (
    CellGate,
    GeometricBeta,
    OnlineSpecification,
    calibrated_margins,
    nearest_cells,
    typical_cell,
)
from .environment import Conditions, Driver, Environment, Expert, Policy, Shadowed
from .options import option
from .outcomes import Specification, cell_count
from .progress import JobReporter
from .registry import Registry
from .samplers import FEASIBILITY_PRIOR_MAX, Sample
from .sampling import (
    LearnerProbe,
    Pool,
    SamplingConfig,
    ec_sampling,
    falsification_sampling,
    importance_sampling,
    prior_pool,
)
from .selection import ec_select, uniform_select
from .space import Value

__all__ = [
    "METHODS",
    "PAPER_METHODS",
    "Choice",
    "Demonstrated",
    "Method",
    "PoolMethod",
    "Previous",
    "Reference",
    "Round",
    "streams_of",
]


@dataclass(frozen=True)
class Previous:
    """The previous round's outcomes under its selected conditions: the expert's cells and the cells
    the learner of that round reached (EC-Select weighs this round's pool by their mismatches)."""

    expert_cells: np.ndarray
    learner_cells: np.ndarray


@dataclass(frozen=True)
class Demonstrated:
    """The conditions of every episode the expert drove itself in this arm so far (the initial data
    set, then each round it demonstrated), with the cells it reached there and (None where a run
    directory predates their recording) each property's robustness of G(p) there, (N, l): what a
    method may know of the expert's outcomes without a new query."""

    conditions: tuple[dict[str, Value], ...]
    cells: np.ndarray
    robustness: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.conditions)
        if n != np.shape(self.cells)[0] or (self.robustness is not None and self.robustness.shape[0] != n):
            raise ValueError(f"{n} conditions but {np.shape(self.cells)[0]} cells or robustness rows")


@dataclass(frozen=True, kw_only=True)
class Round:
    """What a method sees in round ``index`` (0-based) of seed ``seed``.

    ``policy`` is the learner trained on everything aggregated so far; ``previous`` is None in the
    first round and after a round whose method ran no learner episodes. ``streams`` names the random
    streams of the round (default: the method's own, see :func:`streams_of`); ``rounds`` and
    ``initial`` are the run's number of rounds and of initial expert episodes; ``demonstrated`` what
    the expert has driven itself so far (None outside the loop).
    """

    method: str
    seed: int
    index: int
    environment: Environment
    spec: Specification
    policy: Policy
    samples: int
    selected: int
    sampling: SamplingConfig
    previous: Previous | None
    reporter: JobReporter
    streams: str | None = None
    rounds: int = 0
    initial: int = 0
    demonstrated: Demonstrated | None = None
    options: Any = None
    """The method's own options (an instance of its ``Options`` class, see ``options``), or None."""

    @property
    def budget(self) -> int:
        """A method's expert budget over the run: the initial episodes plus ``rounds`` times m."""
        return self.initial + self.rounds * self.selected

    def rng(self, purpose: str) -> np.random.Generator:
        """This method's stream for ``purpose`` in this round."""
        return generator(self.seed, self.streams or self.method, self.index, purpose)

    def derived_seed(self, purpose: str) -> int:
        return derive_seed(self.seed, self.streams or self.method, self.index, purpose)

    @property
    def n_cells(self) -> int:
        return cell_count(self.spec)


@dataclass(frozen=True)
class Choice:
    """The m conditions (and episode seeds) where the expert is queried; with a pool, the indices
    chosen from it and the learner's cells under them.

    ``driver`` says how the expert is queried: it demonstrates (the default), or it shadows a
    :class:`~sgda_spec.sgda.environment.Shadowed` driver and labels the states that episode visits.
    A method whose expert does not drive gives in ``expert_cells`` what it takes for the expert's
    cells under the conditions (an estimate, e.g. :func:`~sgda_spec.sgda.dagger.nearest_cells`): the
    next round's EC-Select reads them where it reads a demonstrating expert's.
    """

    conditions: list[dict[str, Value]]
    seeds: list[int]
    index: np.ndarray | None = None
    learner_cells: np.ndarray | None = None
    driver: Driver | Shadowed = Expert.DEMONSTRATION
    expert_cells: np.ndarray | None = None


@runtime_checkable
class Method(Protocol):
    """One way of choosing where the expert is queried.

    ``name`` identifies it in configurations and run directories, ``label`` in reports; ``cost`` ranks
    methods for scheduling (larger starts first, so the longest arm does not finish last);
    ``options`` names the :class:`SamplingConfig` fields it reads (shown in ``--help``); options of
    its own it declares as a frozen dataclass, its ``Options`` attribute (``sgda_spec.sgda.options``),
    which its rounds receive as :attr:`Round.options`.
    """

    name: str
    label: str
    cost: int
    options: tuple[str, ...]

    def pool(self, round: Round) -> Pool | None:
        """The round's pool of k samples with the learner's episodes (None: the method needs none)."""

    def select(self, round: Round, pool: Pool | None) -> Choice:
        """The m conditions where the expert is queried, and how."""


class PoolMethod:
    """A method whose pool starts with the round's prior draws (the same for every such method in a
    round: they seed its guided sampler) and continues with k minus those guided samples."""

    name = ""
    label = ""
    cost = 0
    streams: str | None = None
    options: tuple[str, ...] = ("seed_fraction", "exploration", "bonus_points", "bonus_time_scale")

    def guided(self, round: Round, probe: LearnerProbe, seeded: list[Sample], n: int) -> Pool:
        raise NotImplementedError

    def pool(self, round: Round) -> Pool:
        config = round.sampling
        probe = LearnerProbe(
            round.environment,
            round.policy,
            round.spec,
            bonus_points=config.bonus_points,
            bonus_time_scale=config.bonus_time_scale,
        )
        k = round.samples
        n_seed = min(config.seeding_size(k), k)
        # The seeding draws depend on (seed, round) only: every method of a round starts from the same ones.
        seeding_rng = generator(round.seed, "seeding", round.index)
        seeding = round.environment.space.sample(seeding_rng, n_seed)
        round.reporter.progress(f"round {round.index + 1}: {n_seed} learner episodes from the prior")
        seeded = prior_pool(probe, seeding, episode_seeds(seeding_rng, n_seed))
        round.reporter.progress(f"round {round.index + 1}: {k - n_seed} guided samples")
        pool = self.guided(round, probe, seeded, k - n_seed)
        return dataclasses.replace(pool, rollout_seconds=probe.rollout_seconds)

    def choose(self, round: Round, cells: np.ndarray) -> np.ndarray:
        """Indices of the m pool samples to demonstrate (default: uniformly at random)."""
        return uniform_select(cells.size, round.selected, round.rng("select"))

    def select(self, round: Round, pool: Pool | None) -> Choice:
        if pool is None:
            raise ValueError(f"method {self.name} selects from a pool and got none")
        cells = np.array([s.cell for s in pool.samples], dtype=np.int64)
        index = self.choose(round, cells)
        return Choice(
            conditions=[pool.samples[i].conditions for i in index],
            seeds=[pool.samples[i].seed for i in index],
            index=index,
            learner_cells=cells[index],
        )


class SGDA(PoolMethod):
    """Specification-guided data aggregation: EC-Sampling (a UCB bandit over partition cells steers
    the guided sampler) and EC-Select (weighted by the previous round's mismatched cells)."""

    name = "sgda"
    label = "SGDA"
    cost = 40
    options = (*PoolMethod.options, "sampler", "ucb_c", "ce_elite_fraction", "ce_smoothing")
    feasibility_aware = False

    def guided(self, round: Round, probe: LearnerProbe, seeded: list[Sample], n: int) -> Pool:
        return ec_sampling(
            probe,
            seeded,
            n,
            cell_weights=np.asarray(round.spec.partition.weights(), dtype=float),
            config=round.sampling,
            rng=round.rng("guided"),
            seed=round.derived_seed("sampler"),
            feasibility_prior=round.options.feasibility_prior if self.feasibility_aware else None,
        )

    def choose(self, round: Round, cells: np.ndarray) -> np.ndarray:
        previous = (
            None if round.previous is None else (round.previous.expert_cells, round.previous.learner_cells)
        )
        return ec_select(cells, round.selected, round.rng("select"), previous=previous, n_cells=round.n_cells)


@dataclass(frozen=True, kw_only=True)
class FeasibilityOptions:
    """The options of feasibility-aware EC-Sampling ("sgda-feasible")."""

    feasibility_prior: float = option(2.0, "feasibility-aware EC-Sampling's prior strength s, in (0, 1e4]")

    def __post_init__(self) -> None:
        if not 0 < self.feasibility_prior <= FEASIBILITY_PRIOR_MAX:
            raise ValueError(
                f"feasibility prior must lie in (0, {FEASIBILITY_PRIOR_MAX:g}], got {self.feasibility_prior}"
            )


class SGDAFeasible(SGDA):
    """Feasibility-aware SGDA: EC-Sampling whose cell values also weigh the evidence that aiming at a
    cell reaches it; EC-Select and everything else as SGDA.

    The value of cell j is the paper's Q_j = w_j (max |phi| - |phi_j|) times (h_j + s) / (N_j + s),
    h_j of the N_j guided samples of this pool aimed at j having landed in j, s the prior strength
    (``--feasibility-prior``, see ``sampling.feasibility``): a cell never reached after many
    attempts fades (its value halves after s misses) instead of keeping the maximal Q because its
    count stays 0. It draws from SGDA's random streams (pool, selection, training), so in a seed it
    differs from SGDA only where the rule changes a target.
    """

    name = "sgda-feasible"
    label = "SGDA (feasibility-aware)"
    cost = 40
    Options = FeasibilityOptions
    streams = SGDA.name
    feasibility_aware = True


class SGDANoBonus(SGDA):
    """Ablation: SGDA without the exploration bonus (a = 0 for it alone). Everything else, random
    streams included, is SGDA's: it is SGDA run with ``--exploration 0``."""

    name = "sgda-no-bonus"
    label = "SGDA (no bonus)"
    cost = 40
    options = tuple(option for option in SGDA.options if option != "exploration")
    streams = SGDA.name

    def pool(self, round: Round) -> Pool:
        return super().pool(
            dataclasses.replace(round, sampling=dataclasses.replace(round.sampling, exploration=0.0))
        )


class SGDAUniformSelect(SGDA):
    """Ablation: SGDA's pool (EC-Sampling, SGDA's random streams: the same pool bit for bit given the
    same learner) with a uniform choice of the m demonstrations instead of EC-Select. In the first
    round EC-Select is uniform too, so the two differ from the second round on."""

    name = "sgda-uniform-select"
    label = "SGDA (uniform selection)"
    cost = 40
    streams = SGDA.name

    def choose(self, round: Round, cells: np.ndarray) -> np.ndarray:
        return PoolMethod.choose(self, round, cells)


class SingleSpec(PoolMethod):
    """Single-specification baseline: Bayesian optimisation falsifying the conjunction of all
    properties; selection uniform over the pool."""

    name = "single-spec"
    label = "Single-Spec"
    cost = 30

    def guided(self, round: Round, probe: LearnerProbe, seeded: list[Sample], n: int) -> Pool:
        return falsification_sampling(
            probe,
            seeded,
            n,
            config=round.sampling,
            rng=round.rng("guided"),
            seed=round.derived_seed("sampler"),
        )


class IndProps(PoolMethod):
    """Individual-property baseline: the guided budget split over the properties, each falsified by
    adaptive cross-entropy importance sampling; selection uniform over the pool."""

    name = "ind-props"
    label = "Ind. Props"
    cost = 20
    options = (*PoolMethod.options, "ce_iterations", "ce_elite_fraction", "ce_smoothing")

    def guided(self, round: Round, probe: LearnerProbe, seeded: list[Sample], n: int) -> Pool:
        return importance_sampling(
            probe,
            seeded,
            n,
            n_properties=len(round.spec.properties),
            config=round.sampling,
            rng=round.rng("guided"),
            seed=round.derived_seed("sampler"),
        )


class Uniform:
    """Uniform prior sampling: the same expert budget spent on prior draws; no learner episodes are
    needed to choose them."""

    name = "uniform"
    label = "Uniform"
    cost = 1
    options: tuple[str, ...] = ()

    def pool(self, round: Round) -> None:
        return None

    def select(self, round: Round, pool: Pool | None) -> Choice:
        rng = round.rng("prior")
        conditions = round.environment.space.sample(rng, round.selected)
        return Choice(conditions=conditions, seeds=episode_seeds(rng, round.selected))


class Reference:
    """The upper reference: behaviour cloning on ``factor`` times a method's expert budget (initial
    episodes + rounds x m), all drawn from the prior, evaluated like every method.

    It aggregates as Uniform does (m prior draws a round) except in the last round, which adds the
    rest of the large data set at once, so only the last learner trains on all of it (an intermediate
    one costs what a method's does). It trains with the run's learner configuration (same epochs: on
    10x the data that is 10x a method's gradient steps in the last round). Not among the default
    methods; run it with ``--methods reference-10x`` on the same seeds.
    """

    cost = 50
    options: tuple[str, ...] = ()

    def __init__(self, factor: int) -> None:
        if factor < 2:
            raise ValueError(f"a reference needs a factor of at least 2, got {factor}")
        self.factor = factor
        self.name = f"reference-{factor}x"
        self.label = f"BC on {factor}x prior data"

    def pool(self, round: Round) -> None:
        return None

    def select(self, round: Round, pool: Pool | None) -> Choice:
        if round.rounds < 1 or not 0 <= round.index < round.rounds:
            raise ValueError(f"round {round.index} of {round.rounds}: the reference needs the run's rounds")
        n = round.selected
        if round.index == round.rounds - 1:
            n = self.factor * round.budget - round.initial - (round.rounds - 1) * round.selected
        rng = round.rng("prior")
        return Choice(conditions=round.environment.space.sample(rng, n), seeds=episode_seeds(rng, n))


_LABELS = option(
    "all",
    "which shadowed states the expert labels: all (DAgger), or not those it finds it cannot recover from",
    choices=("all", "recoverable"),
)


@dataclass(frozen=True, kw_only=True)
class DAggerOptions:
    """The options of the DAgger methods ("dagger", "sgda-dagger"): p of the schedule
    (``dagger.GeometricBeta``: in round r, 0-based, the expert's action is executed at each step with
    probability p^(r + 1), the learner's otherwise; 0: the learner drives every step) and which
    shadowed states the expert labels ("recoverable": not those it finds it cannot recover from,
    ``sim``: yielding to a crossing it can no longer stop before)."""

    dagger_beta_decay: float = option(
        0.5, "DAgger: beta of round r is p^(r+1), p in [0, 1); 0: the learner drives"
    )
    dagger_labels: str = _LABELS

    def __post_init__(self) -> None:
        if not 0 <= self.dagger_beta_decay < 1:
            raise ValueError(f"dagger beta decay must lie in [0, 1), got {self.dagger_beta_decay}")


@dataclass(frozen=True, kw_only=True)
class GateOptions:
    """The options of "sgda-gated": which shadowed states the expert labels (as DAgger's), the gate's
    margins (``dagger.calibrated_margins``: this quantile of the expert's own robustness in its
    episodes where the property holds) and the cell it protects ("nearest": of the nearest episode the
    expert drove itself; "typical": the properties the expert satisfies in most of its episodes)."""

    dagger_labels: str = _LABELS
    gate_quantile: float = option(
        0.05, "the gate's margins: this quantile of the expert's own robustness, in [0, 1)"
    )
    gate_target: str = option("nearest", "the cell the gate protects", choices=("nearest", "typical"))

    def __post_init__(self) -> None:
        if not 0 <= self.gate_quantile < 1:
            raise ValueError(f"gate quantile must lie in [0, 1), got {self.gate_quantile}")


def _shadowed(round: Round, takeover: CellGate | None = None) -> Shadowed:
    """The round's shadowed driver: its learner and the mixture's own stream, with beta from the
    schedule; with a takeover (HG-DAgger) the learner drives every step until it fires, since the
    expert labels only from there on (its acting before would spend effort that yields no data)."""
    options = round.options
    if not isinstance(options, DAggerOptions | GateOptions):
        raise TypeError(f"a shadowed round needs DAggerOptions or GateOptions, got {options!r}")
    if takeover is not None:
        beta = 0.0
    elif isinstance(options, DAggerOptions):
        beta = GeometricBeta(options.dagger_beta_decay)(round.index)
    else:
        raise TypeError(f"a round without a takeover needs DAggerOptions (the schedule), got {options!r}")
    return Shadowed(
        policy=round.policy,
        beta=beta,
        seed=round.derived_seed("mixture"),
        takeover=takeover,
        recoverable_only=options.dagger_labels == "recoverable",
    )


def _demonstrated(round: Round, name: str) -> Demonstrated:
    if round.demonstrated is None or not round.demonstrated.conditions:
        raise ValueError(f"method {name} estimates the expert's cells from its demonstrations and got none")
    return round.demonstrated


class DAgger:
    """DAgger (Ross et al. 2011): Uniform's m prior draws a round (Uniform's random streams: the same
    conditions, episode seeds and training seeds, so the two differ only in who drives and what is
    labelled), each episode driven by the mixture of expert and learner (beta_r, see
    ``dagger_beta_decay``) while the expert shadows it and labels every state it visits; aggregated
    with all earlier data. Its budget is Uniform's m expert-labelled episodes a round, but an
    episode is as long as the mixture drives it (the round state counts the labelled steps)."""

    name = "dagger"
    label = "DAgger"
    cost = 10
    streams = "uniform"
    options: tuple[str, ...] = ()
    Options = DAggerOptions

    def pool(self, round: Round) -> None:
        return None

    def select(self, round: Round, pool: Pool | None) -> Choice:
        return dataclasses.replace(Uniform().select(round, pool), driver=_shadowed(round))


class SGDADAgger(SGDA):
    """SGDA decides where, DAgger when: SGDA's pool and EC-Select (SGDA's random streams, so its
    first round selects SGDA's conditions bit for bit) choose the m conditions, and there the expert
    shadows the round's mixture as in :class:`DAgger`. The expert never drives its own episode there,
    so the next round's EC-Select weighs the learner's cells against the cells of the nearest
    episodes the expert did drive (:func:`~sgda_spec.sgda.dagger.nearest_cells` over
    :attr:`Round.demonstrated`: no query spent on it)."""

    name = "sgda-dagger"
    label = "SGDA x DAgger"
    cost = 40
    streams = SGDA.name
    Options: type = DAggerOptions

    def takeover(self, round: Round) -> CellGate | None:
        return None

    def select(self, round: Round, pool: Pool | None) -> Choice:
        choice = super().select(round, pool)
        known = _demonstrated(round, self.name)
        estimate = nearest_cells(round.environment.space, known.conditions, known.cells, choice.conditions)
        return dataclasses.replace(
            choice, driver=_shadowed(round, self.takeover(round)), expert_cells=estimate
        )


class SGDAGated(SGDADAgger):
    """SGDA's conditions with an HG-DAgger gate: the learner drives, the specification's online monitor
    follows its episode (:class:`~sgda_spec.sgda.dagger.CellGate`) and the expert, shadowing from the
    start so its memory is the episode's, takes over and labels from the step after the episode
    starts leaving the cell the expert is expected to reach. What the gate knows costs no query: the
    cell is an estimate (``gate_target``: the cell of the nearest episode the expert drove itself, or
    the properties it satisfies in most of them), and a property's margin is the ``gate_quantile`` of
    the expert's robustness of G(p) over the episodes it drove itself in which p holds (how close the
    expert comes to violating p when it does not). An episode the gate never fires on gives no
    labels."""

    name = "sgda-gated"
    label = "SGDA gated"
    cost = 40
    streams = SGDA.name
    Options = GateOptions

    def takeover(self, round: Round) -> CellGate:
        spec = round.spec
        if not isinstance(spec, OnlineSpecification):
            raise ValueError(f"method {self.name} needs a specification with an online monitor (Spec.online)")
        known = _demonstrated(round, self.name)
        if known.robustness is None:
            raise ValueError(
                f"method {self.name} calibrates its gate on the robustness of the expert's episodes, which "
                "this run directory's state files (written before it was recorded) lack: use a new one"
            )
        options: GateOptions = round.options
        margins = calibrated_margins(known.robustness, known.cells, options.gate_quantile)
        space = round.environment.space
        if options.gate_target == "typical":
            typical = typical_cell(known.cells, len(spec.properties))

            def target(conditions: Conditions) -> int:
                return typical
        else:

            def target(conditions: Conditions) -> int:
                return int(nearest_cells(space, known.conditions, known.cells, [conditions])[0])

        return CellGate(spec, target, margins=margins.tolist())


METHODS: Registry[Method] = Registry("method", "sgda_spec.methods")
"""Every method a run can compare, by name."""
for _method in (
    SGDA(),
    IndProps(),
    SingleSpec(),
    Uniform(),
    SGDAFeasible(),
    SGDANoBonus(),
    SGDAUniformSelect(),
    Reference(10),
    DAgger(),
    SGDADAgger(),
    SGDAGated(),
):
    METHODS.register(_method.name, _method)

PAPER_METHODS: tuple[str, ...] = ("sgda", "ind-props", "single-spec", "uniform")
"""The paper's comparison, in its column order: the default of a run."""


def streams_of(method: Method) -> str:
    """The name whose random streams a method's rounds draw from (pool, selection, training): its own,
    unless it declares ``streams`` (a variant or ablation shares its parent's, so that in a seed it
    differs from the parent only in the part it changes)."""
    name = getattr(method, "streams", None)
    return name if isinstance(name, str) and name else method.name


def resolve(names: Sequence[str]) -> dict[str, Method]:
    """The registered methods of ``names`` (raises PluginError for an unknown one)."""
    return {name: METHODS.get(name) for name in names}
