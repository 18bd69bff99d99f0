"""End-to-end tests of ``sgda-spec``: every form of ``check``, exit statuses, plugins."""

from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sgda_spec import cli

ROOT = Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "intersection.spec")

# One episode per behaviour: (gap, speed, brake) over 4 samples at 20 Hz.
EPISODES = {
    "clean": ([3.0, 2.0, 1.0, 2.0], [5.0, 5.0, 4.0, 5.0], [0.0, 0.1, 0.0, 0.0]),  # cell 7
    "crash": ([2.0, 1.0, 0.0, -0.2], [5.0, 5.0, 5.0, 0.0], [0.0, 0.0, 0.0, 0.0]),  # cell 4
    "stop": ([3.0, 3.0, 3.0, 3.0], [2.0, 1.0, 0.0, 0.0], [0.5, 0.9, 0.9, 0.3]),  # cell 1
}


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = cli.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def write_npz(path: Path, name: str) -> Path:
    gap, speed, brake = (np.array(v) for v in EPISODES[name])
    np.savez(path, time=np.arange(4) * 0.05, gap=gap, speed=speed, brake=brake,
             observations=np.zeros((4, 12)), actions=np.zeros((4, 3)), outcome=np.array(name))
    return path


def write_csv(path: Path, name: str) -> Path:
    gap, speed, brake = EPISODES[name]
    rows = [f"{0.05 * k:.2f},{g},{s},{b}" for k, (g, s, b) in enumerate(zip(gap, speed, brake, strict=True))]
    path.write_text("time,gap,speed,brake\n" + "\n".join(rows) + "\n")
    return path


@pytest.fixture()
def episodes(tmp_path: Path) -> Path:
    folder = tmp_path / "runs"
    folder.mkdir()
    write_npz(folder / "ep_0.npz", "clean")
    write_npz(folder / "ep_1.npz", "clean")
    write_npz(folder / "ep_2.npz", "crash")
    write_csv(folder / "ep_3.csv", "stop")
    return folder


NO_TRACES = f"""\
{SPEC}: 3 properties, 8 cells
params: brake_limit = 0.4

properties
  bit  name                   weight  formula
  0    avoid_collisions       0.1     always (gap > 0)
  1    do_not_halt            0.6     always (speed > 0.05)
  2    do_not_abruptly_brake  0.5     always not (brake >= 0.4)

cells (bit i of the index is set iff property i holds; in the notation of SGDA reports property i is i+1)
  cell  weight  label                                                      notation
  0     0.18    ¬avoid_collisions ∧ ¬do_not_halt ∧ ¬do_not_abruptly_brake  ¬1∧¬2∧¬3
  1     0.02    avoid_collisions ∧ ¬do_not_halt ∧ ¬do_not_abruptly_brake   1∧¬2∧¬3
  2     0.27    ¬avoid_collisions ∧ do_not_halt ∧ ¬do_not_abruptly_brake   ¬1∧2∧¬3
  3     0.03    avoid_collisions ∧ do_not_halt ∧ ¬do_not_abruptly_brake    1∧2∧¬3
  4     0.18    ¬avoid_collisions ∧ ¬do_not_halt ∧ do_not_abruptly_brake   ¬1∧¬2∧3
  5     0.02    avoid_collisions ∧ ¬do_not_halt ∧ do_not_abruptly_brake    1∧¬2∧3
  6     0.27    ¬avoid_collisions ∧ do_not_halt ∧ do_not_abruptly_brake    ¬1∧2∧3
  7     0.03    avoid_collisions ∧ do_not_halt ∧ do_not_abruptly_brake     1∧2∧3
"""

