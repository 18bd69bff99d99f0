"""Running an experiment: the run directory, the jobs on an executor, progress, the report.

Jobs run on an executor (see ``executors``): local worker processes by default (two workers use both
cores of a 2-core machine; ``workers=0`` runs them one after another in this process), or Ray tasks.
This process alone holds the run directory's lock. Results do not depend on the executor or the
number of workers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

from sgda_spec.cli import exit_status
from sgda_spec.files import TEMPORARY_MARK

from . import _pure, loop, report, store
from ._pickling import unpicklable
from ._sessions import user_error
from .config import ConfigError, ExperimentConfig, JSONValue, Problem
from .errors import SgdaError
from .executors import Event, Executor, LocalExecutor, Session
from .layout import RunLayout
from .loop import Arm, EvaluateLearner, InitialData, Job, JobKey, Planner, TestChunk
from .methods import resolve
from .outcomes import Specification, cell_count
from .processes import sigterm_as_interrupt
from .progress import RunReporter, TqdmReporter
from .registry import PluginError
from .reproducibility import fingerprint, source_commit
from .results import Invocation, Results

__all__ = ["FINGERPRINT_SUFFIX", "JobError", "JobFailed", "manifest", "run_experiment", "run_identity"]

_MANIFEST_FORMAT = 1


class JobFailed(RuntimeError):
    """A job raised what no input explains (a bug, a worker that died); carries the job's key and the
    traceback of the process that ran it as text, also as the exception's note (so that the traceback
    ``sgda-spec`` prints for an internal error shows where the job broke). ``str()`` is the job's key and
    the traceback's last line."""

    def __init__(self, key: JobKey | str, details: str) -> None:
        lines = [line for line in details.strip().splitlines() if line.strip()]
        super().__init__(f"in job {key}: {lines[-1].strip() if lines else 'no details'}")
        self.key = key
        self.details = details
        self.add_note(f"the traceback of the process that ran job {key}:\n{details.rstrip()}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.key, self.details))


class JobError(SgdaError):
    """A job stopped on bad input (a ``SpecError`` such as a ``TraceError``, a ``ConfigError``, invalid
    conditions): ``message`` is the error as the user should see it, ``details`` the traceback (for
    debugging only: the error is the user's to fix, not a bug)."""

    def __init__(self, key: JobKey | str, message: str, details: str) -> None:
        super().__init__(f"job {key}: {message}")
        self.key = key
        self.message = message
        self.details = details

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.key, self.message, self.details))


def manifest(problem: Problem, config: ExperimentConfig) -> dict[str, JSONValue]:
    found: dict[str, JSONValue] = {
        "format": _MANIFEST_FORMAT,
        "problem": store.to_jsonable(problem.description),
        "config": config.to_json(),
    }
    if problem.learner is not None:  # absent for the built-in MLP: older run directories stay theirs
        found["learner"] = store.to_jsonable(dict(problem.learner.identity))
    return found


_EXTENSIBLE = ("seeds", "methods")
"""The options a later run may add to: every job depends on its seed and its method's name alone (and
the test set on neither), so one directory can take more seeds and more methods later."""


def run_identity(problem: Problem, config: ExperimentConfig) -> dict[str, JSONValue]:
    """What a run directory must share with a run to be resumed or extended by it: everything but the
    seeds and the methods. The directory's manifest lists every seed and method any run asked of it,
    and each run does (or resumes) the work of all of them."""
    return _identity_of(manifest(problem, config))


def _identity_of(found: dict[str, Any]) -> dict[str, JSONValue]:
    # Round-trip through JSON so tuples and lists compare equal, and the caller's dict stays whole.
    identity: dict[str, Any] = json.loads(json.dumps(found))
    with contextlib.suppress(ConfigError, KeyError, TypeError, ValueError):
        # A stored configuration as this code writes it: the options of methods it does not run drop
        # out (a directory written when every method's options were sampling options keeps its
        # identity).
        identity["config"] = ExperimentConfig.from_json(identity["config"]).to_json()
    for option in _EXTENSIBLE:
        identity.get("config", {}).pop(option, None)
    return identity


def _stored_config(found: dict[str, Any], config: ExperimentConfig) -> ExperimentConfig:
    """``config`` with the seeds and methods of the manifest ``found`` (the rest is the same)."""
    stored = found["config"]
    return dataclasses.replace(
        config, seeds=tuple(int(s) for s in stored["seeds"]), methods=tuple(str(m) for m in stored["methods"])
    )


