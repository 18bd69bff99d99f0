"""The redesign of issue 11 changes structure, not numbers: a tiny toy run and a tiny intersection run
give the results.json written by commit 0563f9a (before methods became objects), bit for bit.

The golden files hold every deterministic part of results.json (timings and the fingerprints of
source files are left out: they change with any edit of the simulator, not with the results), computed
on MKL's AVX2 path, which the suite pins (tests/conftest.py): the same bits on AVX-512 and AVX2 machines.
(toy.json was first written on an AVX-512 machine's native path and rewritten from 0563f9a's own code on
the AVX2 path, which the present code reproduces; they differ in the last digits of DTW and L1 only.)
Regenerate them only when a change of the numbers is intended, and say so in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from sgda_spec.sgda import CallbackReporter, toy
from sgda_spec.sgda.learner import BCConfig
from sgda_spec.sgda.loop import ExperimentConfig
from sgda_spec.sgda.runner import run_experiment

GOLDEN = Path(__file__).parent / "golden"
KEEP = ("problem", "config", "properties", "cells", "test_set", "methods", "sgda_vs")
TOY = ExperimentConfig(
    seeds=(0,), initial_episodes=12, rounds=2, samples=4, selected=2, test_episodes=24,
    test_min_per_cell=2, test_max_draws=72, test_chunk=24,
    learner=BCConfig(hidden=(16, 16), epochs=3, batch_size=64),
)  # fmt: skip
INTERSECTION = ExperimentConfig(
    seeds=(0,), initial_episodes=4, rounds=1, samples=4, selected=2, test_episodes=6,
    test_min_per_cell=0, test_max_draws=6, test_chunk=6, learner=BCConfig(hidden=(8,), epochs=1),
)  # fmt: skip


def _comparable(results: dict[str, Any]) -> dict[str, Any]:
    kept = {k: results[k] for k in KEEP}
    kept["problem"] = {k: v for k, v in kept["problem"].items() if not k.endswith("_sha256")}
    return kept


def _problem(name: str) -> Any:
    if name == "toy":
        return toy.problem()
    from sim.experiment import intersection_problem

    return intersection_problem()


@pytest.mark.parametrize(("name", "config"), [("toy", TOY), ("intersection", INTERSECTION)])
def test_results_are_those_of_commit_0563f9a(
    name: str, config: ExperimentConfig, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines: list[str] = []
    reporter = CallbackReporter(lines.append)
    returned = run_experiment(_problem(name), config, tmp_path, workers=0, reporter=reporter)
    found = json.loads((tmp_path / "report" / "results.json").read_text())
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    assert json.dumps(_comparable(found), sort_keys=True) == json.dumps(_comparable(expected), sort_keys=True)
    # The typed results returned are the ones written, and progress went to the reporter passed in only.
    assert returned.to_json() == found
    assert any("arm:0:sgda done in" in line for line in lines)
    assert capsys.readouterr() == ("", "")
