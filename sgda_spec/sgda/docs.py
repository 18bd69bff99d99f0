"""``python -m sgda_spec.sgda.docs``: docs/results.md (its summary tables, reading and every comparison),
the README's paragraph of results and the forest plots, generated from the committed results.

    python -m sgda_spec.sgda.docs            # docs/results/ -> docs/results.md, README.md, docs/images/
    python -m sgda_spec.sgda.docs --check    # exit 1 if docs/results.md or the README is not what they give

The results directory (``docs/results``) holds:

- ``<setting>/*.json`` (each with its ``.sha256`` sidecar, as runs and ``sgda-spec report --json``
  write them; seeds or methods run apart): the setting's exploratory results, merged as ``sgda-spec
  report`` merges them;
- ``<setting>/confirmation/*.json`` (with sidecars): a pre-registered confirmation's results of the
  setting (other seeds, a fresh test set), merged among themselves and never pooled with the
  exploratory ones (their seeds must not overlap);
- ``learnability/``: not a setting; the ceilings ``python -m sim.learnability ceiling`` measured for a
  setting's problem and test set are shown as its reference.

Exploratory results are reported per setting with their whole family of comparisons
(:func:`_statistics.family`: the proposed method minus every other learner, every other method minus
each of the paper's baselines and the initial learner, on three metrics), each with its verdict by
the per-comparison rule (both 95% intervals on one side of 0) and after Holm's correction over the
setting's family, and counted across settings. A confirmation is reported in its own section with the
family it was pre-registered with, ``docs/preregistration.json`` (written before it runs, beside the
document ``docs/preregistration.md`` that argues it)::

    {"document": "preregistration.md", "commit": "<the commit that will run it>", "alpha": 0.05,
     "seeds": [10, 11, 12, 13, 14, 15, 16, 17, 18, 19],
     "hypotheses": [{"id": "H1a", "setting": "autopilot-right-frames20", "method": "sgda",
                     "baseline": "ind-props"}, ...],
     "pending": [{"id": "H2", "comparisons": 6, "rule": "preregistration.md, section 2"}]}

``pending`` (optional) holds comparisons the pre-registration fixes by a rule the exploratory results
have not applied yet: each counts in the family as p = 1 until an addendum names it as a hypothesis.
Each hypothesis reads "``method`` beats ``baseline`` in ``setting``" on ``metric`` (optional; default
``outcome_matching``, the primary endpoint), tested by a one-sided paired t over the pre-registered
seeds; Holm's step-down runs over the whole family at ``alpha``. A hypothesis without results on
exactly those seeds is shown as not tested and counts in the family as p = 1.

Nothing is typed by hand and nothing depends on the time or the machine the generator runs on: the
same files give the same text.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sgda_spec.files import atomic_file

from . import plots, stats
from ._references import LEARNABLE, Reference, above, below_bar, find_references, reference_lines
from ._statistics import (
    ALPHA,
    METRIC_NAMES,
    METRICS,
    PROPOSED,
    Tested,
    adjusted,
    bounds_text,
    family,
    holm_verdict,
    one_sided,
    p_text,
    points,
)
from .config import INITIAL
from .merge import MergeError, merge
from .merge import load as load_results
from .methods import PAPER_METHODS
from .report import cell_key, label_of, provenance_lines, tables
from .results import Results

__all__ = [
    "PAPER_SETTINGS",
    "Committed",
    "Confirmation",
    "Hypothesis",
    "Preregistration",
    "Setting",
    "load",
    "main",
    "read_preregistration",
    "render",
    "with_summary",
]

RESULTS = Path("docs/results")
OUT = Path("docs/results.md")
README = Path("README.md")
PREREGISTRATION = Path("docs/preregistration.json")
CONFIRMATION = "confirmation"
"""The subdirectory of a setting that holds its confirmation's results files."""
READING_START = "<!-- results-reading:start (python -m sgda_spec.sgda.docs writes this reading) -->"
READING_END = "<!-- results-reading:end -->"
FIGURES = Path("docs/images")
FIGURE_METRICS = {"outcome_matching": "overall", "rare_macro": "rare cells"}
"""The figures of SGDA minus each baseline: ``results-<metric>.png`` per metric, its name in the text."""
PAPER_SETTINGS = ("autopilot-straight", "autopilot-left", "autopilot-right", "student-straight")
"""The paper's four settings, in its order, each followed by its variants; other settings follow
alphabetically."""
LEARNABILITY = "learnability"
"""The learnability study's directory: not a setting; its ceilings are the settings' references."""
NOT_SETTINGS = (LEARNABILITY,)
PAPER_BASELINES = tuple(m for m in PAPER_METHODS if m != PROPOSED)
"""The paper's three baselines: the comparisons the paper's claim is about."""
FRESH = {
    True: "fresh (not the exploratory results')",
    False: "the exploratory results' (not fresh)",
    None: "not compared (no exploratory results with per-episode outcomes)",
}
EXIT_BAD_INPUT = 2


def _rank(name: str) -> int:
    """A setting's place: its paper setting's, for variants of it too (``autopilot-left-frames20``)."""
    found = (i for i, paper in enumerate(PAPER_SETTINGS) if name == paper or name.startswith(f"{paper}-"))
    return next(found, len(PAPER_SETTINGS))


def settings(root: Path) -> list[Path]:
    """The settings under ``root``: the paper's in its order, each followed by its variants, then the
    others alphabetically."""
    found = [p for p in root.iterdir() if p.is_dir() and p.name not in NOT_SETTINGS and any(p.glob("*.json"))]
    return sorted(found, key=lambda p: (_rank(p.name), p.name))


def shown_root(root: Path) -> str:
    """How the results directory is named in the text: its last two parts (``docs/results``), so the
    text does not depend on where the checkout is."""
    return "/".join(part for part in (root.resolve().parent.name, root.resolve().name) if part)


@dataclass(frozen=True, kw_only=True)
class Setting:
    """One setting's committed exploratory results files (as the text names them), merged, the
    references found for it (with why the others of its problem are not shown) and its family of
    comparisons, Holm-adjusted over the setting."""

    name: str
    files: list[str]
    results: Results
    references: list[Reference]
    skipped: list[str]
    tests: list[Tested]


@dataclass(frozen=True, kw_only=True)
class Hypothesis:
    """One pre-registered hypothesis: ``method`` beats ``baseline`` on ``metric`` in ``setting``."""

    id: str
    setting: str
    method: str
    baseline: str
    metric: str


