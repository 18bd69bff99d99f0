"""A method from another package, in one file: prior draws only, and the expert demonstrates first
where the learner violates a property. Registered by the entry point of this directory's dist-info
(``sgda_spec.methods``: ``failures-first = sgda_dummy_plugin:FAILURES_FIRST``). It has an option of its
own (``--failures-first-share``): the share of the m selections that go to failures first, the rest
in the pool's order."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgda_spec.sgda import Pool, PoolMethod, Round
from sgda_spec.sgda.options import option
from sgda_spec.sgda.samplers import Sample
from sgda_spec.sgda.sampling import LearnerProbe, prior_pool


@dataclass(frozen=True, kw_only=True)
class FailuresFirstOptions:
    failures_first_share: float = option(1.0, "share of the m selections made failures first, in [0, 1]")

    def __post_init__(self) -> None:
        if not 0 <= self.failures_first_share <= 1:
            raise ValueError(f"failures first share must lie in [0, 1], got {self.failures_first_share}")


class FailuresFirst(PoolMethod):
    name = "failures-first"
    label = "Failures first"
    cost = 10
    Options = FailuresFirstOptions

    def guided(self, round: Round, probe: LearnerProbe, seeded: list[Sample], n: int) -> Pool:
        rng = round.rng("more prior draws")
        conditions = round.environment.space.sample(rng, n)
        seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]
        return Pool([*seeded, *prior_pool(probe, conditions, seeds)], {}, 0.0, 0.0)

    def choose(self, round: Round, cells: np.ndarray) -> np.ndarray:
        satisfied = round.n_cells - 1  # the cell where every property holds
        share: float = round.options.failures_first_share
        first = np.argsort(cells == satisfied, kind="stable")[: int(np.rint(share * round.selected))]
        rest = [i for i in range(cells.size) if i not in set(first.tolist())][: round.selected - first.size]
        return np.array([*first.tolist(), *rest], dtype=np.int64)


FAILURES_FIRST = FailuresFirst()
