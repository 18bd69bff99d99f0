"""A setting's reference: behaviour cloning on many prior demonstrations, without data selection (one
seed; not an upper bound: a method's selected data can do better, and the reference's own seed varies).

``python -m sim.learnability ceiling`` trains the methods' learner on N expert demonstrations drawn from
the prior (the initial data's distribution and noise; epochs chosen for the paper's number of gradient
steps) and evaluates it on the experiment's test-set protocol. Its JSON files (with SHA-256 sidecars)
sit in ``docs/results/learnability``. A file is shown beside a setting's methods only if it measured the
same problem (expert, maneuver, steering, noise, frames) on the same test set (the same prior draws and
test episodes per cell, the same cells) with the same learner; a file of the same problem that fails a
check is named with the reason, never dropped silently.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sgda_spec.notation import cell_notation, row_order

from .learner import BCConfig
from .merge import MergeError, read_checked_json
from .results import Results

__all__ = ["LEARNABLE", "Reference", "above", "below_bar", "best_rates", "find_references", "reference_lines"]

PROBLEM_KEYS = ("expert", "maneuver", "learner_steers", "demonstration_noise")
LEARNABLE = 0.5
"""The bar: a cell counts as learnable by this learner when some reference matches it at least this
often. Below it, a method's rate on the cell reflects the learner's limit as much as its data."""


@dataclass(frozen=True, kw_only=True)
class Reference:
    """One ceiling measurement: its file, the learner variant, the data and training it got, and its
    outcome matching overall and per cell (in cell order; None where the test set holds no episode)
    with binomial standard errors."""

    file: str
    variant: str
    description: str
    episodes: int
    epochs: int
    seed: int
    overall: float
    overall_stderr: float
    per_cell: list[float | None]
    per_cell_stderr: list[float | None]


def _read(path: Path) -> dict[str, Any]:
    data = read_checked_json(path)
    if not isinstance(data, dict):
        raise MergeError(f"{path}: not a learnability record (a JSON object)")
    return data


def _same_problem(record: Mapping[str, Any], results: Results) -> bool:
    problem = results.problem
    return all(k in problem and record.get(k) == problem[k] for k in PROBLEM_KEYS) and record.get(
        "frames"
    ) == problem.get("frames", 1)


def _mismatch(record: Mapping[str, Any], results: Results) -> str | None:
    """Why a ceiling of the setting's problem cannot stand beside its methods, or None."""
    test, mine = record["test"], results.test_set
    if record["cells"] != [c.label for c in results.cells]:
        return "another partition (cells)"
    if (test["draws"], test["draw_counts"], record["matching"]["counts"]) != (
        mine.draws,
        mine.draw_counts,
        mine.counts,
    ):
        return "another test set (prior draws or episodes per cell differ)"
    if record["hard_head"]:
        return "another policy class (a hard-brake head)"
    epochs = int(record["epochs"])
    if BCConfig(epochs=epochs, loss=record["loss"]) != dataclasses.replace(
        results.config.learner, epochs=epochs, threads=BCConfig().threads
    ):
        return "another learner (network, rate, batch or loss)"
    return None


