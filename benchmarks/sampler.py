"""Where the sampling phase's time goes: the guided samplers' cost per proposal, and what of it is
optuna's Gaussian process.

    python benchmarks/sampler.py              # one paper round: 100 prior samples, 100 guided asks
    python benchmarks/sampler.py --asks 200   # a longer round

The sampling phase of a paper seed (benchmarks/experiment.py) is almost all the samplers' ``propose``:
SGDA and the single-specification baseline ask optuna's ``GPSampler`` once per guided sample (100 a
round, 2 rounds each: 400 asks a seed), Ind. Props asks the cross-entropy sampler. This script feeds
each sampler the way the methods do, on synthetic outcomes (the learner's episodes cost nothing here):
the round's k/2 = 100 prior samples first, then one ask per guided sample, SGDA's targets cycling
over the 8 cells, the single-specification baseline's one target. It reports the CPU seconds per ask
by the number of samples the sampler has seen, and for the GP, under cProfile in a second pass (the
shares, not the times, are read from it), the share spent in optuna's kernel fit
(``fit_kernel_params``), in its acquisition optimisation (``_optimize_acqf``), in the
``torch.device("cpu")`` mode optuna wraps its sampling in (the mode's own dispatch, tottime), and in
our code around it (the objective and its exploration bonus, ``sgda_spec/sgda/samplers.py``).
Cross-entropy is the anchor: the cheap sampler the project has (another algorithm, other proposals).
No target: the numbers say which part of a seed is optuna's algorithm and so cannot be made faster
without changing the proposals, and thus every result.
"""

from __future__ import annotations

import argparse
import cProfile
import itertools
import os
import pstats
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim
from benchmarks._common import RESULTS, metadata, write_results
from sgda_spec.sgda.samplers import BayesianSampler, CrossEntropySampler, GuidedSampler, Sample, Target

CELLS = 8
SEEDED = 100
ASKS_PER_SEED = 400  # SGDA's and Single-Spec's GP asks in a paper seed: 2 methods x 2 rounds x 100
PARTS = {
    "kernel fit": ("gp.py", "fit_kernel_params", "cumulative"),
    "acquisition": ("_gp/sampler.py", "_optimize_acqf", "cumulative"),
    "device mode": ("torch/utils/_device.py", "__torch_function__", "tottime"),
}


def _sample(rng: np.random.Generator, conditions: dict[str, Any], origin: str, seed: int) -> Sample:
    robustness = rng.normal(size=3)
    return Sample(
        conditions=conditions, seed=seed, cell=int((robustness > 0) @ np.array([4, 2, 1])),
        robustness=robustness, always=robustness - 0.5, cell_robustness=rng.normal(size=CELLS),
        path=np.cumsum(rng.normal(size=(64, 3)), axis=0), log_density=float("nan"), origin=origin,
    )  # fmt: skip


def _round(make: Callable[[], GuidedSampler], target: Callable[[int], Target], asks: int,
           maneuver: str) -> list[tuple[int, float]]:  # fmt: skip
    """(samples seen, CPU seconds) of each ask of one round."""
    rng = np.random.default_rng(0)
    space = sim.CONDITION_SPACE.restrict(ego_maneuver=maneuver)
    samples = [_sample(rng, c, "prior", i) for i, c in enumerate(space.sample(rng, SEEDED))]
    sampler = make()
    out = []
    for i in range(asks):
        start = time.process_time()
        (proposal,) = sampler.propose(target(i), samples, 1)
        out.append((len(samples), time.process_time() - start))
        samples.append(_sample(rng, proposal.conditions, proposal.origin, SEEDED + i))
    return out