def _joined(stored: ExperimentConfig, config: ExperimentConfig) -> ExperimentConfig:
    """The directory's seeds and methods, then those ``config`` adds, in the order asked."""
    return dataclasses.replace(
        stored,
        seeds=(*stored.seeds, *(s for s in config.seeds if s not in stored.seeds)),
        methods=(*stored.methods, *(m for m in config.methods if m not in stored.methods)),
    )


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += _differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix[:-1]}: {json.dumps(old)} there, {json.dumps(new)} now"]


FINGERPRINT_SUFFIX = "_sha256"
"""Problem description fields ending so are fingerprints of code or files (simulator source, spec
text): a run never resumes across a change of one, but its stored results can still be reported."""


def _check_entries(run_dir: Path) -> None:
    """Refuses a run directory holding a symbolic link, a FIFO, a socket or a device anywhere below it:
    nothing of a run is read or written through one (a link could point anywhere, a FIFO would hang)."""
    try:
        store.check_tree(run_dir)
    except store.UnsafeEntry as exc:
        raise _refused(exc) from None


def _refused(exc: store.UnsafeEntry) -> ConfigError:
    return ConfigError(f"{exc.filename} {exc.reason}: remove it, or choose another run directory")


def _leftover(layout: RunLayout, name: str) -> bool:
    """Whether an entry of a directory with no manifest is what a run killed at its very start leaves:
    the lock, a temporary file, the manifest's checksum written before the manifest."""
    return layout.is_lock_or_manifest_sidecar(name, store.CHECKSUM_SUFFIX) or TEMPORARY_MARK in name


def _stored_manifest(run_dir: Path) -> dict[str, Any] | None:
    """The manifest of the run in ``run_dir``, or None if there is none (an absent or empty directory)."""
    layout = RunLayout(run_dir)
    path = layout.manifest
    if not os.path.lexists(path):
        if run_dir.exists() and not all(_leftover(layout, entry.name) for entry in run_dir.iterdir()):
            raise ConfigError(
                f"run directory {run_dir} is not empty and holds no {path.name}; choose another"
            )
        return None
    try:
        found: dict[str, Any] = store.read_json(path)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from None
    if not isinstance(found, dict) or found.get("format") != _MANIFEST_FORMAT:
        shown = found.get("format") if isinstance(found, dict) else None
        raise ConfigError(
            f"{path} is of run directory format {shown!r}; this sgda-spec reads {_MANIFEST_FORMAT}: "
            "use the sgda-spec that wrote it, or another run directory"
        )
    return found


def _refuse(run_dir: Path, differences: list[str]) -> None:
    if differences:
        shown = "; ".join(differences[:3]) + (
            f"; and {len(differences) - 3} more" if len(differences) > 3 else ""
        )
        raise ConfigError(
            f"run directory {run_dir} holds a different configuration ({shown}); "
            "pass another run directory or delete this one"
        )


def _identity_differences(found: dict[str, Any], problem: Problem, config: ExperimentConfig) -> list[str]:
    return _differences(_identity_of(found), run_identity(problem, config))


def _listed_config(run_dir: Path, problem: Problem, config: ExperimentConfig) -> ExperimentConfig | None:
    """``config`` with the seeds and methods the manifest in ``run_dir`` lists (None: no run there yet);
    raises ConfigError if the directory holds another configuration."""
    found = _stored_manifest(run_dir)
    if found is None:
        return None
    _refuse(run_dir, _identity_differences(found, problem, config))
    return _stored_config(found, config)


@contextlib.contextmanager
def _locked(run_dir: Path) -> Iterator[None]:
    """Holds the run directory's lock for the block. The lock file gets a fresh token, which worker
    processes compare before publishing a file (a process that outlived the run that started it must
    not write into a directory another run now holds); inside, SIGTERM ends the run as Ctrl-C does."""
    try:
        fd = store.open_lock(RunLayout(run_dir).lock)
    except store.UnsafeEntry as exc:
        raise _refused(exc) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"another run is using {run_dir}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, uuid.uuid4().hex.encode(), 0)
        with sigterm_as_interrupt():
            yield
    finally:
        os.close(fd)


