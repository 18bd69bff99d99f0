"""Algorithm 1 for every method and seed, with the baselines, the test set, checkpoints and resume.

A run is a set of jobs over one run directory: the test set (drawn in chunks), the initial data set
and learner of each seed (shared by every method of that seed), one job per (seed, method) that runs
the aggregation rounds, and one evaluation per learner. Every random choice comes from a stream derived
from the seed and the job's position (seed, method, round, purpose), never from shared state, so a job
gives the same result whichever process runs it and whenever it runs. Each round ends with a checkpoint
directory that appears atomically; an interrupted run resumes from the last completed round of every
job and ends with the same results as an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from . import store
from ._seeds import derive_seed, episode_seeds, generator
from .config import INITIAL, ConfigError, ExperimentConfig, Problem
from .environment import Driver, Environment, Expert, Shadowed, Trajectory, rollouts
from .layout import RunLayout
from .learner import LearnedPolicy, Learner, MLPLearner
from .methods import Choice, Demonstrated, Method, Previous, Round, streams_of
from .metrics import dtw_distances, l1_loss, outcome_matching
from .outcomes import Specification, cell_count, classify
from .progress import JobReporter
from .results import Evaluation, PoolEntry, RoundComposition, RoundState
from .space import Value

__all__ = [
    "INITIAL",
    "Arm",
    "ConfigError",
    "EvaluateLearner",
    "ExperimentConfig",
    "InitialData",
    "Job",
    "JobKey",
    "Planner",
    "Problem",
    "TestAssemble",
    "TestChunk",
    "derive_seed",
    "episode_seeds",
    "generator",
    "job_inputs",
    "round_compositions",
    "test_selection",
]

R = TypeVar("R")


@dataclass(frozen=True)
class _Context:
    problem: Problem
    config: ExperimentConfig
    root: str
    methods: Mapping[str, Method] = field(default_factory=dict)
    """The configured methods that run, resolved by the caller: workers need not know the registry."""

    @property
    def path(self) -> Path:
        return Path(self.root)

    @property
    def layout(self) -> RunLayout:
        """Where every file of the run directory lives (the jobs build no path themselves)."""
        return RunLayout(self.root)


# ---------------------------------------------------------------------------------------------------
# Shared pieces of the jobs


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def add(self, phase: str, seconds: float) -> None:
        self.seconds[phase] = self.seconds.get(phase, 0.0) + seconds

    def run(self, phase: str, fn: Callable[[], R]) -> R:
        start = time.perf_counter()
        try:
            return fn()
        finally:
            self.add(phase, time.perf_counter() - start)


def _demonstrate(
    env: Environment,
    conditions: Sequence[Mapping[str, Value]],
    seeds: Sequence[int],
    driver: Driver | Shadowed = Expert.DEMONSTRATION,
) -> list[Trajectory]:
    """The expert's answers under the chosen conditions, its training demonstrations or its labels on
    the states of a shadowed driver's episodes: the only place the loop spends expert budget."""
    return rollouts(env, driver, conditions, seeds)


def _pack(episodes: Sequence[Trajectory]) -> dict[str, np.ndarray]:
    """A round's training data: every row of a demonstration; of a shadowed episode the labelled rows
    (``lengths`` counts them per episode), with the action executed there (``executed``) and whether
    the expert's was (``expert_acted``)."""
    shadows = [e.shadow for e in episodes]
    if not any(shadows):
        return store.pack_episodes(episodes)
    if not all(shadows):
        raise ValueError("a round's episodes are all shadowed or none is")
    rows = [e.labelled() for e in episodes]
    return {
        "lengths": np.array([obs.shape[0] for obs, _ in rows], dtype=np.int64),
        "observations": np.concatenate([obs for obs, _ in rows]).astype(np.float64),
        "actions": np.concatenate([act for _, act in rows]).astype(np.float64),
        "executed": np.concatenate([s.executed[s.labelled] for s in shadows if s]).astype(np.float64),
        "expert_acted": np.concatenate([s.expert_acted[s.labelled] for s in shadows if s]),
    }