def find_references(directory: Path, results: Results, *, shown: str) -> tuple[list[Reference], list[str]]:
    """The ceilings in ``directory`` measured for ``results``' setting, and for every other ceiling
    of its problem why it is not shown (files named ``shown/<name>``); raises MergeError for a
    damaged or malformed file."""
    found: list[Reference] = []
    skipped: list[str] = []
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        record = _read(path)
        name = f"{shown}/{path.name}"
        try:
            if record.get("kind") != "ceiling" or not _same_problem(record, results):
                continue
            why = _mismatch(record, results)
            if why is not None:
                skipped.append(f"`{name}`: {why}")
                continue
            matching = record["matching"]
            found.append(
                Reference(
                    file=name,
                    variant=str(record["variant"]),
                    description=str(record["variant_description"]),
                    episodes=int(record["episodes"]),
                    epochs=int(record["epochs"]),
                    seed=int(record["seed"]),
                    overall=float(matching["overall"]),
                    overall_stderr=float(matching["overall_stderr"]),
                    per_cell=list(matching["per_cell"]),
                    per_cell_stderr=list(matching["per_cell_stderr"]),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise MergeError(f"{path}: not a learnability record ({type(exc).__name__}: {exc})") from None
    found.sort(key=lambda r: (r.episodes, r.variant, r.seed))
    return found, skipped


def _rate(value: float | None, stderr: float | None) -> str:
    if value is None:
        return "-"
    return f"{100 * value:.0f}% ± {100 * (stderr or 0.0):.0f}"


def best_rates(results: Results, found: Sequence[Reference]) -> dict[int, float]:
    """The best reference's rate in each cell the test set holds, in the paper's row order."""
    held = [c for c in row_order(results.cells) if results.test_set.counts[c] > 0]
    return {c: max((r.per_cell[c] or 0.0) for r in found) for c in held}


def below_bar(results: Results, found: Sequence[Reference]) -> list[int]:
    """The test set's cells no reference matches at least :data:`LEARNABLE` of the time (none without
    a reference), in the paper's row order."""
    return [c for c, rate in best_rates(results, found).items() if rate < LEARNABLE] if found else []


def above(results: Results, top: Reference) -> list[str]:
    """The learners whose overall outcome matching (mean over seeds) reaches ``top``'s or passes it."""
    return [
        m for m, e in results.methods.items() if (mean := e.summary.outcome_matching.mean) is not None
        and mean >= top.overall
    ]  # fmt: skip


def _bar_lines(results: Results, found: Sequence[Reference]) -> list[str]:
    rates = best_rates(results, found)
    below = below_bar(results, found)

    def named(cells: Sequence[int]) -> str:
        return ", ".join(f"{cell_notation(results.cells[c].holds)} ({100 * rates[c]:.0f}%)" for c in cells)

    if not below:
        return [f"Every cell of the test set passes the bar of {LEARNABLE:.0%} (best reference per cell)."]
    return [
        f"Below the bar of {LEARNABLE:.0%} (a cell no reference matches that often; best reference per "
        f"cell): {named(below)}. There the learner falls short even with many times the prior data, so a "
        "method's rate reflects the learner's limit as much as the data it chose."
    ]


def reference_lines(results: Results, found: Sequence[Reference], skipped: Sequence[str]) -> list[str]:
    """The ``##`` section: a row per reference in the per-cell table's layout, and how the methods'
    overall matching compares with it."""
    if not found and not skipped:
        return []
    config = results.config
    budget = config.initial_episodes + config.rounds * config.selected
    order = row_order(results.cells)
    lines = [
        "",
        "## Reference: behaviour cloning on many prior demonstrations",
        "",
        "The methods' learner trained on N expert demonstrations drawn from the prior (the initial data's "
        "distribution and noise), with no aggregation and no selection, on this test set (checked: the "
        "same prior draws, the same episodes per cell); epochs set for the paper's number of gradient "
        f"steps. The methods get {budget} expert episodes. One seed; ± is the binomial standard error. "
        "Measured by `python -m sim.learnability ceiling` ([learnability.md](learnability.md)).",
    ]
    if found:
        lines += [
            "",
            f"| Reference | Expert episodes | Epochs | Seed | Outcome matching | "
            f"{' | '.join(cell_notation(results.cells[c].holds) for c in order)} |",
            "|---|---|---|---|---|" + "---|" * len(order),
        ]
        for ref in found:
            cells = " | ".join(_rate(ref.per_cell[c], ref.per_cell_stderr[c]) for c in order)
            lines.append(
                f"| BC, {ref.variant} | {ref.episodes} ({ref.episodes / budget:g}x) | {ref.epochs} | "
                f"{ref.seed} | {100 * ref.overall:.1f}% ± {100 * ref.overall_stderr:.1f} | {cells} |"
            )
        means = {m.label: m.summary.outcome_matching.mean for m in results.methods.values()}
        best = max((v, k) for k, v in means.items() if v is not None)
        top = max(found, key=lambda r: r.overall)
        reached = [results.methods[m].label for m in above(results, top)]
        lines += [
            "",
            f"Best method overall: {best[1]}, {100 * best[0]:.1f}%; best reference: BC, {top.variant} on "
            f"{top.episodes} episodes, {100 * top.overall:.1f}% ± {100 * top.overall_stderr:.1f} "
            f"(difference {100 * (best[0] - top.overall):+.1f} points). "
            + (
                f"At or above it overall: {', '.join(reached)}; the reference is no upper bound."
                if reached
                else "No learner reaches it overall."
            ),
            *_bar_lines(results, found),
        ]
    if skipped:
        lines += ["", "Not shown: " + "; ".join(skipped) + "."]
    return lines
