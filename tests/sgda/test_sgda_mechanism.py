"""Where the data came from: the table's numbers are the compositions summed over seeds and rounds,
in the cell groups the test set's prior draws define."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from sgda_spec.sgda._mechanism import mechanism_lines
from sgda_spec.sgda.merge import merge_paths

STRAIGHT = Path(__file__).resolve().parents[2] / "docs" / "results" / "autopilot-straight" / "seeds-0-4.json"


def _summed(raw: dict, method: str, field: str) -> np.ndarray:
    rounds = [r for seed in raw["compositions"][method].values() for r in seed if r["round"] is not None]
    return np.sum([r[field] for r in rounds], axis=0)


def test_the_rows_are_the_compositions_summed_by_cell_group() -> None:
    raw = json.loads(STRAIGHT.read_text())
    results = merge_paths([STRAIGHT])
    lines = mechanism_lines(results, ["sgda", "uniform", "initial"])
    never, rare = raw["test_set"]["unreached_cells"], raw["test_set"]["rare_cells"]
    common = [c for c in range(8) if c not in never + rare]
    top = int(np.argmax(raw["test_set"]["draw_counts"]))
    aimed, hits = _summed(raw, "sgda", "aimed"), _summed(raw, "sgda", "hits")
    pool, chosen = _summed(raw, "sgda", "pool"), _summed(raw, "sgda", "selected_expert")
    uniform = _summed(raw, "uniform", "selected_expert")
    assert aimed.sum() == 5 * 2 * 100  # seeds x rounds x the guided half of k=200

    def tries(cells: list[int]) -> str:
        return f"{aimed[cells].sum()} ({hits[cells].sum()})"

    def pct(counts: np.ndarray, cells: list[int]) -> str:
        return f"{100 * counts[cells].sum() / counts.sum():.1f}%"

    sgda_row = (
        f"| SGDA | 1000 | {tries(never)} | {tries(rare)} | {tries(common)} | {pct(pool, never + rare)} | "
        f"{pct(chosen, rare)} | {pct(chosen, [top])} |"
    )
    assert sgda_row in lines
    assert f"| Uniform | - | - | - | - | - | {pct(uniform, rare)} | {pct(uniform, [top])} |" in lines
    assert not any(line.startswith("| Initial") for line in lines)
    reading = lines[-1]
    lost = never + rare
    assert reading.startswith(
        f"SGDA aimed {100 * aimed[lost].sum() / aimed.sum():.1f}% of its guided samples"
    )
    assert f"(Uniform, prior draws: {pct(uniform, rare)})" in reading


def test_no_compositions_no_section_and_no_uniform_no_reading() -> None:
    results = merge_paths([STRAIGHT])
    assert mechanism_lines(dataclasses.replace(results, compositions={}), ["sgda", "uniform"]) == []
    alone = mechanism_lines(results, ["sgda"])
    assert alone[-1].startswith("| SGDA | 1000 |")
