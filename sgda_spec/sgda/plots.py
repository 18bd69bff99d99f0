"""The report's plots, from the typed results: every plot titled, axes labelled with units and the
direction that is better, seeds shown as points, cells in the report's notation with a key.

matplotlib is imported by the functions that draw, so importing this module (the report does) stays
cheap for commands that write no figure."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from sgda_spec.notation import cell_key, cell_notation, row_order

from . import store
from .config import INITIAL
from .results import Results, Stats
from .stats import Difference

__all__ = ["differences", "plots"]

_EMPTY = "#bbbbbb"


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    return buffer.getvalue()


def _save(fig: Any, path: Path) -> Path:
    store.write_bytes(path, _png(fig))
    return path


def _learners(results: Results) -> list[str]:
    return [*results.config.arms, INITIAL]


def _colour(results: Results, name: str) -> str:
    """A learner's colour in every plot: the methods in order, the initial learner grey."""
    return "#777777" if name == INITIAL else f"C{results.config.arms.index(name)}"


def _metric(
    results: Results, key: str, *, scale: float, ylabel: str, better: str, title: str, top: float | None,
    path: Path,
) -> Path:  # fmt: skip
    import matplotlib.pyplot as plt

    learners = _learners(results)
    fig, ax = plt.subplots(figsize=(1.7 * len(learners) + 2.2, 4.0))
    jitter = (
        np.linspace(-0.12, 0.12, max(1, len(results.config.seeds)))
        if len(results.config.seeds) > 1
        else [0.0]
    )
    highest = 0.0
    for i, name in enumerate(learners):
        entry = results.methods[name]
        values = [getattr(seed, key) for seed in entry.seeds.values()]
        shown = [(j, v * scale) for j, v in enumerate(values) if v is not None and math.isfinite(v)]
        highest = max([highest, *(v for _, v in shown)])
        ax.scatter([i - 0.12 + jitter[j] for j, _ in shown], [v for _, v in shown],
                   color=_colour(results, name), s=26, zorder=3, alpha=0.85,
                   label="one seed" if i == 0 else None)  # fmt: skip
        stats: Stats = getattr(entry.summary, key)
        if stats.mean is not None:
            spread = (stats.std or 0.0) * scale if stats.n > 1 else None
            ax.errorbar(i + 0.18, stats.mean * scale, yerr=spread, fmt="D", color="k", capsize=5,
                        markersize=6, zorder=4,
                        label="mean over seeds (± sd if more than one)" if i == 0 else None)  # fmt: skip
    if len(learners) > 1:
        ax.axvline(len(learners) - 1.5, color="#999999", linestyle="--", linewidth=1)
    ax.set_xticks(range(len(learners)), [results.methods[m].label for m in learners], fontsize=8)
    ax.set_xlim(-0.6, len(learners) - 0.4)
    ax.set_ylim(0, top if top is not None else max(1e-9, 1.15 * highest))
    ax.set_ylabel(f"{ylabel}, {better} is better")
    ax.set_title(f"{title} ({len(results.config.seeds)} seed{'s' if len(results.config.seeds) > 1 else ''})",
                 fontsize=10)  # fmt: skip
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path)


