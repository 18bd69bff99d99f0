from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.metadata as metadata
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sgda_spec.testing.processes import descendants, survivors, wait_until
from sim.cli import configure_render, configure_simulate
from sim.dataset import read_dataset

ROOT = Path(__file__).resolve().parents[2]
ONE = "set/episode_00000.npz"


def _run(
    configure: Callable[[argparse.ArgumentParser], Callable[[argparse.Namespace], int]], *argv: object
) -> int:
    parser = argparse.ArgumentParser(prog="sgda-spec x")
    run = configure(parser)
    assert parser.description
    return run(parser.parse_args([str(a) for a in argv]))


def test_the_command_registry_names_these_functions() -> None:
    from sgda_spec.cli import COMMANDS

    for name, function in (("simulate", configure_simulate), ("render", configure_render)):
        module, _, attribute = COMMANDS.reference(name).partition(":")
        assert getattr(importlib.import_module(module), attribute) is function
        assert COMMANDS.get(name) is function


def test_simulate_writes_episodes_the_same_with_any_number_of_jobs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _run(configure_simulate, "--episodes", 4, "--seed", 3, "--out", tmp_path / "one") == 0
    assert "wrote 4 autopilot episodes" in capsys.readouterr().out
    assert _run(configure_simulate, "--episodes", 4, "--seed", 3, "--out", tmp_path / "two", "--jobs", 2) == 0
    one, two = read_dataset(tmp_path / "one"), read_dataset(tmp_path / "two")
    assert len(one) == 4
    for a, b in zip(one, two, strict=True):
        assert (a.conditions, a.seed, a.outcome) == (b.conditions, b.seed, b.outcome)
        np.testing.assert_array_equal(a.observations, b.observations)
        np.testing.assert_array_equal(a.labels, b.labels)


