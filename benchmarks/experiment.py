"""Where a seed's time goes: the SGDA experiment phase by phase, each phase beside its floor.

    python benchmarks/experiment.py                      # the --quick profile (target: under 60 s)
    python benchmarks/experiment.py --paper              # one paper seed, the four methods
    python benchmarks/experiment.py --paper --frames 20  # the same with 1 s of history
    python benchmarks/experiment.py --scaling 2          # --workers 1..cores, one seed and two
    python benchmarks/experiment.py --fused-adam         # the learner's fused-Adam option

The experiment runs from scratch on worker processes, as ``sgda-spec experiment`` does, with two
recorders that change no result: every job reports its wall and CPU time, and every batch of episodes
its driver (expert or learner), steps, wall and CPU time. Before the run, in this process and on one
thread, the floors are measured (least CPU time of a few repeats): the fp32 matrix products of a
training step of the run's MLP (forward and backward, at the batch size; Adam, ReLU and the loss left
out), the simulator's expert steps per second (``sim.rollout``), and its lock-step rate with a policy
that costs nothing plus the float64 products of the learner's inference. A phase's floor is its work
over those rates: training FLOPs over the matrix products' throughput, episode steps over the steps
per second. Beside them, train_bc (with and without fused Adam) and a bare torch loop over the same MLP
and data.

Phases: test set (the test jobs), initial data (the initial jobs but their training), training (every
training), pool rollouts and round demonstrations (the arms' learner and expert episodes; a shadowed one,
the DAgger methods', counts as both), sampling (the rest of the arms: samplers, classification,
checkpoints), evaluation (the evaluation jobs), idle (workers without a job, and start-up). Wall is
summed over jobs (worker-seconds); CPU is measured per job and per batch of episodes, and split within a
job's other phases in proportion to their wall time; idle workers count at the share of a core the busy
ones got. On a shared host other processes take wall time away, hardly CPU time: the --paper target is
the run's CPU within 1.5x the sum of the floors (wall x workers is shown beside it), the --quick target
60 s of wall time (with the wall at a full core per worker, wall x that share, beside it).
Prints tables, writes
``benchmarks/results/experiment-<profile>[-<expert>-<maneuver>][-frames<N>].json``
(``experiment-scaling-<profile>.json`` with --scaling: one row per seed count and number of workers),
exits 1 if the target is missed.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import itertools
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_CBWR", "AVX2")  # what ``sgda-spec experiment`` sets: its bits, its speed

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim
from benchmarks._common import RESULTS, metadata, write_results
from benchmarks._recorders import Recorded, measured
from sgda_spec.sgda import store
from sgda_spec.sgda.cli import from_arguments
from sgda_spec.sgda.cli import parser as experiment_parser
from sgda_spec.sgda.executors import LocalExecutor, Session
from sgda_spec.sgda.layout import RunLayout
from sgda_spec.sgda.learner import BCConfig, train_bc
from sgda_spec.sgda.loop import Job
from sgda_spec.sgda.runner import run_experiment
from sim.experiment import PLUGIN

QUICK_TARGET_SECONDS = 60.0
PAPER_TARGET_RATIO = 1.5
PHASES = (
    "test set", "initial data", "training", "pool rollouts", "round demonstrations", "sampling",
    "evaluation", "idle",
)  # fmt: skip


# --- floors, measured in this process ------------------------------------------------------------------


def _best(call: Any, repeats: int) -> float:
    """The least CPU time of ``call`` over ``repeats`` runs: on a shared host, what other processes
    perturb least (they take wall time away, hardly CPU time)."""
    best = math.inf
    for _ in range(repeats):
        start = time.process_time()
        call()
        best = min(best, time.process_time() - start)
    return best


def matmul_step_seconds(sizes: Sequence[int], batch: int, dtype: torch.dtype = torch.float32) -> float:
    """Seconds of the matrix products of one training step of an MLP of layer ``sizes`` on ``batch``
    rows, on one thread: per layer the forward product (with its bias), and backward the input's
    gradient (not for the first layer) and the weight's, as torch's autograd computes them."""
    torch.set_num_threads(1)
    generator = torch.Generator().manual_seed(0)
    total = 0.0
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        x = torch.rand(batch, n_in, generator=generator, dtype=dtype)
        w = torch.rand(n_out, n_in, generator=generator, dtype=dtype)
        b = torch.rand(n_out, generator=generator, dtype=dtype)
        dy = torch.rand(batch, n_out, generator=generator, dtype=dtype)
        products = [lambda x=x, w=w, b=b: torch.addmm(b, x, w.t()), lambda dy=dy, x=x: dy.t().mm(x)]
        if i > 0:
            products.append(lambda dy=dy, w=w: dy.mm(w))
        for product in products:
            repeats = max(3, int(2e8 / (2 * batch * n_in * n_out)))
            total += _best(lambda p=product, n=repeats: [p() for _ in range(n)], 5) / repeats
    return total


def training_flops(sizes: Sequence[int]) -> int:
    """FLOPs of those products per training row."""
    return sum(2 * a * b * (3 if i > 0 else 2) for i, (a, b) in enumerate(itertools.pairwise(sizes)))


def inference_row_seconds(sizes: Sequence[int], batch: int) -> float:
    """Seconds per row of the float64 products of a policy's inference on ``batch`` rows (numpy)."""
    rng = np.random.default_rng(0)
    layers = [(rng.random((b, a)), rng.random(b)) for a, b in itertools.pairwise(sizes)]
    x = rng.random((batch, sizes[0]))

    def forward() -> None:
        for _ in range(20):
            h = x
            for w, b in layers:
                h = h @ w.T + b

    return _best(forward, 5) / 20 / batch