def _shares(call: Callable[[], object]) -> dict[str, float]:
    profile = cProfile.Profile()
    profile.runcall(call)
    stats = pstats.Stats(profile)
    table: dict[tuple[str, int, str], tuple[Any, ...]] = stats.stats  # type: ignore[attr-defined]
    total = stats.total_tt  # type: ignore[attr-defined]
    shares = {}
    for part, (file, function, column) in PARTS.items():
        index = 2 if column == "tottime" else 3
        found = [row[index] for (path, _, name), row in table.items()
                 if path.endswith(file) and name == function]  # fmt: skip
        shares[part] = max(found, default=0.0) / total if column == "cumulative" else sum(found) / total
    ours = [row for (path, _, name), row in table.items()
            if path.endswith("sgda/samplers.py") and name in ("values", "path_distance")]  # fmt: skip
    shares["ours (objective, bonus)"] = max((r[3] for r in ours), default=0.0) / total
    return shares


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--asks", type=int, default=100, help="guided asks per round (1..1000; paper: 100)")
    parser.add_argument("--maneuver", default="straight", choices=("straight", "left", "right"))
    args = parser.parse_args(argv)
    if not 1 <= args.asks <= 1000:
        parser.error("--asks must lie in 1..1000")
    meta = metadata(__file__, argv)
    torch.set_num_threads(1)  # as the experiment's workers run
    space = sim.CONDITION_SPACE.restrict(ego_maneuver=args.maneuver)
    samplers: dict[str, tuple[Callable[[], GuidedSampler], Callable[[int], Target]]] = {
        "GP, SGDA's cells": (lambda: BayesianSampler(space, seed=0, exploration=0.05),
                             lambda i: Target("cell", i % CELLS)),
        "GP, Single-Spec": (lambda: BayesianSampler(space, seed=0, exploration=0.05),
                            lambda i: Target("violate_all")),
        "cross-entropy": (lambda: CrossEntropySampler(space, seed=0, exploration=0.05, elite_fraction=0.2,
                                                      smoothing=0.7, importance=True),
                          lambda i: Target("violate", i % 3)),
    }  # fmt: skip
    print(f"load average before: {meta['load_average']:.2f} (2 cores, shared)")
    print(f"one round: {SEEDED} prior samples, then {args.asks} asks; CPU ms per ask by samples seen")
    quarters = [SEEDED + args.asks * q // 4 for q in range(5)]
    spans = list(itertools.pairwise(quarters))
    print(f"{'sampler':<20}" + "".join(f"{f'{a}-{b}':>12}" for a, b in spans) + f"{'mean':>10}")
    rows: dict[str, Any] = {}
    for name, (make, target) in samplers.items():
        asks = _round(make, target, args.asks, args.maneuver)
        by = [[s for n, s in asks if a <= n < b] for a, b in spans]
        mean = sum(s for _, s in asks) / len(asks)
        rows[name] = {"asks": asks, "mean_seconds": mean}
        print(f"{name:<20}" + "".join(f"{1e3 * sum(b) / max(1, len(b)):>12.0f}" for b in by)
              + f"{1e3 * mean:>10.0f}")  # fmt: skip
    gp = (rows["GP, SGDA's cells"]["mean_seconds"] + rows["GP, Single-Spec"]["mean_seconds"]) / 2
    ce = rows["cross-entropy"]["mean_seconds"]
    print(f"\nGP asks of a paper seed ({ASKS_PER_SEED}, half SGDA's, half Single-Spec's): about "
          f"{ASKS_PER_SEED * gp:.0f} CPU s at this round's means; cross-entropy: "
          f"{ASKS_PER_SEED * ce:.1f} s")  # fmt: skip
    make, target = samplers["GP, SGDA's cells"]
    profiled = min(args.asks, 40)
    shares = _shares(lambda: _round(make, target, profiled, args.maneuver))
    print(f"GP time by part (cProfile, SGDA's first {profiled} asks; the parts overlap: the device mode "
          "runs inside both):")  # fmt: skip
    for part, share in shares.items():
        print(f"  {part:<24}{share:>7.0%}")
    write_results(RESULTS / "sampler.json", {
        **meta, "torch": torch.__version__, "samplers": rows, "gp_shares": shares,
        "asks_per_seed": ASKS_PER_SEED, "seed_gp_seconds": ASKS_PER_SEED * gp,
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
