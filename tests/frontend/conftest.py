"""Shared fixtures for the language front-end tests: rtamt as the reference parser."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import pytest

with warnings.catch_warnings():
    # antlr4, which rtamt uses, imports the deprecated typing.io; pytest turns that into an error.
    warnings.simplefilter("ignore", DeprecationWarning)
    import rtamt

RtamtTree = Any


def _rtamt_spec(text: str, signals: Sequence[str]) -> Any:
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in signals:
        spec.declare_var(name, "float")
    spec.spec = text
    spec.parse()
    return spec


def _tree(node: Any) -> RtamtTree:
    """rtamt's AST as nested tuples: (class name, [operator], [(begin, end)], children...)."""
    name = type(node).__name__
    if name == "Variable":
        return node.var
    if name == "Constant":
        return float(node.val)
    extra: list[Any] = []
    if name == "Predicate":
        extra.append(str(node.operator))
    if hasattr(node, "begin"):
        extra.append((node.begin, node.end))
    # rtamt 0.4.10's Neg and arithmetic nodes list each child twice (the same object).
    children = list({id(child): child for child in node.children}.values())
    return (name, *extra, *(_tree(child) for child in children))


@pytest.fixture(scope="session")
def rtamt_tree() -> Callable[[str, Sequence[str]], RtamtTree]:
    """Parses rtamt text (raising whatever rtamt raises) and returns its AST as tuples."""
    def parse(text: str, signals: Sequence[str] = ("x", "y", "z")) -> RtamtTree:
        return _tree(_rtamt_spec(text, signals).ast.specs[0])
    return parse


@pytest.fixture(scope="session")
def rtamt_robustness() -> Callable[[str, Mapping[str, Sequence[float]]], list[float]]:
    """rtamt's offline robustness signal for a formula on a trace sampled at 0, 1, 2, ..."""
    def evaluate(text: str, trace: Mapping[str, Sequence[float]]) -> list[float]:
        spec = _rtamt_spec(text, list(trace))
        length = len(next(iter(trace.values())))
        result = spec.evaluate({"time": list(range(length)), **{k: list(v) for k, v in trace.items()}})
        return [float(value) for _, value in result]
    return evaluate
