"""The spec AST: frozen nodes without behaviour. Spans never take part in equality.

One union, ``Node``, covers numeric expressions and formulas alike: the grammar cannot tell
``a and b`` over Boolean signals from ``a and b`` over ``let`` formulas, so the checker assigns types.
After checking and desugaring (``desugar.py``) a formula uses only the *core* subset:

    Num, Name (signals only), Neg, BinOp, Call, BoolLit, Compare, Not,
    Logic("and" | "or"), Temporal, TemporalBinary("until" | "since"), Step

which is what the monitor back ends lower and evaluate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .source import Span

ArithOp = Literal["+", "-", "*", "/"]
FuncName = Literal["abs", "sqrt", "exp", "pow"]
CompareOp = Literal["<", "<=", ">", ">=", "==", "!="]
LogicOp = Literal["and", "or", "implies", "iff", "xor"]
TemporalOp = Literal["always", "eventually", "historically", "once"]
TemporalBinaryOp = Literal["until", "unless", "since"]
StepOp = Literal["prev", "next", "rise", "fall"]
SignalType = Literal["float", "int", "bool"]

PAST_OPS = frozenset({"historically", "once", "since", "prev", "rise", "fall"})


@dataclass(frozen=True, slots=True)
class Num:
    value: float
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Name:
    """A reference to a signal, const, param or let; after desugaring, to a signal only."""

    id: str
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Neg:
    operand: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class BinOp:
    op: ArithOp
    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Call:
    func: FuncName
    args: tuple[Node, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class BoolLit:
    value: bool
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Compare:
    op: CompareOp
    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Not:
    operand: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Logic:
    op: LogicOp
    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Interval:
    """``[lo:hi]`` in the trace's time unit. ``hi`` None means ``inf``. Bounds are ``Num`` or, before
    checking, a ``Name`` of a const or param."""

    lo: Node
    hi: Node | None
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Temporal:
    """A unary temporal operator; ``interval`` None means unbounded (``[0:inf]``)."""

    op: TemporalOp
    interval: Interval | None
    operand: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class TemporalBinary:
    op: TemporalBinaryOp
    interval: Interval | None
    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Step:
    """One-sample operators: ``prev``/``next`` shift, ``rise``/``fall`` detect edges."""

    op: StepOp
    operand: Node
    span: Span | None = field(default=None, compare=False, repr=False)


Node = (Num | Name | Neg | BinOp | Call | BoolLit | Compare | Not | Logic | Temporal | TemporalBinary
        | Step)


@dataclass(frozen=True, slots=True)
class SignalDecl:
    """Declarations carry ``name_span``, the name alone, for errors about the name."""


    name: str
    type: SignalType
    span: Span | None = field(default=None, compare=False, repr=False)
    name_span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class ConstDecl:
    name: str
    value: Node
    span: Span | None = field(default=None, compare=False, repr=False)
    name_span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class ParamDecl:
    name: str
    value: Node
    span: Span | None = field(default=None, compare=False, repr=False)
    name_span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class LetDecl:
    name: str
    body: Node
    span: Span | None = field(default=None, compare=False, repr=False)
    name_span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class PropertyDecl:
    name: str
    weight: Node | None
    body: Node
    span: Span | None = field(default=None, compare=False, repr=False)
    name_span: Span | None = field(default=None, compare=False, repr=False)


Decl = SignalDecl | ConstDecl | ParamDecl | LetDecl | PropertyDecl


@dataclass(frozen=True, slots=True)
class Module:
    decls: tuple[Decl, ...]
    span: Span | None = field(default=None, compare=False, repr=False)
