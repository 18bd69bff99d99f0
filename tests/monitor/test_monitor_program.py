"""Lowering core formulas into a ``Program``: hash-consing, bounds in samples for a period, horizons."""

from __future__ import annotations

import dataclasses
import pickle

import pytest
from monitor_oracles import binary, cmp, temporal

from sgda_spec import ast
from sgda_spec.errors import SpecValueError
from sgda_spec.monitor.program import Const, Predicate, Until, Window, future_horizons, lower

P = cmp(">=", "x", 0.5)
Q = cmp("<", "y", 0.25)


def test_equal_sub_formulas_are_computed_once() -> None:
    shared = temporal("eventually", (0, 3), P)
    program = lower([ast.Logic("and", shared, Q), ast.Logic("or", shared, ast.Not(shared))])
    assert sum(isinstance(op, Window) for op in program.ops) == 1
    assert sum(isinstance(op, Predicate) for op in program.ops) == 2
    assert program.signals == ("x", "y")
    assert lower([P, P]).outputs[0] == lower([P, P]).outputs[1]


def test_bounds_become_samples_of_the_period() -> None:
    program = lower([temporal("always", (0.3, 0.5), P), binary("since", (0.1, None), P, Q)], period=0.1)
    window = program.ops[program.outputs[0]]
    since = program.ops[program.outputs[1]]
    assert isinstance(window, Window) and (window.lo, window.hi) == (3, 5)
    assert isinstance(since, Until) and (since.op, since.lo, since.hi) == ("since", 1, None)


def test_a_bound_off_the_period_names_both() -> None:
    message = r"interval bound 0\.15 is not a multiple of the sampling period 0\.1"
    with pytest.raises(SpecValueError, match=message):
        lower([temporal("eventually", (0, 0.15), P)], period=0.1)


@pytest.mark.parametrize("period", [0.0, -1.0, float("inf"), float("nan")])
def test_the_period_must_be_positive_and_finite(period: float) -> None:
    with pytest.raises(ValueError, match="sampling period must be positive and finite"):
        lower([P], period=period)


def test_future_horizons() -> None:
    program = lower([
        P,
        temporal("always", (0, 4), ast.Step("next", P)),
        binary("until", (1, 3), temporal("eventually", (0, 2), P), Q),
        temporal("historically", (0, 9), temporal("eventually", (0, 2), P)),
        temporal("always", None, P),
    ])
    assert [program.future_horizon(k) for k in range(5)] == [0, 5, 5, 2, None]
    assert program.future_horizon() is None


def test_every_op_has_a_horizon() -> None:
    inner = temporal("eventually", (0, 2), P)
    program = lower([temporal("historically", (0, 9), inner), ast.Step("next", inner),
                     temporal("always", None, P)])
    by_op = dict(zip(program.ops, program.horizons, strict=True))
    assert program.horizons == future_horizons(program.ops)
    assert by_op[program.ops[program.outputs[0]]] == 2  # past windows add no look-ahead
    assert by_op[program.ops[program.outputs[1]]] == 3
    assert by_op[program.ops[program.outputs[2]]] is None
    assert all(h == 0 for op, h in by_op.items() if isinstance(op, Predicate))


def test_horizons_follow_the_ops_through_replace_and_pickle() -> None:
    program = lower([temporal("always", (0, 4), P)])
    other = lower([temporal("eventually", (0, 7), P), P])
    replaced = dataclasses.replace(program, ops=other.ops, outputs=other.outputs)
    assert replaced.horizons == other.horizons and replaced.future_horizon(0) == 7
    assert replaced == other  # horizons are derived, not compared
    assert pickle.loads(pickle.dumps(program)).horizons == program.horizons


def test_signed_zero_constants_are_not_merged() -> None:
    # x / -0.0 is -inf; were -0.0 merged with a 0.0 elsewhere in the program it would be +inf.
    divided = cmp(">", ast.BinOp("/", ast.Name("x"), ast.Num(-0.0)), 1.0)
    program = lower([cmp(">", "x", 0.0), divided])
    constants = [op.value for op in program.ops if isinstance(op, Const)]
    assert [str(v) for v in constants] == ["0.0", "-0.0", "1.0"]


@pytest.mark.parametrize("bad", [2, -1, 1.5])
def test_every_back_end_refuses_an_output_the_program_does_not_have(bad: float) -> None:
    from sgda_spec.monitor import offline, online, torch_backend

    program = lower([P, Q])
    message = rf"output {bad!r} out of range for a program with 2 outputs"
    signals, lengths = {"x": [[0.0, 1.0]], "y": [[0.0, 1.0]]}, [2]
    with pytest.raises(IndexError, match=message):
        offline.run(program, signals, lengths, outputs=[0, bad])  # type: ignore[list-item]
    with pytest.raises(IndexError, match=message):
        torch_backend.run(program, signals, lengths, outputs=[bad])  # type: ignore[list-item]
    with pytest.raises(IndexError, match=message):
        torch_backend.TorchMonitor(program, bad)  # type: ignore[arg-type]
    with pytest.raises(IndexError, match=message):
        online.OnlineMonitor(program, bad)  # type: ignore[arg-type]
