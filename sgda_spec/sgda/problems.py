"""Problems as plugins: what ``sgda-spec experiment --problem NAME`` runs.

A :class:`ProblemPlugin` adds its own command-line options, builds the :class:`~.config.Problem`
(environment, spec, identity) from them, names its run directories, and brings its sizes: a full
profile (the defaults) and a ``--quick`` one. Plugins are registered in ``PROBLEMS``, with
``PROBLEMS.register(name, plugin)`` or an entry point in the group ``sgda_spec.problems`` whose value
is the plugin object; this package registers "intersection" (sim.experiment) and "toy" (its own
car-following example) in code, as lazy ``"module:attr"`` references, so a checkout lists them without
an installation.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Protocol

from .config import Problem
from .registry import Registry

__all__ = ["DEFAULT_PROBLEM", "PROBLEMS", "ProblemPlugin", "Profile"]

DEFAULT_PROBLEM = "intersection"


@dataclass(frozen=True, kw_only=True)
class Profile:
    """A problem's sizes, the defaults of the experiment's size options (``ExperimentConfig``).

    Fields: ``initial`` expert episodes before the first round (``--initial``); ``rounds`` of
    aggregation; per round ``samples`` conditions sampled (k) and ``selected`` demonstrated (m);
    ``test_episodes`` in the test set, at least ``test_min_per_cell`` of them in every cell the expert
    reaches, drawn from the prior at most ``test_max_draws`` times, ``test_chunk`` per test-set job;
    ``epochs`` and ``hidden`` layer sizes of the built-in MLP learner.
    """

    initial: int
    rounds: int
    samples: int
    selected: int
    test_episodes: int
    test_min_per_cell: int
    test_max_draws: int
    test_chunk: int
    epochs: int
    hidden: tuple[int, ...]


class ProblemPlugin(Protocol):
    """A problem the ``experiment`` command can run.

    ``summary`` is one line for listings; ``full_note`` is said after a ``--quick`` run (what the full
    sizes cost, where measured results are), so nobody quotes a demo's numbers.
    """

    summary: str
    full: Profile
    quick: Profile
    full_note: str

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        """Adds the problem's own options."""

    def problem(self, args: argparse.Namespace) -> Problem:
        """The problem the parsed options describe; raises ConfigError (or OSError, SpecError) for bad
        input, before any work."""

    def run_name(self, args: argparse.Namespace) -> str:
        """The start of the default run directory's name (e.g. "autopilot-straight")."""


PROBLEMS: Registry[ProblemPlugin] = Registry("problem", "sgda_spec.problems")
"""Every problem the experiment command can run, by name. This package's are registered here as lazy
references (the intersection needs the sim extra's pymunk only when it runs); others' by entry point."""
PROBLEMS.register("intersection", "sim.experiment:PLUGIN")
PROBLEMS.register("toy", "sgda_spec.sgda.toy:PLUGIN")