def test_simulate_options(tmp_path: Path) -> None:
    out = tmp_path / "noisy"
    code = _run(
        configure_simulate,
        "--expert",
        "student",
        "--episodes",
        3,
        "--maneuver",
        "left",
        "--action-noise",
        0.1,
        "--out",
        out,
    )
    assert code == 0
    episodes = read_dataset(out)
    assert {e.conditions.ego_maneuver for e in episodes} == {"left"}
    assert {e.expert for e in episodes} == {"student"}
    assert all(not np.array_equal(e.actions[:-1], e.labels[:-1]) for e in episodes)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--expert", "human"], "unknown expert 'human'; known: autopilot, student"),
        (["--episodes", "0"], "--episodes must be between 1 and 100000, got 0"),
        (["--episodes", "200000"], "--episodes must be between 1 and 100000, got 200000"),
        (["--seed", "-1"], "--seed must be between 0 and 9223372036854775807, got -1"),
        (["--jobs", "100000"], "--jobs must be between 1 and"),
        (["--action-noise", "-1"], "--action-noise must be a number >= 0"),
        (["--maneuver", "u-turn"], "unknown maneuver 'u-turn'; known: straight, left, right"),
        (["--jobs", "0"], "--jobs must be between 1 and"),
    ],
)
def test_simulate_rejects_bad_input_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert _run(configure_simulate, *argv, "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert err.startswith("sgda-spec simulate: error: ") and message in err and err.count("\n") == 1
    # Every option is checked before anything is created (--seed -1 used to leave the directory).
    assert not (tmp_path / "out").exists()


def test_simulate_refuses_an_empty_out_and_a_non_empty_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert _run(configure_simulate, "--episodes", 1, "--out", "") == 2
    assert "--out must name a directory, got ''" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written into the current directory
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("keep me")
    assert _run(configure_simulate, "--episodes", 1, "--out", tmp_path / "notes") == 2
    err = capsys.readouterr().err
    assert "is not empty; choose a new or empty directory" in err and err.count("\n") == 1
    assert [p.name for p in (tmp_path / "notes").iterdir()] == ["todo.txt"]
    (tmp_path / "empty").mkdir()
    assert _run(configure_simulate, "--episodes", 1, "--out", tmp_path / "empty") == 0


def test_simulate_refuses_unwritable_or_used_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert _run(configure_simulate, "--episodes", 1, "--out", blocker) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    assert _run(configure_simulate, "--episodes", 1, "--out", blocker / "sub") == 2
    assert "cannot create --out" in capsys.readouterr().err
    assert _run(configure_simulate, "--episodes", 1, "--out", tmp_path / "set") == 0
    assert _run(configure_simulate, "--episodes", 1, "--out", tmp_path / "set") == 2
    assert "already holds episode files" in capsys.readouterr().err


def test_render_png_and_gif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _run(configure_simulate, "--episodes", 2, "--out", tmp_path / "set")
    files = sorted((tmp_path / "set").glob("*.npz"))
    assert _run(configure_render, tmp_path / "set", "--out", tmp_path / "all.png", "--size", 200) == 0
    assert _run(configure_render, files[0], "--gif", "--every", 10, "--out", tmp_path / "one.gif") == 0
    assert (tmp_path / "all.png").stat().st_size > 0 and (tmp_path / "one.gif").stat().st_size > 0
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["missing.npz", "--out", "x.png"], "no such file or directory: missing.npz"),
        (["set", "--gif", "--out", "x.gif"], "--gif animates one episode; got 2"),
        (["notes.npz", "--out", "x.png"], "notes.npz: cannot read an episode file"),
        (["set", "--out", "nowhere/x.png"], "cannot write --out nowhere/x.png: no directory nowhere"),
        (["set", "--size", "8", "--out", "x.png"], "--size must be between 64 and 4096, got 8"),
        (["set", "--size", "200000", "--out", "x.png"], "--size must be between 64 and 4096, got 200000"),
        ([ONE, "--gif", "--size", "5000", "--out", "x.gif"], "--size must be between 64 and 1200"),
        ([ONE, "--gif", "--every", "0", "--out", "x.gif"], "--every must be between 1 and 1000"),
        (["set", "--out", "x.jpg"], "--out x.jpg: without --gif the picture is a PNG; name it *.png"),
        ([ONE, "--gif", "--out", "x.png"], "--gif writes an animated GIF; name it *.gif"),
        (["empty", "--out", "x.png"], "no episode files (.npz) in empty"),
    ],
)
def test_render_rejects_bad_input_in_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    _run(configure_simulate, "--episodes", 2, "--out", "set")
    Path("notes.npz").write_text("hello")
    Path("empty").mkdir()
    capsys.readouterr()
    assert _run(configure_render, *argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("sgda-spec render: error: ") and message in err and err.count("\n") == 1
    assert not Path("x.png").exists() and not Path("x.gif").exists() and not Path("x.jpg").exists()


def test_end_to_end_through_the_sgda_spec_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from sgda_spec import cli

    # The entry points of an installed package, without installing it.
    group = "sgda_spec.commands"
    entries = [
        metadata.EntryPoint(name="simulate", value="sim.cli:configure_simulate", group=group),
        metadata.EntryPoint(name="render", value="sim.cli:configure_render", group=group),
    ]
    monkeypatch.setattr(metadata, "entry_points", lambda group: entries)
    out = tmp_path / "set"
    assert cli.main(["simulate", "--episodes", "3", "--expert", "student", "--out", str(out)]) == 0
    capsys.readouterr()
    assert cli.main(["check", str(ROOT / "specs" / "intersection.spec"), str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sum(cell["count"] for cell in report["cells"]) == 3
    assert cli.main(["render", str(out), "--out", str(tmp_path / "set.png")]) == 0
    assert cli.main(["simulate", "--expert", "human", "--out", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def _simulate_process(out: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as err:
        return subprocess.Popen(
            [sys.executable, "-m", "sgda_spec.cli", "simulate", "--episodes", "2000", "--jobs", "2",
             "--out", str(out)],
            stderr=err,
            start_new_session=True,
        )  # fmt: skip


@pytest.mark.parametrize("when", ["starting", "running"])
def test_simulate_workers_die_with_the_command_however_it_dies(tmp_path: Path, when: str) -> None:
    # While they start, they import numpy (seconds): they must die then too, not once they get going.
    out, log = tmp_path / "set", tmp_path / "log"
    process = _simulate_process(out, log)
    try:
        if when == "starting":
            wait_until(lambda: len(descendants(process.pid)) >= 2, process, log=log)
        else:
            wait_until(lambda: len(list(out.glob("*.npz"))) >= 2, process, log=log)
        children = descendants(process.pid)
        assert len(children) >= 2
        process.kill()
        process.wait()
        written = len(list(out.glob("*.npz")))
        assert (written == 0) == (when == "starting")
        assert survivors(children, within=3) == set()
        time.sleep(0.5)
        assert len(list(out.glob("*.npz"))) == written  # nobody writes for a dead command
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)


def test_simulate_under_sigterm_exits_130_with_complete_files_and_nothing_leaked(tmp_path: Path) -> None:
    out, log = tmp_path / "set", tmp_path / "log"
    process = _simulate_process(out, log)
    try:
        wait_until(lambda: len(list(out.glob("*.npz"))) >= 2, process, log=log)
        children = descendants(process.pid)
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=30) == 130
        assert survivors(children, within=10) == set()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    lines = log.read_text().strip().splitlines()
    # multiprocessing's resource tracker warned of the queues' semaphores a killed pool leaked.
    assert lines[-1].startswith("interrupted; ") and "leaked" not in log.read_text(), lines
    assert not [p for p in out.iterdir() if p.suffix != ".npz"]  # no half-written temporary left
    assert len(read_dataset(out)) == len(list(out.glob("*.npz")))
