"""``python -m sgda_spec.sgda.docs``: docs/results.md from docs/results/<setting>/*.json, the same text
on every rerun, a verdict sentence per other learner from the statistics, the commands and commits;
``--check`` says when it is stale; results.json stays small at the paper's sizes."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sgda_spec.cli import main as cli
from sgda_spec.sgda import docs, store
from sgda_spec.sgda._statistics import statistics, verdict
from sgda_spec.sgda.merge import merge_paths
from sgda_spec.sgda.results import EpisodeOutcomes, Results, SeedResult

TINY = [
    "--problem", "toy", "--quick", "--workers", "0", "--no-progress", "--initial", "12", "--rounds", "1",
    "--samples", "4", "--selected", "2", "--test-episodes", "24", "--test-min-per-cell", "2",
    "--test-max-draws", "72", "--epochs", "2", "--hidden", "16",
]  # fmt: skip


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """docs/results with a setting made of two runs (seeds 0-1, then seed 2), a learnability
    directory and a second setting; run directories elsewhere."""
    base = tmp_path_factory.mktemp("docs")
    root = base / "checkout" / "docs" / "results"
    for name, seeds in (("first", ["0", "1"]), ("second", ["2"])):
        run = base / "runs" / name
        assert (
            cli(["experiment", *TINY, "--methods", "sgda,uniform", "--seeds", *seeds, "--run-dir", str(run)])
            == 0
        )
        assert cli(["report", str(run), "--json", str(root / "autopilot-straight" / f"{name}.json")]) == 0
    shutil.copytree(root / "autopilot-straight", root / "another")
    (root / "another" / "second.json").unlink()
    (root / "learnability").mkdir()
    store.write_json(root / "learnability" / "probe.json", {"kind": "observability"})
    return root


def _sgda_minus_uniform(results_dir: Path) -> tuple[Any, str]:
    """The merged setting's SGDA minus Uniform overall, and its bootstrap interval as the text shows it."""
    merged = merge_paths(sorted((results_dir / "autopilot-straight").glob("*.json")))
    assert merged.statistics is not None
    overall = merged.statistics.comparisons["uniform"]["outcome_matching"]
    assert overall.bootstrap_interval is not None and overall.mean is not None
    low, high = overall.bootstrap_interval
    return overall, f"[{100 * low:+.1f}, {100 * high:+.1f}]"


