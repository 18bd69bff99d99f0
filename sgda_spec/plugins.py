"""One registry mechanism for every kind of plugin: commands, trace readers, and the SGDA application's
problems, methods and samplers.

As Gymnasium's ``register(id, entry_point="package.module:Class")``: this package registers its own
plugins in code, most of them as lazy ``"module:attr"`` strings, so listing them costs nothing, a
missing extra fails only when its plugin is used, and everything works from a checkout as from an
installed wheel; other packages add theirs through an entry point group (``[project.entry-points.
"sgda_spec.commands"]`` and friends), looked up on first use. A name registered in code wins over an
entry point of the same name; a plugin that fails to load is reported when it is asked for, never
before, so one broken plugin does not break the others.

    READERS = Registry("reader", "sgda_spec.readers")
    READERS.register("csv", CSV)                               # an object
    COMMANDS.register("simulate", "sim.cli:configure_simulate")  # loaded when first asked for
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from .errors import BadInput

T = TypeVar("T")

__all__ = ["PluginNotFound", "Registry", "load_reference"]


class PluginNotFound(BadInput, ValueError):
    """An unknown plugin name, one registered twice, or a plugin that cannot be loaded."""


def load_reference(reference: str) -> object:
    """The object ``"package.module:attr"`` names (``attr`` may be dotted)."""
    module, sep, attr = reference.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"expected 'module:attr', got {reference!r}")
    found: object = importlib.import_module(module)
    for part in attr.split("."):
        found = getattr(found, part)
    return found


class _Lazy:
    """A plugin registered as ``"module:attr"`` (or found as an entry point), not loaded yet."""

    __slots__ = ("reference",)

    def __init__(self, reference: str) -> None:
        self.reference = reference


class Registry(Generic[T]):
    """Named ``T`` plugins: registered in code with :meth:`register` (objects, or lazy ``"module:attr"``
    strings) or found in the entry point ``group``. ``check`` validates a loaded plugin (raising
    ``TypeError`` for one that is not a ``T``); ``error`` is the class of the errors raised for unknown
    or broken names (a subclass of ``PluginNotFound``, say, so that they belong to one's own family)."""

    def __init__(self, kind: str, group: str, *, error: type[Exception] = PluginNotFound,
                 check: Callable[[object], None] | None = None) -> None:
        self.kind = kind
        self.group = group
        self.error = error
        self.check = check
        self._items: dict[str, T | _Lazy] = {}
        self._broken: dict[str, tuple[str, Exception]] = {}
        self._entry_points: set[str] = set()  # the names the last scan found, forgotten by refresh()
        self._references: dict[str, str] = {}  # name -> "module:attr" of the lazy ones, once loaded
        self._scanned = False

    def register(self, name: str, item: T | str, *, replace: bool = False) -> T | str:
        """Adds ``item`` (the plugin, or ``"module:attr"`` naming it) as ``name``; returns ``item`` (so
        a module can register and keep it in one line)."""
        if not name or name != name.strip() or "," in name:
            raise self.error(f"{self.kind} name {name!r} must be non-empty, without commas or spaces around")
        held = self._items.get(name)
        same = held is item or (isinstance(held, _Lazy) and held.reference == item)
        if held is not None and not replace and not same:
            raise self.error(f"a {self.kind} named {name!r} is already registered")
        self._items[name] = _Lazy(item) if isinstance(item, str) else item
        self._broken.pop(name, None)
        self._references.pop(name, None)
        self._entry_points.discard(name)
        return item

    def unregister(self, name: str) -> None:
        self._items.pop(name, None)

    def refresh(self) -> None:
        """Looks at the entry points again on next use (e.g. after installing a plugin in this process);
        what was registered in code stays."""
        for name in self._entry_points:
            self._items.pop(name, None)
            self._references.pop(name, None)
        self._entry_points.clear()
        self._scanned = False
        self._broken.clear()

    def _scan(self) -> None:
        if self._scanned:
            return
        self._scanned = True
        for entry in importlib.metadata.entry_points(group=self.group):
            if entry.name not in self._items:
                self._items[entry.name] = _Lazy(entry.value)
                self._entry_points.add(entry.name)

    def _load(self, name: str) -> T | None:
        held = self._items[name]
        if not isinstance(held, _Lazy):
            return held
        if name in self._broken:
            return None
        try:
            found = load_reference(held.reference)
            if self.check is not None:
                self.check(found)
        except Exception as exc:  # whatever importing someone else's module raises
            self._broken[name] = (held.reference, exc)  # kept registered: refresh() tries again
            return None
        self._items[name] = found  # type: ignore[assignment]  # check() vouched for it
        self._references[name] = held.reference
        return found  # type: ignore[return-value]

    def reference(self, name: str) -> str:
        """Where ``name`` comes from: its ``"module:attr"``, or the object's module for one registered
        as an object."""
        self._scan()
        held = self._items.get(name)
        if isinstance(held, _Lazy):
            return held.reference
        if name in self._references:
            return self._references[name]
        if held is None:
            return "?"
        return f"{getattr(held, '__module__', '?')}:{getattr(held, '__qualname__', type(held).__name__)}"

    def get(self, name: str) -> T:
        """The plugin ``name``, loaded now if it was not; raises ``error`` for an unknown or broken one."""
        self._scan()
        found = self._load(name) if name in self._items else None
        if found is not None:
            return found
        if name in self._broken:
            reference, exc = self._broken[name]
            raise self.error(
                f"{self.kind} {name!r} could not be loaded from {reference}: {type(exc).__name__}: {exc}"
            )
        raise self.error(f"unknown {self.kind} {name!r}; known: {', '.join(self.names())}")

    def names(self) -> tuple[str, ...]:
        """Every registered name, in registration order (this package's first), without loading any (a
        broken plugin's included: asking for it raises the error that says why)."""
        self._scan()
        return tuple(self._items)

    def broken(self) -> dict[str, tuple[str, Exception]]:
        """The plugins that failed to load so far: name -> (where from, what loading it raised)."""
        return dict(self._broken)

    def __contains__(self, name: object) -> bool:
        self._scan()
        return name in self._items

    def __iter__(self) -> Iterator[tuple[str, T]]:
        """Every plugin that loads, (name, plugin), loading each (a broken one is left out: see
        :meth:`broken`)."""
        self._scan()
        for name in list(self._items):
            found = self._load(name)
            if found is not None:
                yield name, found