def _shadow_fields(choice: Choice, episodes: Sequence[Trajectory]) -> dict[str, object]:
    """What a shadowed round's state records beside a demonstrated one's."""
    if not isinstance(choice.driver, Shadowed):
        raise ValueError("the round's expert demonstrated: nothing was shadowed")
    shadows = [e.shadow for e in episodes if e.shadow is not None]
    return {
        "expert_acted_steps": sum(int(np.count_nonzero(s.expert_acted)) for s in shadows),
        "labelled_from": [int(np.argmax(s.labelled)) if s.labelled.any() else None for s in shadows],
        "beta": choice.driver.beta,
        "estimated_expert_cells": choice.expert_cells,
    }


def learner_of(problem: Problem, config: ExperimentConfig) -> Learner:
    """The problem's own learner, else the MLP with the configuration's learner options."""
    return problem.learner if problem.learner is not None else MLPLearner(config.learner)


def _load_policy(ctx: _Context, path: Path) -> LearnedPolicy:
    return learner_of(ctx.problem, ctx.config).policy_from_bytes(store.read_bytes(path))


def _train(
    ctx: _Context,
    prefix: str,
    data: Sequence[dict[str, np.ndarray]],
    seed: int,
    timer: _Timer,
    reporter: JobReporter,
) -> LearnedPolicy:
    observations = np.concatenate([d["observations"] for d in data])
    actions = np.concatenate([d["actions"] for d in data])
    stage = f"{prefix}training on {observations.shape[0]} pairs, epoch"

    def progress(epoch: int, total: int) -> None:
        reporter.progress(stage, epoch, total)

    learner = learner_of(ctx.problem, ctx.config)
    reporter.progress(stage, 0, ctx.config.learner.epochs if ctx.problem.learner is None else 0)
    start = time.perf_counter()
    policy = learner.fit(
        observations, actions, seed=seed, columns=ctx.problem.action_columns, progress=progress
    )
    timer.add("training", time.perf_counter() - start)
    return policy


def _composition(cells: np.ndarray, n_cells: int) -> list[int]:
    return [int(c) for c in np.bincount(np.asarray(cells, dtype=np.int64), minlength=n_cells)]


def _state(**fields: object) -> RoundState:
    # Through JSON, so that the state read back by a resumed run is the one written.
    return RoundState.from_json(store.to_jsonable(fields))


def _write_round(path: Path, data: dict[str, np.ndarray], policy: LearnedPolicy, state: RoundState) -> None:
    with store.checkpoint(path) as tmp:
        store.write_arrays(tmp / RunLayout.DATA, data)
        store.write_bytes(tmp / RunLayout.MODEL, policy.to_bytes())
        store.write_json(tmp / RunLayout.STATE, state.to_json())


# ---------------------------------------------------------------------------------------------------
# Jobs. Each takes a picklable context, writes its results atomically and reports to ``reporter``.


def job_initial(ctx: _Context, seed: int, *, reporter: JobReporter) -> None:
    """The seed's initial data set (expert demonstrations from the prior) and the learner trained on it."""
    env, spec = ctx.problem.environment(), ctx.problem.specification()
    timer = _Timer()
    rng = generator(seed, "initial")
    conditions = env.space.sample(rng, ctx.config.initial_episodes)
    seeds = episode_seeds(rng, len(conditions))
    reporter.progress(f"{len(conditions)} expert demonstrations")
    demos = timer.run("expert episodes", lambda: _demonstrate(env, conditions, seeds))
    outcomes = timer.run("classification", lambda: classify(spec, demos))
    data = store.pack_episodes(demos)
    policy = _train(ctx, "", [data], derive_seed(seed, "initial", "train"), timer, reporter)
    state = _state(
        conditions=conditions,
        seeds=seeds,
        expert_cells=outcomes.cells,
        expert_queries=len(demos),
        composition=_composition(outcomes.cells, cell_count(spec)),
        training_loss=policy.training_loss,
        timings=timer.seconds,
        expert_steps=int(data["lengths"].sum()),
        expert_robustness=outcomes.always,
    )
    _write_round(ctx.layout.initial(seed), data, policy, state)


def _pool_fields(pool: Any, index: np.ndarray | None, n_cells: int) -> dict[str, object]:
    if pool is None:
        return {}
    cells = np.array([s.cell for s in pool.samples], dtype=np.int64)
    entries = [
        PoolEntry(conditions=s.conditions, seed=s.seed, cell=s.cell, origin=s.origin, robustness=s.robustness)
        for s in pool.samples
    ]
    return {
        "pool": [e.to_json() for e in entries],
        "pool_composition": _composition(cells, n_cells),
        "attempts": pool.attempts,
        "selected": index,
    }


