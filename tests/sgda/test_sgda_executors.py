"""The executor seam: local worker processes and Ray give the same run bit for bit; jobs as pure tasks
leave the files a local worker leaves; a Ray worker killed mid-task is retried; an interrupted Ray run
leaves no process behind; a missing ray is one line naming the extra.

The Ray tests share one local Ray instance (``ray.init(address="local", num_cpus=2)`` in this process),
shut down at the end of the module, after which no Ray process may be left (checked in /proc).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sgda_spec import cli
from sgda_spec.sgda import _pure, loop, store, toy
from sgda_spec.sgda import ray_support as _ray
from sgda_spec.sgda.executors import ExecutorError, LocalExecutor, RayExecutor
from sgda_spec.sgda.learner import BCConfig
from sgda_spec.sgda.loop import ExperimentConfig
from sgda_spec.sgda.methods import PAPER_METHODS, resolve
from sgda_spec.sgda.outcomes import cell_count, spec_from_text
from sgda_spec.sgda.progress import SILENT, CallbackReporter
from sgda_spec.sgda.runner import JobError, _phase_status, run_experiment
from sgda_spec.testing.processes import descendants, survivors
from sgda_spec.testing.runs import run_content

CONFIG = ExperimentConfig(
    methods=("sgda", "uniform"), seeds=(0, 1), initial_episodes=12, rounds=2, samples=4, selected=2,
    test_episodes=24, test_min_per_cell=2, test_max_draws=72, test_chunk=24,
    learner=BCConfig(hidden=(16, 16), epochs=3, batch_size=64),
)  # fmt: skip


def comparable(root: Path) -> dict[str, Any]:
    found = run_content(root)
    assert found["files"]
    return found


def lines_by_job(lines: list[str]) -> dict[str, list[str]]:
    """A run's log lines ("[12:00:00] arm:0:sgda round 1/2 done: ..."), per job in the order they came,
    without the clock and the durations (which differ between runs)."""
    found: dict[str, list[str]] = {}
    for line in lines:
        key, message = line.split(" ", 2)[1:]
        found.setdefault(key, []).append(re.sub(r"done in \d+ s", "done", message))
    return found


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, list[str]]]:
    root = tmp_path_factory.mktemp("local") / "run"
    lines: list[str] = []
    run_experiment(toy.problem(), CONFIG, root, executor=LocalExecutor(2),
                   reporter=CallbackReporter(lines.append))
    return comparable(root), lines_by_job(lines)


@pytest.fixture(scope="module")
def reference(reference_run: tuple[dict[str, Any], dict[str, list[str]]]) -> dict[str, Any]:
    return reference_run[0]


def ray_processes() -> set[int]:
    """Processes of this test process's Ray instance (raylet, GCS, workers): its descendants named ray."""
    found = set()
    for pid in descendants(os.getpid()):
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if b"ray" in command:
            found.add(pid)
    return found


@pytest.fixture(scope="module")
def ray_instance() -> Iterator[Any]:
    ray = pytest.importorskip("ray")
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR"
    )
    started = ray_processes()
    assert started, "ray.init started no process"
    try:
        yield ray
    finally:
        ray.shutdown()
        # ray.shutdown stops the raylet, the GCS and the workers it started; none may outlive it.
        assert survivors(started, within=20) == set()


pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::FutureWarning")


@pytest.mark.ray
def test_ray_gives_the_local_pools_run_bit_for_bit_and_its_log_lines(
    ray_instance: Any, reference_run: tuple[dict[str, Any], dict[str, list[str]]], tmp_path: Path
) -> None:
    lines: list[str] = []
    run_experiment(toy.problem(), CONFIG, tmp_path / "run", executor=RayExecutor(workers=2),
                   reporter=CallbackReporter(lines.append))
    content, local_lines = reference_run
    assert comparable(tmp_path / "run") == content
    # The tasks' own lines (each round's outcomes) reach the driver, before their job's end, as locally.
    assert lines_by_job(lines) == local_lines
    arm = local_lines["arm:0:sgda"]
    assert arm[0].startswith("round 1/2 done: learner cells of the pool")
    assert arm[1].startswith("round 2/2 done") and arm[2:] == ["done"]


def _task_pids(prefix: bytes) -> list[int]:
    # Ray names a worker process after the task it runs ("ray::arm:0:sgda"), so a test can find it.
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if Path(entry, "cmdline").read_bytes().startswith(prefix):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.mark.ray
def test_a_ray_worker_killed_mid_task_is_retried_and_the_run_is_the_same(
    ray_instance: Any, reference: dict[str, Any], tmp_path: Path
) -> None:
    killed: list[int] = []
    done = threading.Event()

    def kill_one_arm() -> None:
        while not done.is_set() and not killed:
            for pid in _task_pids(b"ray::arm:"):
                time.sleep(0.3)  # well inside the task: it trains for longer
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_arm, daemon=True)
    killer.start()
    try:
        run_experiment(toy.problem(), CONFIG, tmp_path / "run", executor=RayExecutor(workers=2))
    finally:
        done.set()
        killer.join()
    assert killed, "no arm task was seen running"
    assert comparable(tmp_path / "run") == reference


