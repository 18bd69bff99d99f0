"""The paper's experiment on the pymunk intersection: the simulator as an SGDA environment and the
problem plugin ``sgda-spec experiment --problem intersection`` (the default) runs, with the paper's
setup as its full profile.

    sgda-spec experiment --quick                      # the README's demo, a few minutes
    sgda-spec experiment                              # autopilot, straight, the four methods, paper sizes
    sgda-spec experiment --expert student --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.resources
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

import sim
from sgda_spec.cli import assignment, finite_number, whole_number
from sgda_spec.sgda.config import ConfigError, Problem
from sgda_spec.sgda.environment import Conditions, Driver, Expert, Shadowed, ShadowRecord, Trajectory
from sgda_spec.sgda.learner import HistoryController, stack_frames
from sgda_spec.sgda.outcomes import spec_from_text
from sgda_spec.sgda.problems import Profile
from sgda_spec.sgda.space import ParameterSpace
from sim.conditions import Conditions as SimConditions
from sim.rollout import rollout_shadowed

MANEUVERS = ("straight", "left", "right")
MAX_FRAMES = 50
"""The longest observation history ``--frames`` accepts (2.5 s at the simulator's 20 Hz)."""
DEMONSTRATION_NOISE = 0.1
"""Standard deviation of the correlated pedal and steering noise injected while the expert demonstrates
(the clean action is the label): behaviour cloning needs recovery examples."""


class IntersectionEnvironment:
    """The intersection with one expert and one ego maneuver, as the SGDA loop sees it.

    ``learn_steering=False`` makes the learner control throttle and brake while the expert steers (the
    paper's setup for turns). ``frames`` > 1 makes the learner's observation the last ``frames``
    observations (a frame stack, oldest first; 1 is the paper's learner): every trajectory's
    observations are stacked so, and a learned policy sees the same rows when it drives (each episode
    keeps its own history, and a batch's episodes still run in lock step).
    """

    def __init__(
        self, *, expert: str, maneuver: str, noise: float, learn_steering: bool, frames: int = 1
    ) -> None:
        if expert not in sim.EXPERT_NAMES:
            raise ValueError(f"unknown expert {expert!r}; known: {', '.join(sim.EXPERT_NAMES)}")
        self.expert_name = expert
        self.maneuver = maneuver
        self.noise = noise
        self.learn_steering = learn_steering
        self.frames = frames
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
            episodes = sim.rollout_batch(
                driver, checked, seeds=[int(s) for s in seeds], steer_expert=steer, frames=self.frames
            )
        return [_trajectory(e, self.frames) for e in episodes]

    def rollout_shadowed(
        self, driver: Shadowed, conditions: Sequence[Conditions], seeds: Sequence[int]
    ) -> list[Trajectory]:
        """Episodes of ``driver.policy`` (through a HistoryController of ``frames``, one episode at a
        time) with a fresh instance of the expert shadowing each (``sim.rollout_shadowed``); the
        pedals-only learner's steer is the expert's, as in every other episode."""
        steer = None if self.learn_steering else self.expert_name
        episodes = []
        for c, s in zip(conditions, seeds, strict=True):
            checked = self._conditions(c)
            watch = None if driver.takeover is None else driver.takeover.watch(c).update
            episodes.append(
                rollout_shadowed(
                    HistoryController(driver.policy, self.frames),
                    sim.make_expert(self.expert_name),
                    checked,
                    seed=int(s),
                    expert_acts=driver.mixture(int(s), sim.MAX_STEPS),
                    watch=watch,
                    recoverable_only=driver.recoverable_only,
                    steer_expert=steer,
                )
            )
        return [_trajectory(e, self.frames) for e in episodes]


def _trajectory(episode: sim.Episode, frames: int) -> Trajectory:
    shadow = None
    if episode.expert_acted is not None and episode.labelled is not None:
        shadow = ShadowRecord(
            executed=episode.actions, expert_acted=episode.expert_acted, labelled=episode.labelled
        )
    return Trajectory(
        signals=episode.signals,
        observations=stack_frames(episode.observations, frames),
        actions=episode.labels,
        path=np.stack([episode.signals["ego_x"], episode.signals["ego_y"]], axis=1),
        shadow=shadow,
    )


SIMULATOR_VERSION = "2b0dd81fc2ecc3eb"
"""The simulator's behaviour, as a run directory records it (the problem's ``simulator_sha256``): a run
is never resumed, nor its results merged, across a change of it. Declared, not hashed from the source
text (which changed with every help string and comment): give it a new value with any change of the
simulator that can change an episode; tests/sim/test_sim_identity.py fails on every change of the code
of the modules that decide episodes (docstrings and comments aside) until one either declares a new
version or re-pins the code as the same behaviour.

Its value is the source hash the committed results recorded (sim/*.py at c29aaf8, the H1 confirmation's
code): the commits since changed no episode of the paper's methods (the lock-step history rollouts give
the same bits, tested; shadowed episodes are a new path; tests/sgda/test_sgda_golden.py's intersection
run is unchanged since 0563f9a), so new runs merge with those results. Runs made between c29aaf8 and
this declaration recorded the text hash of their day (e.g. 60c9402098e0801b at 0e6245d): merge those
with ``sgda-spec report --allow-code-change``, as before."""


def simulator_fingerprint() -> str:
    """The simulator's behaviour version (:data:`SIMULATOR_VERSION`), which run directories record."""
    return SIMULATOR_VERSION


def _environment(
    expert: str, maneuver: str, noise: float, learn_steering: bool, frames: int = 1
) -> IntersectionEnvironment:
    return IntersectionEnvironment(
        expert=expert, maneuver=maneuver, noise=noise, learn_steering=learn_steering, frames=frames
    )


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
    frames: int = 1,
) -> Problem:
    """The intersection experiment as an SGDA problem. By default the learner steers itself when driving
    straight and leaves the steering to the expert in turns, as in the paper. ``frames``: the learner
    observes the last ``frames`` observations (1: the paper's learner; the problem's identity names
    it only when it is not 1, so the paper's runs keep theirs)."""
    if maneuver not in MANEUVERS:
        raise ConfigError(f"unknown maneuver {maneuver!r}; known: {', '.join(MANEUVERS)}")
    if expert not in sim.EXPERT_NAMES:
        raise ConfigError(f"unknown expert {expert!r}; known: {', '.join(sim.EXPERT_NAMES)}")
    if not (noise >= 0 and np.isfinite(noise)):
        raise ConfigError(f"demonstration noise must be a finite number >= 0, got {noise}")
    if not 1 <= frames <= MAX_FRAMES:
        raise ConfigError(f"frames must lie in 1..{MAX_FRAMES}, got {frames}")
    steering = maneuver == "straight" if learn_steering is None else learn_steering
    path = Path(spec) if spec is not None else default_spec()
    text = path.read_text()
    fixed = tuple(sorted((params or {}).items()))
    history: dict[str, int] = {} if frames == 1 else {"frames": frames}
    return Problem(
        environment=functools.partial(_environment, expert, maneuver, float(noise), steering, frames),
        # The text, not the path: every job of a run parses the same spec, even if the file changes.
        specification=functools.partial(spec_from_text, text, str(path), fixed),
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
            **history,
        },
        action_columns=None if steering else (0, 1),
    )


