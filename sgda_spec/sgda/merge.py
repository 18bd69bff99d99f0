"""``sgda-spec report RUN_OR_RESULTS... [--out DIR]``: one report over several runs of one experiment.

    sgda-spec report runs/straight-a runs/straight-b --out report-straight/
    sgda-spec report docs/results/autopilot-straight/*.json           # the merged report.md on stdout
    sgda-spec report runs/straight --json docs/results/autopilot-straight/seeds-0-4.json

Seeds run separately (in other run directories, on other days or machines) and methods run in
separate run directories on the same seeds merge into one :class:`Results`, with the statistics
recomputed over every seed. Only results of one experiment merge: the same problem (simulator and spec
fingerprints included, unless ``--allow-code-change`` and the test episodes agree bit for bit),
configuration apart from the seeds and methods, spec cells and test set;
a seed of a learner found in two inputs must have the same numbers in both: bit for bit when both
inputs were computed on machines of the same fingerprints, and when their fingerprints differ (e.g. a
run extended on an AMD machine with methods that an Intel machine's results lack, on the same seeds)
exactly in cells, counts, outcome rates and compositions and within ``reproducibility.TRAINED_RTOL``
(1e-5 relative) in the floats that come from training (DTW, L1): such seeds keep the numbers of the
input named first and are listed in the merged results' ``low_bit_differences``, and the merged results
list both machines' fingerprints. A seed refused names the learner, the field, both values and the
fingerprint fields that differ. Every file read is checked against its SHA-256 (the
``results.json.sha256`` sidecar runs and this command write).

Trainings of the paper's size on other MKL code paths drift further apart than low bits (measured: an
AMD and an Intel machine's initial learners differ by up to half a point of outcome matching on a
third of the seeds): their results are other samples of the same experiment, not the same results.
``--across-machines`` (``across_machines=True``) merges them anyway where that is the intent, e.g.
methods added on one machine to seeds whose paper methods ran on another: a seed found in two inputs
whose fingerprints differ keeps the first input's numbers whatever the difference, every such seed is
listed with its differences in ``machine_drift``, and the report says that the methods an input
added on those seeds started from its own machine's learners (paired with the others by seed: the
same initial data set and test set, an initial learner that differs by the drift). Inputs of the same
fingerprint must still agree bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import store
from ._statistics import statistics
from .config import INITIAL, ConfigError
from .layout import RunLayout
from .report import _comparisons
from .reproducibility import TRAINED_FIELDS, TRAINED_RTOL, Difference, differences, fingerprint_differences
from .results import MethodResults, Results, RoundComposition, SeedResult
from .runner import FINGERPRINT_SUFFIX

__all__ = ["MergeError", "load", "merge", "read_checked_json"]


class MergeError(ConfigError):
    """Results that cannot be merged (or read); the message names the file."""


def results_file(path: Path) -> Path:
    """The results.json a path names: the file itself, or a run directory's report/results.json."""
    if path.is_dir():
        inside = RunLayout(path).report / RunLayout.RESULTS
        alone = path / RunLayout.RESULTS  # a report directory (sgda-spec report --out)
        return inside if inside.exists() or not alone.exists() else alone
    return path


def read_checked_json(file: Path, *, missing_hint: str = "") -> Any:
    """The JSON in ``file``, checked against its SHA-256; raises MergeError naming the file (damaged,
    missing, unreadable or not JSON)."""
    try:
        return store.read_json(file)
    except store.DamagedFile as exc:
        raise MergeError(f"{file}: {exc.reason}") from None
    except FileNotFoundError:
        raise MergeError(f"{file}: no such file{missing_hint}") from None
    except (OSError, ValueError) as exc:
        raise MergeError(f"{file}: cannot read: {exc}") from None


