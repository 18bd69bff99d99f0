"""Batches: a ragged padded batch gives each trace exactly what it gives alone (padding never leaks in),
``run_at_zero`` is ``run``'s column 0 bit for bit, output selection, results the caller owns, and
bad input reported as ``TraceError``."""

from __future__ import annotations

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from monitor_oracles import binary, cmp, implies, temporal

from sgda_spec import ast
from sgda_spec.errors import TraceError
from sgda_spec.monitor import offline
from sgda_spec.monitor.program import Program, lower
from sgda_spec.testing import strategies

SIGNALS = ("x", "y")
P = cmp(">=", "x", 0.5)
Q = cmp("<", "y", 0.25)
formula_lists = st.lists(strategies.core_formulas(SIGNALS, max_leaves=8, max_bound=6), min_size=1, max_size=4)


def assert_identical(a: np.ndarray, b: np.ndarray) -> None:
    """Equal bit for bit where it matters: the same values, infinities and NaNs."""
    np.testing.assert_array_equal(a, b, strict=True)


def run_alone(program: Program, trace: dict[str, np.ndarray]) -> offline.Result:
    length = len(next(iter(trace.values())))
    return offline.run(program, {k: v[None, :] for k, v in trace.items()}, np.array([length]))


@settings(max_examples=120, deadline=None)
@given(formulas=formula_lists, batch=strategies.batches(SIGNALS, max_size=5, max_length=10))
def test_each_trace_of_a_ragged_batch_gets_what_it_gets_alone(formulas: list[ast.Node],
                                                            batch: strategies.PaddedBatch) -> None:
    program = lower(formulas)
    together = offline.run(program, *batch)
    for k, trace in enumerate(strategies.unpad(batch)):
        alone = run_alone(program, trace)
        length = int(batch[1][k])
        for j in range(len(formulas)):
            assert_identical(together.robustness[j][k, :length], alone.robustness[j][0])
            assert_identical(together.satisfied[j][k, :length], alone.satisfied[j][0])


@settings(max_examples=120, deadline=None)
@given(formulas=formula_lists, batch=strategies.batches(SIGNALS, max_size=5, max_length=10))
def test_run_at_zero_is_column_zero_of_run(formulas: list[ast.Node], batch: strategies.PaddedBatch) -> None:
    program = lower(formulas)
    full = offline.run(program, *batch)
    robustness, satisfied = offline.run_at_zero(program, *batch)
    assert robustness.shape == satisfied.shape == (len(batch[1]), len(formulas))
    for j in range(len(formulas)):
        assert_identical(robustness[:, j], full.robustness[j][:, 0])
        assert_identical(satisfied[:, j], full.satisfied[j][:, 0])


@st.composite
def signal_windows(draw: st.DrawFn) -> ast.Node:
    """``always``/``eventually`` of a possibly negated comparison of a signal with a constant, either
    side: the shape ``run_at_zero`` answers with one min or max per row."""
    op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
    constant = draw(strategies.values())
    node = cmp(op, "x", constant) if draw(st.booleans()) else cmp(op, ast.Num(constant), ast.Name("y"))
    for _ in range(draw(st.integers(0, 3))):
        node = ast.Not(node)
    lo = draw(st.integers(0, 4))
    hi = draw(st.one_of(st.none(), st.integers(lo, 12)))
    bounds = draw(st.sampled_from([None, (lo, hi)]))
    return temporal(draw(st.sampled_from(["always", "eventually"])), bounds, node)


@settings(max_examples=150, deadline=None)
@given(formulas=st.lists(signal_windows(), min_size=1, max_size=4),
       batch=strategies.batches(SIGNALS, max_size=5, max_length=10), infinities=st.data())
