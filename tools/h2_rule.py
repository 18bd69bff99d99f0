"""H2's rule (docs/preregistration.md, section 2) applied to the committed exploratory results.

    python -m tools.h2_rule            # the table, and M* and S once every setting is complete
    python -m tools.h2_rule --check    # also: exit 1 if docs/preregistration.json names other H2s

The rule, as registered: M* is the new method (``dagger``, ``sgda-dagger``, ``sgda-gated``) with the
largest mean, over the settings with complete exploratory results, of its lead: its mean overall
outcome matching on seeds 0-4 minus the highest mean of the three paper baselines in that setting. S
holds the settings where M*'s lead is above 0 (above each baseline's mean), the two with the largest
lead if more (a lead is the smallest of the differences to the three baselines). H2 is then one
comparison per setting of S and paper baseline.

Read here as follows, where section 2 is silent. A setting is complete when its committed files hold
every new method and every paper baseline on exactly seeds 0-4 with test seed 0. The rule is applied
only when all eight settings (the four paper settings, with the paper's learner and with
``--frames 20``) are complete: section 7's addendum is due "once the exploratory results of the new
methods on seeds 0-4 are committed", so a partial table is shown but names nothing. Exact ties
(equal means) go to the method, or setting, listed first (section 2's order; the paper's order of
settings, the paper's learner first).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from sgda_spec.sgda import docs
from sgda_spec.sgda.merge import MergeError
from sgda_spec.sgda.results import Results

NEW_METHODS = ("dagger", "sgda-dagger", "sgda-gated")
"""The when-and-where methods, in section 2's order (ties go to the first)."""
SETTINGS = tuple(f"{paper}{variant}" for paper in docs.PAPER_SETTINGS for variant in ("", "-frames20"))
"""The eight settings the rule reads, in the order ties go by."""
SEEDS = (0, 1, 2, 3, 4)
TEST_SEED = 0
MAX_SETTINGS = 2
H2 = "H2"
TIE = 1e-12
"""Means closer than this are equal (the rounding of a sum, not data: rates over a few thousand test
episodes differ by 1e-4 or more when they differ)."""

Table = Mapping[str, Mapping[str, Mapping[int, float]]]
"""Overall outcome matching by setting, learner and seed."""


@dataclass(frozen=True, kw_only=True)
class Lead:
    """A new method in a setting: its mean on seeds 0-4, the best paper baseline and its mean."""

    setting: str
    method: str
    mean: float
    baseline: str
    baseline_mean: float

    @property
    def lead(self) -> float:
        """The method's mean minus the highest baseline mean: the smallest of its three differences."""
        return self.mean - self.baseline_mean


@dataclass(frozen=True, kw_only=True)
class Rule:
    """The rule's inputs and, when every setting is complete, what it names."""

    leads: list[Lead]
    incomplete: dict[str, str]
    best: str | None
    scores: dict[str, float]
    chosen: list[str]

    @property
    def applied(self) -> bool:
        return not self.incomplete

    def hypotheses(self) -> list[dict[str, str]]:
        """H2's comparisons as docs/preregistration.json holds hypotheses: per setting of S (in S's
        order) and paper baseline, ids H2a, H2b, ..."""
        if not self.applied or self.best is None:
            return []
        pairs = [(s, b) for s in self.chosen for b in docs.PAPER_BASELINES]
        return [
            {"id": f"{H2}{chr(ord('a') + i)}", "setting": s, "method": self.best, "baseline": b,
             "metric": "outcome_matching"}
            for i, (s, b) in enumerate(pairs)
        ]  # fmt: skip


def _mean(values: Mapping[int, float]) -> float:
    return sum(values[s] for s in SEEDS) / len(SEEDS)


def _why_incomplete(found: Mapping[str, Mapping[int, float]] | None) -> str | None:
    if found is None:
        return "no committed results"
    missing = [m for m in (*NEW_METHODS, *docs.PAPER_BASELINES) if m not in found]
    if missing:
        return f"no {', '.join(missing)}"
    short = [m for m, seeds in found.items() if set(SEEDS) - set(seeds)]
    return f"{', '.join(short)} not on every seed of {SEEDS[0]}-{SEEDS[-1]}" if short else None


