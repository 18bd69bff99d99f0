"""Classifying episodes: ``Spec.evaluate`` on specs/intersection.spec against rtamt 0.4.10, in one process.

1,000 episodes of 500 samples at 20 Hz (a ``time`` column and the spec's signals, plus the other
columns a simulator records, which evaluation ignores) are classified into the partition's cells:
every property's verdict at t = 0. Ours is one call, ``sgda_spec.load_spec(...).evaluate(episodes)``,
on the list of episode mappings as a user has them (and, for reference, on padded ``(N, T)`` columns);
rtamt evaluates each property's formula (our canonical text in rtamt's dialect, parsed once) on each
episode and reads the robustness at t = 0, whose sign is its verdict. The run checks that both give
the same robustness (to 1e-9) and the same verdicts. Times are the least of several runs (the figure
a shared machine perturbs least). Prints a table and writes
``benchmarks/results/classify.json``.

    python benchmarks/classify.py            # rtamt timed on all 1,000 episodes
    python benchmarks/classify.py --quick    # rtamt timed on 50 episodes, its time scaled to 1,000

Target (issue 5): ours at least 1,000x faster than rtamt for the same verdicts.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sgda_spec
from benchmarks._common import (
    INTERSECTION_SPEC,
    RESULTS,
    least_seconds,
    max_abs_difference,
    metadata,
    print_header,
    rtamt_inputs,
    rtamt_spec,
    write_rows,
)
from sgda_spec.unparse import unparse

EPISODES, SAMPLES, PERIOD = 1000, 500, 0.05
TARGET = 1000.0


def episodes(rng: np.random.Generator) -> list[dict[str, np.ndarray]]:
    """Random episodes in which some cars touch the other one, some come to a halt and some brake
    hard, so that several cells are populated; values are continuous, so no robustness is exactly 0
    (where a sign cannot stand for a verdict)."""
    out = []
    time_column = np.arange(SAMPLES) * PERIOD
    for _ in range(EPISODES):
        gap = np.abs(rng.normal(3.0, 1.0)) + np.cumsum(rng.normal(0.0, 0.08, SAMPLES))
        speed = np.clip(rng.uniform(0.5, 3.0) + np.cumsum(rng.normal(0.0, 0.05, SAMPLES)), 0.0, None)
        brake = np.clip(rng.uniform(0.0, 0.3) + np.cumsum(rng.normal(0.0, 0.02, SAMPLES)), 0.0, 1.0)
        out.append({"time": time_column, "gap": gap, "speed": speed, "brake": brake,
                    "throttle": rng.uniform(0, 1, SAMPLES), "steer": rng.uniform(-1, 1, SAMPLES),
                    "collided": (gap <= 0).astype(float)})
    return out


@dataclass
class Row:
    form: str
    episodes: int
    samples: int
    rtamt_ms: float
    ours_ms: float
    ratio: float
    target: float
    passed: bool
    rtamt_episodes_timed: int
    same_verdicts: bool
    max_abs_difference: float


def rtamt_classify(specs: list[Any], data: list[dict[str, list[float]]]) -> np.ndarray:
    """Robustness at t = 0, (episodes, properties)."""
    return np.array([[rt.evaluate(d)[0][1] for rt in specs] for d in data])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="rtamt timed on 50 episodes, scaled to 1,000")
    parser.add_argument("--rtamt-episodes", type=int, default=None,
                        help="episodes rtamt is timed on (default: all; 50 with --quick)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, default=RESULTS / "classify.json")
    args = parser.parse_args(argv)
    meta = metadata(__file__, argv)

    rng = np.random.default_rng(args.seed)
    spec = sgda_spec.load_spec(INTERSECTION_SPEC)
    data = episodes(rng)
    columns = {name: np.stack([d[name] for d in data]) for name in ("time", *spec.required_signals)}
    columns["lengths"] = np.full(EPISODES, SAMPLES)
    budget = 1.0 if args.quick else 3.0

    ours_list_s = least_seconds(lambda: spec.evaluate(data), budget=budget)
    ours_columns_s = least_seconds(lambda: spec.evaluate(columns), budget=budget)
    evaluation = spec.evaluate(data)
    if not np.array_equal(spec.evaluate(columns).satisfied, evaluation.satisfied):
        raise SystemExit("the list and the columns of the same episodes classify differently")

    specs = [rtamt_spec(unparse(p.node, dialect="rtamt"), spec.required_signals) for p in spec.properties]
    timed = min(args.rtamt_episodes or (50 if args.quick else EPISODES), EPISODES)
    inputs = [rtamt_inputs({name: d[name] for name in spec.required_signals}) for d in data[:timed]]
    robustness: list[np.ndarray] = []

    def run_rtamt() -> None:
        robustness[:] = [rtamt_classify(specs, inputs)]

    runs = 3 if timed == EPISODES else 5
    rtamt_s = least_seconds(run_rtamt, budget=budget, max_runs=runs) * EPISODES / timed
    reference = robustness[0]
    ours = evaluation.robustness[:timed]
    difference = max_abs_difference(reference, ours)
    same = bool(np.all(reference != 0) and np.array_equal(reference > 0, evaluation.satisfied[:timed]))

    rows = []
    for form, ours_s in (("list of episodes", ours_list_s), ("padded columns", ours_columns_s)):
        ratio = rtamt_s / ours_s
        rows.append(Row(form, EPISODES, SAMPLES, rtamt_s * 1e3, ours_s * 1e3, ratio, TARGET,
                        ratio >= TARGET and same and difference <= 1e-9, timed, same, difference))

    print_header(f"{'ours given':<18}{'episodes x T':>14}{'rtamt ms':>12}{'ours ms':>10}{'ratio':>9}"
                 f"{'target':>8}  pass")
    scaled = "*" if timed < EPISODES else " "
    for row in rows:
        print(f"{row.form:<18}{f'{row.episodes} x {row.samples}':>14}{row.rtamt_ms:>11.0f}{scaled}"
              f"{row.ours_ms:>10.2f}{row.ratio:>8.0f}x{row.target:>7.0f}x  {'yes' if row.passed else 'NO'}")
    if timed < EPISODES:
        print(f"* rtamt timed on {timed} episodes and scaled to {EPISODES}")
    cells = evaluation.coverage()
    print(f"same verdicts: {same}; largest robustness difference {difference:.1e}; "
          f"{sum(1 for c in cells.nonempty())} of {len(spec.partition)} cells populated")

    return write_rows(args.output, rows, benchmark="classifying episodes against specs/intersection.spec: "
                      "Spec.evaluate vs rtamt 0.4.10", **meta, quick=args.quick, seed=args.seed)


if __name__ == "__main__":
    raise SystemExit(main())
