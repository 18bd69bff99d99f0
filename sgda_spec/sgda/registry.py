"""Registries of named plugins: methods, guided samplers and problems.

Each registry holds what this package registers in code and, on first use, what other installed
packages declare in its entry point group (the entry point's value is the object itself), as
Gymnasium's ``register`` / ``make`` and entry points do. A name registered in code wins over an entry
point of the same name; an entry point that fails to load is reported when it is asked for, not
before, so one broken plugin does not break the others.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterator
from typing import Generic, TypeVar

from .errors import SgdaError

T = TypeVar("T")

__all__ = ["PluginError", "Registry"]


class PluginError(SgdaError):
    """An unknown name, a name registered twice, or an entry point that cannot be loaded."""


class Registry(Generic[T]):
    """Named ``T`` objects: registered with :meth:`register` or found in the entry point ``group``."""

    def __init__(self, kind: str, group: str) -> None:
        self.kind = kind
        self.group = group
        self._items: dict[str, T] = {}
        self._broken: dict[str, str] = {}
        self._scanned = False

    def register(self, name: str, item: T, *, replace: bool = False) -> T:
        """Adds ``item`` as ``name``; returns it (so a module can register and keep it in one line)."""
        if not name or name != name.strip() or "," in name:
            raise PluginError(f"{self.kind} name {name!r} must be non-empty, without commas or spaces around")
        if name in self._items and not replace and self._items[name] is not item:
            raise PluginError(f"a {self.kind} named {name!r} is already registered")
        self._items[name] = item
        self._broken.pop(name, None)
        return item

    def unregister(self, name: str) -> None:
        self._items.pop(name, None)

    def refresh(self) -> None:
        """Looks at the entry points again on next use (e.g. after installing a plugin in this process);
        what was registered in code stays."""
        self._scanned = False
        self._broken.clear()

    def _scan(self) -> None:
        if self._scanned:
            return
        self._scanned = True
        for entry in importlib.metadata.entry_points(group=self.group):
            if entry.name in self._items or entry.name in self._broken:
                continue
            try:
                self._items[entry.name] = entry.load()
            except Exception as exc:  # whatever importing someone else's module raises
                self._broken[entry.name] = f"{entry.value}: {type(exc).__name__}: {exc}"

    def get(self, name: str) -> T:
        self._scan()
        if name in self._items:
            return self._items[name]
        if name in self._broken:
            raise PluginError(f"{self.kind} {name!r} could not be loaded from {self._broken[name]}")
        raise PluginError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")

    def names(self) -> tuple[str, ...]:
        """Every loadable name, in registration order (this package's first)."""
        self._scan()
        return tuple(self._items)

    def __contains__(self, name: object) -> bool:
        self._scan()
        return name in self._items

    def __iter__(self) -> Iterator[tuple[str, T]]:
        self._scan()
        return iter(list(self._items.items()))
