"""``python -m sgda_spec.sgda.docs``: docs/results.md from docs/results/<setting>/*.json, the same text
on every rerun, a verdict sentence per compared pair from the statistics, every comparison counted with
its Holm verdict (a method added to a setting too), the commands and commits; a pre-registered
confirmation in its own section, tested one-sided with Holm over its family and never pooled; the
summary tables and reading of docs/results.md and the README's paragraph from the same numbers;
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
from sgda_spec.sgda._references import Reference
from sgda_spec.sgda._statistics import family, statistics, verdict
from sgda_spec.sgda.merge import merge_paths
from sgda_spec.sgda.results import EpisodeOutcomes, Results, SeedResult

TINY = [
    "--problem", "toy", "--quick", "--workers", "0", "--no-progress", "--initial", "12", "--rounds", "1",
    "--samples", "4", "--selected", "2", "--test-episodes", "24", "--test-min-per-cell", "2",
    "--test-max-draws", "72", "--epochs", "2", "--hidden", "16",
]  # fmt: skip


def _run(base: Path, name: str, out: Path, *options: str) -> None:
    run = base / "runs" / name
    assert cli(["experiment", *TINY, *options, "--run-dir", str(run)]) == 0
    assert cli(["report", str(run), "--json", str(out)]) == 0


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """docs/results with a setting made of two runs (seeds 0-1, then seed 2), a learnability
    directory and a second setting (seeds 0-1) to which a third run added a method that is not one of
    the paper's; run directories elsewhere."""
    base = tmp_path_factory.mktemp("docs")
    root = base / "checkout" / "docs" / "results"
    for name, seeds in (("first", ["0", "1"]), ("second", ["2"])):
        _run(
            base,
            name,
            root / "autopilot-straight" / f"{name}.json",
            "--methods",
            "sgda,uniform",
            "--seeds",
            *seeds,
        )
    shutil.copytree(root / "autopilot-straight", root / "another")
    (root / "another" / "second.json").unlink()
    _run(base, "added", root / "another" / "added.json", "--methods", "sgda-no-bonus", "--seeds", "0", "1")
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
        "--preregistration",
        str(results_dir.parent / "preregistration.json"),
    ]
    assert docs.main(argv) == 0
    # The forest plots of SGDA minus each baseline, overall and on the rare cells, shown in results.md;
    # the overall one on the README's front page too.
    for name in ("results-outcome_matching.png", "results-rare_macro.png"):
        assert (figures / name).read_bytes().startswith(b"\x89PNG")
        assert f"(images/{name})" in out.read_text()
    assert "(docs/images/results-outcome_matching.png)" in readme.read_text()
    first, summary = out.read_bytes(), readme.read_text()
    assert docs.main(argv) == 0
    assert out.read_bytes() == first and readme.read_text() == summary
    assert docs.main([*argv, "--check"]) == 0
    out.write_text(first.decode().replace("SGDA", "SGDB", 1))
    assert docs.main([*argv, "--check"]) == 1
    assert "results.md is not what" in capsys.readouterr().err
    out.write_bytes(first)
    readme.write_text(summary.replace("SGDA minus", "SGDB minus", 1))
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
        f"# Title\n\nBefore.\n\n{docs.READING_START}\nOLD READING\n{docs.READING_END}\n\nAfter.\n"
    )
    return readme


