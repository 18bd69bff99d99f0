"""What benchmarks/experiment.py runs in the worker processes: a job wrapper that records the job's wall
and CPU time, and an environment wrapper that records every batch of episodes. They live in a module of
their own because a worker (``python -c``, see sgda_spec.sgda.processes) unpickles them by module name and
cannot import the script's ``__main__``."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sgda_spec.sgda.environment import Expert

_job = "driver"  # the job a worker process runs at the moment, for the episodes' records


def _append(log: str, record: dict[str, Any]) -> None:
    with open(Path(log) / f"{os.getpid()}.jsonl", "a") as out:
        out.write(json.dumps(record) + "\n")


def measured(log: str, key: str, function: Any, *args: Any, reporter: Any) -> None:
    """Runs a job, then records its wall and CPU time."""
    global _job
    _job = key
    wall, cpu = time.perf_counter(), time.process_time()
    function(*args, reporter=reporter)
    _append(log, {"job": key, "wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu})


class Recorded:
    """An environment that records every batch of episodes it runs (the results are its inner one's)."""

    def __init__(self, make: Any, log: str) -> None:
        self._inner = make()
        self._log = log

    @property
    def space(self) -> Any:
        return self._inner.space

    def rollout(self, driver: Any, conditions: Any, seed: int) -> Any:
        return self.rollout_batch(driver, [conditions], [seed])[0]

    def rollout_batch(self, driver: Any, conditions: Sequence[Any], seeds: Sequence[int]) -> Any:
        kind = "expert" if isinstance(driver, Expert) else "learner"
        return self._record(kind, self._inner.rollout_batch, driver, conditions, seeds)

    def rollout_shadowed(self, driver: Any, conditions: Sequence[Any], seeds: Sequence[int]) -> Any:
        """The DAgger methods' episodes: the learner drives (or a mixture), the expert shadows."""
        return self._record("shadowed", self._inner.rollout_shadowed, driver, conditions, seeds)

    def _record(self, kind: str, rollout: Any, *args: Any) -> Any:
        wall, cpu = time.perf_counter(), time.process_time()
        episodes = rollout(*args)
        _append(self._log, {
            "job": _job,
            "driver": kind,
            "episodes": len(episodes),
            "steps": sum(t.length for t in episodes),
            "wall": time.perf_counter() - wall,
            "cpu": time.process_time() - cpu,
        })  # fmt: skip
        return episodes
