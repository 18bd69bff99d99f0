"""The report of a run: results JSON, Markdown tables in the paper's layout, PNG plots.

Everything is computed from the files in the run directory, so a resumed run reports the same as an
uninterrupted one and the report can be rebuilt at any time.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import store
from .loop import INITIAL, METHOD_LABELS, ExperimentConfig
from .outcomes import Specification, cell_count

if TYPE_CHECKING:
    from .loop import Problem


def _stats(values: Sequence[float | None]) -> dict[str, Any]:
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    array = np.array(finite)
    return {
        "mean": float(array.mean()),
        "std": float(array.std(ddof=1)) if array.size > 1 else 0.0,
        "min": float(array.min()),
        "max": float(array.max()),
        "n": int(array.size),
    }


RARE = 0.05
"""A cell is rare when the expert lands in it in less than this fraction of prior draws."""


def rare_cells(draw_counts: Sequence[int], test_counts: Sequence[int]) -> list[int]:
    """Cells the expert reaches under the prior, but rarely, and that the test set holds."""
    draws = max(1, sum(draw_counts))
    return [c for c, n in enumerate(draw_counts) if 0 < n < RARE * draws and test_counts[c] > 0]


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


def collect(root: Path, problem: Problem, config: ExperimentConfig, spec: Specification) -> dict[str, Any]:
    n_cells = cell_count(spec)
    names = [p.name for p in spec.properties]
    cells = [
        {
            "index": i,
            "label": spec.partition[i].label,
            "holds": [bool((i >> j) & 1) for j in range(len(names))],
            "weight": float(spec.partition.weights()[i]),
        }
        for i in range(n_cells)
    ]
    test = store.read_json(root / "test" / "testset.json")
    present = [c for c in range(n_cells) if test["counts"][c] > 0]
    rare = rare_cells(test["draw_counts"], test["counts"])
    learners = (INITIAL, *config.methods)
    methods: dict[str, Any] = {}
    state_files: list[Path] = sorted((root / "test").glob("chunk*.json"))
    for learner in learners:
        per_seed: dict[str, Any] = {}
        composition: dict[str, list[int]] = {}
        queries: dict[str, int] = {}
        confusion = np.zeros((n_cells, n_cells), dtype=np.int64)
        for seed in config.seeds:
            evaluation = store.read_json(root / f"seed{seed}" / learner / "eval.json")
            state_files.append(root / f"seed{seed}" / learner / "eval.json")
            confusion += np.array(evaluation["confusion"], dtype=np.int64)
            per_seed[str(seed)] = {
                key: evaluation[key]
                for key in ("outcome_matching", "per_cell", "dtw_mean", "dtw_median", "l1")
            }
            rates = evaluation["per_cell"]
            per_seed[str(seed)]["cell_macro"] = _mean([rates[c] for c in present])
            per_seed[str(seed)]["rare_macro"] = _mean([rates[c] for c in rare])
            states = [root / f"seed{seed}" / INITIAL / "state.json"]
            if learner != INITIAL:
                states += [
                    root / f"seed{seed}" / learner / f"round{r}" / "state.json" for r in range(config.rounds)
                ]
            data = [store.read_json(p) for p in states]
            if learner != INITIAL:
                state_files.extend(states[1:])
            composition[str(seed)] = list(
                np.sum([d["composition"] for d in data], axis=0).astype(int).tolist()
            )
            queries[str(seed)] = int(sum(d["expert_queries"] for d in data))
        rows = list(per_seed.values())
        methods[learner] = {
            "label": METHOD_LABELS.get(learner, "Initial (no aggregation)"),
            "seeds": per_seed,
            "summary": {
                "outcome_matching": _stats([r["outcome_matching"] for r in rows]),
                "cell_macro": _stats([r["cell_macro"] for r in rows]),
                "rare_macro": _stats([r["rare_macro"] for r in rows]),
                "dtw_mean": _stats([r["dtw_mean"] for r in rows]),
                "l1": _stats([r["l1"] for r in rows]),
                "per_cell": [_stats([r["per_cell"][c] for r in rows]) for c in range(n_cells)],
            },
            "confusion": confusion,
            "training_composition": composition,
            "expert_queries": queries,
        }
    state_files += [root / f"seed{seed}" / INITIAL / "state.json" for seed in config.seeds]
    comparison: dict[str, Any] = {}
    if "sgda" in config.methods:
        for other in config.methods:
            if other == "sgda":
                continue
            comparison[other] = {"seeds": len(config.seeds)}
            for metric in ("outcome_matching", "rare_macro"):
                diffs = [
                    _difference(
                        methods["sgda"]["seeds"][str(s)][metric], methods[other]["seeds"][str(s)][metric]
                    )
                    for s in config.seeds
                ]
                comparison[other][f"{metric}_difference"] = _stats(diffs)
                comparison[other][f"{metric}_sgda_better_seeds"] = int(
                    sum(d is not None and d > 0 for d in diffs)
                )
    return {
        "problem": problem.description,
        "config": config.to_json(),
        "properties": names,
        "cells": cells,
        "test_set": {
            "episodes": len(test["seeds"]),
            "counts": test["counts"],
            "draws": test["draws"],
            "draw_counts": test["draw_counts"],
            "short_cells": test["short_cells"],
            "rare_cells": rare,
            "unreached_cells": test["unreached_cells"],
            "min_per_cell": config.test_min_per_cell,
        },
        "methods": methods,
        "sgda_vs": comparison,
        "phase_seconds": _timings(state_files),
    }


# ---------------------------------------------------------------------------------------------------
# Markdown


def _row_order(cells: Sequence[dict[str, Any]]) -> list[int]:
    """The paper's row order: property 1 first, satisfied (check) before violated (cross)."""
    return sorted(range(len(cells)), key=lambda i: [not h for h in cells[i]["holds"]])


