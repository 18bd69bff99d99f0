"""Oracles for the monitor tests (a helper module, not collected): rtamt 0.4.10's offline
discrete-time monitor, and a naive evaluator written straight from the definitions, one sample and one
window at a time, for what rtamt cannot say (true/false, until/since over [a:inf] with a > 0, a
1-sample trace) and for the Boolean verdicts, which rtamt does not compute."""

from __future__ import annotations

import functools
import logging
import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from sgda_spec import ast
from sgda_spec.monitor import offline
from sgda_spec.monitor.program import lower
from sgda_spec.unparse import unparse

with warnings.catch_warnings():
    # antlr4, which rtamt imports, imports the deprecated typing.io.
    warnings.simplefilter("ignore", DeprecationWarning)
    import rtamt

# rtamt logs a warning for every implicitly declared name; we declare all of them, but keep it quiet.
logging.getLogger().setLevel(logging.ERROR)

INF = math.inf


def rtamt_robustness(formula: ast.Node, trace: Mapping[str, np.ndarray], *,
                     period: float = 1.0) -> np.ndarray:
    """rtamt's offline robustness signal. Needs at least 2 samples (rtamt crashes on one)."""
    length = len(next(iter(trace.values())))
    assert length >= 2, "rtamt 0.4.10 crashes on a 1-sample trace"
    spec = _rtamt_spec(unparse(formula, dialect="rtamt"), tuple(sorted(trace)), period)
    data: dict[str, list[float]] = {"time": [k * period for k in range(length)]}
    data.update({name: [float(v) for v in column] for name, column in trace.items()})
    return np.array([value for _, value in spec.evaluate(data)], dtype=np.float64)


@functools.lru_cache(maxsize=256)
def _rtamt_spec(text: str, names: tuple[str, ...], period: float) -> Any:
    # Parsing dominates rtamt's cost on short traces; a parsed spec evaluates any number of traces.
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    if period != 1.0:
        milliseconds = round(period * 1000)
        assert math.isclose(milliseconds, period * 1000), "periods in whole milliseconds only"
        spec.set_sampling_period(milliseconds, "ms", 0.1)
    spec.spec = text
    spec.parse()
    return spec


