"""``sgda-spec report``: runs of one experiment (other seeds, other methods on the same seeds) merge into
the results one run over all of them gives; results of different experiments, seeds that disagree, and
damaged files are refused with one line naming the file (exit 2). Also: the per-episode outcomes and
the statistics of a run's results.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sgda_spec.cli import main
from sgda_spec.sgda import CallbackReporter, Results, store, toy
from sgda_spec.sgda.learner import BCConfig
from sgda_spec.sgda.loop import ExperimentConfig
from sgda_spec.sgda.runner import run_experiment

TINY = ExperimentConfig(
    seeds=(0,), initial_episodes=12, rounds=1, samples=4, selected=2, test_episodes=24,
    test_min_per_cell=2, test_max_draws=72, test_chunk=24,
    learner=BCConfig(hidden=(16,), epochs=2, batch_size=64),
)  # fmt: skip


def _run(root: Path, methods: tuple[str, ...], seeds: tuple[int, ...]) -> Path:
    config = ExperimentConfig(**{**TINY.__dict__, "methods": methods, "seeds": seeds})
    run_experiment(toy.problem(), config, root, workers=0, reporter=CallbackReporter(lambda _: None))
    return root


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("merge")
    return {
        "a": _run(base / "a", ("sgda", "uniform"), (0, 1)),
        "b": _run(base / "b", ("sgda", "ind-props"), (1, 2)),
        "whole": _run(base / "whole", ("sgda", "uniform", "ind-props"), (0, 1, 2)),
    }


def _results(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def report(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(["report", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_runs_merge_into_what_one_run_over_all_of_them_gives(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, _ = report(
        [str(runs["a"]), str(runs["b"] / "report" / "results.json"), "--out", str(tmp_path)], capsys
    )
    assert status == 0 and "report:" in out
    merged = Results.from_json(store.read_json(tmp_path / "results.json"))  # written with its checksum
    whole = Results.from_json(store.read_json(runs["whole"] / "report" / "results.json"))
    assert merged.config.seeds == (0, 1, 2) and merged.config.methods == ("sgda", "uniform", "ind-props")
    for learner in ("initial", "sgda"):  # every seed in the inputs: exactly the whole run's
        assert merged.methods[learner] == whole.methods[learner]
        assert merged.episodes and whole.episodes
        assert merged.episodes.learner_cells[learner] == whole.episodes.learner_cells[learner]
        assert merged.compositions[learner] == whole.compositions[learner] and merged.compositions[learner]
    assert list(merged.methods["uniform"].seeds) == ["0", "1"]
    assert list(merged.methods["ind-props"].seeds) == ["1", "2"]
    assert merged.methods["uniform"].seeds == {s: whole.methods["uniform"].seeds[s] for s in ("0", "1")}
    # SGDA against Uniform pairs seeds 0 and 1, against Ind. Props seeds 1 and 2.
    assert merged.statistics and whole.statistics
    assert merged.statistics.comparisons["uniform"]["outcome_matching"].seeds == [0, 1]
    assert merged.statistics.comparisons["ind-props"]["rare_macro"].seeds == [1, 2]
    assert merged.statistics.comparisons["initial"] == whole.statistics.comparisons["initial"]
    assert merged.sources == [
        str(runs["a"] / "report" / "results.json"),
        str(runs["b"] / "report" / "results.json"),
    ]
    text = (tmp_path / "report.md").read_text()
    assert (
        "Merged from:" in text and "Not every learner has every seed: Uniform: 0, 1; Ind. Props: 1, 2" in text
    )
    # Without --out, report.md goes to stdout.
    status, out, _ = report([str(runs["a"]), str(runs["b"])], capsys)
    assert status == 0 and out == text


def test_a_runs_results_hold_every_episode_and_their_statistics(runs: dict[str, Path]) -> None:
    results = Results.from_json(store.read_json(runs["whole"] / "report" / "results.json"))
    episodes, statistics = results.episodes, results.statistics
    assert episodes is not None and statistics is not None
    assert len(episodes.expert_cells) == results.test_set.episodes
    for learner, entry in results.methods.items():
        for seed, row in entry.seeds.items():
            matches = episodes.matches(learner, [seed])[0]
            assert matches.mean() == pytest.approx(row.outcome_matching)  # the bits are the metric's
    comparison = statistics.comparisons["uniform"]["outcome_matching"]
    assert comparison.bootstrap_interval is not None and comparison.t_interval is not None
    assert comparison.bootstrap_interval[0] <= (comparison.mean or 0) <= comparison.bootstrap_interval[1]
    confusion = np.zeros_like(np.array(results.methods["sgda"].confusion))
    for seed in results.methods["sgda"].seeds:
        np.add.at(confusion, (episodes.cells_of("sgda", seed), episodes.expert_cells), 1)
    assert confusion.tolist() == results.methods["sgda"].confusion


def _altered(source: Path, target: Path, change: Any) -> Path:
    data = _results(source / "report" / "results.json")
    change(data)
    store.write_json(target, data)
    return target


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["config"]["learner"].update(epochs=3),
         "the config differs (config.learner.epochs: 2 there, 3 here)"),
        (lambda d: d["problem"].update(spec_sha256="0" * 16), "the spec differs (problem.spec_sha256"),
        (lambda d: d["test_set"].update(draws=73),
         "the test set differs (test set.draws: 72 there, 73 here)"),
        (lambda d: d["methods"]["sgda"]["seeds"]["1"].update(outcome_matching=0.01),
         "seed 1 of SGDA differs from the same seed in"),
        # the real difference first: another problem before its spec, configuration or test set (which
        # differ too), another spec before the test set it drew differently
        (lambda d: (d["problem"].update(environment="pendulum", spec_sha256="0" * 16),
                    d["test_set"].update(draws=73), d["config"].update(initial_episodes=13)),
         'not the same experiment as ' + '{a}: the problem differs (problem.environment: "car-following" '
         'there, "pendulum" here)'),
        (lambda d: (d["problem"].update(spec_sha256="0" * 16), d["test_set"].update(draws=73)),
         "the spec differs (problem.spec_sha256: "),
        (lambda d: (d["cells"][0].update(weight=0.5), d["test_set"].update(draws=73)),
         "the spec differs (cells: "),
    ],
)  # fmt: skip
def test_different_experiments_and_disagreeing_seeds_are_refused(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], change: Any, message: str
) -> None:
    other = _altered(runs["b"], tmp_path / "other.json", change)
    status, out, err = report([str(runs["a"]), str(other), "--out", str(tmp_path / "out")], capsys)
    assert status == 2 and out == ""
    (line,) = err.strip().splitlines()
    first = runs["a"] / "report" / "results.json"
    assert line.startswith(f"sgda-spec report: error: {other}: ") and message.format(a=first) in line
    assert not (tmp_path / "out").exists()


def test_a_code_change_merges_only_when_allowed_and_the_test_episodes_agree(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def new_spec_hash(d: dict[str, Any]) -> None:
        d["problem"].update(spec_sha256="0" * 16)

    changed = _altered(runs["b"], tmp_path / "changed.json", new_spec_hash)
    status, _, err = report([str(runs["a"]), str(changed)], capsys)
    assert status == 2 and "problem.spec_sha256" in err
    out = tmp_path / "o"
    status, _, err = report([str(runs["a"]), str(changed), "--allow-code-change", "--out", str(out)], capsys)
    assert status == 0, err
    merged = Results.from_json(store.read_json(out / "results.json"))
    (change,) = merged.changed_since
    assert change.startswith("spec_sha256 (") and f"0000000000000000 in {changed}" in change
    assert "changed since the run: spec_sha256" in (out / "report.md").read_text()

    def other_expert_cell(d: dict[str, Any]) -> None:
        d["problem"].update(spec_sha256="0" * 16)
        d["episodes"]["expert_cells"][0] += 1

    other = _altered(runs["b"], tmp_path / "other.json", other_expert_cell)
    status, _, err = report([str(runs["a"]), str(other), "--allow-code-change"], capsys)
    assert status == 2 and "test episodes differs" in err
    # what made them differ is named with them: the code change
    cause = f'after a code change (problem.spec_sha256: "{runs_spec_hash(runs)}" there, "{"0" * 16}" here)'
    assert err.strip().endswith(cause)


def runs_spec_hash(runs: dict[str, Path]) -> str:
    return str(_results(runs["a"] / "report" / "results.json")["problem"]["spec_sha256"])


def test_damaged_or_missing_files_are_one_line_naming_them(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "results.json"
    copy.write_bytes(
        (runs["b"] / "report" / "results.json").read_bytes().replace(b'"draws": 72', b'"draws": 71')
    )
    (tmp_path / "results.json.sha256").write_bytes(
        (runs["b"] / "report" / "results.json.sha256").read_bytes()
    )
    unsummed = tmp_path / "bare.json"
    unsummed.write_bytes((runs["b"] / "report" / "results.json").read_bytes())
    for path, message in (
        (copy, f"{copy}: damaged: "),
        (unsummed, f"{unsummed}: damaged: no checksum was written with it"),
        (tmp_path / "none", f"{tmp_path / 'none'}: no such file"),
        (tmp_path, f"{tmp_path / 'results.json'}: damaged"),  # a directory holding a results.json
    ):
        status, _, err = report([str(runs["a"]), str(path)], capsys)
        (line,) = err.strip().splitlines()
        assert status == 2 and line.startswith("sgda-spec report: error: ") and message in line, line


def test_results_without_episodes_merge_seeds_apart_and_refuse_overlaps(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def strip(d: dict[str, Any]) -> None:
        d.pop("episodes")
        d.pop("statistics")

    old_a = _altered(runs["a"], tmp_path / "a.json", strip)
    old_b = _altered(runs["b"], tmp_path / "b.json", strip)
    status, _, err = report([str(old_a), str(old_b)], capsys)
    assert status == 2 and "without every episode's outcome" in err and str(old_b) in err

    def seed_2_only(d: dict[str, Any]) -> None:
        strip(d)
        for entry in d["methods"].values():
            for field in ("seeds", "training_composition", "expert_queries"):
                entry[field].pop("1")

    disjoint = _altered(runs["b"], tmp_path / "c.json", seed_2_only)
    status, out, _ = report([str(old_a), str(disjoint)], capsys)
    assert status == 0 and "These results hold no per-episode outcomes" in out

    def inconsistent(d: dict[str, Any]) -> None:  # seed 1 gone from the seeds, not from the queries
        strip(d)
        for entry in d["methods"].values():
            entry["seeds"].pop("1")

    odd = _altered(runs["b"], tmp_path / "d.json", inconsistent)
    status, _, err = report([str(old_a), str(odd)], capsys)
    assert status == 2 and "is keyed by seed in one input only" in err and str(odd) in err


ANOTHER_MACHINE = {"cpu_vendor": "AnotherVendor", "cpu_model": "another CPU", "mkl_branch": "COMPATIBLE"}


def _on_another_machine(scale: float, field: str = "dtw_mean") -> Any:
    """The change of results of the same seeds computed on a machine of another CPU (unlike any real
    one, so that it differs from this one): its fingerprints, and the initial learner's ``field`` of seed 1
    (the seed both runs have) scaled by ``scale``."""

    def change(d: dict[str, Any]) -> None:
        d["fingerprints"] = [f | ANOTHER_MACHINE for f in d["fingerprints"]]
        d["methods"]["initial"]["seeds"]["1"][field] *= scale

    return change


def test_low_bits_of_another_machine_merge_with_both_fingerprints_recorded(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Before: refused as "differs from the same seed", with no word of the machines.
    other = _altered(runs["b"], tmp_path / "other.json", _on_another_machine(1 + 3.4e-7))
    out = tmp_path / "out"
    status, _, err = report([str(runs["a"]), str(other), "--out", str(out)], capsys)
    assert status == 0, err
    merged = Results.from_json(store.read_json(out / "results.json"))
    intel = _results(runs["a"] / "report" / "results.json")
    assert merged.fingerprints == [*intel["fingerprints"], *_results(other)["fingerprints"]]
    assert merged.fingerprints[0] != merged.fingerprints[1]
    # The first input's numbers are kept, and the report says what differed and where.
    assert merged.methods["initial"].seeds["1"].to_json() == intel["methods"]["initial"]["seeds"]["1"]
    (line,) = merged.low_bit_differences
    assert line.startswith("Initial (no aggregation) seed 1: 1 trained values differ by at most 3.4e-07")
    assert "fingerprints differ in cpu_model, cpu_vendor, mkl_branch;" in line
    assert line in (out / "report.md").read_text()


@pytest.mark.parametrize(
    ("change", "shown"),
    [
        (_on_another_machine(1 + 1e-4), "dtw_mean: {old!r} there, {new!r} here (relative difference 1.0e-04"),
        (_on_another_machine(1 + 1e-9, "outcome_matching"), "outcome_matching: {old!r} there, {new!r} here)"),
    ],
)  # fmt: skip
def test_a_real_difference_between_machines_is_refused_naming_seed_field_values_and_fingerprints(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], change: Any, shown: str
) -> None:
    other = _altered(runs["b"], tmp_path / "other.json", change)
    status, _, err = report([str(runs["a"]), str(other)], capsys)
    assert status == 2
    (line,) = err.strip().splitlines()
    field = shown.split(":")[0]
    old = _results(runs["a"] / "report" / "results.json")["methods"]["initial"]["seeds"]["1"][field]
    new = _results(other)["methods"]["initial"]["seeds"]["1"][field]
    assert line.startswith(
        f"sgda-spec report: error: {other}: seed 1 of Initial (no aggregation) differs from the same seed in "
        f"{runs['a'] / 'report' / 'results.json'} ("
    )
    assert shown.format(old=old, new=new) in line
    assert "the fingerprints differ in cpu_model, cpu_vendor, mkl_branch, and results of other" in line


def test_low_bits_on_machines_of_one_fingerprint_are_a_real_difference(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def low_bits_here(d: dict[str, Any]) -> None:
        d["methods"]["initial"]["seeds"]["1"]["l1"] *= 1 + 1e-9

    other = _altered(runs["b"], tmp_path / "same.json", low_bits_here)
    status, _, err = report([str(runs["a"]), str(other)], capsys)
    assert status == 2 and "seed 1 of Initial (no aggregation) differs from the same seed in" in err
    assert "l1: " in err and "the fingerprints are the same, so the same seed must give the same bits" in err


def test_across_machines_merges_drifted_seeds_keeping_the_first_and_listing_them(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Paper-size trainings on other MKL code paths differ beyond the low bits: refused by default (see
    # above), merged with --across-machines as other samples, the first input's numbers kept.
    def drifted(d: dict[str, Any]) -> None:
        _on_another_machine(1 + 1e-2)(d)
        d["methods"]["initial"]["seeds"]["1"]["outcome_matching"] += 0.01

    other = _altered(runs["b"], tmp_path / "other.json", drifted)
    out = tmp_path / "out"
    status, _, err = report([str(runs["a"]), str(other), "--across-machines", "--out", str(out)], capsys)
    assert status == 0, err
    merged = Results.from_json(store.read_json(out / "results.json"))
    intel = _results(runs["a"] / "report" / "results.json")
    assert merged.methods["initial"].seeds["1"].to_json() == intel["methods"]["initial"]["seeds"]["1"]
    assert sorted(merged.methods["ind-props"].seeds) == ["1", "2"]  # what the other machine added
    (line,) = merged.machine_drift
    assert line.startswith("Initial (no aggregation) seed 1: 2 values differ beyond the low bits between")
    assert "differ in cpu_model, cpu_vendor, mkl_branch; the first one's numbers are kept" in line
    assert line in (out / "report.md").read_text() and merged.low_bit_differences == []
    # Merged again (the docs merge each setting's files; a report of one results file), the record
    # of the other machine's seeds stays, once.
    again = tmp_path / "again"
    status, _, err = report([str(out / "results.json"), "--out", str(again)], capsys)
    assert status == 0, err
    assert Results.from_json(store.read_json(again / "results.json")).machine_drift == [line]
    assert line in (again / "report.md").read_text()
    # On machines of one fingerprint a difference is still refused, whatever the flag.
    def changed(d: dict[str, Any]) -> None:
        d["methods"]["initial"]["seeds"]["1"]["l1"] = 9.0

    same = _altered(runs["b"], tmp_path / "same.json", changed)
    status, _, err = report([str(runs["a"]), str(same), "--across-machines"], capsys)
    assert status == 2 and "the fingerprints are the same" in err


def test_a_run_directory_whose_report_is_a_link_is_refused_naming_it(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Before: report/ was followed to wherever it pointed (the run itself refuses any link below it).
    run = tmp_path / "run"
    run.mkdir()
    (run / "report").symlink_to(runs["a"] / "report")
    status, out, err = report([str(run)], capsys)
    assert status == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith(f"sgda-spec report: error: {run / 'report'}: is a symbolic link")