@dataclass(frozen=True, kw_only=True)
class Pending:
    """Comparisons a pre-registration fixes by a rule that the results have not applied yet (e.g. "the
    method that did best on seeds 0-4, in the settings where it led"): ``comparisons`` members of the
    family, at most, each counted as p = 1 until the addendum names them."""

    id: str
    comparisons: int
    rule: str


@dataclass(frozen=True, kw_only=True)
class Preregistration:
    """docs/preregistration.json: the confirmation's family, seeds and level, the document that
    argues it (relative to the file's directory) and the commit that is to run it."""

    file: str
    document: str | None
    commit: str | None
    alpha: float
    seeds: list[int]
    hypotheses: list[Hypothesis]
    pending: tuple[Pending, ...] = ()

    @property
    def family(self) -> int:
        """The family's size for Holm: the hypotheses and every pending comparison."""
        return len(self.hypotheses) + sum(p.comparisons for p in self.pending)

    def holm_words(self) -> str:
        """How many Holm runs over, and why more than the hypotheses, for the text."""
        if not self.pending:
            return f"all {self.family}"
        waiting = sum(p.comparisons for p in self.pending)
        names = ", ".join(p.id for p in self.pending)
        return (
            f"all {self.family} ({len(self.hypotheses)} hypotheses and {waiting} comparisons of {names} "
            "still to be named by its rule, each counted as p = 1)"
        )


@dataclass(frozen=True, kw_only=True)
class ConfirmationRun:
    """A setting's confirmation results: its files, merged; whether its test set differs from the
    exploratory results' (None: no exploratory results or no per-episode outcomes to compare)."""

    setting: str
    files: list[str]
    results: Results
    fresh: bool | None


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """A hypothesis's test (Holm-adjusted over the family when tested), or why it was not tested."""

    hypothesis: Hypothesis
    tested: Tested | None
    why: str | None


@dataclass(frozen=True, kw_only=True)
class Confirmation:
    preregistration: Preregistration
    runs: dict[str, ConfirmationRun]
    outcomes: list[Outcome]


@dataclass(frozen=True, kw_only=True)
class Committed:
    """Everything the generated files are made of: the results directory's name in the text, its
    settings in order and the pre-registered confirmation (None: no pre-registration). Loaded once
    (merging a setting recomputes its bootstrap)."""

    shown: str
    settings: list[Setting]
    confirmation: Confirmation | None = None


def _setting(root: Path, shown: str, directory: Path) -> Setting:
    paths = sorted(directory.glob("*.json"))
    files = [f"{shown}/{directory.name}/{f.name}" for f in paths]  # as the text names them
    results = merge([(name, load_results(path)) for name, path in zip(files, paths, strict=True)])
    references, skipped = find_references(root / LEARNABILITY, results, shown=f"{shown}/{LEARNABILITY}")
    return Setting(
        name=directory.name,
        files=files,
        results=results,
        references=references,
        skipped=skipped,
        tests=family(results),
    )