class _Idle:
    """A policy that costs nothing: constant actions."""

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        return np.tile([0.3, 0.0, 0.0], (observations.shape[0], 1))


def simulator_rates(expert: str, maneuver: str, episodes: int) -> dict[str, float]:
    """Steps per second of ``sim.rollout`` with the expert, and of lock-step rollouts with a policy
    that costs nothing (the expert steering in turns, as the learner's episodes do), over prior draws."""
    space = sim.CONDITION_SPACE.restrict(ego_maneuver=maneuver)
    rng = np.random.default_rng(0)
    conditions = [sim.Conditions.from_mapping(c) for c in space.sample(rng, episodes)]
    seeds = list(range(episodes))
    driver = sim.make_expert(expert)
    steer = None if maneuver == "straight" else expert

    def experts() -> int:
        return sum(sim.rollout(driver, c, seed=s).steps for c, s in zip(conditions, seeds, strict=True))

    def lock_step() -> int:
        episodes = sim.rollout_batch(_Idle(), conditions, seeds=seeds, steer_expert=steer)
        return sum(e.steps for e in episodes)

    expert_steps, idle_steps = experts(), lock_step()
    return {
        "expert_steps_per_s": expert_steps / _best(experts, 2),
        "lockstep_steps_per_s": idle_steps / _best(lock_step, 2),
    }