def _arm_round(
    ctx: _Context,
    env: Environment,
    spec: Specification,
    method: Method,
    r: Round,
    data: Sequence[dict[str, np.ndarray]],
) -> None:
    """Round ``r`` of ``method``: its pool and selection, the expert's answers, the new learner."""
    n_cells = cell_count(spec)
    timer = _Timer()
    start = time.perf_counter()
    pool = method.pool(r)
    if pool is not None:
        elapsed = time.perf_counter() - start
        timer.add("learner episodes", pool.rollout_seconds)
        timer.add("sampler", pool.sampler_seconds)
        timer.add("classification", max(0.0, elapsed - pool.sampler_seconds - pool.rollout_seconds))
    choice = method.select(r, pool)
    shadowed = isinstance(choice.driver, Shadowed)
    how = "episodes shadowed by the expert" if shadowed else "expert demonstrations"
    r.reporter.progress(f"round {r.index + 1}: {len(choice.conditions)} {how}")
    demos = timer.run(
        "expert episodes", lambda: _demonstrate(env, choice.conditions, choice.seeds, choice.driver)
    )
    expert = timer.run("classification", lambda: classify(spec, demos))
    new_data = _pack(demos)
    new_policy = _train(
        ctx,
        f"round {r.index + 1}: ",
        [*data, new_data],
        r.derived_seed("train"),
        timer,
        r.reporter,
    )
    state = _state(
        round=r.index,
        **_pool_fields(pool, choice.index, n_cells),
        conditions=choice.conditions,
        seeds=choice.seeds,
        expert_cells=expert.cells,
        learner_cells=choice.learner_cells,
        expert_queries=len(demos),
        composition=_composition(expert.cells, n_cells),
        training_loss=new_policy.training_loss,
        timings=timer.seconds,
        expert_steps=int(new_data["lengths"].sum()),
        **(_shadow_fields(choice, demos) if shadowed else {"expert_robustness": expert.always}),
    )
    _write_round(ctx.layout.round(r.seed, method.name, r.index), new_data, new_policy, state)
    pool_text = f"learner cells of the pool {state.pool_composition}, " if state.pool is not None else ""
    cells_text = (
        f"cells of the shadowed episodes {state.composition}, {state.expert_steps} labelled steps"
        if shadowed
        else f"expert cells of the selected {state.composition}"
    )
    r.reporter.line(
        f"round {r.index + 1}/{ctx.config.rounds} done in {sum(timer.seconds.values()):.0f} s: {pool_text}"
        f"{cells_text}"
    )


def _demonstrated(
    conditions: list[dict[str, Value]], cells: list[int], robustness: list[list[float | None]] | None
) -> Demonstrated:
    """What the expert showed so far; robustness None when a state file predates its recording."""
    return Demonstrated(
        tuple(conditions),
        np.array(cells, dtype=np.int64),
        None
        if robustness is None
        else np.array([[np.inf if v is None else v for v in row] for row in robustness], dtype=float),
    )


def job_arm(ctx: _Context, seed: int, method: Method, *, reporter: JobReporter) -> None:
    """All aggregation rounds of one method, resuming after the last completed round."""
    env, spec = ctx.problem.environment(), ctx.problem.specification()
    initial = ctx.layout.initial(seed)
    data = [store.read_arrays(initial / RunLayout.DATA)]
    policy = _load_policy(ctx, initial / RunLayout.MODEL)
    first = RoundState.from_json(store.read_json(initial / RunLayout.STATE))
    shown, shown_cells = list(first.conditions), list(first.expert_cells)
    shown_robustness = first.expert_robustness
    previous: Previous | None = None
    config = ctx.config
    for index in range(config.rounds):
        path = ctx.layout.round(seed, method.name, index)
        if not store.complete(path):
            r = Round(
                method=method.name,
                seed=seed,
                index=index,
                environment=env,
                spec=spec,
                policy=policy,
                samples=config.samples,
                selected=config.selected,
                sampling=config.sampling,
                options=config.options_of(method),
                previous=previous,
                reporter=reporter,
                streams=streams_of(method),
                rounds=config.rounds,
                initial=config.initial_episodes,
                demonstrated=_demonstrated(shown, shown_cells, shown_robustness),
            )
            _arm_round(ctx, env, spec, method, r, data)
        state = RoundState.from_json(store.read_json(path / RunLayout.STATE))
        data.append(store.read_arrays(path / RunLayout.DATA))
        policy = _load_policy(ctx, path / RunLayout.MODEL)
        if state.beta is None:  # the expert drove this round's episodes itself
            shown += state.conditions
            shown_cells += state.expert_cells
            found = state.expert_robustness
            shown_robustness = None if shown_robustness is None or found is None else shown_robustness + found
        if state.learner_cells is not None:
            expert_cells = state.expert_cells
            if state.estimated_expert_cells is not None:
                expert_cells = state.estimated_expert_cells
            previous = Previous(
                np.array(expert_cells, dtype=np.int64), np.array(state.learner_cells, dtype=np.int64)
            )


