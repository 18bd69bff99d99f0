"""tools/h2_rule.py: section 2's rule of docs/preregistration.md, applied to results tables."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgda_spec.sgda.merge import load
from tools import h2_rule
from tools.h2_rule import NEW_METHODS, SETTINGS, apply, lines

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ("ind-props", "single-spec", "uniform")


def _table(means: dict[str, dict[str, float]]) -> dict[str, dict[str, dict[int, float]]]:
    """Every setting and learner on seeds 0-4 around the given means (default 0.5): seed s adds
    (s - 2) / 100, so each mean is exactly the given one; a seed outside 0-4 that must be ignored."""
    return {
        setting: {
            m: {**{s: means.get(setting, {}).get(m, 0.5) + (s - 2) / 100 for s in range(5)}, 10: 9.0}
            for m in (*NEW_METHODS, *BASELINES)
        }
        for setting in SETTINGS
    }


def test_the_rule_names_the_best_method_and_its_two_largest_leads() -> None:
    means = {
        "autopilot-right-frames20": {"sgda-gated": 0.60, "uniform": 0.55},  # lead +5
        "autopilot-left": {"sgda-gated": 0.53},  # +3
        "student-straight": {"sgda-gated": 0.58, "ind-props": 0.50},  # +8 over single-spec's 0.5
        "autopilot-straight": {"dagger": 0.72},  # dagger: (22 - 5) / 8 against sgda-gated's (5 + 3 + 8) / 8
    }
    rule = apply(_table(means))
    assert rule.applied and rule.best == "dagger"
    assert rule.scores["dagger"] == pytest.approx(0.17 / 8)
    assert rule.chosen == ["autopilot-straight"]
    means["autopilot-straight"] = {"dagger": 0.61}  # dagger (11 - 5) / 8 now
    rule = apply(_table(means))
    assert rule.best == "sgda-gated"
    # Three settings lead; the two with the largest smallest difference, largest first.
    assert rule.chosen == ["student-straight", "autopilot-right-frames20"]
    assert [(h["id"], h["setting"], h["baseline"]) for h in rule.hypotheses()] == [
        ("H2a", "student-straight", "ind-props"), ("H2b", "student-straight", "single-spec"),
        ("H2c", "student-straight", "uniform"), ("H2d", "autopilot-right-frames20", "ind-props"),
        ("H2e", "autopilot-right-frames20", "single-spec"), ("H2f", "autopilot-right-frames20", "uniform"),
    ]  # fmt: skip
    assert all(h["method"] == "sgda-gated" and h["metric"] == "outcome_matching" for h in rule.hypotheses())
    shown = "\n".join(lines(rule))
    assert "| student-straight | ind-props 50.0% | 50.0% (+0.0) | 50.0% (+0.0) | 58.0% (+8.0) |" in shown
    assert "M* = sgda-gated; S = student-straight, autopilot-right-frames20." in shown


def test_no_lead_anywhere_leaves_h2_empty() -> None:
    rule = apply(_table({s: {"uniform": 0.6} for s in SETTINGS}))
    assert rule.applied and rule.best == "dagger"  # every method ties: section 2's order decides
    assert rule.chosen == [] and rule.hypotheses() == []
    assert "S = none (H2 is empty)." in "\n".join(lines(rule))


def test_a_method_equal_to_the_best_baseline_does_not_lead() -> None:
    rule = apply(_table({"autopilot-left": {"sgda-dagger": 0.6, "uniform": 0.6}}))
    assert rule.chosen == []


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        (lambda t: t.pop("autopilot-left"), "no committed results"),
        (lambda t: t["autopilot-left"].pop("sgda-gated"), "no sgda-gated"),
        (lambda t: t["autopilot-left"]["uniform"].pop(4), "uniform not on every seed of 0-4"),
    ],
)
def test_an_incomplete_setting_keeps_the_rule_from_naming_anything(damage: object, why: str) -> None:
    table = _table({"autopilot-right": {"dagger": 0.9}})
    damage(table)  # type: ignore[operator]
    rule = apply(table)
    assert not rule.applied and rule.incomplete == {"autopilot-left": why}
    assert rule.best is None and rule.chosen == [] and rule.hypotheses() == []
    shown = "\n".join(lines(rule))
    assert f"| autopilot-left | incomplete: {why} | - | - | - |" in shown
    assert "| autopilot-right | ind-props 50.0% | 90.0% (+40.0) |" in shown  # complete ones are shown
    assert "Not applied: 1 of 8 settings are incomplete" in shown


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 1000), min_size=len(SETTINGS) * 6, max_size=len(SETTINGS) * 6))
def test_the_rule_is_what_section_2_says_on_any_table(values: list[int]) -> None:
    # Means in steps of 0.001, the same on every seed: equal means are equal floats, others far apart.
    learners = (*NEW_METHODS, *BASELINES)
    means = {s: {m: values[6 * i + j] / 1000 for j, m in enumerate(learners)} for i, s in enumerate(SETTINGS)}
    rule = apply({s: {m: dict.fromkeys(range(5), v) for m, v in found.items()} for s, found in means.items()})
    lead = {(s, m): round(means[s][m] - max(means[s][b] for b in BASELINES), 6)
            for s in SETTINGS for m in NEW_METHODS}  # fmt: skip
    score = {m: sum(lead[s, m] for s in SETTINGS) for m in NEW_METHODS}
    best = next(m for m in NEW_METHODS if score[m] >= max(score.values()) - 1e-9)  # ties: the first
    assert rule.best == best
    ahead = sorted((s for s in SETTINGS if lead[s, best] > 0), key=lambda s: -lead[s, best])
    assert sorted(lead[s, best] for s in rule.chosen) == sorted(lead[s, best] for s in ahead[:2])
    assert len(rule.hypotheses()) == 3 * len(rule.chosen)


def test_results_of_another_test_set_do_not_count() -> None:
    results = load(ROOT / "docs" / "results" / "autopilot-right" / "seeds-0-4.json")
    found = h2_rule._seed_values(results)
    assert set(BASELINES) <= set(found) and sorted(found["uniform"]) == [0, 1, 2, 3, 4]
    other = dataclasses.replace(results, config=dataclasses.replace(results.config, test_seed=1))
    assert h2_rule._seed_values(other) == {}


def test_the_command_on_the_committed_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    registered = ROOT / "docs" / "preregistration.json"
    argv = ["--results", str(ROOT / "docs" / "results"), "--preregistration", str(registered), "--check"]
    assert h2_rule.main(argv) == 0
    out = capsys.readouterr().out
    assert all(f"| {s} |" in out for s in SETTINGS) and ("M* =" in out or "Not applied:" in out)
    # A pre-registration naming H2 comparisons the rule does not give fails the check.
    data = json.loads(registered.read_text())
    data["hypotheses"].append({"id": "H2a", "setting": "autopilot-left", "method": "dagger",
                               "baseline": "uniform", "metric": "outcome_matching"})  # fmt: skip
    changed = tmp_path / "preregistration.json"
    changed.write_text(json.dumps(data))
    argv[3] = str(changed)
    assert h2_rule.main(argv) == 1
    assert "names H2 comparisons the rule does not give" in capsys.readouterr().err
    argv[1] = str(tmp_path / "absent")
    assert h2_rule.main(argv) == 2
