"""A plugin's own options: typed, declared by the plugin, shown by the command line, kept by the run.

A method declares the options only it reads as a frozen dataclass, its ``Options`` attribute, whose
fields have defaults made with :func:`option` (a help text, and the choices of a text option)::

    @dataclass(frozen=True, kw_only=True)
    class GateOptions:
        gate_quantile: float = option(0.05, "the gate's margins: this quantile of ...")

    class SGDAGated(SGDADAgger):
        Options = GateOptions          # round.options is a GateOptions in its rounds

``sgda-spec experiment`` adds one option group per such class (``--gate-quantile``: a field's name is
its flag), a configuration holds the values given (``ExperimentConfig.options``, by field name), and a
run's identity keeps those of the methods it runs, at other values than their defaults only (so a run
directory keeps its identity when a method gains an option). Methods that read the same option
declare the same field name (``dagger_labels``: DAgger, SGDA x DAgger, SGDA gated): one flag, one value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["declared", "make", "option"]


def option(default: Any, help: str, *, choices: Iterable[str] = ()) -> Any:
    """A field of an ``Options`` class: its default, its help text and, for a text option, its choices."""
    metadata: dict[str, Any] = {"help": help}
    if choices:
        metadata["choices"] = tuple(choices)
    return dataclasses.field(default=default, metadata=metadata)


def declared(plugin: object) -> type | None:
    """The ``Options`` class ``plugin`` declares, or None."""
    found = getattr(plugin, "Options", None)
    return found if isinstance(found, type) and dataclasses.is_dataclass(found) else None


def make(cls: type, values: Mapping[str, Any]) -> Any:
    """``cls`` with the ``values`` it declares (the rest at their defaults); raises ValueError quoting a
    bad value (the class's own checks, or a text option outside its choices)."""
    own = {f.name: values[f.name] for f in dataclasses.fields(cls) if f.name in values}
    for f in dataclasses.fields(cls):
        choices = f.metadata.get("choices")
        if choices and f.name in own and own[f.name] not in choices:
            shown = f.name.replace("_", " ")
            raise ValueError(f"{shown} must be one of {', '.join(choices)}, got {own[f.name]!r}")
    return cls(**own)


def non_default(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """The ``values`` of ``cls``'s fields that differ from their defaults."""
    return {
        f.name: values[f.name]
        for f in dataclasses.fields(cls)
        if f.name in values and values[f.name] != f.default
    }
