"""The statistics of a run's results (each method against the others, each rate's binomial error)
and their Markdown; the numerics are in :mod:`stats`.

A results file answers many questions at once, so its comparisons are counted and corrected together:
its *family* (:func:`family`) is the proposed method minus every other learner, and every other
method (a variant, an ablation, a method added later) minus each of the paper's baselines and the
initial learner, on each of :data:`METRICS`. Each comparison has a two-sided p-value (the larger of
the paired t test's and the bootstrap's, so p < 0.05 when both 95% intervals lie on one side of 0,
the per-comparison verdict) and a Holm-adjusted one over the family; a verdict survives Holm when
the adjusted p is below :data:`ALPHA`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sgda_spec.notation import cell_notation

from . import stats
from .config import INITIAL
from .methods import PAPER_METHODS
from .results import Results
from .stats import Difference, Statistics

__all__ = [
    "ALPHA",
    "BASELINES",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "METRICS",
    "METRIC_NAMES",
    "PROPOSED",
    "Tested",
    "adjusted",
    "cell_error_lines",
    "compare",
    "comparison_lines",
    "family",
    "holm_verdict",
    "one_sided",
    "p_text",
    "pairs",
    "statistics",
    "tally",
    "verdict",
]

PROPOSED = "sgda"
"""The method the report compares with every other learner, paired by seed, when the run has it."""
BASELINES = (*(m for m in PAPER_METHODS if m != PROPOSED), INITIAL)
"""The paper's baselines and the initial learner: every other method is compared with each."""
METRICS = ("outcome_matching", "cell_macro", "rare_macro")
"""The metrics the statistics compare: over all test episodes, the cell average, the rare cells."""
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 0
ALPHA = 0.05
"""The family-wise error rate Holm's correction keeps (and each comparison's level, 1 - 0.95)."""


def _groups(results: Results) -> dict[str, list[int] | None]:
    test = results.test_set
    return {
        "outcome_matching": None,
        "cell_macro": [c for c, n in enumerate(test.counts) if n > 0],
        "rare_macro": list(test.rare_cells),
    }


def compare(results: Results, method: str, other: str) -> dict[str, tuple[Difference, float | None]]:
    """``method`` minus ``other`` on each of :data:`METRICS`, paired by the seeds both have: the
    difference with its intervals (a bootstrap interval where the results hold every test episode's
    outcome) and the bootstrap's two-sided p-value (None without one)."""
    methods = results.methods
    seeds = [s for s in methods[method].seeds if s in methods[other].seeds]
    found = {
        metric: stats.difference(
            [int(s) for s in seeds],
            [getattr(methods[method].seeds[s], metric) for s in seeds],
            [getattr(methods[other].seeds[s], metric) for s in seeds],
        )
        for metric in METRICS
    }
    episodes = results.episodes
    if episodes is None or not seeds:
        return {m: (d, None) for m, d in found.items()}
    means = stats.bootstrap_means(
        episodes.matches(method, seeds),
        episodes.matches(other, seeds),
        np.asarray(episodes.expert_cells),
        _groups(results),
        resamples=BOOTSTRAP_RESAMPLES,
        seed=BOOTSTRAP_SEED,
    )
    out: dict[str, tuple[Difference, float | None]] = {}
    for metric, d in found.items():
        replicates = means[metric]
        if replicates is None:
            out[metric] = (d, None)
        else:
            interval = stats.percentile_interval(replicates)
            out[metric] = (dataclasses.replace(d, bootstrap_interval=interval), stats.bootstrap_p(replicates))
    return out


def statistics(results: Results) -> Statistics:
    """The proposed method minus every other learner on :data:`METRICS`, paired by seed (a bootstrap
    interval where the results hold every test episode's outcome), and each rate's binomial error."""
    methods, test = results.methods, results.test_set
    comparisons = {
        other: {metric: d for metric, (d, _) in compare(results, PROPOSED, other).items()}
        for other in methods
        if other != PROPOSED and PROPOSED in methods
    }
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


def _zeroed(value: float) -> float:
    return 0.0 if abs(value) < stats.ZERO else value


@dataclass(frozen=True, kw_only=True)
class Tested:
    """One comparison of a family: ``method`` minus ``other`` on ``metric``, its two-sided p-value
    (the larger of the paired t test's and the bootstrap's; None: fewer than two seeds) and its
    Holm-adjusted p-value over the family it was adjusted in."""

    method: str
    other: str
    metric: str
    difference: Difference
    p: float | None
    adjusted: float | None

    @property
    def verdict(self) -> str:
        """The per-comparison verdict (:func:`verdict`)."""
        return verdict(self.difference)


def holm_verdict(tested: Tested, *, alpha: float = ALPHA) -> str:
    """The verdict after Holm's correction: "beats" or "is beaten by" (the difference's sign) when the
    adjusted p-value is below ``alpha``, else "does not beat"."""
    mean = tested.difference.mean
    if tested.adjusted is None or mean is None or tested.adjusted >= alpha or _zeroed(mean) == 0:
        return "does not beat"
    return "beats" if mean > 0 else "is beaten by"


def _ordered(results: Results) -> list[str]:
    """The learners in the results' order, the initial learner last."""
    return [m for m in results.methods if m != INITIAL] + [m for m in results.methods if m == INITIAL]


