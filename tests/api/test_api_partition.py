"""The weighted semantic partition: cells, weights, classification, cell robustness, coverage."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sgda_spec
from sgda_spec import ast
from sgda_spec.testing import strategies as sst
from sgda_spec.unparse import format_number, unparse

SIGNALS = ("x", "y", "z")


def spec_of(formulas: list[str], weights: list[float | None],
            signals: tuple[str, ...] = SIGNALS) -> sgda_spec.Spec:
    lines = [f"signal {s}: float" for s in signals]
    for i, (formula, weight) in enumerate(zip(formulas, weights, strict=True)):
        weight_text = "" if weight is None else f" weight {format_number(weight)}"
        lines.append(f"property p{i}{weight_text}: {formula}")
    return sgda_spec.parse_spec("\n".join(lines) + "\n")


def many(count: int) -> sgda_spec.Spec:
    return spec_of([f"always (x > {i})" for i in range(count)], [None] * count, ("x",))


def test_appendix_weights() -> None:
    # The paper lists A∧B, ¬A∧B, A∧¬B, ¬A∧¬B = 0.06, 0.54, 0.04, 0.36; our index sets bit i iff
    # property i holds, so A∧B is cell 3, ¬A∧B cell 2, A∧¬B cell 1 and ¬A∧¬B cell 0.
    spec = sgda_spec.parse_spec("signal collided: bool\nsignal speed: float\n"
                                "property A weight 0.1: always not collided\n"
                                "property B weight 0.6: always (speed <= 13.9)\n")
    partition = spec.partition
    assert len(partition) == 4
    by_label = {cell.label: cell.weight for cell in partition}
    assert by_label == pytest.approx({"A ∧ B": 0.06, "¬A ∧ B": 0.54, "A ∧ ¬B": 0.04, "¬A ∧ ¬B": 0.36},
                                     abs=1e-15)
    assert [c.label for c in partition] == ["¬A ∧ ¬B", "A ∧ ¬B", "¬A ∧ B", "A ∧ B"]
    assert partition.weights() == pytest.approx([0.36, 0.04, 0.54, 0.06], abs=1e-15)
    assert partition[3].holds == (True, True)
    assert partition.cell({"A": False, "B": True}).index == 2


def test_cell_views() -> None:
    spec = spec_of(["always (x > 0)", "eventually (y <= 1)"], [0.25, None])
    cell = spec.partition[1]
    assert cell == sgda_spec.Cell(index=1, holds=(True, False), label="p0 ∧ ¬p1",
                                  formula="(always (x > 0)) and not (eventually (y <= 1))", weight=0.25 * 0.5)
    assert spec.partition[-1].index == 3
    with pytest.raises(IndexError, match="cell index 4 out of range for 4 cells"):
        spec.partition[4]
    with pytest.raises(TypeError):
        spec.partition[1.0]  # type: ignore[index]
    with pytest.raises(KeyError, match=r"unknown \['q'\], missing \['p1'\]"):
        spec.partition.cell({"p0": True, "q": False})


def test_cell_robustness_and_classify_by_hand() -> None:
    spec = spec_of(["always (x > 0)", "always (y > 0)"], [None, None])
    robustness = np.array([[1.0, -2.0], [0.5, 0.25], [-1.0, -3.0]])
    satisfied = robustness > 0
    partition = spec.partition
    assert partition.classify(satisfied).tolist() == [1, 3, 0]
    assert partition.cell_robustness(robustness, 1).tolist() == [1.0, -0.25, -1.0]
    assert partition.cell_robustness(robustness, partition[0]).tolist() == [-1.0, -0.5, 1.0]
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        partition.classify(satisfied[:, :1])
    with pytest.raises(TypeError, match="Boolean verdicts"):
        partition.classify(robustness)


def test_coverage_counts_targets_and_flags() -> None:
    spec = spec_of(["always (x > 0)", "always (y > 0)"], [0.1, 0.6])
    cells = np.array([3, 3, 2, 2, 2, 2, 2, 0, 0, 0])
    coverage = spec.partition.coverage(cells, min_per_cell=2)
    rows = list(coverage)
    assert [(r.cell.index, r.count) for r in rows] == [(0, 3), (1, 0), (2, 5), (3, 2)]
    assert [r.target for r in rows] == pytest.approx([3.6, 2.0, 5.4, 2.0])
    assert [(r.empty, r.short, r.under) for r in rows] == [
        (False, False, True), (True, True, True), (False, False, True), (False, False, False)]
    assert rows[2].fraction == 0.5
    summary = (coverage.covered, coverage.empty, coverage.short, coverage.under, coverage.ok)
    assert summary == (3, 1, 1, 3, False)
    assert coverage.counts().tolist() == [3, 0, 5, 2]
    assert [r.cell.index for r in coverage.nonempty()] == [0, 2, 3]
    assert spec.partition.coverage(cells).ok
    with pytest.raises(ValueError, match="min_per_cell"):
        spec.partition.coverage(cells, min_per_cell=-1)
    with pytest.raises(IndexError):
        spec.partition.coverage(np.array([4]))


def test_sixty_two_properties_stay_lazy() -> None:
    spec = many(62)
    partition = spec.partition
    assert len(partition) == 2**62 == partition.size
    last = partition[2**62 - 1]
    assert last.weight == 0.5**62 and last.label.startswith("p0 ∧ p1 ∧ ")
    assert partition[2**61].label.endswith("¬p60 ∧ p61")
    assert [c.index for c in itertools.islice(partition, 3)] == [0, 1, 2]
    satisfied = np.zeros((2, 62), dtype=bool)
    satisfied[0] = True
    satisfied[1, 61] = True
    cells = partition.classify(satisfied)
    assert cells.dtype == np.int64 and cells.tolist() == [2**62 - 1, 2**61]
    coverage = partition.coverage(cells, min_per_cell=1)
    assert (coverage.covered, coverage.empty, coverage.short) == (2, 2**62 - 2, 2**62 - 2)
    assert coverage[2**61].count == 1
    for refused in (partition.weights, coverage.counts):
        with pytest.raises(ValueError, match="2\\*\\*62 cells"):
            refused()
    robustness = np.where(satisfied, 1.0, -1.0)
    assert partition.cell_robustness(robustness, 2**61).tolist() == [-1.0, 1.0]


def test_beyond_sixty_two_properties() -> None:
    partition = many(63).partition
    assert partition.size == 2**63
    with pytest.raises(OverflowError):
        len(partition)
    cells = partition.classify(np.ones((1, 63), dtype=bool))
    assert cells.dtype == object and cells[0] == 2**63 - 1
    assert partition.coverage(cells)[2**63 - 1].count == 1


def test_no_properties_is_one_cell() -> None:
    spec = sgda_spec.parse_spec("signal x: float\n")
    (cell,) = list(spec.partition)
    assert (cell.label, cell.formula, cell.weight) == ("true", "true", 1.0)
    ev = spec.evaluate({"x": np.ones(3)})
    assert ev.cells.tolist() == [0]
    assert spec.partition.cell_robustness(ev.robustness, 0).tolist() == [math.inf]


@st.composite
def random_specs(draw: st.DrawFn) -> tuple[sgda_spec.Spec, tuple[str, ...]]:
    signals = tuple(draw(st.lists(st.sampled_from(SIGNALS), min_size=1, max_size=3, unique=True)))
    count = draw(st.integers(1, 8))
    formulas: list[ast.Node] = draw(st.lists(sst.core_formulas(signals, max_leaves=4), min_size=count,
                                             max_size=count))
    weights = draw(st.lists(st.one_of(st.none(), st.floats(0.001, 0.999)), min_size=count, max_size=count))
    return spec_of([unparse(f) for f in formulas], weights, signals), signals


@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_partition_is_exclusive_exhaustive_and_cell_formulas_mean_what_they_say(data: st.DataObject) -> None:
    spec, signals = data.draw(random_specs())
    partition = spec.partition
    count = len(spec.properties)
    traces = data.draw(st.lists(sst.traces(signals, max_length=8), min_size=1, max_size=6))
    ev = spec.evaluate(traces)

    # Exhaustive and exclusive: every trace's verdicts match exactly one cell, its own.
    bits = (np.arange(partition.size)[:, None] >> np.arange(count)) & 1
    matches = (ev.satisfied[:, None, :] == bits[None, :, :].astype(bool)).all(axis=2)
    assert matches.sum(axis=1).tolist() == [1] * len(traces)
    assert np.argmax(matches, axis=1).tolist() == ev.cells.tolist()

    weights = partition.weights()
    assert abs(math.fsum(weights) - 1.0) <= 1e-12
    assert [c.weight for c in partition] == weights.tolist()  # the same products, bit for bit

    # Each cell's own formula, compiled as a property of the same spec and monitored, holds exactly on
    # the traces in that cell; its robustness is the cell robustness.
    chosen = sorted(set(ev.cells.tolist()) | set(data.draw(
        st.lists(st.integers(0, partition.size - 1), max_size=4))))
    cell_text = spec_of([partition[c].formula for c in chosen], [None] * len(chosen), signals)
    ev_cells = cell_text.evaluate(traces)
    for column, c in enumerate(chosen):
        assert ev_cells.satisfied[:, column].tolist() == (ev.cells == c).tolist()
        robustness = partition.cell_robustness(ev.robustness, c)
        assert ev_cells.robustness[:, column].tolist() == robustness.tolist()
        decided = robustness != 0
        assert ((robustness > 0) == (ev.cells == c))[decided].all()