def _aimed(pool: Sequence[PoolEntry]) -> np.ndarray | None:
    """(cell aimed at, cell reached) of every pool sample aimed at a cell, from its origin ("cell:j"
    or, from the Bayesian sampler, "cell:j#n"); None when no sample was aimed at a cell."""
    pairs = [
        (int(key.removeprefix("cell:")), entry.cell)
        for entry in pool
        if (key := entry.origin.partition("#")[0]).startswith("cell:")
    ]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2) if pairs else None


def round_compositions(
    root: str | Path, problem: Problem, config: ExperimentConfig, n_cells: int
) -> dict[str, dict[str, list[RoundComposition]]]:
    """The training composition of every learner of ``config`` in the run directory ``root``, per seed
    (as text) and round, from the rounds' state files (``initial``: each seed's initial data set)."""
    layout = RunLayout(root)

    def composition(path: Path) -> RoundComposition:
        state = RoundState.from_json(store.read_json(path / RunLayout.STATE))
        cells = state.learner_cells
        aimed = _aimed(state.pool or [])
        return RoundComposition(
            round=state.round,
            pool=state.pool_composition,
            selected_learner=None if cells is None else _composition(np.array(cells), n_cells),
            selected_expert=state.composition,
            aimed=None if aimed is None else _composition(aimed[:, 0], n_cells),
            hits=None if aimed is None else _composition(aimed[aimed[:, 0] == aimed[:, 1], 0], n_cells),
        )

    out: dict[str, dict[str, list[RoundComposition]]] = {}
    for learner in config.learners:
        per_seed: dict[str, list[RoundComposition]] = {}
        for seed in config.seeds:
            paths = layout.checkpoints(seed, learner, config.rounds)
            per_seed[str(seed)] = [composition(p) for p in (paths if learner == INITIAL else paths[1:])]
        out[learner] = per_seed
    return out


# Test set ------------------------------------------------------------------------------------------


def job_test_chunk(ctx: _Context, index: int, *, reporter: JobReporter) -> None:
    """One chunk of prior draws for the test set, driven by the unperturbed expert."""
    env, spec = ctx.problem.environment(), ctx.problem.specification()
    timer = _Timer()
    rng = generator(ctx.config.test_seed, "test", index)
    conditions = env.space.sample(rng, ctx.config.test_chunk)
    seeds = episode_seeds(rng, len(conditions))
    reporter.progress(f"{len(conditions)} expert episodes")
    episodes = timer.run("expert episodes", lambda: rollouts(env, Expert.REFERENCE, conditions, seeds))
    outcomes = timer.run("classification", lambda: classify(spec, episodes))
    arrays, summary = ctx.layout.chunk(index)
    arrays.parent.mkdir(exist_ok=True)
    store.write_arrays(arrays, store.pack_episodes(episodes, paths=True) | {"cells": outcomes.cells})
    store.write_json(
        summary, {"conditions": conditions, "seeds": seeds, "cells": outcomes.cells, "timings": timer.seconds}
    )


def test_selection(cells: np.ndarray, *, size: int, min_per_cell: int, n_cells: int) -> np.ndarray:
    """Indices (in draw order) of the test set among prior draws ``cells``: the first ``min_per_cell``
    draws of every cell (fewer where fewer exist), then the earliest other draws up to ``size``."""
    cells = np.asarray(cells, dtype=np.int64)
    reserved = np.zeros(cells.size, dtype=bool)
    for cell in range(n_cells):
        reserved[np.flatnonzero(cells == cell)[:min_per_cell]] = True
    free = np.flatnonzero(~reserved)[: max(0, size - int(reserved.sum()))]
    return np.sort(np.concatenate([np.flatnonzero(reserved), free]))