@pytest.mark.ray
def test_a_ray_tasks_trace_error_arrives_as_its_message(ray_instance: Any, tmp_path: Path) -> None:
    from test_sgda_job_errors import MISSING_SIGNAL

    spec = functools.partial(spec_from_text, MISSING_SIGNAL, "<missing signal>")
    problem = dataclasses.replace(toy.problem(), specification=spec)
    with pytest.raises(JobError) as caught:
        run_experiment(problem, CONFIG, tmp_path / "run", executor=RayExecutor(workers=1),
                       reporter=CallbackReporter(lambda _: None))
    assert str(caught.value.key) == "initial:0"
    assert caught.value.message == ("trace 0: signal 'accel': missing signal\n"
                                    "  hint: the trace has 'brake', 'gap', 'speed', 'time'")  # fmt: skip
    assert "_ray_tasks.py" in caught.value.details  # the task's stack, for --debug


@pytest.mark.ray
def test_simulate_on_ray_writes_the_local_episodes(ray_instance: Any, tmp_path: Path) -> None:
    common = ["simulate", "--episodes", "24", "--seed", "3", "--jobs", "2"]
    assert cli.main([*common, "--out", str(tmp_path / "local")]) == 0
    assert cli.main([*common, "--executor", "ray", "--out", str(tmp_path / "ray")]) == 0
    local = {p.name: p.read_bytes() for p in sorted((tmp_path / "local").iterdir())}
    assert len(local) == 24
    assert {p.name: p.read_bytes() for p in sorted((tmp_path / "ray").iterdir())} == local