def training_anchor(sizes: Sequence[int], pairs: int, epochs: int, step_seconds: float) -> dict[str, float]:
    """Pair-epochs per second of train_bc (and with fused Adam), of a bare torch loop over the same MLP,
    batch and data (one thread), and of the matrix products alone (the floor)."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(pairs, sizes[0]))
    actions = rng.uniform(size=(pairs, sizes[-1]))
    config = BCConfig(hidden=tuple(sizes[1:-1]), epochs=epochs)
    train_bc(obs[:1000], actions[:1000], config=BCConfig(hidden=config.hidden, epochs=1), seed=0)
    ours = _best(lambda: train_bc(obs, actions, config=config, seed=0), 2)
    fused_config = dataclasses.replace(config, fused_adam=True)
    fused = _best(lambda: train_bc(obs, actions, config=fused_config, seed=0), 2)

    torch.set_num_threads(1)
    layers: list[torch.nn.Module] = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        layers.append(torch.nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(torch.nn.ReLU())
    model = torch.nn.Sequential(*layers)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    x = torch.from_numpy(obs.astype(np.float32))
    y = torch.from_numpy(actions.astype(np.float32))

    def loop() -> None:
        for _ in range(epochs):
            order = torch.randperm(pairs)
            for i in range(0, pairs, config.batch_size):
                batch = order[i : i + config.batch_size]
                optimiser.zero_grad()
                torch.nn.functional.mse_loss(model(x[batch]), y[batch]).backward()
                optimiser.step()

    bare = _best(loop, 2)
    floor = pairs * epochs * step_seconds / config.batch_size
    return {
        "pairs": pairs,
        "epochs": epochs,
        "ours_pair_epochs_per_s": pairs * epochs / ours,
        "fused_adam_pair_epochs_per_s": pairs * epochs / fused,
        "bare_pair_epochs_per_s": pairs * epochs / bare,
        "floor_pair_epochs_per_s": pairs * epochs / floor,
        "ours_over_bare": ours / bare,
        "ours_over_floor": ours / floor,
        "fused_adam_over_floor": fused / floor,
        "bare_over_floor": bare / floor,
    }


# --- recording the run ---------------------------------------------------------------------------------

@dataclasses.dataclass
class _MeasuredSession:
    inner: Session
    log: str

    @property
    def slots(self) -> int:
        return self.inner.slots

    def submit(self, job: Job) -> None:
        args = (self.log, str(job.key), job.function, *job.args)
        self.inner.submit(dataclasses.replace(job, function=measured, args=args))

    def wait(self, timeout: float) -> Any:
        return self.inner.wait(timeout)


@dataclasses.dataclass(frozen=True)
class _MeasuredExecutor:
    """LocalExecutor(workers), each job recording its wall and CPU time."""

    workers: int
    log: str

    @contextlib.contextmanager
    def session(self, run_dir: Path) -> Iterator[Session]:
        with LocalExecutor(self.workers).session(run_dir) as inner:
            yield _MeasuredSession(inner, self.log)


# --- the phases ----------------------------------------------------------------------------------------


def _timings(run_dir: Path, key: str) -> dict[str, float]:
    """The loop's own phase timings of a job, from the files it wrote."""
    kind, *rest = key.split(":")
    layout = RunLayout(run_dir)
    if kind == "initial":
        paths = [layout.initial(int(rest[0])) / RunLayout.STATE]
    elif kind == "arm":
        paths = [path / RunLayout.STATE for path in layout.rounds_present(int(rest[0]), rest[1])]
    else:
        return {}
    total: dict[str, float] = {}
    for path in paths:
        for phase, seconds in store.read_json(path)["timings"].items():
            total[phase] = total.get(phase, 0.0) + seconds
    return total


def _training_pairs(run_dir: Path, epochs: int) -> int:
    """Pair-epochs of every training of the run: the initial learners' and each round's, on the data
    aggregated up to it."""
    def rows(directory: Path) -> int:
        return int(store.read_arrays(directory / RunLayout.DATA)["lengths"].sum())

    layout = RunLayout(run_dir)
    config = store.read_json(layout.manifest)["config"]
    total = 0
    for seed in config["seeds"]:
        initial = rows(layout.initial(seed))
        total += initial
        for method in config["methods"]:
            aggregated = initial
            for path in layout.rounds_present(seed, method):
                aggregated += rows(path)
                total += aggregated
    return total * epochs


@dataclasses.dataclass
class _Phase:
    wall: float = 0.0
    cpu: float = 0.0
    floor: float | None = None

    def add(self, wall: float, cpu: float, floor: float | None = None) -> None:
        self.wall += wall
        self.cpu += cpu
        if floor is not None:
            self.floor = (self.floor or 0.0) + floor