def _test_complete(cells: np.ndarray, config: ExperimentConfig, n_cells: int) -> bool:
    if cells.size >= config.test_max_draws:
        return True
    counts = np.bincount(cells, minlength=n_cells)
    return cells.size >= config.test_episodes and bool(np.all(counts >= config.test_min_per_cell))


def job_test_assemble(ctx: _Context, chunks: int, *, reporter: JobReporter) -> None:
    """The test set from the first ``chunks`` chunks; frees the chunks' episode payloads afterwards."""
    spec = ctx.problem.specification()
    n_cells = cell_count(spec)
    summaries = [store.read_json(ctx.layout.chunk(i)[1]) for i in range(chunks)]
    cells = np.concatenate([np.array(s["cells"], dtype=np.int64) for s in summaries])
    index = test_selection(
        cells, size=ctx.config.test_episodes, min_per_cell=ctx.config.test_min_per_cell, n_cells=n_cells
    )
    per_chunk = ctx.config.test_chunk
    observations, actions, paths, lengths = [], [], [], []
    for i in range(chunks):
        wanted = [j - i * per_chunk for j in index if i * per_chunk <= j < (i + 1) * per_chunk]
        if not wanted:
            continue
        arrays = store.read_arrays(ctx.layout.chunk(i)[0])
        obs = store.split_rows(arrays["observations"], arrays["lengths"])
        act = store.split_rows(arrays["actions"], arrays["lengths"])
        pth = store.split_rows(arrays["paths"], arrays["lengths"])
        for j in wanted:
            observations.append(obs[j])
            actions.append(act[j])
            paths.append(pth[j])
            lengths.append(obs[j].shape[0])
    conditions = [summaries[j // per_chunk]["conditions"][j % per_chunk] for j in index]
    seeds = [summaries[j // per_chunk]["seeds"][j % per_chunk] for j in index]
    all_counts = np.bincount(cells, minlength=n_cells)
    test_cells = cells[index]
    counts = np.bincount(test_cells, minlength=n_cells)
    test_arrays, test_summary = ctx.layout.test_set
    store.write_arrays(
        test_arrays,
        {
            "observations": np.concatenate(observations),
            "actions": np.concatenate(actions),
            "paths": np.concatenate(paths),
            "lengths": np.array(lengths, dtype=np.int64),
            "cells": test_cells,
        },
    )
    store.write_json(
        test_summary,
        {
            "conditions": conditions,
            "seeds": seeds,
            "cells": test_cells,
            "counts": counts,
            "draws": int(cells.size),
            "draw_counts": all_counts,
            "short_cells": [c for c in range(n_cells) if counts[c] < ctx.config.test_min_per_cell],
            "unreached_cells": [c for c in range(n_cells) if all_counts[c] == 0],
        },
    )
    for payload in ctx.layout.chunk_payloads():
        store.remove(payload)


# Evaluation ----------------------------------------------------------------------------------------


def job_evaluate(ctx: _Context, seed: int, learner: str, *, reporter: JobReporter) -> None:
    """A learner against the expert on the test set: outcome matching, DTW, L1, confusion."""
    env, spec = ctx.problem.environment(), ctx.problem.specification()
    n_cells = cell_count(spec)
    timer = _Timer()
    policy = _load_policy(ctx, ctx.layout.trained(seed, learner, ctx.config.rounds) / RunLayout.MODEL)
    test_arrays, test_summary = ctx.layout.test_set
    meta = store.read_json(test_summary)
    arrays = store.read_arrays(test_arrays)
    reporter.progress(f"evaluating on {len(meta['seeds'])} test episodes")
    episodes = timer.run("learner episodes", lambda: rollouts(env, policy, meta["conditions"], meta["seeds"]))
    outcomes = timer.run("classification", lambda: classify(spec, episodes))
    expert_cells = np.asarray(arrays["cells"], dtype=np.int64)
    matching = outcome_matching(expert_cells, outcomes.cells, n_cells)
    expert_paths = store.split_rows(arrays["paths"], arrays["lengths"])
    dtw = timer.run("metrics", lambda: dtw_distances(expert_paths, [e.path for e in episodes]))
    l1 = timer.run(
        "metrics",
        lambda: l1_loss(policy, arrays["observations"], arrays["actions"], ctx.problem.action_columns),
    )
    result = Evaluation.from_json(
        store.to_jsonable(
            {
                "learner": learner,
                "seed": seed,
                "outcome_matching": matching.overall,
                "per_cell": matching.per_cell,
                "counts": matching.counts,
                "confusion": matching.confusion,
                "dtw_mean": float(np.mean(dtw)),
                "dtw_median": float(np.median(dtw)),
                "dtw": dtw,
                "l1": l1,
                "learner_cells": outcomes.cells,
                "timings": timer.seconds,
            }
        )
    )
    store.write_json(ctx.layout.evaluation(seed, learner), result.to_json())


# ---------------------------------------------------------------------------------------------------
# Planning: which jobs are done, which can start


@dataclass(frozen=True)
class _Key:
    """A job key prints as its kind and fields, e.g. "arm:0:sgda"."""

    kind: ClassVar[str]

    def __str__(self) -> str:
        return ":".join([self.kind, *(str(getattr(self, f.name)) for f in fields(self))])


@dataclass(frozen=True)
class TestChunk(_Key):
    """Prior draws ``index`` of the test set, driven by the expert."""

    kind = "test:chunk"
    index: int


@dataclass(frozen=True)
class TestAssemble(_Key):
    """The test set, from the first chunks that hold enough of every cell."""

    kind = "test:assemble"


@dataclass(frozen=True)
class InitialData(_Key):
    kind = "initial"  # a seed's initial data set and learner
    seed: int


@dataclass(frozen=True)
class Arm(_Key):
    """Every round of one method for one seed."""

    kind = "arm"
    seed: int
    method: str


@dataclass(frozen=True)
class EvaluateLearner(_Key):
    kind = "eval"  # a learner of a seed on the test set
    seed: int
    learner: str


JobKey = TestChunk | TestAssemble | InitialData | Arm | EvaluateLearner
"""What a job computes; ``str(key)`` names it in progress and logs (e.g. "arm:0:sgda")."""


@dataclass(frozen=True)
class Job:
    """A unit of work: ``function(*args, reporter=...)`` computes ``key`` into the run directory. Jobs
    start in priority order, seed by seed (so the first seeds' results are complete early): a seed's
    initial data set, the test set, its arms most costly first, its evaluations."""

    key: JobKey
    priority: tuple[int, int, int]
    function: Callable[..., None]
    args: tuple[Any, ...]
    inputs: tuple[Path, ...] = ()
    """The run-directory files and directories the job reads, relative to the run directory (what a
    pure task receives: see ``_pure``); from :func:`job_inputs`."""

    @property
    def counted(self) -> bool:
        """Whether the job counts in the run's progress (test-set chunks are too many and too
        variable in number to count)."""
        return not isinstance(self.key, TestChunk)


def job_inputs(layout: RunLayout, key: JobKey, *, rounds: int, chunks: int = 0) -> tuple[Path, ...]:
    """What job ``key`` of a run of ``rounds`` rounds reads (the test set's assembly: its first ``chunks``
    chunks), relative to the run directory."""
    if isinstance(key, TestChunk | InitialData):
        found: list[Path] = []
    elif isinstance(key, TestAssemble):
        found = [path for i in range(chunks) for path in layout.chunk(i)]
    elif isinstance(key, Arm):
        # The initial step, and the method's rounds done so far (an arm resumes after the last one).
        found = [layout.initial(key.seed), layout.learner(key.seed, key.method)]
    else:
        found = [layout.trained(key.seed, key.learner, rounds), *layout.test_set]
    return tuple(layout.relative(path) for path in found)


class Planner:
    """The run's job graph, read from the run directory and updated as jobs finish."""

    def __init__(self, ctx: _Context, *, n_cells: int, lookahead: int) -> None:
        self.ctx = ctx
        self.n_cells = n_cells
        self.lookahead = max(1, lookahead)
        config = ctx.config
        self.max_chunks = math.ceil(config.test_max_draws / config.test_chunk)
        self.started: set[JobKey] = set()
        self.done: set[JobKey] = set()
        layout = ctx.layout
        # The chunks' summaries too: the report reads their timings.
        self.test_done = store.complete(*layout.test_set, *layout.chunk_summaries())
        self.chunk_cells: dict[int, np.ndarray] = {}
        if not self.test_done:
            for i in range(self.max_chunks):
                payload, summary = layout.chunk(i)
                if store.complete(payload, summary):
                    self.chunk_cells[i] = np.array(store.read_json(summary)["cells"], dtype=np.int64)
        for seed in config.seeds:
            if store.complete(layout.initial(seed)):
                self.done.add(InitialData(seed))
            for method in config.arms:
                if all(store.complete(layout.round(seed, method, r)) for r in range(config.rounds)):
                    self.done.add(Arm(seed, method))
            for learner in config.learners:
                if store.complete(layout.evaluation(seed, learner)):
                    self.done.add(EvaluateLearner(seed, learner))

    def _job(
        self, key: JobKey, priority: tuple[int, int, int], function: Callable[..., None], *args: Any
    ) -> Job:
        chunks = args[0] if isinstance(key, TestAssemble) else 0
        inputs = job_inputs(self.ctx.layout, key, rounds=self.ctx.config.rounds, chunks=chunks)
        return Job(key, priority, function, (self.ctx, *args), inputs)

    def _prefix(self) -> int:
        n = 0
        while n in self.chunk_cells:
            n += 1
        return n

    def _test_jobs(self) -> list[Job]:
        if self.test_done or TestAssemble() in self.started:
            return []
        prefix = self._prefix()
        cells = (
            np.concatenate([self.chunk_cells[i] for i in range(prefix)]) if prefix else np.zeros(0, np.int64)
        )
        if prefix and _test_complete(cells, self.ctx.config, self.n_cells):
            return [self._job(TestAssemble(), (0, 1, -1), job_test_assemble, prefix)]
        needed = max(
            math.ceil(self.ctx.config.test_episodes / self.ctx.config.test_chunk), prefix + self.lookahead
        )
        return [
            self._job(TestChunk(i), (0, 1, i), job_test_chunk, i)
            for i in range(min(needed, self.max_chunks))
            if i not in self.chunk_cells and TestChunk(i) not in self.started
        ]

    def ready(self) -> list[Job]:
        config = self.ctx.config
        jobs = self._test_jobs()
        for s, seed in enumerate(config.seeds):
            if InitialData(seed) not in self.done:
                jobs.append(self._job(InitialData(seed), (s, 0, 0), job_initial, seed))
                continue
            for name in config.arms:
                method = self.ctx.methods[name]
                if Arm(seed, name) not in self.done:
                    jobs.append(self._job(Arm(seed, name), (s, 2, -method.cost), job_arm, seed, method))
            if not self.test_done:
                continue
            for j, learner in enumerate(config.learners):
                key = EvaluateLearner(seed, learner)
                if key not in self.done and (learner == INITIAL or Arm(seed, learner) in self.done):
                    jobs.append(self._job(key, (s, 3, j), job_evaluate, seed, learner))
        return sorted((j for j in jobs if j.key not in self.started), key=lambda j: j.priority)

    def start(self, job: Job) -> None:
        self.started.add(job.key)

    def complete(self, job: Job) -> None:
        self.done.add(job.key)
        if isinstance(job.key, TestChunk):
            i = job.key.index
            self.chunk_cells[i] = np.array(
                store.read_json(self.ctx.layout.chunk(i)[1])["cells"], dtype=np.int64
            )
        elif isinstance(job.key, TestAssemble):
            self.test_done = True

    def evaluated_seeds(self) -> list[int]:
        """The seeds whose every learner has been evaluated."""
        learners = self.ctx.config.learners
        return [
            s for s in self.ctx.config.seeds if all(EvaluateLearner(s, m) in self.done for m in learners)
        ]

    def remaining(self) -> int:
        """Counted jobs left to run (see :attr:`Job.counted`)."""
        config = self.ctx.config
        total = 1 + len(config.seeds) * (1 + len(config.arms) + len(config.learners))
        done = sum(1 for key in self.done if not isinstance(key, TestChunk)) + (1 if self.test_done else 0)
        return total - done

    @property
    def finished(self) -> bool:
        config = self.ctx.config
        # Every step, not the evaluations alone: a checkpoint damaged after its learner was evaluated
        # is recomputed too.
        steps = all(
            InitialData(seed) in self.done and all(Arm(seed, m) in self.done for m in config.arms)
            for seed in config.seeds
        )
        return self.test_done and len(self.evaluated_seeds()) == len(config.seeds) and steps