def _field(data: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    value = data.get(key)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise MergeError(f"{where}: '{key}' must be {_kinds(kind)}, got {value!r}")
    return value


def _kinds(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", int: "an integer", float: "a number", list: "a list"}
    return " or ".join(names[k] for k in (kind if isinstance(kind, tuple) else (kind,)))


def _unknown(data: dict[str, Any], allowed: Sequence[str], where: str) -> None:
    extra = sorted(set(data) - set(allowed))
    if extra:
        raise MergeError(f"{where}: unknown field {extra[0]!r} (fields: {', '.join(allowed)})")


def read_preregistration(path: Path, *, shown: str) -> Preregistration | None:
    """The pre-registration in ``path`` (named ``shown`` in the text), None if there is no such file;
    raises MergeError naming the file and the field for anything malformed."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise MergeError(f"{path}: cannot read a pre-registration: {exc}") from None
    if not isinstance(data, dict):
        raise MergeError(f"{path}: not a pre-registration (a JSON object)")
    _unknown(data, ("document", "commit", "alpha", "seeds", "hypotheses", "pending"), str(path))
    alpha = float(_field(data, "alpha", (int, float), str(path)))
    if not 0 < alpha < 1:
        raise MergeError(f"{path}: 'alpha' must lie in (0, 1), got {alpha}")
    seeds = _field(data, "seeds", list, str(path))
    if len(seeds) < 2 or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise MergeError(f"{path}: 'seeds' must be a list of at least two integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise MergeError(f"{path}: 'seeds' lists a seed twice: {seeds!r}")
    hypotheses: list[Hypothesis] = []
    for i, entry in enumerate(_field(data, "hypotheses", list, str(path))):
        where = f"{path}: hypothesis {i + 1}"
        if not isinstance(entry, dict):
            raise MergeError(f"{where}: not an object")
        _unknown(entry, ("id", "setting", "method", "baseline", "metric"), where)
        metric = entry.get("metric", "outcome_matching")
        if metric not in METRICS:
            raise MergeError(f"{where}: 'metric' must be one of {', '.join(METRICS)}, got {metric!r}")
        found = Hypothesis(
            id=_field(entry, "id", str, where),
            setting=_field(entry, "setting", str, where),
            method=_field(entry, "method", str, where),
            baseline=_field(entry, "baseline", str, where),
            metric=metric,
        )
        if found.method == found.baseline:
            raise MergeError(f"{where}: the method and the baseline are both {found.method!r}")
        if any(h.id == found.id for h in hypotheses):
            raise MergeError(f"{where}: the id {found.id!r} is used twice")
        hypotheses.append(found)
    if not hypotheses:
        raise MergeError(f"{path}: 'hypotheses' is empty: a confirmation needs at least one")
    document, commit = data.get("document"), data.get("commit")
    for key, value in (("document", document), ("commit", commit)):
        if value is not None and not isinstance(value, str):
            raise MergeError(f"{path}: '{key}' must be a string, got {value!r}")
    return Preregistration(
        file=shown,
        document=document,
        commit=commit,
        alpha=alpha,
        seeds=sorted(seeds),
        hypotheses=hypotheses,
        pending=_pending(data, str(path), taken={h.id for h in hypotheses}),
    )


def _pending(data: dict[str, Any], path: str, *, taken: set[str]) -> tuple[Pending, ...]:
    found: list[Pending] = []
    for i, entry in enumerate(_field(data, "pending", list, path) if "pending" in data else []):
        where = f"{path}: pending {i + 1}"
        if not isinstance(entry, dict):
            raise MergeError(f"{where}: not an object")
        _unknown(entry, ("id", "comparisons", "rule"), where)
        pending = Pending(
            id=_field(entry, "id", str, where),
            comparisons=_field(entry, "comparisons", int, where),
            rule=_field(entry, "rule", str, where),
        )
        if pending.comparisons < 1:
            raise MergeError(f"{where}: 'comparisons' must be at least 1, got {pending.comparisons}")
        if pending.id in taken:
            raise MergeError(f"{where}: the id {pending.id!r} is used twice")
        taken.add(pending.id)
        found.append(pending)
    return tuple(found)


def _confirmation_run(shown: str, directory: Path, explored: Results | None) -> ConfirmationRun:
    setting = directory.parent.name
    paths = sorted(directory.glob("*.json"))
    files = [f"{shown}/{setting}/{CONFIRMATION}/{f.name}" for f in paths]
    results = merge([(name, load_results(path)) for name, path in zip(files, paths, strict=True)])
    fresh = None
    if explored is not None:
        overlap = sorted(set(results.config.seeds) & set(explored.config.seeds))
        if overlap:
            raise MergeError(
                f"{directory}: seed{'s' if len(overlap) > 1 else ''} {', '.join(map(str, overlap))} of the "
                f"confirmation {'are' if len(overlap) > 1 else 'is'} also in {setting}'s exploratory "
                "results: a confirmation needs seeds its hypotheses were not found on"
            )
        if results.episodes is not None and explored.episodes is not None:
            fresh = results.episodes.test_set_sha256 != explored.episodes.test_set_sha256
    return ConfirmationRun(setting=setting, files=files, results=results, fresh=fresh)


def _outcome(hypothesis: Hypothesis, run: ConfirmationRun | None, seeds: list[int]) -> Outcome:
    if run is None:
        return Outcome(hypothesis=hypothesis, tested=None, why="not run yet")
    missing = [m for m in (hypothesis.method, hypothesis.baseline) if m not in run.results.methods]
    if missing:
        return Outcome(hypothesis=hypothesis, tested=None, why=f"no {', '.join(missing)} in the results")
    tested = one_sided(run.results, hypothesis.method, hypothesis.baseline, hypothesis.metric)
    found = sorted(tested.difference.seeds)
    if found != seeds:
        why = f"seeds {_seeds(found)}, not the pre-registered ones"
        return Outcome(hypothesis=hypothesis, tested=tested, why=why)
    return Outcome(hypothesis=hypothesis, tested=tested, why=None)


def _confirmation(
    root: Path, shown: str, found: list[Setting], preregistration: Preregistration | None
) -> Confirmation | None:
    directories = sorted(d for d in root.glob(f"*/{CONFIRMATION}") if d.is_dir() and any(d.glob("*.json")))
    if preregistration is None:
        if directories:
            raise MergeError(
                f"{directories[0]}: confirmation results without a pre-registration "
                f"(no {PREREGISTRATION.name})"
            )
        return None
    registered = {h.setting for h in preregistration.hypotheses}
    explored = {s.name: s.results for s in found}
    runs = {}
    for directory in directories:
        if directory.parent.name not in registered:
            raise MergeError(
                f"{directory}: confirmation results of {directory.parent.name}, for which "
                f"{preregistration.file} registers no hypothesis"
            )
        runs[directory.parent.name] = _confirmation_run(shown, directory, explored.get(directory.parent.name))
    outcomes = [_outcome(h, runs.get(h.setting), preregistration.seeds) for h in preregistration.hypotheses]
    waiting: list[float | None] = [None] * (preregistration.family - len(outcomes))  # counted as p = 1
    tested = [o.tested.p if o.tested and o.why is None else None for o in outcomes]
    corrected = stats.holm([*tested, *waiting])[: len(outcomes)]
    outcomes = [
        o if o.tested is None or o.why is not None else Outcome(
            hypothesis=o.hypothesis, tested=dataclasses.replace(o.tested, adjusted=a), why=None
        )
        for o, a in zip(outcomes, corrected, strict=True)
    ]  # fmt: skip
    return Confirmation(preregistration=preregistration, runs=runs, outcomes=outcomes)


def load(root: Path, *, preregistration: Path | None = None) -> Committed:
    """The committed results under ``root`` and, with ``preregistration`` (a path; absent file: none),
    the confirmation it registers; raises MergeError naming a damaged or malformed file."""
    shown = shown_root(root)
    found = [_setting(root, shown, directory) for directory in settings(root)]
    registered = None
    if preregistration is not None:
        named = f"{preregistration.resolve().parent.name}/{preregistration.name}"
        registered = read_preregistration(preregistration, shown=named)
    return Committed(shown=shown, settings=found, confirmation=_confirmation(root, shown, found, registered))


# ---------------------------------------------------------------------------------------------------
# Text pieces


def _seeds(seeds: Sequence[int]) -> str:
    """0-4 for a run of consecutive seeds, else the list."""
    ordered = sorted(seeds)
    if len(ordered) > 2 and ordered == list(range(ordered[0], ordered[-1] + 1)):
        return f"{ordered[0]}-{ordered[-1]}"
    return ", ".join(str(s) for s in ordered)


def _verb(count: int, verb: str) -> str:
    """``verb`` agreeing with a count as its subject ("1 passes", "3 pass")."""
    return verb if count != 1 else verb + ("es" if verb.endswith("s") else "s")


def _label(results: Results, name: str) -> str:
    return results.methods[name].label if name in results.methods else label_of(name)


def _holm_clause(tested: Tested, size: int) -> str:
    """After a passing verdict: whether it survives Holm over the setting's ``size`` comparisons."""
    if tested.verdict == "does not beat":
        return ""
    survives = holm_verdict(tested) != "does not beat"
    return (
        f"{'survives' if survives else 'not after'} Holm's correction over the setting's {size} "
        f"comparisons: adjusted p {p_text(tested.adjusted)}"
    )


def _sentence(results: Results, tests: Sequence[Tested], size: int) -> str:
    """E.g. "SGDA does not beat Uniform: +1.2 points [-0.5, +3.0] overall (...); on the rare cells
    SGDA beats it: +12.0 points [+3.0, +20.1] (...)" for one pair's tests, in METRICS order."""
    first = tests[0]
    method, other = _label(results, first.method), _label(results, first.other)
    parts = []
    for t in tests:
        d = t.difference
        if d.mean is None:
            continue
        interval = bounds_text(d.bootstrap_interval or d.t_interval)
        if t.metric == "outcome_matching":
            parts.append(
                f"{method} {t.verdict} {other}: {points(d.mean)} points {interval} overall (paired t "
                f"{bounds_text(d.t_interval)}; {method} higher on {d.wins} of {len(d.seeds)} seeds"
                f"{'; ' + holm if (holm := _holm_clause(t, size)) else ''})"
            )
        else:
            parts.append(
                f"on the {METRIC_NAMES[t.metric]} {method} {t.verdict} it: {points(d.mean)} points {interval}"
                + (f", {holm}" if (holm := _holm_clause(t, size)) else "")
            )
    return "; ".join(parts) + "."


def _by_pair(tests: Sequence[Tested]) -> dict[tuple[str, str], list[Tested]]:
    out: dict[tuple[str, str], list[Tested]] = {}
    for t in tests:
        out.setdefault((t.method, t.other), []).append(t)
    return out


def _bumped(lines: Sequence[str]) -> list[str]:
    """The report's sections one heading level down, under the setting's."""
    return ["#" + line if line.startswith("## ") else line for line in lines]


def _section(setting: Setting) -> list[str]:
    name, files, results = setting.name, setting.files, setting.results
    seeds = ", ".join(str(s) for s in results.config.seeds)
    lines = [
        f"## {name} ({len(results.config.seeds)} seeds: {seeds})",
        "",
        f"Problem: {', '.join(f'{k}={v}' for k, v in results.problem.items())}.",
        f"Files: {', '.join(f'`{s}`' for s in files)}; the results they hold were merged from "
        f"{', '.join(f'`{s}`' for s in results.sources)}.",
        "",
    ]
    pairs = _by_pair(setting.tests)
    proposed = [p for p in pairs if p[0] == PROPOSED]
    # The proposed method against the other methods first, the initial learner last (as the table).
    lines += [f"- {_sentence(results, pairs[p], len(setting.tests))}" for p in proposed]
    if not proposed:
        lines.append("- No SGDA row in these results: nothing to compare it with.")
    lines += [
        f"- {_sentence(results, tests, len(setting.tests))}" for p, tests in pairs.items() if p[0] != PROPOSED
    ]
    return [
        *lines,
        *_bumped(tables(results, tests=setting.tests)),
        *_bumped(reference_lines(results, setting.references, setting.skipped)),
        *_bumped(provenance_lines(results)),
        "",
    ]


def _count(tests: Sequence[Tested], verdict: Callable[[Tested], str]) -> tuple[int, int]:
    """How many of ``tests`` have the verdict "beats" and how many "is beaten by"."""
    found = [verdict(t) for t in tests]
    return found.count("beats"), found.count("is beaten by")


def _passed(tests: Sequence[Tested], verdict: Callable[[Tested], str]) -> str:
    beats, beaten = _count(tests, verdict)
    return f"{beats + beaten} ({beats} / {beaten})"


def _per_comparison(t: Tested) -> str:
    return t.verdict


def _paper_family(committed: Committed) -> list[tuple[str, Tested]]:
    """SGDA minus each of the paper's three baselines on every metric in every setting, Holm-adjusted
    over all of them (the paper's claim, as one family)."""
    found = [(s.name, t) for s in committed.settings for t in s.tests
             if t.method == PROPOSED and t.other in PAPER_BASELINES]  # fmt: skip
    return list(zip([n for n, _ in found], adjusted([t for _, t in found]), strict=True))


def _family_sentence(committed: Committed) -> str:
    """The paper's claim counted: SGDA against its three baselines in every setting, as one family."""
    found = _paper_family(committed)
    if not found:
        return "No setting holds SGDA and a paper baseline: nothing of the paper's claim to count."
    tests = [t for _, t in found]
    beats, beaten = _count(tests, _per_comparison)
    passing = [
        f"{name} {METRIC_NAMES[t.metric]} {'above' if t.verdict == 'beats' else 'below'} {label_of(t.other)}"
        for name, t in found
        if t.verdict != "does not beat"
    ]
    overall = [t for t in tests if t.metric == "outcome_matching"]
    overall_beats, _ = _count(overall, _per_comparison)
    survivors = sum(holm_verdict(t) != "does not beat" for t in tests)
    smallest = min((t.adjusted for t in tests if t.adjusted is not None), default=None)
    settings_count = len({n for n, _ in found})
    return (
        f"SGDA minus the paper's baselines ({', '.join(label_of(b) for b in PAPER_BASELINES)}) in "
        f"{settings_count} settings on {len(METRICS)} metrics "
        f"({', '.join(METRIC_NAMES[m] for m in METRICS)}) "
        f"is {len(tests)} comparisons. {beats + beaten} {_verb(beats + beaten, 'pass')} the per-comparison "
        f"rule ({beats} beats, "
        f"{beaten} beaten{': ' + '; '.join(passing) if passing else ''}); if SGDA did not differ from "
        f"them, about {ALPHA / 2 * len(tests):.1f} beats would pass by chance alone ({len(tests)} x "
        f"{100 * ALPHA / 2:g}%). Overall (over all test episodes) SGDA beats {overall_beats} of the "
        f"{len(overall)} by the rule. {survivors} {_verb(survivors, 'survive')} Holm's correction "
        f"over the {len(tests)} (smallest adjusted p {p_text(smallest)})."
    )


def _count_lines(committed: Committed) -> list[str]:
    """docs/results.md's "Comparisons counted" section: per setting how many comparisons its table
    holds, how many pass each rule; then over all settings, and the paper's claim as one family."""
    if not committed.settings:
        return []
    lines = [
        "## Comparisons counted",
        "",
        "Every result below is exploratory. Each setting's table of paired comparisons holds its whole "
        f"family: {label_of(PROPOSED)} minus every other learner, and each other method minus each of "
        "the paper's baselines and the initial learner, on "
        f"{len(METRICS)} metrics ({', '.join(METRIC_NAMES[m] for m in METRICS)}). Pass: the "
        "per-comparison rule (both 95% intervals on one side of 0; two-sided p below "
        f"{ALPHA:g}), as beats / beaten. Holm: the verdicts that survive Holm's step-down correction over "
        f"the setting's comparisons at {ALPHA:g} (the chance of any false verdict in the setting at most "
        f"{100 * ALPHA:.0f}%).",
        "",
        "| Setting | Seeds | Learners | Comparisons | Pass (beats / beaten) | Survive Holm over the "
        "setting's |",
        "|---|---|---|---|---|---|",
    ]
    for s in committed.settings:
        lines.append(
            f"| {s.name} | {len(s.results.config.seeds)} | {len(s.results.methods)} | {len(s.tests)} | "
            f"{_passed(s.tests, _per_comparison)} | {_passed(s.tests, holm_verdict)} |"
        )
    every = [t for s in committed.settings for t in s.tests]
    overall = adjusted(every)
    lines += [
        f"| all settings | | | {len(every)} | {_passed(every, _per_comparison)} | "
        f"{_passed(every, holm_verdict)} |",
        "",
        f"Holm's correction over all {len(every)} comparisons as one family leaves "
        f"{_passed(overall, holm_verdict)} (beats / beaten). {_family_sentence(committed)}",
        "",
    ]
    return lines


def _difference_cell(t: Tested | None) -> str:
    if t is None or t.difference.mean is None:
        return "-"
    d = t.difference
    text = f"{points(d.mean)} {bounds_text(d.bootstrap_interval or d.t_interval)}"
    shown = {"beats": f"**{text}**", "is beaten by": f"*{text}*"}.get(t.verdict, text)
    return shown + (" ✓" if holm_verdict(t) != "does not beat" else "")


def _reference_cell(top: Reference | None, cells: Sequence[int] | None) -> str:
    """The reference's overall rate, or its average over ``cells`` (as the rare-cell metric averages)."""
    if top is None:
        return "-"
    if cells is None:
        return f"{100 * top.overall:.1f}% (BC, {top.variant}, {top.episodes} episodes)"
    rates = [rate for c in cells if (rate := top.per_cell[c]) is not None]
    return f"{100 * sum(rates) / len(rates):.1f}%" if rates else "-"


def _top(setting: Setting) -> Reference | None:
    return max(setting.references, key=lambda r: r.overall, default=None)


def _tests_of(setting: Setting, method: str) -> dict[tuple[str, str], Tested]:
    """The setting's tests of ``method`` minus another learner, by (other, metric)."""
    return {(t.other, t.metric): t for t in setting.tests if t.method == method}


def _candidates(committed: Committed) -> list[str]:
    """The methods other than the paper's, in order of first appearance."""
    found: list[str] = []
    for s in committed.settings:
        found += [m for m in s.results.methods if m not in PAPER_METHODS and m != INITIAL and m not in found]
    return found


def summary_table(committed: Committed) -> list[str]:
    """docs/results.md's summary tables: per setting and metric (overall, rare cells) SGDA minus each
    baseline; then per setting each other method minus each baseline, overall."""
    others = [*PAPER_BASELINES, INITIAL]
    sizes = [len(s.tests) for s in committed.settings]
    lines = [
        "## Summary",
        "",
        "SGDA's outcome matching and SGDA minus each baseline, in points, paired by seed, with the "
        "bootstrap 95% interval (seeds and test episodes); **bold**: SGDA beats it, *italic*: SGDA is "
        "beaten by it (both the bootstrap and the paired t interval on that side of 0); plain: neither; "
        "✓: the verdict survives Holm's correction over the setting's comparisons "
        f"({'-'.join(str(n) for n in sorted({min(sizes, default=0), max(sizes, default=0)}))} per setting, "
        "counted below). Reference: the best BC on many prior demonstrations without "
        "selection (one seed), on the same test set; not an upper bound. All of it exploratory. "
        "Details, per cell and per variant: each setting's section below.",
        "",
    ]
    if not committed.settings:
        return []
    lines += [
        "| Setting | Seeds | Metric | SGDA | "
        + " | ".join(f"− {label_of(m)}" for m in others)
        + " | Reference |",
        "|---|---|---|---|" + "---|" * len(others) + "---|",
    ]
    for setting in committed.settings:
        results = setting.results
        own = results.methods.get(PROPOSED)
        found = _tests_of(setting, PROPOSED)
        top = _top(setting)
        for metric, attribute in (("overall", "outcome_matching"), ("rare cells", "rare_macro")):
            mean = getattr(own.summary, attribute).mean if own else None
            reference = _reference_cell(top, results.test_set.rare_cells if metric == "rare cells" else None)
            cells = [_difference_cell(found.get((m, attribute))) for m in others]
            first_cells = [setting.name, str(len(results.config.seeds))] if metric == "overall" else ["", ""]
            lines.append(
                f"| {' | '.join(first_cells)} | {metric} | {'-' if mean is None else f'{100 * mean:.1f}%'} | "
                f"{' | '.join(cells)} | {reference} |"
            )
    return [*lines, "", *_other_methods_table(committed, others)]


def _other_methods_table(committed: Committed, others: Sequence[str]) -> list[str]:
    rows = [(s, m) for s in committed.settings for m in _candidates(committed) if m in s.results.methods]
    if not rows:
        return []
    lines = [
        "The other methods (variants, ablations, methods added later) minus each baseline, overall, in "
        "the same notation:",
        "",
        "| Setting | Method | Outcome matching | " + " | ".join(f"− {label_of(m)}" for m in others) + " |",
        "|---|---|---|" + "---|" * len(others),
    ]
    for setting, method in rows:
        found = _tests_of(setting, method)
        mean = setting.results.methods[method].summary.outcome_matching.mean
        cells = [_difference_cell(found.get((m, "outcome_matching"))) for m in others]
        lines.append(
            f"| {setting.name} | {_label(setting.results, method)} | "
            f"{'-' if mean is None else f'{100 * mean:.1f}%'} | {' | '.join(cells)} |"
        )
    return [*lines, ""]


def _range(values: Sequence[float]) -> str:
    low, high = min(values), max(values)
    return points(low) if abs(high - low) < stats.ZERO else f"{points(low)} to {points(high)}"


def _rule_words(results: Results, tests: Sequence[Tested], *, named: bool = True) -> str:
    """Which of ``tests`` pass the per-comparison rule, and whether each survives Holm (``named``:
    with the other learner's label, else "it")."""
    passing = [t for t in tests if t.verdict != "does not beat"]
    if not passing:
        return "none beyond both intervals" if named else "not beyond both intervals"
    return ", ".join(
        f"{'above' if t.verdict == 'beats' else 'below'} {_label(results, t.other) if named else 'it'} "
        "by the rule"
        f"{' and after Holm' if holm_verdict(t) != 'does not beat' else ', not after Holm'}"
        for t in passing
    )


def _method_clause(setting: Setting, method: str) -> str:
    """A method in the reading: its rate, its range against the paper's baselines overall and on the
    rare cells with the verdicts, and its difference from the initial learner."""
    results = setting.results
    found = _tests_of(setting, method)
    mean = results.methods[method].summary.outcome_matching.mean
    text = f"{_label(results, method)} {'-' if mean is None else f'{100 * mean:.1f}%'} overall"
    ranges = []
    for metric in ("outcome_matching", "rare_macro"):
        shown = [found[(b, metric)] for b in PAPER_BASELINES if (b, metric) in found]
        values = [t.difference.mean for t in shown if t.difference.mean is not None]
        if values:
            where = "overall" if metric == "outcome_matching" else f"on the {METRIC_NAMES[metric]}"
            ranges.append(f"{_range(values)} {where} ({_rule_words(results, shown)})")
    if ranges:
        text += f"; minus the paper's baselines {' and '.join(ranges)}"
    initial = found.get((INITIAL, "outcome_matching"))
    if initial is not None and (d := initial.difference).mean is not None:
        text += (
            f"; minus the initial learner {points(d.mean)} "
            f"{bounds_text(d.bootstrap_interval or d.t_interval)} overall "
            f"({_rule_words(results, [initial], named=False)})"
        )
    return text


def _setting_bullet(setting: Setting) -> str:
    """One setting in the reading: how many comparisons it makes and how many pass each rule, the best
    learner, then SGDA and each other method (:func:`_method_clause`)."""
    results = setting.results
    ranked = sorted(
        ((e.summary.outcome_matching.mean, m) for m, e in results.methods.items()
         if e.summary.outcome_matching.mean is not None),
        reverse=True,
    )  # fmt: skip
    tests = setting.tests
    beats, beaten = _count(tests, _per_comparison)
    held = sum(holm_verdict(t) != "does not beat" for t in tests)
    head = (
        f"**{setting.name}** ({len(results.config.seeds)} seeds; {len(tests)} comparisons, {beats + beaten} "
        f"{_verb(beats + beaten, 'pass')} the rule, {held} {_verb(held, 'survive')} Holm)"
    )
    best = ", ".join(f"{_label(results, m)} {100 * v:.1f}%" for v, m in ranked[:2])
    methods = [m for m in results.methods if m == PROPOSED] + [
        m for m in results.methods if m not in PAPER_METHODS and m != INITIAL
    ]
    clauses = [_method_clause(setting, m) for m in methods]
    return f"- {head}: " + ". ".join([*clauses, f"Highest overall: {best}"]) + "."


def _history_sentence(committed: Committed) -> str | None:
    """What a variant of a paper setting (e.g. ``-frames20``) changes: per pair of setting and variant,
    the range over the learners both hold of the difference in overall outcome matching."""
    by_name = {s.name: s for s in committed.settings}
    parts = []
    for variant in committed.settings:
        base = next((p for p in PAPER_SETTINGS if variant.name.startswith(f"{p}-") and p in by_name), None)
        if base is None:
            continue
        first, second = by_name[base].results.methods, variant.results.methods
        changes = [
            b - a for m in first if m in second
            if (a := first[m].summary.outcome_matching.mean) is not None
            and (b := second[m].summary.outcome_matching.mean) is not None
        ]  # fmt: skip
        if changes:
            own = [
                b - a for m in (PROPOSED,) if m in first and m in second
                if (a := first[m].summary.outcome_matching.mean) is not None
                and (b := second[m].summary.outcome_matching.mean) is not None
            ]  # fmt: skip
            parts.append(
                f"{variant.name} minus {base}: {_range(changes)}"
                + (f" (SGDA {points(own[0])})" if own else "")
            )
    if not parts:
        return None
    return (
        "**Variants** of the paper's settings (`-frames20`: the learner sees 1 s of history): each "
        f"learner's overall outcome matching in the variant minus in the paper's setting, in points, "
        f"the range over the learners both hold: {'; '.join(parts)}."
    )


def _reference_sentence(committed: Committed) -> str | None:
    measured = [(s, top) for s in committed.settings if (top := _top(s)) is not None]
    if not measured:
        return None
    reached = [(s, top, above(s.results, top)) for s, top in measured]
    named = [
        f"{s.name}: {', '.join(_rate(s.results, m) for m in found)} against {100 * top.overall:.1f}%"
        for s, top, found in reached
        if found
    ]
    below = [s.name for s, _ in measured if below_bar(s.results, s.references)]
    more = _more_data(measured)
    return (
        "**The reference** (the best BC on many prior demonstrations, one seed) is not an upper bound: "
        f"learners reach or pass it overall in {len(named)} of {len(measured)} settings"
        + (f" ({'; '.join(named)})" if named else "")
        + "."
        + (f" More prior data {'does not lift' if more[1] else 'changes'} it: {more[0]}." if more else "")
        + f" In {len(below)} of {len(measured)} settings some test cells stay below {LEARNABLE:.0%} for "
        "every reference (named per setting in docs/results.md): no data selection can be judged there "
        "yet."
    )


def _rate(results: Results, method: str) -> str:
    return (
        f"{_label(results, method)} {100 * (results.methods[method].summary.outcome_matching.mean or 0):.1f}%"
    )


def _more_data(measured: Sequence[tuple[Setting, Reference]]) -> tuple[str, bool] | None:
    """Per setting with references of one variant on several data sizes, how the overall rate changes
    from the fewest episodes to the most (e.g. "2000 -> 4000 episodes changes it by -2.6 to -1.4
    points in 4 settings"), and whether it never rises."""
    changes: dict[tuple[int, int], list[float]] = {}
    for setting, _ in measured:
        for variant in dict.fromkeys(r.variant for r in setting.references):
            sized = sorted((r.episodes, r.overall) for r in setting.references if r.variant == variant)
            if len(sized) > 1 and sized[0][0] != sized[-1][0]:
                changes.setdefault((sized[0][0], sized[-1][0]), []).append(sized[-1][1] - sized[0][1])
    if not changes:
        return None
    text = "; ".join(
        f"{low} -> {high} episodes changes it by {_range(found)} points in {len(found)} setting"
        f"{'s' if len(found) > 1 else ''}"
        for (low, high), found in sorted(changes.items())
    )
    return text, all(c <= 0 for found in changes.values() for c in found)


def _confirmation_sentence(committed: Committed) -> str:
    explored = sorted({s for setting in committed.settings for s in setting.results.config.seeds})
    exploratory = f"exploratory (seeds {_seeds(explored)}, on the test sets they were found on)"
    found = committed.confirmation
    if found is None:
        return f"No pre-registered confirmation has been run: every number here is {exploratory}."
    outcomes = found.outcomes
    tested = [o for o in outcomes if o.why is None]
    confirmed = [o.hypothesis.id for o in tested if _confirmed(o, found.preregistration.alpha)]
    pre = found.preregistration
    found_words = "; ".join(_tested_words(o) for o in tested)
    return (
        f"**Confirmation** (pre-registered: {len(outcomes)} hypotheses, seeds {_seeds(pre.seeds)}, one-sided "
        f"paired t with Holm over {pre.holm_words()} at {pre.alpha:g}): {len(tested)} tested, "
        f"{len(confirmed)} confirmed{': ' + ', '.join(confirmed) if confirmed else ''}"
        f"{f' ({found_words})' if found_words else ''} (docs/results.md, Confirmation). Everything else "
        f"here is {exploratory}."
    )


def _tested_words(outcome: Outcome) -> str:
    """A tested hypothesis for the reading: what it compares where, the difference, p and Holm's p."""
    h, t = outcome.hypothesis, outcome.tested
    assert t is not None  # tested: the caller's filter
    return (
        f"{h.id} {label_of(h.method)} − {label_of(h.baseline)} on {h.setting} {METRIC_NAMES[h.metric]} "
        f"{points(t.difference.mean)} points, p {p_text(t.p)}, Holm {p_text(t.adjusted)}"
    )


def reading(committed: Committed) -> list[str]:
    """docs/results.md's reading of the results: every number from the same results."""
    if not committed.settings:
        return []
    lines = [
        "## Reading",
        "",
        "Read plainly (commands, per-cell tables, the mechanism and every comparison in the sections "
        f"below). {_confirmation_sentence(committed)}",
        "",
        f"- **Counted**: {_family_sentence(committed)}",
        *[_setting_bullet(s) for s in committed.settings],
    ]
    lines += [f"- {text}" for text in (_history_sentence(committed), _reference_sentence(committed)) if text]
    return [*lines, ""]


def _initial_sentence(committed: Committed) -> str | None:
    """SGDA minus the initial learner overall, over the settings: the range and how many pass each rule."""
    found = [t for s in committed.settings for t in s.tests
             if t.method == PROPOSED and t.other == INITIAL and t.metric == "outcome_matching"
             and t.difference.mean is not None]  # fmt: skip
    if not found:
        return None
    beats = sum(t.verdict == "beats" for t in found)
    held = sum(holm_verdict(t) == "beats" for t in found)
    return (
        f"SGDA minus {label_of(INITIAL)}, the learner it starts from, overall: "
        f"{_range([t.difference.mean for t in found if t.difference.mean is not None])} points, above it "
        f"by the rule in {beats} of {len(found)} settings and after Holm over the setting's comparisons "
        f"in {held}."
    )


def front_page(committed: Committed) -> list[str]:
    """The README's paragraph of results, between its markers: the count of the paper's claim, and
    SGDA against the learner it starts from; the rest is in docs/results.md."""
    lines = [READING_START, ""]
    if not committed.settings:
        return [*lines, "No results are committed yet.", "", READING_END]
    sentences = [_confirmation_sentence(committed), _family_sentence(committed), _initial_sentence(committed)]
    figure = FIGURE_METRICS["outcome_matching"]
    return [
        *lines,
        " ".join(s for s in sentences if s)
        + " The tables, a reading per setting and every comparison: [docs/results.md](docs/results.md).",
        "",
        f"![SGDA minus each baseline, {figure}](docs/images/results-outcome_matching.png)",
        "",
        READING_END,
    ]


# ---------------------------------------------------------------------------------------------------
# The confirmation's section


def _confirmed(outcome: Outcome, alpha: float) -> bool:
    t = outcome.tested
    return outcome.why is None and t is not None and t.adjusted is not None and t.adjusted < alpha


def _confirmation_lines(committed: Committed) -> list[str]:
    found = committed.confirmation
    if found is None:
        return [
            "## Confirmation",
            "",
            f"No pre-registered confirmation yet (no `{PREREGISTRATION}`): every result below is "
            "exploratory, found on the seeds and the test set it is reported on.",
            "",
        ]
    pre = found.preregistration
    document = f"[{pre.document}]({pre.document})" if pre.document else "no document named"
    lines = [
        "## Confirmation (pre-registered)",
        "",
        f"Pre-registered in {document} (its family: `{pre.file}`"
        + (f"; to be run at commit {pre.commit}" if pre.commit else "")
        + f'): {len(pre.hypotheses)} hypotheses, each "the method beats the baseline" on the metric, '
        f"on seeds {_seeds(pre.seeds)}; each tested by a one-sided paired t over those seeds (alternative: "
        f"the method's mean over seeds is higher), Holm's step-down over {pre.holm_words()} at "
        f"{pre.alpha:g}. A hypothesis without results on exactly those seeds is not tested and counts in "
        "the family as p = 1. Never pooled with the exploratory results below (their seeds are checked "
        "apart). The intervals are two-sided 95% ones, as in the exploratory tables, for the reader.",
        "",
    ]
    for setting in dict.fromkeys(h.setting for h in pre.hypotheses):
        run = found.runs.get(setting)
        if run is None:
            lines.append(f"- {setting}: not run yet.")
            continue
        lines.append(
            f"- {setting}: {', '.join(f'`{f}`' for f in run.files)}; seeds "
            f"{_seeds(run.results.config.seeds)}; test set {FRESH[run.fresh]}; code: "
            f"{', '.join(run.results.commits)}."
        )
    lines += [
        "",
        "| Hypothesis | Setting | Comparison | Metric | Seeds | Difference | Bootstrap interval | "
        "Paired t interval | Wins | One-sided p | Holm-adjusted p | Verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in found.outcomes:
        h, t = o.hypothesis, o.tested
        run = found.runs.get(h.setting)
        results = run.results if run else None
        pair = (
            f"{_label(results, h.method)} − {_label(results, h.baseline)}"
            if results
            else f"{label_of(h.method)} − {label_of(h.baseline)}"
        )
        verdict = (
            f"not tested ({o.why})" if o.why else "confirmed" if _confirmed(o, pre.alpha) else "not confirmed"
        )
        if t is None or not (d := t.difference).seeds:
            numbers = ["-"] * 7
        else:
            numbers = [
                _seeds(d.seeds),
                points(d.mean),
                bounds_text(d.bootstrap_interval),
                bounds_text(d.t_interval),
                f"{d.wins} of {len(d.seeds)}",
                p_text(t.p) if o.why is None else "-",
                p_text(t.adjusted),
            ]
        lines.append(
            f"| {h.id} | {h.setting} | {pair} | {METRIC_NAMES[h.metric]} | {' | '.join(numbers)} | "
            f"{verdict} |"
        )
    for pending in pre.pending:
        lines.append(
            f"| {pending.id} | by its rule | up to {pending.comparisons} comparisons | overall | "
            + "- | " * 7
            + f"not tested (to be named: {pending.rule}) |"
        )
    tested = [o for o in found.outcomes if o.why is None]
    confirmed = [o for o in tested if _confirmed(o, pre.alpha)]
    lines += [
        "",
        f"{len(confirmed)} of {len(found.outcomes)} hypotheses confirmed ({len(tested)} tested)."
        + _without_pending(found.outcomes, pre),
        "",
    ]
    return lines


def _without_pending(outcomes: Sequence[Outcome], pre: Preregistration) -> str:
    """Whether the verdicts hang on counting the pending comparisons at p = 1: Holm over the tested
    hypotheses alone, as a check beside (never instead of) the registered family."""
    tested = [o for o in outcomes if o.why is None and o.tested is not None]
    if not pre.pending or not tested:
        return ""
    alone = stats.holm([o.tested.p for o in tested if o.tested is not None])
    smallest = min((a for a in alone if a is not None), default=None)
    if smallest is None:
        return ""
    held = sum(a is not None and a < pre.alpha for a in alone)
    return (
        f" Without the {sum(p.comparisons for p in pre.pending)} pending comparisons (Holm over the "
        f"{len(tested)} tested alone, not the registered family) {held} would be confirmed (smallest "
        f"adjusted p {p_text(smallest)}): the verdicts "
        + ("do not depend" if held == sum(_confirmed(o, pre.alpha) for o in tested) else "depend")
        + " on counting them."
    )


# ---------------------------------------------------------------------------------------------------
# Figures and files


def figures(committed: Committed) -> dict[str, bytes]:
    """The forest plots, by file name: SGDA minus each of the paper's baselines per setting, each mean
    marked by its verdict (per comparison, and after Holm over the setting's comparisons)."""
    others = [*PAPER_BASELINES, INITIAL]
    labels = {m: label_of(m) for m in others}
    out = {}
    for metric, text in FIGURE_METRICS.items():
        shown = []
        marks: dict[tuple[str, str], str] = {}
        for s in committed.settings:
            found = {o: t for (o, m), t in _tests_of(s, PROPOSED).items() if m == metric and o in labels}
            shown.append((s.name, {o: t.difference for o, t in found.items()}))
            for o, t in found.items():
                marks[(s.name, o)] = "holm" if holm_verdict(t) != "does not beat" else (
                    "rule" if t.verdict != "does not beat" else "none"
                )  # fmt: skip
        out[f"results-{metric}.png"] = plots.differences(shown, metric=text, labels=labels, marks=marks)
    return out


def _replaced(text: str, markers: tuple[str, str], lines: Sequence[str], *, what: str) -> str:
    start, end = markers
    first, last = text.find(start), text.find(end)
    if first < 0 or last < first:
        raise MergeError(f"the README has no {what} markers ({start} ... {end})")
    return text[:first] + "\n".join(lines) + text[last + len(end) :]


def with_summary(readme: str, committed: Committed) -> str:
    """``readme`` with the text between the reading markers replaced by :func:`front_page`."""
    return _replaced(readme, (READING_START, READING_END), front_page(committed), what="reading")


def render(committed: Committed) -> str:
    """docs/results.md for the committed results."""
    shown = committed.shown
    names = [s.name for s in committed.settings]
    lines = [
        "# Results",
        "",
        f"Generated by `python -m sgda_spec.sgda.docs` from `{shown}/<setting>/*.json` (the "
        "results.json of runs at the paper's sizes, merged per setting as `sgda-spec report` merges "
        "them); do not edit it: commit results files and run the command again. What behaviour cloning "
        "can reach at all, with far more data than any method gets, is in "
        "[learnability.md](learnability.md); what repeats bit for bit is in "
        "[reproducibility.md](reproducibility.md). Earlier three-seed tables (hand-copied on 2026-12-17, "
        "their run directories not kept) are in this file's git history from before it was generated.",
        "",
        'A verdict "beats" needs both 95% intervals of the difference (the two-way bootstrap over seeds '
        'and test episodes, shown first, and the paired t over seeds) above 0; "is beaten by" both '
        'below; otherwise "does not beat". That rule is two-sided and holds each comparison at '
        f"{ALPHA:g} on its own; a results file makes many, so each setting's comparisons are counted and "
        "also given Holm's verdict over the setting (below, and in each setting's table). Differences "
        "are in points of outcome matching.",
        "",
    ]
    if committed.settings:
        lines += [f"Cells: {cell_key(committed.settings[0].results.properties)}.", ""]
        lines += [
            f"![SGDA minus each baseline, {t}](images/results-{m}.png)" for m, t in FIGURE_METRICS.items()
        ]
        lines.append("")
    else:
        lines += [f"No results are committed under `{shown}` yet.", ""]
    missing = [name for name in PAPER_SETTINGS if name not in names]
    if missing:
        lines += [f"Not measured yet (no results committed): {', '.join(missing)}.", ""]
    lines += summary_table(committed)
    lines += reading(committed)
    lines += _confirmation_lines(committed)
    lines += _count_lines(committed)
    for setting in committed.settings:
        lines += _section(setting)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sgda_spec.sgda.docs", description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results directory ({RESULTS})")
    parser.add_argument("--out", type=Path, default=OUT, help=f"the Markdown file to write ({OUT})")
    parser.add_argument(
        "--readme", type=Path, default=README, help=f"the file holding the reading markers ({README})"
    )
    parser.add_argument(
        "--figures", type=Path, default=FIGURES, help=f"directory of the summary's figures ({FIGURES})"
    )
    parser.add_argument(
        "--preregistration",
        type=Path,
        default=PREREGISTRATION,
        help=f"the confirmation's pre-registered family ({PREREGISTRATION}; absent: no confirmation)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if a Markdown file is stale (figures are not compared: their bytes "
        "depend on the matplotlib version)",
    )
    args = parser.parse_args(argv)
    try:
        committed = load(args.results, preregistration=args.preregistration)
        texts = {args.out: render(committed), args.readme: with_summary(args.readme.read_text(), committed)}
    except (MergeError, OSError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.check:
        stale = [
            path for path, text in texts.items() if (path.read_text() if path.exists() else None) != text
        ]
        for path in stale:
            print(f"{path} is not what {args.results} gives: run {parser.prog}", file=sys.stderr)
        return 1 if stale else 0
    for path, text in texts.items():
        path.write_text(text)
    args.figures.mkdir(parents=True, exist_ok=True)
    for name, png in figures(committed).items():
        with atomic_file(args.figures / name) as handle:
            handle.write(png)
    print(f"wrote {args.out} and the summary in {args.readme} ({len(committed.settings)} settings)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