WITH_TRACES = f"""\
{SPEC}: 3 properties, 8 cells
params: brake_limit = 0.4

properties
  bit  name                   weight  holds  formula
  0    avoid_collisions       0.1     3/4    always (gap > 0)
  1    do_not_halt            0.6     2/4    always (speed > 0.05)
  2    do_not_abruptly_brake  0.5     3/4    always not (brake >= 0.4)

cells (bit i of the index is set iff property i holds; in the notation of SGDA reports property i is i+1)
  cell  count  fraction  weight  target  status  label                                                      notation
  0     0      0.000     0.18    0.7     empty   ¬avoid_collisions ∧ ¬do_not_halt ∧ ¬do_not_abruptly_brake  ¬1∧¬2∧¬3
  1     1      0.250     0.02    0.1     ok      avoid_collisions ∧ ¬do_not_halt ∧ ¬do_not_abruptly_brake   1∧¬2∧¬3
  2     0      0.000     0.27    1.1     empty   ¬avoid_collisions ∧ do_not_halt ∧ ¬do_not_abruptly_brake   ¬1∧2∧¬3
  3     0      0.000     0.03    0.1     empty   avoid_collisions ∧ do_not_halt ∧ ¬do_not_abruptly_brake    1∧2∧¬3
  4     1      0.250     0.18    0.7     ok      ¬avoid_collisions ∧ ¬do_not_halt ∧ do_not_abruptly_brake   ¬1∧¬2∧3
  5     0      0.000     0.02    0.1     empty   avoid_collisions ∧ ¬do_not_halt ∧ do_not_abruptly_brake    1∧¬2∧3
  6     0      0.000     0.27    1.1     empty   ¬avoid_collisions ∧ do_not_halt ∧ do_not_abruptly_brake    ¬1∧2∧3
  7     2      0.500     0.03    0.1     ok      avoid_collisions ∧ do_not_halt ∧ do_not_abruptly_brake     1∧2∧3

4 traces (sampling period 0.05): 3 of 8 cells covered, 5 empty, 5 under target
target: max(weight x traces, --min-per-cell), the cell's weight-proportional share of the traces
status: under = fewer traces than target; short = fewer than --min-per-cell (exit status 1); empty = none
"""  # noqa: E501


def test_check_without_traces(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "check", SPEC) == (0, NO_TRACES, "")


def test_check_a_directory(capsys: pytest.CaptureFixture[str], episodes: Path) -> None:
    assert run(capsys, "check", SPEC, str(episodes)) == (0, WITH_TRACES, "")


def test_check_files_of_each_kind(capsys: pytest.CaptureFixture[str], episodes: Path, tmp_path: Path) -> None:
    # The same traces named one by one (NPZ and CSV), and as one NPZ batch file.
    files = sorted(str(p) for p in episodes.iterdir())
    assert run(capsys, "check", SPEC, *files) == (0, WITH_TRACES, "")
    names = ["clean", "clean", "crash", "stop"]
    columns = {key: np.array([EPISODES[n][j] for n in names])
               for j, key in enumerate(("gap", "speed", "brake"))}
    np.savez(tmp_path / "batch.npz", **columns, time=np.tile(np.arange(4) * 0.05, (4, 1)),
             lengths=np.array([4, 4, 4, 4]))
    assert run(capsys, "check", SPEC, str(tmp_path / "batch.npz")) == (0, WITH_TRACES, "")


