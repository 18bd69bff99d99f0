"""Errors of ``sgda-spec experiment`` a user can act on, exit 2: a ``TraceError`` raised in a worker
process arrives as its message (the worker's traceback only with ``--debug``), a problem
that cannot travel to the workers names the object and why; a bug in a job is an internal error
(exit 3) printing the job's traceback and quoting its last line; so is a plugin's own ``ValueError``
(only the ``SgdaError`` family, ``SpecError`` and unreadable files are bad input)."""

from __future__ import annotations

import argparse
import functools
from collections.abc import Iterator
from pathlib import Path

import pytest

from sgda_spec.sgda import PROBLEMS, Problem, toy
from sgda_spec.sgda.cli import main
from sgda_spec.sgda.environment import Trajectory
from sgda_spec.sgda.outcomes import spec_from_text

# The toy records time, gap, speed and brake: this spec also reads accel, which no episode holds.
MISSING_SIGNAL = """
signal gap: float
signal accel: float
property smooth:
    always (accel < 3)
property apart:
    always (gap > 0)
"""


class Plugin:
    """A problem plugin whose problem is broken in one of three ways."""

    summary = "a broken problem"
    full = quick = toy.ToyPlugin.quick
    full_note = ""

    def __init__(self, how: str) -> None:
        self.how = how

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        pass

    def problem(self, args: argparse.Namespace) -> Problem:
        if self.how == "value":
            raise ValueError("the plugin's own check failed")
        good = toy.problem()
        if self.how == "trace":
            spec = functools.partial(spec_from_text, MISSING_SIGNAL, "<missing signal>")
            return Problem(environment=good.environment, specification=spec, description={"p": "trace"})

        def make() -> toy.CarFollowing:
            return toy.CarFollowing()

        if self.how == "local":
            return Problem(environment=make, specification=good.specification, description={"p": "local"})
        return Problem(environment=functools.partial(_failing, 0.1), specification=good.specification,
                       description={"p": "bug"})  # fmt: skip

    def run_name(self, args: argparse.Namespace) -> str:
        return "broken"


class _Failing(toy.CarFollowing):
    def rollout_batch(self, driver: object, conditions: object, seeds: object) -> list[Trajectory]:
        raise RuntimeError("the simulator broke")


def _failing(noise: float) -> _Failing:
    return _Failing(noise=noise)


HOWS = ("trace", "local", "bug", "value")


@pytest.fixture
def broken() -> Iterator[None]:
    for how in HOWS:
        PROBLEMS.register(f"broken-{how}", Plugin(how))
    yield
    for how in HOWS:
        PROBLEMS.unregister(f"broken-{how}")


def run(how: str, root: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, list[str]]:
    status = main(["--problem", f"broken-{how}", "--quick", "--methods", "uniform", "--workers", "1",
                   "--run-dir", str(root), "--no-progress", *extra])  # fmt: skip
    return status, capsys.readouterr().err.strip().splitlines()


# The error as the core renders it (the check command prints the same), after the job that met it.
TRACE_ERROR = ["sgda-spec experiment: error: job initial:0: trace 0: signal 'accel': missing signal",
               "  hint: the trace has 'brake', 'gap', 'speed', 'time'"]  # fmt: skip


def test_a_workers_trace_error_is_its_message_and_the_traceback_waits_for_debug(
    broken: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, lines = run("trace", tmp_path / "run", capsys)
    assert status == 2
    assert lines[-2:] == TRACE_ERROR
    assert not any("Traceback" in line for line in lines)
    status, lines = run("trace", tmp_path / "run", capsys, "--debug")
    assert status == 2 and lines[-2:] == TRACE_ERROR
    assert "Traceback (most recent call last):" in lines and any("TraceError" in line for line in lines)
    status, lines = run("trace", tmp_path / "inline", capsys, "--workers", "0")  # the job in this process
    assert status == 2 and lines[-2:] == TRACE_ERROR


def test_a_problem_that_cannot_be_pickled_names_the_object_and_why(
    broken: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, lines = run("local", tmp_path / "run", capsys)
    assert status == 2
    assert lines[-1] == (
        "sgda-spec experiment: error: the problem.environment (the local function "
        "Plugin.problem.<locals>.make) cannot be pickled: AttributeError: Can't pickle local object "
        "'Plugin.problem.<locals>.make'; define it at module level; the worker processes receive it "
        "pickled (workers=0 runs every job in this process instead)"
    )
    assert not (tmp_path / "run").exists()  # refused before the run directory is made


def test_a_bug_in_a_job_is_an_internal_error_quoting_its_last_line(
    broken: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, lines = run("bug", tmp_path / "run", capsys)
    assert status == 3
    assert lines[-2:] == [
        "sgda-spec experiment: internal error: JobFailed: in job initial:0: RuntimeError: the simulator "
        "broke",
        "  please report this with the command line and its input files",
    ]
    # The traceback, the worker's included (the exception's note), comes before those two lines.
    assert "Traceback (most recent call last):" in lines
    assert "the traceback of the process that ran job initial:0:" in lines
    assert any("in rollout_batch" in line for line in lines)


def test_a_plugins_own_value_error_is_an_internal_error_not_bad_input(
    broken: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, lines = run("value", tmp_path / "run", capsys)
    assert status == 3
    assert lines[0] == "Traceback (most recent call last):"
    assert lines[-2:] == [
        "sgda-spec experiment: internal error: ValueError: the plugin's own check failed",
        "  please report this with the command line and its input files",
    ]
