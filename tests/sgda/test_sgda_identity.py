"""A run directory keeps its identity across code changes: the configuration of every committed
results file (docs/results) maps to the run identity, and so to the default run directory's digest,
that the code which ran it computed. The digests were computed with the code before the options moved
to their plugins (commit 0e6245d) and are pinned here; a results file added later is pinned when it is
committed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from sgda_spec.sgda.config import ExperimentConfig, Problem
from sgda_spec.sgda.runner import run_identity

ROOT = Path(__file__).resolve().parents[2]

PINNED = {
    "docs/results/autopilot-left-frames20/seeds-0-4.json": "23545777",
    "docs/results/autopilot-left/seeds-0-4.json": "18f6afd5",
    "docs/results/autopilot-right-frames20/confirmation/seeds-10-19.json": "4b13a34c",
    "docs/results/autopilot-right-frames20/seeds-0-4.json": "c7808ac8",
    "docs/results/autopilot-right/seeds-0-4.json": "05c40555",
    "docs/results/autopilot-straight-frames20/seeds-0-4.json": "c78cf2d9",
    "docs/results/autopilot-straight/seeds-0-4.json": "1f08336f",
    "docs/results/student-straight-frames20/seeds-0-4.json": "8eb63f80",
    "docs/results/student-straight/seeds-0-4.json": "24e0f578",
}


def _experiments() -> list[str]:
    found = []
    for path in sorted((ROOT / "docs" / "results").rglob("*.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict) and "config" in data and "problem" in data:
            found.append(path.relative_to(ROOT).as_posix())
    return found


def digest(results: dict[str, object]) -> str:
    """The digest ``sgda-spec experiment`` names the default run directory of this run with."""
    config = ExperimentConfig.from_json(results["config"])  # type: ignore[arg-type]
    problem = Problem(environment=lambda: None, specification=lambda: None,  # type: ignore[arg-type, return-value]
                      description=results["problem"])  # type: ignore[arg-type]
    identity = json.dumps(run_identity(problem, config), sort_keys=True)
    return hashlib.sha256(identity.encode()).hexdigest()[:8]


def test_every_committed_experiment_is_pinned() -> None:
    message = "pin the digest of a new results file (computed by digest())"
    assert sorted(PINNED) == sorted(_experiments()), message


@pytest.mark.parametrize("name", sorted(PINNED))
def test_a_committed_configuration_keeps_its_run_identity(name: str) -> None:
    assert digest(json.loads((ROOT / name).read_text())) == PINNED[name]
