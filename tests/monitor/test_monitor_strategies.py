"""The shared Hypothesis strategies draw what they promise."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from sgda_spec import ast
from sgda_spec.monitor.program import lower
from sgda_spec.testing import strategies
from sgda_spec.unparse import unparse

CORE = (ast.Num, ast.Name, ast.Neg, ast.BinOp, ast.Call, ast.BoolLit, ast.Compare, ast.Not, ast.Logic,
        ast.Temporal, ast.TemporalBinary, ast.Step, ast.Interval)


def nodes(node: object) -> list[object]:
    found = [node]
    for name in getattr(node, "__slots__", ()):
        child = getattr(node, name)
        for item in child if isinstance(child, tuple) else (child,):
            if isinstance(item, CORE):
                found.extend(nodes(item))
    return found


@settings(max_examples=100, deadline=None)
@given(strategies.core_formulas(("a", "b"), rtamt=True))
def test_rtamt_formulas_are_core_formulas_rtamt_can_read(formula: ast.Node) -> None:
    assert all(isinstance(n, CORE) for n in nodes(formula))
    assert all(n.op in ("and", "or") for n in nodes(formula) if isinstance(n, ast.Logic))
    assert all(n.op != "unless" for n in nodes(formula) if isinstance(n, ast.TemporalBinary))
    lower([formula])
    unparse(formula, dialect="rtamt")  # raises for what rtamt cannot say


@settings(max_examples=50, deadline=None)
@given(strategies.core_formulas(("a",), future=False, unbounded=False, literals=False))
def test_past_only_bounded_formulas(formula: ast.Node) -> None:
    program = lower([formula])
    assert program.future_horizon() == 0
    for n in nodes(formula):
        assert not isinstance(n, ast.BoolLit)
        if isinstance(n, ast.Temporal | ast.TemporalBinary):
            assert n.interval is not None and n.interval.hi is not None


@settings(max_examples=50, deadline=None)
@given(strategies.traces(("a", "b"), min_length=2, max_length=5))
def test_traces_have_one_length(trace: dict[str, np.ndarray]) -> None:
    assert sorted(trace) == ["a", "b"]
    assert len(trace["a"]) == len(trace["b"]) and 2 <= len(trace["a"]) <= 5
    assert trace["a"].dtype == np.float64 and np.isfinite(trace["a"]).all()


@settings(max_examples=50, deadline=None)
@given(strategies.batches(("a",), min_size=2, max_size=4, min_length=1, max_length=6))
def test_batches_are_padded_to_the_longest_trace(batch: strategies.PaddedBatch) -> None:
    columns, lengths = batch
    assert 2 <= len(lengths) <= 4 and lengths.dtype == np.int64
    assert columns["a"].shape == (len(lengths), lengths.max())
    traces = strategies.unpad(batch)
    assert [len(t["a"]) for t in traces] == lengths.tolist()
    assert all(np.isfinite(t["a"]).all() for t in traces)
