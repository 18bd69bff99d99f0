"""The paper's experiment on the pymunk intersection: the simulator as an SGDA environment, the
paper's setup as defaults, and the ``sgda-spec experiment`` command.

    sgda-spec experiment --quick                      # the README's demo, a few minutes
    sgda-spec experiment                              # autopilot, straight, the four methods, paper sizes
    sgda-spec experiment --expert student --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.resources
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import sim
from sgda_spec.cli import assignment, whole_number
from sgda_spec.sgda.environment import Conditions, Driver, Expert, Trajectory
from sgda_spec.sgda.learner import BCConfig
from sgda_spec.sgda.loop import METHODS, ConfigError, ExperimentConfig, Problem
from sgda_spec.sgda.sampling import SamplingConfig
from sgda_spec.sgda.space import InvalidConditions, ParameterSpace
from sim.conditions import Conditions as SimConditions

MANEUVERS = ("straight", "left", "right")
DEMONSTRATION_NOISE = 0.1
"""Standard deviation of the correlated pedal and steering noise injected while the expert demonstrates
(the clean action is the label): behaviour cloning needs recovery examples."""
EXIT_BAD_INPUT = 2


class IntersectionEnvironment:
    """The intersection with one expert and one ego maneuver, as the SGDA loop sees it.

    ``learn_steering=False`` makes the learner control throttle and brake while the expert steers (the
    paper's setup for turns).
    """

    def __init__(self, *, expert: str, maneuver: str, noise: float, learn_steering: bool) -> None:
        if expert not in sim.EXPERT_NAMES:
            raise ValueError(f"unknown expert {expert!r}; known: {', '.join(sim.EXPERT_NAMES)}")
        self.expert_name = expert
        self.maneuver = maneuver
        self.noise = noise
        self.learn_steering = learn_steering
        self._expert = sim.make_expert(expert)
        self._space = sim.CONDITION_SPACE.restrict(ego_maneuver=maneuver)

    @property
    def space(self) -> ParameterSpace:
        return self._space

    def _conditions(self, values: Conditions) -> SimConditions:
        self._space.validate(values)
        return SimConditions.from_mapping(values)

    def rollout(self, driver: Driver, conditions: Conditions, seed: int) -> Trajectory:
        return self.rollout_batch(driver, [conditions], [seed])[0]

    def rollout_batch(
        self, driver: Driver, conditions: Sequence[Conditions], seeds: Sequence[int]
    ) -> list[Trajectory]:
        checked = [self._conditions(c) for c in conditions]
        if isinstance(driver, Expert):
            noise = self.noise if driver is Expert.DEMONSTRATION and self.noise > 0 else None
            episodes = [
                sim.rollout(self._expert, c, seed=int(s), action_noise=noise)
                for c, s in zip(checked, seeds, strict=True)
            ]
        else:
            steer = None if self.learn_steering else self.expert_name
            episodes = sim.rollout_batch(driver, checked, seeds=[int(s) for s in seeds], steer_expert=steer)
        return [_trajectory(e) for e in episodes]


def _trajectory(episode: sim.Episode) -> Trajectory:
    return Trajectory(
        signals=episode.signals,
        observations=episode.observations,
        actions=episode.labels,
        path=np.stack([episode.signals["ego_x"], episode.signals["ego_y"]], axis=1),
    )


def simulator_fingerprint() -> str:
    """A hash of the simulator's source (this wiring module excluded): a run directory records it, so a
    run is never resumed on a simulator that has changed since it started."""
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.glob("*.py")):
        if path.name != Path(__file__).name:
            digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _environment(expert: str, maneuver: str, noise: float, learn_steering: bool) -> IntersectionEnvironment:
    return IntersectionEnvironment(
        expert=expert, maneuver=maneuver, noise=noise, learn_steering=learn_steering
    )


def _specification(text: str, source: str, params: tuple[tuple[str, float], ...]) -> Any:
    import sgda_spec

    return sgda_spec.parse_spec(text, source=source, params=dict(params))


def default_spec() -> Path:
    """specs/intersection.spec of the checkout (editable installs), or a copy shipped inside the
    sgda_spec package (wheels that force-include specs/ as sgda_spec/specs)."""
    candidates = [
        Path(__file__).resolve().parent.parent / "specs" / "intersection.spec",
        Path(str(importlib.resources.files("sgda_spec"))) / "specs" / "intersection.spec",
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise ConfigError("cannot find specs/intersection.spec (not in this installation); pass --spec PATH")


def intersection_problem(
    *,
    expert: str = "autopilot",
    maneuver: str = "straight",
    noise: float = DEMONSTRATION_NOISE,
    learn_steering: bool | None = None,
    spec: str | os.PathLike[str] | None = None,
    params: dict[str, float] | None = None,
) -> Problem:
    """The intersection experiment as an SGDA problem. By default the learner steers itself when driving
    straight and leaves the steering to the expert in turns, as in the paper."""
    if maneuver not in MANEUVERS:
        raise ConfigError(f"unknown maneuver {maneuver!r}; known: {', '.join(MANEUVERS)}")
    if expert not in sim.EXPERT_NAMES:
        raise ConfigError(f"unknown expert {expert!r}; known: {', '.join(sim.EXPERT_NAMES)}")
    if not (noise >= 0 and np.isfinite(noise)):
        raise ConfigError(f"demonstration noise must be a finite number >= 0, got {noise}")
    steering = maneuver == "straight" if learn_steering is None else learn_steering
    path = Path(spec) if spec is not None else default_spec()
    text = path.read_text()
    fixed = tuple(sorted((params or {}).items()))
    return Problem(
        environment=functools.partial(_environment, expert, maneuver, float(noise), steering),
        # The text, not the path: every job of a run parses the same spec, even if the file changes.
        specification=functools.partial(_specification, text, str(path), fixed),
        description={
            "environment": "sim.intersection",
            "simulator_sha256": simulator_fingerprint(),
            "expert": expert,
            "maneuver": maneuver,
            "learner_steers": steering,
            "demonstration_noise": float(noise),
            "spec": path.name,
            "spec_sha256": hashlib.sha256(text.encode()).hexdigest()[:16],
            "params": dict(fixed),
        },
        action_columns=None if steering else (0, 1),
    )


# ---------------------------------------------------------------------------------------------------
# The command


@dataclass(frozen=True)
class _Profile:
    initial: int
    rounds: int
    samples: int
    selected: int
    test_episodes: int
    test_min_per_cell: int
    test_max_draws: int
    test_chunk: int
    epochs: int
    hidden: tuple[int, ...]


PAPER = _Profile(200, 2, 200, 100, 500, 20, 4000, 250, 100, (256, 256, 256))
QUICK = _Profile(30, 2, 24, 12, 80, 4, 240, 40, 20, (128, 128, 128))


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected layer sizes like 256,256,256, got {text!r}") from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"layer sizes must be positive, got {text!r}")
    return sizes


def configure_experiment(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    parser.description = (
        "Run specification-guided data aggregation against its baselines on the pymunk intersection and "
        "write a report (results JSON, Markdown tables, plots) to the run directory. Defaults are the "
        "paper's setup; an interrupted run resumes from its last completed round when started again."
    )
    add = parser.add_argument
    # Names are checked by intersection_problem, so a bad one gets the same one-line error as every
    # other bad input.
    add("--expert", default="autopilot", help=f"expert to imitate: {', '.join(sim.EXPERT_NAMES)} (autopilot)")
    add("--maneuver", default="straight", help=f"ego maneuver: {', '.join(MANEUVERS)} (straight)")
    add(
        "--methods",
        default=",".join(METHODS),
        help=f"comma-separated methods to compare (default: {','.join(METHODS)})",
    )
    add(
        "--seeds",
        type=whole_number,
        nargs="+",
        default=[0],
        metavar="SEED",
        help="seeds (default: 0); a later run with other seeds adds them to the same run directory",
    )
    add("--quick", action="store_true", help="small sizes for a demo that finishes in a few minutes")
    sizes = parser.add_argument_group("sizes (defaults: the paper's, or --quick's)")
    sizes.add_argument("--initial", type=whole_number, help=f"initial expert episodes ({PAPER.initial})")
    sizes.add_argument("--rounds", type=whole_number, help=f"aggregation rounds n ({PAPER.rounds})")
    sizes.add_argument(
        "--samples", type=whole_number, help=f"conditions sampled per round k ({PAPER.samples})"
    )
    sizes.add_argument(
        "--selected", type=whole_number, help=f"conditions selected per round m ({PAPER.selected})"
    )
    sizes.add_argument("--test-episodes", type=whole_number, help=f"test set size ({PAPER.test_episodes})")
    sizes.add_argument(
        "--test-min-per-cell",
        type=whole_number,
        help=f"test episodes per expert cell ({PAPER.test_min_per_cell})",
    )
    sizes.add_argument(
        "--test-max-draws",
        type=whole_number,
        help=f"prior draws before giving up on a cell ({PAPER.test_max_draws})",
    )
    learner = parser.add_argument_group("learner")
    learner.add_argument("--epochs", type=whole_number, help=f"training epochs ({PAPER.epochs})")
    learner.add_argument("--batch-size", type=whole_number, default=500, help="minibatch size (500)")
    learner.add_argument("--lr", type=_number, default=1e-4, help="Adam learning rate (1e-4)")
    learner.add_argument("--hidden", type=_hidden, help="hidden layer sizes (256,256,256)")
    learner.add_argument(
        "--learn",
        choices=("auto", "all", "pedals"),
        default="auto",
        help="'all' actions, or 'pedals' (throttle, brake) with the expert steering; "
        "auto: all when straight, pedals in turns (the paper's setup)",
    )
    sampling = parser.add_argument_group("sampling")
    sampling.add_argument("--sampler", choices=("bo", "ce"), default="bo", help="SGDA's guided sampler (bo)")
    sampling.add_argument(
        "--ucb-c",
        type=_number,
        default=SamplingConfig().ucb_c,
        help="UCB exploration constant (%(default).3g)",
    )
    sampling.add_argument(
        "--exploration",
        type=_number,
        default=SamplingConfig().exploration,
        help="exploration bonus multiplier a (%(default)g)",
    )
    sampling.add_argument(
        "--noise",
        type=_number,
        default=DEMONSTRATION_NOISE,
        help="std of the action noise injected while the expert demonstrates (%(default)g)",
    )
    add("--spec", help="the properties (default: specs/intersection.spec)")
    add(
        "--set",
        dest="params",
        type=assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a spec param, e.g. --set brake_limit=0.5",
    )
    add(
        "--workers",
        type=whole_number,
        default=min(2, os.cpu_count() or 1),
        help="worker processes (0: none)",
    )
    add("--run-dir", help="run directory (default: runs/<expert>-<maneuver>[-quick]-<config hash>)")
    add("--no-progress", action="store_true", help="no progress bars")
    add(
        "--report-only",
        action="store_true",
        help="run nothing: write the report of the seeds finished so far (e.g. while the run goes on)",
    )
    return _run


def _fail(message: str) -> int:
    print(f"sgda-spec experiment: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def from_arguments(args: argparse.Namespace) -> tuple[Problem, ExperimentConfig, Path]:
    """The problem, configuration and run directory that parsed command-line options describe; raises
    ConfigError (or OSError for an unreadable spec) for bad input."""
    profile = QUICK if args.quick else PAPER

    def pick(value: Any, default: Any) -> Any:
        return default if value is None else value

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    max_draws = pick(args.test_max_draws, max(profile.test_max_draws, pick(args.test_episodes, 0)))
    config = ExperimentConfig(
        methods=methods,
        seeds=tuple(args.seeds),
        initial_episodes=pick(args.initial, profile.initial),
        rounds=pick(args.rounds, profile.rounds),
        samples=pick(args.samples, profile.samples),
        selected=pick(args.selected, profile.selected),
        test_episodes=pick(args.test_episodes, profile.test_episodes),
        test_min_per_cell=pick(args.test_min_per_cell, profile.test_min_per_cell),
        test_max_draws=max_draws,
        test_chunk=min(profile.test_chunk, max_draws),
        learner=BCConfig(
            hidden=pick(args.hidden, profile.hidden),
            epochs=pick(args.epochs, profile.epochs),
            batch_size=args.batch_size,
            learning_rate=args.lr,
        ),
        sampling=SamplingConfig(sampler=args.sampler, ucb_c=args.ucb_c, exploration=args.exploration),
    )
    learn = {"auto": None, "all": True, "pedals": False}[args.learn]
    params = dict(args.params)
    problem = intersection_problem(
        expert=args.expert,
        maneuver=args.maneuver,
        noise=args.noise,
        learn_steering=learn,
        spec=args.spec,
        params=params,
    )
    if args.run_dir is not None:
        run_dir = Path(args.run_dir)
    else:
        from sgda_spec.sgda.runner import run_identity

        # Without the seeds: a run with more seeds extends the directory of one with fewer.
        identity = json.dumps(run_identity(problem, config), sort_keys=True)
        digest = hashlib.sha256(identity.encode()).hexdigest()[:8]
        run_dir = Path("runs") / f"{args.expert}-{args.maneuver}{'-quick' if args.quick else ''}-{digest}"
    return problem, config, run_dir


def _run(args: argparse.Namespace) -> int:
    from sgda_spec import SpecError
    from sgda_spec.sgda.runner import run_experiment

    try:
        problem, config, run_dir = from_arguments(args)
        # Loading the spec here surfaces its errors (and bad --set names) before any work starts.
        problem.specification()
    except (ConfigError, InvalidConditions, ValueError) as exc:
        return _fail(str(exc))
    except SpecError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        return _fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
    print(f"run directory: {run_dir}", file=sys.stderr)
    try:
        results = run_experiment(
            problem,
            config,
            run_dir,
            workers=args.workers,
            progress=False if args.no_progress else None,
            log=sys.stderr,
            report_only=args.report_only,
        )
    except ConfigError as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; completed rounds are kept in {run_dir}: run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    print(_summary(results, run_dir))
    if args.quick:
        # The README's first command lands here: say what its numbers are worth before anyone quotes them.
        print(
            f"--quick trains on {results['config']['initial_episodes']} initial episodes and tests on "
            f"{results['test_set']['episodes']}: it shows the pipeline end to end, and differences between "
            "methods at this size are noise. Compare "
            "methods at the paper's sizes (drop --quick; 15-25 min a seed on 2 cores, add seeds with "
            "--seeds); docs/results.md lists the results measured so far."
        )
    return 0


def _summary(results: dict[str, Any], run_dir: Path) -> str:
    lines = [f"{'method':<26} {'outcome matching':>18} {'DTW':>14} {'L1':>14}"]
    for entry in results["methods"].values():
        summary = entry["summary"]

        def show(stats: dict[str, Any], scale: float, digits: int) -> str:
            if stats["mean"] is None:
                return "-"
            text = f"{scale * stats['mean']:.{digits}f}"
            return text + (f" ± {scale * stats['std']:.{digits}f}" if stats["n"] > 1 else "")

        lines.append(
            f"{entry['label']:<26} {show(summary['outcome_matching'], 100, 1) + ' %':>18} "
            f"{show(summary['dtw_mean'], 1, 1):>14} {show(summary['l1'], 1, 3):>14}"
        )
    lines.append(f"report: {run_dir / 'report' / 'report.md'}")
    return "\n".join(lines)
