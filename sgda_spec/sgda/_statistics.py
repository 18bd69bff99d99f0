"""The statistics of a run's results (the proposed method against every other learner, each rate's
binomial error) and their Markdown; the numerics are in :mod:`stats`."""

from __future__ import annotations

import dataclasses

import numpy as np

from sgda_spec.cli import cell_notation

from . import stats
from .results import Results
from .stats import Difference, Statistics

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "METRICS",
    "PROPOSED",
    "cell_error_lines",
    "comparison_lines",
    "statistics",
    "verdict",
]

PROPOSED = "sgda"
"""The method the report compares with every other learner, paired by seed, when the run has it."""
METRICS = ("outcome_matching", "cell_macro", "rare_macro")
"""The metrics the statistics compare: over all test episodes, the cell average, the rare cells."""
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 0


def statistics(results: Results) -> Statistics:
    """The proposed method minus every other learner on :data:`METRICS`, paired by seed (a bootstrap
    interval where the results hold every test episode's outcome), and each rate's binomial error."""
    methods, test = results.methods, results.test_set
    groups = {
        "outcome_matching": None,
        "cell_macro": [c for c, n in enumerate(test.counts) if n > 0],
        "rare_macro": list(test.rare_cells),
    }
    comparisons: dict[str, dict[str, Difference]] = {}
    for other in (m for m in methods if m != PROPOSED and PROPOSED in methods):
        seeds = [s for s in methods[PROPOSED].seeds if s in methods[other].seeds]
        found = {
            metric: stats.difference(
                [int(s) for s in seeds],
                [getattr(methods[PROPOSED].seeds[s], metric) for s in seeds],
                [getattr(methods[other].seeds[s], metric) for s in seeds],
            )
            for metric in METRICS
        }
        episodes = results.episodes
        if episodes is not None and seeds:
            intervals = stats.bootstrap(
                episodes.matches(PROPOSED, seeds),
                episodes.matches(other, seeds),
                np.asarray(episodes.expert_cells),
                groups,
                resamples=BOOTSTRAP_RESAMPLES,
                seed=BOOTSTRAP_SEED,
            )
            found = {m: dataclasses.replace(d, bootstrap_interval=intervals[m]) for m, d in found.items()}
        comparisons[other] = found
    trials = {m: [n * e.summary.per_cell[c].n for c, n in enumerate(test.counts)] for m, e in methods.items()}
    return Statistics(
        proposed=PROPOSED,
        level=stats.LEVEL,
        bootstrap_method=stats.BOOTSTRAP_METHOD,
        t_method=stats.T_METHOD,
        resamples=BOOTSTRAP_RESAMPLES,
        seed=BOOTSTRAP_SEED,
        comparisons=comparisons,
        cell_errors={
            m: [stats.binomial_error(s.mean, n) for s, n in zip(e.summary.per_cell, trials[m], strict=True)]
            for m, e in methods.items()
        },
        cell_trials=trials,
    )


METRIC_NAMES = {"outcome_matching": "overall", "cell_macro": "cell average", "rare_macro": "rare cells"}


def verdict(difference: Difference) -> str:
    """ "beats" when every 95% interval of the difference there is (the bootstrap's and the paired t's)
    lies above 0, "is beaten by" when every one lies below, else "does not beat" (also with no
    interval: fewer than two seeds). Both must agree because each misses a part of the variation: the
    t interval the test set's, the bootstrap at a few seeds part of the seeds' (it resamples the few
    seeds there are; about 85% coverage at 5 seeds when the seeds dominate, see the tests)."""
    bounds = [b for b in (difference.bootstrap_interval, difference.t_interval) if b is not None]
    if bounds and all(_zeroed(b[0]) > 0 for b in bounds):
        return "beats"
    if bounds and all(_zeroed(b[1]) < 0 for b in bounds):
        return "is beaten by"
    return "does not beat"


# Rates over at most a few thousand test episodes differ by 0 or by far more than this: a difference
# or bound closer to 0 is 0 carrying float noise (a bootstrap bound of -7e-18 where the resampled means
# tie), which must neither decide a verdict nor print as "-0.0".
_ZERO = 1e-12


def _zeroed(value: float) -> float:
    return 0.0 if abs(value) < _ZERO else value


def points(value: float | None) -> str:
    return "-" if value is None else f"{100 * _zeroed(value):+.1f}"


def bounds_text(bounds: list[float] | None) -> str:
    return "-" if bounds is None else f"[{points(bounds[0])}, {points(bounds[1])}]"


def _wins(d: Difference) -> str:
    if not d.seeds:
        return "-"
    ties = f", {d.ties} tied" if d.ties else ""
    return f"{d.wins} of {len(d.seeds)}{ties}"


def comparison_lines(results: Results) -> list[str]:
    """The proposed method minus each other learner: mean, both intervals, seeds won."""
    found = results.statistics or statistics(results)
    if not found.comparisons:
        return []
    proposed = results.methods[found.proposed].label
    lines = [
        "",
        f"## {proposed} against each other learner (paired by seed)",
        "",
        f"{proposed} minus the other learner, in points of outcome matching: over all test episodes "
        "(overall), averaged over the expert cells (cell average) and over the rare cells. "
        f"{100 * found.level:.0f}% intervals: {found.bootstrap_method} ({found.resamples} resamples, "
        f"seed {found.seed}); {found.t_method}. Wins: seeds on which {proposed} is higher.",
        "",
        "| Other | Metric | Difference | Bootstrap interval | Paired t interval | Wins |",
        "|---|---|---|---|---|---|",
    ]
    for other, metrics in found.comparisons.items():
        for i, (metric, d) in enumerate(metrics.items()):
            label = results.methods[other].label if i == 0 else ""
            lines.append(
                f"| {label} | {METRIC_NAMES.get(metric, metric)} | {points(d.mean)} | "
                f"{bounds_text(d.bootstrap_interval)} | {bounds_text(d.t_interval)} | {_wins(d)} |"
            )
    if results.episodes is None:
        lines += ["", "These results hold no per-episode outcomes (older results): no bootstrap."]
    return lines


def cell_error_lines(results: Results, rows: list[str], order: list[int]) -> list[str]:
    """Each learner's binomial standard error per expert cell, over the cell's episodes x seeds."""
    found = results.statistics or statistics(results)
    cells = results.cells
    lines = [
        "",
        "Binomial standard error of each rate above, in points (sqrt(p (1 - p) / n), n = the cell's test "
        "episodes x seeds, p the rate over them); the ± above are the spread over seeds.",
        "",
        f"| Cell | {' | '.join(results.methods[m].label for m in rows)} |",
        "|---|" + "---|" * len(rows),
    ]
    for c in order:
        values = []
        for m in rows:
            error, n = found.cell_errors[m][c], found.cell_trials[m][c]
            values.append("-" if error is None else f"{100 * error:.1f} (n={n})")
        lines.append(f"| {cell_notation(cells[c].holds)} | {' | '.join(values)} |")
    return lines
