"""Both experts produce every cell of the intersection spec's partition under the uniform prior."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from sim_cases import cells, prior

from sim import EXPERT_NAMES, make_expert, rollout
from sim.parallel import process_pool

EPISODES = 2000
_PARTS = 8


def _cells(task: tuple[str, int, int]) -> list[int]:
    expert, start, stop = task
    drawn, seeds = prior(EPISODES, seed=0)
    driver = make_expert(expert)
    return cells(
        [rollout(driver, c, seed=s) for c, s in zip(drawn[start:stop], seeds[start:stop], strict=True)]
    )


@pytest.mark.slow
def test_both_experts_cover_all_eight_cells_over_2000_uniform_episodes() -> None:
    bounds = np.linspace(0, EPISODES, _PARTS + 1).astype(int).tolist()
    tasks = [(e, a, b) for e in EXPERT_NAMES for a, b in itertools.pairwise(bounds)]
    with process_pool(2) as pool:
        results = list(pool.map(_cells, tasks))
    for i, expert in enumerate(EXPERT_NAMES):
        found = [c for part in results[i * _PARTS : (i + 1) * _PARTS] for c in part]
        counts = np.bincount(found, minlength=8)
        assert counts.min() > 0, f"{expert}: {counts.tolist()}"
