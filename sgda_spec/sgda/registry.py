"""Registries of named plugins: methods, guided samplers and problems.

Each is a ``sgda_spec.plugins.Registry`` (the one mechanism the commands and trace readers use too):
what this package registers in code (objects, or lazy ``"module:attr"`` strings) and, on first use,
what other installed packages declare in its entry point group, as Gymnasium's ``register`` / ``make``
and entry points do. A name registered in code wins over an entry point of the same name; a plugin that
fails to load is reported when it is asked for, not before, so one broken plugin does not break the
others.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from sgda_spec import plugins

from .errors import SgdaError

T = TypeVar("T")

__all__ = ["PluginError", "Registry"]


class PluginError(SgdaError, plugins.PluginNotFound):
    """An unknown name, a name registered twice, or an entry point that cannot be loaded."""


class Registry(plugins.Registry[T]):
    """A ``sgda_spec.plugins.Registry`` whose errors are ``PluginError`` s (the application's family)."""

    def __init__(self, kind: str, group: str, *, check: Callable[[object], None] | None = None) -> None:
        super().__init__(kind, group, error=PluginError, check=check)
