"""Online monitors: time per update, ours against rtamt 0.4.10's online monitor, in one process.

For formulas (b), (c) and (d) of benchmarks/monitors.py, each monitor takes the same stream one
sample at a time (rtamt's future formulas pastified, as it requires), in rounds of one short chunk
each on long-lived monitors, after a warm-up of 200 updates; which goes first alternates. The table
gives the least time per update over the rounds, the figure a busy machine perturbs least (as
``timeit`` advises), and their ratio; the JSON file also has the medians and the median over rounds
of the two chunks' ratio. Every run also checks that our online output (updates and
``finish()``) equals our offline signal exactly; rtamt's online monitor is not an oracle (it
disagrees with its own offline result on (b)). A plain Python monotonic deque computing (d) is timed
as a floor: the least any Python monitor can cost per update. Prints a table and writes
``benchmarks/results/online.json``.

    python benchmarks/online.py            # 40 rounds of 1,000 updates (rtamt: 50, 10 for (c))
    python benchmarks/online.py --quick    # 10 rounds
"""

from __future__ import annotations

import abc
import argparse
import collections
import os
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sgda_spec
from benchmarks._common import INTERSECTION_SPEC, RESULTS, metadata, print_header, rtamt_spec, write_rows
from benchmarks.monitors import FORMULAS  # the same formulas as the offline benchmark
from sgda_spec.monitor import offline
from sgda_spec.monitor.online import OnlineMonitor, PartitionOnlineMonitor
from sgda_spec.monitor.program import lower

WARM_UP = 200
TARGET = 10.0  # issue 5: at least 10x faster than rtamt per update


@dataclass
class Row:
    formula: str
    text: str
    delay: int | None
    rtamt_us: float
    ours_us: float
    ratio: float
    target: float
    passed: bool
    rtamt_median_us: float
    ours_median_us: float
    median_round_ratio: float
    ours_updates: int
    rtamt_updates: int
    rounds: int
    exact: bool


class _Stream(abc.ABC):
    """A long-lived monitor of one stream, fed chunk by chunk after a warm-up."""

    def __init__(self, x: list[float], y: list[float]) -> None:
        self.x, self.y, self.k = x, y, 0
        self.run(WARM_UP)

    def run(self, count: int) -> float:
        """Seconds per update over the next ``count`` samples."""
        k = self.k
        start = time.perf_counter()
        self.feed(k, k + count)
        self.k = k + count
        return (time.perf_counter() - start) / count

    @abc.abstractmethod
    def feed(self, start: int, stop: int) -> None:
        """Updates the monitor with samples ``start`` to ``stop - 1`` in a loop of its own: the time per
        update is the loop's, so no call may stand between the loop and the monitor."""


class Ours(_Stream):
    """Our online monitor."""

    def __init__(self, key: str, x: list[float], y: list[float]) -> None:
        self.update = OnlineMonitor(lower([FORMULAS[key][1]])).update
        super().__init__(x, y)

    def feed(self, start: int, stop: int) -> None:
        update, x, y = self.update, self.x, self.y
        for i in range(start, stop):
            update(float(i), x=x[i], y=y[i])


class Rtamt(_Stream):
    """rtamt's online monitor, future formulas pastified, as it requires."""

    def __init__(self, key: str, x: list[float], y: list[float]) -> None:
        self.spec = rtamt_spec(FORMULAS[key][0], ("x", "y"))
        self.spec.pastify()
        super().__init__(x, y)

    def feed(self, start: int, stop: int) -> None:
        spec, x, y = self.spec, self.x, self.y
        for i in range(start, stop):
            spec.update(i, [("x", x[i]), ("y", y[i])])


def deque_round(x: list[float], count: int) -> float:
    """(d) historically[0:20](x < 0.9) as a bare sliding min over 0.9 - x, with the textbook deque."""
    width = 21
    values: collections.deque[float] = collections.deque()
    times: collections.deque[int] = collections.deque()

    def update(k: int, value: float) -> float:
        r = 0.9 - value
        while values and values[-1] >= r:
            values.pop()
            times.pop()
        values.append(r)
        times.append(k)
        if times[0] <= k - width:
            values.popleft()
            times.popleft()
        return values[0]

    for k in range(WARM_UP):
        update(k, x[k])
    start = time.perf_counter()
    for k in range(WARM_UP, WARM_UP + count):
        update(k, x[k])
    return (time.perf_counter() - start) / count