def _pct(stats: dict[str, Any]) -> str:
    if stats["mean"] is None:
        return "-"
    text = f"{100 * stats['mean']:.0f}%"
    return text + (f" ± {100 * stats['std']:.0f}" if stats["n"] > 1 else "")


def _num(stats: dict[str, Any], digits: int) -> str:
    if stats["mean"] is None:
        return "-"
    text = f"{stats['mean']:.{digits}f}"
    return text + (f" ± {stats['std']:.{digits}f}" if stats["n"] > 1 else "")


def _scaled(stats: dict[str, Any], factor: float) -> dict[str, Any]:
    scaled = {k: None if stats[k] is None else factor * stats[k] for k in ("mean", "std", "min", "max")}
    return {**stats, **scaled}


def _marks(holds: Sequence[bool]) -> str:
    return "".join("✓" if h else "✗" for h in holds)


def _invocations(invocations: Sequence[dict[str, Any]]) -> str:
    if not invocations:
        return ""
    walls = ", ".join(
        f"{i['wall_seconds']:.0f} s ({i['workers']} workers, from {i['started']}"
        f"{'' if i.get('completed', True) else ', interrupted'})"
        for i in invocations
    )
    return f"Invocations that ran jobs: {walls}. "


def _best(values: Sequence[float | None], *, high: bool) -> set[int]:
    finite = [(v, i) for i, v in enumerate(values) if v is not None]
    if not finite:
        return set()
    target = max(finite)[0] if high else min(finite)[0]
    return {i for v, i in finite if abs(v - target) < 1e-12}