def phases(
    run_dir: Path, log: Path, *, wall: float, workers: int, floors: dict[str, float], epochs: int
) -> tuple[dict[str, _Phase], dict[str, float]]:
    """Each phase's worker-seconds, CPU seconds and floor, from the recorders' files and the run's; and
    the wall seconds of the sampling phase's sampler and classification."""
    jobs: dict[str, dict[str, float]] = {}
    episodes: dict[str, list[dict[str, Any]]] = {}
    for path in log.glob("*.jsonl"):
        for line in path.read_text().splitlines():
            record = json.loads(line)
            if "driver" in record:
                episodes.setdefault(record["job"], []).append(record)
            else:
                jobs[record["job"]] = record
    expert_rate, learner_rate = floors["expert_steps_per_s"], floors["learner_steps_per_s"]
    out = {name: _Phase() for name in PHASES}
    detail: dict[str, float] = {}  # the sampling phase's parts, by the loop's timings (wall)
    for key, job in jobs.items():
        kind = key.split(":")[0]
        runs = episodes.get(key, [])
        expert = [r for r in runs if r["driver"] == "expert"]
        learner = [r for r in runs if r["driver"] == "learner"]
        # A shadowed episode (the DAgger methods') steps the learner and the expert at every step.
        shadowed = [r for r in runs if r["driver"] == "shadowed"]
        expert_floor = sum(r["steps"] for r in expert) / expert_rate
        learner_floor = sum(r["steps"] for r in learner) / learner_rate
        shadow_floor = sum(r["steps"] for r in shadowed) * (1 / expert_rate + 1 / learner_rate)
        if kind == "test":
            out["test set"].add(job["wall"], job["cpu"], expert_floor)
            continue
        if kind == "eval":
            out["evaluation"].add(job["wall"], job["cpu"], learner_floor)
            continue
        # The rest of an initial or arm job is split by the loop's own timings, its CPU in proportion.
        timings = _timings(run_dir, key)
        in_episodes = [sum(r[k] for r in runs) for k in ("wall", "cpu")]
        rest_wall, rest_cpu = job["wall"] - in_episodes[0], job["cpu"] - in_episodes[1]
        share = rest_cpu / rest_wall if rest_wall > 0 else 1.0
        training = timings.get("training", 0.0)
        out["training"].add(training, training * share)
        rest = (rest_wall - training, rest_cpu - training * share)
        if kind == "initial":
            out["initial data"].add(job["wall"] - training, job["cpu"] - training * share, expert_floor)
        else:
            for phase, records, floor in (
                ("pool rollouts", learner, learner_floor),
                ("round demonstrations", expert + shadowed, expert_floor + shadow_floor),
            ):
                out[phase].add(sum(r["wall"] for r in records), sum(r["cpu"] for r in records), floor)
            out["sampling"].add(*rest)
            for part in ("sampler", "classification"):
                detail[part] = detail.get(part, 0.0) + timings.get(part, 0.0)
    out["training"].floor = _training_pairs(run_dir, epochs) * floors["training_pair_seconds"]
    busy = sum(job["wall"] for job in jobs.values())
    # Idle workers use no CPU; at the share of a core the busy ones got, they would have used this.
    share = sum(job["cpu"] for job in jobs.values()) / busy
    idle = max(0.0, wall * workers - busy)
    out["idle"].add(idle, idle * share)
    return out, detail


# --- running -------------------------------------------------------------------------------------------


def _options(args: argparse.Namespace, seeds: Sequence[int]) -> list[str]:
    return [
        *([] if args.paper else ["--quick"]),
        *(["--frames", str(args.frames)] if args.frames != 1 else []),
        "--expert", args.expert, "--maneuver", args.maneuver,
        *(["--fused-adam"] if args.fused_adam else []),
        "--seeds", *map(str, seeds),
        "--no-progress",
    ]  # fmt: skip