class _Display:
    """The run's reporter as the job loops see it: jobs by key, and their durations, which the
    invocation record keeps."""

    def __init__(self, reporter: RunReporter, *, ended: Callable[[], None] = lambda: None) -> None:
        self.reporter = reporter
        self.ended = ended
        self.started: dict[JobKey, float] = {}
        self.durations: dict[str, float] = {}
        self.fingerprints: list[dict[str, JSONValue]] = []

    def fingerprint(self, found: dict[str, JSONValue]) -> None:
        """Keeps a fingerprint of a process that computes steps, once."""
        if found not in self.fingerprints:
            self.fingerprints.append(found)

    def begin(self, job: Job) -> None:
        self.started[job.key] = time.perf_counter()
        self.reporter.begin(str(job.key))

    def progress(self, key: JobKey, stage: str, done: int, total: int) -> None:
        self.reporter.progress(str(key), stage, done, total)

    def line(self, key: JobKey, message: str) -> None:
        self.reporter.line(str(key), message)

    def end(self, job: Job, *, counted: bool) -> None:
        seconds = time.perf_counter() - self.started.pop(job.key, time.perf_counter())
        self.durations[str(job.key)] = seconds
        self.reporter.end(str(job.key), counted=counted, seconds=seconds)
        self.ended()

    def close(self) -> None:
        self.reporter.close()

    def status(self, planner: Planner) -> None:
        """Jobs done/running/pending per phase, for reporters that show a status (the tqdm bars)."""
        show = getattr(self.reporter, "status", None)
        if show is not None:
            show(_phase_status(planner, self.started))


def _phase_status(planner: Planner, running: Iterable[JobKey]) -> str:
    """E.g. "test set running | initial 2/2 | arms 3 done, 2 running, 3 pending | evaluations 0/10"."""
    config = planner.ctx.config
    seeds = len(config.seeds)
    totals = {"initial": seeds, "arms": seeds * len(config.arms), "evaluations": seeds * len(config.learners)}
    kinds = {InitialData: "initial", Arm: "arms", EvaluateLearner: "evaluations"}
    done = dict.fromkeys(totals, 0)
    busy = dict.fromkeys(totals, 0)
    test_running = False
    for key in planner.done:
        if type(key) in kinds:
            done[kinds[type(key)]] += 1
    for key in running:
        if type(key) in kinds:
            busy[kinds[type(key)]] += 1
        else:
            test_running = True
    parts = ["test set " + ("done" if planner.test_done else "running" if test_running else "pending")]
    for phase, total in totals.items():
        if busy[phase]:
            pending = total - done[phase] - busy[phase]
            parts.append(f"{phase} {done[phase]} done, {busy[phase]} running, {pending} pending")
        else:
            parts.append(f"{phase} {done[phase]}/{total}")
    return " | ".join(parts)


class _ToDisplay:
    """A job's reporter in this process."""

    def __init__(self, display: _Display, key: JobKey) -> None:
        self.display = display
        self.key = key

    def progress(self, stage: str, done: int = 0, total: int = 0) -> None:
        self.display.progress(self.key, stage, done, total)

    def line(self, message: str) -> None:
        self.display.line(self.key, message)


def _counted(key: JobKey) -> bool:
    return not isinstance(key, TestChunk)


def _run_inline(planner: Planner, display: _Display) -> None:
    while not planner.finished:
        ready = planner.ready()
        if not ready:
            raise RuntimeError("no job can start although the run is not finished")
        display.fingerprint(fingerprint())
        job = ready[0]
        planner.start(job)
        display.begin(job)
        try:
            job.function(*job.args, reporter=_ToDisplay(display, job.key))
        except Exception as exc:
            message = user_error(exc)
            if message is None:
                raise
            raise JobError(job.key, message, traceback.format_exc()) from exc
        planner.complete(job)
        display.end(job, counted=_counted(job.key))


def _run_jobs(planner: Planner, display: _Display, session: Session) -> None:
    """Keeps the session's slots busy with the planner's most urgent ready jobs until the run is done."""
    planner.lookahead = max(planner.lookahead, session.slots)
    running: dict[JobKey, Job] = {}
    while not planner.finished:
        while len(running) < session.slots:
            ready = planner.ready()
            if not ready:
                break
            job = ready[0]
            planner.start(job)
            display.begin(job)
            session.submit(job)
            running[job.key] = job
        if not running:
            raise RuntimeError("no job can start although the run is not finished")
        display.status(planner)
        for event in session.wait(0.5):
            _handle(event, running, planner, display)


