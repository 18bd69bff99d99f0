"""The offline monitor against rtamt 0.4.10's offline discrete-time monitor: the whole robustness
signal agrees to 1e-9 with the same infinities, for every operator both support, on random traces
with ties and traces shorter than the windows. Formulas reach rtamt through ``unparse(...,
dialect="rtamt")``; traces have at least 2 samples (rtamt crashes on one)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from monitor_oracles import (
    X,
    Y,
    assert_same_signal,
    binary,
    cmp,
    implies,
    num,
    ours,
    rtamt_robustness,
    temporal,
)

from sgda_spec import ast
from sgda_spec.testing import strategies
from sgda_spec.unparse import unparse

SIGNALS = ("x", "y")
P = cmp(">=", "x", 0.5)
Q = cmp("<", "y", 0.25)

OPERATORS: dict[str, ast.Node] = {
    # predicates and arithmetic
    "x >= 0.5": P, "x > 0.5": cmp(">", "x", 0.5), "x <= 0.5": cmp("<=", "x", 0.5),
    "x < 0.5": cmp("<", "x", 0.5), "x == 0.5": cmp("==", "x", 0.5), "x != 0.5": cmp("!=", "x", 0.5),
    "x >= y": cmp(">=", "x", Y), "0.5 < x": cmp("<", num(0.5), X),
    "x + y": cmp(">", ast.BinOp("+", X, Y), 0.5), "x - y": cmp(">", ast.BinOp("-", X, Y), 0.0),
    "x * y": cmp("<=", ast.BinOp("*", X, Y), 0.25), "x / 2": cmp(">=", ast.BinOp("/", X, num(2)), 0.25),
    "-x": cmp(">", ast.Neg(X), 0.0), "abs": cmp("<", ast.Call("abs", (X,)), 0.5),
    "sqrt": cmp(">", ast.Call("sqrt", (ast.Call("abs", (Y,)),)), 0.5),
    "exp": cmp(">", ast.Call("exp", (X,)), 1.0),
    "pow": cmp("<", ast.Call("pow", (ast.Call("abs", (X,)), num(2))), 0.3),
    # Boolean connectives and constants
    "not": ast.Not(P), "and": ast.Logic("and", P, Q), "or": ast.Logic("or", P, Q), "implies": implies(P, Q),
    "true": ast.Logic("and", P, ast.BoolLit(True)), "false": ast.Logic("or", P, ast.BoolLit(False)),
    # unary temporal operators: unbounded, bounded, point, open-ended, longer than the traces
    **{f"{op}{suffix}": temporal(op, bounds, P)
       for op in ("always", "eventually", "historically", "once")
       for suffix, bounds in (("", None), ("[0:3]", (0, 3)), ("[2:5]", (2, 5)), ("[1:1]", (1, 1)),
                              ("[2:inf]", (2, None)), ("[0:20]", (0, 20)), ("[12:15]", (12, 15)))},
    # binary temporal operators
    **{f"{op}{suffix}": binary(op, bounds, P, Q)
       for op in ("until", "since")
       for suffix, bounds in (("", None), ("[0:3]", (0, 3)), ("[2:4]", (2, 4)), ("[0:0]", (0, 0)),
                              ("[1:1]", (1, 1)), ("[0:20]", (0, 20)))},
    # one-sample operators
    "prev": ast.Step("prev", P), "next": ast.Step("next", P), "rise": ast.Step("rise", P),
    "fall": ast.Step("fall", P), "next next": ast.Step("next", ast.Step("next", P)),
    # nesting
    "(b)": temporal("always", (0, 4), implies(P, temporal("eventually", (0, 2), cmp("<=", "y", 0.2)))),
    "(c)": binary("until", (0, 3), cmp(">", "x", 0.0), cmp(">", "y", 0.75)),
    "(e)": temporal("always", (0, 3), implies(
        temporal("eventually", (0, 2), P),
        ast.Logic("and", temporal("historically", (0, 1), cmp("<=", "y", 0.75)),
                  temporal("eventually", (0, 2), temporal("always", (0, 1), cmp(">=", "y", 0.0)))))),
    "until in since": binary("since", (1, 3), binary("until", None, P, Q), ast.Step("rise", Q)),
    "once of next": temporal("once", (0, 2), ast.Step("next", ast.Not(P))),
}


@pytest.mark.parametrize("formula", OPERATORS.values(), ids=OPERATORS.keys())
@settings(max_examples=15, deadline=None)
@given(trace=strategies.traces(SIGNALS, min_length=2, max_length=9))
def test_every_operator_matches_rtamt(formula: ast.Node, trace: dict[str, np.ndarray]) -> None:
    robustness, _ = ours(formula, trace)
    assert_same_signal(robustness, rtamt_robustness(formula, trace), context=unparse(formula))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=strategies.core_formulas(SIGNALS, max_leaves=7, max_bound=5, rtamt=True),
       trace=strategies.traces(SIGNALS, min_length=2, max_length=10))
def test_random_formulas_match_rtamt(formula: ast.Node, trace: dict[str, np.ndarray]) -> None:
    robustness, _ = ours(formula, trace)
    assert_same_signal(robustness, rtamt_robustness(formula, trace), context=unparse(formula))


def test_long_trace_matches_rtamt_on_the_benchmark_family() -> None:
    rng = np.random.default_rng(7)
    trace = {"x": rng.choice([0.0, 0.5, 1.0], 400) + rng.normal(0, 0.3, 400).round(1),
             "y": rng.uniform(0, 1, 400).round(2)}
    family = [
        temporal("always", None, cmp(">=", "x", 0.5)),
        temporal("always", (0, 100), implies(cmp(">=", "x", 0.5),
                                             temporal("eventually", (0, 10), cmp("<=", "y", 0.2)))),
        binary("until", (0, 50), cmp(">", "x", 0.0), cmp(">", "y", 0.9)),
        temporal("historically", (0, 20), cmp("<", "x", 0.9)),
        temporal("always", (0, 50), implies(
            temporal("eventually", (0, 10), cmp(">=", "x", 0.5)),
            ast.Logic("and", temporal("historically", (0, 5), cmp("<=", "y", 0.8)),
                      temporal("eventually", (0, 20), temporal("always", (0, 5), cmp(">=", "y", 0.1)))))),
        binary("until", None, cmp(">", "x", 0.0), cmp(">", "y", 0.9)),
        binary("since", (3, 60), cmp(">", "x", -0.2), cmp(">", "y", 0.95)),
    ]
    for formula in family:
        expected = rtamt_robustness(formula, trace)
        assert_same_signal(ours(formula, trace)[0], expected, context=unparse(formula))


# --- sampling period ----------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formula=strategies.core_formulas(SIGNALS, max_leaves=5, max_bound=4, period=0.1, rtamt=True),
       trace=strategies.traces(SIGNALS, min_length=2, max_length=8))
def test_bounds_in_seconds_at_period_a_tenth_match_rtamt(formula: ast.Node,
                                                         trace: dict[str, np.ndarray]) -> None:
    robustness, _ = ours(formula, trace, period=0.1)
    assert_same_signal(robustness, rtamt_robustness(formula, trace, period=0.1), context=unparse(formula))


def test_a_program_for_period_a_tenth_counts_bounds_in_samples() -> None:
    trace = {"x": np.array([0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), "y": np.zeros(8)}
    seconds = temporal("eventually", (0.3, 0.5), cmp(">", "x", 0.5))
    samples = temporal("eventually", (3, 5), cmp(">", "x", 0.5))
    by_seconds, verdict_seconds = ours(seconds, trace, period=0.1)
    by_samples, verdict_samples = ours(samples, trace)
    np.testing.assert_array_equal(by_seconds, by_samples)
    np.testing.assert_array_equal(verdict_seconds, verdict_samples)
    assert verdict_seconds.tolist() == [True, True, False, False, False, False, False, False]

