"""Learnability of the intersection experiment: how closely behaviour cloning can imitate each expert
given far more prior data than any data-selection method gets (the upper reference), and whether the
expert's rare decisions (brief hard braking) can be predicted from the learner's observation at all.

    python -m sim.learnability ceiling --setting autopilot-straight --variants faithful,stack10
    python -m sim.learnability observability --setting student-straight
    python -m sim.learnability report            # docs/learnability.md from docs/results/learnability/

A package of its own: a measurement of the simulator, not a part of it. Results are small JSON files,
one per run, whose content depends only on the options, the code and the machine they record (no
timings): the git commit, the simulator's declared version (``simulator_sha256``, as run directories
record it: ``sim.experiment.SIMULATOR_VERSION``) and the machine's fingerprint.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "SETTINGS": "_core",
    "VARIANTS": "_core",
    "PROBE_INPUTS": "_core",
    "Variant": "_core",
    "main": "_cli",
    "write_report": "_report",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    # Lazy, so that `python -m sim.learnability` can set MKL_CBWR before torch is imported.
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
