"""The report of a run: results JSON, Markdown tables in the paper's layout, PNG plots.

Everything is computed from the files in the run directory, so a resumed run reports the same as an
uninterrupted one and the report can be rebuilt at any time. Cells are written in one notation
everywhere, the paper's: properties numbered from 1 in the spec's order, ``¬`` marking a violated one
(``1∧¬2∧3``), with a key naming the properties next to every table and plot.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sgda_spec.notation import cell_key, cell_notation, row_order

from . import plots, store
from ._mechanism import mechanism_lines, summed
from ._statistics import PROPOSED, Tested, cell_error_lines, comparison_lines, statistics
from .config import INITIAL, ExperimentConfig, JSONValue, Problem
from .layout import RunLayout
from .loop import round_compositions
from .methods import METHODS
from .outcomes import Specification, cell_count
from .reproducibility import TRAINED_RTOL
from .results import (
    UNKNOWN,
    CellInfo,
    Comparison,
    EpisodeOutcomes,
    Evaluation,
    Invocation,
    MethodResults,
    MethodSummary,
    Results,
    RoundComposition,
    RoundState,
    SeedResult,
    Stats,
    TestSetSummary,
)

__all__ = [
    "RARE",
    "cell_key",
    "cell_notation",
    "collect",
    "markdown",
    "provenance",
    "provenance_lines",
    "rare_cells",
    "tables",
    "write_report",
    "write_results",
]

INITIAL_LABEL = "Initial (no aggregation)"
RARE = 0.05
"""A cell is rare when the expert lands in it in less than this fraction of prior draws."""


def _stats(values: Sequence[float | None]) -> Stats:
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return Stats(mean=None, std=None, min=None, max=None, n=0)
    array = np.array(finite)
    return Stats(
        mean=float(array.mean()),
        std=float(array.std(ddof=1)) if array.size > 1 else 0.0,
        min=float(array.min()),
        max=float(array.max()),
        n=int(array.size),
    )


def rare_cells(draw_counts: Sequence[int], test_counts: Sequence[int]) -> list[int]:
    """Cells the expert reaches under the prior, but rarely, and that the test set holds."""
    draws = max(1, sum(draw_counts))
    return [c for c, n in enumerate(draw_counts) if 0 < n < RARE * draws and test_counts[c] > 0]


def label_of(name: str) -> str:
    """A learner's label in reports: the method's, or the initial learner's."""
    if name == INITIAL:
        return INITIAL_LABEL
    return METHODS.get(name).label if name in METHODS else name