def ours(formula: ast.Node, trace: Mapping[str, np.ndarray], *,
         period: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Our offline robustness and verdict signals for one trace."""
    program = lower([formula], period=period)
    length = len(next(iter(trace.values())))
    result = offline.run(program, {k: np.asarray(v, dtype=float)[None, :] for k, v in trace.items()},
                         np.array([length]))
    return result.robustness[0][0], result.satisfied[0][0]


def assert_same_signal(got: np.ndarray, expected: np.ndarray, *, context: object = "") -> None:
    """The same robustness signal: equal length, the same infinities, finite values within 1e-9."""
    got, expected = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    assert got.shape == expected.shape, (got.shape, expected.shape, context)
    assert np.array_equal(np.isposinf(got), np.isposinf(expected)), (got, expected, context)
    assert np.array_equal(np.isneginf(got), np.isneginf(expected)), (got, expected, context)
    assert np.array_equal(np.isnan(got), np.isnan(expected)), (got, expected, context)
    finite = np.isfinite(expected)
    np.testing.assert_allclose(got[finite], expected[finite], rtol=1e-9, atol=1e-9, err_msg=str(context))


# --- the naive evaluator ----------------------------------------------------------------------------

def naive(formula: ast.Node, trace: Mapping[str, np.ndarray], *,
          period: float = 1.0) -> tuple[list[float], list[bool]]:
    """Robustness and verdict at every sample, each computed from the definition on its own."""
    length = len(next(iter(trace.values())))
    return _Naive(trace, length, period).formula(formula)


class _Naive:
    def __init__(self, trace: Mapping[str, np.ndarray], length: int, period: float) -> None:
        self.trace = {k: np.asarray(v, dtype=np.float64) for k, v in trace.items()}
        self.n = length
        self.period = period

    def value(self, node: ast.Node) -> np.ndarray:
        # Arithmetic is numpy's on whole columns, as in the monitor: this oracle checks the logic.
        with np.errstate(all="ignore"):
            match node:
                case ast.Num(value=v):
                    return np.full(self.n, v)
                case ast.Name(id=name):
                    return self.trace[name]
                case ast.Neg(operand=a):
                    return -self.value(a)
                case ast.BinOp(op=op, left=a, right=b):
                    x, y = self.value(a), self.value(b)
                    return {"+": x + y, "-": x - y, "*": x * y, "/": x / y}[op]
                case ast.Call(func="pow", args=(a, b)):
                    return np.power(self.value(a), self.value(b))
                case ast.Call(func=func, args=(a,)):
                    return {"abs": np.abs, "sqrt": np.sqrt, "exp": np.exp}[func](self.value(a))
        raise TypeError(node)

    def samples(self, interval: ast.Interval | None) -> tuple[int, int]:
        if interval is None:
            return 0, self.n  # "unbounded": no window reaches further than the trace
        assert isinstance(interval.lo, ast.Num)
        lo = round(interval.lo.value / self.period)
        if interval.hi is None:
            return lo, self.n
        assert isinstance(interval.hi, ast.Num)
        return lo, round(interval.hi.value / self.period)

    def formula(self, node: ast.Node) -> tuple[list[float], list[bool]]:
        n = self.n
        match node:
            case ast.BoolLit(value=v):
                return [INF if v else -INF] * n, [v] * n
            case ast.Compare(op=op, left=a, right=b):
                x, y = self.value(a), self.value(b)
                rob = {">=": x - y, ">": x - y, "<=": y - x, "<": y - x, "==": -np.abs(x - y),
                       "!=": np.abs(x - y)}[op]
                sat = {">=": x >= y, ">": x > y, "<=": x <= y, "<": x < y, "==": x == y, "!=": x != y}[op]
                return [float(r) for r in rob], [bool(s) for s in sat]
            case ast.Not(operand=a):
                rob, sat = self.formula(a)
                return [-r for r in rob], [not s for s in sat]
            case ast.Logic(op=op, left=a, right=b):
                (ra, sa), (rb, sb) = self.formula(a), self.formula(b)
                pairs, verdicts = zip(ra, rb, strict=True), zip(sa, sb, strict=True)
                if op == "and":
                    return [min(p, q) for p, q in pairs], [p and q for p, q in verdicts]
                assert op == "or"
                return [max(p, q) for p, q in pairs], [p or q for p, q in verdicts]
            case ast.Temporal(op=op, interval=interval, operand=a):
                rob, sat = self.formula(a)
                lo, hi = self.samples(interval)
                future = op in ("always", "eventually")
                out_rob, out_sat = [], []
                for t in range(n):
                    if future:
                        window = range(t + lo, min(t + hi, n - 1) + 1)
                    else:
                        window = range(max(t - hi, 0), t - lo + 1)
                    if op in ("always", "historically"):
                        out_rob.append(min((rob[j] for j in window), default=INF))
                        out_sat.append(all(sat[j] for j in window))
                    else:
                        out_rob.append(max((rob[j] for j in window), default=-INF))
                        out_sat.append(any(sat[j] for j in window))
                return out_rob, out_sat
            case ast.TemporalBinary(op=op, interval=interval, left=a, right=b):
                (rl, sl), (rr, sr) = self.formula(a), self.formula(b)
                lo, hi = self.samples(interval)
                out_rob, out_sat = [], []
                for t in range(n):
                    best, holds = -INF, False
                    for d in range(lo, hi + 1):
                        j = t + d if op == "until" else t - d
                        if not 0 <= j < n:
                            continue
                        between = range(t, j) if op == "until" else range(j + 1, t + 1)
                        best = max(best, min([rr[j]] + [rl[k] for k in between]))
                        holds = holds or (sr[j] and all(sl[k] for k in between))
                    out_rob.append(best)
                    out_sat.append(holds)
                return out_rob, out_sat
            case ast.Step(op=op, operand=a):
                rob, sat = self.formula(a)
                if op == "next":
                    return [*rob[1:], INF], [*sat[1:], True]
                if op == "prev":
                    return [INF, *rob[:-1]], [True, *sat[:-1]]
                if op == "rise":
                    before_rob, before_sat = [-INF, *rob[:-1]], [False, *sat[:-1]]
                    return ([min(-p, r) for p, r in zip(before_rob, rob, strict=True)],
                            [s and not p for p, s in zip(before_sat, sat, strict=True)])
                assert op == "fall"
                before_rob, before_sat = [INF, *rob[:-1]], [True, *sat[:-1]]
                return ([min(p, -r) for p, r in zip(before_rob, rob, strict=True)],
                        [p and not s for p, s in zip(before_sat, sat, strict=True)])
        raise TypeError(f"not a core formula: {node!r}")


# --- formula shorthands -----------------------------------------------------------------------------

X, Y = ast.Name("x"), ast.Name("y")


def num(value: float) -> ast.Num:
    return ast.Num(float(value))


def cmp(op: ast.CompareOp, left: ast.Node | str, right: ast.Node | float) -> ast.Node:
    lhs = ast.Name(left) if isinstance(left, str) else left
    rhs = num(right) if isinstance(right, int | float) else right
    return ast.Compare(op, lhs, rhs)


def interval(lo: float, hi: float | None) -> ast.Interval:
    return ast.Interval(num(lo), None if hi is None else num(hi))


def temporal(op: ast.TemporalOp, bounds: tuple[float, float | None] | None, operand: ast.Node) -> ast.Node:
    return ast.Temporal(op, None if bounds is None else interval(*bounds), operand)


def binary(op: ast.TemporalBinaryOp, bounds: tuple[float, float | None] | None, left: ast.Node,
           right: ast.Node) -> ast.Node:
    return ast.TemporalBinary(op, None if bounds is None else interval(*bounds), left, right)


def implies(a: ast.Node, b: ast.Node) -> ast.Node:
    return ast.Logic("or", ast.Not(a), b)