def load(path: Path) -> Results:
    """The results in ``path`` (a results.json or a run directory), checked against their SHA-256;
    raises MergeError naming the file."""
    file = results_file(path)
    hint = " (run `sgda-spec experiment ... --report-only` to write it)" if path.is_dir() else ""
    if path.is_dir():
        try:  # as a run does: nothing of a run directory is read through a link (its report/ included)
            store.check_tree(path)
        except store.UnsafeEntry as exc:
            raise MergeError(f"{exc.filename}: {exc.reason}") from None
    data = read_checked_json(file, missing_hint=hint)
    try:
        return Results.from_json(data)
    except ConfigError as exc:
        raise MergeError(f"{file}: {exc}") from None
    except (TypeError, KeyError, AttributeError) as exc:
        kind = type(exc).__name__
        raise MergeError(f"{file}: not the results of an sgda-spec run ({kind}: {exc})") from None


def _code_fingerprints(results: Results) -> dict[str, Any]:
    """The problem's fingerprints of code or files (the simulator's source, the spec text)."""
    return {k: v for k, v in results.problem.items() if k.endswith(FINGERPRINT_SUFFIX)}


def _is_spec_field(name: str) -> bool:
    return name.startswith("spec")


def _identity(results: Results, *, code: bool) -> dict[str, Any]:
    """What two results must share to merge, part by part in the order a refusal names the first
    difference: the problem (its description, the simulator's fingerprints), the spec (its fingerprint,
    properties and cells), the configuration apart from the seeds and methods, the test set. The code
    fingerprints are left out unless ``code``."""
    config = results.config.to_json()
    config.pop("seeds")
    config.pop("methods")
    fingerprints = _code_fingerprints(results)
    problem = {k: v for k, v in results.problem.items() if code or k not in fingerprints}
    found: dict[str, Any] = {
        "problem": {k: v for k, v in problem.items() if not _is_spec_field(k)},
        "spec": {
            "problem": {k: v for k, v in problem.items() if _is_spec_field(k)},
            "properties": results.properties,
            "cells": [c.to_json() for c in results.cells],
        },
        "config": config,
        "test set": results.test_set.to_json(),
        "path unit": results.path_unit,
    }
    if results.episodes is not None:
        found["test episodes"] = {
            "sha256": results.episodes.test_set_sha256,
            "expert cells": results.episodes.expert_cells,
        }
    return json.loads(json.dumps(found))  # type: ignore[no-any-return]


def _first_difference(old: Any, new: Any, where: str) -> str | None:
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new), key=str):
            found = _first_difference(old.get(key), new.get(key), f"{where}.{key}")
            if found:
                return found
        return None
    if old == new:
        return None
    return f"{where.lstrip('.')}: {json.dumps(old)[:80]} there, {json.dumps(new)[:80]} here"


def _check_same_experiment(named: Sequence[tuple[str, Results]], *, allow_code_change: bool) -> None:
    first_name, first = named[0]
    if allow_code_change and not all(r.episodes is not None for _, r in named):
        name = next(name for name, r in named if r.episodes is None)
        raise MergeError(
            f"{name}: --allow-code-change needs every input's test episodes (results written "
            "before they were recorded: rebuild it with --report-only)"
        )
    reference = _identity(first, code=not allow_code_change)
    for name, results in named[1:]:
        found = _identity(results, code=not allow_code_change)
        # In a fixed order, what the experiment is before what it computed: another problem or spec is
        # named as such, not by the test set it drew differently; the configuration before the test
        # set, so a run whose test set was drawn from another --test-seed is reported by that option.
        for part in [*reference, *(k for k in found if k not in reference)]:
            if part == "test episodes" and (part not in reference or part not in found):
                continue  # older results without per-episode outcomes: the test set summary still compares
            where = "" if part == "spec" else part
            difference = _first_difference(reference.get(part), found.get(part), where)
            if difference:
                codes = (_code_fingerprints(first), _code_fingerprints(results))
                changed = _first_difference(*codes, "problem")
                cause = f", after a code change ({changed})" if changed and part == "test episodes" else ""
                raise MergeError(
                    f"{name}: not the same experiment as {first_name}: the {part} differs "
                    f"({difference}){cause}"
                )


