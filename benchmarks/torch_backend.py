"""The torch back end on the CPU: batch throughput relative to the numpy back end, in one process.

For formulas (a)-(e) of benchmarks/monitors.py on a batch of 1,000 traces x 500 samples (and one
trace of 10,000), it times the full robustness and verdict signals: numpy (``offline.run``, float64),
torch exact in float64 and float32, torch smooth (temperature 0.1) in float32, and the smooth
forward plus backward pass (the gradient of the summed time-0 robustness with respect to both
signals), which is what a falsifier or a training loss pays per step. The least time over runs; the ratio
is numpy's time over torch's (above 1: torch is faster). Each case also checks that exact float64
agrees with numpy to 1e-12. ``--threads`` sets ``torch.set_num_threads`` (default 1: numpy's ufuncs
use one thread too). Prints a table and writes ``benchmarks/results/torch_backend.json``.

    python benchmarks/torch_backend.py               # the batch and the long trace, 1 thread
    python benchmarks/torch_backend.py --quick       # the batch only, shorter budget
    python benchmarks/torch_backend.py --threads 2
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import (
    RESULTS,
    least_seconds,
    max_abs_difference,
    metadata,
    print_header,
    write_results,
)
from benchmarks.monitors import FORMULAS  # the same formulas as the offline benchmark
from sgda_spec.monitor import offline
from sgda_spec.monitor import torch_backend as tb
from sgda_spec.monitor.program import lower


@dataclass
class Row:
    formula: str
    traces: int
    length: int
    numpy_ms: float
    torch64_ms: float
    torch32_ms: float
    smooth32_ms: float
    smooth32_backward_ms: float
    ratio64: float
    ratio32: float
    ratio_smooth32: float
    max_abs_difference64: float


def bench(key: str, x: np.ndarray, y: np.ndarray, *, budget: float) -> Row:
    program = lower([FORMULAS[key][1]])
    n, length = x.shape
    lengths = np.full(n, length, dtype=np.int64)
    numpy_signals = {"x": x, "y": y}
    t64 = {"x": torch.as_tensor(x), "y": torch.as_tensor(y)}
    t32 = {k: v.to(torch.float32) for k, v in t64.items()}
    lengths_t = torch.as_tensor(lengths)

    numpy_s = least_seconds(lambda: offline.run(program, numpy_signals, lengths), budget=budget)
    with torch.no_grad():
        torch64_s = least_seconds(lambda: tb.run(program, t64, lengths_t), budget=budget)
        torch32_s = least_seconds(lambda: tb.run(program, t32, lengths_t), budget=budget)
        smooth_s = least_seconds(lambda: tb.run(program, t32, lengths_t, temperature=0.1), budget=budget)

    def forward_backward() -> None:
        leaves = {k: v.clone().requires_grad_(True) for k, v in t32.items()}
        rob = tb.run(program, leaves, lengths_t, temperature=0.1).robustness[0]
        rob[:, 0].sum().backward()

    backward_s = least_seconds(forward_backward, budget=budget)

    expected = offline.run(program, numpy_signals, lengths).robustness[0]
    got = tb.run(program, t64, lengths_t).robustness[0].numpy()
    difference = max_abs_difference(expected, got)
    if difference > 1e-12:
        raise SystemExit(f"({key}) torch float64 differs from numpy by {difference:g}")
    return Row(key, n, length, numpy_s * 1e3, torch64_s * 1e3, torch32_s * 1e3, smooth_s * 1e3,
               backward_s * 1e3, numpy_s / torch64_s, numpy_s / torch32_s, numpy_s / smooth_s, difference)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="the batch only, shorter time budget")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    parser.add_argument("--formulas", default="abcde")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, default=RESULTS / "torch_backend.json")
    args = parser.parse_args(argv)
    meta = metadata(__file__, argv)
    torch.set_num_threads(args.threads)

    rng = np.random.default_rng(args.seed)
    shapes = [(1000, 500)] if args.quick else [(1000, 500), (1, 10_000)]
    budget = 0.3 if args.quick else 1.5
    cases = [(rng.uniform(-1, 1, shape), rng.uniform(0, 1, shape)) for shape in shapes]

    print_header(f"{'formula':<8}{'traces x T':>13}{'numpy ms':>10}{'torch64':>9}{'torch32':>9}"
                 f"{'smooth32':>9}{'+backward':>10}   numpy/torch: f64   f32  smooth")
    rows: list[Row] = []
    for key in args.formulas:
        for x, y in cases:
            row = bench(key, x, y, budget=budget)
            rows.append(row)
            shape = f"{row.traces} x {row.length}"
            print(f"({key})    {shape:>13}{row.numpy_ms:>10.2f}{row.torch64_ms:>9.2f}{row.torch32_ms:>9.2f}"
                  f"{row.smooth32_ms:>9.2f}{row.smooth32_backward_ms:>10.2f}"
                  f"{row.ratio64:>19.2f}{row.ratio32:>6.2f}{row.ratio_smooth32:>8.2f}", flush=True)
    print("times in ms (least of the runs); ratios above 1: torch faster than numpy")

    write_results(args.output, {
        "benchmark": "torch back end (CPU) vs the numpy back end (least wall time of the runs, full signals)",
        **meta,
        "torch": torch.__version__,
        "quick": args.quick,
        "threads": args.threads,
        "seed": args.seed,
        "rows": [asdict(r) for r in rows],
    })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