def run(
    args: argparse.Namespace, seeds: Sequence[int], workers: int, floors: dict[str, float]
) -> dict[str, Any]:
    """One run from scratch: its wall time, phases and results."""
    options = experiment_parser(PLUGIN, "intersection").parse_args(_options(args, seeds))
    problem, config, _ = from_arguments(options, PLUGIN)
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = Path(args.run_dir) if args.run_dir else Path(scratch) / "run"
        if run_dir.exists():
            raise SystemExit(f"{run_dir} exists; the benchmark times a run from scratch")
        log = Path(scratch) / "log"
        log.mkdir()
        environment = functools.partial(Recorded, problem.environment, str(log))
        recorded = dataclasses.replace(problem, environment=environment)
        cpu_before = os.times()
        start = time.perf_counter()
        results = run_experiment(
            recorded, config, run_dir, executor=_MeasuredExecutor(workers, str(log)), progress=False
        ).to_json()
        wall = time.perf_counter() - start
        cpu_after = os.times()
        found, detail = phases(
            run_dir, log, wall=wall, workers=workers, floors=floors, epochs=config.learner.epochs
        )
    busy = [p for name, p in found.items() if name != "idle"]
    share = sum(p.cpu for p in busy) / sum(p.wall for p in busy)
    return {
        "seeds": list(seeds),
        "workers": workers,
        "wall_seconds": wall,
        # The share of a core a busy worker got; at a full core, the run would have taken about
        # wall x share (each job shrinks alike, so the schedule keeps its shape).
        "core_share": share,
        "estimated_wall_seconds": wall * share,
        # Every process of the run: this driver and its (joined) workers.
        "cpu_seconds": sum(cpu_after[i] - cpu_before[i] for i in range(4)),
        "phases": {name: dataclasses.asdict(p) for name, p in found.items()},
        "sampling_detail": detail,
        "outcome_matching": {
            name: method["summary"]["outcome_matching"]["mean"] for name, method in results["methods"].items()
        },
    }


def measure_floors(args: argparse.Namespace) -> dict[str, Any]:
    profile = PLUGIN.full if args.paper else PLUGIN.quick
    columns = 3 if args.maneuver == "straight" else 2
    sizes = [args.frames * sim.OBS_DIM, *profile.hidden, columns]
    batch = BCConfig().batch_size
    step = matmul_step_seconds(sizes, batch)
    rates = simulator_rates(args.expert, args.maneuver, 40)
    inference = inference_row_seconds(sizes, 64)
    anchor = training_anchor(sizes, 20_000, 3, step)
    return {
        "mlp_sizes": sizes,
        "batch": batch,
        "training_step_seconds": step,
        "training_pair_seconds": step / batch,
        "matmul_gflops": training_flops(sizes) * batch / step / 1e9,
        "expert_steps_per_s": rates["expert_steps_per_s"],
        "lockstep_steps_per_s": rates["lockstep_steps_per_s"],
        "inference_row_seconds": inference,
        "learner_steps_per_s": 1.0 / (1.0 / rates["lockstep_steps_per_s"] + inference),
        "training_anchor": anchor,
    }


def _print_floors(floors: dict[str, Any]) -> None:
    anchor = floors["training_anchor"]
    print(f"floors (this process, one thread), MLP {floors['mlp_sizes']}, batch {floors['batch']}")
    print(f"  fp32 matrix products of a training step: {1e3 * floors['training_step_seconds']:.2f} ms "
          f"({floors['matmul_gflops']:.1f} GFLOP/s)")  # fmt: skip
    print(f"  simulator: expert {floors['expert_steps_per_s']:,.0f} steps/s; lock step "
          f"{floors['lockstep_steps_per_s']:,.0f} steps/s + float64 inference "
          f"{1e6 * floors['inference_row_seconds']:.1f} us/row -> learner "
          f"{floors['learner_steps_per_s']:,.0f} steps/s")  # fmt: skip
    print(f"  training {anchor['pairs']:,} pairs x {anchor['epochs']} epochs: train_bc "
          f"{anchor['ours_pair_epochs_per_s']:,.0f} pair-epochs/s, bare torch loop "
          f"{anchor['bare_pair_epochs_per_s']:,.0f}, matrix products "
          f"{anchor['floor_pair_epochs_per_s']:,.0f}: train_bc x{anchor['ours_over_bare']:.2f} the bare "
          f"loop, x{anchor['ours_over_floor']:.2f} the floor; with --fused-adam "
          f"x{anchor['fused_adam_over_floor']:.2f}")  # fmt: skip