def markdown(results: dict[str, Any]) -> str:
    config = results["config"]
    methods: list[str] = list(config["methods"])
    table = results["methods"]
    cells = results["cells"]
    names = results["properties"]
    seeds = config["seeds"]
    problem = ", ".join(f"{k}={v}" for k, v in results["problem"].items())
    rare = results["test_set"]["rare_cells"]
    lines = [
        "# SGDA experiment",
        "",
        f"Problem: {problem}.",
        f"Seeds: {', '.join(str(s) for s in seeds)}; per seed: {config['initial_episodes']} initial expert "
        "episodes, "
        f"{config['rounds']} rounds of k={config['samples']} sampled / m={config['selected']} selected; "
        f"BC {'x'.join(str(h) for h in config['learner']['hidden'])} MLP, "
        f"{config['learner']['epochs']} epochs. "
        f"Values are mean ± standard deviation over seeds (n={len(seeds)}).",
        *(
            [
                f"**Partial report**: the run is configured for seeds {results['configured_seeds']}; "
                "only the seeds above are complete."
            ]
            if list(results.get("configured_seeds", seeds)) != list(seeds)
            else []
        ),
        *(
            [f"Built from the stored results; changed since the run: {', '.join(results['changed_since'])}."]
            if results.get("changed_since")
            else []
        ),
        "",
        "## Overall",
        "",
        "Outcome matching over all test episodes; averaged over the expert cells (each cell counts the "
        f"same); averaged over the rare cells (under {100 * RARE:.0f}% of the expert's prior outcomes: "
        f"{', '.join(_marks(cells[c]['holds']) for c in rare) or 'none'}). DTW between expert and learner "
        "ego paths (m), L1 on the expert's test state-action pairs.",
        "",
        "| Method | Outcome matching | Cell-averaged | Rare cells | DTW distance | L1 test loss "
        "| Expert episodes |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = [*methods, INITIAL]
    best_match = _best([table[m]["summary"]["outcome_matching"]["mean"] for m in methods], high=True)
    best_macro = _best([table[m]["summary"]["cell_macro"]["mean"] for m in methods], high=True)
    best_rare = _best([table[m]["summary"]["rare_macro"]["mean"] for m in methods], high=True)
    best_dtw = _best([table[m]["summary"]["dtw_mean"]["mean"] for m in methods], high=False)
    best_l1 = _best([table[m]["summary"]["l1"]["mean"] for m in methods], high=False)
    for i, m in enumerate(rows):
        summary = table[m]["summary"]
        queries = sorted(set(table[m]["expert_queries"].values()))

        def mark(text: str, best: set[int], i: int = i) -> str:
            return f"**{text}**" if i in best else text

        lines.append(
            f"| {table[m]['label']} | {mark(_pct(summary['outcome_matching']), best_match)} | "
            f"{mark(_pct(summary['cell_macro']), best_macro)} | "
            f"{mark(_pct(summary['rare_macro']), best_rare)} | "
            f"{mark(_num(summary['dtw_mean'], 1), best_dtw)} | {mark(_num(summary['l1'], 3), best_l1)} | "
            f"{', '.join(str(q) for q in queries)} |"
        )
    header = " | ".join(f"({j + 1}) {n.replace('_', ' ')}" for j, n in enumerate(names))
    lines += [
        "",
        "## Outcome matching per expert cell (the paper's Table 1 layout)",
        "",
        f"| {header} | # Outcomes | {' | '.join(table[m]['label'] for m in methods)} |",
        "|" + "---|" * (len(names) + 1 + len(methods)),
    ]
    counts = results["test_set"]["counts"]
    for c in _row_order(cells):
        marks = " | ".join("✓" if h else "✗" for h in cells[c]["holds"])
        stats = [table[m]["summary"]["per_cell"][c] for m in methods]
        best = _best([s["mean"] for s in stats], high=True)
        values = [f"**{_pct(s)}**" if j in best else _pct(s) for j, s in enumerate(stats)]
        lines.append(f"| {marks} | {counts[c]} | {' | '.join(values)} |")
    test = results["test_set"]
    lines += [
        "",
        f"Test set: {test['episodes']} expert episodes chosen from {test['draws']} prior draws, at least "
        f"{test['min_per_cell']} per cell where the prior reached it.",
    ]
    smallest = min((n for n in counts if n > 0), default=0)
    if smallest:
        lines.append(
            f"A rate over n episodes has a binomial standard error of up to 50/sqrt(n) points: "
            f"{50 / math.sqrt(smallest):.0f} for the smallest cell (n={smallest}); the ± values are the "
            "spread over seeds only."
        )
    if test["unreached_cells"]:
        labels = ", ".join(cells[c]["label"] for c in test["unreached_cells"])
        lines.append(f"Cells the expert never reached in {test['draws']} draws: {labels}.")
    short = [c for c in test["short_cells"] if c not in test["unreached_cells"]]
    if short:
        lines.append(
            "Cells below the minimum: " + ", ".join(f"{cells[c]['label']} ({counts[c]})" for c in short) + "."
        )
    if results["sgda_vs"]:
        lines += ["", "## SGDA against each baseline (paired by seed)", ""]
        lines += [
            "| Baseline | Outcome matching: SGDA minus baseline | SGDA better | "
            "Rare cells: SGDA minus baseline | SGDA better |",
            "|---|---|---|---|---|",
        ]
        for other, row in results["sgda_vs"].items():
            overall, rare_diff = row["outcome_matching_difference"], row["rare_macro_difference"]
            lines.append(
                f"| {table[other]['label']} | {_num(_scaled(overall, 100.0), 1)} points | "
                f"{row['outcome_matching_sgda_better_seeds']} of {row['seeds']} seeds | "
                f"{_num(_scaled(rare_diff, 100.0), 1)} points | "
                f"{row['rare_macro_sgda_better_seeds']} of {row['seeds']} seeds |"
            )
    lines += [
        "",
        "## Training data: expert episodes per cell (all seeds)",
        "",
        f"| Method | {' | '.join(_marks(cells[c]['holds']) for c in _row_order(cells))} |",
        "|---|" + "---|" * len(cells),
    ]
    for m in rows:
        total = np.sum([v for v in table[m]["training_composition"].values()], axis=0)
        share = total / max(1, total.sum())
        lines.append(
            f"| {table[m]['label']} | "
            + " | ".join(f"{100 * share[c]:.0f}%" for c in _row_order(cells))
            + " |"
        )
    phases = results["phase_seconds"]
    lines += [
        "",
        "## Compute",
        "",
        (
            f"Wall time of the last invocation: {results['wall_seconds']:.0f} s. "
            if results["wall_seconds"] is not None
            else "This report was written without running anything (report only). "
        )
        + _invocations(results.get("invocations", []))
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
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# Plots


def _short_label(holds: Sequence[bool]) -> str:
    return "∧".join(f"{j + 1}" if h else f"¬{j + 1}" for j, h in enumerate(holds))


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    store.write_bytes(path, buffer.getvalue())
    return path


def plots(results: dict[str, Any], directory: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(results["config"]["methods"])
    table = results["methods"]
    labels = [table[m]["label"] for m in methods]
    written = []

    def metric_plot(key: str, ylabel: str, name: str, scale: float) -> None:
        fig, ax = plt.subplots(figsize=(1.6 * len(methods) + 2, 3.6))
        for i, m in enumerate(methods):
            values = [v[key] * scale for v in table[m]["seeds"].values() if v[key] is not None]
            stats = table[m]["summary"][key]
            if stats["mean"] is None:
                continue
            ax.bar(
                i,
                stats["mean"] * scale,
                yerr=stats["std"] * scale if stats["n"] > 1 else None,
                capsize=4,
                color=f"C{i}",
                alpha=0.8,
            )
            ax.scatter([i] * len(values), values, color="k", s=12, zorder=3)
        ax.set_xticks(range(len(methods)), labels)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{ylabel} (bars: mean ± sd over seeds; dots: seeds)", fontsize=9)
        fig.tight_layout()
        written.append(_save(fig, directory / name))

    metric_plot("outcome_matching", "Outcome matching (%)", "outcome_matching.png", 100.0)
    metric_plot("dtw_mean", "Mean DTW distance (m)", "dtw.png", 1.0)

    cells = results["cells"]
    order = _row_order(cells)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(order) + 2), 3.8))
    width = 0.8 / len(methods)
    for i, m in enumerate(methods):
        stats = [table[m]["summary"]["per_cell"][c] for c in order]
        # Cells without test episodes get no bar (NaN), not a bar at 0.
        means = [100 * s["mean"] if s["mean"] is not None else np.nan for s in stats]
        spread = any(s["n"] > 1 for s in stats)
        errors = [100 * s["std"] if s["mean"] is not None else np.nan for s in stats]
        ax.bar(
            np.arange(len(order)) + (i - (len(methods) - 1) / 2) * width,
            means,
            width,
            yerr=errors if spread else None,
            capsize=2,
            label=table[m]["label"],
            color=f"C{i}",
        )
    counts = results["test_set"]["counts"]
    ax.set_xticks(
        range(len(order)), [f"{_short_label(cells[c]['holds'])}\n(n={counts[c]})" for c in order], fontsize=8
    )
    ax.set_ylabel("Outcome matching (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, ncol=len(methods), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    fig.tight_layout()
    written.append(_save(fig, directory / "per_cell.png"))

    fig, axes = plt.subplots(1, len(methods), figsize=(3.4 * len(methods), 4.4), squeeze=False)
    ticks = [_short_label(cells[c]["holds"]) for c in order]
    for ax, m in zip(axes[0], methods, strict=True):
        confusion = np.asarray(table[m]["confusion"], dtype=float)[np.ix_(order, order)]
        column = confusion.sum(axis=0, keepdims=True)
        shares = np.divide(confusion, column, out=np.zeros_like(confusion), where=column > 0)
        ax.imshow(shares, vmin=0, vmax=1, cmap="viridis")
        for (row, col), count in np.ndenumerate(confusion):
            if count:
                colour = "black" if shares[row, col] > 0.6 else "white"
                ax.text(col, row, f"{count:.0f}", ha="center", va="center", fontsize=5, color=colour)
        ax.set_title(table[m]["label"], fontsize=9)
        ax.set_xticks(range(len(order)), ticks, rotation=90, fontsize=6)
        ax.set_yticks(range(len(order)), ticks, fontsize=6)
        ax.set_xlabel("expert cell", fontsize=8)
        ax.set_ylabel("learner cell", fontsize=8)
    fig.suptitle(
        "Learner cell given expert cell (colour: share of the column; numbers: episodes, all seeds)",
        fontsize=9,
    )
    fig.tight_layout()
    written.append(_save(fig, directory / "confusion.png"))
    return written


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
) -> dict[str, Any]:
    """Writes results.json, report.md and the plots under ``root/report``. ``wall_seconds`` and
    ``job_seconds`` describe the last invocation (jobs it did not have to run are absent). With
    ``configured_seeds``, ``config.seeds`` is the subset evaluated so far of an unfinished run;
    ``changed_since`` names the fingerprints that differ now from the run's (report only)."""
    results = collect(root, problem, config, spec)
    results["wall_seconds"] = wall_seconds
    results["job_seconds"] = job_seconds
    results["configured_seeds"] = list(config.seeds if configured_seeds is None else configured_seeds)
    results["changed_since"] = list(changed_since)
    invocations = root / "invocations.json"
    results["invocations"] = store.read_json(invocations) if invocations.exists() else []
    directory = root / "report"
    directory.mkdir(exist_ok=True)
    store.write_json(directory / "results.json", results)
    store.write_bytes(directory / "report.md", markdown(store.to_jsonable(results)).encode())
    plots(store.to_jsonable(results), directory)
    return results