def _mean(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def _difference(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def _timings(paths: Sequence[Path]) -> dict[str, float]:
    total: dict[str, float] = {}
    for path in paths:
        if path.exists():
            for phase, seconds in store.read_json(path).get("timings", {}).items():
                total[phase] = total.get(phase, 0.0) + float(seconds)
    return total


def _cells(spec: Specification) -> list[CellInfo]:
    n = len(spec.properties)
    weights = spec.partition.weights()
    return [
        CellInfo(
            index=i,
            label=spec.partition[i].label,
            holds=[bool((i >> j) & 1) for j in range(n)],
            weight=float(weights[i]),
        )
        for i in range(cell_count(spec))
    ]


def _learner(
    root: Path, learner: str, config: ExperimentConfig, present: list[int], rare: list[int], n_cells: int
) -> tuple[MethodResults, dict[str, str], list[Path]]:
    """One learner's results over the seeds, its cell per test episode and seed, and the state files
    it read (for the timings)."""
    per_seed: dict[str, SeedResult] = {}
    episodes: dict[str, str] = {}
    composition: dict[str, list[int]] = {}
    queries: dict[str, int] = {}
    confusion = np.zeros((n_cells, n_cells), dtype=np.int64)
    read: list[Path] = []
    layout = RunLayout(root)
    for seed in config.seeds:
        path = layout.evaluation(seed, learner)
        evaluation = Evaluation.from_json(store.read_json(path))
        read.append(path)
        confusion += np.array(evaluation.confusion, dtype=np.int64)
        episodes[str(seed)] = EpisodeOutcomes.encode(evaluation.learner_cells)
        rates = evaluation.per_cell
        per_seed[str(seed)] = SeedResult(
            outcome_matching=evaluation.outcome_matching,
            per_cell=rates,
            dtw_mean=evaluation.dtw_mean,
            dtw_median=evaluation.dtw_median,
            l1=evaluation.l1,
            cell_macro=_mean([rates[c] for c in present]),
            rare_macro=_mean([rates[c] for c in rare]),
        )
        states = [path / RunLayout.STATE for path in layout.checkpoints(seed, learner, config.rounds)]
        read.extend(states[1:])
        data = [RoundState.from_json(store.read_json(p)) for p in states]
        composition[str(seed)] = [int(x) for x in np.sum([d.composition for d in data], axis=0)]
        queries[str(seed)] = int(sum(d.expert_queries for d in data))
    results = MethodResults(
        label=label_of(learner),
        seeds=per_seed,
        summary=_summary(per_seed, n_cells),
        confusion=confusion.tolist(),
        training_composition=composition,
        expert_queries=queries,
    )
    return results, episodes, read


def _summary(per_seed: dict[str, SeedResult], n_cells: int) -> MethodSummary:
    rows = list(per_seed.values())
    return MethodSummary(
        outcome_matching=_stats([r.outcome_matching for r in rows]),
        cell_macro=_stats([r.cell_macro for r in rows]),
        rare_macro=_stats([r.rare_macro for r in rows]),
        dtw_mean=_stats([r.dtw_mean for r in rows]),
        l1=_stats([r.l1 for r in rows]),
        per_cell=[_stats([r.per_cell[c] for r in rows]) for c in range(n_cells)],
    )


def _comparisons(methods: dict[str, MethodResults], config: ExperimentConfig) -> dict[str, Comparison]:
    if PROPOSED not in config.arms:
        return {}
    out = {}
    for other in config.arms:
        if other == PROPOSED:
            continue
        # The seeds both have: all of the run's, or of merged results those both were run on.
        seeds = [s for s in methods[PROPOSED].seeds if s in methods[other].seeds]
        fields: dict[str, Stats | int] = {}
        for metric in ("outcome_matching", "rare_macro"):
            diffs = [
                _difference(
                    getattr(methods[PROPOSED].seeds[s], metric), getattr(methods[other].seeds[s], metric)
                )
                for s in seeds
            ]
            fields[f"{metric}_difference"] = _stats(diffs)
            fields[f"{metric}_sgda_better_seeds"] = int(sum(d is not None and d > 0 for d in diffs))
        out[other] = Comparison(seeds=len(seeds), **fields)  # type: ignore[arg-type]
    return out


def collect(root: Path, problem: Problem, config: ExperimentConfig, spec: Specification) -> Results:
    """The results of the seeds ``config.seeds`` from the run directory ``root`` (no timings of the
    invocation: :func:`write_report` adds them)."""
    n_cells = cell_count(spec)
    layout = RunLayout(root)
    test = store.read_json(layout.test_set[1])
    present = [c for c in range(n_cells) if test["counts"][c] > 0]
    rare = rare_cells(test["draw_counts"], test["counts"])
    methods: dict[str, MethodResults] = {}
    episodes: dict[str, dict[str, str]] = {}
    state_files: list[Path] = layout.chunk_summaries()
    for learner in config.learners:
        methods[learner], episodes[learner], read = _learner(root, learner, config, present, rare, n_cells)
        state_files += read
    state_files += [layout.initial(seed) / RunLayout.STATE for seed in config.seeds]
    identity = json.dumps({k: test[k] for k in ("conditions", "seeds", "cells")}, sort_keys=True)
    results = Results(
        problem=store.to_jsonable(problem.description),
        config=config,
        properties=[p.name for p in spec.properties],
        cells=_cells(spec),
        test_set=TestSetSummary(
            episodes=len(test["seeds"]),
            counts=test["counts"],
            draws=test["draws"],
            draw_counts=test["draw_counts"],
            short_cells=test["short_cells"],
            rare_cells=rare,
            unreached_cells=test["unreached_cells"],
            min_per_cell=config.test_min_per_cell,
        ),
        methods=methods,
        sgda_vs=_comparisons(methods, config),
        phase_seconds=_timings(state_files),
        episodes=EpisodeOutcomes(
            test_set_sha256=hashlib.sha256(identity.encode()).hexdigest(),
            expert_cells=[int(c) for c in test["cells"]],
            learner_cells=episodes,
        ),
        compositions=round_compositions(root, problem, config, n_cells),
    )
    return dataclasses.replace(results, statistics=statistics(results))


def provenance(invocations: Sequence[Invocation]) -> tuple[list[dict[str, JSONValue] | str], list[str]]:
    """The distinct fingerprints and commits of the invocations that computed steps, in order of first
    appearance; :data:`UNKNOWN` stands for those an invocation did not record."""
    fingerprints: list[dict[str, JSONValue] | str] = []
    commits: list[str] = []
    for invocation in invocations:
        if not invocation.computed:
            continue
        recorded: list[dict[str, JSONValue] | str] = [*invocation.fingerprints] or [UNKNOWN]
        for found in recorded:
            if found not in fingerprints:
                fingerprints.append(found)
        commit = invocation.commit or UNKNOWN
        if commit not in commits:
            commits.append(commit)
    return fingerprints or [UNKNOWN], commits or [UNKNOWN]


# ---------------------------------------------------------------------------------------------------
# Markdown


def _pct(stats: Stats) -> str:
    if stats.mean is None:
        return "-"
    text = f"{100 * stats.mean:.0f}%"
    return text + (f" ± {100 * (stats.std or 0.0):.0f}" if stats.n > 1 else "")


def _num(stats: Stats, digits: int) -> str:
    if stats.mean is None:
        return "-"
    text = f"{stats.mean:.{digits}f}"
    return text + (f" ± {stats.std or 0.0:.{digits}f}" if stats.n > 1 else "")


def _invocations(invocations: Sequence[Invocation]) -> str:
    if not invocations:
        return ""
    walls = ", ".join(
        f"{i.wall_seconds:.0f} s ({i.workers} workers, from {i.started}"
        f"{'' if i.completed else ', interrupted'})"
        for i in invocations
    )
    return f"Invocations that ran jobs: {walls}. "


def _row(values: Sequence[str]) -> str:
    return "| " + " | ".join(values) + " |"


def _best(values: Sequence[float | None], *, high: bool) -> set[int]:
    """The rows to mark best: none when every row has the same value (nothing stands out)."""
    finite = [(v, i) for i, v in enumerate(values) if v is not None]
    if len({v for v, _ in finite}) < 2:
        return set()
    target = max(finite)[0] if high else min(finite)[0]
    return {i for v, i in finite if abs(v - target) < 1e-12}


def _header(results: Results) -> list[str]:
    config = results.config
    seeds = config.seeds
    problem = ", ".join(f"{k}={v}" for k, v in results.problem.items())
    rounds = (
        f"{config.rounds} rounds of k={config.samples} sampled / m={config.selected} selected"
        if config.rounds
        else "no aggregation rounds (a reference run: only the initial learner is evaluated)"
    )
    lines = [
        "# SGDA experiment",
        "",
        f"Problem: {problem}.",
        f"Seeds: {', '.join(str(s) for s in seeds)}; per seed: {config.initial_episodes} initial expert "
        f"episodes, {rounds}; BC {'x'.join(str(h) for h in config.learner.hidden)} MLP, "
        f"{config.learner.epochs} epochs. Values are mean ± standard deviation over seeds (n={len(seeds)}).",
        f"Cells are conjunctions of the properties, numbered ({cell_key(results.properties)}), e.g. "
        f"{cell_notation([j % 2 == 0 for j in range(len(results.properties))])}.",
    ]
    if list(results.configured_seeds or seeds) != list(seeds):
        lines.append(
            f"**Partial report**: the run is configured for seeds {results.configured_seeds}; "
            "only the seeds above are complete."
        )
    uneven = [m for m, e in results.methods.items() if [int(s) for s in e.seeds] != list(seeds)]
    if uneven:
        lines.append(
            "Not every learner has every seed: "
            + "; ".join(f"{results.methods[m].label}: {', '.join(results.methods[m].seeds)}" for m in uneven)
            + " (comparisons pair the seeds both learners have)."
        )
    if results.sources:
        lines.append(f"Merged from: {', '.join(f'`{s}`' for s in results.sources)}.")
    return lines


def _overall(results: Results, rows: list[str]) -> list[str]:
    table = results.methods
    cells = results.cells
    rare = results.test_set.rare_cells
    lines = [
        "",
        "## Overall",
        "",
        "Outcome matching over all test episodes (higher is better); averaged over the expert cells (each "
        "cell counts the same); averaged over the rare cells (under "
        f"{100 * RARE:.0f}% of the expert's prior outcomes: "
        f"{', '.join(cell_notation(cells[c].holds) for c in rare) or 'none'}). DTW distance between the "
        f"expert's and the learner's paths ({results.path_unit}, lower is better), its mean and its median "
        "over the test episodes, each averaged over seeds (the mean is carried by the few episodes whose "
        "paths part, the median by the typical one), L1 loss on the expert's test state-action pairs (lower "
        "is better).",
        "",
        "| Method | Outcome matching | Cell-averaged | Rare cells | DTW mean | DTW median | L1 test loss "
        "| Expert episodes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    summaries = [table[m].summary for m in rows]
    # The median is not in the summary (results files written before it was reported stay readable).
    dtw_medians = [_stats([s.dtw_median for s in table[m].seeds.values()]) for m in rows]
    best_match = _best([s.outcome_matching.mean for s in summaries], high=True)
    best_macro = _best([s.cell_macro.mean for s in summaries], high=True)
    best_rare = _best([s.rare_macro.mean for s in summaries], high=True)
    best_dtw = _best([s.dtw_mean.mean for s in summaries], high=False)
    best_median = _best([s.mean for s in dtw_medians], high=False)
    best_l1 = _best([s.l1.mean for s in summaries], high=False)
    for i, m in enumerate(rows):
        summary = table[m].summary
        queries = sorted(set(table[m].expert_queries.values()))

        def mark(text: str, best: set[int], i: int = i) -> str:
            return f"**{text}**" if i in best and len(rows) > 1 else text

        values = [
            table[m].label,
            mark(_pct(summary.outcome_matching), best_match),
            mark(_pct(summary.cell_macro), best_macro),
            mark(_pct(summary.rare_macro), best_rare),
            mark(_num(summary.dtw_mean, 1), best_dtw),
            mark(_num(dtw_medians[i], 2), best_median),
            mark(_num(summary.l1, 3), best_l1),
            ", ".join(str(q) for q in queries),
        ]
        lines.append(_row(values))
    return lines


def _per_cell(results: Results, rows: list[str]) -> list[str]:
    counts, cells, table = results.test_set.counts, results.cells, results.methods
    lines = [
        "",
        "## Outcome matching per expert cell (the paper's Table 1 layout)",
        "",
        f"Key: {cell_key(results.properties)}. A dash: no test episode of the expert landed in the cell.",
        "",
        f"| Cell | # Outcomes | {' | '.join(table[m].label for m in rows)} |",
        "|---|---|" + "---|" * len(rows),
    ]
    for c in row_order(cells):
        stats = [table[m].summary.per_cell[c] for m in rows]
        best = _best([s.mean for s in stats], high=True) if len(rows) > 1 else set()
        values = [f"**{_pct(s)}**" if j in best else _pct(s) for j, s in enumerate(stats)]
        lines.append(f"| {cell_notation(cells[c].holds)} | {counts[c]} | {' | '.join(values)} |")
    lines += cell_error_lines(results, rows, row_order(cells))
    test = results.test_set
    lines += [
        "",
        f"Test set: {test.episodes} expert episodes chosen from {test.draws} prior draws, at least "
        f"{test.min_per_cell} per cell where the prior reached it.",
    ]
    if test.unreached_cells:
        labels = ", ".join(cell_notation(cells[c].holds) for c in test.unreached_cells)
        lines.append(f"Cells the expert never reached in {test.draws} draws: {labels}.")
    short = [c for c in test.short_cells if c not in test.unreached_cells]
    if short:
        lines.append(
            "Cells below the minimum: "
            + ", ".join(f"{cell_notation(cells[c].holds)} ({counts[c]})" for c in short)
            + "."
        )
    return lines


def _training_lines(results: Results, rows: list[str]) -> list[str]:
    cells = results.cells
    order = row_order(cells)
    lines = [
        "",
        "## Training data: expert episodes per cell (all seeds)",
        "",
        f"| Method | {' | '.join(cell_notation(cells[c].holds) for c in order)} |",
        "|---|" + "---|" * len(cells),
    ]
    for m in rows:
        total = np.sum(list(results.methods[m].training_composition.values()), axis=0)
        share = total / max(1, total.sum())
        lines.append(
            f"| {results.methods[m].label} | " + " | ".join(f"{100 * share[c]:.0f}%" for c in order) + " |"
        )
    return lines


def _round_cells(rounds: Sequence[RoundComposition], order: list[int]) -> list[tuple[str, str]]:
    """One round of a method over all seeds: (what, the table's cells) for the pool's learner cells,
    the selected demonstrations' expert cells and, for a method that aims at cells, reached/aimed."""
    out = []
    for what, field in (("pool (learner)", "pool"), ("selected (expert)", "selected_expert")):
        total = summed(rounds, field)
        if total is not None:
            share = total / max(1, total.sum())
            out.append((what, " | ".join(f"{100 * share[c]:.0f}%" for c in order)))
    hits, aimed = summed(rounds, "hits"), summed(rounds, "aimed")
    if hits is not None and aimed is not None:
        out.append(("aimed at: reached/tries", " | ".join(f"{hits[c]}/{aimed[c]}" for c in order)))
    return out


def _round_lines(results: Results, rows: list[str]) -> list[str]:
    """Round by round (all seeds): the learner's cells over the pool and the expert's cells of the
    selected demonstrations (the shares the paper discusses), and how often aiming at a cell hit it."""
    order = row_order(results.cells)
    lines = [
        "",
        "Per round (all seeds): the learner's cells over each method's pool, the expert's over the "
        "demonstrations it selected, and for methods that aim at cells how many of the guided samples "
        "aimed at each cell reached it.",
        "",
        f"| Method | Round | Cells of | {' | '.join(cell_notation(results.cells[c].holds) for c in order)} |",
        "|---|---|---|" + "---|" * len(order),
    ]
    for m in (m for m in rows if m != INITIAL):
        for r in range(results.config.rounds):
            rounds = [seed[r] for seed in results.compositions.get(m, {}).values()]
            for what, cells in _round_cells(rounds, order):
                lines.append(f"| {results.methods[m].label} | {r + 1} | {what} | {cells} |")
    return lines if len(lines) > 5 else []


def _compute_lines(results: Results) -> list[str]:
    phases = results.phase_seconds
    return [
        "",
        "## Compute",
        "",
        (
            f"Wall time of the last invocation: {results.wall_seconds:.0f} s. "
            if results.wall_seconds is not None
            else "This report was written without running anything (report only). "
            if not results.sources
            else "This report merges stored results (nothing was run). "
        )
        + _invocations(results.invocations)
        + "Time per phase, summed over jobs "
        "(jobs run in parallel, so the sum exceeds the wall time):",
        "",
        "| Phase | Seconds |",
        "|---|---|",
        *[f"| {phase} | {seconds:.0f} |" for phase, seconds in sorted(phases.items(), key=lambda kv: -kv[1])],
        "",
        "Plots: `outcome_matching.png`, `dtw.png`, `per_cell.png`, `confusion.png`.",
        "",
    ]


def describe_fingerprint(found: dict[str, JSONValue] | str) -> str:
    """A fingerprint in one line: versions, code paths, and the variables that steer them."""
    if isinstance(found, str):
        return found
    variables = ", ".join(f"{k}={v}" for k, v in found.items() if k.isupper() and v is not None)
    blas = found.get("blas")
    mkl = (
        [b for b in blas if isinstance(b, str) and "Math Kernel Library" in b]
        if isinstance(blas, list)
        else []
    )
    cpu = ", ".join(str(found[k]) for k in ("machine", "cpu_vendor", "cpu_model") if found.get(k))
    parts = [
        f"Python {found.get('python')}, numpy {found.get('numpy')}, torch {found.get('torch')}",
        f"torch CPU path {found.get('cpu_capability')}, CPU {found.get('cpu_isa', 'unknown')} "
        f"({cpu})",
        ("MKL " + mkl[0].split("Version")[-1].split("-")[0].strip() if mkl else "no MKL")
        + (f" on its {found['mkl_branch']} branch" if found.get("mkl_branch") else ""),
        variables or "no MKL/ATen variable set",
    ]
    return "; ".join(parts)


def provenance_lines(results: Results) -> list[str]:
    """Which code, commands and machines computed the results (``##`` section)."""
    commands = [i.command for i in results.invocations if i.computed and i.command]
    lines = [
        "",
        "## Provenance",
        "",
        f"Code (git commits of the invocations that computed steps): {', '.join(results.commits)}.",
        "Commands: " + ("; ".join(f"`{c}`" for c in dict.fromkeys(commands)) or "unknown") + ".",
        "Processes that computed steps (bit for bit reproducible on the same fingerprint):",
        "",
        *[f"- {describe_fingerprint(f)}" for f in results.fingerprints],
    ]
    merged = _merge_lines(results)
    return [*lines, *(["", *merged] if merged else [])]


def _merge_lines(results: Results) -> list[str]:
    """What merging changed: code changed since the runs, and seeds of other machines."""
    lines: list[str] = []
    if results.changed_since:
        lines.append(
            f"Built from the stored results; changed since the run: {', '.join(results.changed_since)}."
        )
    if results.low_bit_differences:
        lines.append(
            "Seeds computed on machines of other fingerprints, equal but for the low bits of trained "
            f"floats (within {TRAINED_RTOL:g} relative): {'; '.join(results.low_bit_differences)}."
        )
    if results.machine_drift:
        lines.append(
            "Merged across machines (`--across-machines`): these seeds were computed on machines of "
            "other fingerprints and differ beyond the low bits; the first input's numbers are kept, and "
            "the methods another input added on them started from that machine's learners (paired by "
            f"seed: the same data and test set, learners that differ by this drift): "
            f"{'; '.join(results.machine_drift)}."
        )
    return lines


def tables(results: Results, *, tests: Sequence[Tested] | None = None) -> list[str]:
    """The report's tables with their text (``##`` sections): overall, per cell, the paired
    comparisons (``tests``: the results' family, when the caller has computed it), training data."""
    rows = [*results.config.arms, INITIAL]
    return [
        *_overall(results, rows),
        *_per_cell(results, rows),
        *comparison_lines(results, tests=tests),
        *_training_lines(results, rows),
        *_round_lines(results, rows),
        *mechanism_lines(results, rows),
    ]


def markdown(results: Results) -> str:
    """report.md: the overall table, the per-cell table, the paired comparison, training data, compute."""
    return "\n".join(
        [*_header(results), *tables(results), *_compute_lines(results), *provenance_lines(results)]
    )


def write_report(
    root: Path,
    problem: Problem,
    config: ExperimentConfig,
    spec: Specification,
    *,
    wall_seconds: float | None,
    job_seconds: dict[str, float],
    configured_seeds: Sequence[int] | None = None,
    changed_since: Sequence[str] = (),
) -> Results:
    """Writes results.json, report.md and the plots under ``root/report``. ``wall_seconds`` and
    ``job_seconds`` describe the last invocation (jobs it did not have to run are absent). With
    ``configured_seeds``, ``config.seeds`` is the subset evaluated so far of an unfinished run;
    ``changed_since`` names the fingerprints that differ now from the run's (report only)."""
    invocations = RunLayout(root).invocations
    results = dataclasses.replace(
        collect(root, problem, config, spec),
        wall_seconds=wall_seconds,
        job_seconds=dict(job_seconds),
        configured_seeds=list(config.seeds if configured_seeds is None else configured_seeds),
        changed_since=list(changed_since),
        invocations=[Invocation.from_json(i) for i in store.read_json(invocations)]
        if invocations.exists()
        else [],
        path_unit=problem.path_unit,
    )
    fingerprints, commits = provenance(results.invocations)
    results = dataclasses.replace(results, fingerprints=fingerprints, commits=commits)
    write_results(results, RunLayout(root).report)
    return results


def write_results(results: Results, directory: Path) -> None:
    """results.json (with its SHA-256 sidecar), report.md and the plots, into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    store.write_json(directory / RunLayout.RESULTS, results.to_json())
    store.write_bytes(directory / RunLayout.REPORT, markdown(results).encode())
    plots.plots(results, directory)
