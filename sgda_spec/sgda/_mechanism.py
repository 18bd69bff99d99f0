"""Where the methods' data came from, by how often the expert reaches a cell under the prior.

The runs' compositions (per method, seed and round: the pool's learner cells, the selected
demonstrations' expert cells, and for methods that aim their guided samples at cells the tries and hits
per cell) summed into three groups of cells: those the expert never reached in the test set's prior
draws, the rare ones (the report's rare cells: under 5% of the draws) and the rest. The table answers
the two questions the straight autopilot raised: does EC-Sampling spend its samples on cells it cannot
reach, and do the conditions a method selects make the expert show its rare outcomes more often than
conditions drawn from the prior (Uniform)?
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ._statistics import PROPOSED
from .config import INITIAL
from .results import Results, RoundComposition

__all__ = ["mechanism_lines", "summed"]

UNIFORM = "uniform"
"""The baseline whose selected conditions are prior draws: what the expert does without selection."""


def summed(rounds: Sequence[RoundComposition], field: str) -> np.ndarray | None:
    """The counts per cell of ``field`` summed over ``rounds``; None if a round has none (a method
    without a pool, or that aims at no cell)."""
    counts = [getattr(r, field) for r in rounds]
    if not counts or any(c is None for c in counts):
        return None
    total: np.ndarray = np.array(counts, dtype=np.int64).sum(axis=0)
    return total


def _share(counts: np.ndarray | None, cells: Sequence[int]) -> float | None:
    if counts is None or counts.sum() == 0:
        return None
    return float(counts[list(cells)].sum() / counts.sum())


def _cells(n: int) -> str:
    return f"{n} cell{'' if n == 1 else 's'}"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def _aim(aimed: np.ndarray | None, hits: np.ndarray | None, cells: Sequence[int]) -> str:
    if aimed is None or hits is None:
        return "-"
    tries, reached = int(aimed[list(cells)].sum()), int(hits[list(cells)].sum())
    return f"{tries} ({reached})" if cells else "-"


def mechanism_lines(results: Results, rows: Sequence[str]) -> list[str]:
    """The ``##`` section: per method (all seeds and rounds) the guided samples aimed at each group of
    cells and how many reached the cell aimed at, the pool's share of learner episodes in cells the
    expert rarely or never reaches, and the selected demonstrations' share of the expert's rare
    outcomes and of its most common cell; then what the proposed method did against Uniform."""
    test = results.test_set
    never = list(test.unreached_cells)
    rare = list(test.rare_cells)
    common = [c for c in range(len(results.cells)) if c not in never and c not in rare]
    top = int(np.argmax(test.draw_counts))
    found: dict[str, tuple[np.ndarray | None, ...]] = {}
    for method in (m for m in rows if m != INITIAL and m in results.compositions):
        rounds = [r for seed in results.compositions[method].values() for r in seed if r.round is not None]
        found[method] = tuple(summed(rounds, f) for f in ("aimed", "hits", "pool", "selected_expert"))
    if not found:
        return []
    lines = [
        "",
        "## Where the data came from",
        "",
        "All seeds and rounds. Cells grouped by how often the expert reaches them in the test set's "
        f"{test.draws} prior draws: never ({_cells(len(never))}), rarely (the rare ones, {len(rare)}) or "
        f"commonly ({len(common)}). Aimed at: guided samples whose target was a cell of the group, with in "
        "brackets how many of them the learner's episode reached that cell. Pool: the learner's "
        "episodes in the pool that fell in a cell the expert rarely or never reaches. Selected: the "
        "expert's demonstrations under the selected conditions in the rare cells, and in the cell the "
        "prior gives it most often.",
        "",
        "| Method | Guided samples | Aimed at never-reached cells | Aimed at rare cells | Aimed at common "
        "cells | Pool: learner in rare or never-reached | Selected: expert in rare | Selected: expert in "
        "the most common cell |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method, (aimed, hits, pool, selected) in found.items():
        guided = "-" if aimed is None else str(int(aimed.sum()))
        lines.append(
            f"| {results.methods[method].label} | {guided} | {_aim(aimed, hits, never)} | "
            f"{_aim(aimed, hits, rare)} | {_aim(aimed, hits, common)} | {_pct(_share(pool, never + rare))} | "
            f"{_pct(_share(selected, rare))} | {_pct(_share(selected, [top]))} |"
        )
    return [*lines, *_reading(results, found, never=never, rare=rare, top=top)]


def _reading(
    results: Results,
    found: dict[str, tuple[np.ndarray | None, ...]],
    *,
    never: list[int],
    rare: list[int],
    top: int,
) -> list[str]:
    """One sentence on the proposed method against Uniform, when both ran and the proposed one aims."""
    if PROPOSED not in found or UNIFORM not in found:
        return []
    aimed, hits, _, selected = found[PROPOSED]
    uniform = found[UNIFORM][3]
    if aimed is None or hits is None or aimed.sum() == 0:
        return []
    lost = never + rare
    tries, reached = int(aimed[lost].sum()), int(hits[lost].sum())
    label = results.methods[PROPOSED].label
    return [
        "",
        f"{label} aimed {_pct(tries / aimed.sum())} of its guided samples at cells the expert rarely or "
        f"never reaches, and {_pct(reached / tries if tries else None)} of those tries reached the cell; "
        f"under the conditions it selected the expert showed a rare outcome in "
        f"{_pct(_share(selected, rare))} of the demonstrations (Uniform, prior draws: "
        f"{_pct(_share(uniform, rare))}) and its most common outcome in {_pct(_share(selected, [top]))} "
        f"(Uniform: {_pct(_share(uniform, [top]))}).",
    ]
