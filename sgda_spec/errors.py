"""The error family. Every error a user can cause is a ``SpecError``; spec errors carry a span and
render as ``file:line:col: message``, the source line, a caret under the span and an optional hint.

``BadInput`` is the root the ``sgda-spec`` command knows (``sgda_spec.cli.main``): an error of that
family is the user's to fix and exits 2 with its message; any other exception is a bug and exits 3 with
its traceback. ``SpecError`` is the language's member of it; an application built on this package roots
its own errors in it too (the SGDA application's ``SgdaError``).

Where a pass finds several independent errors (a file with two syntax errors, two unknown names in
two properties) it raises the first, of its own class, carrying the others (``errors``); its text
renders them all, in order."""

from __future__ import annotations

from collections.abc import Iterable

from .source import Span

# Errors one exception renders at most; a file with more is cut there, and says so.
MAX_ERRORS = 20


class BadInput(Exception):
    """An error the user's input explains and the user can fix (a spec, a trace, an option, a file);
    ``sgda-spec`` prints its message and exits 2. Subclass it (or ``SpecError``), never raise it."""


class SpecError(BadInput):
    """Base of every error raised for bad user input (specs, parameters, traces)."""

    def __init__(self, message: str, *, span: Span | None = None, hint: str | None = None,
                 location: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.span = span
        self.hint = hint
        self._location = location
        self.others: tuple[SpecError, ...] = ()
        self.cut = False  # more errors were found than rendered

    @property
    def errors(self) -> tuple[SpecError, ...]:
        """This error and the others found with it, in the order of the text."""
        return (self, *self.others)

    @property
    def location(self) -> str | None:
        if self.span is not None:
            return self.span.location()
        return self._location

    def __str__(self) -> str:
        parts = [error.render() for error in self.errors]
        if self.cut:
            parts.append(f"(stopped after {len(parts)} errors)")
        return "\n".join(parts)

    def render(self) -> str:
        """This error alone: the location and message, the source excerpt and the hint."""
        head = f"{self.location}: {self.message}" if self.location else self.message
        parts = [head]
        if self.span is not None:
            parts.append(self.span.excerpt())
        if self.hint:
            parts.append(f"  hint: {self.hint}")
        return "\n".join(parts)


def combined(errors: Iterable[SpecError]) -> SpecError | None:
    """The first of ``errors`` in the text carrying the rest in the text's order (each error once, at
    most ``MAX_ERRORS``; those without a span first), or None for none: what a pass that collects
    errors raises."""
    found: list[SpecError] = []
    seen: set[tuple[type, str | None, str]] = set()
    cut = False
    for error in errors:
        for one in error.errors:
            key = (type(one), one.location, one.message)
            if key in seen:
                continue
            if len(found) == MAX_ERRORS:
                cut = True
                break
            seen.add(key)
            found.append(one)
    if not found:
        return None
    found.sort(key=lambda e: -1 if e.span is None else e.span.start)
    first = found[0]
    first.others = tuple(found[1:])
    first.cut = cut or first.cut
    for other in first.others:
        other.others, other.cut = (), False
    return first


class SpecWarning(UserWarning):
    """Text that is taken, with a caveat the user must know: ``from_rtamt`` keeping an operator that
    rtamt computes otherwise."""


class SpecSyntaxError(SpecError):
    """Text that the grammar does not accept."""


class SpecNameError(SpecError):
    """Unknown, duplicate or cyclic names, and unknown parameter overrides."""


class SpecTypeError(SpecError):
    """A Boolean used as a number or a number used as a formula."""


class SpecValueError(SpecError):
    """A value out of its range: weights, interval bounds, bounds that are not multiples of the
    sampling period."""


class TraceError(SpecError):
    """A trace that cannot be monitored: missing signal, ragged lengths, NaN, bad time column, empty
    trace, unreadable file. The location names the file (or trace index), signal and sample."""

    def __init__(self, message: str, *, file: str | None = None, signal: str | None = None,
                 sample: int | None = None, hint: str | None = None) -> None:
        self.file = file
        self.signal = signal
        self.sample = sample
        where = [part for part in (
            file,
            f"signal {signal!r}" if signal is not None else None,
            f"sample {sample}" if sample is not None else None,
        ) if part is not None]
        super().__init__(message, hint=hint, location=": ".join(where) if where else None)
