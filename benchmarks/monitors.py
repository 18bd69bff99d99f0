"""Offline monitors: ours (numpy) against rtamt 0.4.10, in one process, on the same traces.

Both compute the full robustness signal (ours the verdicts as well); compilation (our lowering,
rtamt's parse) happens once, outside the timings. Every case also checks that the two robustness
signals agree to 1e-9. Prints a table and writes ``benchmarks/results/monitors.json``.

    python benchmarks/monitors.py            # T = 1e3, 1e4, 1e5 and a batch of 1,000 x 500
    python benchmarks/monitors.py --quick    # T = 1e3, 1e4; rtamt timed on 50 of the batch's traces

On a batch rtamt runs trace by trace; with ``--rtamt-traces k`` it is timed on the first k traces and
its time scaled by 1000 / k (its cost is a sum of independent per-trace runs), which the table marks.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import (
    RESULTS,
    max_abs_difference,
    median_seconds,
    metadata,
    print_header,
    rtamt_inputs,
    rtamt_spec,
    write_rows,
)
from sgda_spec import ast
from sgda_spec.monitor import offline
from sgda_spec.monitor.program import Program, lower

BATCH_SIZE, BATCH_LENGTH = 1000, 500


# --- the formulas, as core AST nodes (ours) and as rtamt text -----------------------------------------

def _cmp(op: ast.CompareOp, name: str, value: float) -> ast.Node:
    return ast.Compare(op, ast.Name(name), ast.Num(value))


def _window(op: ast.TemporalOp, lo: int | None, hi: int | None, operand: ast.Node) -> ast.Node:
    interval = None if lo is None else ast.Interval(ast.Num(float(lo)),
                                                    None if hi is None else ast.Num(float(hi)))
    return ast.Temporal(op, interval, operand)


def _implies(a: ast.Node, b: ast.Node) -> ast.Node:
    return ast.Logic("or", ast.Not(a), b)


FORMULAS: dict[str, tuple[str, ast.Node]] = {
    "a": ("always(x >= 0.5)", _window("always", None, None, _cmp(">=", "x", 0.5))),
    "b": ("always[0:100]((x >= 0.5) implies eventually[0:10](y <= 0.2))",
          _window("always", 0, 100, _implies(_cmp(">=", "x", 0.5),
                                             _window("eventually", 0, 10, _cmp("<=", "y", 0.2))))),
    "c": ("(x > 0) until[0:50] (y > 0.9)",
          ast.TemporalBinary("until", ast.Interval(ast.Num(0.0), ast.Num(50.0)), _cmp(">", "x", 0.0),
                             _cmp(">", "y", 0.9))),
    "d": ("historically[0:20](x < 0.9)", _window("historically", 0, 20, _cmp("<", "x", 0.9))),
    "e": ("always[0:50]((eventually[0:10](x >= 0.5)) implies ((historically[0:5](y <= 0.8)) and "
          "(eventually[0:20](always[0:5](y >= 0.1)))))",
          _window("always", 0, 50, _implies(
              _window("eventually", 0, 10, _cmp(">=", "x", 0.5)),
              ast.Logic("and", _window("historically", 0, 5, _cmp("<=", "y", 0.8)),
                        _window("eventually", 0, 20, _window("always", 0, 5, _cmp(">=", "y", 0.1))))))),
}


def target(key: str, length: int, batch: bool) -> float:
    """Issue 2, section 8: 20x at T = 1e3, 100x at T >= 1e4 and on the batch, 500x for (c)."""
    if key == "c":
        return 500.0
    return 100.0 if batch or length >= 10_000 else 20.0


@dataclass
class Row:
    formula: str
    text: str
    traces: int
    length: int
    rtamt_ms: float
    ours_ms: float
    ratio: float
    target: float
    passed: bool
    rtamt_traces_timed: int
    max_abs_difference: float


def bench_case(key: str, x: np.ndarray, y: np.ndarray, *, rtamt_traces: int, budget: float) -> Row:
    text, formula = FORMULAS[key]
    program: Program = lower([formula])
    n, length = x.shape
    lengths = np.full(n, length, dtype=np.int64)
    signals = {"x": x, "y": y}
    ours_s = median_seconds(lambda: offline.run(program, signals, lengths), budget=budget, max_runs=200)
    ours_rob = offline.run(program, signals, lengths).robustness[0]

    spec = rtamt_spec(text, signals)
    timed = min(rtamt_traces, n)
    inputs = [rtamt_inputs({"x": x[k], "y": y[k]}) for k in range(timed)]
    outputs: list[list[list[float]]] = []

    def run_rtamt() -> None:
        outputs.clear()
        outputs.extend(spec.evaluate(data) for data in inputs)

    rtamt_s = median_seconds(run_rtamt, budget=budget, max_runs=5) * n / timed
    reference = np.array([[value for _, value in out] for out in outputs])
    difference = max_abs_difference(reference, ours_rob[:timed])
    if difference > 1e-9:
        raise SystemExit(f"({key}) robustness differs from rtamt by {difference:g}")
    ratio = rtamt_s / ours_s
    goal = target(key, length, n > 1)
    return Row(key, text, n, length, rtamt_s * 1e3, ours_s * 1e3, ratio, goal, ratio >= goal, timed,
               difference)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="T = 1e3 and 1e4 only; rtamt on 50 batch traces")
    parser.add_argument("--rtamt-traces", type=int, default=None,
                        help="batch traces rtamt is timed on (default: all 1000; 50 with --quick)")
    parser.add_argument("--formulas", default="abcde", help="which of (a)-(e) to run, e.g. 'ac'")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, default=RESULTS / "monitors.json")
    args = parser.parse_args(argv)
    meta = metadata(__file__, argv)

    rng = np.random.default_rng(args.seed)
    lengths = [1_000, 10_000] if args.quick else [1_000, 10_000, 100_000]
    rtamt_traces = args.rtamt_traces or (50 if args.quick else BATCH_SIZE)
    budget = 0.5 if args.quick else 2.0
    cases = [(rng.uniform(-1, 1, (1, t)), rng.uniform(0, 1, (1, t))) for t in lengths]
    batch_shape = (BATCH_SIZE, BATCH_LENGTH)
    cases.append((rng.uniform(-1, 1, batch_shape), rng.uniform(0, 1, batch_shape)))

    rows: list[Row] = []
    print_header(f"{'formula':<8}{'traces x T':>14}{'rtamt ms':>12}{'ours ms':>10}{'ratio':>9}{'target':>8}"
                 "  pass")
    for key in args.formulas:
        for x, y in cases:
            row = bench_case(key, x, y, rtamt_traces=rtamt_traces, budget=budget)
            rows.append(row)
            scaled = "*" if row.rtamt_traces_timed < row.traces else " "
            verdict = "yes" if row.passed else "NO"
            print(f"({key})     {f'{row.traces} x {row.length}':>14}{row.rtamt_ms:>11.1f}{scaled}"
                  f"{row.ours_ms:>10.3f}{row.ratio:>8.0f}x{row.target:>7.0f}x  {verdict}", flush=True)
    if any(r.rtamt_traces_timed < r.traces for r in rows):
        print(f"* rtamt timed on {rtamt_traces} of the batch's traces and scaled to {BATCH_SIZE}")

    return write_rows(args.output, rows, benchmark="offline monitors vs rtamt 0.4.10 (median wall time, "
                      "full robustness signals)", **meta, quick=args.quick, seed=args.seed)


if __name__ == "__main__":
    raise SystemExit(main())
