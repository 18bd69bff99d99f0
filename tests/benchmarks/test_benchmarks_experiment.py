"""benchmarks/experiment.py hands its recorders to worker processes: they must be importable there."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


class _Captured:
    """A session that keeps what it is given."""

    slots = 1

    def __init__(self) -> None:
        self.jobs: list[Any] = []

    def submit(self, job: Any) -> None:
        self.jobs.append(job)


def test_what_the_benchmark_submits_a_worker_imports_by_name(tmp_path: Path) -> None:
    """A worker is a fresh `python -c` (sgda_spec.sgda.processes): it unpickles a job's function by its
    module's name and cannot import the script's __main__, so before this test the benchmark's own job
    wrapper failed every job ("Can't get attribute '_measured' on <module '__main__'>")."""
    sys.path.insert(0, str(ROOT))
    try:
        from benchmarks import experiment
        from sgda_spec.sgda.loop import Job
    finally:
        sys.path.remove(str(ROOT))
    captured = _Captured()
    session = experiment._MeasuredSession(captured, str(tmp_path))  # type: ignore[arg-type]
    session.submit(Job(key="initial:0", priority=(0, 0, 0), function=print, args=()))  # type: ignore[arg-type]
    (job,) = captured.jobs
    environment = experiment.functools.partial(experiment.Recorded, dict, str(tmp_path))
    for submitted in (job.function, environment.func):
        assert submitted.__module__ != experiment.__name__, f"{submitted!r} is defined in the script"
    code = (
        "import pickle, sys; sys.path.insert(0, sys.argv[1]); "
        "print(*(getattr(x, '__qualname__', '') for x in pickle.loads(bytes.fromhex(sys.argv[2]))))"
    )
    payload = pickle.dumps((job.function, job.args, environment)).hex()
    done = subprocess.run([sys.executable, "-c", code, str(ROOT), payload], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[0] == "measured"


@pytest.mark.parametrize("driver", ["learner", "shadowed"])
def test_the_recorder_passes_every_rollout_through_and_records_its_kind(tmp_path: Path, driver: str) -> None:
    from benchmarks._recorders import Recorded

    class _Episode:
        length = 7

    class _Inner:
        space = "space"

        def rollout_batch(self, driver: Any, conditions: Any, seeds: Any) -> list[_Episode]:
            return [_Episode() for _ in seeds]

        def rollout_shadowed(self, driver: Any, conditions: Any, seeds: Any) -> list[_Episode]:
            return [_Episode() for _ in seeds]

    recorded = Recorded(_Inner, str(tmp_path))
    rollout = recorded.rollout_shadowed if driver == "shadowed" else recorded.rollout_batch
    assert len(rollout(object(), [None, None], [1, 2])) == 2
    (log,) = tmp_path.glob("*.jsonl")
    record = json.loads(log.read_text())
    assert (record["driver"], record["episodes"], record["steps"]) == (driver, 2, 14)