def exact(formula_key: str, x: np.ndarray, y: np.ndarray) -> bool:
    """Our online output, updates and finish(), equals our offline signal bit for bit."""
    program = lower([FORMULAS[formula_key][1]])
    monitor = OnlineMonitor(program)
    got = [monitor.update(float(k), x=float(x[k]), y=float(y[k])) for k in range(len(x))]
    samples = [s for s in got if s is not None] + monitor.finish()
    result = offline.run(program, {"x": x[None], "y": y[None]}, np.array([len(x)]))
    return (np.array_equal([s[1] for s in samples], result.robustness[0][0])
            and np.array_equal([s[2] for s in samples], result.satisfied[0][0]))



def partition_round(spec: sgda_spec.Spec, columns: dict[str, list[float]], count: int) -> float:
    program = spec.program(period=0.05)
    monitor = PartitionOnlineMonitor(program, names=[p.name for p in spec.properties])
    start = time.perf_counter()
    for k in range(count):
        monitor.update(k * 0.05, gap=columns["gap"][k], speed=columns["speed"][k], brake=columns["brake"][k])
    return (time.perf_counter() - start) / count


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="10 rounds instead of 40")
    parser.add_argument("--formulas", default="dbc", help="which of (b), (c), (d) to run, e.g. 'd'")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, default=RESULTS / "online.json")
    args = parser.parse_args(argv)
    meta = metadata(__file__, argv)

    # Rounds alternate short chunks of the two monitors, so that they share the machine's load; the
    # ratio is the median over rounds of the two chunks' ratio.
    rounds = 10 if args.quick else 40
    ours_chunk = 1_000
    rng = np.random.default_rng(args.seed)
    total = WARM_UP + rounds * ours_chunk
    x_array, y_array = rng.uniform(-1, 1, total), rng.uniform(0, 1, total)
    x, y = x_array.tolist(), y_array.tolist()

    print_header(f"{'formula':<9}{'delay':>6}{'rtamt us':>11}{'ours us':>10}{'ratio':>9}{'target':>8}"
                 "  pass  exact")
    rows: list[Row] = []
    for key in args.formulas:
        rtamt_chunk = 10 if key == "c" else 50
        ours, theirs = Ours(key, x, y), Rtamt(key, x, y)
        ours_times: list[float] = []
        rtamt_times: list[float] = []
        for k in range(rounds):
            if k % 2:
                rtamt_times.append(theirs.run(rtamt_chunk))
                ours_times.append(ours.run(ours_chunk))
            else:
                ours_times.append(ours.run(ours_chunk))
                rtamt_times.append(theirs.run(rtamt_chunk))
        ours_us, rtamt_us = min(ours_times) * 1e6, min(rtamt_times) * 1e6
        ratio = rtamt_us / ours_us
        ok = exact(key, x_array[:2_000], y_array[:2_000])
        delay = OnlineMonitor(lower([FORMULAS[key][1]])).delay
        row = Row(key, FORMULAS[key][0], delay, rtamt_us, ours_us, ratio, TARGET, ratio >= TARGET and ok,
                  statistics.median(rtamt_times) * 1e6, statistics.median(ours_times) * 1e6,
                  statistics.median(r / o for r, o in zip(rtamt_times, ours_times, strict=True)),
                  rounds * ours_chunk, rounds * rtamt_chunk, rounds, ok)
        rows.append(row)
        print(f"({key})      {row.delay!s:>6}{rtamt_us:>11.1f}{ours_us:>10.2f}{ratio:>8.1f}x{TARGET:>7.0f}x  "
              f"{'yes' if row.passed else 'NO ':<4}  {'yes' if ok else 'NO'}", flush=True)

    floor_us = min(deque_round(x, ours_chunk) for _ in range(rounds)) * 1e6
    print(f"python deque, (d) alone: {floor_us:.2f} us per update (the floor for a Python monitor)")
    spec = sgda_spec.load_spec(INTERSECTION_SPEC)
    columns = {"gap": rng.uniform(0.1, 5, total).tolist(), "speed": rng.uniform(0.1, 3, total).tolist(),
               "brake": rng.uniform(0, 0.3, total).tolist()}
    partition_us = min(partition_round(spec, columns, ours_chunk) for _ in range(rounds)) * 1e6
    print(f"partition monitor, specs/intersection.spec (3 properties, verdicts every update): "
          f"{partition_us:.2f} us per update")

    return write_rows(args.output, rows,
                      benchmark="online monitors vs rtamt 0.4.10 online (least time per update over rounds)",
                      **meta, quick=args.quick, seed=args.seed, python_deque_floor_us=floor_us,
                      partition_intersection_us=partition_us)


if __name__ == "__main__":
    raise SystemExit(main())
