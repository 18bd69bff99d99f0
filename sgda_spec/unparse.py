"""Formulas back to text: canonical ``.spec`` syntax, or text for rtamt 0.4.10's discrete-time STL parser.

The ``spec`` dialect parses back to an equal node (``parse_formula(unparse(f)) == f``). It omits
parentheses the grammar does not need, except where they help a reader: around the operands of prefix
and binary temporal operators that are not atoms (``always (x > 0)``, ``(p) until[0:5] (q > 1)``) and
around a logical operand whose operator differs from its parent's (``(a and b) or c``).

The ``rtamt`` dialect is fully parenthesised and works around what rtamt cannot say: no unary minus on
names (``-e`` becomes ``-1 * e``) nor a reliable binary minus (``a - b`` becomes ``a + -1 * b``, exact
in IEEE arithmetic), no ``true``/``false`` (``1e999 >= 0``, whose robustness is +inf, and its
negation), no ``inf`` bound, and ``iff``/``xor``/``unless`` printed as the formulas we define them to be
(see docs/language.md), since rtamt's own versions differ or crash.
"""

from __future__ import annotations

import math
import re
from typing import Literal

from . import ast, desugar
from .parser import RESERVED_WORDS

Dialect = Literal["spec", "rtamt"]

# Binding strength in the spec grammar (grammar/spec.lark), loosest first.
(_XOR, _IFF, _IMPLIES, _OR, _AND, _SINCE, _UNLESS, _UNTIL, _PREFIX, _COMPARE, _ADD, _MUL, _NEG,
 _ATOM) = range(14)

_LOGIC_PREC = {"xor": _XOR, "iff": _IFF, "implies": _IMPLIES, "or": _OR, "and": _AND}
_TEMPORAL_BINARY_PREC = {"since": _SINCE, "unless": _UNLESS, "until": _UNTIL}

# Words rtamt's lexer reserves that are ordinary identifiers in a spec (time units, declaration
# keywords, type names, upper-case literals). A signal so named cannot be handed to rtamt.
_RTAMT_RESERVED = frozenset({
    "s", "ms", "us", "ns", "ps", "topic", "import", "input", "output", "internal", "const", "real",
    "float", "long", "complex", "int", "bool", "assertion", "specification", "from", "TRUE", "FALSE",
})
_SPEC_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RTAMT_IDENTIFIER = re.compile(r"[A-Za-z_$][A-Za-z0-9_$./]*\Z")

# Floats whose magnitude is below this print as integers when integral: exact, and what rtamt needs
# for unit-less sample bounds.
_INT_PRINT_LIMIT = 1e16


def unparse(node: ast.Node, *, dialect: Dialect = "spec") -> str:
    """The text of a formula or numeric expression in the given dialect.

    Raises ``ValueError`` for a node the dialect cannot express (a NaN number, a name that is a
    reserved word or no identifier; for ``rtamt``, an ``until``/``since`` over ``[a:inf]`` with
    ``a > 0``, or a name rtamt reserves).
    """
    if dialect == "spec":
        return _spec(node)[0]
    if dialect == "rtamt":
        return _rtamt(node)
    raise ValueError(f"unknown dialect {dialect!r}; expected 'spec' or 'rtamt'")


def format_number(value: float) -> str:
    """A number as the spec grammar reads it back to the same float (integers without ``.0``,
    infinities as ``1e999``, which overflows to inf)."""
    value = float(value)  # ints are welcome too
    if math.isnan(value):
        raise ValueError("NaN has no literal")
    if math.isinf(value):
        return "1e999" if value > 0 else "-1e999"
    if value.is_integer() and abs(value) < _INT_PRINT_LIMIT:
        return str(int(value))
    return repr(float(value))


def format_interval(interval: ast.Interval | None, *, dialect: Dialect = "spec") -> str:
    """``[lo:hi]`` (empty for no interval); ``inf`` upper bounds in the spec dialect only."""
    if interval is None:
        return ""
    lo = _bound(interval.lo, dialect)
    hi = "inf" if interval.hi is None else _bound(interval.hi, dialect)
    return f"[{lo}:{hi}]"


def _bound(node: ast.Node, dialect: Dialect) -> str:
    match node:
        case ast.Num(value=v):
            return format_number(v)
        case ast.Name(id=name):
            return name if dialect == "spec" else _rtamt_name(name)
    raise ValueError(f"an interval bound must be a number or a name, got {node!r}")


# --- spec dialect -----------------------------------------------------------------------------------

