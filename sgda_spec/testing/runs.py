"""What two runs of an experiment must share to be the same run, whatever executed them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sgda_spec.sgda.layout import RunLayout

__all__ = ["DETERMINISTIC", "run_content"]

DETERMINISTIC = ("config", "properties", "cells", "test_set", "methods", "sgda_vs")
"""The parts of results.json that do not depend on timing (wall and job seconds, fingerprints aside)."""


def run_content(root: Path) -> dict[str, Any]:
    """The deterministic part of ``root``'s results.json and the bytes of every model and data set
    (``*.pt``, ``*.npz`` outside report/): equal for two runs that computed the same thing."""
    layout = RunLayout(root)
    found = json.loads((layout.report / RunLayout.RESULTS).read_text())
    files = {
        layout.relative(p).as_posix(): p.read_bytes()
        for p in sorted(layout.root.rglob("*"))
        if p.suffix in (".pt", ".npz") and not p.is_relative_to(layout.report)
    }
    return {"results": {key: found[key] for key in DETERMINISTIC}, "files": files}