_COMPUTED = ("label", "seeds", "summary", "confusion")
"""The MethodResults fields a merge recomputes; every other field is merged as it is: per seed when
it is a dict keyed by seed (training composition, expert queries, and whatever a later version adds),
else it must be the same in every input."""


_TRAINED = ", ".join(sorted(TRAINED_FIELDS))


@dataclasses.dataclass
class _Learner:
    """One learner's seeds gathered from every input."""

    label: str
    seeds: dict[str, SeedResult] = dataclasses.field(default_factory=dict)
    per_seed: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    shared: dict[str, Any] = dataclasses.field(default_factory=dict)
    cells: dict[str, str] = dataclasses.field(default_factory=dict)
    origin: dict[str, str] = dataclasses.field(default_factory=dict)
    confusions: list[np.ndarray] = dataclasses.field(default_factory=list)
    overlap: str | None = None
    fingerprints: dict[str, list[Any]] = dataclasses.field(default_factory=dict)
    low_bits: list[str] = dataclasses.field(default_factory=list)
    drift: list[str] = dataclasses.field(default_factory=list)
    across_machines: bool = False

    def _fields(self, name: str, entry: MethodResults) -> dict[str, dict[str, Any]]:
        """The entry's per-seed fields; checks its other fields against the first input's."""
        found: dict[str, dict[str, Any]] = {}
        for f in dataclasses.fields(MethodResults):
            value = getattr(entry, f.name)
            if f.name in _COMPUTED:
                continue
            by_seed = isinstance(value, dict) and set(value) <= set(entry.seeds)
            if (f.name in self.shared and by_seed) or (f.name in self.per_seed and not by_seed):
                raise MergeError(f"{name}: the {f.name} of {self.label} is keyed by seed in one input only")
            if by_seed:
                found[f.name] = value
            elif self.shared.setdefault(f.name, value) != value:
                raise MergeError(f"{name}: the {f.name} of {self.label} differs from the other inputs'")
        return found

    def add(self, name: str, learner: str, entry: MethodResults, results: Results) -> None:
        if entry.label != self.label:
            raise MergeError(f"{name}: {learner} is labelled {entry.label!r}, elsewhere {self.label!r}")
        cells = {} if results.episodes is None else results.episodes.learner_cells.get(learner, {})
        fields = self._fields(name, entry)
        added = False
        for seed, row in entry.seeds.items():
            mine = {field: values.get(seed) for field, values in fields.items()}
            if seed not in self.seeds:
                self.seeds[seed], self.origin[seed] = row, name
                self.fingerprints[seed] = results.fingerprints
                for field, value in mine.items():
                    self.per_seed.setdefault(field, {})[seed] = value
                if seed in cells:
                    self.cells[seed] = cells[seed]
                added = True
                continue
            theirs = {field: self.per_seed.get(field, {}).get(seed) for field in mine}
            if seed in cells and seed in self.cells:
                mine["test episodes' cells"], theirs["test episodes' cells"] = cells[seed], self.cells[seed]
            found = differences(self.seeds[seed].to_json() | theirs, row.to_json() | mine)
            if found:
                self._check_low_bits(name, seed, found, results.fingerprints)
            if seed in cells:
                self.cells.setdefault(seed, cells[seed])
            self.overlap = name
        if added:
            self.confusions.append(np.array(entry.confusion, dtype=np.int64))

    def _check_low_bits(self, name: str, seed: str, found: list[Difference], fingerprints: list[Any]) -> None:
        """Accepts (and notes) differences of the same seed in two inputs that only another machine's low
        bits explain; raises MergeError naming the first other difference and the fingerprints'."""
        fields = fingerprint_differences(self.fingerprints[seed], fingerprints)
        real = [d for d in found if not d.tolerated]
        if fields and not real:
            largest = max(found, key=lambda d: d.relative or 0.0)
            self.low_bits.append(
                f"{self.label} seed {seed}: {len(found)} trained values differ by at most "
                f"{largest.relative:.1e} relative ({largest.path}) between {self.origin[seed]} and {name}, "
                f"whose fingerprints differ in {', '.join(fields)}; the first one's numbers are kept"
            )
            return
        if fields and self.across_machines:
            self.drift.append(
                f"{self.label} seed {seed}: {len(real)} values differ beyond the low bits between "
                f"{self.origin[seed]} and {name} (first: {real[0]}), whose fingerprints differ in "
                f"{', '.join(fields)}; the first one's numbers are kept"
            )
            return
        why = (
            f"the fingerprints differ in {', '.join(fields)}, and results of other machines merge only where "
            f"trained floats ({_TRAINED}) alone differ, by at most {TRAINED_RTOL:g} relative (longer "
            "trainings on other code paths drift further apart: then they are other samples of the "
            "experiment, not the same results)"
            if fields
            else "the fingerprints are the same, so the same seed must give the same bits: were they "
            "computed with other code?"
        )
        raise MergeError(
            f"{name}: seed {seed} of {self.label} differs from the same seed in {self.origin[seed]} "
            f"({(real or found)[0]}): {why}"
        )

    def _confusion(self, order: list[str], expert_cells: list[int] | None, n_cells: int) -> np.ndarray:
        if expert_cells is not None and len(self.cells) == len(self.seeds):
            # From every episode: exact whatever the inputs overlapped in.
            confusion = np.zeros((n_cells, n_cells), dtype=np.int64)
            for seed in order:
                learned = np.array(self.cells[seed].split(), dtype=np.int64)
                np.add.at(confusion, (learned, np.asarray(expert_cells, dtype=np.int64)), 1)
            return confusion
        if self.overlap is not None:
            raise MergeError(
                f"{self.overlap}: a seed of {self.label} is in another input too, and without every "
                "episode's outcome (results written before they were kept) the confusion counts cannot be "
                "merged: rebuild these results with --report-only"
            )
        total: np.ndarray = np.sum(self.confusions, axis=0)
        return total

    def results(self, expert_cells: list[int] | None, n_cells: int) -> MethodResults:
        from .report import _summary

        order = sorted(self.seeds, key=int)
        seeds = {s: self.seeds[s] for s in order}
        per_seed = {
            field: {s: values[s] for s in order if values.get(s) is not None}
            for field, values in self.per_seed.items()
        }
        return MethodResults(
            label=self.label,
            seeds=seeds,
            summary=_summary(seeds, n_cells),
            confusion=self._confusion(order, expert_cells, n_cells).tolist(),
            **per_seed,
            **self.shared,
        )


