"""The upper reference beside a setting's methods: only a ceiling of the same problem, test set and
learner is shown; one of the same problem that differs is named with the reason; a damaged or
malformed file is an error naming it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from sgda_spec.sgda import store
from sgda_spec.sgda._references import find_references, reference_lines
from sgda_spec.sgda.merge import MergeError, merge_paths
from sgda_spec.sgda.results import Results

CHECKOUT = Path(__file__).resolve().parents[2]
STRAIGHT = CHECKOUT / "docs" / "results" / "autopilot-straight" / "seeds-0-4.json"
LEARNABILITY = CHECKOUT / "docs" / "results" / "learnability"
FAITHFUL = LEARNABILITY / "autopilot-straight-faithful-n2000-s0.json"


@pytest.fixture(scope="module")
def straight() -> Results:
    return merge_paths([STRAIGHT])


def _copy(directory: Path, record: dict[str, Any], name: str) -> None:
    store.write_bytes(directory / name, (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())


def test_the_committed_straight_setting_gets_the_faithful_ceilings_only(straight: Results) -> None:
    found, skipped = find_references(LEARNABILITY, straight, shown="docs/results/learnability")
    # stack10/stack20 learn from 10 or 20 frames: the --frames setting's references, not this one's.
    assert [(r.variant, r.episodes) for r in found] == [("faithful", 2000), ("faithful", 4000)]
    assert skipped == []
    record = json.loads(FAITHFUL.read_text())
    assert found[0].overall == record["matching"]["overall"]
    assert found[0].per_cell == record["matching"]["per_cell"]
    lines = "\n".join(reference_lines(straight, found, skipped))
    assert "| BC, faithful | 2000 (5x) | 20 | 0 | 67.0% ± 2.1 | 89% ± 2 |" in lines
    assert "The methods get 400 expert episodes." in lines
    # The bar: cells no reference matches at >= 50% (the best of the two per cell).
    assert "Below the bar of 50% (a cell no reference matches that often; best reference per cell): " in lines
    assert "1∧2∧¬3 (19%), 1∧¬2∧3 (0%), ¬1∧2∧¬3 (0%). There the learner" in lines


def test_a_reference_above_the_bar_on_every_cell_says_so(straight: Results, tmp_path: Path) -> None:
    record = json.loads(FAITHFUL.read_text())
    record["matching"]["per_cell"] = [None if p is None else 0.5 for p in record["matching"]["per_cell"]]
    _copy(tmp_path, record, "good.json")
    lines = reference_lines(straight, *find_references(tmp_path, straight, shown="here"))
    assert lines[-1] == "Every cell of the test set passes the bar of 50% (best reference per cell)."


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (
            lambda r: r["test"]["draw_counts"].__setitem__(1, r["test"]["draw_counts"][1] + 1),
            "another test set",
        ),
        (lambda r: r["matching"]["counts"].__setitem__(1, 113), "another test set"),
        (lambda r: r.__setitem__("cells", r["cells"][::-1]), "another partition"),
        (lambda r: r.__setitem__("hard_head", True), "another policy class"),
        (lambda r: r.__setitem__("loss", "l1"), "another learner"),
    ],
)
def test_a_ceiling_of_the_same_problem_that_differs_is_named_with_the_reason(
    straight: Results, tmp_path: Path, change: Any, reason: str
) -> None:
    record = json.loads(FAITHFUL.read_text())
    change(record)
    _copy(tmp_path, record, "changed.json")
    found, skipped = find_references(tmp_path, straight, shown="here")
    assert found == [] and len(skipped) == 1
    assert skipped[0].startswith("`here/changed.json`: " + reason)
    assert "Not shown: `here/changed.json`" in "\n".join(reference_lines(straight, found, skipped))


def test_ceilings_of_other_problems_and_other_records_are_not_this_settings(
    straight: Results, tmp_path: Path
) -> None:
    record = json.loads(FAITHFUL.read_text())
    for key, value in (
        ("maneuver", "left"),
        ("expert", "student"),
        ("frames", 20),
        ("kind", "observability"),
    ):
        _copy(tmp_path, {**record, key: value}, f"{key}.json")
    assert find_references(tmp_path, straight, shown="here") == ([], [])
    assert reference_lines(straight, [], []) == []


def test_a_damaged_or_malformed_ceiling_is_an_error_naming_it(straight: Results, tmp_path: Path) -> None:
    shutil.copy(FAITHFUL, tmp_path / "unsummed.json")
    with pytest.raises(MergeError, match=r"unsummed\.json: damaged: no checksum"):
        find_references(tmp_path, straight, shown="here")
    (tmp_path / "unsummed.json").unlink()
    store.write_bytes(tmp_path / "flipped.json", FAITHFUL.read_bytes())
    (tmp_path / "flipped.json").write_bytes(FAITHFUL.read_bytes().replace(b"0.67", b"0.97", 1))
    with pytest.raises(MergeError, match=r"flipped\.json: damaged: its bytes do not match"):
        find_references(tmp_path, straight, shown="here")
    (tmp_path / "flipped.json").unlink()
    record = json.loads(FAITHFUL.read_text())
    del record["matching"]
    _copy(tmp_path, record, "partial.json")
    with pytest.raises(MergeError, match=r"partial\.json: not a learnability record \(KeyError"):
        find_references(tmp_path, straight, shown="here")
