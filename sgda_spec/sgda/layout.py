"""The run directory's layout: the one place that knows where every file of a run lives.

As optuna's ``BaseStorage`` is the only object that knows where trials live, ``RunLayout(root)`` is the
only one that spells a path inside a run directory; the jobs, the runner, the Ray tasks, the report, the
merge and the test helpers ask it (tests/sgda/test_sgda_layout.py checks that no other module of the
application builds one). It imports nothing of the application, so every module may use it::

    run.json, run.json.sha256            the manifest: what the directory is a run of
    invocations.json                     every command that ran on it, with its status
    .lock                                held by the one process that writes the directory
    test/chunk0000.npz, chunk0000.json   prior draws of the test set (the .npz freed once assembled)
    test/testset.npz, testset.json       the test set
    seed0/initial/                       the seed's initial data set and learner (a checkpoint)
    seed0/sgda/round0/                   a method's rounds (checkpoints: data.npz, model.pt, state.json)
    seed0/sgda/eval.json                 a learner's evaluation on the test set
    report/results.json, report.md       the report (and its plots)
    minari/                              ``sgda-spec export-minari``'s default output
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

__all__ = ["INITIAL", "RunLayout"]

INITIAL = "initial"
"""The learner trained on the initial data set alone, and its checkpoint's directory in a seed's."""


@dataclass(frozen=True)
class RunLayout:
    """Every path of the run directory ``root``."""

    root: Path

    DATA: ClassVar[str] = "data.npz"
    MODEL: ClassVar[str] = "model.pt"
    STATE: ClassVar[str] = "state.json"
    """The files of a checkpoint directory (``store.checkpoint`` writes them into its temporary copy)."""
    RESULTS: ClassVar[str] = "results.json"
    REPORT: ClassVar[str] = "report.md"
    """The files of a report directory: the run's own (:attr:`report`) or ``sgda-spec report --out``."""

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    # Files of the whole run ----------------------------------------------------------------------

    @property
    def manifest(self) -> Path:
        return self.root / "run.json"

    @property
    def invocations(self) -> Path:
        return self.root / "invocations.json"

    @property
    def lock(self) -> Path:
        return self.root / ".lock"

    @property
    def report(self) -> Path:
        return self.root / "report"

    @property
    def minari(self) -> Path:
        return self.root / "minari"

    # The test set ----------------------------------------------------------------------------------

    @property
    def test(self) -> Path:
        return self.root / "test"

    @property
    def test_set(self) -> tuple[Path, Path]:
        """The assembled test set: its episodes (.npz) and its summary (.json)."""
        return self.test / "testset.npz", self.test / "testset.json"

    def chunk(self, index: int) -> tuple[Path, Path]:
        """Prior draws ``index`` of the test set: their episodes (.npz) and summary (.json)."""
        base = self.test / f"chunk{index:04d}"
        return base.with_suffix(".npz"), base.with_suffix(".json")

    def chunk_summaries(self) -> list[Path]:
        """The chunks' summaries present, in order (they stay after assembly: the report reads them)."""
        return sorted(self.test.glob("chunk*.json"))

    def chunk_payloads(self) -> list[Path]:
        """The chunks' episode files present (freed once the test set is assembled)."""
        return sorted(self.test.glob("chunk*.npz"))

    # A seed's learners -----------------------------------------------------------------------------

    def learner(self, seed: int, learner: str) -> Path:
        """The directory of ``learner`` (a method's name, or ``INITIAL``) of ``seed``."""
        return self.root / f"seed{seed}" / learner

    def initial(self, seed: int) -> Path:
        """The checkpoint of a seed's initial data set and learner."""
        return self.learner(seed, INITIAL)

    def round(self, seed: int, method: str, r: int) -> Path:
        """The checkpoint of round ``r`` (from 0) of ``method`` for ``seed``."""
        return self.learner(seed, method) / f"round{r}"

    def rounds_present(self, seed: int, method: str) -> list[Path]:
        """The round directories of ``method`` for ``seed`` that exist, in round order."""
        found = self.learner(seed, method).glob("round*")
        return sorted(found, key=lambda path: int(path.name.removeprefix("round")))

    def checkpoints(self, seed: int, learner: str, rounds: int) -> list[Path]:
        """The checkpoints ``learner`` of ``seed`` trained on, in order: the initial one alone for
        ``INITIAL``, else the initial one and the method's ``rounds`` rounds."""
        if learner == INITIAL:
            return [self.initial(seed)]
        return [self.initial(seed), *(self.round(seed, learner, r) for r in range(rounds))]

    def trained(self, seed: int, learner: str, rounds: int) -> Path:
        """The checkpoint holding the final model of ``learner`` of ``seed`` in a run of ``rounds``."""
        return self.checkpoints(seed, learner, rounds)[-1]

    def evaluation(self, seed: int, learner: str) -> Path:
        return self.learner(seed, learner) / "eval.json"

    # Relative paths (what a pure task receives) ----------------------------------------------------

    def relative(self, path: Path) -> Path:
        return path.relative_to(self.root)

    def is_lock_or_manifest_sidecar(self, name: str, checksum_suffix: str) -> bool:
        """Whether the top-level entry ``name`` is the lock or the manifest's checksum sidecar."""
        return name in (self.lock.name, self.manifest.name + checksum_suffix)