def test_run_at_zero_of_a_signal_window_is_column_zero_of_run(formulas: list[ast.Node],
                                                              batch: strategies.PaddedBatch,
                                                              infinities: st.DataObject) -> None:
    # Padding holds NaN and infinities; values ties with the constants, and some infinities too.
    for column in batch[0].values():
        infinite = infinities.draw(hnp.arrays(bool, column.shape))
        column[infinite] = infinities.draw(st.sampled_from([np.inf, -np.inf]))
    program = lower(formulas)
    full = offline.run(program, *batch)
    robustness, satisfied = offline.run_at_zero(program, *batch)
    for j in range(len(formulas)):
        assert_identical(robustness[:, j], full.robustness[j][:, 0])
        assert_identical(satisfied[:, j], full.satisfied[j][:, 0])


def test_run_at_zero_of_a_signal_window_with_nan_takes_the_general_path() -> None:
    # max(x) is NaN here, yet not all samples satisfy not (x >= 0.5): the verdict needs every sample.
    program = lower([temporal("always", None, ast.Not(cmp(">=", "x", 0.5)))])
    signals = {"x": np.array([[np.nan, 1.0], [np.nan, 0.0]]), "y": np.zeros((2, 2))}
    full = offline.run(program, signals, np.array([2, 2]))
    robustness, satisfied = offline.run_at_zero(program, signals, np.array([2, 2]))
    assert satisfied[:, 0].tolist() == full.satisfied[0][:, 0].tolist() == [False, True]
    assert_identical(robustness[:, 0], full.robustness[0][:, 0])


BENCHMARK_FAMILY = [
    temporal("always", None, cmp(">=", "x", 0.5)),
    temporal("always", (0, 100), implies(P, temporal("eventually", (0, 10), cmp("<=", "y", 0.2)))),
    binary("until", (0, 50), cmp(">", "x", 0.0), cmp(">", "y", 0.9)),
    temporal("historically", (0, 20), cmp("<", "x", 0.9)),
    binary("until", None, P, Q),
    binary("since", (2, None), P, Q),
    temporal("once", None, ast.Step("rise", Q)),
]


def test_large_batches_run_in_chunks_with_the_same_results() -> None:
    # 400 x 300 samples is several chunks of rows, and 3,000 samples is past the length from which
    # unbounded until and since use the blocked scan.
    rng = np.random.default_rng(3)
    for n, width in ((400, 300), (3, 3000)):
        lengths = rng.integers(1, width + 1, n)
        lengths[0] = width
        signals = {"x": rng.choice([0.0, 0.5, 1.0], (n, width)), "y": rng.uniform(0, 1, (n, width)).round(1)}
        program = lower(BENCHMARK_FAMILY)
        together = offline.run(program, signals, lengths)
        at_zero = offline.run_at_zero(program, signals, lengths)
        for k in rng.choice(n, 3, replace=False):
            trace = {name: column[k, : lengths[k]] for name, column in signals.items()}
            alone = run_alone(program, trace)
            for j in range(len(BENCHMARK_FAMILY)):
                assert_identical(together.robustness[j][k, : lengths[k]], alone.robustness[j][0])
                assert_identical(together.satisfied[j][k, : lengths[k]], alone.satisfied[j][0])
                assert at_zero[0][k, j] == alone.robustness[j][0, 0]
                assert at_zero[1][k, j] == alone.satisfied[j][0, 0]


def test_outputs_selects_and_orders_results() -> None:
    program = lower([P, Q, ast.Logic("and", P, Q)])
    signals = {"x": np.array([[0.0, 1.0]]), "y": np.array([[0.0, 1.0]])}
    everything = offline.run(program, signals, np.array([2]))
    chosen = offline.run(program, signals, np.array([2]), outputs=[2, 0])
    assert len(chosen.robustness) == len(chosen.satisfied) == 2
    assert_identical(chosen.robustness[0], everything.robustness[2])
    assert_identical(chosen.satisfied[1], everything.satisfied[0])
    with pytest.raises(IndexError, match="output 3 out of range"):
        offline.run(program, signals, np.array([2]), outputs=[3])


