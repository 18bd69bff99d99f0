"""``sgda-spec experiment``: SGDA against its baselines on a registered problem, with a report.

    sgda-spec experiment --quick                      # the intersection, a few minutes
    sgda-spec experiment --problem toy --quick        # the toy car-following problem, under a minute
    sgda-spec experiment --list                       # the registered problems, methods and samplers

The options are the generic ones here (methods, seeds, sizes, learner, the methods' sampling options,
workers, run directory) plus those of the chosen problem (``--problem NAME --help`` shows them). The
defaults are the problem's full profile (the paper's setup for the intersection); ``--quick`` its
small one.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import shlex
import sys
import textwrap
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sgda_spec.cli import finite_number, whole_number

from .config import ConfigError, ExperimentConfig, Problem
from .executors import executor_from
from .layout import RunLayout
from .learner import BCConfig
from .methods import METHODS, PAPER_METHODS
from .options import declared
from .problems import DEFAULT_PROBLEM, PROBLEMS, ProblemPlugin, Profile
from .ray_support import add_executor_arguments
from .reproducibility import use_cross_cpu_blas
from .samplers import SAMPLERS
from .sampling import SamplingConfig

__all__ = ["from_arguments", "main", "parser", "run"]

_PROG = "sgda-spec experiment"


def _hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected layer sizes like 256,256,256, got {text!r}") from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"layer sizes must be positive, got {text!r}")
    return sizes


def _listing() -> str:
    lines = ["problems (--problem):"]
    lines += [f"  {name:<20} {plugin.summary}" for name, plugin in PROBLEMS]
    lines.append("methods (--methods):")
    lines += [f"  {name:<20} {method.label}" for name, method in METHODS]
    lines.append("samplers (--sampler):")
    lines += [f"  {name}" for name in SAMPLERS.names()]
    return "\n".join(lines)


def _sizes(parser: argparse.ArgumentParser, full: Profile) -> None:
    sizes = parser.add_argument_group("sizes (defaults: the problem's full profile, or --quick's)")
    for flag, dest, text in (
        ("--initial", "initial", "initial expert episodes"),
        ("--rounds", "rounds", "aggregation rounds n; 0: evaluate the initial learner alone"),
        ("--samples", "samples", "conditions sampled per round k"),
        ("--selected", "selected", "conditions selected per round m"),
        ("--test-episodes", "test_episodes", "test set size"),
        ("--test-min-per-cell", "test_min_per_cell", "test episodes per expert cell"),
        ("--test-max-draws", "test_max_draws", "prior draws before giving up on a cell"),
    ):
        sizes.add_argument(flag, type=whole_number, help=f"{text} ({getattr(full, dest)})")
    sizes.add_argument(
        "--test-seed",
        type=whole_number,
        default=0,
        metavar="N",
        help="draw the test set from seed N (0: the test set of every run so far; another value draws "
        "one nobody has looked at, e.g. for a confirmation); a run directory holds one test set",
    )
    learner = parser.add_argument_group("learner")
    learner.add_argument("--epochs", type=whole_number, help=f"training epochs ({full.epochs})")
    learner.add_argument("--batch-size", type=whole_number, default=500, help="minibatch size (500)")
    learner.add_argument("--lr", type=finite_number, default=1e-4, help="Adam learning rate (1e-4)")
    learner.add_argument(
        "--hidden", type=_hidden, help=f"hidden layer sizes ({','.join(str(h) for h in full.hidden)})"
    )
    learner.add_argument(
        "--fused-adam", action="store_true", help="torch's fused Adam: faster training, not the paper's bits"
    )


def _sampling(parser: argparse.ArgumentParser) -> None:
    """One option per field of SamplingConfig, naming the registered methods that read it."""
    group = parser.add_argument_group("the methods' sampling options")
    defaults = SamplingConfig()
    hints = typing.get_type_hints(SamplingConfig)
    for field in dataclasses.fields(SamplingConfig):
        users = [method.label for _, method in METHODS if field.name in method.options]
        default = getattr(defaults, field.name)
        shown = f"{default:.3g}" if isinstance(default, float) else str(default)
        text = f"{field.metadata['help']} ({shown}; read by {', '.join(users) or 'no registered method'})"
        flag = "--" + field.name.replace("_", "-")
        dest = f"sampling_{field.name}"
        if field.name == "sampler":
            group.add_argument(flag, dest=dest, choices=SAMPLERS.names(), default=default, help=text)
        elif "choices" in field.metadata:
            group.add_argument(flag, dest=dest, choices=field.metadata["choices"], default=default, help=text)
        else:
            kind = finite_number if hints[field.name] is float else whole_number
            metavar = "X" if hints[field.name] is float else "N"
            group.add_argument(flag, dest=dest, type=kind, default=default, metavar=metavar, help=text)


def _own_options(parser: argparse.ArgumentParser) -> None:
    """One option group per ``Options`` class the registered methods declare (``sgda_spec.sgda.options``);
    a field two classes declare is one option, read by the methods of both."""
    classes: dict[type, list[str]] = {}
    for _, method in METHODS:
        cls = declared(method)
        if cls is not None:
            classes.setdefault(cls, []).append(method.label)
    readers: dict[str, list[str]] = {}
    for cls, labels in classes.items():
        for field in dataclasses.fields(cls):
            readers[field.name] = [*readers.get(field.name, []), *labels]
    added: set[str] = set()
    for cls, labels in classes.items():
        group = parser.add_argument_group(f"options of {', '.join(labels)}")
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            if field.name in added:
                continue
            added.add(field.name)
            default = field.default
            shown = f"{default:.3g}" if isinstance(default, float) else str(default)
            text = f"{field.metadata.get('help', '')} ({shown}; read by {', '.join(readers[field.name])})"
            flag, dest = "--" + field.name.replace("_", "-"), f"{_OWN}{field.name}"
            if "choices" in field.metadata:
                choices = field.metadata["choices"]
                group.add_argument(flag, dest=dest, choices=choices, default=default, help=text)
            elif hints[field.name] in (float, int):
                kind = finite_number if hints[field.name] is float else whole_number
                metavar = "X" if hints[field.name] is float else "N"
                group.add_argument(flag, dest=dest, type=kind, default=default, metavar=metavar, help=text)
            else:
                group.add_argument(flag, dest=dest, default=default, metavar="TEXT", help=text)


_OWN = "own_option_"


def parser(plugin: ProblemPlugin, name: str) -> argparse.ArgumentParser:
    """The experiment command's parser with the options of problem ``plugin`` (registered as ``name``)."""
    out = argparse.ArgumentParser(
        prog=_PROG,
        description=textwrap.fill(
            "Run specification-guided data aggregation against its baselines on a problem and write a "
            "report (results JSON, Markdown tables, plots) to the run directory. An interrupted run "
            "resumes from its last completed round when started again.",
            width=100,
        ),
        epilog=_listing(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = out.add_argument
    add(
        "--problem",
        default=DEFAULT_PROBLEM,
        help=f"what to run: {', '.join(PROBLEMS.names())} ({DEFAULT_PROBLEM})",
    )
    add("--list", action="store_true", help="list the registered problems, methods and samplers, and exit")
    known = ", ".join(f"{n} ({m.label})" for n, m in METHODS)
    add("--methods", default=",".join(PAPER_METHODS),
        help=f"comma-separated methods to compare: {known}; a later run with other methods adds them to "
             "its run directory")  # fmt: skip
    add("--seeds", type=whole_number, nargs="+", default=[0], metavar="SEED",
        help="seeds (default: 0); a later run with other seeds adds them to its run directory")  # fmt: skip
    add("--quick", action="store_true", help="the problem's small sizes: a demo of the pipeline")
    _sizes(out, plugin.full)
    _sampling(out)
    _own_options(out)
    plugin.add_arguments(out.add_argument_group(f"{name} options: {plugin.summary}"))
    add(
        "--workers", type=whole_number, default=min(2, os.cpu_count() or 1), help="worker processes (0: none)"
    )
    add_executor_arguments(out, sized_by="--workers")
    add("--run-dir", help="run directory (default: runs/<problem's name>[-quick]-<config hash>)")
    add("--no-progress", action="store_true", help="no progress bars")
    add("--report-only", action="store_true",
        help="run nothing: report the seeds finished so far (e.g. while the run goes on)")  # fmt: skip
    add("--debug", action="store_true",
        help="with a job's bad-input error, also print the traceback of the process that ran it (an "
             "internal error always prints it)")  # fmt: skip
    return out


def from_arguments(args: argparse.Namespace, plugin: ProblemPlugin) -> tuple[Problem, ExperimentConfig, Path]:
    """The problem, configuration and run directory that parsed options describe; raises ConfigError
    (or OSError for an unreadable spec) for bad input."""
    profile = plugin.quick if args.quick else plugin.full

    def pick(value: int | None, default: int) -> int:
        return default if value is None else value

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    max_draws = pick(args.test_max_draws, max(profile.test_max_draws, pick(args.test_episodes, 0)))
    sampling = {f.name: getattr(args, f"sampling_{f.name}") for f in dataclasses.fields(SamplingConfig)}
    try:
        config = _config(args, profile, methods, max_draws, sampling)
    except ConfigError:
        raise
    except ValueError as exc:  # the options' own checks (BCConfig, SamplingConfig): the user's to fix
        raise ConfigError(str(exc)) from None
    problem = plugin.problem(args)
    if args.run_dir is not None:
        return problem, config, Path(args.run_dir)
    from .runner import run_identity

    # Without the seeds and methods: a run with more of them extends the directory of one with fewer.
    identity = json.dumps(run_identity(problem, config), sort_keys=True)
    digest = hashlib.sha256(identity.encode()).hexdigest()[:8]
    return problem, config, Path("runs") / f"{plugin.run_name(args)}{'-quick' if args.quick else ''}-{digest}"


def _config(
    args: argparse.Namespace,
    profile: Profile,
    methods: tuple[str, ...],
    max_draws: int,
    sampling: dict[str, Any],
) -> ExperimentConfig:
    def pick(value: int | None, default: int) -> int:
        return default if value is None else value

    return ExperimentConfig(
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
        test_seed=args.test_seed,
        learner=BCConfig(
            hidden=profile.hidden if args.hidden is None else args.hidden,
            epochs=pick(args.epochs, profile.epochs),
            batch_size=args.batch_size,
            learning_rate=args.lr,
            fused_adam=args.fused_adam,
        ),
        sampling=SamplingConfig(**sampling),
        options={key.removeprefix(_OWN): value for key, value in vars(args).items() if key.startswith(_OWN)},
    )


def _problem_name(argv: Sequence[str]) -> str:
    early = argparse.ArgumentParser(add_help=False)
    early.add_argument("--problem", default=DEFAULT_PROBLEM)
    return str(early.parse_known_args(list(argv))[0].problem)


def main(argv: Sequence[str]) -> int:
    """Runs ``sgda-spec experiment ARGV`` through ``sgda-spec``'s one ``main`` (which maps errors to
    exit statuses: bad input 2, interruption 130, anything else 3); returns the exit status."""
    from sgda_spec.cli import main as sgda_spec_main

    return sgda_spec_main(["experiment", *argv])


def run(argv: Sequence[str]) -> int:
    """``sgda-spec experiment ARGV``'s work: returns 0, or raises (``SgdaError`` for bad input) for
    ``sgda-spec``'s ``main`` to report; argparse's SystemExit passes."""
    # Before anything computes with torch: MKL reads it at the first matrix product.
    use_cross_cpu_blas()
    name = _problem_name(argv)
    plugin = PROBLEMS.get(name)
    args = parser(plugin, name).parse_args(list(argv))
    args.argv = list(argv)
    if args.list:
        print(_listing())
        return 0
    return _run(args, plugin)


def _run(args: argparse.Namespace, plugin: ProblemPlugin) -> int:
    from .runner import JobError, run_experiment

    problem, config, run_dir = from_arguments(args, plugin)
    # Loading the spec here surfaces its errors (and bad --set names) before any work starts.
    problem.specification()
    executor = executor_from(args, workers=args.workers)
    print(f"run directory: {run_dir}", file=sys.stderr)
    try:
        results = run_experiment(
            problem,
            config,
            run_dir,
            executor=executor,
            progress=False if args.no_progress else None,
            log=sys.stderr,
            report_only=args.report_only,
            command=shlex.join([*_PROG.split(), *args.argv]),
        )
    except JobError as exc:
        if args.debug or os.environ.get("SGDA_SPEC_DEBUG"):
            print(exc.details, file=sys.stderr)
        raise
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; completed rounds are kept in {run_dir}: run the same command again to resume",
            file=sys.stderr,
        )
        raise
    print(f"{results.summary()}\nreport: {RunLayout(run_dir).report / RunLayout.REPORT}")
    if config.rounds == 0:
        print("--rounds 0: a reference run; only the initial learner was trained and evaluated.")
    if args.quick:
        # The README's first command lands here: say what its numbers are worth before anyone quotes them.
        print(
            f"--quick trains on {config.initial_episodes} initial episodes and tests on "
            f"{results.test_set.episodes}: it shows the pipeline end to end, and differences between "
            f"methods at this size are noise. {plugin.full_note}"
        )
    return 0
