"""What a run is about (:class:`Problem`) and its sizes and hyper-parameters (:class:`ExperimentConfig`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from . import store
from .environment import Environment
from .errors import SgdaError
from .layout import INITIAL
from .learner import BCConfig, Learner
from .methods import METHODS, PAPER_METHODS, Method
from .options import declared, make, non_default
from .outcomes import Specification
from .sampling import SamplingConfig

__all__ = ["INITIAL", "ConfigError", "ExperimentConfig", "JSONValue", "Problem"]


JSONValue = str | int | float | bool | None | list["JSONValue"] | dict[str, "JSONValue"]
"""A value JSON can hold: what a run directory stores."""


class ConfigError(SgdaError):
    """A configuration that cannot run (unknown method, sizes that do not fit, a run directory that
    belongs to another configuration). Raised before any work starts."""


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """Sizes and hyper-parameters of a run; the defaults are the paper's setup.

    Fields:
        methods, seeds: what to compare (names registered in ``methods.METHODS``), and the seeds to
            repeat it with.
        initial_episodes: expert episodes from the prior before the first round (paper: 200).
        rounds: aggregation rounds n (paper: 2). With 0, the run evaluates the initial learner alone (a
            reference run) and no method runs.
        samples, selected: k conditions sampled and m selected per round (paper: 200 and 100).
        test_episodes, test_min_per_cell: the test set's size and the number of episodes every expert cell
            gets by rejection sampling (paper: 500 and 20).
        test_max_draws: prior draws after which rejection sampling gives up on a cell (reported).
        test_chunk: episodes per test-set job.
        test_seed: the test set's seed (one test set for every seed of the run).
        learner, sampling: the behaviour-cloning learner's options and the sampling step's (shared by
            the methods that sample).
        options: the methods' own options (their ``Options`` classes, ``sgda_spec.sgda.options``) by
            field name, e.g. ``{"gate_quantile": 0.1}``; those absent are at their defaults. Only the
            options of the methods that run are kept (a method's rounds get its :meth:`options_of`).
    """

    methods: tuple[str, ...] = PAPER_METHODS
    seeds: tuple[int, ...] = (0,)
    initial_episodes: int = 200
    rounds: int = 2
    samples: int = 200
    selected: int = 100
    test_episodes: int = 500
    test_min_per_cell: int = 20
    test_max_draws: int = 4000
    test_chunk: int = 250
    test_seed: int = 0
    learner: BCConfig = field(default_factory=BCConfig)
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        if not self.methods:
            raise ConfigError("no methods given")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ConfigError(f"unknown method(s) {', '.join(unknown)}; known: {', '.join(METHODS.names())}")
        declaring = {f: c for c in self._option_classes() for f in _field_names(c)}
        kept: dict[str, Any] = {}
        for cls in dict.fromkeys(declaring.values()):
            kept |= non_default(cls, self.options)
        # The options of the methods that run, at other values than their defaults: equal
        # configurations run alike.
        object.__setattr__(self, "options", kept)
        for cls in dict.fromkeys(declaring.values()):
            try:
                make(cls, kept)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
        if len(set(self.methods)) != len(self.methods):
            raise ConfigError(f"methods repeat: {', '.join(self.methods)}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or any(s < 0 for s in self.seeds):
            raise ConfigError(f"seeds must be distinct non-negative integers, got {list(self.seeds)}")
        for name in ("initial_episodes", "samples", "selected", "test_episodes", "test_chunk"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name.replace('_', ' ')} must be at least 1, got {getattr(self, name)}")
        if self.rounds < 0 or self.test_min_per_cell < 0 or self.test_seed < 0:
            raise ConfigError("rounds, test min per cell and test seed must be >= 0")
        if self.selected > self.samples:
            raise ConfigError(f"cannot select m={self.selected} of k={self.samples} samples: m must be <= k")
        if self.test_max_draws < self.test_episodes:
            raise ConfigError(
                f"test max draws ({self.test_max_draws}) must be at least "
                f"the test set size ({self.test_episodes})"
            )

    @property
    def arms(self) -> tuple[str, ...]:
        """The methods that run (none without rounds)."""
        return self.methods if self.rounds > 0 else ()

    @property
    def learners(self) -> tuple[str, ...]:
        """Every learner the run evaluates: the initial one, then one per method that runs."""
        return (INITIAL, *self.arms)

    def _option_classes(self) -> list[type]:
        return [cls for m in self.methods if (cls := declared(METHODS.get(m))) is not None]

    def options_of(self, method: Method) -> Any:
        """``method``'s own options in this configuration (an instance of its ``Options``), or None."""
        cls = declared(method)
        return None if cls is None else make(cls, self.options)

    def to_json(self) -> dict[str, JSONValue]:
        values = asdict(self)
        own = values.pop("options")
        out: dict[str, Any] = store.to_jsonable(values)
        # The methods' own options sit with the sampling options (where run directories have them), at
        # other values than their defaults only: adding an option to a method changes no identity.
        for cls in self._option_classes():
            out["sampling"].update(store.to_jsonable(non_default(cls, own)))
        # Sampling and learner options added after runs existed stay out at their default: those runs'
        # identity (and default directory name) does not change.
        for name, options in (("sampling", self.sampling), ("learner", self.learner)):
            defaults = type(options)()
            for option in fields(options):
                if option.metadata.get("omit_default") and getattr(options, option.name) == getattr(
                    defaults, option.name
                ):
                    del out[name][option.name]
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, JSONValue]) -> ExperimentConfig:
        values: dict[str, Any] = dict(data)
        values["methods"] = tuple(values["methods"])
        values["seeds"] = tuple(values["seeds"])
        learner = dict(values["learner"])
        learner["hidden"] = tuple(learner["hidden"])
        values["learner"] = BCConfig(**learner)
        shared = {f.name for f in fields(SamplingConfig)}
        sampling = dict(values["sampling"])
        values["sampling"] = SamplingConfig(**{k: v for k, v in sampling.items() if k in shared})
        values["options"] = {k: v for k, v in sampling.items() if k not in shared}
        return cls(**values)


def _field_names(cls: type) -> list[str]:
    return [f.name for f in fields(cls)]


@dataclass(frozen=True)
class Problem:
    """What a run is about, in a form every worker process can rebuild.

    Fields:
        environment: builds the environment (must pickle, e.g. a module-level function or a
            functools.partial of one, when the run uses worker processes).
        specification: builds the specification (same requirement). Every job calls both, so they
            must build the same thing every time: capture a spec's text, not its path.
        description: JSON-serialisable identity of the problem (simulator, expert, maneuver, spec
            text, ...), stored in the run directory: resuming with a different one is refused.
        action_columns: the action columns the learner learns (all when None); the environment fills
            the others (e.g. the expert's steer).
        path_unit: what the trajectories' paths measure (DTW distances are in this unit), for reports.
        learner: how the run trains its policies (None: behaviour cloning of the built-in MLP with
            the configuration's ``learner`` options, ``learner.MLPLearner``); its ``identity`` is
            stored with the run.
    """

    environment: Callable[[], Environment]
    specification: Callable[[], Specification]
    description: Mapping[str, JSONValue]
    action_columns: tuple[int, ...] | None = None
    path_unit: str = "m"
    learner: Learner | None = None