def test_the_summary_is_a_row_per_setting_and_metric_and_the_readme_a_paragraph_between_its_markers(
    results_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    readme = _readme(tmp_path)
    argv = ["--results", str(results_dir), "--out", str(tmp_path / "results.md"), "--readme", str(readme),
            "--figures", str(tmp_path), "--preregistration", str(tmp_path / "none.json")]  # fmt: skip
    assert docs.main(argv) == 0
    front = readme.read_text()
    assert front.startswith("# Title\n\nBefore.\n\n" + docs.READING_START + "\n\nNo pre-registered")
    assert front.endswith(docs.READING_END + "\n\nAfter.\n") and "OLD READING" not in front
    # One paragraph and the figure: the tables are in results.md.
    paragraph = front.split(docs.READING_START)[1].split(docs.READING_END)[0].strip().split("\n\n")
    assert len(paragraph) == 2 and paragraph[1].startswith("![SGDA minus each baseline, overall]")
    assert "SGDA minus Initial (no aggregation), the learner it starts from, overall: " in paragraph[0]
    text = (tmp_path / "results.md").read_text()
    assert text.index("## Summary") < text.index("## Reading") < text.index("## Confirmation")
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
    assert "the README has no reading markers" in line
    readme.write_text(f"{docs.READING_END}\n{docs.READING_START}\n")
    assert docs.main(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "the README has no reading markers" in line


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
            "--figures", str(tmp_path / "images"),
            "--preregistration", str(tmp_path / "none.json")]  # fmt: skip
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
    committed = docs.load(checkout / "docs" / "results", preregistration=checkout / docs.PREREGISTRATION)
    assert docs.render(committed) == (checkout / "docs" / "results.md").read_text()
    readme = (checkout / "README.md").read_text()
    assert docs.with_summary(readme, committed) == readme
    # The verdicts by the rule (both intervals) are the p-values' (p < 0.05) in every committed family.
    for setting in committed.settings:
        for t in setting.tests:
            assert (t.verdict != "does not beat") == (t.p is not None and t.p < 0.05), (setting.name, t)


def _generated(results_dir: Path, tmp_path: Path, preregistration: Path | None = None) -> tuple[str, str]:
    """docs/results.md and the README as the generator writes them for ``results_dir``."""
    readme = _readme(tmp_path)
    argv = ["--results", str(results_dir), "--out", str(tmp_path / "results.md"), "--readme", str(readme),
            "--figures", str(tmp_path / "images"),
            "--preregistration", str(preregistration or tmp_path / "none.json")]  # fmt: skip
    assert docs.main(argv) == 0
    return (tmp_path / "results.md").read_text(), readme.read_text()


def test_a_method_added_to_a_setting_is_compared_with_each_baseline_and_counted(
    results_dir: Path, tmp_path: Path
) -> None:
    text, readme = _generated(results_dir, tmp_path)
    section = text.split("## another (2 seeds: 0, 1)")[1]
    # SGDA minus Uniform, SGDA (no bonus) and the initial learner; SGDA (no bonus) minus Uniform and the
    # initial learner: 5 pairs, 3 metrics each.
    assert "### Paired comparisons (15: 5 pairs x 3 metrics)" in section
    for pair in (
        "SGDA − SGDA (no bonus)",
        "SGDA (no bonus) − Uniform",
        "SGDA (no bonus) − Initial (no aggregation)",
    ):
        assert f"| {pair} | overall |" in section
    assert "- SGDA (no bonus) " in section.split("### Overall")[0]  # its own sentence
    merged = merge_paths(sorted((results_dir / "another").glob("*.json")))
    tests = [t for t in family(merged) if t.method == "sgda-no-bonus" and t.other == "uniform"]
    overall = next(t for t in tests if t.metric == "outcome_matching")
    assert overall.difference.mean is not None
    cell = f"{100 * overall.difference.mean:+.1f} " if abs(overall.difference.mean) > 5e-4 else ""
    (row,) = [line for line in text.splitlines() if line.startswith("| another | SGDA (no bonus) |")]
    assert cell in row
    # The count: a row per setting, all settings together, and the family of the paper's claim.
    counted = text.split("## Comparisons counted")[1].split("\n## ")[0]
    assert "| another | 2 | 4 | 15 |" in counted and "| autopilot-straight | 3 | 3 | 6 |" in counted
    assert "| all settings | | | 21 |" in counted
    assert "SGDA minus the paper's baselines (Ind. Props, Single-Spec, Uniform) in 2 settings" in counted
    # The reading names each setting's count and the added method's numbers.
    reading = text.split("## Reading")[1].split("\n## ")[0]
    assert "**another** (2 seeds; 15 comparisons," in reading and "SGDA (no bonus) " in reading
    exploratory = "No pre-registered confirmation has been run: every number here is exploratory (seeds 0-2"
    assert exploratory in reading and exploratory in readme.split(docs.READING_START)[1]


def _preregistration(path: Path, **changes: Any) -> Path:
    data: dict[str, Any] = {
        "document": "preregistration.md",
        "commit": "0123abc",
        "alpha": 0.05,
        "seeds": [10, 11],
        "hypotheses": [
            {"id": "H1", "setting": "another", "method": "sgda", "baseline": "uniform"},
            {
                "id": "H2",
                "setting": "another",
                "method": "sgda",
                "baseline": "initial",
                "metric": "rare_macro",
            },
            {"id": "H3", "setting": "autopilot-left", "method": "sgda", "baseline": "uniform"},
        ],
    } | changes
    path.write_text(json.dumps(data))
    return path


@pytest.fixture(scope="module")
def confirmed_dir(results_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """results_dir with a confirmation of ``another``: seeds 10 and 11 on another test set."""
    base = tmp_path_factory.mktemp("confirmed")
    root = base / "docs" / "results"
    shutil.copytree(results_dir, root)
    confirmation = root / "another" / docs.CONFIRMATION / "seeds-10-11.json"
    _run(base, "confirmation", confirmation, "--methods", "sgda,uniform", "--seeds", "10", "11",
         "--test-episodes", "30")  # fmt: skip
    return root


def _cauchy_upper(differences: list[float]) -> float:
    """P(T >= t) of the paired t statistic on two seeds (1 degree of freedom: the Cauchy law)."""
    mean, spread = float(np.mean(differences)), float(np.std(differences, ddof=1)) / np.sqrt(2)
    return 0.5 - float(np.arctan(mean / spread)) / np.pi if spread > 0 else float(mean <= 0)


def test_a_confirmation_is_its_own_section_tested_one_sided_with_holm_over_its_family(
    confirmed_dir: Path, tmp_path: Path
) -> None:
    registered = _preregistration(tmp_path / "preregistration.json")
    text, readme = _generated(confirmed_dir, tmp_path, registered)
    section = text.split("## Confirmation (pre-registered)")[1].split("\n## ")[0]
    assert "Pre-registered in [preregistration.md](preregistration.md)" in section
    assert "to be run at commit 0123abc" in section and "3 hypotheses" in section
    assert (
        "- another: `docs/results/another/confirmation/seeds-10-11.json`; seeds 10, 11; test set fresh"
        in section
    )
    assert "- autopilot-left: not run yet." in section
    # The one-sided p-values from the per-seed numbers, Holm over all three (H3 counts as p = 1).
    raw, holm = _expected_p(confirmed_dir, family=3)
    rows = {line.split(" | ")[0][2:]: line for line in section.splitlines() if line.startswith("| H")}
    for name in ("H1", "H2"):
        cells = rows[name].strip("| ").split(" | ")
        assert cells[4] == "10, 11"
        assert cells[9] == ("<0.001" if raw[name] < 0.001 else f"{raw[name]:.3f}")
        assert cells[10] == ("<0.001" if holm[name] < 0.001 else f"{holm[name]:.3f}")
        assert cells[11] == ("confirmed" if holm[name] < 0.05 else "not confirmed")
    assert rows["H3"].endswith("| not tested (not run yet) |")
    confirmed = sum(h < 0.05 for h in holm.values())
    assert f"{confirmed} of 3 hypotheses confirmed (2 tested)." in section
    # Never pooled: the exploratory section and counts keep seeds 0 and 1 only.
    assert "## another (2 seeds: 0, 1)" in text and "| another | 2 | 4 | 15 |" in text
    assert (
        "**Confirmation** (pre-registered: 3 hypotheses, seeds 10, 11, one-sided paired t with Holm over "
        f"all 3 at 0.05): 2 tested, {confirmed} confirmed" in readme
    )
    # The reading names each tested hypothesis with its difference, p and Holm's p, as the table has them.
    for name in ("H1", "H2"):
        cells = rows[name].strip("| ").split(" | ")
        words = f"{name} {cells[2]} on another {cells[3]} {cells[5]} points, p {cells[9]}, Holm {cells[10]}"
        assert words in readme, words


def _expected_p(confirmed_dir: Path, *, family: int) -> tuple[dict[str, float], dict[str, float]]:
    """H1's and H2's one-sided p-values from the per-seed numbers, and Holm's over ``family`` members
    (the others count as p = 1)."""
    merged = merge_paths([confirmed_dir / "another" / docs.CONFIRMATION / "seeds-10-11.json"])
    sgda = merged.methods["sgda"].seeds
    raw = {
        "H1": _cauchy_upper([sgda[s].outcome_matching - merged.methods["uniform"].seeds[s].outcome_matching
                             for s in ("10", "11")]),
        "H2": _cauchy_upper([sgda[s].rare_macro - merged.methods["initial"].seeds[s].rare_macro
                             for s in ("10", "11")]),
    }  # fmt: skip
    first, second = sorted(raw, key=raw.__getitem__)
    holm = {first: min(1.0, family * raw[first])}
    holm[second] = max(holm[first], min(1.0, (family - 1) * raw[second]))
    return raw, holm


def test_comparisons_pending_by_rule_count_in_the_family_at_p_1(confirmed_dir: Path, tmp_path: Path) -> None:
    pending = [{"id": "H9", "comparisons": 4, "rule": "the best new method, where it led"}]
    registered = _preregistration(tmp_path / "preregistration.json", pending=pending)
    text, readme = _generated(confirmed_dir, tmp_path, registered)
    section = text.split("## Confirmation (pre-registered)")[1].split("\n## ")[0]
    _, holm = _expected_p(confirmed_dir, family=7)
    rows = {line.split(" | ")[0][2:]: line for line in section.splitlines() if line.startswith("| H")}
    for name in ("H1", "H2"):
        shown = "<0.001" if holm[name] < 0.001 else f"{holm[name]:.3f}"
        assert rows[name].strip("| ").split(" | ")[10] == shown
    assert rows["H9"] == (
        "| H9 | by its rule | up to 4 comparisons | overall | - | - | - | - | - | - | - | "
        "not tested (to be named: the best new method, where it led) |"
    )
    family = (
        "all 7 (3 hypotheses and 4 comparisons of H9 still to be named by its rule, each counted as p = 1)"
    )
    assert f"Holm's step-down over {family} at 0.05" in section
    assert f"one-sided paired t with Holm over {family} at 0.05): 2 tested" in readme
    # Beside the registered family, whether its verdicts hang on the pending p = 1 members.
    _, alone = _expected_p(confirmed_dir, family=2)
    held, registered_held = sum(p < 0.05 for p in alone.values()), sum(p < 0.05 for p in holm.values())
    smallest = min(alone.values())
    assert (
        f"Without the 4 pending comparisons (Holm over the 2 tested alone, not the registered family) {held} "
        f"would be confirmed (smallest adjusted p {'<0.001' if smallest < 0.001 else f'{smallest:.3f}'}): "
        f"the verdicts {'do not depend' if held == registered_held else 'depend'} on counting them."
    ) in section


@pytest.mark.parametrize(
    ("adjusted", "expected"),
    [(1.0, "depend"), (0.04, "do not depend")],
)
def test_the_check_without_pending_comparisons_says_when_the_verdicts_hang_on_them(
    confirmed_dir: Path, tmp_path: Path, adjusted: float, expected: str
) -> None:
    pending = [{"id": "H9", "comparisons": 4, "rule": "the best new method, where it led"}]
    registered = _preregistration(tmp_path / "preregistration.json", pending=pending)
    found = docs.load(confirmed_dir, preregistration=registered).confirmation
    assert found is not None
    # Two tested hypotheses at one-sided p 0.01 and 0.02: Holm over the two alone gives 0.02 and 0.02.
    tested = [o for o in found.outcomes if o.why is None and o.tested is not None]
    outcomes = [
        dataclasses.replace(o, tested=dataclasses.replace(o.tested, p=p, adjusted=adjusted))
        for o, p in zip(tested, (0.01, 0.02), strict=True)
        if o.tested is not None
    ]
    sentence = docs._without_pending(outcomes, found.preregistration)
    assert sentence == (
        " Without the 4 pending comparisons (Holm over the 2 tested alone, not the registered family) 2 "
        f"would be confirmed (smallest adjusted p 0.020): the verdicts {expected} on counting them."
    )
    assert docs._without_pending(outcomes, dataclasses.replace(found.preregistration, pending=())) == ""


def test_a_confirmation_on_other_seeds_than_registered_is_not_tested(
    confirmed_dir: Path, tmp_path: Path
) -> None:
    registered = _preregistration(tmp_path / "preregistration.json", seeds=[10, 11, 12])
    text, _ = _generated(confirmed_dir, tmp_path, registered)
    section = text.split("## Confirmation (pre-registered)")[1].split("\n## ")[0]
    assert "| not tested (seeds 10, 11, not the pre-registered ones) |" in section
    assert "0 of 3 hypotheses confirmed (0 tested)." in section


def _overlapping_seeds(root: Path, registered: Path) -> None:
    for found in (root / "another" / docs.CONFIRMATION).iterdir():
        found.unlink()
    shutil.copy(root / "another" / "first.json", root / "another" / docs.CONFIRMATION / "first.json")
    shutil.copy(
        root / "another" / "first.json.sha256", root / "another" / docs.CONFIRMATION / "first.json.sha256"
    )


def _no_preregistration(root: Path, registered: Path) -> None:
    registered.unlink()


def _unregistered_setting(root: Path, registered: Path) -> None:
    _preregistration(registered, hypotheses=[{"id": "H1", "setting": "autopilot-straight", "method": "sgda",
                                               "baseline": "uniform"}])  # fmt: skip


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (_overlapping_seeds, "seeds 0, 1 of the confirmation are also in another's exploratory results"),
        (_no_preregistration, "confirmation results without a pre-registration (no preregistration.json)"),
        (_unregistered_setting, "confirmation results of another, for which"),
        (lambda root, p: _preregistration(p, alpha=1.5), "'alpha' must lie in (0, 1), got 1.5"),
        (lambda root, p: _preregistration(p, seeds=[10]), "'seeds' must be a list of at least two integers"),
        (lambda root, p: _preregistration(p, seeds=[10, 10]), "'seeds' lists a seed twice"),
        (lambda root, p: _preregistration(p, test="wilcoxon"), "unknown field 'test'"),
        (lambda root, p: _preregistration(p, hypotheses=[]), "'hypotheses' is empty"),
        (
            lambda root, p: _preregistration(p, pending=[{"id": "H4", "comparisons": 0, "rule": "r"}]),
            "pending 1: 'comparisons' must be at least 1, got 0",
        ),
        (
            lambda root, p: _preregistration(p, pending=[{"id": "H1", "comparisons": 2, "rule": "r"}]),
            "pending 1: the id 'H1' is used twice",
        ),
        (
            lambda root, p: _preregistration(
                p, hypotheses=[{"id": "H1", "setting": "another", "method": "sgda", "baseline": "sgda"}]
            ),
            "the method and the baseline",
        ),
        (
            lambda root, p: _preregistration(
                p,
                hypotheses=[
                    {
                        "id": "H1",
                        "setting": "another",
                        "method": "sgda",
                        "baseline": "uniform",
                        "metric": "dtw",
                    }
                ],
            ),
            "'metric' must be one of",
        ),
        (
            lambda root, p: _preregistration(
                p, hypotheses=[{"id": 1, "setting": "another", "method": "sgda", "baseline": "uniform"}]
            ),
            "hypothesis 1: 'id' must be a string",
        ),
        (lambda root, p: p.write_text("[1, 2"), "cannot read a pre-registration"),
    ],
)
def test_a_bad_confirmation_or_preregistration_is_one_line_and_nothing_is_written(
    confirmed_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: Any, message: str
) -> None:
    broken = tmp_path / "docs" / "results"
    shutil.copytree(confirmed_dir, broken)
    registered = _preregistration(tmp_path / "preregistration.json")
    damage(broken, registered)
    readme = _readme(tmp_path)
    argv = ["--results", str(broken), "--out", str(tmp_path / "results.md"), "--readme", str(readme),
            "--figures", str(tmp_path / "images"), "--preregistration", str(registered)]  # fmt: skip
    assert docs.main(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert message in line
    assert not (tmp_path / "results.md").exists()


def _setting(results: Results, name: str, references: list[Reference]) -> docs.Setting:
    return docs.Setting(name=name, files=[], results=results, references=references, skipped=[],
                        tests=family(results))  # fmt: skip


def _shifted(results: Results, shift: dict[str, float]) -> Results:
    """``results`` with each named learner's mean overall matching moved by ``shift``."""
    methods = {}
    for name, entry in results.methods.items():
        overall = entry.summary.outcome_matching
        moved = dataclasses.replace(overall, mean=(overall.mean or 0.0) + shift.get(name, 0.0))
        methods[name] = dataclasses.replace(
            entry, summary=dataclasses.replace(entry.summary, outcome_matching=moved)
        )
    return dataclasses.replace(results, methods=methods)


def test_the_reading_states_the_reference_and_the_variants_from_the_numbers(results_dir: Path) -> None:
    merged = merge_paths(sorted((results_dir / "another").glob("*.json")))
    means = {m: e.summary.outcome_matching.mean or 0.0 for m, e in merged.methods.items()}
    cells = len(merged.cells)
    held = [c for c, n in enumerate(merged.test_set.counts) if n > 0]

    def reference(overall: float, episodes: int, low_cell: float) -> Reference:
        per_cell: list[float | None] = [None] * cells
        for c in held:
            per_cell[c] = 0.9
        per_cell[held[0]] = low_cell
        return Reference(file="r.json", variant="faithful", description="", episodes=episodes, epochs=1,
                         seed=0, overall=overall, overall_stderr=0.01, per_cell=per_cell,
                         per_cell_stderr=[0.0] * cells)  # fmt: skip

    # The reference sits at the median learner: the learners at or above it are named with their rates.
    middle = sorted(means.values())[len(means) // 2]
    references = [reference(middle, 2000, 0.3), reference(middle - 0.02, 4000, 0.3)]
    base = _setting(merged, "autopilot-straight", references)
    variant = _setting(_shifted(merged, {"sgda": 0.1, "uniform": 0.04}), "autopilot-straight-frames20", [])
    committed = docs.Committed(shown="docs/results", settings=[base, variant])
    reached = [m for m, v in means.items() if v >= middle]
    text = docs._reference_sentence(committed) or ""
    assert "learners reach or pass it overall in 1 of 1 settings (autopilot-straight: " in text
    for m in reached:
        assert f"{merged.methods[m].label} {100 * means[m]:.1f}%" in text
    assert (
        "More prior data does not lift it: 2000 -> 4000 episodes changes it by -2.0 points in 1 setting"
        in text
    )
    assert "In 1 of 1 settings some test cells stay below 50% for every reference" in text
    # The variant's change over the learners both settings hold: 0 (unmoved) to +10.0 (SGDA).
    history = docs._history_sentence(committed) or ""
    assert "autopilot-straight-frames20 minus autopilot-straight: +0.0 to +10.0 (SGDA +10.0)" in history
    # No learner at the reference, every cell learnable: said so.
    alone = docs.Committed(
        shown="docs/results", settings=[_setting(merged, "x", [reference(1.0, 2000, 0.9)])]
    )
    text = docs._reference_sentence(alone) or ""
    assert "in 0 of 1 settings." in text and "In 0 of 1 settings some test cells" in text
