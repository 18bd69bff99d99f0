"""What the benchmark scripts share: timers, rtamt 0.4.10 as the reference monitor, the comparison of
two robustness signals, and the results file with its metadata."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
INTERSECTION_SPEC = ROOT / "specs" / "intersection.spec"


# --- timing ---------------------------------------------------------------------------------------------

def _times(call: Callable[[], object], *, budget: float, max_runs: int, fit_budget: bool) -> list[float]:
    """Wall times of runs of ``call``: at least 3 (with ``fit_budget``, 1 if 3 would overrun the budget),
    more while the budget of ``budget`` seconds lasts, up to ``max_runs``."""
    times: list[float] = []
    spent = 0.0
    while len(times) < max_runs:
        start = time.perf_counter()
        call()
        elapsed = time.perf_counter() - start
        times.append(elapsed)
        spent += elapsed
        if spent > budget and len(times) >= (1 if fit_budget and times[0] * 3 > budget else 3):
            break
    return times


def least_seconds(call: Callable[[], object], *, budget: float, max_runs: int = 50) -> float:
    """The least wall time of ``call`` over at least 3 runs: what a shared machine perturbs least (as
    ``timeit`` advises)."""
    return min(_times(call, budget=budget, max_runs=max_runs, fit_budget=False))


def median_seconds(call: Callable[[], object], *, budget: float, max_runs: int) -> float:
    """The median wall time of ``call``, over a single run where 3 would overrun the budget."""
    return statistics.median(_times(call, budget=budget, max_runs=max_runs, fit_budget=True))


# --- rtamt, the reference, and comparing against it -----------------------------------------------------

def rtamt_spec(text: str, names: Iterable[str]) -> Any:
    """rtamt's discrete-time monitor of ``text`` over the float signals ``names``, parsed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # antlr4, which rtamt uses, imports typing.io
        import rtamt  # imported here: sim.py and experiment.py run without it
    logging.getLogger().setLevel(logging.ERROR)  # rtamt logs a warning per parse
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = text
    spec.parse()
    return spec


def rtamt_inputs(signals: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    """One trace as rtamt's offline ``evaluate`` takes it, sampled at 0, 1, 2, ..."""
    length = len(next(iter(signals.values())))
    return {"time": list(range(length)), **{name: values.tolist() for name, values in signals.items()}}


def max_abs_difference(expected: np.ndarray, got: np.ndarray) -> float:
    """The largest gap between two robustness signals where ``expected`` is finite; infinite where they
    differ in where their infinities lie or which sign they have, or where ``got`` is NaN."""
    infinite = np.isinf(expected)
    if not (np.array_equal(infinite, np.isinf(got)) and np.array_equal(expected[infinite], got[infinite])):
        return math.inf
    gap = np.nan_to_num(np.abs(expected[~infinite] - got[~infinite]), nan=math.inf)
    return float(np.max(gap, initial=0.0))


# --- output ---------------------------------------------------------------------------------------------

def print_header(header: str) -> None:
    print(header)
    print("-" * len(header))


def metadata(script: str, argv: Sequence[str] | None) -> dict[str, Any]:
    """The command and the machine, for a results file. Taken before measuring, so that the load average
    is other processes' (on the 2 shared cores, above ~0.3 they compete with the benchmark)."""
    return {
        "command": " ".join(["python", f"benchmarks/{Path(script).name}",
                             *(sys.argv[1:] if argv is None else argv)]),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg()[0],
    }


def write_results(path: Path, report: Mapping[str, object]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {path}")


def write_rows(path: Path, rows: Sequence[Any], **report: object) -> int:
    """Writes ``report`` with a table's rows, dataclasses whose ``passed`` says if they met their target;
    returns the exit status: 1 if any missed."""
    all_passed = all(row.passed for row in rows)
    write_results(path, {**report, "rows": [dataclasses.asdict(r) for r in rows], "all_passed": all_passed})
    return 0 if all_passed else 1