def test_check_one_csv_and_one_npz(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, _ = run(capsys, "check", SPEC, str(write_csv(tmp_path / "a.csv", "stop")))
    assert status == 0 and "  1     1      1.000     0.02    0.0     ok" in out
    status, out, _ = run(capsys, "check", SPEC, str(write_npz(tmp_path / "b.npz", "crash")))
    assert status == 0 and "  4     1      1.000     0.18    0.2     ok" in out


def test_min_per_cell(capsys: pytest.CaptureFixture[str], episodes: Path) -> None:
    status, out, err = run(capsys, "check", SPEC, str(episodes), "--min-per-cell", "1")
    assert status == 1 and err == ""
    assert out.endswith("FAILED: 5 of 8 cells hold fewer than 1 trace (--min-per-cell 1)\n")
    assert "  0     0      0.000     0.18    1.0     empty" in out
    # A floor every cell meets passes; so does a partition of one property with both cells covered.
    status, out, _ = run(capsys, "check", SPEC, str(episodes), "--min-per-cell", "0")
    assert status == 0 and out.endswith("ok: every cell holds at least 0 traces (--min-per-cell 0)\n")
    status, _, err = run(capsys, "check", SPEC, "--min-per-cell", "1")
    assert status == 2 and "--min-per-cell needs TRACES to count" in err


def test_min_per_cell_met(capsys: pytest.CaptureFixture[str], episodes: Path, tmp_path: Path) -> None:
    one = tmp_path / "one.spec"
    one.write_text("signal gap: float\nproperty safe weight 0.25: always (gap > 0)\n")
    status, out, _ = run(capsys, "check", str(one), str(episodes), "--min-per-cell", "1")
    assert status == 0
    assert "  0     1      0.250     0.75    3.0     under   ¬safe" in out
    assert out.endswith("ok: every cell holds at least 1 trace (--min-per-cell 1)\n")
    status, _, _ = run(capsys, "check", str(one), str(episodes), "--min-per-cell", "2")
    assert status == 1


def test_set_overrides_a_param(capsys: pytest.CaptureFixture[str], episodes: Path) -> None:
    status, out, _ = run(capsys, "check", SPEC, str(episodes), "--set", "brake_limit=0.95")
    assert status == 0
    assert "params: brake_limit = 0.95" in out
    assert "  2    do_not_abruptly_brake  0.5     4/4    always not (brake >= 0.95)" in out
    assert "  5     1      0.250" in out  # the stopping episode no longer brakes abruptly


def test_set_errors(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = run(capsys, "check", SPEC, "--set", "brake_limt=0.5")
    assert (status, out) == (2, "")
    assert err == (f"{SPEC}: unknown param 'brake_limt' in the overrides\n"
                   "  hint: did you mean 'brake_limit'? (the params are brake_limit)\n")
    for bad, message in (("brake_limit", "expected NAME=VALUE, got 'brake_limit'"),
                         ("brake_limit=fast", "'brake_limit=fast': 'fast' is not a number"),
                         ("brake_limit=nan", "'brake_limit=nan': the value must be finite")):
        status, out, err = run(capsys, "check", SPEC, "--set", bad)
        assert status == 2 and out == "" and err.endswith(f"error: argument --set: {message}\n")


def test_json(capsys: pytest.CaptureFixture[str], episodes: Path) -> None:
    status, out, _ = run(capsys, "check", SPEC, str(episodes), "--json", "--min-per-cell", "1")
    assert status == 1
    report = json.loads(out)
    assert report["spec"] == SPEC and report["params"] == {"brake_limit": 0.4}
    assert [p["name"] for p in report["properties"]] == ["avoid_collisions", "do_not_halt",
                                                         "do_not_abruptly_brake"]
    assert [p["satisfied"] for p in report["properties"]] == [3, 2, 3]
    assert report["partition_size"] == 8 and report["cells_listed"] == "all"
    assert [c["count"] for c in report["cells"]] == [0, 1, 0, 0, 1, 0, 0, 2]
    assert report["cells"][7] == {
        "index": 7, "label": "avoid_collisions ∧ do_not_halt ∧ do_not_abruptly_brake", "notation": "1∧2∧3",
        "weight": pytest.approx(0.03),
        "formula": "(always (gap > 0)) and (always (speed > 0.05)) and (always not (brake >= 0.4))",
        "count": 2, "fraction": 0.5, "target": 1.0, "status": "ok", "empty": False, "under": False,
        "short": False}
    assert report["traces"] == {"count": 4, "paths": [str(episodes)], "periods": [0.05],
                                "sampling": None}
    assert report["coverage"] == {"min_per_cell": 1, "covered": 3, "empty": 5, "under": 5, "short": 5,
                                  "ok": False}
    status, out, _ = run(capsys, "check", SPEC, "--json")
    report = json.loads(out)
    assert status == 0 and report["traces"] is None and report["coverage"] is None
    assert set(report["cells"][0]) == {"index", "label", "notation", "weight", "formula"}
    assert [c["notation"] for c in report["cells"]][:2] == ["¬1∧¬2∧¬3", "1∧¬2∧¬3"]


def test_large_partitions_list_only_cells_with_traces(capsys: pytest.CaptureFixture[str],
                                                      episodes: Path, tmp_path: Path) -> None:
    big = tmp_path / "big.spec"
    big.write_text("signal gap: float\n" + "".join(f"property p{i}: always (gap > {i / 10})\n"
                                                    for i in range(11)))
    status, out, _ = run(capsys, "check", str(big))
    assert status == 0 and "  2048 cells: too many to list (more than 1024)\n" in out
    status, out, _ = run(capsys, "check", str(big), str(episodes), "--json")
    report = json.loads(out)
    assert report["cells_listed"] == "nonempty" and report["partition_size"] == 2048
    assert [(c["index"], c["count"]) for c in report["cells"]] == [(0, 1), (2**10 - 1, 2), (2**11 - 1, 1)]
    status, out, _ = run(capsys, "check", str(big), str(episodes))
    assert "  (2045 empty cells not listed)\n" in out


def test_bad_inputs_exit_2_with_the_error_and_no_traceback(capsys: pytest.CaptureFixture[str],
                                                           tmp_path: Path) -> None:
    bad_spec = tmp_path / "bad.spec"
    bad_spec.write_text("signal speed: float\nproperty p: always (sped > 3)\n")
    nan_csv = tmp_path / "nan.csv"
    nan_csv.write_text("gap,speed,brake\n1,1,0\n1,nan,0\n")
    cases = {
        ("check", str(bad_spec)): f"{bad_spec}:2:21: unknown name 'sped'",
        ("check", str(tmp_path / "missing.spec")): f"sgda-spec: {tmp_path / 'missing.spec'}: No such file",
        ("check", SPEC, str(tmp_path / "missing.npz")):
            f"{tmp_path / 'missing.npz'}: no such file or directory",
        ("check", SPEC, str(nan_csv)): f"{nan_csv}: signal 'speed': sample 1: NaN value",
        ("check", SPEC, str(bad_spec)): f"{bad_spec}: not a trace file",
        ("check",): "error: the following arguments are required: SPEC",
        ("frobnicate",): "invalid choice: 'frobnicate'",
    }
    for argv, message in cases.items():
        status, out, err = run(capsys, *argv)
        assert (status, out) == (2, ""), argv
        assert message in err, (argv, err)
        assert "Traceback" not in err


def test_period_gives_untimed_traces_the_period_their_bounds_need(capsys: pytest.CaptureFixture[str],
                                                                    tmp_path: Path) -> None:
    spec = tmp_path / "halts.spec"
    spec.write_text("signal speed: float\nproperty halts_soon: eventually[0, 0.3] (speed < 0.05)\n")
    untimed = tmp_path / "untimed.csv"  # halts at sample 5: 0.25 s at 20 Hz, within 0.3 s
    untimed.write_text("speed\n" + "\n".join(["1"] * 5 + ["0"]) + "\n")
    status, out, err = run(capsys, "check", str(spec), str(untimed))
    assert (status, out) == (2, "") and "interval bound 0.3 is not a multiple of the sampling period 1" in err
    assert err.rstrip().endswith(f"{untimed} is sampled every 1 (traces without a time column count one "
                                 "time unit per sample: read them with read_traces(..., period=P), or check "
                                 "--period P)")
    status, out, _ = run(capsys, "check", str(spec), str(untimed), "--period", "0.05", "--json")
    report = json.loads(out)
    assert status == 0 and report["traces"]["periods"] == [0.05]
    assert [p["satisfied"] for p in report["properties"]] == [1]
    status, out, _ = run(capsys, "check", str(spec), str(untimed), "--period", "0.1", "--json")
    assert [p["satisfied"] for p in json.loads(out)["properties"]] == [0]  # 0.5 s: too late
    for bad, message in [("0", "the sampling period must be a positive number up to 1e+09, got 0.0"),
                         ("x", "expected a number such as 0.05, got 'x'")]:
        status, out, err = run(capsys, "check", str(spec), str(untimed), "--period", bad)
        assert (status, out) == (2, "") and err.endswith(f"error: argument --period: {message}\n")


RTAMT_REQUEST_GRANT = ("input float req\ninput float gnt\n"
                       "out = (req>=3) implies (eventually[0:5](gnt>=3))\n")


def test_time_tolerance_takes_rtamts_jittered_examples(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path) -> None:
    spec = tmp_path / "request_grant.stl"
    spec.write_text(RTAMT_REQUEST_GRANT)
    jittered = tmp_path / "time_units_3.csv"  # rtamt's examples/documentation/time_units_3.py
    jittered.write_text("time,req,gnt\n0,0.1,0.3\n1.02,0.45,0.12\n2.14,0.78,0.18\n")
    status, out, err = run(capsys, "check", str(spec), str(jittered))
    assert (status, out) == (2, "")
    assert err == (f"{jittered}: signal 'time': sample 1: non-uniform time: step 1.02 before this sample, "
                   "but the typical step is 1.07\n  hint: monitors need uniform sampling: accept samples "
                   "within a tolerance of their grid times with time_tolerance= (check --time-tolerance), "
                   "e.g. 0.1 for 10% of a period, or resample the trace or drop the time column\n")
    status, out, _ = run(capsys, "check", str(spec), str(jittered), "--time-tolerance", "0.1")
    assert status == 0
    assert ("1 trace (sampling period 1): 1 of 2 cells covered, 1 empty, 1 under target\n"
            "time tolerance 10% of the period: 3 samples in 1 trace off their grid times by more than 1% (at "
            "most 7.0%), 1 step outside the period +- 10% (rtamt's sampling violations)\n") in out
    status, out, _ = run(capsys, "check", str(spec), str(jittered), "--time-tolerance", "0.2", "--json")
    sampling = json.loads(out)["traces"]["sampling"]
    assert status == 0 and sampling == {"time_tolerance": 0.2, "jittered_samples": 3, "jittered_traces": 1,
                                        "largest_deviation": pytest.approx(0.07), "sampling_violations": 0}
    # At 5% the samples fit a period of 1.1, not 1 (which the spec's bound then refuses); on rtamt's
    # grid of 1 s, given as the period, one sample is out of tolerance.
    status, out, err = run(capsys, "check", str(spec), str(jittered), "--time-tolerance", "0.05")
    assert (status, out) == (2, "") and "is sampled every 1.1\n" in err
    status, out, err = run(capsys, "check", str(spec), str(jittered), "--time-tolerance", "0.05",
                           "--period", "1")
    assert (status, out) == (2, "")
    assert err.startswith(f"{jittered}: signal 'time': sample 2: time 2.14 is 0.12 from its grid time 2.02, "
                          "12.0% of the period 1 (the period given), beyond the time tolerance of 5.0%; 1 of "
                          "its 3 samples is out of tolerance\n")
    for bad in ("0.5", "-0.1", "ten", "nan"):
        status, out, err = run(capsys, "check", str(spec), str(jittered), "--time-tolerance", bad)
        assert (status, out) == (2, "") and err.endswith(
            "error: argument --time-tolerance: expected a fraction of the period, at least 0 and below 0.5 "
            f"(e.g. 0.1), got {bad!r}\n")


def test_a_specs_signal_sources_need_no_signal_flags(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path) -> None:
    spec = tmp_path / "sourced.spec"
    spec.write_text("signal speed: float from observations[1]\nsignal gap: float from infos.gap\n"
                    "property moving: always (speed > 0.05)\nproperty clear: always (gap > 0)\n")
    recorded = tmp_path / "recorded.npz"  # observations and a nested info, as a recorder writes them
    np.savez(recorded, time=np.arange(4) * 0.05, infos=np.array([1.0, 1.0, 0.5, -0.1]),
             observations=np.array([[0, 1.0], [0, 0.5], [0, 0.2], [0, 0.1]]))
    status, out, err = run(capsys, "check", str(spec), str(recorded))
    assert (status, out) == (2, "")  # NPZ files hold no mappings: the spec's infos.gap cannot be there
    assert err == (f"{recorded}: signal 'gap': infos is an array, not a mapping: cannot take key 'gap' "
                   "(source 'infos.gap')\n")
    status, out, _ = run(capsys, "check", str(spec), str(recorded), "--signal", "gap=infos", "--json")
    assert status == 0 and [p["satisfied"] for p in json.loads(out)["properties"]] == [1, 0]
    by_name = tmp_path / "signals.csv"  # a file of the signals by name needs no source
    by_name.write_text("time,speed,gap\n0,1,1\n0.05,0,1\n")
    status, out, _ = run(capsys, "check", str(spec), str(by_name), "--json")
    assert status == 0 and [p["satisfied"] for p in json.loads(out)["properties"]] == [0, 1]


def test_spec_errors_render_with_caret_and_hint(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad_spec = tmp_path / "demo.spec"
    bad_spec.write_text("signal speed: float\nproperty p: always (sped > 3)\n")
    status, _, err = run(capsys, "check", str(bad_spec))
    assert status == 2
    assert err.startswith(f"{bad_spec}:2:21: unknown name 'sped'\n"
                          "    property p: always (sped > 3)\n"
                          "                        ^^^^\n")
    assert "hint: did you mean 'speed'?" in err


def test_internal_errors_ask_for_a_report(capsys: pytest.CaptureFixture[str],
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(cli, "load_spec", broken)
    monkeypatch.delenv("SGDA_SPEC_DEBUG", raising=False)
    status, out, err = run(capsys, "check", SPEC)
    assert (status, out) == (3, "")
    # The traceback first (where the bug is), then one line asking for a report.
    assert err.startswith("Traceback (most recent call last):\n") and "in broken\n" in err
    assert err.endswith("sgda-spec: internal error: RuntimeError: boom\n"
                        "  please report this with the command line and its input files\n")
    monkeypatch.setenv("SGDA_SPEC_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        cli.main(["check", SPEC])


def test_version_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(capsys, "--version")
    assert status == 0 and out.startswith("sgda-spec ")
    status, out, _ = run(capsys, "--help")
    assert status == 0 and "check" in out and "exit status: 0 ok" in out
    status, out, _ = run(capsys, "check", "--help")
    assert status == 0 and "--min-per-cell N" in out and "target: max(weight x traces" in out
    flat = " ".join(out.split())
    assert "--time-tolerance REL accept time columns whose samples lie within REL of a period" in flat
    assert "must be uniform (steps within 1% of each other)" in flat
    assert "overrides the source the spec gives it (signal x: float from observations[6])" in flat


# --- plugins --------------------------------------------------------------------------------------


PLUGIN = '''
import argparse

def configure(parser: argparse.ArgumentParser):
    parser.add_argument("--name", default="world")
    def run(args: argparse.Namespace) -> int:
        print(f"hello {args.name}")
        return 4
    return run

def configure_not_callable(parser):
    return 42

def configure_own(parser: argparse.ArgumentParser):
    from sgda_spec.cli import OwnParser

    parser.description = "Echo its arguments. It parses them itself."
    return OwnParser(lambda argv: print(" ".join(argv)) or 5)
'''


@pytest.fixture()
def plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "hello_plugin.py").write_text(textwrap.dedent(PLUGIN))
    (tmp_path / "crashing_plugin.py").write_text("raise ImportError('No module named pymunk')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = [
        importlib.metadata.EntryPoint("hello", "hello_plugin:configure", cli.PLUGIN_GROUP),
        importlib.metadata.EntryPoint("crash", "crashing_plugin:configure", cli.PLUGIN_GROUP),
        importlib.metadata.EntryPoint("missing", "no_such_module:configure", cli.PLUGIN_GROUP),
        # This package's own commands are registered in code, and win over an entry point's.
        importlib.metadata.EntryPoint("simulate", "no_such_module:configure", cli.PLUGIN_GROUP),
        importlib.metadata.EntryPoint("odd", "hello_plugin:configure_not_callable", cli.PLUGIN_GROUP),
        importlib.metadata.EntryPoint("echo", "hello_plugin:configure_own", cli.PLUGIN_GROUP),
        importlib.metadata.EntryPoint("check", "hello_plugin:configure", cli.PLUGIN_GROUP),
    ]

    def entry_points(*, group: str) -> list[importlib.metadata.EntryPoint]:
        return entries if group == cli.PLUGIN_GROUP else []

    monkeypatch.setattr(cli.importlib.metadata, "entry_points", entry_points)


@pytest.mark.usefixtures("plugins")
def test_plugin_subcommands_run_with_their_own_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "hello", "--name", "you") == (4, "hello you\n", "")
    status, out, _ = run(capsys, "hello", "--help")
    assert status == 0 and out.startswith("usage: sgda-spec hello [-h] [--name NAME]")
    status, _, err = run(capsys, "hello", "--bogus")
    assert status == 2 and "unrecognized arguments: --bogus" in err


@pytest.mark.usefixtures("plugins")
def test_a_plugin_that_parses_its_own_arguments_gets_them_all(capsys: pytest.CaptureFixture[str]) -> None:
    # As `experiment` does: its options depend on its --problem, so sgda-spec's parser sees none of them.
    assert run(capsys, "echo", "--help", "--bogus", "x") == (5, "--help --bogus x\n", "")
    status, out, _ = run(capsys, "--help")
    assert status == 0 and "Echo its arguments" in out and "It parses" not in out


@pytest.mark.usefixtures("plugins")
def test_broken_plugins_break_only_their_own_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "check", SPEC) == (0, NO_TRACES, "")  # 'check' is never taken over
    status, out, _ = run(capsys, "--help")
    # --help names the broken plugin instead of describing it, and keeps working.
    words = " ".join(out.split())  # argparse wraps the summaries
    assert status == 0 and "(cannot be loaded from crashing_plugin:configure: ImportError)" in words
    assert "simulate Simulate episodes of an expert driver" in words
    for name, message in (("crash", "ImportError: No module named pymunk"),
                          ("missing", "ModuleNotFoundError: No module named 'no_such_module'"),
                          ("odd", "TypeError: configure() returned 42, not a function to run")):
        status, out, err = run(capsys, name)
        assert (status, out) == (2, "")
        assert err.startswith(f"sgda-spec {name}: this command could not be loaded from ")
        assert message in err and "Traceback" not in err


def test_console_entry_runs_as_a_module(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-m", "sgda_spec.cli", "check", SPEC, "--json"],
                            capture_output=True, text=True, cwd=tmp_path, env=env, check=False)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["partition_size"] == 8


def test_help_lists_the_installed_commands_without_importing_their_work(tmp_path: Path) -> None:
    # --help calls every command's configure for its summary: those of experiment and report import
    # neither torch nor optuna (they did: 2 s for a listing), the modules that run them do.
    probe = ("import sys\nfrom sgda_spec.cli import main\nmain(['--help'])\n"
             "print(sorted(m for m in ('torch', 'optuna', 'matplotlib') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path,
                            check=False)
    assert result.returncode == 0, result.stderr
    *listing, loaded = result.stdout.strip().splitlines()
    assert loaded == "[]"
    assert "experiment" in "\n".join(listing) and "Merge the results" in "\n".join(listing)


def test_a_command_that_parses_its_own_arguments_runs_under_python_m(tmp_path: Path) -> None:
    # `python -m sgda_spec.cli` makes this file __main__ too; experiment's OwnParser is sgda_spec.cli's.
    command = [sys.executable, "-m", "sgda_spec.cli", "experiment", "--problem", "toy", "--list"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, check=False)
    assert result.returncode == 0, result.stderr
    assert "  toy " in result.stdout and "  sgda " in result.stdout


# Runs sgda_spec.cli.main from the checkout as if sgda-spec were not installed: -I keeps PYTHONPATH and
# the user's site out, the checkout goes first on the path, and the installed distribution's metadata
# (its entry points: an editable install's included) is hidden from importlib.metadata.
UNINSTALLED = """
import importlib.metadata as metadata, sys
sys.path.insert(0, sys.argv[1])
found = metadata.entry_points
def entry_points(**select):
    return metadata.EntryPoints(e for e in found(**select) if e.dist is None or e.dist.name != "sgda-spec")
metadata.entry_points = entry_points
from sgda_spec.cli import main
sys.exit(main(sys.argv[2:]))
"""


def test_a_checkout_without_installation_has_every_command_and_problem(tmp_path: Path) -> None:
    def run_uninstalled(*argv: str) -> str:
        result = subprocess.run([sys.executable, "-I", "-c", UNINSTALLED, str(ROOT), *argv],
                                capture_output=True, text=True, cwd=tmp_path, check=False)
        assert result.returncode == 0, result.stderr
        return result.stdout

    listing = run_uninstalled("--help")
    commands = [line.split()[0] for line in listing.splitlines() if line[:4] == "    " and line[4] != " "]
    assert commands == ["check", "experiment", "simulate", "render", "import-rtamt", "report",
                        "export-minari"]  # fmt: skip
    assert "cannot be loaded" not in listing
    problems = run_uninstalled("experiment", "--list")
    assert "\n  intersection " in problems and "\n  toy " in problems