def apply(table: Table) -> Rule:
    """Section 2's rule over ``table`` (only seeds 0-4 of it are read)."""
    incomplete = {s: why for s in SETTINGS if (why := _why_incomplete(table.get(s))) is not None}
    leads = []
    for setting in (s for s in SETTINGS if s not in incomplete):
        found = table[setting]
        top = max(_mean(found[b]) for b in docs.PAPER_BASELINES)
        baseline = next(b for b in docs.PAPER_BASELINES if _mean(found[b]) >= top - TIE)
        leads += [
            Lead(setting=setting, method=m, mean=_mean(found[m]), baseline=baseline,
                 baseline_mean=_mean(found[baseline]))
            for m in NEW_METHODS
        ]  # fmt: skip
    if incomplete or not leads:
        return Rule(leads=leads, incomplete=incomplete, best=None, scores={}, chosen=[])
    scores = {m: sum(x.lead for x in leads if x.method == m) / len(SETTINGS) for m in NEW_METHODS}
    best = next(m for m in NEW_METHODS if scores[m] >= max(scores.values()) - TIE)
    ahead = [x for x in leads if x.method == best and x.lead > TIE]
    # Stable sort: settings whose leads tie keep SETTINGS's order.
    chosen = [x.setting for x in sorted(ahead, key=lambda x: -round(x.lead / TIE))[:MAX_SETTINGS]]
    return Rule(leads=leads, incomplete={}, best=best, scores=scores, chosen=chosen)


def _seed_values(results: Results) -> dict[str, dict[int, float]]:
    """Each learner's overall outcome matching by seed, when the results' test set is test seed 0."""
    if results.config.test_seed != TEST_SEED:
        return {}
    return {
        name: {int(s): r.outcome_matching for s, r in method.seeds.items() if r.outcome_matching is not None}
        for name, method in results.methods.items()
    }


def table(committed: docs.Committed) -> dict[str, dict[str, dict[int, float]]]:
    """The rule's table from the committed exploratory results (never the confirmation's)."""
    return {s.name: _seed_values(s.results) for s in committed.settings if s.name in SETTINGS}


def lines(rule: Rule) -> list[str]:
    """The rule's table and what it names, as Markdown (the addendum quotes it)."""
    out = [
        "| Setting | Best paper baseline | " + " | ".join(f"{m} lead" for m in NEW_METHODS) + " |",
        "|---|---|" + "---|" * len(NEW_METHODS),
    ]
    for setting in SETTINGS:
        found = {x.method: x for x in rule.leads if x.setting == setting}
        if not found:
            out.append(f"| {setting} | incomplete: {rule.incomplete[setting]} |" + " - |" * len(NEW_METHODS))
            continue
        first = next(iter(found.values()))
        cells = [f"{100 * found[m].mean:.1f}% ({100 * found[m].lead:+.1f})" for m in NEW_METHODS]
        out.append(f"| {setting} | {first.baseline} {100 * first.baseline_mean:.1f}% | {' | '.join(cells)} |")
    out.append("")
    if not rule.applied:
        out.append(
            f"Not applied: {len(rule.incomplete)} of {len(SETTINGS)} settings are incomplete; M* and S are "
            "named once every setting holds the new methods and the paper baselines on seeds 0-4."
        )
        return out
    scores = ", ".join(f"{m} {100 * v:+.2f}" for m, v in rule.scores.items())
    named = ", ".join(rule.chosen) if rule.chosen else "none (H2 is empty)"
    out.append(f"Mean lead over the {len(SETTINGS)} settings (points): {scores}. M* = {rule.best}; "
               f"S = {named}.")  # fmt: skip
    return out


def _registered(path: Path) -> list[dict[str, str]]:
    """H2's comparisons as the pre-registration names them (read and checked by the docs' reader)."""
    found = docs.read_preregistration(path, shown=str(path))
    return [dataclasses.asdict(h) for h in found.hypotheses if h.id.startswith(H2)] if found else []


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.h2_rule", description=__doc__.split("\n")[0])
    parser.add_argument("--results", type=Path, default=docs.RESULTS, help=f"results ({docs.RESULTS})")
    parser.add_argument("--preregistration", type=Path, default=docs.PREREGISTRATION,
                        help=f"the pre-registered family ({docs.PREREGISTRATION})")  # fmt: skip
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the pre-registration names H2 comparisons the rule does not "
                        "give")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        rule = apply(table(docs.load(args.results, preregistration=args.preregistration)))
        registered = _registered(args.preregistration) if args.check else []
    except (MergeError, OSError, ValueError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return docs.EXIT_BAD_INPUT
    print("\n".join(lines(rule)))
    if args.check and registered and registered != rule.hypotheses():
        print(f"{parser.prog}: {args.preregistration} names H2 comparisons the rule does not give: "
              f"{registered} against {rule.hypotheses()}", file=sys.stderr)  # fmt: skip
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