def _union(groups: Iterable[Sequence[Any]]) -> list[Any]:
    out: list[Any] = []
    for group in groups:
        out += [item for item in group if item not in out]
    return out


def _compositions(named: Sequence[tuple[str, Results]]) -> dict[str, dict[str, list[RoundComposition]]]:
    """Every learner's training composition per seed; a seed found twice must have the same rounds."""
    out: dict[str, dict[str, list[RoundComposition]]] = {}
    for name, results in named:
        for learner, per_seed in results.compositions.items():
            gathered = out.setdefault(learner, {})
            for seed, rounds in per_seed.items():
                if gathered.setdefault(seed, rounds) != rounds:
                    raise MergeError(
                        f"{name}: the training composition of {learner}, seed {seed}, differs "
                        "from another input's (a different run of the same seed?)"
                    )
    return {learner: dict(sorted(out[learner].items(), key=lambda item: int(item[0]))) for learner in out}


def _code_changes(named: Sequence[tuple[str, Results]]) -> list[str]:
    """The code fingerprints that differ between the inputs, as the report lists them."""
    first_name, first = named[0]
    reference = _code_fingerprints(first)
    changes: list[str] = []
    for name, results in named[1:]:
        for key, value in _code_fingerprints(results).items():
            if value != reference.get(key):
                changes.append(f"{key} ({reference.get(key)} in {first_name}, {value} in {name})")
    return changes