# ---------------------------------------------------------------------------------------------------
# The problem plugin of ``sgda-spec experiment --problem intersection`` (the default)


class IntersectionPlugin:
    """The intersection as a registered problem: its expert, maneuver, spec and learner options."""

    summary = "the pymunk four-way intersection (the paper's scenario)"
    full = Profile(initial=200, rounds=2, samples=200, selected=100, test_episodes=500, test_min_per_cell=20,
                   test_max_draws=4000, test_chunk=250, epochs=100, hidden=(256, 256, 256))  # fmt: skip
    quick = Profile(initial=30, rounds=2, samples=24, selected=12, test_episodes=80, test_min_per_cell=4,
                    test_max_draws=240, test_chunk=40, epochs=20, hidden=(128, 128, 128))  # fmt: skip
    full_note = (
        "Compare methods at the paper's sizes (drop --quick; 15-25 min a seed on 2 cores, add seeds with "
        "--seeds); docs/results.md lists the results measured so far."
    )

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        add = group.add_argument
        # Names are checked by intersection_problem, so a bad one gets the same one-line error as every
        # other bad input.
        experts = ", ".join(sim.EXPERT_NAMES)
        add("--expert", default="autopilot", help=f"expert to imitate: {experts} (autopilot)")
        add("--maneuver", default="straight", help=f"ego maneuver: {', '.join(MANEUVERS)} (straight)")
        add("--learn", choices=("auto", "all", "pedals"), default="auto",
            help="'all' actions, or 'pedals' (throttle, brake) with the expert steering; "
            "auto: all when straight, pedals in turns (the paper's setup)")  # fmt: skip
        add("--noise", type=finite_number, default=DEMONSTRATION_NOISE,
            help="std of the action noise injected while the expert demonstrates (%(default)g)")  # fmt: skip
        add("--frames", type=whole_number, default=1,
            help=f"the learner observes the last N observations, a frame stack (1..{MAX_FRAMES}; "
            "1: the paper's learner; 20: 1 s)")  # fmt: skip
        add("--spec", help="the properties (default: specs/intersection.spec)")
        add("--set", dest="params", type=assignment, action="append", default=[], metavar="NAME=VALUE",
            help="override a spec param, e.g. --set brake_limit=0.5")  # fmt: skip

    def problem(self, args: argparse.Namespace) -> Problem:
        return intersection_problem(
            expert=args.expert,
            maneuver=args.maneuver,
            noise=args.noise,
            learn_steering={"auto": None, "all": True, "pedals": False}[args.learn],
            spec=args.spec,
            params=dict(args.params),
            frames=args.frames,
        )

    def run_name(self, args: argparse.Namespace) -> str:
        history = "" if args.frames == 1 else f"-frames{args.frames}"
        return f"{args.expert}-{args.maneuver}{history}"


PLUGIN = IntersectionPlugin()