def _per_cell(results: Results, path: Path) -> Path:
    import matplotlib.pyplot as plt

    learners, cells, order = _learners(results), results.cells, row_order(results.cells)
    counts = results.test_set.counts
    fig, ax = plt.subplots(figsize=(max(7.0, 1.3 * len(order) + 2), 4.8))
    width = 0.8 / len(learners)
    for i, name in enumerate(learners):
        stats = [results.methods[name].summary.per_cell[c] for c in order]
        x = np.arange(len(order)) + (i - (len(learners) - 1) / 2) * width
        means = np.array([100 * s.mean if s.mean is not None else np.nan for s in stats])
        errors = [100 * (s.std or 0.0) if s.mean is not None and s.n > 1 else 0.0 for s in stats]
        colour = _colour(results, name)
        spread = errors if any(s.n > 1 for s in stats) else None
        ax.bar(x, means, width, yerr=spread, capsize=2, label=results.methods[name].label, color=colour)
        for k, seed in enumerate(results.methods[name].seeds.values()):
            rates = [np.nan if (v := seed.per_cell[c]) is None else 100 * v for c in order]
            ax.scatter(x, rates, s=7, color="k", zorder=4, label="one seed" if i == k == 0 else None)
        # A rate of 0% has no bar: a marker on the axis tells it from a cell without test episodes.
        zero = np.flatnonzero(means == 0)
        ax.scatter(x[zero], np.zeros(zero.size), marker="_", s=120, color=colour, linewidths=3, zorder=3,
                   clip_on=False)  # fmt: skip
    for j, c in enumerate(order):
        if counts[c] == 0:
            ax.axvspan(j - 0.45, j + 0.45, color=_EMPTY, alpha=0.35, hatch="//", linewidth=0)
            ax.text(j, 50, "no test\nepisodes", ha="center", va="center", fontsize=7, color="#444444")
    ax.set_xticks(range(len(order)), [f"{cell_notation(cells[c].holds)}\n(n={counts[c]})" for c in order],
                  fontsize=8)  # fmt: skip
    ax.set_xlim(-0.6, len(order) - 0.4)
    ax.set_ylim(0, 105)
    ax.set_xlabel("expert cell (n: test episodes of the expert in it)", fontsize=8)
    ax.set_ylabel("Outcome matching (%, higher is better)")
    ax.set_title("Outcome matching per expert cell\n(bars: mean over seeds, whiskers: ± sd, dots: seeds; "
                 "a dash on the axis: 0%)", fontsize=9)  # fmt: skip
    ax.legend(fontsize=8, ncol=min(6, len(learners) + 1), loc="upper center", bbox_to_anchor=(0.5, -0.2),
              frameon=False, title=f"Cells: {cell_key(results.properties)}", title_fontsize=8)  # fmt: skip
    fig.tight_layout()
    return _save(fig, path)


def _confusion(results: Results, path: Path) -> Path:
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    learners, cells, order = _learners(results), results.cells, row_order(results.cells)
    ticks = [cell_notation(cells[c].holds) for c in order]
    columns = min(3, len(learners))
    rows = math.ceil(len(learners) / columns)
    side = 0.55 * len(order) + 1.6
    fig, axes = plt.subplots(
        rows, columns, figsize=(side * columns + 1.2, side * rows + 1.2), squeeze=False, layout="constrained"
    )
    image = None
    for ax, name in zip(axes.flat, learners, strict=False):
        confusion = np.asarray(results.methods[name].confusion, dtype=float)[np.ix_(order, order)]
        column = confusion.sum(axis=0, keepdims=True)
        shares = np.divide(confusion, column, out=np.zeros_like(confusion), where=column > 0)
        # Columns of expert cells without test episodes are grey (no share), not dark (a share of 0).
        empty = np.broadcast_to(column == 0, shares.shape)
        colours = matplotlib.colormaps["viridis"].with_extremes(bad=_EMPTY)
        image = ax.imshow(np.ma.masked_array(shares, empty), vmin=0, vmax=1, cmap=colours)
        for k in range(len(order)):
            ax.add_patch(Rectangle((k - 0.5, k - 0.5), 1, 1, fill=False, edgecolor="white", linewidth=0.8))
        for (row, col), count in np.ndenumerate(confusion):
            if count:
                colour = "black" if shares[row, col] > 0.6 else "white"
                ax.text(col, row, f"{count:.0f}", ha="center", va="center", fontsize=9, color=colour)
        ax.set_title(results.methods[name].label, fontsize=10)
        ax.set_xticks(range(len(order)), ticks, rotation=60, ha="right", fontsize=8)
        ax.set_yticks(range(len(order)), ticks, fontsize=8)
        ax.set_xlabel("expert cell", fontsize=9)
        ax.set_ylabel("learner cell", fontsize=9)
    for ax in list(axes.flat)[len(learners) :]:
        ax.axis("off")
    fig.suptitle("Where the learner lands, per expert cell (numbers: test episodes over all seeds; "
                 "outlined diagonal: matched; grey column: no test episodes)", fontsize=10)  # fmt: skip
    fig.supxlabel(f"Cells: {cell_key(results.properties)}", fontsize=8)
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), fraction=0.03, pad=0.02)
        bar.set_label("share of the expert cell's test episodes")
    return _save(fig, path)