def _spec(node: ast.Node) -> tuple[str, int]:
    """Text and binding strength of ``node``."""
    match node:
        case ast.Num(value=v):
            text = format_number(v)
            # A negative literal reads back as one literal only where a unary minus may stand.
            return text, (_NEG if text.startswith("-") else _ATOM)
        case ast.Name(id=name):
            if name in RESERVED_WORDS or not _SPEC_IDENTIFIER.match(name):
                raise ValueError(f"{name!r} cannot be written as a name in a spec")
            return name, _ATOM
        case ast.BoolLit(value=v):
            return ("true" if v else "false"), _ATOM
        case ast.Neg(operand=a):
            text, prec = _spec(a)
            # `-(2)` stays Neg(Num(2)); a bare `-2` would read back as the literal Num(-2).
            if prec < _ATOM or isinstance(a, ast.Num):
                text = f"({text})"
            return f"-{text}", _NEG
        case ast.BinOp(op=op, left=a, right=b):
            prec = _ADD if op in ("+", "-") else _MUL
            return f"{_operand(a, prec)} {op} {_operand(b, prec + 1)}", prec
        case ast.Call(func=func, args=args):
            return f"{func}({', '.join(_spec(a)[0] for a in args)})", _ATOM
        case ast.Compare(op=op, left=a, right=b):
            return f"{_operand(a, _COMPARE)} {op} {_operand(b, _COMPARE + 1)}", _COMPARE
        case ast.Not(operand=a):
            return f"not {_prefix_operand(a)}", _PREFIX
        case ast.Logic(op=op, left=a, right=b):
            prec = _LOGIC_PREC[op]
            left_min, right_min = (prec + 1, prec) if op == "implies" else (prec, prec + 1)
            return f"{_logic_operand(a, op, left_min)} {op} {_logic_operand(b, op, right_min)}", prec
        case ast.Temporal(op=op, interval=interval, operand=a):
            return f"{op}{format_interval(interval)} {_prefix_operand(a)}", _PREFIX
        case ast.TemporalBinary(op=op, interval=interval, left=a, right=b):
            prec = _TEMPORAL_BINARY_PREC[op]
            left, right = _temporal_binary_operand(a), _temporal_binary_operand(b)
            return f"{left} {op}{format_interval(interval)} {right}", _TEMPORAL_BINARY_PREC[op]
        case ast.Step(op=("rise" | "fall") as op, operand=a):
            return f"{op}({_spec(a)[0]})", _ATOM
        case ast.Step(op=op, operand=a):
            return f"{op} {_prefix_operand(a)}", _PREFIX
    raise TypeError(f"not a formula node: {node!r}")


def _operand(node: ast.Node, minimum: int) -> str:
    text, prec = _spec(node)
    return text if prec >= minimum else f"({text})"


def _prefix_operand(node: ast.Node) -> str:
    """``always p``, ``not always p``, but ``always (x > 0)``."""
    text, prec = _spec(node)
    return text if prec in (_ATOM, _PREFIX) else f"({text})"


def _logic_operand(node: ast.Node, parent: str, minimum: int) -> str:
    text, prec = _spec(node)
    mixed = (isinstance(node, ast.Logic) and node.op != parent) or isinstance(node, ast.TemporalBinary)
    return f"({text})" if prec < minimum or mixed else text


def _temporal_binary_operand(node: ast.Node) -> str:
    """Operands of until/since/unless in parentheses unless they are atoms or prefix formulas (both
    bind tighter than any binary temporal operator)."""
    text, prec = _spec(node)
    return text if prec in (_ATOM, _PREFIX) else f"({text})"


# --- rtamt dialect ----------------------------------------------------------------------------------

def _rtamt(node: ast.Node) -> str:
    match node:
        case ast.Num(value=v):
            return format_number(v)
        case ast.Name(id=name):
            return _rtamt_name(name)
        case ast.BoolLit(value=v):
            return "(1e999 >= 0)" if v else "(not (1e999 >= 0))"
        case ast.Neg(operand=a):
            return f"(-1 * {_rtamt(a)})"
        case ast.BinOp(op="-", left=a, right=b):
            return f"({_rtamt(a)} + (-1 * {_rtamt(b)}))"
        case ast.BinOp(op=op, left=a, right=b):
            return f"({_rtamt(a)} {op} {_rtamt(b)})"
        case ast.Call(func=func, args=args):
            return f"{func}({', '.join(_rtamt(a) for a in args)})"
        case ast.Compare(op=op, left=a, right=b):
            return f"({_rtamt(a)} {'!==' if op == '!=' else op} {_rtamt(b)})"
        case ast.Not(operand=a):
            return f"(not {_rtamt(a)})"
        case ast.Logic(op="iff", left=a, right=b):
            return _rtamt(desugar.iff(a, b))
        case ast.Logic(op="xor", left=a, right=b):
            return _rtamt(desugar.xor(a, b))
        case ast.Logic(op=op, left=a, right=b):
            return f"({_rtamt(a)} {op} {_rtamt(b)})"
        case ast.Temporal(op=op, interval=interval, operand=a):
            if interval is not None and interval.hi is None and not _is_zero(interval.lo):
                # rtamt has no `inf` bound: op[a:inf] p == op[a:a] (op p), both for the
                # in-trace part and for the empty window at the trace's ends.
                shifted = ast.Interval(interval.lo, interval.lo)
                return f"({op}{_rtamt_interval(shifted)} ({op} {_rtamt(a)}))"
            return f"({op}{_rtamt_interval(interval)} {_rtamt(a)})"
        case ast.TemporalBinary(op="unless", interval=interval, left=a, right=b):
            return _rtamt(desugar.unless(interval, a, b))
        case ast.TemporalBinary(op=op, interval=interval, left=a, right=b):
            if interval is not None and interval.hi is None and not _is_zero(interval.lo):
                raise ValueError(f"rtamt 0.4.10 cannot express {op} over an interval [a:inf] with a > 0")
            return f"({_rtamt(a)} {op}{_rtamt_interval(interval)} {_rtamt(b)})"
        case ast.Step(op=("rise" | "fall") as op, operand=a):
            return f"{op}({_rtamt(a)})"
        case ast.Step(op=op, operand=a):
            return f"({op} {_rtamt(a)})"
    raise TypeError(f"not a formula node: {node!r}")


def _rtamt_interval(interval: ast.Interval | None) -> str:
    if interval is None or (interval.hi is None and _is_zero(interval.lo)):
        return ""
    return format_interval(interval, dialect="rtamt")


def _rtamt_name(name: str) -> str:
    if name in _RTAMT_RESERVED or not _RTAMT_IDENTIFIER.match(name):
        raise ValueError(f"rtamt cannot name a signal {name!r}; rename it")
    return name


def _is_zero(node: ast.Node) -> bool:
    return isinstance(node, ast.Num) and node.value == 0
