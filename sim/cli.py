"""The `simulate` and `render` subcommands of `sgda-spec` (found through the `sgda_spec.commands`
entry points). Each configure function adds its arguments to the subcommand's parser and returns the
function that runs it, which returns the exit code: 0, or 2 after a one-line error on bad input."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from sgda_spec.files import TEMPORARY_MARK
from sgda_spec.sgda.errors import SgdaError
from sgda_spec.sgda.processes import sigterm_as_interrupt
from sgda_spec.sgda.ray_support import RayUnavailable, add_executor_arguments, map_tasks, ray_address
from sim import render
from sim.conditions import CONDITION_SPACE, Conditions
from sim.dataset import EpisodeFileError, episode_files, episode_name, read_episode, write_episode
from sim.experts import EXPERT_NAMES, make_expert
from sim.geometry import MANEUVERS
from sim.parallel import process_pool
from sim.rollout import Episode, rollout
from sim.world import OUTCOMES

Run = Callable[[argparse.Namespace], int]

# Upper bounds of the size-like options: far above any sensible use, far below what exhausts a machine
# (a 200000-pixel picture grew to 24 GB before the kernel killed it).
MAX_EPISODES = 100_000
MAX_PNG_SIZE = 4096
MAX_GIF_SIZE = 1200  # every frame is a picture of its own
MAX_EVERY = 1000
MAX_SEED = 2**63 - 1
EXIT_INTERRUPTED = 130


def _max_jobs() -> int:
    # More CPU-bound workers than cores only cost memory (each holds the simulator and numpy).
    return max(4, os.cpu_count() or 1)


class _BadInput(SgdaError):
    """Bad input from the user: reported in one line, exit code 2."""


def _fail(command: str, message: str) -> int:
    print(f"sgda-spec {command}: error: {message}", file=sys.stderr)
    return 2


def configure_simulate(parser: argparse.ArgumentParser) -> Run:
    parser.description = (
        "Simulate episodes of an expert driver at the intersection, with conditions drawn from the uniform "
        "prior, and write one episode file (.npz) per episode into a new directory."
    )
    parser.add_argument(
        "--expert", default="autopilot", help=f"{' or '.join(EXPERT_NAMES)} (default: autopilot)"
    )
    parser.add_argument("--episodes", type=int, default=200, help="number of episodes (default: 200)")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed for the conditions and the episodes (default: 0)"
    )
    parser.add_argument(
        "--maneuver",
        default=None,
        help=f"fix the ego's maneuver to one of {', '.join(MANEUVERS)} (default: any)",
    )
    parser.add_argument("--out", required=True, help="directory to write the episodes to (new or empty)")
    parser.add_argument(
        "--action-noise",
        type=float,
        default=0.0,
        help="standard deviation of the correlated noise added to the executed action; labels stay clean "
        "(default: 0)",
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default: 1)")
    add_executor_arguments(parser, sized_by="--jobs")
    return _run_simulate


def _bounded(option: str, value: int, low: int, high: int) -> None:
    if not low <= value <= high:
        raise _BadInput(f"{option} must be between {low} and {high}, got {value}")


def _run_simulate(args: argparse.Namespace) -> int:
    try:
        use_ray, address = ray_address(args)
    except ValueError as error:
        return _fail("simulate", str(error))
    try:
        tasks = _simulation_tasks(args)
    except _BadInput as error:
        return _fail("simulate", str(error))
    try:
        # SIGTERM ends it as Ctrl-C does: the workers are killed, the half-written files removed.
        with sigterm_as_interrupt():
            if use_ray:
                results = _simulate_on_ray(tasks, workers=args.jobs, address=address)
            elif args.jobs == 1:
                results = [_simulate(task) for task in tasks]
            else:
                with process_pool(args.jobs) as pool:
                    results = pool.map(_simulate, tasks, chunksize=max(1, len(tasks) // (8 * args.jobs)))
    except OSError as error:
        return _fail("simulate", f"cannot write to {args.out}: {error.strerror or error}")
    except RayUnavailable as error:
        return _fail("simulate", str(error))
    except KeyboardInterrupt:
        for partial in Path(args.out).glob(f"*{TEMPORARY_MARK}*"):
            partial.unlink(missing_ok=True)
        written = len(episode_files(Path(args.out)))
        print(f"\ninterrupted; {written} complete episode files are in {args.out}", file=sys.stderr)
        return EXIT_INTERRUPTED
    outcomes = Counter(outcome for outcome, _ in results)
    steps = sum(n for _, n in results)
    summary = ", ".join(f"{name} {outcomes[name]}" for name in OUTCOMES if outcomes[name])
    print(f"wrote {len(results)} {args.expert} episodes ({steps} steps) to {args.out}: {summary}")
    return 0


_Task = tuple[dict[str, float | str], int, str, float, str]


def _simulation_tasks(args: argparse.Namespace) -> list[_Task]:
    """The episodes to simulate; every option is checked before anything is created."""
    if args.expert not in EXPERT_NAMES:
        raise _BadInput(f"unknown expert {args.expert!r}; known: {', '.join(EXPERT_NAMES)}")
    _bounded("--episodes", args.episodes, 1, MAX_EPISODES)
    _bounded("--jobs", args.jobs, 1, _max_jobs())
    _bounded("--seed", args.seed, 0, MAX_SEED)
    if not (math.isfinite(args.action_noise) and args.action_noise >= 0.0):
        raise _BadInput(f"--action-noise must be a number >= 0, got {args.action_noise}")
    space = CONDITION_SPACE
    if args.maneuver is not None:
        if args.maneuver not in MANEUVERS:
            raise _BadInput(f"unknown maneuver {args.maneuver!r}; known: {', '.join(MANEUVERS)}")
        space = space.restrict(ego_maneuver=args.maneuver)
    out = _new_or_empty(args.out)
    rng = np.random.default_rng(args.seed)
    draws = space.sample(rng, args.episodes)
    seeds = rng.integers(0, 2**31 - 1, size=args.episodes).tolist()
    tasks: list[_Task] = [
        (values, seed, args.expert, args.action_noise, str(out / episode_name(i)))
        for i, (values, seed) in enumerate(zip(draws, seeds, strict=True))
    ]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise _BadInput(f"cannot create --out {out}: {error.strerror or error}") from None
    return tasks


def _new_or_empty(text: str) -> Path:
    # Path("") is ".": an empty --out would write into whatever directory the command runs in.
    if not text.strip():
        raise _BadInput(f"--out must name a directory, got {text!r}")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise _BadInput(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.glob("*.npz")):
        raise _BadInput(f"--out {out} already holds episode files; choose a new or empty directory")
    if out.is_dir() and any(out.iterdir()):
        raise _BadInput(f"--out {out} is not empty; choose a new or empty directory")
    return out


def _episode(task: _Task) -> Episode:
    values, seed, expert, noise, _ = task
    conditions = Conditions.from_mapping(values)
    return rollout(make_expert(expert), conditions, seed=seed, action_noise=noise or None)


def _simulate(task: _Task) -> tuple[str, int]:
    episode = _episode(task)
    write_episode(task[4], episode)
    return episode.outcome, episode.steps


def _episodes(tasks: Sequence[_Task]) -> list[Episode]:
    return [_episode(task) for task in tasks]


def _simulate_on_ray(tasks: list[_Task], *, workers: int, address: str | None) -> list[tuple[str, int]]:
    """The episodes simulated in Ray tasks, which return them; this process alone writes the files
    (so the cluster's nodes need no shared file system)."""
    episodes = map_tasks(_episodes, tasks, workers=workers, address=address)
    for task, episode in zip(tasks, episodes, strict=True):
        write_episode(task[4], episode)
    return [(episode.outcome, episode.steps) for episode in episodes]


def configure_render(parser: argparse.ArgumentParser) -> Run:
    parser.description = (
        "Draw episodes top-down: a PNG of the paths of one or more episodes (roads, buildings, both cars, "
        "the collision point), or with --gif an animated GIF of one episode."
    )
    parser.add_argument("episodes", nargs="+", type=Path, help="episode files, or directories of them")
    parser.add_argument(
        "--out", type=Path, required=True, help="the picture to write (.png, or .gif with --gif)"
    )
    parser.add_argument("--gif", action="store_true", help="animate one episode instead")
    parser.add_argument(
        "--size", type=int, default=None, help="picture side in pixels (default: 800, GIF 600)"
    )
    parser.add_argument("--every", type=int, default=2, help="GIF: draw every n-th step (default: 2)")
    return _run_render


def _check_render_options(args: argparse.Namespace) -> int:
    """The picture's side in pixels, once every option is known to be sane."""
    size: int = args.size if args.size is not None else (600 if args.gif else 800)
    _bounded("--size", size, 64, MAX_GIF_SIZE if args.gif else MAX_PNG_SIZE)
    _bounded("--every", args.every, 1, MAX_EVERY)
    # The format follows the option, so the name must say it: x.jpg holding PNG bytes misleads.
    wanted = ".gif" if args.gif else ".png"
    if args.out.suffix.lower() != wanted:
        what = "--gif writes an animated GIF" if args.gif else "without --gif the picture is a PNG"
        raise _BadInput(f"cannot write --out {args.out}: {what}; name it *{wanted}")
    if not args.out.parent.is_dir():
        raise _BadInput(f"cannot write --out {args.out}: no directory {args.out.parent}")
    return size


def _run_render(args: argparse.Namespace) -> int:
    try:
        size = _check_render_options(args)
        episodes = _read_episodes(args.episodes)
        if args.gif and len(episodes) != 1:
            raise _BadInput(f"--gif animates one episode; got {len(episodes)}")
        if args.gif:
            frames = render.animate_episode(episodes[0], args.out, size=size, every=args.every)
            print(f"wrote {args.out} ({frames} frames)")
        else:
            render.plot_episodes(episodes, args.out, size=size)
            print(f"wrote {args.out} ({len(episodes)} episode{'' if len(episodes) == 1 else 's'})")
    except _BadInput as error:
        return _fail("render", str(error))
    except OSError as error:
        return _fail("render", f"cannot write {args.out}: {error.strerror or error}")
    return 0


def _read_episodes(paths: list[Path]) -> list[Episode]:
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = episode_files(path)
            if not found:
                raise _BadInput(f"no episode files (.npz) in {path}")
            files.extend(found)
        elif path.exists():
            files.append(path)
        else:
            raise _BadInput(f"no such file or directory: {path}")
    try:
        return [read_episode(f) for f in files]
    except EpisodeFileError as error:
        raise _BadInput(str(error)) from None