@pytest.mark.ray
def test_sigterm_of_a_ray_run_cancels_its_tasks_and_leaves_no_process(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    run_dir = tmp_path / "run"
    command = [
        sys.executable, "-m", "sgda_spec.cli", "experiment", "--problem", "toy", "--quick", "--no-progress",
        "--executor", "ray", "--workers", "2", "--run-dir", str(run_dir),
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not _running_tasks(process.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        tree = descendants(process.pid)
        assert _running_tasks(process.pid), "no Ray task started"
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err.decode()
    assert "interrupted; completed rounds are kept in" in err.decode().strip().splitlines()[-1]
    assert survivors(tree, within=20) == set()
    # The run directory is resumable: the invocation was recorded and nothing half-written is published.
    assert json.loads((run_dir / "invocations.json").read_text())[-1]["completed"] is False


@pytest.mark.ray
def test_a_ray_node_killed_as_it_starts_ends_the_run_in_one_line_and_leaves_no_process(
    tmp_path: Path,
) -> None:
    # The raylet dies while ray.init waits for it: Ray raises a bare Exception after ~30 s.
    pytest.importorskip("ray")
    command = [
        sys.executable, "-m", "sgda_spec.cli", "experiment", "--problem", "toy", "--quick", "--no-progress",
        "--executor", "ray", "--workers", "2", "--run-dir", str(tmp_path / "run"),
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (raylets := _processes(process.pid, b"/raylet/raylet")) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert raylets, "no raylet started"
        for raylet in raylets:
            os.kill(raylet, signal.SIGKILL)
        tree = descendants(process.pid)
        _, err = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
    lines = err.decode().strip().splitlines()
    assert process.returncode == 2, lines
    assert lines[-1].startswith("sgda-spec experiment: error: cannot start or reach the local Ray instance")
    assert "Traceback" not in err.decode() and "internal error" not in err.decode()
    assert survivors(tree, within=20) == set(), "a Ray process outlived the run"


def test_a_bare_exception_of_ray_init_is_one_line_and_shuts_down_what_started(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ray = pytest.importorskip("ray")
    shut: list[bool] = []

    def init(**options: Any) -> None:
        raise Exception("The current node timed out during startup. This could happen because ...\nmore")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", init)
    monkeypatch.setattr(ray, "shutdown", lambda: shut.append(True))
    with pytest.raises(_ray.RayUnavailable) as caught, _ray.connected(workers=2, address=None):
        pass
    assert str(caught.value) == (
        "cannot start or reach the local Ray instance: The current node timed out during startup. "
        "This could happen because ..."
    )
    assert shut == [True]


def _processes(pid: int, name: bytes) -> list[int]:
    """``pid`` (if its command line holds ``name`` before its first space) and such descendants."""
    found = []
    for child in {pid, *descendants(pid)}:
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")[0]
        except OSError:
            continue
        if name in command:
            found.append(child)
    return found


TASK_TITLES = tuple(f"ray::{kind}:".encode() for kind in ("test", "initial", "arm", "eval"))


def _running_tasks(pid: int) -> list[int]:
    """Ray worker processes of ``pid``'s Ray instance that run one of the run's jobs (not idle ones,
    nor Ray's own agents)."""
    found = []
    for child in descendants(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if command.startswith(TASK_TITLES):
            found.append(child)
    return found


# Without Ray ------------------------------------------------------------------------------------------


def test_a_job_run_as_a_pure_task_leaves_the_files_a_local_job_leaves(tmp_path: Path) -> None:
    ctx = loop._Context(toy.problem(), CONFIG, str(tmp_path / "direct"))
    pure = loop._Context(toy.problem(), CONFIG, str(tmp_path / "pure"))
    for root in (ctx.path, pure.path):
        root.mkdir()
    loop.job_initial(ctx, 0, reporter=SILENT)
    key = loop.InitialData(0)
    declared = loop.job_inputs(pure.layout, key, rounds=CONFIG.rounds)
    inputs = _pure.job_inputs(loop.Job(key, (0, 0, 0), loop.job_initial, (pure, 0), declared))
    assert inputs == {}
    outputs = _pure.run_pure(loop.job_initial, (pure, 0), inputs)
    assert not any(pure.path.iterdir()), "a pure task wrote into the run directory"
    _pure.apply(pure.path, outputs)

    def files(root: Path) -> dict[str, bytes]:
        return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}

    direct, published = files(ctx.path), files(pure.path)
    # Everything but the timings in state.json is the same, checksums included.
    state = "seed0/initial/state.json"
    assert set(direct) == set(published) and state in direct
    for name in direct:
        if name not in (state, "seed0/initial/SUMS", "seed0/initial/SUMS.sha256"):
            assert direct[name] == published[name], name
    assert store.complete(pure.path / "seed0" / "initial")


def test_bytes_changed_on_the_way_are_refused(tmp_path: Path) -> None:
    ctx = loop._Context(toy.problem(), CONFIG, str(tmp_path))
    outputs = _pure.run_pure(loop.job_initial, (ctx, 0), {})
    written = dict(outputs.written)
    model = "seed0/initial/model.pt"
    written[model] = written[model][:-1] + bytes([written[model][-1] ^ 1])
    with pytest.raises(store.DamagedFile, match="damaged in transfer"):
        _pure.apply(tmp_path, _pure.Outputs(written=written))


def test_a_missing_ray_is_one_line_naming_the_extra(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(_ray, "available", lambda: False)
    with pytest.raises(ExecutorError, match=r"pip install 'sgda-spec\[ray\]'"):
        RayExecutor()
    run_dir = tmp_path / "run"
    argv = ["experiment", "--problem", "toy", "--quick", "--executor", "ray", "--run-dir", str(run_dir)]
    code = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "sgda-spec[ray]" in err[0], err
    assert not run_dir.exists()
    assert cli.main(["simulate", "--executor", "ray", "--out", str(tmp_path / "episodes")]) == 2
    assert "sgda-spec[ray]" in capsys.readouterr().err
    assert not (tmp_path / "episodes").exists()


def test_ray_address_needs_the_ray_executor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["experiment", "--problem", "toy", "--quick", "--executor", "local", "--ray-address", "auto",
            "--run-dir", str(tmp_path / "run")]  # fmt: skip
    assert cli.main(argv) == 2
    assert "--ray-address joins a Ray cluster" in capsys.readouterr().err


def test_progress_shows_jobs_per_phase(tmp_path: Path) -> None:
    ctx = loop._Context(toy.problem(), CONFIG, str(tmp_path), resolve(CONFIG.arms))
    planner = loop.Planner(ctx, n_cells=cell_count(toy.problem().specification()), lookahead=2)
    assert _phase_status(planner, []) == "test set pending | initial 0/2 | arms 0/4 | evaluations 0/6"
    planner.done.add(loop.InitialData(0))
    running = [loop.Arm(0, "sgda"), loop.TestChunk(0)]
    assert _phase_status(planner, running) == (
        "test set running | initial 1/2 | arms 0 done, 1 running, 3 pending | evaluations 0/6"
    )


class _OneAtATime:
    """A session with room for every job that completes them one by one, oldest first (in this
    process): what a cluster larger than the run looks like to the planner."""

    slots = 1000

    def __init__(self) -> None:
        self.submitted: list[Any] = []
        self.most_arms = 0

    def submit(self, job: Any) -> None:
        self.submitted.append(job)
        self.most_arms = max(self.most_arms, sum(isinstance(j.key, loop.Arm) for j in self.submitted))

    def wait(self, timeout: float) -> list[Any]:
        job = self.submitted.pop(0)
        job.function(*job.args, reporter=SILENT)
        return [("done", job.key, None)]


class _Wide:
    workers = 1

    def __init__(self) -> None:
        self.session_ = _OneAtATime()

    @contextlib.contextmanager
    def session(self, run_dir: Path) -> Iterator[_OneAtATime]:
        yield self.session_


def test_seeds_submitted_together_keep_every_arm_in_flight(tmp_path: Path) -> None:
    config = dataclasses.replace(CONFIG, methods=PAPER_METHODS, rounds=1, test_episodes=8, test_chunk=8,
                                 test_min_per_cell=0, test_max_draws=8)  # fmt: skip
    executor = _Wide()
    run_experiment(toy.problem(), config, tmp_path / "run", executor=executor)
    # 4 methods x 2 seeds: 4S arms at once, once both seeds' initial learners exist.
    assert executor.session_.most_arms == len(PAPER_METHODS) * len(config.seeds) == 8