def _handle(event: Event, running: dict[JobKey, Job], planner: Planner, display: _Display) -> None:
    kind, key = event[0], event[1]
    if kind == "progress":
        display.progress(key, event[2], event[3], event[4])
    elif kind == "line":
        display.line(key, event[2])
    elif kind == "failed":
        raise JobFailed(key, event[2])
    elif kind == "error":
        raise JobError(key, event[2], event[3])
    elif kind == "damaged":
        raise store.DamagedFile(event[2], event[3])
    elif kind == "fingerprint":
        display.fingerprint(event[2])
    else:
        job = running.pop(key)
        if event[2] is not None:  # a pure task's files: the driver publishes them
            _pure.apply(planner.ctx.path, event[2])
        planner.complete(job)
        display.end(job, counted=_counted(key))


class _InvocationRecord:
    """This invocation's entry in the run directory's invocations.json, kept up to date from its start
    (command, commit, the driver's fingerprint) through every job's end to its own end (exit status),
    so that a run killed at any moment leaves what it was and which steps it computed. The earlier
    entries are kept as they were read, whatever version of sgda-spec wrote them."""

    def __init__(self, root: Path, *, workers: int, command: str | None) -> None:
        self.path = RunLayout(root).invocations
        try:
            earlier = store.read_json(self.path) if os.path.lexists(self.path) else []
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read {self.path}: {exc}") from None
        if not isinstance(earlier, list):
            raise ConfigError(
                f"{self.path} is not a list of invocations; restore it, or choose another run directory"
            )
        self.earlier: list[Any] = earlier
        self.start = time.perf_counter()
        self.invocation = Invocation(
            started=time.strftime("%Y-%m-%d %H:%M:%S"),
            wall_seconds=0.0,
            workers=workers,
            completed=False,
            commit=source_commit(),
            command=command,
            driver_fingerprint=fingerprint(),
        )
        self._write()

    def update(
        self, display: _Display | None, *, error: BaseException | None = None, ended: bool = False
    ) -> None:
        """Writes the entry as it is now: the jobs ``display`` saw end, and with ``ended`` the end."""
        self.invocation = dataclasses.replace(
            self.invocation,
            wall_seconds=time.perf_counter() - self.start,
            completed=ended and error is None,
            job_seconds={} if display is None else dict(display.durations),
            fingerprints=[] if display is None else list(display.fingerprints),
            ended=time.strftime("%Y-%m-%d %H:%M:%S") if ended else None,
            exit_status=exit_status(error) if ended else None,
        )
        self._write()

    def _write(self) -> None:
        store.write_json(self.path, [*self.earlier, self.invocation.to_json()])


def _report_so_far(root: Path, problem: Problem, config: ExperimentConfig, spec: Specification) -> Results:
    """The report of the seeds evaluated so far, from the stored results. Fingerprints (simulator
    source, spec text) may have changed since the run: nothing is simulated here, and the report says so."""
    found = _stored_manifest(root)
    if found is None:
        raise ConfigError(f"there is no run of this configuration in {root}")
    differences = _identity_differences(found, problem, config)
    changed = [d.split(":")[0] for d in differences if d.split(":")[0].endswith(FINGERPRINT_SUFFIX)]
    _refuse(root, [d for d in differences if not d.split(":")[0].endswith(FINGERPRINT_SUFFIX)])
    stored = dataclasses.replace(problem, description=found["problem"])
    return _write_report(
        root, stored, _stored_config(found, config), spec, wall_seconds=None, job_seconds={},
        changed_since=changed,
    )


def _write_report(
    root: Path,
    problem: Problem,
    whole: ExperimentConfig,
    spec: Specification,
    *,
    wall_seconds: float | None,
    job_seconds: dict[str, float],
    changed_since: Sequence[str] = (),
) -> Results:
    """The report of every seed of ``whole`` (the run directory's configuration) whose every method has
    been evaluated so far."""
    planner = Planner(loop._Context(problem, whole, str(root)), n_cells=cell_count(spec), lookahead=1)
    evaluated = planner.evaluated_seeds()
    if not planner.test_done or not evaluated:
        raise ConfigError(f"nothing to report yet: no seed of the run in {root} has been evaluated")
    return report.write_report(
        root,
        problem,
        dataclasses.replace(whole, seeds=tuple(evaluated)),
        spec,
        wall_seconds=wall_seconds,
        job_seconds=job_seconds,
        configured_seeds=whole.seeds,
        changed_since=changed_since,
    )


