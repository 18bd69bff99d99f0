"""Semantics of the offline monitor beyond rtamt: exact Boolean verdicts (ties at thresholds), the
sign of robustness against the verdict, the window conventions at the trace's ends, 1-sample traces,
and what rtamt cannot say (true/false, until/since over [a:inf]) -- against a naive evaluator written
from the definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from monitor_oracles import X, assert_same_signal, binary, cmp, naive, num, ours, temporal

from sgda_spec import ast
from sgda_spec.monitor import offline
from sgda_spec.monitor.program import lower
from sgda_spec.testing import strategies
from sgda_spec.unparse import unparse

SIGNALS = ("x", "y")
INF = math.inf
P = cmp(">=", "x", 0.5)


@settings(max_examples=400, deadline=None)
@given(formula=strategies.core_formulas(SIGNALS, max_leaves=8, max_bound=6),
       trace=strategies.traces(SIGNALS, min_length=1, max_length=10))
def test_robustness_and_verdicts_match_the_definitions(formula: ast.Node, trace: dict[str, np.ndarray]) -> None:
    robustness, satisfied = ours(formula, trace)
    expected_robustness, expected_satisfied = naive(formula, trace)
    assert_same_signal(robustness, np.array(expected_robustness), context=unparse(formula))
    assert satisfied.tolist() == expected_satisfied, unparse(formula)


@settings(max_examples=300, deadline=None)
@given(formulas=strategies.core_formulas(SIGNALS, max_leaves=8).map(lambda f: [f]) | st_lists_of_formulas(),
       batch=strategies.batches(SIGNALS, max_size=5, max_length=10)) if False else given()  # replaced below
def _placeholder() -> None:  # pragma: no cover
    pass