def plots(results: Results, directory: Path) -> list[Path]:
    """Writes outcome_matching.png, dtw.png, per_cell.png and confusion.png into ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    unit = results.path_unit
    return [
        _metric(results, "outcome_matching", scale=100.0, ylabel="Outcome matching (%)", better="higher",
                title="Outcome matching on the test set", top=100.0, path=directory / "outcome_matching.png"),
        _metric(results, "dtw_mean", scale=1.0, ylabel=f"Mean DTW distance ({unit})", better="lower",
                title="DTW distance between expert and learner paths", top=None, path=directory / "dtw.png"),
        _per_cell(results, directory / "per_cell.png"),
        _confusion(results, directory / "confusion.png"),
    ]  # fmt: skip


MARKS = {
    "none": ("o", "mean over seeds: no verdict"),
    "rule": ("D", "mean: both intervals on one side of 0 (per comparison)"),
    "holm": ("*", "mean: the verdict survives Holm over the setting's comparisons"),
}
"""How a forest plot marks a mean, by its verdict: (matplotlib marker, legend text)."""


def differences(
    settings: list[tuple[str, dict[str, Difference]]],
    *,
    metric: str,
    labels: dict[str, str],
    marks: dict[tuple[str, str], str] | None = None,
) -> bytes:
    """A forest plot of the proposed method minus each baseline (``labels`` names them, in order), one
    block of rows per setting: the mean over seeds, the bootstrap interval (thick) and the paired t
    interval (thin). ``settings`` pairs each setting's name with its differences on ``metric``;
    ``marks[(setting, baseline)]`` (a key of :data:`MARKS`, default "none") is the mean's verdict.
    Every kind of mark is in the legend, used or not, so a plot without verdicts says so. Returns the
    PNG (docs/ keeps figures without checksum sidecars)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    # Each setting is a heading row (its name in bold) above one row per baseline, so tick labels stay
    # short and the plot keeps its width however long the settings' names are.
    ticks: list[str] = []
    headings: list[int] = []
    rows: list[tuple[int, str, str, Difference]] = []
    for name, found in settings:
        headings.append(len(ticks))
        ticks.append(name)
        for other in (o for o in labels if o in found):
            rows.append((len(ticks), name, other, found[other]))
            ticks.append(labels[other])
    fig, ax = plt.subplots(figsize=(7.5, 0.3 * len(ticks) + 2.4))
    for row, name, other, d in rows:
        y = len(ticks) - 1 - row
        colour = f"C{list(labels).index(other)}"
        if d.t_interval is not None:
            ax.plot([100 * b for b in d.t_interval], [y, y], color=colour, linewidth=1, alpha=0.6)
        if d.bootstrap_interval is not None:
            ax.plot([100 * b for b in d.bootstrap_interval], [y, y], color=colour, linewidth=5, alpha=0.8,
                    solid_capstyle="butt")  # fmt: skip
        if d.mean is not None:
            marker = MARKS[(marks or {}).get((name, other), "none")][0]
            ax.scatter([100 * d.mean], [y], color="k", marker=marker, s=90 if marker == "*" else 20, zorder=3)
    ax.axvline(0, color="#555555", linewidth=1)
    for row in headings[1:]:  # a line between settings
        ax.axhline(len(ticks) - row - 0.5, color="#999999", linestyle="--", linewidth=0.8)
    ax.set_yticks(range(len(ticks))[::-1], ticks, fontsize=8)
    ax.set_ylim(-0.8, len(ticks) - 0.2)
    for row in headings:
        ax.get_yticklabels()[row].set_fontweight("bold")
    ax.set_xlabel(f"SGDA minus the baseline, {metric}, points (right of 0: SGDA better)")
    ax.set_title(f"SGDA against each baseline, paired by seed: {metric}", fontsize=10, pad=44)
    ax.grid(axis="x", alpha=0.3)
    ax.set_ylabel("setting (bold), then SGDA against each baseline")
    handles = [
        Line2D([], [], color="grey", linewidth=1, alpha=0.6, label="paired t 95% interval"),
        Line2D([], [], color="grey", linewidth=5, alpha=0.8, solid_capstyle="butt",
               label="bootstrap 95% interval"),
        *(Line2D([], [], color="k", marker=m, linestyle="", label=text) for m, text in MARKS.values()),
    ]  # fmt: skip
    ax.legend(handles=handles, fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2,
              frameon=False)  # fmt: skip
    fig.tight_layout()
    return _png(fig)