def _print_phases(run: dict[str, Any]) -> tuple[float, float, float]:
    """Prints the phase table; returns the sum of the floors and the run's wall x workers and CPU
    (idle workers counted at the busy ones' share of a core) over it."""
    found, wall, workers = run["phases"], run["wall_seconds"], run["workers"]
    print(f"{'phase':<22}{'wall s':>9}{'CPU s':>9}{'floor s':>9}{'wall/floor':>12}{'CPU/floor':>11}")
    for name, p in found.items():
        floor = p["floor"]
        ratios = f"{p['wall'] / floor:>12.2f}{p['cpu'] / floor:>11.2f}" if floor else f"{'-':>12}{'-':>11}"
        shown = f"{floor:>9.0f}" if floor is not None else f"{'-':>9}"
        print(f"{name:<22}{p['wall']:>9.0f}{p['cpu']:>9.0f}{shown}{ratios}")
    floors = sum(p["floor"] or 0.0 for p in found.values())
    cpu = sum(p["cpu"] for p in found.values())
    core_seconds = wall * workers
    print(f"{'total':<22}{core_seconds:>9.0f}{cpu:>9.0f}{floors:>9.0f}{core_seconds / floors:>12.2f}"
          f"{cpu / floors:>11.2f}")  # fmt: skip
    parts = ", ".join(f"{k} {v:.0f} s" for k, v in run["sampling_detail"].items())
    print(f"(wall: worker-seconds, the total {wall:.0f} s x {workers} workers; CPU: measured, idle at "
          f"the busy workers' share of a core; sampling's wall: {parts}, the rest checkpoints and "
          "set-up)")  # fmt: skip
    return floors, core_seconds / floors, cpu / floors


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--paper", action="store_true", help="paper sizes instead of --quick")
    parser.add_argument("--frames", type=int, default=1, help="the learner's observation history (1)")
    parser.add_argument("--expert", default="autopilot", help="autopilot or student")
    parser.add_argument("--maneuver", default="straight", help="straight, left or right")
    parser.add_argument("--fused-adam", action="store_true", help="the learner's fused Adam option")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--scaling", type=int, metavar="SEEDS", default=0,
                        help="instead: --workers 1..cores for one seed and for SEEDS seeds")  # fmt: skip
    parser.add_argument("--run-dir", help="run directory to keep (must not exist)")
    args = parser.parse_args(argv)
    if args.expert not in sim.EXPERT_NAMES or args.maneuver not in ("straight", "left", "right"):
        parser.error(f"unknown expert {args.expert!r} or maneuver {args.maneuver!r}")
    if not (1 <= args.frames <= 50 and args.workers >= 1 and args.scaling >= 0):
        parser.error("--frames must lie in 1..50, --workers be >= 1 and --scaling >= 0")
    meta = metadata(__file__, argv)
    profile = "paper" if args.paper else "quick"
    paper_setting = (args.expert, args.maneuver) == ("autopilot", "straight")
    setting = "" if paper_setting else f"-{args.expert}-{args.maneuver}"
    name = f"{profile}{setting}{'' if args.frames == 1 else f'-frames{args.frames}'}"
    name += "-fused-adam" if args.fused_adam else ""
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores; other engineers' jobs share them)")
    floors = measure_floors(args)
    _print_floors(floors)
    if args.scaling:
        return _scaling(args, meta, floors, name)

    found = run(args, args.seeds, args.workers, floors)
    print(f"\n{name} profile, seeds {args.seeds}, {args.workers} workers: wall "
          f"{found['wall_seconds']:.0f} s, CPU {found['cpu_seconds']:.0f} s; a busy worker got "
          f"{found['core_share']:.0%} of a core; load average after {os.getloadavg()[0]:.2f}")  # fmt: skip
    floor_sum, wall_ratio, cpu_ratio = _print_phases(found)
    if args.paper:
        # On CPU time: on a shared host the wall time says more about the others' load than about us.
        met = cpu_ratio <= PAPER_TARGET_RATIO
        print(f"target: CPU within {PAPER_TARGET_RATIO}x the sum of the floors: {'met' if met else 'MISSED'} "
              f"(x{cpu_ratio:.2f}; wall x workers x{wall_ratio:.2f})")  # fmt: skip
    else:
        met = found["wall_seconds"] <= QUICK_TARGET_SECONDS
        print(f"target: under {QUICK_TARGET_SECONDS:.0f} s of wall time: {'met' if met else 'MISSED'} (the "
              f"workers got {found['core_share']:.0%} of a core; at a full one about "
              f"{found['estimated_wall_seconds']:.0f} s)")  # fmt: skip
    print(f"outcome matching: {json.dumps({k: round(v, 4) for k, v in found['outcome_matching'].items()})}\n")
    write_results(RESULTS / f"experiment-{name}.json", {
        **meta, "torch": torch.__version__, "profile": profile, "frames": args.frames,
        "load_average_after": os.getloadavg()[0], "floors": floors, "run": found,
        "floor_sum_seconds": floor_sum, "cpu_ratio_to_floors": cpu_ratio, "wall_ratio_to_floors": wall_ratio,
        "met": met,
    })  # fmt: skip
    return 0 if met else 1