def _check_picklable(problem: Problem, methods: dict[str, Any]) -> None:
    """Refuses, naming the part and why, a problem or method that cannot travel to local worker
    processes (Ray's cloudpickle takes local functions too); before the run directory exists."""
    found = unpicklable(problem, "the problem") or next(
        (e for name, m in methods.items() if (e := unpicklable(m, f"method {name}"))), None
    )
    if found:
        raise ConfigError(f"{found}; the worker processes receive it pickled (workers=0 runs every job in "
                          "this process instead)")  # fmt: skip


def _check_sizes(config: ExperimentConfig, n_cells: int) -> None:
    if config.test_min_per_cell * n_cells > config.test_episodes:
        raise ConfigError(
            f"a test set of {config.test_episodes} episodes cannot hold "
            f"{config.test_min_per_cell} in each of {n_cells} cells"
        )


def run_experiment(
    problem: Problem,
    config: ExperimentConfig,
    run_dir: str | os.PathLike[str],
    *,
    workers: int = 2,
    executor: Executor | None = None,
    progress: bool | None = None,
    log: TextIO | None = None,
    reporter: RunReporter | None = None,
    report_only: bool = False,
    command: str | None = None,
) -> Results:
    """Runs (or resumes) an experiment in ``run_dir`` and writes its report there; returns the results
    (``print(results)`` shows the overall table). A directory that holds a run of the same
    configuration but other seeds or methods takes ``config``'s as well: the run does (or resumes) the
    work of every seed and method the directory then lists, and reports them all.

    ``workers``: worker processes (0 runs every job in this process); ``executor``: where the jobs run
    instead (e.g. ``executors.RayExecutor(workers=4)``; default ``LocalExecutor(workers)``).
    ``reporter``: where progress goes (e.g. ``progress.CallbackReporter(print)``); by default tqdm
    bars (``progress``: show them; default when stderr is a terminal) and a line per finished job to
    ``log`` (None: nowhere).
    ``report_only``: run nothing; report the seeds evaluated so far (e.g. while the run goes on).
    ``command``: the command line to record with the invocation (the CLI passes its own).

    Training's bits follow the environment's ``MKL_CBWR`` (see ``reproducibility``): the
    ``sgda-spec experiment`` command sets it to AVX2; from Python, set ``MKL_CBWR=AVX2`` in the
    environment before Python starts (or call ``reproducibility.use_cross_cpu_blas()`` before anything
    computes with torch) to get the same bits on AVX-512 and AVX2 machines.
    """
    executor = LocalExecutor(workers) if executor is None else executor
    root = Path(run_dir)
    spec = problem.specification()
    _check_sizes(config, cell_count(spec))
    if root.is_dir():
        _check_entries(root)
    if report_only:
        return _report_so_far(root, problem, config, spec)
    listed = _listed_config(root, problem, config)
    whole = config if listed is None else _joined(listed, config)
    try:
        methods = resolve(whole.arms)
    except PluginError as exc:
        raise ConfigError(str(exc)) from None
    if isinstance(executor, LocalExecutor) and executor.workers > 0:
        _check_picklable(problem, methods)
    root.mkdir(parents=True, exist_ok=True)
    with _locked(root):
        record = _InvocationRecord(root, workers=executor.workers, command=command)
        display: _Display | None = None
        error: BaseException | None = None
        try:
            if whole != listed:
                store.write_json(RunLayout(root).manifest, manifest(problem, whole))
            store.remove_partial(root)
            ctx = loop._Context(problem, whole, str(root), methods)
            planner = Planner(ctx, n_cells=cell_count(spec), lookahead=max(1, executor.workers))
            if reporter is None:
                emit = None if log is None else (lambda line: print(line, file=log, flush=True))
                bars = sys.stderr.isatty() if progress is None else progress
                reporter = TqdmReporter(planner.remaining(), bars=bars, log=emit)
            for stray in store.unlisted_files(root):
                reporter.line(
                    "warning",
                    f"{stray.relative_to(root)} is in a checkpoint directory but in no checksum, so it is "
                    "no part of the step: it is ignored (and kept); remove it",
                )
            display = _Display(reporter, ended=lambda: record.update(display))
            if executor.workers == 0:
                _run_inline(planner, display)
            else:
                with executor.session(root) as session:
                    _run_jobs(planner, display, session)
        except BaseException as exc:
            error = exc
            raise
        finally:
            if display is not None:
                display.close()
            # Kept apart from the report (which a later report-only call rewrites), interrupted ones too.
            record.update(display, error=error, ended=True)
        durations = display.durations
        results = _write_report(
            root, problem, whole, spec, wall_seconds=record.invocation.wall_seconds, job_seconds=durations
        )
    return results