def test_docs_are_generated_the_same_on_every_run(
    results_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, readme = results_dir.parent / "results.md", _readme(results_dir.parent)
    figures = results_dir.parent / "images"
    argv = [
        "--results",
        str(results_dir),
        "--out",
        str(out),
        "--readme",
        str(readme),
        "--figures",
        str(figures),
    ]
    assert docs.main(argv) == 0
    # The forest plots of SGDA minus each baseline, overall and on the rare cells, linked from both files.
    for name in ("results-outcome_matching.png", "results-rare_macro.png"):
        assert (figures / name).read_bytes().startswith(b"\x89PNG")
        assert f"(images/{name})" in out.read_text() and f"(docs/images/{name})" in readme.read_text()
    first, summary = out.read_bytes(), readme.read_text()
    assert docs.main(argv) == 0
    assert out.read_bytes() == first and readme.read_text() == summary
    assert docs.main([*argv, "--check"]) == 0
    out.write_text(first.decode().replace("SGDA", "SGDB", 1))
    assert docs.main([*argv, "--check"]) == 1
    assert "results.md is not what" in capsys.readouterr().err
    out.write_bytes(first)
    readme.write_text(summary.replace("| overall |", "| all |", 1))
    assert docs.main([*argv, "--check"]) == 1
    assert "README.md is not what" in capsys.readouterr().err
    readme.write_text(summary)

    text = first.decode()
    # The paper's settings first, then the others; learnability is documented by its own generator.
    assert text.index("## autopilot-straight (3 seeds: 0, 1, 2)") < text.index("## another (2 seeds: 0, 1)")
    assert "## learnability" not in text and "[learnability.md](learnability.md)" in text
    assert (
        "Files: `docs/results/autopilot-straight/first.json`, `docs/results/autopilot-straight/second.json`"
        in text
    )
    assert "Commands: `sgda-spec experiment --problem toy --quick" in text and "--seeds 2 --run-dir" in text
    assert "### Overall" in text and "### Provenance" in text
    missing = "autopilot-left, autopilot-right, student-straight"
    assert f"Not measured yet (no results committed): {missing}." in text
    # The sentence is the statistics' verdict, with the bootstrap interval.
    overall, interval = _sgda_minus_uniform(results_dir)
    sentence = (
        f"- SGDA {verdict(overall)} Uniform: {100 * overall.mean:+.1f} points {interval} overall (paired t "
    )
    assert sentence in text


def test_settings_are_the_papers_in_its_order_each_followed_by_its_variants(tmp_path: Path) -> None:
    names = ["zeta", "student-straight", "autopilot-left-frames20", "autopilot-left", "another",
             "autopilot-straight-frames20", "autopilot-straight", "learnability"]  # fmt: skip
    for name in names:
        (tmp_path / name).mkdir()
        (tmp_path / name / "r.json").write_text("{}")
    (tmp_path / "empty").mkdir()
    assert [p.name for p in docs.settings(tmp_path)] == [
        "autopilot-straight", "autopilot-straight-frames20", "autopilot-left", "autopilot-left-frames20",
        "student-straight", "another", "zeta",
    ]  # fmt: skip


def _readme(directory: Path) -> Path:
    readme = directory / "README.md"
    readme.write_text(
        f"# Title\n\nBefore.\n\n{docs.SUMMARY_START}\nOLD TABLE\n{docs.SUMMARY_END}\n\nAfter.\n"
    )
    return readme


def test_the_readme_summary_is_a_row_per_setting_and_metric_between_the_markers(
    results_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    readme = _readme(tmp_path)
    argv = ["--results", str(results_dir), "--out", str(tmp_path / "results.md"), "--readme", str(readme),
            "--figures", str(tmp_path)]  # fmt: skip
    assert docs.main(argv) == 0
    text = readme.read_text()
    assert text.startswith("# Title\n\nBefore.\n\n" + docs.SUMMARY_START) and text.endswith(
        docs.SUMMARY_END + "\n\nAfter.\n"
    )
    assert "OLD TABLE" not in text
    header = "| Setting | Seeds | Metric | SGDA | − Ind. Props | − Single-Spec | − Uniform | − Initial"
    assert header in text
    uniform, interval = _sgda_minus_uniform(results_dir)
    shown = f"{100 * uniform.mean:+.1f} {interval}"
    (row,) = [line for line in text.splitlines() if line.startswith("| autopilot-straight | 3 | overall |")]
    assert shown in row
    # The toy runs have no Ind. Props or Single-Spec, and no reference of their problem.
    cells = row.strip("| ").split(" | ")
    assert cells[4:6] == ["-", "-"] and cells[-1] == "-" and cells[6] == shown
    readme.write_text("no markers\n")
    assert docs.main(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "the README has no summary markers" in line


def _break_a_results_file(root: Path) -> None:
    path = root / "another" / "first.json"
    path.write_text(path.read_text().replace('"seeds"', '"seeds" ', 1))


def _drop_a_learnability_checksum(root: Path) -> None:
    (root / "learnability" / "probe.json.sha256").unlink()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (_break_a_results_file, "first.json: damaged: its bytes do not match"),
        (_drop_a_learnability_checksum, "probe.json: damaged: no checksum was written"),
    ],
)
def test_a_damaged_input_file_is_one_line_and_nothing_is_written(
    results_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: Any, message: str
) -> None:
    broken = tmp_path / "results"
    shutil.copytree(results_dir, broken)
    damage(broken)
    readme = _readme(tmp_path)
    before = readme.read_text()
    argv = ["--results", str(broken), "--out", str(tmp_path / "results.md"), "--readme", str(readme),
            "--figures", str(tmp_path / "images")]  # fmt: skip
    assert docs.main(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert message in line
    assert not (tmp_path / "results.md").exists() and not (tmp_path / "images").exists()
    assert readme.read_text() == before


def test_results_json_stays_small_at_the_papers_sizes(results_dir: Path) -> None:
    # 5 seeds x 8 methods + the initial learner x 500 test episodes x 8 cells.
    small = merge_paths([results_dir / "autopilot-straight" / "first.json"])
    rng = np.random.default_rng(0)
    expert = rng.integers(0, 8, 500)
    row = next(iter(small.methods["sgda"].seeds.values()))
    rows = {str(s): dataclasses.replace(row, per_cell=[0.5] * 8) for s in range(5)}
    template = dataclasses.replace(small.methods["sgda"], seeds=rows)
    names = ["sgda", *(f"method-{i}" for i in range(7)), "initial"]
    big = dataclasses.replace(
        small,
        cells=[dataclasses.replace(small.cells[0], index=c) for c in range(8)],
        test_set=dataclasses.replace(
            small.test_set, counts=np.bincount(expert, minlength=8).tolist(), rare_cells=[0, 1]
        ),
        methods={m: template for m in names},
        episodes=EpisodeOutcomes(
            test_set_sha256="0" * 64,
            expert_cells=expert.tolist(),
            learner_cells={
                m: {str(s): EpisodeOutcomes.encode(rng.integers(0, 8, 500)) for s in range(5)} for m in names
            },
        ),
    )
    big = dataclasses.replace(big, statistics=statistics(big))
    size = len(json.dumps(big.to_json(), indent=1))
    assert size < 1_000_000, size
    assert isinstance(
        Results.from_json(json.loads(json.dumps(big.to_json()))).statistics, type(big.statistics)
    )
    assert isinstance(row, SeedResult)


def test_the_committed_docs_results_md_is_what_the_committed_results_give() -> None:
    # Guards against hand edits once results are committed (before that, docs/results.md is the
    # hand-written record of the earlier runs, whose results files were never committed).
    checkout = Path(__file__).resolve().parents[2]
    if not docs.settings(checkout / "docs" / "results"):
        pytest.skip("no results committed under docs/results/<setting>/ yet")
    committed = docs.load(checkout / "docs" / "results")
    assert docs.render(committed) == (checkout / "docs" / "results.md").read_text()
    readme = (checkout / "README.md").read_text()
    assert docs.with_summary(readme, committed) == readme