def _scaling(args: argparse.Namespace, meta: dict[str, Any], floors: dict[str, Any], name: str) -> int:
    cores = os.cpu_count() or 1
    rows = []
    for seeds in sorted({1, args.scaling}):
        for workers in range(1, cores + 1):
            found = run(args, list(range(seeds)), workers, floors)
            rows.append(found)
            print(f"  seeds {seeds}, workers {workers}: wall {found['wall_seconds']:.0f} s, "
                  f"CPU {found['cpu_seconds']:.0f} s, load {os.getloadavg()[0]:.2f}", flush=True)  # fmt: skip
    print(f"\n{name} profile: --workers 1..{cores}; speed-up of the wall time at a full core per busy worker "
          "(wall x the share of a core it got), the measured wall beside it")  # fmt: skip
    print(f"{'seeds':>5}{'workers':>9}{'wall s':>9}{'core':>7}{'est. s':>9}{'speed-up':>10}"
          f"{'efficiency':>12}{'CPU s':>8}{'CPU/floors':>12}")  # fmt: skip
    for row in rows:
        one = next(r for r in rows if r["seeds"] == row["seeds"] and r["workers"] == 1)
        speedup = one["estimated_wall_seconds"] / row["estimated_wall_seconds"]
        floor = sum(p["floor"] or 0.0 for p in row["phases"].values())
        cpu = sum(p["cpu"] for p in row["phases"].values())
        print(f"{len(row['seeds']):>5}{row['workers']:>9}{row['wall_seconds']:>9.0f}{row['core_share']:>7.0%}"
              f"{row['estimated_wall_seconds']:>9.0f}{speedup:>10.2f}{speedup / row['workers']:>12.0%}"
              f"{cpu:>8.0f}{cpu / floor:>12.2f}")  # fmt: skip
    print()
    write_results(RESULTS / f"experiment-scaling-{name}.json", {
        **meta, "torch": torch.__version__, "floors": floors, "runs": rows,
        "load_average_after": os.getloadavg()[0],
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
