"""How cells are written: ``1∧¬2∧3``, the key to that notation, and the paper's row order. Public and
free of dependencies, so that both the ``check`` command and the SGDA application's report and plots
write cells alike without one importing the other."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

__all__ = ["cell_key", "cell_notation", "row_order"]


class _Cell(Protocol):
    @property
    def holds(self) -> Sequence[bool]: ...


def cell_notation(holds: Sequence[bool]) -> str:
    """A cell as the paper (and every SGDA report) writes it: ``1∧¬2∧3``, properties numbered from 1 in
    the spec's order, ¬ marking a violated one."""
    return "∧".join(f"{j + 1}" if h else f"¬{j + 1}" for j, h in enumerate(holds))


def cell_key(properties: Sequence[str]) -> str:
    """The key to :func:`cell_notation`: which number is which property."""
    named = ", ".join(f"{j + 1} = {name.replace('_', ' ')}" for j, name in enumerate(properties))
    return f"{named}; ¬ = violated"


def row_order(cells: Sequence[_Cell]) -> list[int]:
    """The paper's row order of ``cells`` (anything with ``holds``): property 1 first, satisfied before
    violated."""
    return sorted(range(len(cells)), key=lambda i: [not h for h in cells[i].holds])