def pairs(results: Results) -> list[tuple[str, str]]:
    """The family's pairs (first minus second): the proposed method minus every other learner, then
    each other method minus each of :data:`BASELINES` the results hold."""
    learners = _ordered(results)
    found = [(PROPOSED, o) for o in learners if o != PROPOSED] if PROPOSED in learners else []
    for method in (m for m in learners if m not in PAPER_METHODS and m != INITIAL):
        found += [(method, b) for b in BASELINES if b in learners]
    return found


def adjusted(tests: Sequence[Tested]) -> list[Tested]:
    """``tests`` with their Holm-adjusted p-values over ``tests`` as one family."""
    return [
        dataclasses.replace(t, adjusted=a)
        for t, a in zip(tests, stats.holm([t.p for t in tests]), strict=True)
    ]


def _p(difference: Difference, bootstrap_p: float | None) -> float | None:
    t_p = stats.paired_t_p(difference.per_seed)
    return None if t_p is None else max(t_p, bootstrap_p if bootstrap_p is not None else 0.0)


def one_sided(results: Results, method: str, other: str, metric: str) -> Tested:
    """The confirmatory test of ``method`` beating ``other`` on ``metric``: the difference (with both
    two-sided intervals, for the reader) and the one-sided paired t test's p-value (alternative: the
    mean difference over seeds is above 0); not adjusted yet."""
    d, _ = compare(results, method, other)[metric]
    p = stats.paired_t_p(d.per_seed, alternative="greater")
    return Tested(method=method, other=other, metric=metric, difference=d, p=p, adjusted=None)


def family(results: Results) -> list[Tested]:
    """Every comparison of :func:`pairs` on every metric, Holm-adjusted over all of them."""
    return adjusted(
        [
            Tested(method=method, other=other, metric=metric, difference=d, p=_p(d, boot), adjusted=None)
            for method, other in pairs(results)
            for metric, (d, boot) in compare(results, method, other).items()
        ]
    )


def points(value: float | None) -> str:
    return "-" if value is None else f"{100 * _zeroed(value):+.1f}"


def bounds_text(bounds: list[float] | None) -> str:
    return "-" if bounds is None else f"[{points(bounds[0])}, {points(bounds[1])}]"


def _wins(d: Difference) -> str:
    if not d.seeds:
        return "-"
    ties = f", {d.ties} tied" if d.ties else ""
    return f"{d.wins} of {len(d.seeds)}{ties}"


def p_text(p: float | None) -> str:
    return "-" if p is None else "<0.001" if p < 0.001 else f"{p:.3f}"


_SHORT = {"beats": "beats", "is beaten by": "beaten", "does not beat": "-"}


def tally(tests: Sequence[Tested]) -> str:
    """How many of ``tests`` pass the per-comparison rule, how many chance alone would give, and how
    many survive Holm over them, in one sentence."""
    passed = sum(t.verdict != "does not beat" for t in tests)
    survived = sum(holm_verdict(t) != "does not beat" for t in tests)
    return (
        f"{passed} of the {len(tests)} comparisons pass the per-comparison rule (if no learner differed "
        f"from another, about {ALPHA * len(tests):.1f} would pass by chance alone, half of them each "
        f"way); {survived} survive{'s' if survived == 1 else ''} Holm's correction over the "
        f"{len(tests)}."
    )


def comparison_lines(results: Results, *, tests: Sequence[Tested] | None = None) -> list[str]:
    """The family (``tests``, else :func:`family`): per comparison the mean, both intervals, seeds
    won, the p-value and the verdict before and after Holm's correction, with how many comparisons
    the table holds."""
    found = results.statistics or statistics(results)
    tests = family(results) if tests is None else tests
    if not tests:
        return []
    proposed = results.methods[found.proposed].label if found.proposed in results.methods else found.proposed
    count = len({(t.method, t.other) for t in tests})
    lines = [
        "",
        f"## Paired comparisons ({len(tests)}: {count} pairs x {len(METRICS)} metrics)",
        "",
        f"One learner minus another, paired by seed, in points of outcome matching: over all test episodes "
        f"(overall), averaged over the expert cells (cell average) and over the rare cells. The pairs: "
        f"{proposed} minus every other learner, and each other method minus each of the paper's "
        f"baselines and the initial learner. {100 * found.level:.0f}% intervals: {found.bootstrap_method} "
        f"({found.resamples} resamples, seed {found.seed}); {found.t_method}. Wins: seeds on which the "
        "first learner is higher. p: two-sided, the larger of the paired t test's and the bootstrap's, "
        f'so p < {ALPHA:g} when both intervals lie on one side of 0 (the verdict "beats" or '
        f"\"beaten\"). Holm: the verdict after Holm's step-down correction over the table's "
        f"{len(tests)} comparisons at {ALPHA:g} (the chance of any false verdict among them at most "
        f"{100 * ALPHA:.0f}%). {tally(tests)}",
        "",
        "| Comparison | Metric | Difference | Bootstrap interval | Paired t interval | Wins | p | Verdict "
        "| Holm |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    previous = None
    for t in tests:
        d = t.difference
        pair = f"{results.methods[t.method].label} − {results.methods[t.other].label}"
        lines.append(
            f"| {pair if pair != previous else ''} | {METRIC_NAMES.get(t.metric, t.metric)} | "
            f"{points(d.mean)} | {bounds_text(d.bootstrap_interval)} | {bounds_text(d.t_interval)} | "
            f"{_wins(d)} | {p_text(t.p)} | {_SHORT[t.verdict]} | {_SHORT[holm_verdict(t)]} |"
        )
        previous = pair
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
