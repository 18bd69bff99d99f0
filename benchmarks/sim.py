"""Simulator speed, and the experts' coverage of the intersection spec's partition.

    python benchmarks/sim.py                 # speed, then coverage (2,000 episodes per expert)
    python benchmarks/sim.py --no-speed      # coverage only
    python benchmarks/sim.py --coverage 0    # speed only

Speed is simulated control steps per second: the autopilot on one process; on two processes, each
running the one process's episodes (the ratio to one process is the scaling); and lock-step batched
rollouts of a 3x256 float64 MLP with random weights (throttle and brake; the autopilot steers, as in
the paper's turns). Each figure is the best of several repeats; the one- and two-process repeats
alternate in the same worker processes. Next to each wall-clock rate is the rate
per second of CPU time the simulating processes got: on this shared 2-core machine other jobs take
CPU away, which lowers the wall-clock figures (the scaling most) but not these. A pure-Python loop
timed in the same process is the anchor for how fast the machine runs Python at the moment, and the
same loop run on one and on two workers between the simulator's repeats tells how well the machine
scales at those moments: work that shares nothing between processes cannot do better.

Coverage counts each expert's episodes per cell of specs/intersection.spec over uniform-prior
conditions. Prints tables, writes benchmarks/results/sim.json, exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # figures are per core

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim
from benchmarks._common import INTERSECTION_SPEC, RESULTS, ROOT, metadata, write_results
from sgda_spec.sgda.processes import WorkerPool
from sim.parallel import process_pool

TARGET_STEPS_PER_CORE = 8000.0
TARGET_SCALING = 1.6
_SPIN_ITERATIONS = 4_000_000  # about 0.2 s
T = TypeVar("T")


def _conditions(n: int, seed: int) -> tuple[list[sim.Conditions], list[int]]:
    rng = np.random.default_rng(seed)
    conditions = [sim.Conditions.from_mapping(v) for v in sim.CONDITION_SPACE.sample(rng, n)]
    return conditions, rng.integers(0, 2**31 - 1, size=n).tolist()


def _expert_steps(task: tuple[str, int, int]) -> tuple[int, float, float]:
    """(steps, wall seconds, CPU seconds) for `n` expert episodes from conditions seeded by `seed`."""
    expert, n, seed = task
    conditions, seeds = _conditions(n, seed)
    driver = sim.make_expert(expert)
    wall, cpu = time.perf_counter(), time.process_time()
    steps = sum(sim.rollout(driver, c, seed=s).steps for c, s in zip(conditions, seeds, strict=True))
    return steps, time.perf_counter() - wall, time.process_time() - cpu


def _anchor() -> float:
    """Seconds for a fixed pure-Python loop: how fast the machine runs Python at the moment."""
    start = time.perf_counter()
    total = 0
    for i in range(1_000_000):
        total += i
    return time.perf_counter() - start


class _MLP:
    """A 3x256 float64 MLP with random weights, as a stand-in for a learned batch policy."""

    def __init__(self, rng: np.random.Generator, hidden: int = 256, layers: int = 3) -> None:
        sizes = [sim.OBS_DIM, *([hidden] * layers), 3]
        self.weights = [rng.normal(0.0, 1.0 / np.sqrt(a), (a, b)) for a, b in itertools.pairwise(sizes)]
        self.biases = [np.zeros(b) for b in sizes[1:]]
        self.scale = np.array(
            [1.0 / 50, 1.0 / 50, 1.0 / 10, 1.0 / 10, 1, 1, 1.0 / 10, 1, 1, 1.0 / 50, 1.0 / 50]
        )

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = obs.copy()
        x[:, : len(self.scale)] *= self.scale
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = np.maximum(x @ w + b, 0.0)
        z = x @ self.weights[-1] + self.biases[-1]
        pedal = np.tanh(z[:, 0] + 0.5)
        return np.stack([np.maximum(pedal, 0.0), np.maximum(-pedal, 0.0), 0.1 * np.tanh(z[:, 2])], axis=1)


def _batch_steps(batch: int, seed: int) -> tuple[int, float, float]:
    # The autopilot steers (the paper's setup for turns): a random policy left to steer drives off
    # the road within a few dozen steps, a learner's episodes last hundreds.
    conditions, seeds = _conditions(batch, seed)
    policy = _MLP(np.random.default_rng(seed))
    wall, cpu = time.perf_counter(), time.process_time()
    episodes = sim.rollout_batch(policy, conditions, seeds=seeds, steer_expert="autopilot")
    return sum(e.steps for e in episodes), time.perf_counter() - wall, time.process_time() - cpu


def _rates(runs: list[tuple[int, float, float]]) -> tuple[float, float]:
    """The best wall-clock and the best CPU-time rate (steps/s) over repeated runs."""
    return max(steps / wall for steps, wall, _ in runs), max(steps / cpu for steps, _, cpu in runs)


def _spin(iterations: int) -> tuple[int, float, float]:
    """(iterations, wall seconds, CPU seconds) of a pure-Python loop: work that shares nothing between
    processes, so its 2-process scaling is the most this machine gives at the moment."""
    wall, cpu = time.perf_counter(), time.process_time()
    total = 0
    for i in range(iterations):
        total += i
    return iterations, time.perf_counter() - wall, time.process_time() - cpu


Run = tuple[int, float, float]


def _one_then_two(pool: WorkerPool, work: Callable[[T], Run], task: T) -> tuple[Run, Run]:
    """``task`` on one worker, then on both at once (twice the work, the same mix): the runs as
    (steps, wall seconds, CPU seconds), with the CPU the workers' total so that its rate is per core
    (it drops if they slow each other)."""
    (one,) = pool.map(work, [task])
    start = time.perf_counter()
    parts = list(pool.map(work, [task] * 2))
    return one, (sum(p[0] for p in parts), time.perf_counter() - start, sum(p[2] for p in parts))


def speed(repeats: int, episodes: int) -> dict[str, float]:
    anchor = min(_anchor() for _ in range(3))
    sim_runs: list[tuple[Run, Run]] = []
    spin_runs: list[tuple[Run, Run]] = []
    with process_pool(2) as pool:
        list(pool.map(_expert_steps, [("autopilot", 4, 99)] * 2))  # start and warm up both workers
        # One and two processes alternate, both in the pool's workers, and the pure loop between them,
        # so that every ratio compares like with like: the same processes, and the machine's speed at
        # about the same moments (on this shared host it varies by up to 2x from second to second).
        for r in range(repeats):
            sim_runs.append(_one_then_two(pool, _expert_steps, ("autopilot", episodes, r)))
            spin_runs.append(_one_then_two(pool, _spin, _SPIN_ITERATIONS))
    one, one_cpu = _rates([one for one, _ in sim_runs])
    two, two_cpu = _rates([two for _, two in sim_runs])
    spin_scaling = _rates([two for _, two in spin_runs])[0] / _rates([one for one, _ in spin_runs])[0]
    batch, batch_cpu = _rates([_batch_steps(64, 3000 + r) for r in range(repeats)])
    return {
        "anchor_loop_seconds": anchor,
        "autopilot_steps_per_s_1_process": one,
        "autopilot_steps_per_cpu_s_1_process": one_cpu,
        "autopilot_steps_per_s_2_processes": two,
        "autopilot_steps_per_cpu_s_2_processes": two_cpu,
        "scaling_2_processes": two / one,
        "pure_loop_scaling_2_processes": spin_scaling,
        "mlp_lockstep_steps_per_s": batch,
        "mlp_lockstep_steps_per_cpu_s": batch_cpu,
    }


def _cells(task: tuple[str, int, int, int]) -> list[int]:
    import sgda_spec

    expert, n, seed, offset = task
    conditions, seeds = _conditions(offset + n, seed)
    driver = sim.make_expert(expert)
    episodes = [
        sim.rollout(driver, c, seed=s) for c, s in zip(conditions[offset:], seeds[offset:], strict=True)
    ]
    evaluation = sgda_spec.load_spec(INTERSECTION_SPEC).evaluate([e.signals for e in episodes])
    return [int(c) for c in evaluation.cells]


def coverage(episodes: int, seed: int, jobs: int) -> dict[str, list[int]]:
    counts: dict[str, list[int]] = {}
    parts = 4 * jobs
    bounds = np.linspace(0, episodes, parts + 1).astype(int)
    with process_pool(jobs) as pool:
        for expert in sim.EXPERT_NAMES:
            tasks = [(expert, int(b - a), seed, int(a)) for a, b in itertools.pairwise(bounds)]
            cells = [c for chunk in pool.map(_cells, tasks) for c in chunk]
            counts[expert] = np.bincount(cells, minlength=8).tolist()
    return counts


def _describe_cell(index: int) -> str:
    names = ("avoid_collisions", "do_not_halt", "do_not_abruptly_brake")
    return " & ".join(n if index >> i & 1 else f"!{n}" for i, n in enumerate(names))


def _print_speed(figures: dict[str, float], load: float, checks: dict[str, bool]) -> None:
    print(
        f"load average before the run: {load:.2f} (other processes compete for the 2 cores when above ~0.3)"
    )
    print(f"anchor: a pure-Python loop took {1e3 * figures['anchor_loop_seconds']:.0f} ms")
    print(f"{'':26} {'steps/s':>9} {'per CPU-s':>10} {'target':>15}")
    rows = [
        (
            "autopilot, 1 process",
            figures["autopilot_steps_per_s_1_process"],
            f"{figures['autopilot_steps_per_cpu_s_1_process']:.0f}",
            f">= {TARGET_STEPS_PER_CORE:.0f}",
            checks["autopilot 1 process"],
        ),
        (
            "autopilot, 2 processes",
            figures["autopilot_steps_per_s_2_processes"],
            f"{figures['autopilot_steps_per_cpu_s_2_processes']:.0f}",
            f"x{math.floor(100 * figures['scaling_2_processes']) / 100:.2f} >= {TARGET_SCALING}",
            checks["autopilot 2 processes"],
        ),
        (
            "3x256 MLP lock-step, B=64",
            figures["mlp_lockstep_steps_per_s"],
            f"{figures['mlp_lockstep_steps_per_cpu_s']:.0f}",
            f">= {TARGET_STEPS_PER_CORE:.0f}",
            checks["MLP lock-step"],
        ),
    ]
    for label, value, cpu, target, ok in rows:
        print(f"{label:26} {value:9.0f} {cpu:>10} {target:>15}  {'ok' if ok else 'MISSED'}")
    ceiling = figures["pure_loop_scaling_2_processes"]
    print(f"a pure-Python loop, interleaved with these runs, scaled x{ceiling:.2f} on 2 processes: the "
          f"simulator got {figures['scaling_2_processes'] / ceiling:.0%} of what the machine gave")


def _print_coverage(counts: dict[str, list[int]], episodes: int, seed: int) -> None:
    print(f"cells of {INTERSECTION_SPEC.relative_to(ROOT)}, {episodes} uniform-prior episodes per expert "
          f"(seed {seed})")
    print(f"{'cell':>4}  {'':<62}" + "".join(f"{e:>11}" for e in counts))
    for index in range(8):
        print(f"{index:>4}  {_describe_cell(index):<62}" + "".join(f"{counts[e][index]:>11}" for e in counts))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--speed", action=argparse.BooleanOptionalAction, default=True, help="measure speed")
    parser.add_argument("--repeats", type=int, default=10, help="repeats per speed figure (the best is kept)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per speed repeat")
    parser.add_argument(
        "--coverage", type=int, default=2000, help="episodes per expert for coverage (0: skip)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the coverage conditions")
    parser.add_argument("--jobs", type=int, default=2, help="processes for the coverage run")
    args = parser.parse_args(argv)

    meta = metadata(__file__, argv)
    results: dict[str, object] = {
        **meta,
        "targets": {"steps_per_s_per_core": TARGET_STEPS_PER_CORE, "scaling_2_processes": TARGET_SCALING},
    }
    checks: dict[str, bool] = {}
    if args.speed:
        figures = speed(args.repeats, args.episodes)
        results["speed"] = figures
        checks["autopilot 1 process"] = figures["autopilot_steps_per_s_1_process"] >= TARGET_STEPS_PER_CORE
        checks["autopilot 2 processes"] = figures["scaling_2_processes"] >= TARGET_SCALING
        checks["MLP lock-step"] = figures["mlp_lockstep_steps_per_s"] >= TARGET_STEPS_PER_CORE
        _print_speed(figures, meta["load_average"], checks)
    if args.coverage > 0:
        counts = coverage(args.coverage, args.seed, args.jobs)
        results["coverage"] = {"episodes": args.coverage, "seed": args.seed, "cells": counts}
        for expert, row in counts.items():
            checks[f"{expert} covers all 8 cells"] = min(row) > 0
        print()
        _print_coverage(counts, args.coverage, args.seed)

    results["checks"] = checks
    print()
    write_results(RESULTS / "sim.json", results)
    missed = [name for name, ok in checks.items() if not ok]
    if missed:
        print("missed: " + "; ".join(missed))
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