def test_results_share_no_memory_with_each_other_or_the_inputs() -> None:
    x = np.array([[0.0, 1.0, 0.5]])
    point = temporal("always", (0, 0), P)  # a width-1 window: internally a view of its operand
    program = lower([P, P, point, ast.Step("prev", P)])
    result = offline.run(program, {"x": x}, np.array([3]))
    arrays = [*result.robustness, *result.satisfied, x]
    for i, a in enumerate(arrays):
        for b in arrays[i + 1:]:
            assert not np.shares_memory(a, b)
    for a in arrays[:-1]:
        assert a.flags.c_contiguous and a.flags.writeable and a.shape == (1, 3)
    assert result.robustness[0].dtype == np.float64 and result.satisfied[0].dtype == np.bool_


def test_a_program_reading_no_signal_takes_the_width_from_the_batch() -> None:
    program = lower([ast.BoolLit(True), temporal("eventually", None, ast.BoolLit(False))])
    result = offline.run(program, {"unused": np.zeros((2, 4))}, np.array([4, 2]))
    assert result.robustness[0].shape == (2, 4)
    assert result.satisfied[1][:, 0].tolist() == [False, False]
    assert offline.run(program, {}, np.array([3])).robustness[0].shape == (1, 3)


def test_integer_and_boolean_columns_are_read_as_floats() -> None:
    program = lower([cmp(">", "x", 0.5)])
    result = offline.run(program, {"x": np.array([[0, 1]], dtype=np.int32)}, np.array([2]))
    assert result.robustness[0].tolist() == [[-0.5, 0.5]]
    result = offline.run(program, {"x": np.array([[True, False]])}, [2])
    assert result.satisfied[0].tolist() == [[True, False]]


@pytest.mark.parametrize(("signals", "lengths", "message"), [
    ({"y": np.zeros((1, 3))}, [3], "signal 'x': the batch has no such signal"),
    ({"x": np.zeros(3)}, [3], r"signal 'x': expected a padded batch of shape \(1, T\), got \(3,\)"),
    ({"x": np.zeros((2, 3))}, [3], r"expected a padded batch of shape \(1, T\), got \(2, 3\)"),
    ({"x": np.zeros((1, 3))}, [4], "trace 0 has length 4; lengths must be 1..3"),
    ({"x": np.zeros((2, 3))}, [3, 0], "trace 1 has length 0; lengths must be 1..3"),
    ({"x": np.zeros((1, 3))}, [3.0], "lengths must be a 1-D integer array"),
    ({"x": np.zeros((1, 3))}, [[3]], "lengths must be a 1-D integer array"),
    ({"x": np.zeros((1, 0))}, [1], "at least one sample"),
    ({"x": np.array([["a", "b"]])}, [2], "signal 'x': values must be real numbers"),
])
def test_bad_batches_raise_trace_errors(signals: dict[str, np.ndarray], lengths: list[float],
                                        message: str) -> None:
    program = lower([temporal("always", None, P)])
    with pytest.raises(TraceError, match=message):
        offline.run(program, signals, np.array(lengths))
    with pytest.raises(TraceError, match=message):
        offline.run_at_zero(program, signals, np.array(lengths))


def test_a_missing_signal_is_named_with_the_signals_there_are() -> None:
    with pytest.raises(TraceError) as caught:
        offline.run(lower([P]), {"y": np.zeros((1, 2)), "z": np.zeros((1, 2))}, np.array([2]))
    assert str(caught.value) == ("signal 'x': the batch has no such signal\n"
                                 "  hint: signals in the batch: 'y', 'z'")


def test_an_empty_batch_gives_empty_results() -> None:
    program = lower([temporal("always", (0, 2), P)])
    result = offline.run(program, {"x": np.zeros((0, 5))}, np.zeros(0, dtype=np.int64))
    assert result.robustness[0].shape == (0, 5)
    robustness, satisfied = offline.run_at_zero(program, {"x": np.zeros((0, 5))}, np.zeros(0, dtype=np.int64))
    assert robustness.shape == satisfied.shape == (0, 1)