def merge(
    named: Sequence[tuple[str, Results]], *, allow_code_change: bool = False, across_machines: bool = False
) -> Results:
    """One Results over ``named`` (name, results) pairs of one experiment; raises MergeError (naming the
    input) when they are of different experiments or disagree on a seed (beyond the low bits of trained
    floats when the inputs' fingerprints differ: see the module's docstring).

    ``allow_code_change`` merges results whose code fingerprints (simulator source, spec text) differ,
    provided everything else agrees, the test sets' episodes included (same conditions, seeds and
    expert cells, checked by their SHA-256): for a change that cannot alter the numbers, such as an
    import line. The differences are listed in ``changed_since``. ``across_machines``: see the module's
    docstring."""
    if not named:
        raise MergeError("nothing to merge")
    _check_same_experiment(named, allow_code_change=allow_code_change)
    first = named[0][1]
    learners: dict[str, _Learner] = {}
    for name, results in named:
        for learner, entry in results.methods.items():
            gathered = learners.setdefault(
                learner, _Learner(label=entry.label, across_machines=across_machines)
            )
            gathered.add(name, learner, entry, results)
    with_episodes = all(r.episodes is not None for _, r in named)
    expert = first.episodes.expert_cells if with_episodes and first.episodes is not None else None
    methods = {m: learners[m].results(expert, len(first.cells)) for m in learners}
    order = [m for m in methods if m == INITIAL] + [m for m in methods if m != INITIAL]
    methods = {m: methods[m] for m in order}
    seeds = sorted({int(s) for entry in methods.values() for s in entry.seeds})
    names = _union(r.config.methods for _, r in named)
    config = dataclasses.replace(first.config, seeds=tuple(seeds), methods=tuple(names))
    phases: dict[str, float] = {}
    for _, results in named:
        for phase, seconds in results.phase_seconds.items():
            phases[phase] = phases.get(phase, 0.0) + seconds
    episodes = None
    if expert is not None and first.episodes is not None:
        cells = {m: {s: learners[m].cells[s] for s in methods[m].seeds} for m in methods}
        episodes = dataclasses.replace(first.episodes, learner_cells=cells)
    merged = Results(
        problem=first.problem,
        config=config,
        properties=first.properties,
        cells=first.cells,
        test_set=first.test_set,
        methods=methods,
        sgda_vs=_comparisons(methods, config),
        phase_seconds=phases,
        configured_seeds=sorted({int(s) for _, r in named for s in (r.configured_seeds or r.config.seeds)}),
        changed_since=_union([*(r.changed_since for _, r in named), _code_changes(named)]),
        invocations=_union(r.invocations for _, r in named),
        path_unit=first.path_unit,
        fingerprints=_union(r.fingerprints for _, r in named),
        commits=_union(r.commits for _, r in named),
        episodes=episodes,
        sources=_union([*r.sources] or [name] for name, r in named),
        compositions=_compositions(named),
        # What earlier merges recorded stays recorded: a merged file merged again (docs, report of
        # one results file) must still say which seeds came from other machines.
        low_bit_differences=_union(
            [*(r.low_bit_differences for _, r in named), [x for m in methods for x in learners[m].low_bits]]
        ),
        machine_drift=_union(
            [*(r.machine_drift for _, r in named), [x for m in methods for x in learners[m].drift]]
        ),
    )
    return dataclasses.replace(merged, statistics=statistics(merged))


def merge_paths(
    paths: Sequence[Path], *, allow_code_change: bool = False, across_machines: bool = False
) -> Results:
    """The merged results of results files or run directories."""
    return merge(
        [(str(results_file(p)), load(p)) for p in paths],
        allow_code_change=allow_code_change,
        across_machines=across_machines,
    )
