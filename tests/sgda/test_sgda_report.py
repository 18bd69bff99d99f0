"""The report's tables: the paper's row order and check/cross columns, best values in bold, rare cells."""

from __future__ import annotations

from typing import Any

from sgda_spec.sgda.report import markdown, rare_cells


def stats(mean: float | None, std: float = 0.0, n: int = 2) -> dict[str, Any]:
    return {"mean": mean, "std": std, "min": mean, "max": mean, "n": n if mean is not None else 0}


def method(label: str, overall: float, per_cell: list[float | None]) -> dict[str, Any]:
    return {
        "label": label,
        "summary": {
            "outcome_matching": stats(overall, 0.02),
            "cell_macro": stats(overall),
            "rare_macro": stats(per_cell[0]),
            "dtw_mean": stats(10 * overall),
            "l1": stats(overall / 10),
            "per_cell": [stats(v) for v in per_cell],
        },
        "expert_queries": {"0": 400, "1": 400},
        "training_composition": {"0": [1, 2, 3, 4], "1": [4, 3, 2, 1]},
    }


def results() -> dict[str, Any]:
    cells = [{"index": i, "label": f"cell {i}", "holds": [bool(i & 1), bool(i & 2)]} for i in range(4)]
    return {
        "config": {
            "methods": ["sgda", "uniform"],
            "seeds": [0, 1],
            "initial_episodes": 200,
            "rounds": 2,
            "samples": 200,
            "selected": 100,
            "learner": {"hidden": [256, 256, 256], "epochs": 100},
        },
        "problem": {"environment": "toy"},
        "properties": ["avoid_collisions", "do_not_halt"],
        "cells": cells,
        "test_set": {
            "episodes": 100,
            "counts": [20, 0, 30, 50],
            "draws": 1000,
            "draw_counts": [20, 0, 300, 680],
            "short_cells": [1],
            "unreached_cells": [1],
            "rare_cells": [0],
            "min_per_cell": 20,
        },
        "methods": {
            "sgda": method("SGDA", 0.8, [0.5, None, 0.9, 0.95]),
            "uniform": method("Uniform", 0.7, [0.1, None, 0.9, 0.97]),
            "initial": method("Initial (no aggregation)", 0.6, [0.0, None, 0.8, 0.9]),
        },
        "sgda_vs": {
            "uniform": {
                "seeds": 2,
                "outcome_matching_difference": stats(0.1, 0.01),
                "outcome_matching_sgda_better_seeds": 2,
                "rare_macro_difference": stats(0.4, 0.1),
                "rare_macro_sgda_better_seeds": 2,
            }
        },
        "phase_seconds": {"training": 100.0, "sampler": 20.0},
        "wall_seconds": 80.0,
    }


def test_rare_cells_are_reached_but_seldom_and_in_the_test_set() -> None:
    assert rare_cells([20, 0, 300, 680], [20, 0, 30, 50]) == [0]
    assert rare_cells([20, 0, 300, 680], [0, 0, 30, 50]) == []


def test_per_cell_table_in_the_papers_layout() -> None:
    text = markdown(results())
    table = text.split("## Outcome matching per expert cell")[1].split("\n\n")[1].splitlines()
    assert table[0] == "| (1) avoid collisions | (2) do not halt | # Outcomes | SGDA | Uniform |"
    # Property 1 first, check before cross: cells 3 (✓✓), 1 (✓✗), 2 (✗✓), 0 (✗✗).
    assert table[2] == "| ✓ | ✓ | 50 | 95% ± 0 | **97% ± 0** |"
    assert table[3] == "| ✓ | ✗ | 0 | - | - |"
    assert table[4] == "| ✗ | ✓ | 30 | **90% ± 0** | **90% ± 0** |"
    assert table[5] == "| ✗ | ✗ | 20 | **50% ± 0** | 10% ± 0 |"


def test_overall_table_marks_the_best_method_and_lists_the_budget() -> None:
    text = markdown(results())
    assert "| SGDA | **80% ± 2** | **80% ± 0** | **50% ± 0** | 8.0 ± 0.0 | 0.080 ± 0.000 | 400 |" in text
    assert "| Uniform | 70% ± 2 | 70% ± 0 | 10% ± 0 | **7.0 ± 0.0** | **0.070 ± 0.000** | 400 |" in text
    assert "Cells the expert never reached in 1000 draws: cell 1." in text
    assert "| Uniform | 10.0 ± 1.0 points | 2 of 2 seeds | 40.0 ± 10.0 points | 2 of 2 seeds |" in text
